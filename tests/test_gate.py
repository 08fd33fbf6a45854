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
