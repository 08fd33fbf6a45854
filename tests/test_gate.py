"""The optimization gate's verdict (benchmarks/optimization.py): every measure of issue 11,
the skill trials included, and the rebuilt search best of a result whose out/ is gone."""

import json

import numpy as np
import pytest

import warpquad as wq


@pytest.fixture
def opt(script):
    return script("benchmarks/optimization.py")


HAND = {
    "fallen_worlds": 0,
    "speed_error": 0.02,
    "pushes": 0.9,
    "weakest_push_n": 80.0,
    "f_obj": 50.0,
    "skills": {"turn left": 12, "turn right": 11, "rough": 4},
}


def test_every_measure_and_each_skill_trial_must_hold(opt):
    better = {**HAND, "f_obj": 40.0, "skills": {"turn left": 12, "turn right": 12, "rough": 4}}
    v = opt.compare_measures(HAND, better)
    assert v["all"] and v["skills"]
    # more skill passes in total, but one trial from fewer starts: not every measure
    traded = {**better, "skills": {"turn left": 12, "turn right": 10, "rough": 9}}
    v = opt.compare_measures(HAND, traded)
    assert not v["skills"] and not v["all"] and v["f_obj"]
    assert not opt.compare_measures(HAND, {**better, "skills": {"turn left": 12, "rough": 4}})["all"]  # a trial missing
    for k, worse in (("fallen_worlds", 1), ("pushes", 0.89), ("weakest_push_n", 79.0), ("f_obj", 50.0)):
        assert not opt.compare_measures(HAND, {**better, k: worse})["all"], k
    # a row without skill figures (older results) is judged on the rest
    assert "skills" not in opt.compare_measures({**HAND, "skills": None}, better)
    row = {"skills": {"starts": 12, "hand_set": HAND["skills"], "optimized": traded["skills"]}}
    assert opt.skills_cell(row) == "27 / 31 of 36; fewer: turn right"


def test_steps_up_and_down_must_each_hold(opt):
    """The step sweep's highest steps [m]: a point that climbs higher but descends less
    than the hand-set misses the measure, as the optimized trot along its search line did
    (alpha 1: up 8 / down 5 cm against the hand-set's 10 / 6)."""
    hand = {**HAND, "steps": {"up": 0.10, "down": 0.06}}
    better = {**hand, "f_obj": 40.0}
    assert opt.compare_measures(hand, {**better, "steps": {"up": 0.10, "down": 0.08}})["all"]
    traded = {**better, "steps": {"up": 0.12, "down": 0.05}}
    v = opt.compare_measures(hand, traded)
    assert not v["steps"] and not v["all"] and v["f_obj"]
    # what it misses by: each direction's shortfall relative to the hand-set's height
    assert opt.shortfall(hand, traded) == pytest.approx(0.01 / 0.06)
    lost_both = {**better, "steps": {"up": 0.08, "down": 0.05}}
    assert opt.shortfall(hand, lost_both) == pytest.approx(0.02 / 0.10 + 0.01 / 0.06)
    # a hand-set that passes no step down: the shortfall is scaled by the lowest step tried
    low = {**hand, "steps": {"up": 0.10, "down": 0.0}}
    assert opt.compare_measures(low, {**better, "steps": {"up": 0.10, "down": 0.0}})["steps"]
    # a row without step figures (older results) is judged on the rest
    assert "steps" not in opt.compare_measures(HAND, better)
    row = {"steps": {"hand_set": hand["steps"], "optimized": traded["steps"]}}
    assert opt.steps_cell(row) == "up 10 / 12, down 6 / 5"


