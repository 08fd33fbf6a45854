"""Every reader, every bad file: missing, empty, truncated, of the wrong kind. The
command prints one line naming the file and the problem, exits 2, and writes nothing."""

from pathlib import Path

import pytest

from warpquad.cli import main
from warpquad.control.gait import gaits_dir
from warpquad.errors import WarpquadError
from warpquad.reference import load_reference
from warpquad.resources import data_dir, scenes_dir

PNG = bytes.fromhex("89504e470d0a1a0a0000000d49484452") + bytes(range(256))  # a binary file


def _variants(tmp_path: Path, good: Path, suffix: str):
    """(kind, path) of the four bad versions of a good file."""
    text = good.read_bytes()
    out = [("missing", tmp_path / f"missing{suffix}")]
    for kind, data in (("empty", b""), ("truncated", text[: len(text) // 2]), ("wrong kind", PNG)):
        p = tmp_path / f"{kind.replace(' ', '_')}{suffix}"
        p.write_bytes(data)
        out.append((kind, p))
    return out


def _one_line_exit_2(capsys, argv, path):
    code = main(argv)
    err = capsys.readouterr().err.strip()
    assert code == 2, (argv, err)
    assert len(err.splitlines()) == 1, err
    assert str(path) in err, err
    return err


@pytest.fixture(scope="module")
def usd_stage(tmp_path_factory):
    import warpquad as wq
    from warpquad import usd

    d = tmp_path_factory.mktemp("stage")
    tr = wq.rollout(wq.load_dog(), "trot", 0.2, worlds=1)
    return usd.export(tr, wq.load_dog(), d / "good.usdc")


def test_dog_files(tmp_path, capsys):
    for _kind, p in _variants(tmp_path, scenes_dir() / "dog.toml", ".toml"):
        _one_line_exit_2(capsys, ["export-mjcf", "--dog", str(p), "--out", str(tmp_path / "x.xml")], p)
    # a valid TOML file of another kind: a gait file given as the dog
    _one_line_exit_2(capsys, ["export-mjcf", "--dog", str(gaits_dir() / "trot.toml")], gaits_dir() / "trot.toml")
    assert not (tmp_path / "x.xml").exists()


def test_gait_and_params_files(tmp_path, capsys):
    for _kind, p in _variants(tmp_path, gaits_dir() / "trot.toml", ".toml"):
        _one_line_exit_2(capsys, ["run", "--gait", str(p), "--seconds", "0.1"], p)
        _one_line_exit_2(capsys, ["run", "--gait", "trot", "--params", str(p), "--seconds", "0.1"], p)
    dog = scenes_dir() / "dog.toml"
    _one_line_exit_2(capsys, ["run", "--gait", str(dog), "--seconds", "0.1"], dog)
    _one_line_exit_2(capsys, ["run", "--gait", "trot", "--params", str(dog), "--seconds", "0.1"], dog)


def test_reference_files(tmp_path):
    for _kind, p in _variants(tmp_path, scenes_dir() / "reference" / "trot.toml", ".toml"):
        with pytest.raises(WarpquadError) as e:
            load_reference("trot", p)
        assert str(p) in str(e.value) and len(str(e.value).splitlines()) == 1
    with pytest.raises(WarpquadError, match="reference"):
        load_reference("trot", gaits_dir() / "trot.toml")


def test_clip_files(tmp_path, capsys):
    good = data_dir() / "mocap" / "dog_trot_joint_pos.txt"
    lines = good.read_text().splitlines()
    cut = tmp_path / "cut_line.txt"  # truncated in the middle of a frame
    cut.write_text("\n".join(lines[:10]) + "\n" + lines[10][: len(lines[10]) // 2] + "\n")
    for _kind, p in _variants(tmp_path, good, ".txt") + [("cut frame", cut)]:
        _one_line_exit_2(
            capsys, ["reference", "--clip", str(p), "--gait", "trot", "--out", str(tmp_path / "r.toml")], p
        )
    assert not (tmp_path / "r.toml").exists()


def test_checkpoint_files(tmp_path, capsys):
    out = tmp_path / "opt"
    args = [
        "optimize",
        "--gait",
        "trot",
        "--iterations",
        "1",
        "--population",
        "2",
        "--seconds",
        "0.3",
        "--out",
        str(out),
    ]
    assert main(args) == 0
    capsys.readouterr()
    good = out / "checkpoint.json"
    text = good.read_bytes()
    for _kind, data in (
        ("empty", b""),
        ("truncated", text[: len(text) // 2]),
        ("wrong kind", PNG),
        ("other json", b'{"hello": 1}'),
    ):
        good.write_bytes(data)
        _one_line_exit_2(capsys, args + ["--resume"], good)
    good.unlink()
    _one_line_exit_2(capsys, args + ["--resume"], good)


def test_usd_files(tmp_path, capsys, usd_stage):
    for _kind, p in _variants(tmp_path, usd_stage, ".usdc"):
        _one_line_exit_2(capsys, ["view", str(p), "--out", str(tmp_path / "x.png"), "--quiet"], p)
    bad_text = tmp_path / "bad.usda"
    bad_text.write_text("#usda 1.0\n(\n  upAxis = \n")
    _one_line_exit_2(capsys, ["view", str(bad_text), "--out", str(tmp_path / "x.png"), "--quiet"], bad_text)
    assert not (tmp_path / "x.png").exists()


def test_sensitivity_chain_files(tmp_path, capsys):
    out = tmp_path / "sens"
    out.mkdir()
    chain = out / "chain.h5"
    args = ["sensitivity", "--gait", "trot", "--steps", "1", "--seconds", "0.3", "--out", str(out), "--resume"]
    for data in (b"", PNG, b"\x89HDF\r\n\x1a\n" + bytes(64)):
        chain.write_bytes(data)
        _one_line_exit_2(capsys, args, chain)


def test_bad_values_name_the_key(tmp_path, capsys):
    text = (scenes_dir() / "dog.toml").read_text().replace("friction = 1.0", 'friction = "sticky"')
    p = tmp_path / "dog.toml"
    p.write_text(text)
    err = _one_line_exit_2(capsys, ["export-mjcf", "--dog", str(p)], p)
    assert "contact.friction" in err
    g = tmp_path / "gait.toml"
    g.write_text((gaits_dir() / "trot.toml").read_text().replace("sfp = { default = 0.1511", "sfp = { default = nan"))
    err = _one_line_exit_2(capsys, ["run", "--gait", str(g), "--seconds", "0.1"], g)
    assert "params.sfp" in err


def test_course_files(tmp_path, capsys):
    from warpquad.course import courses_dir

    for _kind, p in _variants(tmp_path, courses_dir() / "figure_eight.toml", ".toml"):
        _one_line_exit_2(capsys, ["run", "--course", str(p)], p)
    dog = scenes_dir() / "dog.toml"
    _one_line_exit_2(capsys, ["run", "--course", str(dog)], dog)  # a TOML file of another kind


def test_bad_skill_trials_name_the_setting(tmp_path, capsys):
    """--skills with an unknown kind, or turns in a horizon that ends before the turn is
    measured: one line naming the setting and the value, exit 2, nothing written."""
    out = tmp_path / "opt"
    base = ["optimize", "--gait", "trot", "--iterations", "1", "--population", "2", "--out", str(out)]
    _one_line_exit_2(capsys, base + ["--seconds", "6", "--skills", "turn,tunr"], "skills: unknown kind or trial 'tunr'")
    _one_line_exit_2(capsys, base + ["--seconds", "3", "--skills", "turn left"], "seconds must exceed 5")
    for opt, v in (("--step", "0"), ("--p-perturb", "1.5"), ("--sigma0", "nan"), ("--sweep-force", "-5")):
        key = opt.strip("-").replace("-", "_")
        _one_line_exit_2(capsys, base + ["--sweep-phases", "1", opt, v], f"{key} must")
    assert not out.exists()


def test_course_sources_name_the_course_key(tmp_path, capsys):
    """A course's gait or params file that is missing or of the wrong gait, a negative
    terrain seed: one line naming the course file and the segment's key, exit 2."""
    seg = "[[segment]]\nduration = 1.0\nspeed = 2.0\n"
    cases = {
        "segment[0].gait": seg + 'gait = "nosuch.toml"\n',
        "segment[0].params": seg + 'gait = "trot"\nparams = "nosuch_params.toml"\n',
        "terrain.seed": seg + 'gait = "trot"\n[terrain]\nkind = "rough"\nseed = -1\n',
        "terrain.angle_deg": seg + 'gait = "trot"\n[terrain]\nkind = "slope"\nangle_deg = 60.0\n',
    }
    for key, text in cases.items():
        p = tmp_path / f"{key.replace('.', '_')}.toml"
        p.write_text(text)
        err = _one_line_exit_2(capsys, ["run", "--course", str(p)], p)
        assert key in err, err
    # a params file of another gait: named, with the key it fails on
    p = tmp_path / "wrong_gait.toml"
    p.write_text(seg + f'gait = "trot"\nparams = "{gaits_dir() / "optimized" / "pace.toml"}"\n')
    err = _one_line_exit_2(capsys, ["run", "--course", str(p)], p)
    assert "segment[0].params" in err and "params.speed" in err, err


def test_swing_bounds_outside_0_1_are_refused(tmp_path, capsys):
    g = tmp_path / "gait.toml"
    text = (gaits_dir() / "trot.toml").read_text()
    g.write_text(
        text.replace(
            "swing_LF = { default = 0.5500, lower = 0.5, upper = 0.6 }",
            "swing_LF = { default = 0.5500, lower = -0.5, upper = 1.5 }",
        )
    )
    assert g.read_text() != text
    err = _one_line_exit_2(capsys, ["run", "--gait", str(g), "--seconds", "0.1"], g)
    assert "params.swing_LF" in err


def test_bad_seeds_windows_gaits_and_outputs_fail_before_any_work(tmp_path, capsys):
    """Negative seeds, an infinite force, a clip window shorter than a stride, an unknown
    gait for a reference, an output under a file: exit 2 with one line, nothing written."""
    for argv in (
        ["run", "--gait", "trot", "--seconds", "0.1", "--seed", "-1"],
        ["push", "--random", "2", "--gait", "trot", "--force", "inf"],
    ):
        with pytest.raises(SystemExit) as e:
            main(argv)
        assert e.value.code == 2
        assert "must be" in capsys.readouterr().err
    ref = tmp_path / "ref.toml"
    err = _one_line_exit_2(
        capsys, ["reference", "--clip", "dog_run00", "--window", "459:567", "--gait", "foo", "--out", str(ref)], "foo"
    )
    assert "unknown gait" in err
    for argv in (
        ["reference", "--clip", "dog_walk00", "--window", "90:100", "--gait", "walk", "--out", str(ref)],
        ["compare", "--gait", "walk", "--clip", "dog_walk00", "--window", "90:100", "--out", str(tmp_path / "cmp")],
    ):
        err = _one_line_exit_2(capsys, argv, "dog_walk00")
        assert "no whole gait cycle" in err, err
    err = _one_line_exit_2(
        capsys, ["reference", "--clip", "dog_walk00", "--window", "5:5", "--gait", "walk", "--out", str(ref)], "5:5"
    )
    assert "is empty" in err
    assert not ref.exists() and not (tmp_path / "cmp").exists()
    blocker = tmp_path / "afile"
    blocker.write_text("x")
    for argv in (
        ["run", "--course", "rough", "--seconds", "0.1", "--usd", str(blocker / "x.usda")],
        ["compare", "--gait", "trot", "--clip", "dog_trot", "--out", str(blocker / "cmp")],
    ):
        err = _one_line_exit_2(capsys, argv, blocker)
        assert "is a file" in err, err
    err = _one_line_exit_2(
        capsys, ["push", "--random", "2", "--gait", "trot", "--link", "nose", "--no-compare"], "nose"
    )
    assert "no link" in err


def test_sensitivity_free_names_and_resume_settings(tmp_path, capsys):
    """--free names parameters the gait has and leaves free; a resume with other settings
    (here another subset) is refused, naming the chain's settings file; nothing written."""
    gait_file = gaits_dir() / "trot.toml"
    out = tmp_path / "sens"
    base = ["sensitivity", "--gait", "trot", "--steps", "1", "--seconds", "0.3", "--threads", "1", "--out", str(out)]
    err = _one_line_exit_2(capsys, [*base, "--free", "sfp,no_such_gain"], gait_file)
    assert "no_such_gain" in err and not out.exists()
    err = _one_line_exit_2(capsys, [*base, "--free", "sfp,speed"], gait_file)  # the trot's speed is fixed
    assert "'speed'" in err and not out.exists()
    assert main([*base, "--free", "sfp,lf_kp"]) == 0
    capsys.readouterr()
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    err = _one_line_exit_2(capsys, [*base, "--free", "sfp,lf_kd", "--resume"], out / "settings.json")
    assert "sampled" in err
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
