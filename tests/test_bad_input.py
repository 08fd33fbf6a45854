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
    assert not out.exists()
