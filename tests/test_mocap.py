"""Motion-capture loading and gait features: a synthetic clip the test writes, and the
real clips shipped in data/mocap."""

from pathlib import Path

import numpy as np
import pytest

from warpquad.mocap import JOINTS, MocapError, foot_contacts, gait_features, load_clip

MOCAP = Path(__file__).resolve().parents[1] / "data" / "mocap"


def _synthetic_trot(path, *, period=0.5, speed=2.0, cycles=3, fps=60):
    """A y-up clip travelling along -x: hips at 0.45 m, toes cycling with a trot's timing."""
    n = int(cycles * period * fps)
    t = np.arange(n) / fps
    pos = np.zeros((n, 27, 3))
    pos[:, :, 1] = 0.3
    pos[:, 0, 0] = -speed * t  # Hips
    pos[:, 0, 1] = 0.45
    offsets = {"LeftHandSite": 0.5, "RightHandSite": 0.0, "LeftFootSite": 0.0, "RightFootSite": 0.5}
    for name, ph in offsets.items():
        j = JOINTS.index(name)
        phase = (t / period - ph) % 1.0
        swing = phase >= 0.55  # duty 0.55
        pos[:, j, 1] = np.where(swing, 0.02 + 0.08 * np.sin(np.pi * (phase - 0.55) / 0.45), 0.02)
        # the foot moves with the body in swing, stays put in stance
        base = -speed * (np.floor(t / period - ph) * period + ph * period + 0.55 * period)
        pos[:, j, 0] = np.where(swing, -speed * t - 0.1, base)
    for j in range(1, 27):
        if not np.any(pos[:, j, 0]):
            pos[:, j, 0] = pos[:, 0, 0]
    with open(path, "w") as f:
        for frame in pos:
            f.write(",\t".join(f"{x:.5f}" for x in frame.ravel()) + "\n")
    return path


def test_synthetic_clip_features(tmp_path):
    clip = load_clip(_synthetic_trot(tmp_path / "trot.txt"))
    assert clip.positions.shape == (90, 27, 3)
    hips = clip.joint("Hips")
    assert np.allclose(hips[:, 2], 0.45)  # z up
    assert hips[-1, 0] > hips[0, 0]  # turned to travel along +x
    f = gait_features(clip)
    assert f["stride_period"] == pytest.approx(0.5, abs=1 / 60 + 1e-9)
    assert f["speed"] == pytest.approx(2.0, rel=0.02)
    assert np.allclose(f["footfall_phase"], [0.5, 0.0, 0.0, 0.5], atol=0.05)
    assert np.allclose(f["duty_factor"], 0.55, atol=0.06)
    assert f["foot_path"].shape == (4, 20, 3)


def test_bad_clip_one_line(tmp_path):
    bad = tmp_path / "bad.txt"
    bad.write_text("1, 2, 3\n")
    with pytest.raises(MocapError, match=r"bad\.txt: line 1: expected 81 numbers"):
        load_clip(bad)
    bad.write_text("a" * 10 + "\n")
    with pytest.raises(MocapError, match="not comma-separated numbers"):
        load_clip(bad)


@pytest.mark.parametrize(
    "clip,window,period,speed",
    [
        ("dog_trot_joint_pos.txt", None, 0.55, 1.78),
        ("dog_pace_joint_pos.txt", None, 0.65, 1.08),
        ("dog_run00_joint_pos.txt", (430, 459), 0.48, 3.22),
    ],
)
def test_real_clips_match_readme_figures(clip, window, period, speed):
    c = load_clip(MOCAP / clip)
    if window:
        c = c.window(*window)
    f = gait_features(c)
    assert f["stride_period"] == pytest.approx(period, abs=0.03)
    assert f["speed"] == pytest.approx(speed, rel=0.1)
    assert foot_contacts(c).any(axis=0).all()  # every foot lands


def test_real_clip_bone_lengths_constant():
    c = load_clip(MOCAP / "dog_walk03_joint_pos.txt")
    upper_arm = np.linalg.norm(c.joint("LeftArm") - c.joint("LeftForeArm"), axis=1)
    assert np.allclose(upper_arm, 0.152, atol=2e-3)
