"""Objective, robust evaluation and searches: the fall penalty, feasibility-first ranking,
slot independence, the fallen-world saving, checkpoints, resume (also to more
iterations), kill -9, CMA-ES, determinism."""

import json
import os
import signal
import subprocess
import sys
import time
from dataclasses import replace

import numpy as np
import pytest

import warpquad as wq
from warpquad.cases import CaseBatch, LocalRunner
from warpquad.evaluate import INFEASIBLE, Evaluator, TrialConfig, TrialSet, rank_key
from warpquad.objective import FALL_PENALTY, objective_terms
from warpquad.reference import load_reference
from warpquad.search import SearchConfig, optimize

TINY = TrialConfig(starts=2, pushes=1, seconds=1.5, speed_window=0.5, settle=0.5, push_force=40.0)
CFG = dict(gait="trot", iterations=3, population=3, seed=5, trials=TINY)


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
    t2 = objective_terms(
        tr.features, ref, target_speed=2.0, fallen=np.array([True, True]), fall_time=np.array([1.5, 0.5]), seconds=2.0
    )
    assert t2["f_obj"][0] < t2["f_obj"][1]  # a later fall scores better than an earlier one


def _collapse(g, vec):
    """A controller that falls within a second: every parameter at its lower bound."""
    return g.params.lower.copy()


def test_feasibility_ranks_first(dog):
    """A feasible candidate beats every infeasible one whatever their f_obj; infeasible
    ones are ordered by how far they miss (a fall is worse than a speed miss)."""
    g = wq.load_gait("trot")
    ev = Evaluator(dog, g, TrialConfig(starts=2, pushes=0, seconds=3.0, speed_window=1.0, speed_tol=0.5), threads=2)
    slow = g.params.default.copy()
    slow[g.params.index("vf_kv")] = 0.0  # no speed drive: slow, but standing
    try:
        sc = ev(np.stack([g.params.default, _collapse(g, g.params.default), slow]))
    finally:
        ev.close()
    assert sc.feasible[0] and not sc.feasible[1] and sc.falls[1] == 2
    assert sc.score[0] == sc.f_obj[0] and sc.score[1] > INFEASIBLE
    keys = sorted(range(3), key=lambda i: rank_key(sc.score[i]))
    assert keys[0] == 0 and keys[-1] == 1
    assert sc.violation[1] > sc.violation[2] >= 0.0


def test_a_candidate_scores_the_same_in_any_slot(dog):
    """The same candidate in two different slots (and batches) scores bit-identically."""
    g = wq.load_gait("pace")
    ev = Evaluator(dog, g, TINY, threads=2)
    rng = np.random.default_rng(1)
    other = g.params.clip(
        g.params.default + rng.normal(0, 0.02, (3, g.params.size)) * (g.params.upper - g.params.lower)
    )
    c = g.params.default
    try:
        a = ev(np.stack([c, other[0], other[1]]))
        b = ev(np.stack([other[2], other[1], c]))
    finally:
        ev.close()
    for k in ("score", "f_obj", "f_d", "f_h", "violation"):
        assert getattr(a, k)[0] == getattr(b, k)[2], k


def test_fallen_worlds_stop_costing(dog):
    """Half the cases collapse at once: they stop, so the batch simulates about half."""
    g = wq.load_gait("trot")
    P = np.stack([g.params.default, _collapse(g, g.params.default)] * 4)
    batch = CaseBatch.make(P, seconds=3.0, start_seed=np.arange(8))
    r = LocalRunner(dog, g, threads=2)
    try:
        res = r.run(batch)
        r.stop_fallen = False
        res_on = r.run(batch)
    finally:
        r.close()
    assert res.fallen[1::2].all() and not res.fallen[::2].any()
    assert res.simulated_s[1::2].max() < 1.5 and np.allclose(res.simulated_s[::2], 3.0)
    assert res.simulated_s.sum() < 0.75 * res_on.simulated_s.sum()
    np.testing.assert_array_equal(res.fall_time, res_on.fall_time)  # stopping changes no verdict


