"""Comparison with the real dog (issue 16): a controller against its own motion written as
a clip, the CLI's JSON, figures and combined USD stage, bad input, and the pieces (the
filter, the clip format, the skeleton, the held-out windows)."""

import json

import numpy as np
import pytest

import warpquad as wq
from warpquad.cli import main
from warpquad.compare import (
    WINDOWS,
    _phase_at_start,
    compare,
    drop_blips,
    sg_second_derivative,
    strides,
    write_results,
)
from warpquad.mocap import (
    BONES,
    JOINTS,
    MOCAP_LEG_BONES,
    SHIPPED_CLIPS,
    bone_lengths,
    face_forward,
    leg_bone_lengths,
    load_clip,
    write_clip,
)
from warpquad.reference import MOCAP_LEG, clip_scale
from warpquad.skeleton import clip_from_trajectory, joint_points, skeleton_positions, standing_leg_bones

SECONDS, SETTLE = 6.0, 3.0
Image = pytest.importorskip("PIL.Image")


@pytest.fixture(scope="module")
def own_trot(dog, tmp_path_factory):
    """The hand-set trot (seed 0) after SETTLE, on the clip skeleton, written as a clip file
    of the shipped format (y up, travelling along -x, 60 fps)."""
    traj = wq.rollout(dog, "trot", SECONDS, worlds=1, seed=0, record_hz=1000)
    assert not traj.fallen.any()
    clip = clip_from_trajectory(traj, dog, 0, start=SETTLE)
    return write_clip(tmp_path_factory.mktemp("clips") / "own_trot_joint_pos.txt", clip.positions)


def test_controller_against_its_own_motion_differs_by_nothing(dog, own_trot):
    raw = np.loadtxt(own_trot, delimiter=",")
    assert raw.shape[1] == 81 and raw.shape[0] == int((SECONDS - SETTLE) * 60) + 1
    hips = raw[:, :3]
    assert hips[-1, 0] < hips[0, 0] - 2.0  # travels along -x
    assert np.allclose(hips[:, 1], 0.45, atol=0.05)  # y is up
    cmp = compare(
        dog, "trot", own_trot, controllers=[("hand_set", "defaults", None)], seconds=SECONDS, settle=SETTLE, starts=1
    )
    assert cmp.scale.mode == "none"  # recognised as this dog's skeleton by its leg bones
    real, sim = cmp.result["real"], cmp.result["controllers"][0]
    assert real["cycles"] >= 5 and sim["cycles"] == real["cycles"]
    e = sim["vs_real"]
    assert max(e["foot_path_rms_cm"]) < 0.5  # cm: under 5 mm
    assert e["footfall_phase_max"] < 0.02
    assert max(abs(x) for x in e["duty_factor"]) < 0.02
    assert abs(e["stride_period"]) < 1e-3 and abs(e["speed"]) < 0.01
    assert abs(e["head_accel_ratio"] - 1.0) < 0.02
    for key in ("pelvis_height", "head_height", "pelvis_pitch", "head_pitch"):
        d = np.array(sim["curves"][key]["mean"]) - np.array(real["curves"][key]["mean"])
        assert np.abs(d).max() < (0.2 if key.endswith("pitch") else 1e-3), key
    # the rule's footfalls of the simulated dog agree with the simulator's own contacts
    pc = sim["physical_contacts"]["footfall_phase"]
    assert np.max(wq.trajectory.phase_distance(pc, sim["footfall_phase"]["mean"])) < 0.08


def test_another_start_of_the_same_controller_is_close(dog, own_trot):
    """Not the same motion (another start perturbation), the same periodic gait: within the
    same bounds."""
    cmp = compare(
        dog,
        "trot",
        own_trot,
        controllers=[("hand_set", "defaults", None)],
        seconds=SECONDS,
        settle=SETTLE,
        starts=1,
        seed=1,
    )
    e = cmp.result["controllers"][0]["vs_real"]
    assert max(e["foot_path_rms_cm"]) < 0.5 and e["footfall_phase_max"] < 0.02


def test_a_different_gait_is_told_apart(dog, own_trot):
    cmp = compare(
        dog, "pace", own_trot, controllers=[("hand_set", "defaults", None)], seconds=SECONDS, settle=SETTLE, starts=1
    )
    e = cmp.result["controllers"][0]["vs_real"]
    assert min(e["footfall_phase"][0], e["footfall_phase"][1]) > 0.3  # trot pairs diagonals, pace laterals
    assert max(e["foot_path_rms_cm"]) > 1.0


