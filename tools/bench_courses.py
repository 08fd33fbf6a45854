"""Measure some of the full bench's course rows again, in place (results/bench.json, BENCH.md).

    python tools/bench_courses.py --courses tour --why "what changed" [--out results]

A change that can move only courses (how warpquad.control.schedule blends one segment
into the next: a one-segment rollout never blends) leaves every other row of the full
bench as it was. This runs warpquad.bench.suite.course_row again for the named courses,
with the bench's own number of starts, replaces their rows, records in each the commit,
machine and why, and writes BENCH.md again from the JSON (its header keeps the full run's
machine, commit and command; each redone row says where it was measured).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main(argv=None) -> int:
    from warpquad.bench.machine import machine_info
    from warpquad.bench.suite import bench_md, course_row
    from warpquad.io import atomic_write_text
    from warpquad.morphology import load_dog

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--courses", nargs="+", required=True, help="course names, as in the bench's rows")
    ap.add_argument("--why", required=True, help="what changed (recorded in each row)")
    ap.add_argument("--out", default=str(ROOT / "results"), help="folder of the full bench's bench.json")
    a = ap.parse_args(argv)
    path = Path(a.out) / "bench.json"
    if not path.exists():
        print(f"tools/bench_courses.py: {path}: not found (run `warpquad bench --out {a.out}` first)", file=sys.stderr)
        return 2
    res = json.loads(path.read_text())
    rows = {c["course"]: i for i, c in enumerate(res.get("courses", []))}
    for name in a.courses:
        if name not in rows:
            print(
                f"tools/bench_courses.py: --courses: {name!r} is not a course of {path} ({', '.join(rows)})",
                file=sys.stderr,
            )
            return 2
    dog = load_dog()
    m = machine_info()
    for name in a.courses:
        old = res["courses"][rows[name]]
        print(f"course {name}: {old['worlds']} worlds ...", flush=True)
        row = course_row(dog, name, worlds=old["worlds"])
        row["remeasured"] = {"commit": m["commit"], "cpu": m["cpu"], "why": a.why}
        res["courses"][rows[name]] = row
        print(
            f"  fell {old['fallen_worlds']}/{old['worlds']} -> {row['fallen_worlds']}/{row['worlds']}, "
            f"slowest settling {old['worst_strides_to_settle']} -> {row['worst_strides_to_settle']} strides "
            f"(its gait graph alone: {row['worst_strides_to_graph']})",
            flush=True,
        )
    atomic_write_text(path, json.dumps(res, indent=2) + "\n")
    atomic_write_text(Path(a.out) / "BENCH.md", bench_md(res, res.get("command")))
    return 0


if __name__ == "__main__":
    sys.exit(main())
