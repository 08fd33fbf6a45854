"""The greedy search against CMA-ES at equal rollout budgets, on trot and pace.

Both run on the same robust evaluator (the default trials) with the same population and
iterations, so they spend the same cases. The greedy run is the search that
benchmarks/optimization.py ran (out/optimize-<gait>) where its settings match: its first
N iterations are read back from its checkpoint's history, not run again (a search extended
by --resume equals an uninterrupted one, so that prefix is exactly an N-iteration run). Writes
results/search_comparison.{md,json,png}: the best feasible f_obj against the cases used,
per gait, method and seed. One seed's difference between the methods is within what a
second seed moves either of them (the pace: 4% one way at seed 0), so each pair runs from
several seeds (default 0 and 1), and the verdict is on their mean.

    python benchmarks/search_comparison.py [--gaits trot pace] [--iterations 12] [--population 32] [--seeds 0 1]
"""

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import warp as wp

wp.config.log_level = 30

import warpquad as wq  # noqa: E402
from warpquad.bench.machine import machine_info  # noqa: E402
from warpquad.io import atomic_write_text  # noqa: E402
from warpquad.search import SearchConfig, optimize  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--gaits", nargs="+", default=["trot", "pace"])
    default = SearchConfig(gait="trot")
    # 12 x 32: the budget of the comparison since it was first made (a default search is
    # 40 iterations; four of those would take about 3 hours on this machine)
    ap.add_argument("--iterations", type=int, default=12)
    ap.add_argument("--population", type=int, default=default.population)
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1])
    ap.add_argument("--out", default=str(ROOT / "results"))
    a = ap.parse_args()
    dog = wq.load_dog()
    runs = []
    for g, method, seed in ((g, m, sd) for g in a.gaits for m in ("greedy", "cma") for sd in a.seeds):
        cfg = SearchConfig(gait=g, method=method, iterations=a.iterations, population=a.population, seed=seed)
        out = ROOT / "out" / (f"compare-{method}-{g}" + (f"-s{seed}" if seed else ""))
        print(f"{g} {method} seed {seed}: {a.iterations} x {a.population} ...", file=sys.stderr, flush=True)
        prefix = greedy_prefix(ROOT / "out" / f"optimize-{g}", cfg) if method == "greedy" else None
        if prefix is not None:
            runs.append({"gait": g, "method": method, "settings": cfg.as_dict(), **prefix})
            continue
        res = optimize(
            dog,
            cfg,
            out_dir=out,
            resume=(out / "checkpoint.json").exists(),
            progress=lambda it, c, row, rate, imp, eta: print(
                f"  [{it + 1}/{c.iterations}] {row['score']:.3f}", file=sys.stderr, flush=True
            ),
        )
        curve = [
            {
                "cases": h["cases"],
                "best_feasible_f_obj": h["best_f_obj"] if h["best_feasible"] else None,
                "best_score": h["best_score"],
            }
            for h in res["history"]
        ]
        runs.append(
            {
                "gait": g,
                "method": method,
                "settings": cfg.as_dict(),
                "wall_s": res["wall_s"],
                "curve": curve,
                "final": res["best_row"],
            }
        )
    out = Path(a.out)
    res = {"machine": machine_info(), "runs": runs}
    atomic_write_text(out / "search_comparison.json", json.dumps(res, indent=2) + "\n")
    plot(res, out / "search_comparison.png")
    atomic_write_text(out / "search_comparison.md", report(res))


def greedy_prefix(out: Path, cfg: SearchConfig):
    """wall_s, curve and final row of the first cfg.iterations iterations of the search in
    `out`, if it was made with cfg's settings (but for a larger iteration count); else None."""
    ck_path = out / "checkpoint.json"
    if not ck_path.exists():
        return None
    ck = json.loads(ck_path.read_text())
    mine = {k: v for k, v in cfg.as_dict().items() if k != "iterations"}
    theirs = {k: v for k, v in ck["config"].items() if k != "iterations"}
    hist = ck["history"]
    if mine != theirs or len(hist) < cfg.iterations:
        return None
    hist = hist[: cfg.iterations]
    last = hist[-1]
    print(f"  read back from {ck_path} (its first {cfg.iterations} iterations)", file=sys.stderr, flush=True)
    return {
        "wall_s": last["seconds"],
        "curve": [
            {
                "cases": h["cases"],
                "best_feasible_f_obj": h["best_f_obj"] if h["best_feasible"] else None,
                "best_score": h["best_score"],
            }
            for h in hist
        ],
        "final": {k[5:]: v for k, v in last.items() if k.startswith("best_")},
        "read_back_from": str(out.relative_to(ROOT)),
    }


