"""What each balance mechanism buys, in newtons: the 8-push sweep (weakest phase of 4) of
each gait's hand-set defaults, and of the same controller with one mechanism switched
off at a time. Writes results/balance_ablation.{md,json}.

    python tools/balance_ablation.py [--gaits walk trot pace] [--out results]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import warp as wp  # noqa: E402

wp.config.log_level = 30

import warpquad as wq  # noqa: E402
from warpquad.bench.machine import machine_info  # noqa: E402
from warpquad.io import atomic_write_text  # noqa: E402
from warpquad.robustness import PUSHES, SweepConfig, sweep  # noqa: E402

# mechanism -> the parameters that switch it off (at 0)
MECHANISMS = {
    "roll through stance forces": ("roll_kp", "roll_kd"),
    "integral speed feedback": ("speed_ki",),
    "swing-leg retraction": ("swing_retract",),
    "wider steps after a shove": ("stance_widen",),
    "crossover guard (cross_guard)": ("cross_guard",),
    "lateral foot placement (sfp_lateral)": ("sfp_lateral",),
    "load sharing (load_ramp)": ("load_ramp",),
}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--gaits", nargs="+", default=["walk", "trot", "pace"])
    ap.add_argument("--out", default="results")
    a = ap.parse_args()
    dog = wq.load_dog()
    cfg = SweepConfig()
    machine = machine_info("cpu")  # this run's; each row records its commit
    rows = []
    t0 = time.time()
    for name in a.gaits:
        g = wq.load_gait(name)
        base = g.params.default
        variants = [("all (hand-set defaults)", base)]
        for mech, keys in MECHANISMS.items():
            v = base.copy()
            if all(v[g.params.index(k)] == g.params.lower[g.params.index(k)] for k in keys):
                continue  # not in use
            for k in keys:
                v[g.params.index(k)] = g.params.lower[g.params.index(k)]
            variants.append((f"without {mech}", v))
        for label, v in variants:
            s = sweep(dog, g, v, config=cfg)
            w = min(s["pushes"], key=lambda p: p["max_force"])
            rows.append(
                {
                    "gait": name,
                    "commit": machine["commit"],
                    "variant": label,
                    "weakest_n": w["max_force"],
                    "weakest": f"{w['leg_frame']}/{w['direction']}",
                    "by_push": {f"{p['leg_frame']}/{p['direction']}": p["max_force"] for p in s["pushes"]},
                    "survives_unpushed": all(p["survives_unpushed"] for p in s["pushes"]),
                }
            )
            print(
                f"{name:6s} {label:42s} weakest {w['max_force']:6.0f} N ({w['leg_frame']}/{w['direction']})", flush=True
            )
    out = Path(a.out)
    old = out / "balance_ablation.json"
    if old.exists():  # a run over some gaits keeps the other gaits' rows (and says when they were made)
        prev = json.loads(old.read_text())
        kept = [
            dict(r, commit=r.get("commit", prev["machine"]["commit"])) for r in prev["rows"] if r["gait"] not in a.gaits
        ]
        rows = sorted(kept + rows, key=lambda r: list(wq.GAITS).index(r["gait"]))
    res = {"machine": machine, "config": cfg.__dict__, "rows": rows, "wall_s": time.time() - t0}
    atomic_write_text(out / "balance_ablation.json", json.dumps(res, indent=2) + "\n")
    m = res["machine"]
    lines = [
        "# Balance mechanisms: what each buys",
        "",
        f"Machine: {m['cpu']} ({m['cores']} cores); `python tools/balance_ablation.py`, each gait's rows at the "
        f"commit its column names (this run: {m['commit']}). "
        "The 8-push sweep (0.2 s, weakest of 4 phases, to 5 N; docs/robustness.md) of each gait's hand-set "
        "defaults, then with one mechanism switched off (its parameters at 0).",
        "",
        "| gait | commit | controller | weakest push [N] | weakest | "
        + " | ".join(f"{lf}/{d}" for lf, d in PUSHES)
        + " |",
        "| --- | --- | --- | --- | --- |" + " --- |" * len(PUSHES),
    ]
    for r in rows:
        base = next(x for x in rows if x["gait"] == r["gait"])
        diff = "" if r is base else f" ({r['weakest_n'] - base['weakest_n']:+.0f})"
        lines.append(
            f"| {r['gait']} | {r['commit']} | {r['variant']} | {r['weakest_n']:.0f}{diff} | {r['weakest']} | "
            + " | ".join(f"{r['by_push'][f'{lf}/{d}']:.0f}" for lf, d in PUSHES)
            + " |"
        )
    atomic_write_text(out / "balance_ablation.md", "\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