@pytest.fixture(scope="module")
def cli_run(tmp_path_factory):
    """warpquad compare on the shipped trot clip: its JSON, output folder and stage (30 fps)."""
    out = tmp_path_factory.mktemp("compare")
    stage = out / "trot.usda"
    args = ["compare", "--gait", "trot", "--clip", "dog_trot", "--seconds", "5", "--settle", "3", "--starts", "2"]
    args += ["--out", str(out), "--usd", str(stage), "--usd-fps", "30", "--json"]
    import contextlib
    import io

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        assert main(args) == 0
    return json.loads(buf.getvalue()), out, stage


def _numbers(x, path=""):
    """Every number in a JSON value, with its path."""
    if isinstance(x, dict):
        for k, v in x.items():
            yield from _numbers(v, f"{path}.{k}")
    elif isinstance(x, list):
        for i, v in enumerate(x):
            yield from _numbers(v, f"{path}[{i}]")
    elif isinstance(x, (int, float)) and not isinstance(x, bool):
        yield path, x


def test_json_keys_and_finite(cli_run):
    res, out, _ = cli_run
    assert set(res) >= {"gait", "clip", "settings", "real", "controllers"}
    assert res["clip"]["scale"]["mode"] == "mocap" and res["clip"]["looped"] is True
    assert "Savitzky-Golay" in res["settings"]["head_filter"]
    assert res["controllers"][0]["label"] == "hand_set"
    keys = {
        "cycles",
        "speed",
        "stride_period",
        "stride_length",
        "duty_factor",
        "footfall_phase",
        "foot_path_rms_cm",
        "head_accel_rms",
        "curves",
        "per_cycle",
    }
    for r in [res["real"], *res["controllers"]]:
        assert keys <= set(r), r["label"]
        assert r["cycles"] >= 1
        for k in ("speed", "stride_period", "stride_length", "head_accel_rms"):
            assert r[k]["mean"] is not None and r[k]["mean"] > 0, (r["label"], k)
        assert None not in r["duty_factor"]["mean"] + r["footfall_phase"]["mean"] + r["foot_path_rms_cm"]
        c = r["curves"]
        assert np.array(c["foot_path"]["mean"]).shape == (4, 50, 3)
        for k in ("pelvis_height", "head_height", "pelvis_pitch", "head_pitch"):
            assert len(c[k]["mean"]) == 50 and None not in c[k]["mean"], (r["label"], k)
        # a one-cycle loop is not differentiated across its joint: its ends have no acceleration
        gaps = c["head_accel"]["mean"].count(None)
        assert gaps <= (10 if r is res["real"] else 0), (r["label"], gaps)
    for r in res["controllers"]:
        assert set(r["vs_real"]) >= {"footfall_phase", "duty_factor", "foot_path_rms_cm", "head_accel_ratio"}
    nums = list(_numbers(res))
    assert len(nums) > 1000 and all(np.isfinite(v) for _, v in nums)
    # the JSON on stdout is the one written to the folder; the report has the table
    assert json.loads((out / "trot.json").read_text()) == res
    md = (out / "trot.md").read_text()
    assert "| real | 1 |" in md and "| hand_set |" in md and "head RMS accel." in md


def _validate(stage):
    from pxr import UsdValidation

    validators = UsdValidation.ValidationRegistry().GetOrLoadAllValidators()
    assert len(validators) > 10
    errors = UsdValidation.ValidationContext(validators).Validate(stage)
    return [e.GetMessage() for e in errors if e.GetType() == UsdValidation.ValidationErrorType.Error]