def test_push_floor_scales_only_the_forces(dog):
    """push_floor: pushed trials draw their force from [floor, 1] x the level; the other
    draws (starts, directions, links, phases) stay what they were, and 1 pushes every
    trial at the level."""
    g = wq.load_gait("trot")
    cfg = replace(TINY, pushes=6)
    half, full = Evaluator(dog, g, cfg).trials, Evaluator(dog, g, replace(cfg, push_floor=1.0)).trials
    for k in ("start_seed", "push_link", "push_phase", "push_dir"):
        np.testing.assert_array_equal(getattr(half, k), getattr(full, k))
    pushed = half.pushed
    assert np.all((half.push_magnitude[pushed] >= 20.0) & (half.push_magnitude[pushed] <= 40.0))
    assert len(np.unique(half.push_magnitude[pushed])) == 6
    np.testing.assert_allclose(full.push_magnitude[pushed], 40.0)
    with pytest.raises(wq.WarpquadError, match="push_floor"):
        replace(cfg, push_floor=1.5).check()


def test_skill_trials_from_several_starts(dog):
    """skills "name:K" runs that skill trial from K starts: the first is the one without
    ":K" (the other trials' draws unchanged), the others are further starts of the same
    trial; K must be a whole number >= 1."""
    g = wq.load_gait("trot")
    one = Evaluator(dog, g, replace(TINY, skills="slope up,rough")).trials
    many = Evaluator(dog, g, replace(TINY, skills="slope up,rough:3")).trials
    assert many.n == one.n + 2
    np.testing.assert_array_equal(many.start_seed[: one.n], one.start_seed)
    assert many.kind[one.n :] == ["skill rough"] * 2 and many.kind[: one.n] == one.kind
    assert len(set(many.start_seed[many.skill][1:].tolist())) == 3  # three rough starts
    assert [t is not None for t in many.terrain[one.n :]] == [True, True]
    for bad in ("rough:0", "rough:x", "rough:"):
        with pytest.raises(wq.WarpquadError, match="starts must be a whole number"):
            replace(TINY, skills=bad).check()


def test_sweep_trials_are_the_sweeps_pushes_appended(dog):
    """sweep_phases adds the push sweep's 8 pushes at the full level per phase, after the
    drawn trials, which stay what they were; a candidate that falls to them is infeasible."""
    from warpquad.robustness import DIRECTIONS, LEG_FRAMES, PUSHES

    g = wq.load_gait("trot")
    plain = Evaluator(dog, g, TINY).trials
    tr = Evaluator(dog, g, replace(TINY, sweep_phases=2)).trials
    n0 = plain.n
    assert tr.n == n0 + 16
    for k in ("start_seed", "push_force", "push_link", "push_phase"):
        np.testing.assert_array_equal(getattr(tr, k)[:n0], getattr(plain, k))
    rows = tr.describe()[n0:]
    assert [r["kind"] for r in rows[:8]] == [f"sweep {lf}/{d}" for lf, d in PUSHES]
    assert [r["phase"] for r in rows] == [0.0] * 8 + [0.5] * 8
    assert all(r["force_n"] == 40.0 for r in rows)
    for r, k in zip(rows, range(n0, tr.n)):
        lf, d = PUSHES[(k - n0) % 8]
        assert r["link"] == LEG_FRAMES[lf]
        np.testing.assert_allclose(tr.push_force[k], np.array(DIRECTIONS[d]) * 40.0)
    # sweep_force sets the sweep trials' force alone: the drawn pushes keep the level's
    own = Evaluator(dog, g, replace(TINY, sweep_phases=2, sweep_force=25.0)).trials
    np.testing.assert_array_equal(own.push_force[:n0], plain.push_force)
    assert [r["force_n"] for r in own.describe()[n0:]] == [25.0] * 16
    with pytest.raises(wq.WarpquadError, match="sweep_force"):
        replace(TINY, sweep_force=-1.0).check()
    hard = TrialConfig(starts=1, pushes=0, seconds=3.0, speed_window=1.0, settle=0.5, speed_tol=0.5, push_force=3000.0)
    ev = Evaluator(dog, g, replace(hard, sweep_phases=1), threads=2)
    try:
        sc = ev(g.params.default[None])
    finally:
        ev.close()
    assert not sc.feasible[0] and sc.falls[0] >= 1  # 3 kN for 0.2 s topples it


