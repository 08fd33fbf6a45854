"""The controllers against the real dog, per gait: results/compare/<gait>.{md,json,png}.

For trot, pace and canter (the gaits the motion capture holds; it has no walk, see
warpquad.compare.WINDOWS), `warpquad compare` of the hand-set and the optimized
controllers against a window of the clips that the gait references did not use (held
out; the window and why are in each report). The numbers depend on the gait files: re-run
it after retuning them.

    python benchmarks/compare.py [--gaits trot pace canter] [--seconds 10] [--settle 4] [--starts 3]
                                 [--out results/compare] [--usd out/compare]
"""

import argparse
import shlex
import sys
import time
from pathlib import Path

import warp as wp

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
wp.config.log_level = 30

import warpquad as wq  # noqa: E402
from warpquad.bench.machine import machine_info  # noqa: E402
from warpquad.compare import WINDOWS, compare, format_table, write_results, write_usd  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--gaits", nargs="+", choices=list(WINDOWS), default=list(WINDOWS))
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--settle", type=float, default=4.0)
    ap.add_argument("--starts", type=int, default=3)
    ap.add_argument("--out", default=str(ROOT / "results" / "compare"))
    ap.add_argument("--usd", default=None, help="also write <gait>.usdc stages (real dog beside) to this folder")
    a = ap.parse_args()
    dog = wq.load_dog()
    command = " ".join(["python benchmarks/compare.py", *map(shlex.quote, sys.argv[1:])])
    for gait in a.gaits:
        t0 = time.perf_counter()
        clip, window, note = WINDOWS[gait]
        cmp = compare(dog, gait, clip, window=window, seconds=a.seconds, settle=a.settle, starts=a.starts, note=note)
        cmp.result["made_by"] = command
        cmp.result["machine"] = machine_info()
        paths = write_results(cmp, a.out, gait, separate=False)
        if a.usd:
            paths.append(write_usd(cmp, Path(a.usd) / f"{gait}.usdc"))
        print(f"{gait}: {', '.join(str(p) for p in paths)} ({time.perf_counter() - t0:.0f} s)", flush=True)
        print(format_table(cmp.result), flush=True)


if __name__ == "__main__":
    main()
