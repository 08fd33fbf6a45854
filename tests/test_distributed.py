"""Ray (warpquad.distributed): a search on local actors writes the in-process best.toml
and history, an actor killed with its chunk in flight changes nothing, a driver killed
with -9 resumes, a push sweep's table is the same with and without --ray, an error in an
actor is its one-line error, actors running other code are refused, and --ray without
Ray installed is one line and exit 2.

One local cluster (4 logical CPUs) serves the whole file; the Ray tests skip when ray is
not installed (the `ray` extra), the missing-Ray test runs either way."""

import itertools
import json
import logging
import os
import re
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

import warpquad as wq
from warpquad import distributed
from warpquad.cases import CaseBatch, LocalRunner
from warpquad.cli import main
from warpquad.distributed import RayRunner, split
from warpquad.evaluate import TrialConfig
from warpquad.search import SearchConfig, optimize

try:
    import ray
except ImportError:  # the tests that need it skip
    ray = None

TINY = TrialConfig(starts=1, pushes=1, seconds=1.0, speed_window=0.3, settle=0.3, push_force=60.0)
CFG = SearchConfig(gait="trot", iterations=2, population=3, seed=3, trials=TINY)
WALL_KEYS = ("seconds", "wall_s")  # a history's timings: the only entries that may differ
# a push sweep small enough for a test: one phase, two forces per round, 40-N brackets
PUSH_ARGS = ["push", "--gait", "trot", "--no-compare", "--phases", "1", "--forces-per-round", "2"]
PUSH_ARGS += ["--max-force", "300", "--tol", "40", "--json"]


@pytest.fixture(scope="module")
def cluster():
    """A local Ray cluster for the file (RayRunner then uses it and leaves it running)."""
    if ray is None:
        pytest.skip("ray is not installed (pip install -e '.[ray]')")
    ray.init(address="local", num_cpus=4, include_dashboard=False, logging_level=logging.WARNING, log_to_driver=False)
    yield
    ray.shutdown()


@pytest.fixture(scope="module")
def in_process(dog, tmp_path_factory):
    """The reference: CFG's search in this process."""
    out = tmp_path_factory.mktemp("local")
    optimize(dog, CFG, out_dir=out, threads=1)
    return out


def _history(out):
    rows = json.loads((out / "history.json").read_text())["iterations"]
    return [{k: v for k, v in r.items() if k not in WALL_KEYS} for r in rows]


def _same_search(a, b):
    assert (a / "best.toml").read_text() == (b / "best.toml").read_text()
    assert _history(a) == _history(b)
    assert (a / "trials.json").read_text() == (b / "trials.json").read_text()


def test_split_is_contiguous_and_balanced():
    for n in range(1, 30):
        for k in range(1, 9):
            s = split(n, k)
            assert s[0][0] == 0 and s[-1][1] == n and len(s) == min(n, k)
            assert all(a[1] == b[0] for a, b in itertools.pairwise(s))
            sizes = [b - a for a, b in s]
            assert min(sizes) >= 1 and max(sizes) - min(sizes) <= 1


def test_search_on_two_actors_matches_in_process(dog, cluster, in_process, tmp_path):
    rr = RayRunner(dog, "trot", address="local", workers=2, threads=1)
    optimize(dog, CFG, out_dir=tmp_path, runner=rr)
    _same_search(in_process, tmp_path)
    # every batch really was split: the start point's 2 cases and 3 x 2 per iteration
    assert [s.chunks for s in rr.stats] == [2, 2, 2]
    assert all(s.retries == 0 and s.overhead_s >= 0 for s in rr.stats)


def test_actor_killed_mid_batch_loses_nothing(dog, cluster, in_process, tmp_path):
    rr = RayRunner(dog, "trot", address="local", workers=2, threads=1)
    killed = []

    def kill(actors):  # the first iteration's batch, right after its chunks went out
        if len(rr.stats) == 1 and not killed:
            killed.append(actors[0])
            ray.kill(actors[0])

    rr.after_submit = kill
    optimize(dog, CFG, out_dir=tmp_path, runner=rr)
    assert killed, "the kill hook never ran"
    assert [s.retries for s in rr.stats] == [0, 1, 0]
    assert rr.restarts == 1  # a replacement was started for the dead actor
    _same_search(in_process, tmp_path)


