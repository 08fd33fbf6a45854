"""The gaits on their own, short version (the 20-s table is `warpquad bench gaits`)."""

import json
import subprocess
import sys

import pytest

from warpquad.bench.gaits import DUTY_TOL, PHASE_TOL, evaluate_gait
from warpquad.control.gait import GAITS

# All six gaits' defaults meet the controller issue's acceptance in the 20-s benchmark
# (results/gaits.md); CI checks the short version of each.
ACCEPTED = GAITS


@pytest.mark.parametrize("name", ACCEPTED)
def test_gait_short_run(dog, name):
    """7 s, 2 worlds with different start perturbations: no fall, the gait graph's
    footfalls and duty factors, speed near target (measured after the 2-s speed ramp)."""
    r = evaluate_gait(dog, name, seconds=7.0, worlds=2, seed=11)
    assert r["fallen_worlds"] == 0, r["fall_times"]
    assert r["footfall_phase_error"] <= PHASE_TOL, r["footfall_phase"]
    assert r["duty_factor_error"] <= DUTY_TOL, r["duty_factor"]
    assert r["speed_error"] <= 0.15, r["mean_speed"]
    assert r["lateral_drift"] < 0.5


def test_bench_gaits_cli_smoke(tmp_path):
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "warpquad",
            "bench",
            "gaits",
            "--gaits",
            "pace",
            "--seconds",
            "1",
            "--worlds",
            "1",
            "--json",
            "--out",
            str(tmp_path),
        ],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    row = out["gaits"][0]
    assert row["gait"] == "pace" and set(row["checks"]) == {
        "no_fall",
        "speed",
        "drift",
        "footfall_phase",
        "duty_factor",
    }
    saved = json.loads((tmp_path / "gaits.json").read_text())
    assert saved["command"].startswith("warpquad bench gaits")
    assert (tmp_path / "gaits.md").read_text().startswith("# The six gaits")


def test_run_cli_json():
    r = subprocess.run(
        [sys.executable, "-m", "warpquad", "run", "--gait", "walk", "--seconds", "1", "--worlds", "2", "--json"],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert len(out["worlds"]) == 2
    for w in out["worlds"]:
        assert set(w) >= {"fallen", "mean_speed", "target_speed", "duty_factor", "footfall_phase", "stride_period"}
        assert len(w["duty_factor"]) == 4 and len(w["footfall_phase"]) == 4


def test_run_cli_bad_params_file(tmp_path):
    f = tmp_path / "p.toml"
    f.write_text("[params]\nsfp = 99.0\n")
    r = subprocess.run(
        [sys.executable, "-m", "warpquad", "run", "--gait", "trot", "--seconds", "1", "--params", str(f)],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert f"{f}: params.sfp: 99.0 outside bounds" in r.stderr


def test_close_gaps_merges_only_short_dropouts():
    """A touch-down after a gap of at most CONTACT_GAP_S (the motion capture's 2 frames
    at 60 fps) is not a footfall; longer gaps and open ends stay."""
    import numpy as np

    from warpquad.constants import CONTACT_GAP_S
    from warpquad.trajectory import close_gaps, gap_samples

    t = np.arange(14) * 0.01
    c = np.array([0, 1, 1, 0, 1, 1, 0, 0, 0, 0, 1, 1, 0, 0], bool)
    out = close_gaps(c, gap_samples(CONTACT_GAP_S, t))
    assert out.tolist() == [0, 1, 1, 1, 1, 1, 0, 0, 0, 0, 1, 1, 0, 0]
    assert not c[3], "the input is not modified"


def test_footfalls_kernel_and_host_agree(dog):
    """The rollout kernel's footfall phases (1 kHz, gait clock) and the recorded
    trajectory's (100 Hz, LH touch-downs) count footfalls by the same rule. Measured from
    8 s: in some starts the walk's hind paws touch down twice in one stride once, between
    6.6 and 7.6 s (9 of its 1417 footfalls over 16 starts x 20 s), and a stride split in two
    gives the host's share of the LH stride and the kernel's gait clock different phases
    for the same touch-downs."""
    import numpy as np

    from warpquad import rollout
    from warpquad.trajectory import phase_distance

    tr = rollout(dog, "walk", 14.0, worlds=2, seed=3, features_from=8.0)
    host = tr.footfall_phase(8.0)
    kern = tr.features["footfall_phase"]
    assert np.all(np.abs(phase_distance(host, kern)) < 0.04), (host, kern)


def test_results_name_bundled_files_by_their_repository_place(tmp_path):
    """Committed results must not carry this machine's paths: a bundled gait file is named
    scenes/gaits/<gait>.toml wherever the checkout or the wheel lives; a user's own file
    keeps the path it was given."""
    from warpquad.control.gait import controllers, load_gait
    from warpquad.resources import shown_path

    srcs = {label: src for label, src, _ in controllers("trot")}
    assert srcs["hand_set"] == "scenes/gaits/trot.toml"
    assert srcs.get("optimized", "scenes/gaits/optimized/trot.toml") == "scenes/gaits/optimized/trot.toml"
    own = tmp_path / "my_trot.toml"
    own.write_text(load_gait("trot").path.read_text())
    assert shown_path(own) == str(own)
    # a course's description (warpquad run --json) names its bundled files the same way
    from warpquad.course import load_course
    from warpquad.resources import scenes_dir

    d = load_course(scenes_dir() / "courses" / "tour.toml").describe()
    assert d["path"] == "scenes/courses/tour.toml"
    assert d["segments"][0]["params"] == "scenes/gaits/walk.toml"


def test_every_shipped_parameter_file_lists_every_parameter_within_its_gaits_bounds():
    """A parameter added to the controller needs a line in every shipped parameter file,
    at a value its gait file allows (a fixed parameter's one value): the optimized files
    load as they are; the search starts list every parameter (a start may hold a value
    its gait file fixes, to be searched with that bound freed: its header says which)."""
    import tomllib
    from pathlib import Path

    from warpquad.control.gait import gaits_dir, load_gait, load_params_file
    from warpquad.control.params import PARAM_NAMES

    for g in GAITS:
        load_params_file(gaits_dir() / "optimized" / f"{g}.toml", load_gait(g))
    starts = sorted((Path(__file__).resolve().parents[1] / "data" / "search_starts").glob("*.toml"))
    assert starts
    for p in starts:
        with open(p, "rb") as f:
            assert set(tomllib.load(f)["params"]) == set(PARAM_NAMES), p
