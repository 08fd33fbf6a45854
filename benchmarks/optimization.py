"""Hand-set vs optimized, for each gait: the optimization results table.

For each gait: `warpquad optimize` (greedy search) from the gait file's defaults, then both
parameter sets evaluated on the same 20-s rollouts (4 start perturbations): f_obj and its
terms over the measured window, speed, footfall and duty-factor match. Writes
scenes/gaits/optimized/<gait>.toml and results/optimization.{md,json}.

    python benchmarks/optimization.py [--iterations 40] [--population 128] [--seconds 6] [--gaits ...]
"""

import argparse
import json
import shutil
import subprocess
import sys
import time
from pathlib import Path

import warp as wp

wp.config.log_level = 30

import warpquad as wq  # noqa: E402
from warpquad.bench.machine import machine_info  # noqa: E402
from warpquad.bench.suite import evaluate_controller  # noqa: E402
from warpquad.control.gait import load_params_file  # noqa: E402
from warpquad.io import atomic_write_text  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def evaluate(dog, gait, params, seconds=20.0, worlds=4):
    """f_obj, its terms and the gait figures on the 20-s scoring rollouts (seed 7)."""
    r = evaluate_controller(dog, gait, params, seconds=seconds, worlds=worlds, after=5.0, seed=7)
    return r | {"fallen": r["fallen_worlds"], "speed": r["mean_speed"]}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--gaits", nargs="+", default=list(wq.GAITS))
    ap.add_argument("--iterations", type=int, default=40)
    ap.add_argument("--population", type=int, default=128)
    ap.add_argument("--seconds", type=float, default=6.0)
    a = ap.parse_args()
    dog = wq.load_dog()
    rows = []
    for name in a.gaits:
        gait = wq.load_gait(name)
        out = ROOT / "out" / f"optimize-{name}"
        cmd = [
            "warpquad",
            "optimize",
            "--gait",
            name,
            "--iterations",
            str(a.iterations),
            "--population",
            str(a.population),
            "--seconds",
            str(a.seconds),
            "--seed",
            "0",
            "--out",
            str(out),
        ]
        print(" ".join(cmd), flush=True)
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-m", "warpquad", *cmd[1:]], check=True)
        wall = time.perf_counter() - t0
        opt_dir = ROOT / "scenes" / "gaits" / "optimized"
        opt_dir.mkdir(parents=True, exist_ok=True)
        shutil.copy(out / "best.toml", opt_dir / f"{name}.toml")
        best = load_params_file(opt_dir / f"{name}.toml", gait)
        rows.append(
            {
                "gait": name,
                "command": " ".join(cmd),
                "search_wall_s": wall,
                "hand_set": evaluate(dog, gait, None),
                "optimized": evaluate(dog, gait, best),
            }
        )
        print(json.dumps(rows[-1]), flush=True)
    # a run over some gaits keeps the other gaits' rows from the last run (same settings)
    old_path = ROOT / "results" / "optimization.json"
    if old_path.exists():
        old = json.loads(old_path.read_text())
        if (old.get("iterations"), old.get("population"), old.get("search_seconds")) == (
            a.iterations,
            a.population,
            a.seconds,
        ):
            done = {r["gait"] for r in rows}
            rows = [r for r in old["gaits"] if r["gait"] not in done] + rows
            rows.sort(key=lambda r: list(wq.GAITS).index(r["gait"]))
    res = {
        "machine": machine_info(),
        "iterations": a.iterations,
        "population": a.population,
        "search_seconds": a.seconds,
        "evaluation": "20-s rollouts, 4 start perturbations (seed 7), measured after 5 s",
        "gaits": rows,
    }
    atomic_write_text(ROOT / "results" / "optimization.json", json.dumps(res, indent=1) + "\n")
    m = res["machine"]
    lines = [
        "# Hand-set vs optimized controllers",
        "",
        f"Machine: {m['cpu']} ({m['cores']} cores), warp {m['warp']}, commit {m['commit']}. Made by "
        f"`python benchmarks/optimization.py --iterations {a.iterations} --population {a.population} "
        f"--seconds {a.seconds:g}`; each search's command is in optimization.json. Both parameter sets are "
        f"then scored on the same {res['evaluation']}. Weights w_d 100, w_v 5, w_h 0.5, w_r 5.",
        "",
        "| gait | params | fell | f_obj | f_d [m] | f_v [m/s] | f_h [m/s^2] | f_r [deg] | speed [m/s] (target) "
        "| footfall err | duty err | search [s] |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in rows:
        tgt = wq.load_gait(r["gait"]).target_speed
        for label in ("hand_set", "optimized"):
            e = r[label]
            lines.append(
                f"| {r['gait']} | {label.replace('_', '-')} | {e['fallen']}/4 | {e['f_obj']:.2f} | "
                f"{e['f_d']:.3f} | {e['f_v']:.3f} | {e['f_h']:.2f} | {e['f_r']:.2f} | {e['speed']:.2f} ({tgt:g}) | "
                f"{e['footfall_phase_error']:.3f} | {e['duty_factor_error']:.3f} | "
                f"{r['search_wall_s']:.0f} |"
                if label == "optimized"
                else f"| {r['gait']} | hand-set | {e['fallen']}/4 | {e['f_obj']:.2f} | {e['f_d']:.3f} | "
                f"{e['f_v']:.3f} | "
                f"{e['f_h']:.2f} | {e['f_r']:.2f} | {e['speed']:.2f} ({tgt:g}) | {e['footfall_phase_error']:.3f} | "
                f"{e['duty_factor_error']:.3f} | |"
            )
    atomic_write_text(ROOT / "results" / "optimization.md", "\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
