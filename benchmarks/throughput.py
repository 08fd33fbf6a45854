"""Throughput benchmark: the standing dog under PD, warpquad vs MuJoCo (same model, dt, start).

Same as `warpquad bench throughput`; run from the repository root:
    python benchmarks/throughput.py [--worlds 256] [--seconds 2] [--device cpu] [--out results]
"""

import sys

from warpquad.cli import main

if __name__ == "__main__":
    sys.exit(main(["bench", "throughput", *sys.argv[1:]]))