def test_sweep_rungs_run_the_ladder_below(dog):
    """sweep_rungs K: the sweep trials also at the K - 1 forces below the sweep force, on
    the push sweep's ladder (SweepConfig.tol apart), appended after the first rung's, which
    stay what they were (draws, forces, kinds), as do the drawn trials; rungs that would
    reach 0 N, or K < 1, are refused."""
    from warpquad.robustness import PUSHES, SweepConfig

    g = wq.load_gait("trot")
    one = TrialSet(dog, g, replace(TINY, sweep_phases=2, sweep_force=25.0))
    three = TrialSet(dog, g, replace(TINY, sweep_phases=2, sweep_force=25.0, sweep_rungs=3))
    assert three.n == one.n + 32
    for k in ("start_seed", "push_force", "push_link", "push_phase"):
        np.testing.assert_array_equal(getattr(three, k)[: one.n], getattr(one, k))
    rows = three.describe()[one.n :]
    tol = SweepConfig.tol
    assert [r["force_n"] for r in rows] == [25.0 - tol] * 16 + [25.0 - 2 * tol] * 16
    assert [r["kind"] for r in rows[:8]] == [f"sweep {lf}/{d} at {25.0 - tol:g} N" for lf, d in PUSHES]
    assert [r["phase"] for r in rows[:16]] == [0.0] * 8 + [0.5] * 8
    base = one.describe()[one.n - 16 :]
    assert [(r["link"], r["direction_deg"]) for r in rows[:16]] == [(r["link"], r["direction_deg"]) for r in base]
    with pytest.raises(wq.WarpquadError, match="sweep_rungs"):
        replace(TINY, sweep_rungs=0).check()
    with pytest.raises(wq.WarpquadError, match="below 0"):
        TrialSet(dog, g, replace(TINY, sweep_phases=1, sweep_force=10.0, sweep_rungs=3))


def test_skill_trials_constrain_but_do_not_score(dog):
    """skills appends the gait's skill trials (turns, slopes) after the drawn ones, which
    stay what they were; f_obj is still the straight trials'; a candidate is feasible only
    where each skill trial passes as warpquad.skills judges it; the evaluator's wall time
    stays a number over calls (a turn's schedule once overwrote the runner's clock)."""
    from warpquad.skills import PATH_SPEED_TOL, TURN_TOL

    g = wq.load_gait("trot")
    base = replace(TINY, seconds=5.5, speed_window=1.0, settle=1.0, speed_tol=0.5)
    cands = np.stack([g.params.default, g.params.default])
    cands[1, g.params.index("sfp")] = g.params.lower[g.params.index("sfp")]
    plain = Evaluator(dog, g, base, threads=2)
    ev = Evaluator(dog, g, replace(base, skills="turn, slope"), threads=2)
    try:
        tr = ev.trials
        n0 = plain.trials.n
        assert [r["kind"] for r in tr.describe()[n0:]] == [
            "skill turn left",
            "skill turn right",
            "skill slope up",
            "skill slope down",
        ]
        np.testing.assert_array_equal(tr.start_seed[:n0], plain.trials.start_seed)
        np.testing.assert_allclose(tr.turn_rate[n0:], np.radians([45.0, -45.0, 0.0, 0.0]))
        s0, s = plain(cands), ev(cands)
        ev(cands[:1])
        assert isinstance(ev.wall_s, float)
        np.testing.assert_allclose(s.f_obj, s0.f_obj)  # the skill trials do not score
        res, m = s.results, len(cands)
        turn = tr.turn_rate[n0 : n0 + 2, None]
        yaw = res.yaw_rate.reshape(tr.n, m)[n0 : n0 + 2]
        path = res.path_speed.reshape(tr.n, m)[n0 : n0 + 2]
        turns_ok = (np.abs(yaw / turn - 1) <= TURN_TOL) & (np.abs(path / g.target_speed - 1) <= PATH_SPEED_TOL)
        skills_ok = ~res.fallen.reshape(tr.n, m)[n0:].any(axis=0) & turns_ok.all(axis=0)
        np.testing.assert_array_equal(s.feasible, s0.feasible & skills_ok)
    finally:
        plain.close()
        ev.close()
    with pytest.raises(wq.WarpquadError, match="unknown kind or trial 'tunr'"):
        replace(base, skills="tunr").check()
    one = Evaluator(dog, g, replace(base, skills="slope up,turn right")).trials
    assert [r["kind"] for r in one.describe()[n0:]] == ["skill turn right", "skill slope up"]
    with pytest.raises(wq.WarpquadError, match="seconds must exceed 5"):
        replace(TINY, skills="turn").check()