def test_combined_stage_validates_plays_at_real_speed_and_renders(cli_run, tmp_path, dog):
    pytest.importorskip("pxr")
    from pxr import Usd, UsdGeom

    from warpquad.usd import dog_prims, mocap_prims
    from warpquad.viewer import load_scene

    res, _, path = cli_run
    stage = Usd.Stage.Open(str(path))
    assert _validate(stage) == []
    assert stage.GetTimeCodesPerSecond() == 30 and stage.GetFramesPerSecond() == 30
    assert stage.GetStartTimeCode() == 0 and stage.GetEndTimeCode() == (5 - 3) * 30  # duration x fps
    assert [p.GetName() for p in dog_prims(stage)] == ["Dog_hand_set", "Dog_optimized"][: len(res["controllers"])]
    (real,) = mocap_prims(stage)
    assert real.GetName() == "RealDog" and real.GetCustomDataByKey("warpquad:clip") == "dog_trot_joint_pos.txt"
    # rigid bones: every capsule spans its two joints at every sampled time
    caches = [UsdGeom.XformCache(Usd.TimeCode(t)) for t in (0, 17, 60)]
    worst = 0.0
    for a, b in BONES:
        cap = stage.GetPrimAtPath(f"/World/RealDog/bone_{a}_{b}/{a}_{b}_capsule")
        if not cap:
            assert a == "Hips" and b == "Spine"  # they coincide: no bone
            continue
        h = UsdGeom.Capsule(cap).GetHeightAttr().Get()
        for cache in caches:
            m = np.array(cache.GetLocalToWorldTransform(cap))
            pa = np.array(cache.GetLocalToWorldTransform(stage.GetPrimAtPath(f"/World/RealDog/{a}")))[3, :3]
            pb = np.array(cache.GetLocalToWorldTransform(stage.GetPrimAtPath(f"/World/RealDog/{b}")))[3, :3]
            ends = m[3, :3] + np.outer([-0.5, 0.5], m[2, :3] * h)
            worst = max(worst, np.abs(ends - [pa, pb]).max())
    assert worst < 1e-4
    # the viewer reads the skeleton as one more dog, and renders the stage offscreen
    scene = load_scene(path)
    assert [d.mocap for d in scene.dogs] == [False] * len(res["controllers"]) + [True]
    assert scene.dogs[-1].contact.any(axis=0).all()
    png = tmp_path / "view.png"
    assert main(["view", str(path), "--out", str(png), "--size", "480x270", "--time", "0.5", "--quiet"]) == 0
    img = np.asarray(Image.open(png))[..., :3].astype(float)
    assert img.std() > 10, "blank render"
    from warpquad.usd import MOCAP_COLOUR

    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    want = np.array(MOCAP_COLOUR)
    lav = (
        (b > 60)
        & (np.abs(r / np.maximum(b, 1) - want[0] / want[2]) < 0.1)
        & (np.abs(g / np.maximum(b, 1) - want[1] / want[2]) < 0.1)
    )
    assert lav.sum() > 30, f"only {lav.sum()} pixels of the real dog's colour"


def test_playback_starts_in_phase(cli_run):
    """The real dog's first left-hind touch-down in the stage comes when its phase says:
    (1 - start phase) of its own stride after the start, as the simulated dog's comes
    (1 - start phase) of its stride after the start."""
    from pxr import Usd

    res, _, path = cli_run
    stage = Usd.Stage.Open(str(path))
    fps = stage.GetTimeCodesPerSecond()
    real = stage.GetPrimAtPath("/World/RealDog")
    phase = real.GetCustomDataByKey("warpquad:startPhase")
    n = int(stage.GetEndTimeCode()) + 1

    def first_lh_touchdown(prim):
        a = prim.GetAttribute("warpquad:footContact")
        lh = np.array([a.Get(Usd.TimeCode(t))[2] for t in range(n)])
        return np.flatnonzero(lh[1:] & ~lh[:-1])[0] + 1

    t_real = first_lh_touchdown(real) / fps
    want = (1.0 - phase) * res["real"]["stride_period"]["mean"]
    assert abs(t_real - want) < 1.5 / fps + 1 / 60
    sim = stage.GetPrimAtPath("/World/Dog_hand_set")
    t_sim = first_lh_touchdown(sim) / fps
    assert abs(t_sim - (1.0 - phase) * res["controllers"][0]["per_cycle"]["period"][0]) < 3 / fps


def test_figures_are_not_blank(cli_run):
    _, out, _ = cli_run
    pngs = sorted(out.glob("trot*.png"))
    assert [p.name for p in pngs] == ["trot.png", "trot_foot_paths.png", "trot_footfalls.png", "trot_trunk_head.png"]
    for p in pngs:
        img = np.asarray(Image.open(p).convert("RGB")).astype(float)
        assert img.std() > 20, p.name
        ink = (np.abs(img - 255).sum(axis=-1) > 60).mean()  # not the white background
        assert ink > 0.03, f"{p.name}: {ink:.1%} drawn"
        coloured = (img.max(axis=-1) - img.min(axis=-1) > 60).mean()  # the controllers' colours
        assert coloured > 0.002, p.name


