"""Which statistic of f_obj over a candidate's start trials should the search score?

The robust evaluator scores a candidate's style by a statistic (mean, median or max) of
f_obj over its S unpushed trials (warpquad.evaluate.TrialConfig.statistic). A good
statistic ranks candidates the same way whichever S starts were drawn: the search
compares candidates, and a ranking that changes with the draw is noise it will chase.

Measured here: M candidates around a gait's defaults (the search's own perturbation),
each on 3 x S seeded starts in one batch; the 3 disjoint groups of S starts play three
independent trial draws. Per statistic: the Spearman rank correlation of the candidates'
scores between the draws (mean over the 3 pairs; 1 = the same ranking), and how often
the draws agree on the best candidate. Writes results/statistic_choice.{md,json}.

    python benchmarks/statistic_choice.py [--gait trot] [--candidates 24] [--starts 4]
"""

import argparse
import json
import sys
import time
from itertools import combinations
from pathlib import Path

import numpy as np
import warp as wp

wp.config.log_level = 30

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import warpquad as wq  # noqa: E402
from warpquad.bench.machine import machine_info  # noqa: E402
from warpquad.evaluate import Evaluator, TrialConfig  # noqa: E402
from warpquad.io import atomic_write_text  # noqa: E402
from warpquad.objective import objective_terms  # noqa: E402
from warpquad.search import SearchConfig, perturb  # noqa: E402

STATS = {"mean": np.mean, "median": np.median, "max": np.max}


def spearman(a, b) -> float:
    ra = np.argsort(np.argsort(a))
    rb = np.argsort(np.argsort(b))
    return float(np.corrcoef(ra, rb)[0, 1])


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--gait", default="trot")
    ap.add_argument("--candidates", type=int, default=24)
    ap.add_argument("--starts", type=int, default=4)
    ap.add_argument("--out", default=str(ROOT / "results"))
    a = ap.parse_args()
    dog = wq.load_dog()
    g = wq.load_gait(a.gait)
    sc = SearchConfig(gait=g.name)
    rng = np.random.default_rng(1)
    cands = np.vstack(
        [g.params.default, perturb(rng, g.params.default, g.params, a.candidates - 1, p=sc.p_perturb, step=sc.step)]
    )
    trials = TrialConfig(starts=3 * a.starts, pushes=0, seconds=sc.trials.seconds)
    ev = Evaluator(dog, g, trials)
    t0 = time.perf_counter()
    s = ev(cands)
    wall = time.perf_counter() - t0
    ev.close()
    res = s.results
    terms = objective_terms(
        res.features,
        ev.ref,
        target_speed=g.target_speed,
        fallen=res.fallen,
        fall_time=res.fall_time,
        seconds=trials.seconds,
    )
    f = terms["f_obj"].reshape(3 * a.starts, len(cands))  # trial-major
    stand = ~res.fallen.reshape(f.shape).any(axis=0)
    f = f[:, stand]  # the statistic matters among standing candidates (falls are constraints)
    groups = [f[k * a.starts : (k + 1) * a.starts] for k in range(3)]
    rows = {}
    for name, fn in STATS.items():
        per_draw = [fn(x, axis=0) for x in groups]
        rho = [spearman(per_draw[i], per_draw[j]) for i, j in combinations(range(3), 2)]
        best = [int(np.argmin(x)) for x in per_draw]
        rows[name] = {
            "rank_correlation": float(np.mean(rho)),
            "rank_correlation_pairs": rho,
            "same_best": float(np.mean([best[i] == best[j] for i, j in combinations(range(3), 2)])),
        }
    out = {
        "benchmark": "statistic_choice",
        "machine": machine_info("cpu"),
        "gait": g.name,
        "candidates": len(cands),
        "standing_candidates": int(stand.sum()),
        "starts_per_draw": a.starts,
        "seconds": trials.seconds,
        "wall_s": wall,
        "statistics": rows,
    }
    best_stat = max(rows, key=lambda k: rows[k]["rank_correlation"])
    m = out["machine"]
    md = [
        "# Which statistic of f_obj the search scores",
        "",
        f"Machine: {m['cpu']} ({m['cores']} cores), commit {m['commit']}; `python benchmarks/statistic_choice.py "
        f"--gait {g.name}`. {len(cands)} {g.name} candidates around the defaults ({int(stand.sum())} stand in every "
        f"start), each on 3 disjoint draws of {a.starts} starts x {trials.seconds:g} s. Per statistic: the Spearman "
        "rank correlation of the candidates' scores between draws (mean over the 3 pairs) and how often two draws "
        "pick the same best candidate.",
        "",
        "| statistic | rank correlation between draws | same best |",
        "| --- | --- | --- |",
    ]
    for k, r in rows.items():
        md.append(f"| {k} | {r['rank_correlation']:.3f} | {100 * r['same_best']:.0f}% |")
    md += ["", f"Most reproducible ranking: **{best_stat}**."]
    atomic_write_text(Path(a.out) / "statistic_choice.json", json.dumps(out, indent=2) + "\n")
    atomic_write_text(Path(a.out) / "statistic_choice.md", "\n".join(md) + "\n")
    print("\n".join(md))


if __name__ == "__main__":
    main()
