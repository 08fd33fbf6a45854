"""Points along a line between two parameter files, on the gate's own draws.

The gate (benchmarks/optimization.py) walks the line from its origin to a search's best and
ships the furthest point that passes. Along that line the measures are not monotone (the
canter's rough-ground crossings: 178, 54, 166, 179 and 112 of 192 at 0, 0.25, 0.5, 0.75
and 1 from its shipped file to a search's best; results/search_log.md), so it is worth
seeing a line before gating along it. For each t this prints, for the point
FROM + t (TO - FROM) as a file would hold it: falls, speed error and f_obj over the gate's
starts (GATE_STARTS x 20 s, seed GATE_START_SEED) and the starts passed of each skill
trial on the gate's draw (GATE_SKILL_SEED; --skill-starts of them, default the gate's
192). One JSON line per point; FROM and TO are parameter files of the gait ("hand-set":
its defaults).

    python tools/gate_line.py --gait canter --from scenes/gaits/optimized/canter.toml \\
        --to out/optimize-canter-.../best.toml --t 0 0.5 0.75 1
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))

import optimization as opt  # noqa: E402  (the gate's home: its draws, measures and file rounding)

import warpquad as wq  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--gait", required=True)
    ap.add_argument("--from", dest="origin", default=opt.GATE_FROM_HAND_SET, help='parameter file, or "hand-set"')
    ap.add_argument("--to", required=True, help='parameter file, or "hand-set"')
    ap.add_argument("--t", type=float, nargs="+", required=True, help="points along the line (0: FROM, 1: TO)")
    ap.add_argument("--skill-starts", type=int, default=None, help="starts a skill trial (default: the gate's)")
    a = ap.parse_args(argv)
    gait = wq.load_gait(a.gait)

    def params(where):
        if where != opt.GATE_FROM_HAND_SET and not Path(where).is_file():
            print(f"tools/gate_line.py: {where}: no such parameter file", file=sys.stderr)
            raise SystemExit(2)
        # (a path as the user typed it, from the working directory)
        return opt.gate_origin(gait, where if where == opt.GATE_FROM_HAND_SET else str(Path(where).resolve()))

    p0, p1 = params(a.origin), params(a.to)
    starts = a.skill_starts or opt.GATE_SKILL_STARTS
    dog = wq.load_dog()
    for t in a.t:
        p = opt.as_written(p0 + t * (p1 - p0))
        m = opt.gate_starts(dog, gait, p)
        skills = opt.skill_passes(dog, gait, p, opt.GATE_SKILL_SEED, starts)
        row = {"t": t, "fell": m["fallen_worlds"], "speed_error": round(m["speed_error"], 4)}
        row |= {"f_obj": round(m["f_obj"], 2), "skills": skills, "skill_starts": starts}
        print(json.dumps(row), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
