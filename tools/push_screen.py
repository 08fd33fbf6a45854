"""A quick screen of a controller's side pushes: how many of a grid of them it survives.

The bench's weakest-of-8 figure is the force of the first failure on a 5-N ladder, and for
a gait whose survival is not monotone in force (the walk: a 60-N push from the right at
the rear can tip it where 120 N does not) one chaotic failure decides it. So comparing
controller variants by it alone moves in 5-N jumps that say little. This screen counts
survivals over the sweep's four side pushes (chest and pelvis, from the left and the
right) x 4 evenly spread phases x a ladder of forces, each one case of one batch, judged
as the sweep judges (warpquad.robustness: no fall within 5 s, speed over the last 2 s
within 20% of the target). It takes about 25 s for 160 cases on 2 cores.

    python tools/push_screen.py --gait walk [--forces 60,70,...,150] [--set sfp_lateral=0.25 ...]

Each --set is one variant: comma-separated name=value overrides of the gait's hand-set
defaults (a parameter name of warpquad/control/params.py, a value inside its bounds);
"base" is the hand-set itself. Prints one line per variant: falls, survived of all, per
force, and per push (chest/pelvis = f/r, from the left/right = l/r) the survived phases
at each force (--all: also from the front and the back, f/b).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import warp as wp  # noqa: E402

wp.config.log_level = 30

import warpquad as wq  # noqa: E402
from warpquad.control.params import PARAM_NAMES  # noqa: E402
from warpquad.errors import SceneError  # noqa: E402
from warpquad.robustness import PUSHES, SweepConfig, run_cases  # noqa: E402

PHASES = 4  # as the sweep's


def variant(gait, spec: str) -> np.ndarray:
    """The hand-set defaults with the overrides of spec ("base" or "name=value,...")."""
    p = gait.params.default.copy()
    if spec == "base":
        return p
    for kv in spec.split(","):
        name, _, value = kv.partition("=")
        if name not in PARAM_NAMES or not value:
            raise SceneError("--set", spec, f"{kv!r} is not name=value with a parameter name of params.py")
        p[PARAM_NAMES.index(name)] = float(value)
    return gait.params.batch(p, 1)[0]  # bounds checked: one clear line if outside


def screen(dog, gait, params, forces, cfg: SweepConfig | None = None, *, every: bool = False) -> dict:
    """Survival over the side pushes (every: all 8 of the sweep's) x PHASES phases x forces
    [N]: survived and fallen, arrays (pushes, PHASES, forces), and the pushes' names."""
    cfg = cfg or SweepConfig()
    side = [k for k, (_, d) in enumerate(PUSHES) if every or d in ("left", "right")]
    P, PH, F = np.meshgrid(side, np.arange(PHASES) / PHASES, np.asarray(forces, dtype=float), indexing="ij")
    r = run_cases(dog, gait, params, P.ravel(), PH.ravel(), F.ravel(), cfg)
    return {
        "survived": np.asarray(r["survived"]).reshape(P.shape),
        "fallen": np.asarray(r["fallen"]).reshape(P.shape),
        "pushes": [PUSHES[k] for k in side],
    }


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--gait", required=True)
    ap.add_argument("--forces", default="60,70,80,90,100,110,120,130,140,150", help="[N], comma-separated")
    ap.add_argument("--all", action="store_true", help="all 8 of the sweep's pushes, not only the side ones")
    ap.add_argument("--set", action="append", default=None, help="a variant: name=value,... (default: base)")
    a = ap.parse_args()
    try:
        forces = [float(x) for x in a.forces.split(",")]
        dog, g = wq.load_dog(), wq.load_gait(a.gait)
        variants = [(s, variant(g, s)) for s in (a.set or ["base"])]
    except (SceneError, ValueError) as e:
        print(f"push_screen: {e}", file=sys.stderr)
        sys.exit(2)
    for spec, p in variants:
        t0 = time.time()
        r = screen(dog, g, p, forces, every=a.all)
        s = r["survived"]
        by_force = " ".join(f"{f:g}:{int(s[:, :, j].sum())}" for j, f in enumerate(forces))
        by_push = " ".join(
            f"{lf[0]}{d[0]}:" + "".join(str(int(x)) for x in s[i].sum(axis=0)) for i, (lf, d) in enumerate(r["pushes"])
        )
        print(
            f"{spec}: fell {int(r['fallen'].sum())}, survived {int(s.sum())}/{s.size}; by force {by_force}; "
            f"by push [{by_push}] ({time.time() - t0:.0f} s)",
            flush=True,
        )


if __name__ == "__main__":
    main()
