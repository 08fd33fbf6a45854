"""Measure some gaits' rows of the full bench again, in place (results/bench.json, BENCH.md,
robustness.{json,md,png}).

    python tools/bench_gaits.py --gaits walk --why "what changed" [--out results]

A change that can move only some gaits (a gait file's hand-set defaults, its optimized
file) leaves every other row of the full bench as it was. This runs
warpquad.bench.suite.controller_row again for both controllers of each named gait, with
the full bench's own settings (refused if the bench's settings have changed since the full
run: then the whole bench must run again), replaces their rows and their push and step
sweeps, records in each row the commit, machine and why, and writes BENCH.md and
robustness.* again from the JSON (their headers keep the full run's machine, commit and
command; each redone row says where it was measured). The courses use the hand-set
controllers: redo those that run a changed gait with tools/bench_courses.py.
"""

from __future__ import annotations

import argparse
import json
import shlex
import sys
from dataclasses import asdict
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main(argv=None) -> int:
    sys.path.insert(0, str(ROOT))
    from warpquad.bench import robustness as R
    from warpquad.bench.machine import machine_info
    from warpquad.bench.suite import FULL, bench_md, controller_row
    from warpquad.control.gait import GAITS, controllers, load_gait
    from warpquad.io import atomic_write_text
    from warpquad.morphology import load_dog

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--gaits", nargs="+", required=True, choices=GAITS)
    ap.add_argument("--why", required=True, help="what changed (recorded in each row)")
    ap.add_argument("--out", default=str(ROOT / "results"), help="folder of the full bench's bench.json")
    a = ap.parse_args(argv)
    out = Path(a.out)
    paths = {name: out / name for name in ("bench.json", "robustness.json")}
    for path in paths.values():
        if not path.exists():
            print(f"tools/bench_gaits.py: {path}: not found (run `warpquad bench --out {out}` first)", file=sys.stderr)
            return 2
    res = json.loads(paths["bench.json"].read_text())
    rob = json.loads(paths["robustness.json"].read_text())
    if res.get("mode") != "full":
        print(f"tools/bench_gaits.py: {paths['bench.json']}: mode {res.get('mode')!r}, not a full run", file=sys.stderr)
        return 2
    settings = json.loads(json.dumps(asdict(FULL)))  # tuples as the JSON holds them
    if res.get("settings") != settings:
        print(
            f"tools/bench_gaits.py: {paths['bench.json']}: settings differ from the bench's now "
            "(warpquad.bench.suite.FULL): run the full bench again",
            file=sys.stderr,
        )
        return 2
    rows = {(r["gait"], r["params"]): i for i, r in enumerate(res["gaits"])}
    sweeps = {g["gait"]: g for g in rob["gaits"]}
    dog = load_dog()
    m = machine_info()
    stamp = {"commit": m["commit"], "cpu": m["cpu"], "why": a.why}
    for name in a.gaits:
        gait = load_gait(name)
        for label, source, params in controllers(gait):
            if (gait.name, label) not in rows or gait.name not in sweeps:
                print(f"tools/bench_gaits.py: --gaits: {name} ({label}) has no row in {out}", file=sys.stderr)
                return 2
            old = res["gaits"][rows[gait.name, label]]
            row, entry = controller_row(dog, gait, label, source, params, FULL, say=lambda s: print(s, flush=True))
            row["remeasured"] = entry["remeasured"] = stamp
            res["gaits"][rows[gait.name, label]] = row
            ctl = sweeps[gait.name]["controllers"]
            ctl[[c["label"] for c in ctl].index(label)] = entry
            print(
                f"  {name} ({label}): weakest push {old['max_push_n']:g} -> {row['max_push_n']:g} N, random "
                f"{old['random_push_survived']:.1%} -> {row['random_push_survived']:.1%}, steps "
                f"{old['step_up_m']:g}/{old['step_down_m']:g} -> {row['step_up_m']:g}/{row['step_down_m']:g} m, "
                f"f_obj {old['f_obj']:.1f} -> {row['f_obj']:.1f}",
                flush=True,
            )
    atomic_write_text(paths["bench.json"], json.dumps(res, indent=2) + "\n")
    atomic_write_text(out / "BENCH.md", bench_md(res, res.get("command")))
    rob = {k: v for k, v in rob.items() if k != "command"}
    R.write_results(rob, out, shlex.split(res.get("command", "warpquad bench"))[1:])
    return 0


if __name__ == "__main__":
    sys.exit(main())
