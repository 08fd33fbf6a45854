"""Every ordered pair of the six gaits as a two-segment course: the first gait for 5 s at
its hand-set speed, then the second for 6 s at its own; falls, the second segment's speed
(relative to its target) and its settling, from `--worlds` starts each, their switches
spread evenly over the first gait's cycle (course.spread_delay).

    python tools/transition_matrix.py [--worlds 4] [--out results/transitions]

writes <out>.json and <out>.md (with the machine and commit they ran on).
"""

from __future__ import annotations

import argparse
import itertools
import json
import sys
from pathlib import Path

import warpquad as wq
from warpquad.course import analyze, make_course, spread_delay


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--worlds", type=int, default=4, help="starts per pair")
    ap.add_argument("--out", help="write <out>.json and <out>.md")
    a = ap.parse_args(argv)
    if a.worlds < 1:
        print(f"--worlds: must be >= 1, got {a.worlds}", file=sys.stderr)
        return 2
    dog = wq.load_dog()
    speed = {g: wq.load_gait(g).target_speed for g in wq.GAITS}
    rows = []
    for first, second in itertools.permutations(wq.GAITS, 2):
        c = make_course([(5.0, first, speed[first], 0.0), (6.0, second, speed[second], 0.0)])
        delay = spread_delay(c, a.worlds)
        res = analyze(wq.rollout(dog, c, worlds=a.worlds, seed=5, course_delay=delay), c, delay=delay)
        s = res["segments"][1]
        row = {
            "from": first,
            "to": second,
            "via": s["via"],
            "fell": sum(w["fallen"] for w in res["worlds"]),
            "speed_ratio": None if s["speed"] is None else s["speed"] / s["speed_target"],
            "strides_to_settle": s["strides_to_settle"],
            "strides_to_graph": s["strides_to_graph"],
            "strides_to_speed": s["strides_to_speed"],
        }
        rows.append(row)
        ratio = "-" if row["speed_ratio"] is None else f"{row['speed_ratio']:.3f}"
        settle = "/".join(_f(row[k]) for k in ("strides_to_settle", "strides_to_graph", "strides_to_speed"))
        print(
            f"{first:18s} -> {second:18s} fell {row['fell']}/{a.worlds}  speed {ratio}  "
            f"settled (all/graph/speed) {settle} strides" + (f"  via {', '.join(row['via'])}" if row["via"] else ""),
            flush=True,
        )
    fell = sum(r["fell"] for r in rows)
    print(f"fell: {fell} of {a.worlds * len(rows)} starts")
    if a.out:
        from warpquad.bench.machine import machine_info

        res = {"machine": machine_info(), "worlds": a.worlds, "fell": fell, "pairs": rows}
        Path(a.out + ".json").write_text(json.dumps(res, indent=2) + "\n")
        Path(a.out + ".md").write_text(report(res))
    return 0


def _f(x) -> str:
    return "-" if x is None else f"{x:.1f}"


def report(res: dict) -> str:
    """Markdown table of the matrix."""
    m = res["machine"]
    lines = [
        "# Transitions between every pair of gaits",
        "",
        f"`python tools/transition_matrix.py --worlds {res['worlds']}` on {m.get('cpu', '?')}, commit "
        f"{m.get('commit', '?')}. Each pair is a two-segment course: the first gait for 5 s at its hand-set "
        "speed, then the second for 6 s at its own (hand-set controllers, flat ground); the starts switch at "
        "phases spread evenly over the first gait's cycle. Speed: the second "
        "segment's over its second half, relative to its target; settled: strides of the second gait until "
        "every stride follows its gait graph at its speed (course.settle_time), and its parts: the gait graph "
        "alone and the speed alone (course.settle_times; the slowest start's, '-' where one never settles).",
        "",
        f"Fell: {res['fell']} of {res['worlds'] * len(res['pairs'])} starts.",
        "",
        "| from | to | via | fell | speed | settled [strides] | gait graph alone | speed alone |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in res["pairs"]:
        ratio = "-" if r["speed_ratio"] is None else f"{r['speed_ratio']:.2f}"
        via = ", ".join(r["via"]) or "-"
        lines.append(
            f"| {r['from']} | {r['to']} | {via} | {r['fell']}/{res['worlds']} | {ratio} | "
            f"{_f(r['strides_to_settle'])} | {_f(r.get('strides_to_graph'))} | {_f(r.get('strides_to_speed'))} |"
        )
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    raise SystemExit(main())