def test_the_only_actor_killed_its_chunk_runs_on_a_replacement(dog, cluster):
    g = wq.load_gait("trot")
    batch = CaseBatch.make(np.tile(g.params.default, (3, 1)), seconds=0.5, start_seed=[1, 2, 3], features_from=0.2)
    local = LocalRunner(dog, g, threads=1)
    try:
        want = local.run(batch)
    finally:
        local.close()
    rr = RayRunner(dog, g, address="local", workers=1)
    rr.after_submit = lambda actors: ray.kill(actors[0])
    try:
        got = rr.run(batch)
    finally:
        rr.close()
    assert rr.restarts == 1 and rr.stats[-1].retries == 1
    for k in ("fallen", "fall_time", "speed", "simulated_s"):
        np.testing.assert_array_equal(getattr(got, k), getattr(want, k))
    for k in want.features:
        np.testing.assert_array_equal(got.features[k], want.features[k])


def test_driver_killed_with_9_resumes_on_a_new_cluster(cluster, tmp_path):
    """kill -9 of an `optimize --ray local` driver mid-run; --resume on a fresh local
    cluster ends with the uninterrupted in-process best.toml and history."""
    cmd = [sys.executable, "-m", "warpquad", "optimize", "--gait", "pace", "--iterations", "5", "--population", "2"]
    cmd += ["--starts", "1", "--pushes", "1", "--seconds", "1.2", "--seed", "2"]
    ray_args = ["--ray", "local", "--ray-workers", "2"]
    out, ck = tmp_path / "k", tmp_path / "k" / "checkpoint.json"
    p = subprocess.Popen(cmd + ["--out", str(out)] + ray_args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    t0 = time.time()
    while not (ck.exists() and json.loads(ck.read_text())["iteration"] >= 1):
        assert p.poll() is None, "the search ended before it could be killed"
        assert time.time() - t0 < 120, "no checkpoint after 120 s"
        time.sleep(0.05)
    os.kill(p.pid, signal.SIGKILL)
    p.wait()
    assert json.loads(ck.read_text())["iteration"] < 4
    r = subprocess.run(cmd + ["--out", str(out), "--resume"] + ray_args, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    ref = subprocess.run(cmd + ["--out", str(tmp_path / "ref")], capture_output=True, text=True, timeout=300)
    assert ref.returncode == 0, ref.stderr
    assert json.loads(ck.read_text())["iteration"] == 4
    _same_search(tmp_path / "ref", out)


def test_push_sweep_table_is_the_same_with_ray(cluster, capsys):
    assert main(PUSH_ARGS) == 0
    here = json.loads(capsys.readouterr().out)
    assert main(PUSH_ARGS + ["--ray", "local", "--ray-workers", "3"]) == 0
    cap = capsys.readouterr()
    there = json.loads(cap.out)
    # every round ran on Ray (the gait's runner shares the actors and the stats)
    assert re.search(r"^ray: [1-9]\d* batches, overhead .* 0 chunks re-run", cap.err, re.M), cap.err
    forces = [p["max_force"] for p in here["pushes"]]
    assert len(set(forces)) > 2 and min(forces) > 0  # a table worth comparing: not all zeros or all censored
    assert here["pushes"] == there["pushes"] and here["min_force"] == there["min_force"]
    assert here["rollouts"] == there["rollouts"]


def test_an_error_in_an_actor_is_the_one_line_error(dog, cluster):
    g = wq.load_gait("trot")
    rr = RayRunner(dog, g, address="local", workers=1)
    try:
        with pytest.raises(wq.ShapeError, match=r"^params: expected shape"):
            rr.run(CaseBatch.make(np.zeros((2, g.params.size - 1)), seconds=0.05))  # one parameter short
    finally:
        rr.close()


def test_an_actor_with_other_code_is_refused(dog, cluster, monkeypatch):
    real = distributed.environment()
    monkeypatch.setattr(distributed, "environment", lambda: dict(real, code="0" * 16))
    with pytest.raises(wq.WarpquadError, match="not the driver's software"):
        RayRunner(dog, "trot", address="local", workers=1)


@pytest.mark.parametrize(
    "argv",
    [
        ["optimize", "--gait", "trot", "--iterations", "1"],
        ["sensitivity", "--gait", "trot", "--steps", "1"],
        ["push", "--gait", "trot"],
        ["bench", "push", "--gaits", "trot"],
    ],
    ids=["optimize", "sensitivity", "push", "bench-push"],
)
def test_ray_flag_without_ray_is_one_line_and_exit_2(argv, monkeypatch, capsys, tmp_path):
    monkeypatch.setitem(sys.modules, "ray", None)  # `import ray` now fails
    monkeypatch.chdir(tmp_path)  # nothing may be written, but if it were: not in the repository
    assert main(argv + ["--ray", "local"]) == 2
    out = capsys.readouterr()
    assert out.err.splitlines() == ['warpquad: --ray needs Ray (the "ray" extra): pip install "warpquad[ray]"']
    assert out.out == ""
    assert not any(tmp_path.iterdir())