def test_step_trials_meet_the_sweeps_edges(dog):
    """step_up / step_down append a step at each of the step sweep's edge positions (of the
    hand-set, the same for every candidate) after every other trial, which stay what they
    were; they do not score f_obj, and a candidate that falls at one is infeasible."""
    from warpquad.robustness import step_edges

    g = wq.load_gait("trot")
    base = replace(TINY, seconds=3.0, speed_window=0.5, settle=0.5, speed_tol=0.9, pushes=0, starts=1)
    plain = Evaluator(dog, g, replace(base, skills="rough"), threads=2)
    ev = Evaluator(dog, g, replace(base, skills="rough", step_up=0.3, step_down=0.02, step_offsets=2), threads=2)
    try:
        tr, n0 = ev.trials, plain.trials.n
        assert tr.n == n0 + 4 and tr.stepped[n0:].all() and not tr.stepped[:n0].any()
        np.testing.assert_array_equal(tr.start_seed[:n0], plain.trials.start_seed)
        assert tr.terrain[:n0] == plain.trials.terrain
        edges, _ = step_edges(dog, g, None, base.settle, 2)
        assert [(t.kind, t.step_height) for t in tr.terrain[n0:]] == [("step", 0.3)] * 2 + [("step", -0.02)] * 2
        np.testing.assert_allclose([t.step_x for t in tr.terrain[n0:]], np.tile(edges, 2))
        assert tr.describe()[n0]["kind"] == f"step up 30 cm at {edges[0]:.2f} m"
        cand = g.params.default[None]
        s0, s = plain(cand), ev(cand)
        np.testing.assert_allclose(s.f_obj, s0.f_obj)  # the step trials do not score
        fell = s.results.fallen.reshape(tr.n, 1)[n0:, 0]
        assert fell[:2].all()  # a 30-cm wall across the path trips it
        assert s.violation[0] > s0.violation[0] and not s.feasible[0]
    finally:
        plain.close()
        ev.close()
    for k, v in (("step_down", -0.1), ("step_up", float("nan")), ("step_offsets", 0)):
        with pytest.raises(wq.WarpquadError, match=k):
            replace(TINY, **{k: v}).check()


