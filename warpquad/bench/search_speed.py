"""Search speed: rollouts/s and simulated seconds per wall second of batched evaluations.

One Evaluator call is what each search iteration costs: a population of candidates, each a
controlled rollout with in-kernel features, scored by the objective.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from ..control.gait import load_gait
from ..io import atomic_write_text
from ..morphology import load_dog
from ..reference import load_reference
from ..search import Evaluator, SearchConfig, perturb
from .machine import machine_info


def run(
    *,
    gait: str = "trot",
    population: int = 256,
    seconds: float = 5.0,
    repeats: int = 2,
    threads=None,
    device: str = "cpu",
) -> dict:
    """Time `repeats` evaluations of a perturbed population; project a 100 x 128 search."""
    dog = load_dog()
    g = load_gait(gait)
    cfg = SearchConfig(gait=g.name, population=population, seconds=seconds)
    ev = Evaluator(
        dog,
        g,
        reference=load_reference(g.name),
        worlds=population,
        seconds=seconds,
        features_from=cfg.measured_from(g),
        threads=threads,
        device=device,
    )
    rng = np.random.default_rng(0)
    ev(perturb(rng, g.params.default, g.params, 2, p=0.2, step=0.1))  # warm-up
    walls = []
    for _ in range(repeats):
        cands = perturb(rng, g.params.default, g.params, population, p=0.2, step=0.1)
        t0 = time.perf_counter()
        ev(cands)
        walls.append(time.perf_counter() - t0)
    threads_used = ev.rollout.sim.threads
    ev.close()
    wall = min(walls)
    per_iter_128 = wall * 128 / population
    return {
        "benchmark": "search_speed",
        "machine": machine_info(device),
        "gait": g.name,
        "population": population,
        "seconds": seconds,
        "threads": threads_used,
        "wall_s_per_iteration": wall,
        "rollouts_per_s": population / wall,
        "sim_seconds_per_wall_second": population * seconds / wall,
        "projected_100x128_search_minutes": 100 * per_iter_128 / 60.0,
    }


def format_report(r: dict) -> str:
    """One paragraph of figures."""
    m = r["machine"]
    return (
        f"search speed ({m['cpu']}, {m['cores']} cores, {r['threads']} threads, warp {m['warp']}, commit "
        f"{m['commit']}): population {r['population']} x {r['seconds']:g}-s {r['gait']} rollouts per iteration "
        f"in {r['wall_s_per_iteration']:.2f} s = {r['rollouts_per_s']:.1f} rollouts/s, "
        f"{r['sim_seconds_per_wall_second']:.0f} simulated dog-seconds per wall second; a 100-iteration search "
        f"with population 128 takes about {r['projected_100x128_search_minutes']:.1f} min (target < 10)."
    )


def write_results(r: dict, out_dir: Path) -> list[Path]:
    """results/search_speed.json and .md."""
    return [
        atomic_write_text(Path(out_dir) / "search_speed.json", json.dumps(r, indent=2) + "\n"),
        atomic_write_text(Path(out_dir) / "search_speed.md", format_report(r) + "\n"),
    ]