@pytest.mark.parametrize(
    "args,match",
    [
        (["--clip", "nonexistent_joint_pos.txt"], r"nonexistent_joint_pos\.txt: -: cannot read"),
        (["--clip", "{empty}"], r"empty\.txt: -: empty file"),
        (["--clip", "{bad}"], r"bad\.txt: line 1: expected 81 numbers"),
        (["--clip", "dog_trot", "--window", "5"], r"--window: expected A:B"),
        (["--clip", "dog_trot", "--window", "20:10"], r"dog_trot_joint_pos\.txt: window 20:10 is empty"),
        (["--clip", "dog_trot", "--window", "0:99"], r"window 0:99 outside 0:33"),
        (
            ["--clip", "dog_walk03", "--window", "0:100"],
            r"dog_walk03_joint_pos\.txt: window 0:100: no whole gait cycle",
        ),
        (["--clip", "dog_trot", "--params", "{missing}"], r"missing\.toml: -: cannot read"),
        (["--clip", "dog_trot", "--params", "{badkey}"], r"badkey\.toml: params\.no_such_param"),
        (["--clip", "dog_trot", "--usd", "{tmp}/x.obj"], r"x\.obj: USD file must end in"),
        (["--clip", "dog_trot", "--seconds", "2", "--settle", "3"], r"--seconds \(2\) must exceed --settle"),
    ],
)
def test_bad_input_one_line_exit_2(args, match, tmp_path, capsys):
    (tmp_path / "empty.txt").write_text("\n")
    (tmp_path / "bad.txt").write_text("1, 2, 3\n4, 5, 6\n")
    (tmp_path / "badkey.toml").write_text("[params]\nno_such_param = 1.0\n")
    subs = {
        "{empty}": str(tmp_path / "empty.txt"),
        "{bad}": str(tmp_path / "bad.txt"),
        "{missing}": str(tmp_path / "missing.toml"),
        "{badkey}": str(tmp_path / "badkey.toml"),
    }
    argv = ["compare", "--gait", "trot", "--out", str(tmp_path / "out")]
    for a in args:
        for k, v in subs.items():
            a = a.replace(k, v)
        argv.append(a.replace("{tmp}", str(tmp_path)))
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("warpquad: "), err
    import re

    assert re.search(match, err), err
    assert not (tmp_path / "out").exists()  # nothing written for bad input


# ---- the pieces ----------------------------------------------------------------------


def test_savitzky_golay_second_derivative():
    fps = 60.0
    t = np.arange(120) / fps
    x = 0.3 * t**2 - t + 2.0
    a = sg_second_derivative(x[:, None], fps)[:, 0]
    assert np.isnan(a[:2]).all() and np.isnan(a[-2:]).all()
    assert np.allclose(a[2:-2], 0.6)  # exact on polynomials up to the fit's order
    for f, gain in ((2.0, 0.98), (4.0, 0.94), (10.0, 0.65)):  # the gains docs/compare.md states
        y = np.sin(2 * np.pi * f * t)
        got = sg_second_derivative(y[:, None], fps)[2:-2, 0]
        want = -((2 * np.pi * f) ** 2) * y[2:-2]
        assert np.abs(got).max() / np.abs(want).max() == pytest.approx(gain, abs=0.01)


def test_clip_file_round_trip(tmp_path):
    c = load_clip("dog_walk03").window(100, 300)
    back = load_clip(write_clip(tmp_path / "x_joint_pos.txt", c.positions))
    # reading turns the window so that its own travel is +x, as load_clip does any clip
    assert np.abs(back.positions - face_forward(c.positions)).max() < 2e-5
    assert back.positions[-1, 0, 0] > back.positions[0, 0, 0] + 1.0


