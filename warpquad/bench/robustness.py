"""Push robustness of the gaits: hand-set vs optimized, as tables, JSON and a plot.

`warpquad push --gait G` runs one gait; `warpquad bench push` runs several and writes
results/robustness.{md,json,png}.
"""

from __future__ import annotations

import json
import shlex
import sys
import time
from pathlib import Path

import numpy as np

from ..control.gait import GAITS, controllers, load_gait
from ..io import atomic_write_text
from ..morphology import load_dog
from ..robustness import PUSHES, SweepConfig, step_sweep, sweep, weakest_force
from .machine import machine_info

GOAL_N = 150.0  # the goal: 150 N for 0.2 s in all 8 directions ...
GOAL_GAITS = ("walk", "trot", "pace")  # ... for these gaits


def run_gait(
    dog,
    gait,
    cfg: SweepConfig,
    *,
    params_file=None,
    compare=True,
    threads=None,
    device="cpu",
    progress=None,
    steps: bool = False,
    runner=None,
) -> dict:
    """Push sweeps (and, with steps, step sweeps) of one gait for each of its controllers.

    runner: a CaseBatch runner of any gait (its for_gait runs this one), e.g. a
    warpquad.distributed.RayRunner; None runs in-process. The step sweeps always do.
    """
    g = load_gait(gait)
    res = {"gait": g.name, "target_speed": g.target_speed, "controllers": []}
    mine = runner.for_gait(g) if runner is not None else None
    try:
        for label, source, params in controllers(g, params_file, compare):
            res["controllers"].append(
                _controller(dog, g, label, source, params, cfg, threads, device, progress, steps, mine)
            )
    finally:
        if mine is not None:
            mine.close()
    return res


def _controller(dog, g, label, source, params, cfg, threads, device, progress, steps, runner) -> dict:
    """The push (and, with steps, step) sweep of one controller of gait g."""
    t0 = time.perf_counter()

    def prog(rnd, width, rollouts):
        if progress:
            progress(
                f"{g.name} {label}: round {rnd}, up to {width:.0f} N, {rollouts} rollouts, "
                f"{time.perf_counter() - t0:.0f} s"
            )

    s = sweep(dog, g, params, config=cfg, threads=threads, device=device, progress=prog, runner=runner)
    s.update(
        label=label,
        source=source,
        wall_s=time.perf_counter() - t0,
        min_force=weakest_force(s),
    )
    if steps:
        if progress:
            progress(f"{g.name} {label}: step sweep ...")
        s["steps"] = step_sweep(dog, g, params, config=cfg, threads=threads, device=device)
    return s


def run(
    *,
    gaits=GAITS,
    cfg: SweepConfig | None = None,
    threads=None,
    device="cpu",
    progress=None,
    steps: bool = True,
    dog=None,
    runner=None,
) -> dict:
    """Push and step sweeps of the given gaits (hand-set and optimized); dog: default the
    bundled one; runner: see run_gait."""
    cfg = cfg or SweepConfig()
    dog = dog if dog is not None else load_dog()
    t0 = time.perf_counter()
    rows = [
        run_gait(dog, g, cfg, threads=threads, device=device, progress=progress, steps=steps, runner=runner)
        for g in gaits
    ]
    return {
        "benchmark": "robustness",
        "machine": machine_info(device),
        "config": cfg.__dict__,
        "gaits": rows,
        "wall_s": time.perf_counter() - t0,
    }


PUSH_ROW_KEYS = ("leg_frame", "direction", "max_force", "impulse", "delta_v", "at_search_limit")


def summary(res: dict) -> dict:
    """The JSON of `warpquad push`: the first controller's 8 rows (with weakest phase and
    per-phase forces), the others' rows under their labels."""
    main = res["controllers"][0]
    out = {
        "gait": res["gait"],
        "target_speed": res["target_speed"],
        "duration": main["config"]["duration"],
        "params": main["source"],
        "pushes": [{k: p[k] for k in PUSH_ROW_KEYS + ("weakest_phase", "max_force_by_phase")} for p in main["pushes"]],
        "min_force": main["min_force"],
        "config": main["config"],
        "push_start_s": main["push_start_s"],
        "rollouts": main["rollouts"],
        "wall_s": main["wall_s"],
    }
    for c in res["controllers"][1:]:
        out[c["label"]] = {
            "params": c["source"],
            "min_force": c["min_force"],
            "pushes": [{k: p[k] for k in PUSH_ROW_KEYS} for p in c["pushes"]],
        }
    return out