def test_exact_sweep_trials_start_as_the_sweeps_do(dog):
    """sweep_start "exact": the sweep and step trials start unperturbed, the steps run at
    every rung of STEP_HEIGHTS up to the height asked, and each candidate meets the edges
    the step sweep places for it (its own stride and pelvis); the drawn trials stay what
    they were."""
    from warpquad.robustness import step_edges

    g = wq.load_gait("trot")
    base = replace(TINY, seconds=2.0, speed_window=0.5, settle=0.5, speed_tol=0.9, pushes=1, starts=1)
    base = replace(base, sweep_phases=1, step_up=0.03, step_down=0.05, step_offsets=2)
    seeded = TrialSet(dog, g, base)
    tr = TrialSet(dog, g, replace(base, sweep_start="exact"))
    # up 2 and 3 cm, down 2, 4 and 5 cm, against 3 cm up and 5 cm down alone, at 2 edges each
    heights = [0.02, 0.03, -0.02, -0.04, -0.05]
    assert tr.n == seeded.n + 6
    np.testing.assert_array_equal(tr.start_seed[:2], seeded.start_seed[:2])  # the drawn trials
    assert (tr.start_seed[2:] == -1).all() and (seeded.start_seed[2:] >= 0).all()
    steps = np.flatnonzero(tr.stepped)
    assert [tr.terrain[k].step_height for k in steps] == [h for h in heights for _ in range(2)]
    assert tr.describe()[-1]["kind"] == "step down 5 cm at edge 2 of 2"
    P = g.params.default
    i = g.params.index("stride_period")
    cands = np.stack([P, P])
    cands[1, i] = P[i] * 1.1  # a longer stride: edges further apart
    b = tr.batch(cands, features_from=1.0)
    edges = [step_edges(dog, g, cands[c], base.settle, 2)[0] for c in range(2)]
    assert not np.array_equal(edges[0], edges[1])  # so the check below tells them apart
    for c in range(2):
        got = [(b.terrain[k * 2 + c].step_x, b.terrain[k * 2 + c].step_height) for k in steps]
        assert got == [(float(edges[c][j]), h) for h in heights for j in range(2)]
    # the edge probes are counted, one of `settle` s per candidate (seeded mode: none)
    assert (tr.probes_per_candidate, tr.probes_run, tr.probe_sim_s) == (1, 2, 2 * base.settle)
    seeded.batch(cands, features_from=1.0)
    assert (seeded.probes_per_candidate, seeded.probes_run) == (0, 0)
    with pytest.raises(wq.WarpquadError, match="sweep_start"):
        replace(TINY, sweep_start="unperturbed").check()


def test_step_ladder():
    """The exact step trials' heights: every rung of STEP_HEIGHTS below each height asked,
    then the height itself (on a rung or not); seeded: the heights alone."""
    exact = TrialConfig(step_up=0.05, step_down=0.01, sweep_start="exact")
    assert exact.step_ladder() == (0.02, 0.04, 0.05, -0.01)
    assert replace(exact, step_up=0.03, step_down=0.0).step_ladder() == (0.02, 0.03)
    assert replace(exact, sweep_start="seeded").step_ladder() == (0.05, -0.01)


def test_resume_accepts_a_checkpoint_older_than_a_setting(dog, tmp_path):
    """A checkpoint written before a trial setting existed resumes when that setting is at
    its default (it is the same search), and is refused when it is not."""
    optimize(dog, SearchConfig(**dict(CFG, iterations=1)), out_dir=tmp_path, threads=2)
    ck_path = tmp_path / "checkpoint.json"
    ck = json.loads(ck_path.read_text())
    del ck["config"]["trials"]["sweep_phases"]
    ck_path.write_text(json.dumps(ck))
    r = optimize(dog, SearchConfig(**dict(CFG, iterations=2)), out_dir=tmp_path, resume=True, threads=2)
    assert len(r["history"]) == 2
    ck["config"]["trials"]["from_the_future"] = 1
    ck_path.write_text(json.dumps(ck))
    unknown = r"checkpoint\.json: search settings: trials\.from_the_future: unknown setting"
    with pytest.raises(wq.WarpquadError, match=unknown):
        optimize(dog, SearchConfig(**dict(CFG, iterations=3)), out_dir=tmp_path, resume=True)
    del ck["config"]["trials"]["from_the_future"]
    ck_path.write_text(json.dumps(ck))
    other = replace(TINY, sweep_phases=1)
    with pytest.raises(wq.WarpquadError, match="other settings"):
        optimize(dog, SearchConfig(**dict(CFG, iterations=3, trials=other)), out_dir=tmp_path, resume=True)


class _Stop(Exception):
    pass