def plot(res, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    gaits = sorted({r["gait"] for r in res["runs"]}, key=[r["gait"] for r in res["runs"]].index)
    fig, axes = plt.subplots(1, len(gaits), figsize=(5 * len(gaits), 3.6), squeeze=False)
    for ax, g in zip(axes[0], gaits):
        colours = {"greedy": "tab:blue", "cma": "tab:orange"}
        for r in (x for x in res["runs"] if x["gait"] == g):
            xs = [c["cases"] for c in r["curve"] if c["best_feasible_f_obj"] is not None]
            ys = [c["best_feasible_f_obj"] for c in r["curve"] if c["best_feasible_f_obj"] is not None]
            seed = r["settings"].get("seed", 0)
            ax.step(
                xs,
                ys,
                where="post",
                color=colours.get(r["method"]),
                linestyle=("-", "--", ":", "-.")[seed % 4],
                label=f"{r['method']}, seed {seed}",
            )
        ax.set_title(f"{g}: best feasible f_obj", fontsize=9)
        ax.set_xlabel("cases (rollouts) used", fontsize=8)
        ax.set_ylabel("f_obj", fontsize=8)
        ax.legend(fontsize=8)
        ax.tick_params(labelsize=7)
    fig.tight_layout()
    tmp = path.with_name(f".{path.name}.tmp.png")
    fig.savefig(tmp, dpi=110)
    plt.close(fig)
    tmp.replace(path)


def report(res) -> str:
    m = res["machine"]
    r0 = res["runs"][0]["settings"]
    lines = [
        "# Greedy search vs CMA-ES at equal budgets",
        "",
        f"Machine: {m['cpu']} ({m['cores']} core{'s' if m['cores'] != 1 else ''}), commit {m['commit']}. "
        "`python benchmarks/search_comparison.py`: "
        f"{r0['iterations']} iterations x {r0['population']} candidates, each on the default trials "
        f"({r0['trials']['starts']} starts + {r0['trials']['pushes']} pushes, {r0['trials']['seconds']:g} s), for "
        "both methods: the same cases.",
        "",
        "| gait | method | seed | best feasible f_obj | cases to reach within 2% of it | wall [min] |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for r in res["runs"]:
        f = r["final"]
        best = f["f_obj"] if f["feasible"] else None
        reach = None
        if best is not None:
            reach = next(
                c["cases"]
                for c in r["curve"]
                if c["best_feasible_f_obj"] is not None and c["best_feasible_f_obj"] <= 1.02 * best
            )
        lines.append(
            f"| {r['gait']} | {r['method']} | {r['settings'].get('seed', 0)} | "
            f"{'-' if best is None else f'{best:.2f}'} | "
            f"{'-' if reach is None else reach} | {r['wall_s'] / 60:.1f} |"
        )
    lines += ["", "![best feasible f_obj against cases used](search_comparison.png)"]
    # per gait and method: the best feasible f_obj of each seed (inf: none feasible)
    by = {}
    for r in res["runs"]:
        f = r["final"]["f_obj"] if r["final"]["feasible"] else np.inf
        by.setdefault(r["gait"], {}).setdefault(r["method"], {})[r["settings"].get("seed", 0)] = f
    lines.append("")
    for g, d in by.items():
        if set(d) != {"greedy", "cma"}:
            continue
        seeds = sorted(set(d["greedy"]) & set(d["cma"]))
        wins = {m: sum(d[m][sd] < d[o][sd] for sd in seeds) for m, o in (("greedy", "cma"), ("cma", "greedy"))}
        gr, cm = (float(np.mean([d[m][sd] for sd in seeds])) for m in ("greedy", "cma"))
        if not (np.isfinite(gr) and np.isfinite(cm)):
            lines.append(f"- {g}: a method found no feasible controller from some seed.")
            continue
        win, lose = ("greedy", "cma") if gr < cm else ("cma", "greedy")
        lines.append(
            f"- {g}: {win} ends lower on the mean of {len(seeds)} seed{'s' if len(seeds) != 1 else ''}, "
            f"{min(gr, cm):.2f} against "
            f"{max(gr, cm):.2f} (by {abs(gr - cm) / min(gr, cm) * 100:.0f}% of the better); lower from "
            f"{wins[win]} of the {len(seeds)} seeds, {lose} from {wins[lose]}."
        )
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    main()