def test_fallback_ships_the_point_that_misses_fewest_by_least(opt):
    better = {**HAND, "f_obj": 40.0}

    def row(alpha, **worse):
        m = {**better, **worse}
        v = opt.compare_measures(HAND, m)
        return {"alpha": alpha, **m, "missed": [k for k, x in v.items() if k != "all" and not x]}

    lost_turn = {"turn left": 0, "turn right": 11, "rough": 4}  # the left turn lost in every start
    one_start = {"turn left": 11, "turn right": 11, "rough": 4}  # one start of it
    rows = [
        {"alpha": 0.0, **HAND},
        row(1.0, pushes=0.85, weakest_push_n=77.0),  # two misses
        row(0.75, skills=lost_turn),
        row(0.5, skills=one_start),
        row(0.25, skills=one_start),
    ]
    assert opt.shortfall(HAND, rows[2]) == pytest.approx(1.0)
    assert opt.shortfall(HAND, rows[3]) == pytest.approx(1 / 12)
    assert opt.shortfall(HAND, better) == 0.0
    # one miss beats two; of the one-miss points the smaller shortfall; then the larger alpha
    assert opt.fallback_alpha(rows) == 0.5
    assert opt.fallback_alpha(rows[:3]) == 0.75
    # a point refused by the confirmation alone misses by the starts it lost there: 15 of
    # 384 rough starts is more than one start of 12 on the gate's draw
    n = opt.GATE_CONFIRM_STARTS
    ref = {"alpha": 0.0, **HAND, "confirm_skills": {"rough": n}}
    refused = {**row(0.75), "confirm_skills": {"rough": n - 15}, "missed": ["confirm_skills"]}
    assert opt.shortfall(ref, refused) == pytest.approx(15 / n)
    assert opt.fallback_alpha([ref, refused, row(0.5, skills=one_start)]) == 0.75
    refused["confirm_skills"] = {"rough": n - 40}
    assert opt.fallback_alpha([ref, refused, row(0.5, skills=one_start)]) == 0.5


def test_rebuilt_best_undoes_the_gate_alpha(tmp_path, opt):
    g = wq.load_gait("pace")
    from warpquad.control.gait import gaits_dir, load_params_file

    shipped = load_params_file(gaits_dir() / "optimized" / "pace.toml", g)
    row = {"gait": "pace", "gate": {"alpha": 0.5}, "command": "c", "settings": {}, "search_wall_s": 1.0, "cases": 3}
    (tmp_path / "optimization.json").write_text(json.dumps({"gaits": [row]}))
    best, src = opt.reconstructed_best(g, tmp_path)
    h = g.params.default
    inside = (best > g.params.lower) & (best < g.params.upper)
    np.testing.assert_allclose((h + 0.5 * (best - h))[inside], shipped[inside], atol=1e-12)
    assert np.all(best >= g.params.lower) and np.all(best <= g.params.upper)
    assert src["row"] is not None and "alpha 0.5" in src["how"]


def test_skip_search_refuses_to_rebuild_another_search(tmp_path, opt, monkeypatch, capsys):
    """--skip-search with no search output rebuilds only the search the row records: a row
    of a search with other options (SEARCH_OPTIONS changed since) is refused in one line,
    exit 2, and nothing is written."""
    monkeypatch.setattr(opt, "ROOT", tmp_path)  # no out/ there
    row = {"gait": "pace", "gate": {"alpha": 0.5}, "command": "warpquad optimize --gait pace --out out/optimize-pace-x"}
    (tmp_path / "optimization.json").write_text(json.dumps({"gaits": [row]}))
    before = sorted(p.name for p in tmp_path.iterdir())
    monkeypatch.setattr("sys.argv", ["optimization.py", "--gaits", "pace", "--skip-search", "--out", str(tmp_path)])
    assert opt.main() == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "pace" in err[0] and "best.toml not found" in err[0] and "optimize-pace-x" in err[0]
    assert sorted(p.name for p in tmp_path.iterdir()) == before


def test_the_gate_holds_the_speed_target_where_a_slow_hand_set_would_allow_more(opt):
    """Beating the hand-set allows its speed error where it is above 5%; the gate also
    asks for the issue's target (within SPEED_TOL), and the fallback counts the miss."""
    slow = {**HAND, "speed_error": 0.0514}
    point = {**HAND, "f_obj": 40.0, "speed_error": 0.0505}
    assert opt.compare_measures(slow, point)["all"]  # no slower than the hand-set: beats it
    v = opt.gate_verdict(slow, point)
    assert not v["all"] and not v["speed_target"] and v["speed"]
    assert opt.shortfall(slow, point) == pytest.approx(0.0005 / opt.SPEED_TOL)
    assert opt.gate_verdict(slow, {**point, "speed_error": 0.049})["all"]
    assert opt.shortfall(slow, {**point, "speed_error": 0.049}) == 0.0


