"""Search speed: what one iteration of the robust search costs, and what falls save.

One Evaluator call is one search iteration: a population of candidates x the trials,
one batch of controlled rollouts with in-kernel features. Two measurements:
- the default search's iteration (population x trials x horizon), in cases/s and
  simulated dog-seconds per wall second, projected to the default search's wall time;
- the fallen-world saving: the same population with half of its candidates made to fall
  at once (every parameter at its lower bound: such a dog falls within a second), run
  with and without stopping fallen worlds.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from ..cases import LocalRunner
from ..control.gait import load_gait
from ..evaluate import Evaluator, TrialConfig
from ..io import atomic_write_text
from ..morphology import load_dog
from ..search import SearchConfig, perturb
from .machine import machine_info


def _collapsing(g, vec):
    """A candidate that falls within a second: every parameter at its lower bound."""
    return g.params.lower.copy()


def run(
    *,
    gait: str = "trot",
    population: int | None = None,
    trials: TrialConfig | None = None,
    repeats: int = 2,
    threads=None,
    device: str = "cpu",
) -> dict:
    """Time the default search's iteration and the fallen-world saving."""
    dog = load_dog()
    g = load_gait(gait)
    default = SearchConfig(gait=g.name)
    population = population or default.population
    trials = trials or default.trials
    rng = np.random.default_rng(0)
    cands = perturb(rng, g.params.default, g.params, population, p=0.2, step=0.1)
    ev = Evaluator(dog, g, trials, threads=threads, device=device)
    try:
        ev(cands[:2])  # warm-up
        walls = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            sc = ev(cands)
            walls.append(time.perf_counter() - t0)
        threads_used = ev.runner._rollout.sim.threads
    finally:
        ev.close()
    wall = min(walls)
    cases = population * ev.trials_per_candidate
    # the fallen-world saving: half the candidates collapse at once
    half = cands.copy()
    half[::2] = [_collapsing(g, c) for c in half[::2]]
    saving = {}
    for stop in (False, True):
        runner = LocalRunner(dog, g, threads=threads, device=device)
        runner.stop_fallen = stop
        e2 = Evaluator(dog, g, trials, runner=runner)
        try:
            t = []
            for _ in range(repeats):
                t0 = time.perf_counter()
                s2 = e2(half)
                t.append(time.perf_counter() - t0)
            saving["stop_fallen" if stop else "run_on"] = {
                "wall_s": min(t),
                "falls": int(s2.falls.sum()),
                "simulated_s": float(s2.results.simulated_s.sum()),
            }
        finally:
            e2.close()
    return {
        "benchmark": "search_speed",
        "machine": machine_info(device),
        "gait": g.name,
        "population": population,
        "trials": ev.describe()["config"],
        "trials_per_candidate": ev.trials_per_candidate,
        "threads": threads_used,
        "wall_s_per_iteration": wall,
        "feasible_candidates": int(sc.feasible.sum()),
        "cases_per_s": cases / wall,
        "sim_seconds_per_wall_second": cases * trials.seconds / wall,
        "default_search_minutes": default.iterations * wall / 60.0,
        "default_search": {"iterations": default.iterations, "population": default.population},
        "fallen_saving": saving,
        "fallen_cost_ratio": saving["stop_fallen"]["wall_s"] / saving["run_on"]["wall_s"],
    }


def format_report(r: dict) -> str:
    """A paragraph of figures."""
    m = r["machine"]
    s = r["fallen_saving"]
    return (
        f"search speed ({m['cpu']}, {m['cores']} cores, {r['threads']} threads, warp {m['warp']}, commit "
        f"{m['commit']}): one iteration of the default search, {r['population']} {r['gait']} candidates x "
        f"{r['trials_per_candidate']} trials of {r['trials']['seconds']:g} s, takes "
        f"{r['wall_s_per_iteration']:.1f} s = "
        f"{r['cases_per_s']:.1f} cases/s, {r['sim_seconds_per_wall_second']:.0f} simulated dog-seconds per wall "
        f"second; the default search ({r['default_search']['iterations']} iterations) takes about "
        f"{r['default_search_minutes']:.1f} min (budget 30).\n\n"
        f"Fallen worlds stop: with half the candidates collapsing at once ({s['stop_fallen']['falls']} of "
        f"{r['population'] * r['trials_per_candidate']} cases fall), the iteration takes "
        f"{s['stop_fallen']['wall_s']:.1f} s against {s['run_on']['wall_s']:.1f} s when fallen worlds run on "
        f"({r['fallen_cost_ratio']:.2f}x; simulated {s['stop_fallen']['simulated_s']:.0f} of "
        f"{s['run_on']['simulated_s']:.0f} dog-seconds)."
    )


def write_results(r: dict, out_dir: Path) -> list[Path]:
    """results/search_speed.json and .md."""
    return [
        atomic_write_text(Path(out_dir) / "search_speed.json", json.dumps(r, indent=2) + "\n"),
        atomic_write_text(Path(out_dir) / "search_speed.md", "# Search speed\n\n" + format_report(r) + "\n"),
    ]