def unpushed_ok(c: dict) -> bool:
    """Whether the controller meets the survival criteria with no push at all."""
    return all(p["survives_unpushed"] for p in c["pushes"])


def _weakest(c: dict) -> str:
    if not unpushed_ok(c):
        return "0 (fails unpushed)"
    return f"{c['min_force']:.0f}"


def _force(p) -> str:
    return (">= " if p["at_search_limit"] else "") + f"{p['max_force']:.0f}"


def format_gait(res: dict, cfg: dict) -> str:
    """One gait's 8-row table, a column group per controller."""
    ctl = res["controllers"]
    head = (
        "| leg frame | push from | "
        + " | ".join(f"{c['label']}: max force [N] | impulse [N s] | delta v [m/s]" for c in ctl)
        + " |"
    )
    lines = [head, "| --- | --- |" + " --- | --- | --- |" * len(ctl)]
    for k, (lf, d) in enumerate(PUSHES):
        cells = []
        for c in ctl:
            p = c["pushes"][k]
            cells += [_force(p), f"{p['impulse']:.1f}", f"{p['delta_v']:.2f}"]
        lines.append(f"| {lf} | {d} | " + " | ".join(cells) + " |")
    lines.append(
        "| weakest | | "
        + " | ".join(
            f"**{c['min_force']:.0f}** | {min(p['impulse'] for p in c['pushes']):.1f} | "
            f"{min(p['delta_v'] for p in c['pushes']):.2f}"
            for c in ctl
        )
        + " |"
    )
    for c in ctl:
        if not unpushed_ok(c):
            lines.append(
                f"\n{c['label']}: the gait does not meet the survival criteria even without a push "
                "(it falls, or runs more than 20% off its target speed), so every push scores 0."
            )
    return "\n".join(lines)


def format_steps(rows: list[dict]) -> str:
    """Step sweep table: per controller, offsets survived at each height, up and down."""
    hs = rows[0]["heights"]
    lines = [
        "| params | direction | " + " | ".join(f"{h * 100:g} cm" for h in hs) + " | highest passed |",
        "| --- | --- |" + " --- |" * len(hs) + " --- |",
    ]
    for r in rows:
        for d in ("up", "down"):
            cells = [f"{n}/{r[d]['of']}" for n in r[d]["survived"]]
            lines.append(f"| {r['label']} | {d} | " + " | ".join(cells) + f" | {r[d]['max_height'] * 100:g} cm |")
    return "\n".join(lines)


def describe(cfg: dict, target: float | None = None) -> str:
    """The survival criterion in words."""
    tgt = f" of {target:g} m/s" if target is not None else " of the target"
    return (
        f"Force held {cfg['duration']:g} s on the chest (front leg frame) or the pelvis (rear), in the dog's "
        f'heading frame; "from the left" pushes it to its right. Pushes start at {cfg["phases"]} evenly spaced '
        f"gait phases of the first cycle after {cfg['settle']:g} s; the weakest phase sets the result. Survived: no "
        f"fall within {cfg['recover']:g} s after the push, and mean speed over the last {cfg['speed_window']:g} s "
        f"within {cfg['speed_tol'] * 100:.0f}%{tgt}. Result: the largest force up to which every force on a "
        f"ladder of {cfg['tol']:g}-N steps survived, up to {cfg['max_force']:g} N ({cfg['forces_per_round']} rungs "
        "per batched round)."
    )