@pytest.mark.parametrize("name", SHIPPED_CLIPS)
def test_shipped_skeleton_is_rigid_and_the_mocap_dogs(name, dog):
    c = load_clip(name)
    i = np.array([[JOINTS.index(a), JOINTS.index(b)] for a, b in BONES])
    d = np.linalg.norm(c.positions[:, i[:, 1]] - c.positions[:, i[:, 0]], axis=-1)
    assert np.abs(d - bone_lengths(c)).max() < 2e-4  # every bone keeps its length: capsules are rigid bodies
    assert np.allclose(leg_bone_lengths(c), MOCAP_LEG_BONES, atol=2e-4)
    assert MOCAP_LEG["front"] == pytest.approx(0.402) and MOCAP_LEG["rear"] == pytest.approx(0.448)
    s = clip_scale(c, dog)
    assert s.mode == "mocap" and s.height == pytest.approx(dog.stand_height / 0.45)


def test_the_skeleton_points_on_the_dog(dog):
    traj = wq.rollout(dog, "trot", 0.2, worlds=1, seed=None, record_hz=100)
    pos = skeleton_positions(traj, dog)[0]
    links, _ = joint_points(dog)
    name = dog.link_names
    assert name[links[JOINTS.index("Hips")]] == "pelvis"
    assert np.allclose(pos[JOINTS.index("LeftArm")], traj.body("lf_upper")[0][0, 0])
    assert pos[JOINTS.index("LeftHandSite"), 2] == pytest.approx(0.02, abs=2e-3)  # the foot sphere's centre
    assert pos[JOINTS.index("HeadSite"), 0] > pos[JOINTS.index("Head"), 0] + 0.1  # the muzzle, ahead
    # the standing leg bones are what the clip of a standing dog measures
    assert np.allclose(standing_leg_bones(dog)[:, :2], [[0.167, 0.196]] * 2 + [[0.176, 0.198]] * 2, atol=1e-3)


def test_held_out_windows_are_not_the_references():
    """dog_trot and dog_pace are cut from the long clips (found by aligning them), and the
    compared windows do not overlap them or the canter reference's frames."""

    def aligned_error(a, b):
        a, b = a - a[:1, :1], b - b[:1, :1]
        A, B = a[..., :2].reshape(-1, 2), b[..., :2].reshape(-1, 2)
        u, _, vt = np.linalg.svd(A.T @ B)
        a = a.copy()
        a[..., :2] = (A @ (u @ vt)).reshape(a[..., :2].shape)
        return np.abs(a - b).max()

    assert aligned_error(load_clip("dog_trot").positions, load_clip("dog_walk03").positions[416:449]) < 1e-4
    assert aligned_error(load_clip("dog_pace").positions, load_clip("dog_walk00").positions[226:265]) < 1e-4
    used = {"trot": ("dog_walk03", 416, 449), "pace": ("dog_walk00", 226, 265), "canter": ("dog_run00", 430, 459)}
    for gait, (clip, (a, b), note) in WINDOWS.items():
        rc, ra, rb = used[gait]
        assert clip == rc and (b <= ra or a >= rb), gait
        assert "held out" in note
    from warpquad.resources import scenes_dir  # the references' Made-by notes name their frames

    made_by = {g: (scenes_dir() / "reference" / f"{g}.toml").read_text().splitlines()[1] for g in used}
    assert "dog_trot_joint_pos.txt --window all" in made_by["trot"]
    assert "dog_pace_joint_pos.txt --window all" in made_by["pace"]
    assert "dog_run00_joint_pos.txt --window 430:459" in made_by["canter"]


def test_blips_and_bounces():
    c = np.zeros((60, 4), dtype=bool)
    for s in range(0, 60, 12):
        c[s : s + 6] = True  # stances of 6 frames
    c[8, 2] = True  # a one-frame "stance" just after lift-off
    out, dropped = drop_blips(c)
    assert dropped.tolist() == [0, 0, 1, 0] and not out[8, 2] and out[:, :2].sum() == c[:, :2].sum()
    td, merged = strides(np.array([0, 12, 15, 24, 36]))
    assert td.tolist() == [0, 12, 24, 36] and merged == 1


def test_phase_at_start():
    class C:  # a dog whose first left-hind touch-down is 5 frames in, of a 20-frame stride
        frames = np.array([[5, 25]])

    assert _phase_at_start(C) == pytest.approx(0.75)


def test_write_results_from_json_alone(cli_run, tmp_path):
    """The figures are drawn from the JSON: writing them again from the parsed file works."""
    res, _, _ = cli_run
    paths = write_results(res, tmp_path, "again", separate=False)
    assert [p.name for p in paths] == ["again.json", "again.md", "again.png"]