def test_gate_bisects_towards_the_failing_eighth_above(opt, monkeypatch):
    """The gate takes the first eighth that passes, then bisects GATE_REFINE times towards
    the failing one above it and ships the largest point that passed; a pass at alpha 1
    is shipped as it is, and with no pass the fallback decides. The measures here are
    stand-ins: a point passes where its alpha is at most a threshold."""

    class Gait:
        name = "stand-in"
        params = type("P", (), {"default": np.zeros(1)})()

    monkeypatch.setattr(opt, "as_written", lambda p: p)
    monkeypatch.setattr(opt, "_gate_measures", lambda dog, gait, p: {"alpha": 0.0 if p is None else float(p[0])})
    monkeypatch.setattr(opt, "fallback_alpha", lambda rows: 0.0)
    monkeypatch.setattr(opt, "skill_passes", lambda *a, **k: {"x": 1})  # every point confirms
    for threshold, shipped, tried in (
        (1.0, 1.0, [1.0]),
        (0.9, 0.875, [1.0, 0.875, 0.9375, 0.90625]),
        (0.66, 0.65625, [1.0, 0.875, 0.75, 0.625, 0.6875, 0.65625]),
        (0.05, 0.0, list(opt.GATE_ALPHAS)),
    ):
        monkeypatch.setattr(
            opt, "gate_verdict", lambda h, m, t=threshold: {"x": m["alpha"] <= t, "all": m["alpha"] <= t}
        )
        alpha, p, rows = opt.gate(None, Gait(), np.ones(1))
        assert alpha == shipped and [r["alpha"] for r in rows[1:]] == tried
        if shipped > 0:
            assert p[0] == shipped  # the parameters of the point shipped, not of the last one tried


def test_out_tag_names_the_folders_the_committed_rows_record(opt):
    """--skip-search rebuilds a search only where the committed row's command names the
    folder SEARCH_OPTIONS gives (out/optimize-<gait>-<tag>): the tag maps each option to
    a folder-safe word, and every committed row's folder comes out as it was recorded."""
    assert opt.out_tag(["--skills", "turn,rough:4", "--params", "data/x.toml"]) == "skillsturnroughx4paramsdata_x.toml"
    rows = json.loads((opt.ROOT / "results" / "optimization.json").read_text())["gaits"]
    for row in rows:
        extra = opt.SEARCH_OPTIONS.get(row["gait"], [])
        if extra:
            assert f"--out out/optimize-{row['gait']}-{opt.out_tag(extra)}" in row["command"], row["gait"]


def test_search_cell_names_the_exact_sweeps(opt):
    """The report's search column counts the exact step trials (every rung up to the
    heights) and says how the sweeps ran; a seeded search's cell is as before."""
    t = {"starts": 4, "pushes": 8, "push_force": None, "push_floor": 1.0, "sweep_phases": 4, "sweep_force": 75.0}
    t |= {"skills": "", "step_up": 0.05, "step_down": 0.06, "step_offsets": 4}
    row = {"settings": {"iterations": 12, "population": 16, "trials": t}, "command": ""}
    seeded = opt.search_cell(row)
    assert "+ 8 steps (up 5 cm, down 6 cm)" in seeded and "unperturbed" not in seeded
    assert seeded.endswith("every push at the full level")  # --push-floor 1
    exact = opt.search_cell({**row, "settings": {**row["settings"], "trials": {**t, "sweep_start": "exact"}}})
    assert "+ 28 steps (up 5 cm, down 6 cm, every rung) as the bench runs them (unperturbed start, own edges)" in exact
    no_steps = {**t, "step_up": 0.0, "step_down": 0.0, "sweep_start": "exact"}
    cell = opt.search_cell({**row, "settings": {**row["settings"], "trials": no_steps}})
    assert cell.count("unperturbed start)") == 1 and "own edges" not in cell