def format_report(res: dict, command: str | None = None) -> str:
    """Markdown of a bench result: machine, criterion, a table per gait, the summary."""
    m = res["machine"]
    cfg = res["config"]
    out = []
    if command:
        out += [f"Made by: `{command}` ({res['wall_s']:.0f} s wall)", ""]
    out += [
        f"Machine: {m['cpu']} ({m['cores']} cores), warp {m['warp']}, commit {m['commit']}.",
        "",
        describe(cfg),
        "",
        "## Weakest push survived (N, 0.2 s)",
        "",
        "| gait | " + " | ".join(["hand-set", "optimized"]) + f" | goal {GOAL_N:.0f} N ({', '.join(GOAL_GAITS)}) |",
        "| --- | --- | --- | --- |",
    ]
    for r in res["gaits"]:
        by = {c["label"]: c for c in r["controllers"]}
        cells = [(_weakest(by[k]) if k in by else "-") for k in ("hand_set", "optimized")]
        best = max(c["min_force"] for c in r["controllers"])
        goal = ("met" if best >= GOAL_N else "not met") if r["gait"] in GOAL_GAITS else "-"
        out.append(f"| {r['gait']} | " + " | ".join(cells) + f" | {goal} |")
    for r in res["gaits"]:
        out += ["", f"## {r['gait']} (target {r['target_speed']:g} m/s)", "", format_gait(r, cfg)]
        steps = [dict(c["steps"], label=c["label"]) for c in r["controllers"] if "steps" in c]
        if steps:
            out += [
                "",
                f"Steps across the path ({steps[0]['up']['of']} edge positions over a stride; survived: no "
                "fall, speed within 20% over the last 2 s; the controller knows the terrain height under each "
                "foot):",
                "",
                format_steps(steps),
            ]
    return "\n".join(out) + "\n"


def plot(res: dict, path: Path):
    """Bar chart per gait: max force survived per push, hand-set vs optimized, goal line."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = res["gaits"]
    ncol = min(3, len(rows))
    nrow = (len(rows) + ncol - 1) // ncol
    fig, axes = plt.subplots(nrow, ncol, figsize=(5.0 * ncol, 3.2 * nrow), squeeze=False)
    labels = [f"{lf[0].upper()}:{d}" for lf, d in PUSHES]
    colours = {"hand_set": "#4c72b0", "optimized": "#dd8452", "params": "#55a868"}
    for ax, r in zip(axes.ravel(), rows):
        ctl = r["controllers"]
        w = 0.8 / len(ctl)
        for j, c in enumerate(ctl):
            x = np.arange(len(PUSHES)) + (j - (len(ctl) - 1) / 2) * w
            ax.bar(
                x,
                [p["max_force"] for p in c["pushes"]],
                w,
                label=c["label"].replace("_", "-"),
                color=colours.get(c["label"], "#888888"),
            )
        if r["gait"] in GOAL_GAITS:
            ax.axhline(GOAL_N, color="k", lw=0.8, ls="--")
        ax.set_title(f"{r['gait']} ({r['target_speed']:g} m/s)", fontsize=9)
        ax.set_xticks(np.arange(len(PUSHES)), labels, rotation=60, fontsize=7)
        ax.set_ylabel("max force [N], 0.2 s", fontsize=8)
        ax.tick_params(labelsize=7)
        ax.legend(fontsize=7)
    for ax in axes.ravel()[len(rows) :]:
        ax.axis("off")
    fig.suptitle(
        "largest push survived (F: front leg frame = chest, R: rear = pelvis; push from ...); dashed: 150 N goal",
        fontsize=9,
    )
    fig.tight_layout()
    tmp = path.with_name(f".{path.name}.tmp.png")
    fig.savefig(tmp, dpi=110)
    plt.close(fig)
    tmp.replace(path)


def write_results(res: dict, out_dir: Path, argv=None) -> list[Path]:
    """results/robustness.json, .md and .png, with the command that made them at the top."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    command = "warpquad " + " ".join(shlex.quote(a) for a in (argv if argv is not None else sys.argv[1:]))
    res = dict(res, command=command)
    png = out_dir / "robustness.png"
    plot(res, png)
    return [
        atomic_write_text(out_dir / "robustness.json", json.dumps(res, indent=2) + "\n"),
        atomic_write_text(
            out_dir / "robustness.md",
            "# Push robustness\n\n" + format_report(res, command) + "\n![largest push survived](robustness.png)\n",
        ),
        png,
    ]