def test_resume_extends_to_the_uninterrupted_run(dog, tmp_path):
    """3 iterations, then --resume to 5: the same best and history as 5 straight; other
    changed settings are refused."""
    five = optimize(dog, SearchConfig(**dict(CFG, iterations=5)), out_dir=tmp_path / "a", threads=2)
    assert five["probes"] == 0  # no exact step trials, no edge probes
    optimize(dog, SearchConfig(**CFG), out_dir=tmp_path / "b", threads=1)

    def stop_after_first(it, *args):
        if it == 3:
            raise _Stop

    with pytest.raises(_Stop):
        optimize(
            dog,
            SearchConfig(**dict(CFG, iterations=5)),
            out_dir=tmp_path / "b",
            resume=True,
            threads=2,
            progress=stop_after_first,
        )
    # stopped after 4 iterations: resuming to 4 finishes it as a 4-iteration run, to 3 is refused
    four = optimize(dog, SearchConfig(**dict(CFG, iterations=4)), out_dir=tmp_path / "b", resume=True, threads=2)
    assert [h["best_score"] for h in four["history"]] == [h["best_score"] for h in five["history"][:4]]
    assert json.loads((tmp_path / "b" / "checkpoint.json").read_text())["config"]["iterations"] == 4
    with pytest.raises(wq.WarpquadError, match="fewer than the 4 done"):
        optimize(dog, SearchConfig(**dict(CFG, iterations=3)), out_dir=tmp_path / "b", resume=True)
    b = optimize(dog, SearchConfig(**dict(CFG, iterations=5)), out_dir=tmp_path / "b", resume=True, threads=2)
    assert np.array_equal(five["best"], b["best"])
    assert [h["best_score"] for h in five["history"]] == [h["best_score"] for h in b["history"]]
    assert (tmp_path / "a" / "best.toml").read_text() == (tmp_path / "b" / "best.toml").read_text()
    hist = json.loads((tmp_path / "b" / "history.json").read_text())["iterations"]
    assert [h["iteration"] for h in hist] == [0, 1, 2, 3, 4]
    with pytest.raises(wq.WarpquadError, match="other settings"):
        optimize(dog, SearchConfig(**dict(CFG, population=4)), out_dir=tmp_path / "b", resume=True)


def test_exact_search_counts_its_edge_probes(dog, tmp_path):
    """Exact step trials probe each candidate's edges (one rollout of `settle` s): the
    result counts them beside the cases, one per candidate evaluated (the start point's
    included), resumed or not, and its simulated time includes them."""
    trials = replace(TINY, step_down=0.02, step_offsets=1, sweep_start="exact")
    cfg = dict(CFG, iterations=1, population=2, trials=trials)
    r = optimize(dog, SearchConfig(**cfg), out_dir=tmp_path, threads=2)
    n = TrialSet(dog, wq.load_gait("trot"), trials).n
    assert (r["probes"], r["cases"]) == (3, 3 * n)
    assert r["simulated_s"] <= 3 * (n * trials.seconds + trials.settle) + 1e-9
    assert r["simulated_s"] > 3 * trials.settle
    r = optimize(dog, SearchConfig(**dict(cfg, iterations=2)), out_dir=tmp_path, resume=True, threads=2)
    assert (r["probes"], r["cases"]) == (5, 5 * n)


def test_cma_es_on_a_tiny_budget(dog, tmp_path):
    """--method cma: runs, checkpoints its state, resumes bit-identically, and its best is
    never worse than the start point."""
    cfg = SearchConfig(**dict(CFG, method="cma", population=3, iterations=3))
    a = optimize(dog, cfg, out_dir=tmp_path / "a", threads=2)
    optimize(
        dog, SearchConfig(**dict(CFG, method="cma", population=3, iterations=2)), out_dir=tmp_path / "b", threads=2
    )
    b = optimize(dog, cfg, out_dir=tmp_path / "b", resume=True, threads=2)
    assert np.array_equal(a["best"], b["best"])
    assert "cma_state" in json.loads((tmp_path / "b" / "checkpoint.json").read_text())
    assert a["history"][-1]["best_score"] <= a["history"][0]["best_score"]
    assert a["cases"] == 3 * 3 * 3 + 3  # the start point, then population x trials per iteration
    assert b["cases"] == a["cases"]  # a resumed search counts its earlier runs' cases too


