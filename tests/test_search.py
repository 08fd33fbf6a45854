"""Objective and greedy search: ordering, penalties, checkpoints, resume, determinism."""

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

import warpquad as wq
from warpquad.objective import FALL_PENALTY, objective_terms
from warpquad.reference import load_reference
from warpquad.search import SearchConfig, greedy_search

CFG = dict(gait="trot", iterations=3, population=4, seconds=1.0, seed=5, features_from=0.5)


def test_objective_terms_and_fall_penalty(dog):
    tr = wq.rollout(dog, "trot", 2.0, worlds=2, record_hz=0, features_from=1.0)
    ref = load_reference("trot")
    t = objective_terms(
        tr.features, ref, target_speed=2.0, fallen=np.array([False, True]), fall_time=np.array([-1.0, 0.5]), seconds=2.0
    )
    assert all(np.all(np.isfinite(v)) for v in t.values())
    assert t["f_obj"][1] == pytest.approx(FALL_PENALTY * 1.75)
    w = ref.weights
    expect = w["w_d"] * t["f_d"][0] + w["w_v"] * t["f_v"][0] + w["w_h"] * t["f_h"][0] + w["w_r"] * t["f_r"][0]
    assert t["f_obj"][0] == pytest.approx(expect)
    assert t["f_obj"][0] < t["f_obj"][1]
    # a later fall scores better than an earlier one
    t2 = objective_terms(
        tr.features, ref, target_speed=2.0, fallen=np.array([True, True]), fall_time=np.array([1.5, 0.5]), seconds=2.0
    )
    assert t2["f_obj"][0] < t2["f_obj"][1]


class _Stop(Exception):
    pass


def test_resume_ends_where_an_uninterrupted_run_would(dog, tmp_path):
    a = greedy_search(dog, SearchConfig(**CFG), out_dir=tmp_path / "a", threads=2)

    def stop_after_first(it, *args):
        if it == 0:
            raise _Stop

    with pytest.raises(_Stop):
        greedy_search(dog, SearchConfig(**CFG), out_dir=tmp_path / "b", threads=1, progress=stop_after_first)
    ck = json.loads((tmp_path / "b" / "checkpoint.json").read_text())
    assert ck["iteration"] == 0
    b = greedy_search(dog, SearchConfig(**CFG), out_dir=tmp_path / "b", resume=True, threads=2)
    assert np.array_equal(a["best"], b["best"])
    assert [h["best_f_obj"] for h in a["history"]] == [h["best_f_obj"] for h in b["history"]]
    hist = json.loads((tmp_path / "b" / "history.json").read_text())["iterations"]
    assert [h["iteration"] for h in hist] == [0, 1, 2]
    assert set(hist[0]) >= {"iteration", "best_f_obj", "f_d", "f_v", "f_h", "f_r", "evaluations", "seconds"}
    # best.toml is a parameter file `warpquad run --params` takes
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "warpquad",
            "run",
            "--gait",
            "trot",
            "--seconds",
            "0.5",
            "--params",
            str(tmp_path / "b" / "best.toml"),
            "--json",
        ],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert r.returncode == 0, r.stderr
    # resuming with other settings is refused
    with pytest.raises(wq.WarpquadError, match="other settings"):
        greedy_search(dog, SearchConfig(**dict(CFG, population=8)), out_dir=tmp_path / "b", resume=True)


def test_kill_9_then_resume(tmp_path):
    """A real kill -9 mid-run loses at most the iteration in flight."""
    out = tmp_path / "k"
    cmd = [
        sys.executable,
        "-m",
        "warpquad",
        "optimize",
        "--gait",
        "pace",
        "--iterations",
        "6",
        "--population",
        "4",
        "--seconds",
        "0.6",
        "--seed",
        "2",
        "--out",
        str(out),
    ]
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    ck = out / "checkpoint.json"
    t0 = time.time()
    while time.time() - t0 < 300:
        if ck.exists() and json.loads(ck.read_text())["iteration"] >= 1:
            break
        time.sleep(0.05)
    os.kill(p.pid, signal.SIGKILL)
    p.wait()
    done = json.loads(ck.read_text())["iteration"]
    assert done < 5
    r = subprocess.run(cmd + ["--resume"], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    assert json.loads(ck.read_text())["iteration"] == 5
    ref = subprocess.run(cmd[:-2] + ["--out", str(tmp_path / "ref")], capture_output=True, text=True, timeout=600)
    assert ref.returncode == 0
    assert (out / "best.toml").read_text() == (tmp_path / "ref" / "best.toml").read_text()