def test_the_gate_ships_the_largest_point_whose_skills_pass_again(opt, monkeypatch):
    """The gate's choice among its passing points: the largest whose skill trials pass again
    from GATE_CONFIRM_STARTS other starts, beside the hand-set's on that draw (the pace's
    point at 0.96875 passed the gate's 192 rough starts and failed 6 of 460 others). The
    measures are stand-ins: a point is passing on the gate's draws up to alpha 0.97 and on
    the confirmation's up to 0.9."""
    g = wq.load_gait("pace")
    h = g.params.default.copy()
    searched = h.copy()
    searched[0] += 1.0  # alpha reads back as p[0] - h[0]
    monkeypatch.setattr(opt, "as_written", lambda p: np.asarray(p, dtype=float))

    def alpha_of(p):
        return 0.0 if p is None else float(p[0] - h[0])

    def passes_up_to(confirm_top):
        def skill_passes(dog, gait, p, seed, starts=12):
            top = confirm_top if seed == opt.GATE_CONFIRM_SEED else 0.97
            return {"rough": starts - (alpha_of(p) > top)}

        return skill_passes

    def measures(dog, gait, p):
        a = alpha_of(p)
        return {**HAND, "f_obj": 50.0 - 10.0 * a, "skills": opt.skill_passes(dog, gait, p, opt.GATE_SKILL_SEED)}

    monkeypatch.setattr(opt, "skill_passes", passes_up_to(0.9))
    monkeypatch.setattr(opt, "_gate_measures", measures)
    alpha, p, rows = opt.gate(None, g, searched)
    # 1 fails; 0.875 passes and the bisections pass 0.9375 and 0.96875; the confirmation
    # fails those two and passes 0.875
    assert alpha == 0.875 and alpha_of(p) == 0.875
    tried = {r["alpha"]: r for r in rows}
    assert set(tried) == {0.0, 1.0, 0.875, 0.9375, 0.96875}
    assert "confirm_skills" in tried[0.0] and tried[0.0]["confirm_skills"]["rough"] == opt.GATE_CONFIRM_STARTS
    for a in (0.9375, 0.96875):
        assert not tried[a]["beats"] and "confirm_skills" in tried[a]["missed"]
    assert tried[0.875]["beats"] and tried[0.875]["confirm_skills"]["rough"] == opt.GATE_CONFIRM_STARTS
    # when no passing point of an eighth confirms, the gate goes on down the eighths
    monkeypatch.setattr(opt, "skill_passes", passes_up_to(0.7))
    alpha, p, rows = opt.gate(None, g, searched)
    assert alpha == 0.6875  # 0.75 and its bisections toward 0.875 fail it; 0.625, then 0.6875


def test_the_confirmation_is_a_measure_of_the_report(opt, tmp_path, monkeypatch):
    """--confirm-only measures the gate's confirmation (the skill trials from
    GATE_CONFIRM_STARTS starts of GATE_CONFIRM_SEED) of both controllers for a committed
    row, and a trial the optimized file passes from fewer starts than the hand-set costs
    the row its verdict; a gate's own confirmation is read from its rows as the same
    measure. Stand-in skill trials: the hand-set loses one rough start."""
    better = {**HAND, "f_obj": 40.0}
    hand_c, opt_c = {"turn left": 384, "rough": 383}, {"turn left": 384, "rough": 384}
    assert opt.compare_measures({**HAND, "confirmation": hand_c}, {**better, "confirmation": opt_c})["all"]
    v = opt.compare_measures({**HAND, "confirmation": opt_c}, {**better, "confirmation": hand_c})
    assert not v["confirmation"] and not v["all"] and v["skills"]
    rows = [{"alpha": 0.0, "confirm_skills": hand_c}, {"alpha": 1.0}, {"alpha": 0.5, "confirm_skills": opt_c}]
    got = opt.gate_confirmation(rows, 0.5)
    assert got["hand_set"] == hand_c and got["optimized"] == opt_c and got["starts"] == opt.GATE_CONFIRM_STARTS
    # a point the gate did not confirm (a fallback): only the point is measured again
    assert opt.gate_confirmation(rows, 1.0) is None
    assert opt.gate_confirmation(rows, 1.0, lambda: hand_c)["optimized"] == hand_c
    # a gate that confirmed nothing (no hand-set's either): measured as a whole elsewhere
    assert opt.gate_confirmation([{"alpha": 0.0}, {"alpha": 1.0, "confirm_skills": opt_c}], 1.0, lambda: 1) is None

    res = json.loads((opt.ROOT / "results" / "optimization.json").read_text())
    row = res["gaits"][0]
    row.pop("confirmation", None)
    (tmp_path / "optimization.json").write_text(json.dumps({"machine": res["machine"], "gaits": [row]}))
    seen = []

    def stand_in(dog, gait, params, seed, starts=opt.SKILL_STARTS):
        seen.append((params is None, seed, starts))
        return hand_c if params is None else opt_c

    monkeypatch.setattr(opt, "skill_passes", stand_in)
    monkeypatch.setattr(
        "sys.argv", ["optimization.py", "--gaits", row["gait"], "--confirm-only", "--out", str(tmp_path), "--why", "t"]
    )
    opt.main()
    n = opt.GATE_CONFIRM_STARTS
    assert seen == [(True, opt.GATE_CONFIRM_SEED, n), (False, opt.GATE_CONFIRM_SEED, n)]
    new = json.loads((tmp_path / "optimization.json").read_text())["gaits"][0]
    assert new["confirmation"]["optimized"] == opt_c and new["beats_hand_set"]["confirmation"]
    assert new["redone"]["confirmation"]["why"] == "t"
    md = (tmp_path / "optimization.md").read_text()
    assert f"| {2 * n - 1} / {2 * n} of {2 * n} |" in md and "`--confirm-only`" in md
    # the other way round the row no longer beats its hand-set, and says why
    new["confirmation"]["hand_set"], new["confirmation"]["optimized"] = opt_c, hand_c
    new["beats_hand_set"] = opt.beats(new)
    assert opt.verdict(new) == "no: confirmation"