def test_kill_9_then_resume(tmp_path):
    """A real kill -9 mid-run loses at most the iteration in flight; the resumed run's
    best.toml equals an uninterrupted run's."""
    out = tmp_path / "k"
    cmd = [
        sys.executable,
        "-m",
        "warpquad",
        "optimize",
        "--gait",
        "pace",
        "--iterations",
        "5",
        "--population",
        "2",
        "--starts",
        "1",
        "--pushes",
        "1",
        "--seconds",
        "1.2",
        "--seed",
        "2",
        "--out",
        str(out),
    ]
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    ck = out / "checkpoint.json"
    t0 = time.time()
    while time.time() - t0 < 300:
        assert p.poll() is None, "the search ended before it could be killed"
        try:
            if ck.exists() and json.loads(ck.read_text())["iteration"] >= 1:
                break
        except json.JSONDecodeError:  # never: the checkpoint is written atomically
            raise
        time.sleep(0.05)
    os.kill(p.pid, signal.SIGKILL)
    p.wait()
    assert json.loads(ck.read_text())["iteration"] < 4
    r = subprocess.run(cmd + ["--resume"], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    assert json.loads(ck.read_text())["iteration"] == 4
    ref = subprocess.run(cmd[:-2] + ["--out", str(tmp_path / "ref")], capture_output=True, text=True, timeout=600)
    assert ref.returncode == 0
    assert (out / "best.toml").read_text() == (tmp_path / "ref" / "best.toml").read_text()
    # best.toml is a parameter file `warpquad run --params` takes
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "warpquad",
            "run",
            "--gait",
            "pace",
            "--seconds",
            "0.5",
            "--params",
            str(out / "best.toml"),
            "--json",
        ],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert r.returncode == 0, r.stderr


def test_sweep_start_reaches_the_trial_config():
    """`--sweep-start` on the command line is the TrialConfig's sweep_start (default seeded),
    and a bad value is refused by the parser (exit 2)."""
    from warpquad.cli import build_parser
    from warpquad.cli.search import trial_config

    p = build_parser()
    base = ["optimize", "--gait", "walk", "--step-down", "0.04"]
    assert trial_config(p.parse_args(base)).sweep_start == "seeded"
    cfg = trial_config(p.parse_args([*base, "--sweep-start", "exact"]))
    assert cfg.sweep_start == "exact" and cfg.step_ladder() == (-0.02, -0.04)
    with pytest.raises(SystemExit) as e:
        p.parse_args([*base, "--sweep-start", "unperturbed"])
    assert e.value.code == 2


def test_skill_trials_at_their_own_horizon(dog):
    """TrialConfig.skill_seconds: the skill trials run in a batch of their own, that long,
    and a turn is judged over its second half at that horizon (as warpquad.skills judges
    the bench's); every other trial's case is the one of the config without it, bit for
    bit, and so is f_obj (the style trials). Too short a horizon for a turn is refused."""
    g = wq.load_gait("trot")
    base = TrialConfig(
        starts=1, pushes=1, seconds=5.5, speed_window=1.0, settle=1.0, push_force=40.0, skills="turn left"
    )
    longer = replace(base, skill_seconds=7.0)
    cands = np.tile(g.params.default, (2, 1))
    cands[1, g.params.index("vf_kv")] *= 0.9
    a, b = Evaluator(dog, g, base)(cands), Evaluator(dog, g, longer)(cands)
    skill = np.repeat(TrialSet(dog, g, longer).skill, len(cands))  # trial-major cases
    assert skill.sum() == 2 and not a.results.fallen.any() and not b.results.fallen.any()
    assert np.allclose(a.results.simulated_s, 5.5) and np.allclose(b.results.simulated_s[skill], 7.0)
    assert np.allclose(b.results.simulated_s[~skill], 5.5)
    for k in ("fall_time", "speed", "path_speed", "yaw_rate"):
        assert np.array_equal(getattr(a.results, k)[~skill], getattr(b.results, k)[~skill]), k
    assert np.array_equal(a.f_obj, b.f_obj)
    # the turn's window moved (4.75-5.5 s -> 5.5-7 s): its measured heading rate with it
    assert not np.array_equal(a.results.yaw_rate[skill], b.results.yaw_rate[skill])
    with pytest.raises(wq.WarpquadError, match="skill_seconds"):
        replace(base, skill_seconds=4.5).check()
