"""One rendered frame per gait (hand-set and optimized side by side), and a trot GIF.

For each gait: a rollout of the hand-set and (where present) the optimized parameters,
exported as one USD stage with the two dogs side by side (warpquad.usd.export), then
rendered offscreen by the viewer (warpquad.viewer.render). Writes
results/render/<gait>.png and results/render/trot.gif; the stages go to out/render/.

    python benchmarks/render_gaits.py [--seconds 6] [--gaits ...]
"""

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import warp as wp

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
wp.config.log_level = 30

import warpquad as wq  # noqa: E402
from warpquad.control.gait import load_params_file, optimized_params_path  # noqa: E402
from warpquad.usd import export  # noqa: E402
from warpquad.viewer import render  # noqa: E402


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--gaits", nargs="+", default=list(wq.GAITS))
    ap.add_argument("--seconds", type=float, default=6.0)
    a = ap.parse_args()
    dog = wq.load_dog()
    out = ROOT / "results" / "render"
    stages = ROOT / "out" / "render"
    for name in a.gaits:
        t0 = time.perf_counter()
        gait = wq.load_gait(name)
        params, labels = [gait.params.default], ["hand_set"]
        opt = optimized_params_path(gait)
        if opt is not None:
            params.append(load_params_file(opt, gait))
            labels.append("optimized")
        traj = wq.rollout(dog, gait, a.seconds, params=np.array(params), worlds=len(params), seed=0, record_hz=60)
        stage = export(traj, dog, stages / f"{name}.usdc", worlds=range(len(params)), labels=labels, fps=60)
        render(stage, out / f"{name}.png", camera="follow", size=(900, 500), progress=False)
        if name == "trot":
            render(stage, out / "trot.gif", fps=12, camera="follow", size=(420, 236), progress=False)
        print(f"{name}: {out / (name + '.png')} ({time.perf_counter() - t0:.0f} s)", flush=True)


if __name__ == "__main__":
    main()
