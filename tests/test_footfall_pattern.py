"""Footfall patterns: which gait a cycle's timing is (warpquad.footfall_pattern), on the
gait files, on synthetic patterns, on the shipped clips; and `warpquad reference`
refusing a window of another gait."""

import numpy as np
import pytest

from warpquad.cli import main
from warpquad.control.gait import GAITS, load_gait
from warpquad.footfall_pattern import classify
from warpquad.mocap import gait_features, load_clip
from warpquad.reference import load_reference

MIRROR = [1, 0, 3, 2]  # LF, RF, LH, RH -> the same legs on the other side


@pytest.mark.parametrize("gait", GAITS)
def test_each_gait_graph_is_its_own_gait_on_either_lead(gait):
    g = load_gait(gait)
    ph, duty = g.footfall_phase(), g.duty_factor()
    p = classify(ph, duty)
    assert p.gait == gait, p.label
    m = classify(ph[MIRROR], duty[MIRROR])  # its mirror image: the other lead
    assert m.gait == p.gait
    if not p.symmetric:
        swap = {"left": "right", "right": "left"}
        assert (m.lead_hind, m.lead_fore) == (swap[p.lead_hind], swap[p.lead_fore])


@pytest.mark.parametrize(
    "phases, duty, gait",
    [
        ((0.25, 0.75, 0.0, 0.5), 0.65, "walk"),  # lateral-sequence walk
        ((0.75, 0.25, 0.0, 0.5), 0.65, "walk"),  # diagonal-sequence walk
        ((0.30, 0.80, 0.0, 0.5), 0.65, "walk"),
        ((0.30, 0.80, 0.0, 0.5), 0.40, "trot"),  # the same timing running: no walk; fore feet early
        ((0.33, 0.88, 0.0, 0.52), 0.40, "trot"),  # the real dog's (dog_trot)
        ((0.05, 0.55, 0.0, 0.5), 0.55, "pace"),
        ((0.30, 0.60, 0.0, 0.3), 0.40, "canter"),  # diagonal middle beat (transverse canter)
        ((0.05, 0.40, 0.0, 0.9), 0.40, "canter"),  # lateral middle beat (rotary canter)
        ((0.50, 0.60, 0.0, 0.1), 0.30, "transverse_gallop"),
        ((0.55, 0.45, 0.0, 0.1), 0.27, "rotary_gallop"),
        ((0.50, 0.52, 0.0, 0.02), 0.30, "bound"),
        ((0.45, 0.65, 0.0, 0.02), 0.30, "half_bound"),
    ],
)
def test_synthetic_patterns(phases, duty, gait):
    assert classify(phases, [duty] * 4).gait == gait
    shifted = (np.asarray(phases) + 0.37) % 1.0  # any origin: taken relative to LH
    assert classify(shifted, [duty] * 4).gait == gait


def test_a_missing_footfall_is_refused():
    with pytest.raises(ValueError, match="no footfall"):
        classify([0.5, np.nan, 0.0, 0.5], [0.5] * 4)
    with pytest.raises(ValueError, match="4 values"):
        classify([0.5, 0.0, 0.5], [0.5] * 4)


def test_the_references_from_clips_name_their_windows_patterns():
    # trot and pace: their own gaits; the canter's window (dog_run00 430:459) is a rotary
    # gallop's, its leading hind landing 0.21 of a cycle before its trailing fore
    assert classify(load_reference("trot").footfall_phase, load_reference("trot").duty_factor).gait == "trot"
    assert classify(load_reference("pace").footfall_phase, load_reference("pace").duty_factor).gait == "pace"
    c = classify(load_reference("canter").footfall_phase, load_reference("canter").duty_factor)
    assert c.gait == "rotary_gallop" and (c.lead_hind, c.lead_fore) == ("left", "right")


@pytest.mark.parametrize(
    "clip, window, gait",
    [
        ("dog_walk00", (265, 593), "pace"),  # the clips' "walking" is a pace (docs/compare.md)
        ("dog_walk03", (449, 548), "trot"),  # the trot's held-out window
        ("dog_run00", (459, 567), "rotary_gallop"),  # the canter's held-out window
        ("dog_run00", (404, 432), "rotary_gallop"),  # the first whole cycle of the run
    ],
)
def test_the_shipped_clips_windows(clip, window, gait):
    f = gait_features(load_clip(clip).window(*window), scale=1.0)
    assert classify(f["footfall_phase"], f["duty_factor"]).gait == gait


def test_reference_refuses_a_window_of_another_gait(capsys, tmp_path):
    out = tmp_path / "canter.toml"
    argv = ["reference", "--clip", "dog_run00", "--window", "430:459", "--gait", "canter", "--out", str(out)]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "dog_run00_joint_pos.txt 430:459" in err, err
    assert "those of a rotary gallop (leading" in err and "not of a canter" in err and "--any-pattern" in err, err
    assert not out.exists()
    assert main([*argv, "--any-pattern"]) == 0
    text = out.read_text()
    assert "--any-pattern" in text and "those of a rotary gallop (leading" in text
    # the numbers are the bundled reference's (its file was made so)
    new, shipped = load_reference("canter", out), load_reference("canter")
    assert np.array_equal(new.footfall_phase, shipped.footfall_phase)
    assert np.array_equal(new.foot_path, shipped.foot_path)