def test_the_gate_line_may_start_at_the_search_start(opt, monkeypatch, tmp_path):
    """--gate-from start: the points run from the search's start (a shipped file) to its
    best, and are still judged against the hand-set; the rebuilt best undoes that line."""
    g = wq.load_gait("pace")
    h = g.params.default.copy()
    start, searched = h.copy(), h.copy()
    start[0] += 1.0
    searched[0] += 3.0  # a point's p[0] - h[0] = 1 + 2 alpha
    monkeypatch.setattr(opt, "as_written", lambda p: np.asarray(p, dtype=float))
    seen = []

    def measures(dog, gait, p):
        seen.append(None if p is None else float(p[0] - h[0]))
        ok = p is None or p[0] - h[0] <= 2.55  # passes up to alpha 0.775
        return {**HAND, "f_obj": 40.0 if p is not None else 50.0, "fallen_worlds": 0 if ok else 1}

    monkeypatch.setattr(opt, "_gate_measures", measures)
    monkeypatch.setattr(opt, "skill_passes", lambda *a, **k: {"x": 1})
    alpha, p, _rows = opt.gate(None, g, searched, origin=start)
    assert seen[0] is None  # the hand-set is the reference
    assert seen[1:4] == pytest.approx([3.0, 2.75, 2.5]) and alpha == 0.75 and p[0] - h[0] == pytest.approx(2.5)
    assert opt.search_start(["--step", "0.05", "--params", "data/x.toml"]) == "data/x.toml"
    assert opt.search_start(["--step", "0.05"]) is None
    assert opt.gate_cell({"gate": {"alpha": 0.75, "from": "data/x.toml", "tried": [{"beats": True}]}}) == (
        "0.75 from data/x.toml"
    )
    assert opt.gate_cell({"gate": {"alpha": 0.75, "tried": [{"beats": True}]}}) == "0.75"


def test_gate_from_start_is_refused_before_the_search_runs(opt, monkeypatch, tmp_path, capsys):
    """--gate-from start for a gait whose search starts from the hand-set (no --params in
    SEARCH_OPTIONS): one line naming the gait, exit 2, before any search runs."""
    assert opt.search_start(opt.SEARCH_OPTIONS["walk"]) is None
    monkeypatch.setattr(opt, "ROOT", tmp_path)

    def no_search(*a, **k):
        raise AssertionError("the search ran")

    monkeypatch.setattr(opt.subprocess, "run", no_search)
    monkeypatch.setattr(
        "sys.argv", ["optimization.py", "--gaits", "walk", "--gate-from", "start", "--out", str(tmp_path)]
    )
    assert opt.main() == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "walk" in err[0] and "--gate-from start" in err[0]
    assert list(tmp_path.iterdir()) == []


def test_the_committed_report_is_the_report_of_its_json(opt):
    """results/optimization.md is report() of results/optimization.json as the code writes
    it now (a change to the report's wording regenerates it), and each row's recorded
    verdict is beats() of its measures."""
    res = json.loads((opt.ROOT / "results" / "optimization.json").read_text())
    assert (opt.ROOT / "results" / "optimization.md").read_text() == opt.report(res)
    for row in res["gaits"]:
        assert row["beats_hand_set"] == opt.beats(row), row["gait"]
