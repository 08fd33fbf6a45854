"""`warpquad bench --quick` (issue 7): the smoke test of the whole benchmark."""

import json

import pytest

from warpquad.bench.suite import finite_figures
from warpquad.cli import main
from warpquad.control.gait import optimized_params_path

# Two gaits, one of each push level (150 N: walk, 100 N: canter), each hand-set and
# optimized: the table's shape and finiteness do not need all six, and each row costs the
# test run about 7 s (the six gaits' own rollouts, sweeps and skills have tests of their own)
QUICK_GAITS = ("walk", "canter")


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("bench")
    return out, main(["bench", "--quick", "--gaits", *QUICK_GAITS, "--json", "--out", str(out)])


def test_quick_bench_table_shape_and_finite(quick, capsys):
    out, rc = quick
    assert rc == 0
    res = json.loads((out / "bench_quick.json").read_text())
    assert res["mode"] == "quick"
    for k in ("cpu", "cores", "warp", "commit"):
        assert res["machine"][k]
    tp = res["throughput"]
    for k in ("warpquad_env_steps_per_s", "mujoco_env_steps_per_s", "ratio_vs_mujoco"):
        assert tp[k] > 0
    assert tp["ratio_vs_mujoco"] == pytest.approx(tp["warpquad_env_steps_per_s"] / tp["mujoco_env_steps_per_s"])
    want = [(g, "hand_set") for g in QUICK_GAITS]
    want += [(g, "optimized") for g in QUICK_GAITS if optimized_params_path(g) is not None]
    assert sorted((r["gait"], r["params"]) for r in res["gaits"]) == sorted(want)
    for r in res["gaits"]:
        for k in (
            "gait",
            "fallen",
            "mean_speed",
            "target_speed",
            "f_obj",
            "f_d",
            "f_v",
            "f_h",
            "f_r",
            "max_push_n",
            "footfall_phase_error",
            "duty_factor_error",
            "env_steps_per_s",
            "sim_s_per_wall_s",
            "step_up_m",
            "step_down_m",
        ):
            assert k in r, k
        assert r["step_up_m"] in (0.0, 0.05) and r["step_down_m"] in (0.0, 0.05)  # quick: one 5 cm step
        assert isinstance(r["fallen"], bool)
        assert r["f_obj"] >= 0 and r["max_push_n"] >= 0 and len(r["max_push_by_direction"]) == 8
    assert finite_figures(res) == []
    md = (out / "BENCH_quick.md").read_text()
    assert res["machine"]["cpu"] in md and res["machine"]["commit"] in md
    # the gait and skills tables (header, rule, a line per row), the course table (header, rule, a line per course)
    assert md.count("\n| ") == 2 * (2 + len(res["gaits"])) + 2 + len(res["courses"])
    for r in res["gaits"]:
        assert {t["name"] for t in r["skills"]} >= {"turn left", "turn right", "rough"}
    assert len(res["courses"]) == 1 and res["courses"][0]["course"] == "figure_eight"


def test_finite_figures_flags_nan():
    res = {
        "throughput": {"ratio_vs_mujoco": float("nan")},
        "gaits": [{"gait": "trot", "params": "x", "f_obj": float("inf")}],
    }
    assert finite_figures(res) == ["throughput.ratio_vs_mujoco", "gaits[trot/x].f_obj"]
