"""Retune a gait's default controller parameters for push recovery (issue 5).

A greedy stochastic search (as warpquad.search, but scored on pushes): each iteration
perturbs the incumbent's free parameters, except the gait graph (lift-off phases, swing
fractions, stride period) and the target speed, which stay as the gait file has them,
and scores every candidate on the 8 pushes x `phases` start phases x `forces`, held for
0.2 s (default 60, 110 and 160 N): the number survived (warpquad.robustness criteria), ties broken by the mean
end-window speed error. A candidate must first keep its gait, unpushed: no fall, footfall
phases, duty factors and drift within `warpquad bench gaits`' tolerances over 14 s and
over 7 s from 2 starts, and its target speed within --speed-tol (5%), so robustness is
bought neither by running slower nor by changing the gait. One batched rollout per
iteration.

    python tools/tune_push.py --gait trot --iterations 15 --population 8 [--write]

--write puts the best parameters into scenes/gaits/<gait>.toml as the new defaults (the
bounds and comments stay). Re-check the gait with `warpquad bench gaits` afterwards.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import warp as wp  # noqa: E402

from warpquad import load_dog, load_gait, rollout  # noqa: E402
from warpquad.bench.gaits import DRIFT_TOL, DUTY_TOL, PHASE_TOL, graph_errors  # noqa: E402
from warpquad.robustness import PUSHES, SweepConfig, run_cases  # noqa: E402

FIXED = re.compile(r"^(speed|stride_period|liftoff_.*|swing_(LF|RF|LH|RH))$")


def gait_ok(dog, gait, cands, seeds=2, speed_tol=0.05):
    """Per candidate: unpushed, from `seeds` start perturbations, it meets the gait
    acceptance (no fall, footfall phases, duty factors, drift: warpquad bench gaits'
    tolerances) over a long run (14 s, measured after 5 s) and over a short one (7 s,
    measured after 3.5 s, as tests/test_gaits.py does), and keeps its target speed within
    speed_tol on the long one."""
    P = np.repeat(cands, seeds, axis=0)
    ok = np.ones(len(P), dtype=bool)
    for seconds, after, check_speed in ((14.0, 5.0, True), (7.0, 3.5, False)):
        tr = rollout(dog, gait, seconds, params=P, worlds=len(P), seed=0, record_hz=100)
        ok &= ~tr.fallen & (tr.lateral_drift() < DRIFT_TOL)
        if check_speed:
            ok &= np.abs(tr.mean_speed(after) - gait.target_speed) <= speed_tol * gait.target_speed
        phase_err, duty_err = graph_errors(tr, gait, P, after)
        ok &= (phase_err <= PHASE_TOL) & (duty_err <= DUTY_TOL)
    return ok.reshape(len(cands), seeds).all(axis=1)


def score(dog, gait, cands, forces, phases, cfg, speed_tol):
    """(feasible, survived, speed error) per candidate. Feasible: it keeps the gait
    (gait_ok) and, unpushed in the push batch (each candidate's first world), it keeps
    its target speed within speed_tol (relative)."""
    n = len(cands)
    rows = [
        (c, k, ph, f)
        for c in range(n)
        for k, ph, f in [(0, 0.0, 0.0)] + [(k, ph, f) for k in range(len(PUSHES)) for ph in phases for f in forces]
    ]
    c, k, ph, f = (np.array(x) for x in zip(*rows))
    out = run_cases(dog, gait, cands[c], k, ph, f, cfg)
    ok = out["survived"].reshape(n, -1)
    speed = out["speed"].reshape(n, -1)
    feasible = ok[:, 0] & (np.abs(speed[:, 0] - gait.target_speed) <= speed_tol * gait.target_speed)
    feasible &= gait_ok(dog, gait, cands, speed_tol=speed_tol)
    err = np.abs(speed[:, 1:] - gait.target_speed).mean(axis=1)
    return feasible, ok[:, 1:].sum(axis=1), err


def write_defaults(gait, vec):
    path = gait.path
    text = path.read_text()
    for name, v in zip(gait.params.names, vec):
        text, n = re.subn(rf"^({re.escape(name)} = \{{ default = )([-+0-9.eE]+)", rf"\g<1>{v:.4f}", text, flags=re.M)
        if n != 1:
            raise SystemExit(f"{path}: could not find the default of {name}")
    path.write_text(text)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--gait", required=True)
    ap.add_argument("--iterations", type=int, default=15)
    ap.add_argument("--population", type=int, default=8)
    # a ladder of forces, so that a gain on the weakest push counts wherever it lies
    ap.add_argument("--forces", type=float, nargs="+", default=[60.0, 110.0, 160.0])
    ap.add_argument("--phases", type=int, default=4)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument(
        "--speed-tol",
        type=float,
        default=0.05,
        help="unpushed, the candidate must keep its target speed within this (relative)",
    )
    ap.add_argument("--write", action="store_true")
    a = ap.parse_args()
    wp.config.log_level = 30
    dog = load_dog()
    gait = load_gait(a.gait)
    ps = gait.params
    free = ps.free & np.array([not FIXED.match(n) for n in ps.names])
    rng = np.random.default_rng(a.seed)
    cfg = SweepConfig()
    phases = np.arange(a.phases) / a.phases
    best = ps.default.copy()
    ok, s, e = score(dog, gait, best[None], a.forces, phases, cfg, a.speed_tol)
    best_key = (bool(ok[0]), int(s[0]), -float(e[0]))
    total = len(PUSHES) * len(phases) * len(a.forces)
    print(
        f"{gait.name}: start {best_key[1]}/{total} survived, speed error {-best_key[2]:.3f}, "
        f"unpushed speed within {a.speed_tol:.0%}: {best_key[0]}",
        flush=True,
    )
    for it in range(a.iterations):
        t0 = time.perf_counter()
        cands = np.tile(best, (a.population, 1))
        for c in cands:
            mask = free & (rng.random(ps.size) < 0.3)
            c[mask] += rng.uniform(-0.1, 0.1, mask.sum()) * (ps.upper - ps.lower)[mask]
        cands = ps.clip(cands)
        ok, s, e = score(dog, gait, cands, a.forces, phases, cfg, a.speed_tol)
        keys = [(bool(ok[j]), int(s[j]), -float(e[j])) for j in range(len(cands))]
        j = max(range(len(cands)), key=lambda i: keys[i])
        improved = keys[j] > best_key
        if improved:
            best, best_key = cands[j].copy(), keys[j]
        print(
            f"[{it + 1}/{a.iterations}]{'*' if improved else ' '} best {best_key[1]}/{total} survived, "
            f"speed error {-best_key[2]:.3f}, unpushed speed ok {best_key[0]} "
            f"({time.perf_counter() - t0:.0f} s)",
            flush=True,
        )
    changed = {n: (float(d), float(b)) for n, d, b in zip(ps.names, ps.default, best) if abs(d - b) > 1e-12}
    print(
        json.dumps(
            {
                "gait": gait.name,
                "survived": best_key[1],
                "of": total,
                "unpushed_speed_ok": best_key[0],
                "changed": changed,
            },
            indent=1,
        )
    )
    if a.write:
        write_defaults(gait, best)
        print(f"wrote the new defaults into {gait.path}")


if __name__ == "__main__":
    main()
