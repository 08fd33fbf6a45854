"""`warpquad bench`: where the project stands, in one command.

For each gait, with its hand-set parameters and (where present) the optimizer's:
  - one batched rollout from a standing start (several start perturbations): fallen,
    mean speed against the target, footfall-phase and duty-factor error against the gait
    graph, f_obj and its four terms over the measured window, and the rollout's own
    throughput (env-steps/s, simulated seconds per wall second);
  - a push sweep (warpquad.robustness; coarse in quick mode): the weakest of the 8
    pushes survived [N, 0.2 s];
  - random pushes at the gait's level (direction, trunk link, phase): fraction survived;
  - a step sweep: the highest step up and down [m] run over at every edge position;
  - footing: peak penetration and median stance slip, from a 1 kHz recording;
then the courses (scenes/courses) with the hand-set controllers, and, in the same run,
the physics throughput against MuJoCo on the same model (warpquad.bench.throughput).

--quick is the smoke test (under 3 minutes on 2 cores); the full run is the record
(results/BENCH.md states its wall time).
"""

from __future__ import annotations

import json
import math
import shlex
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from ..constants import STEP_HEIGHTS
from ..control.gait import GAITS, controllers, load_gait
from ..io import atomic_write_text
from ..morphology import load_dog
from ..objective import objective_terms
from ..reference import load_reference
from ..robustness import SweepConfig, random_pushes, step_sweep, sweep, weakest_force
from ..rollout import rollout
from ..skills import run_skills
from . import throughput as TP
from .gaits import graph_errors
from .machine import machine_info
from .robustness import unpushed_ok


@dataclass
class Settings:
    """How much work each part does."""

    seconds: float = 20.0  # gait rollouts [s]
    worlds: int = 16  # start perturbations per gait and controller
    measured_after: float = 5.0  # the speed ramp is over [s]
    throughput_worlds: int = 256
    throughput_seconds: float = 2.0
    push: SweepConfig = field(default_factory=SweepConfig)
    random_pushes: int = 256  # random pushes at the gait's level (warpquad push --random)
    step_heights: tuple = STEP_HEIGHTS  # step sweep, up and down [m]
    step_offsets: int = 4  # edge positions per height (a quarter stride apart)
    skill_starts: int = 4  # starts per skill trial (warpquad.skills: turning, slopes, rough ground)
    skill_seconds: float = 20.0
    footing_worlds: int = 4  # footing: these many starts recorded at 1 kHz ...
    footing_seconds: float = 10.0  # ... for this long
    course_worlds: int = 16  # starts per course
    courses: tuple = ("tour", "figure_eight", "rough", "slope")


FULL = Settings()
QUICK = Settings(
    seconds=8.0,
    worlds=8,
    measured_after=4.0,
    throughput_worlds=64,
    throughput_seconds=0.5,
    # 50, 100, 150 N in one round: the quick run checks the table, not the gaits' limits,
    # and each round past 150 N (the highest level a gait must keep) cost the test run
    # tens of seconds once the trot and the pace held it
    push=SweepConfig(phases=1, max_force=150.0, tol=50.0, forces_per_round=3),
    random_pushes=16,
    step_heights=(0.05,),
    step_offsets=2,
    skill_starts=1,
    skill_seconds=8.0,
    footing_worlds=2,
    footing_seconds=4.0,
    course_worlds=2,
    courses=("figure_eight",),
)


def evaluate_controller(
    dog, gait, params, *, seconds: float, worlds: int, after: float, seed: int = 7, threads=None, device: str = "cpu"
) -> dict:
    """Gait figures, f_obj and its terms, and the rollout's throughput, for one controller."""
    gait = load_gait(gait)
    tr = rollout(
        dog,
        gait,
        seconds,
        params=params,
        worlds=worlds,
        seed=seed,
        record_hz=100,
        features_from=after,
        threads=threads,
        device=device,
    )
    terms = objective_terms(
        tr.features,
        load_reference(gait.name),
        target_speed=gait.target_speed,
        fallen=tr.fallen,
        fall_time=tr.fall_time,
        seconds=seconds,
    )
    speed = tr.mean_speed(after)
    phase_err, duty_err = graph_errors(tr, gait, params, after)
    steps = int(round(seconds / tr.dt))
    return {
        "fallen": bool(tr.fallen.any()),
        "fallen_worlds": int(tr.fallen.sum()),
        "worlds": worlds,
        "mean_speed": float(speed.mean()),
        "target_speed": gait.target_speed,
        "speed_error": float(np.abs(speed - gait.target_speed).max() / gait.target_speed),
        "footfall_phase_error": float(phase_err.max()),
        "duty_factor_error": float(duty_err.max()),
        **{k: float(np.mean(v)) for k, v in terms.items()},
        "env_steps_per_s": worlds * steps / tr.wall_s,
        "sim_s_per_wall_s": worlds * seconds / tr.wall_s,
    }


def footing_figures(dog, gait, params, *, worlds: int, seconds: float, threads=None, device: str = "cpu") -> dict:
    """Peak penetration [m] and the worst leg's median stance slip [m/s] (warpquad.footing)
    over `worlds` starts recorded at 1 kHz, and the worst leg's 90th percentile."""
    from ..footing import footing

    tr = rollout(
        dog, gait, seconds, params=params, worlds=worlds, seed=3, record_hz=1000.0, threads=threads, device=device
    )
    f = footing(tr, dog)

    def worst(xs):  # None where nothing was measured (every world fell)
        xs = [x for x in xs if np.isfinite(x)]
        return float(max(xs)) if xs else None

    def clean(v):
        return [None if isinstance(x, float) and not np.isfinite(x) else x for x in v] if isinstance(v, list) else v

    return {
        "max_penetration_m": worst(f["max_penetration_m"]),
        "stance_slip_median_worst": worst(f["stance_slip_median"]),
        "stance_slip_p90_worst": worst(f["stance_slip_p90"]),
        "by_leg": {k: clean(v) for k, v in f.items()},
    }


def course_row(dog, name: str, *, worlds: int, threads=None, device: str = "cpu") -> dict:
    """One course (scenes/courses/<name>.toml), hand-set controllers: falls, the worst
    segment's speed and turn-rate errors (relative), the slowest settling, wall time. The
    starts' switches spread over the first gait's cycle (course.spread_delay)."""
    from ..course import analyze, find_course, spread_delay

    c = find_course(name)
    delay = spread_delay(c, worlds)
    t0 = time.perf_counter()
    tr = rollout(dog, c, worlds=worlds, seed=5, threads=threads, device=device, course_delay=delay)
    res = analyze(tr, c, delay=delay)
    segs = res["segments"]
    sp = [abs(x["speed"] / x["speed_target"] - 1.0) for x in segs if x["speed"] is not None]
    tu = [
        abs(x["turn_rate"] / x["turn_rate_target"] - 1.0)
        for x in segs
        if x["turn_rate"] is not None and x["turn_rate_target"] != 0
    ]

    def worst(key):  # the slowest transition's strides; None if one never settles
        xs = [x[key] for x in segs[1:]]
        return None if not xs or any(x is None for x in xs) else max(xs)

    missing = sum(x["speed"] is None for x in segs)
    return {
        "course": name,
        "worlds": worlds,
        "duration_s": c.duration,
        "terrain": c.terrain.kind,
        "fallen_worlds": sum(w["fallen"] for w in res["worlds"]),
        "worst_speed_error": max(sp) if sp and not missing else None,
        "worst_turn_rate_error": max(tu) if tu and not missing else None,
        "worst_strides_to_settle": worst("strides_to_settle"),
        # its gait-graph part alone (course.settle_times): the blend, without the speed's ramp
        "worst_strides_to_graph": worst("strides_to_graph"),
        "wall_s": time.perf_counter() - t0,
        "switch_spread_s": float(delay.max()) if worlds > 1 else 0.0,
        "segments": segs,
    }


def controller_row(dog, gait, label: str, source, params, s, *, threads=None, device: str = "cpu", say=None):
    """One (gait, controller) row of the bench with settings `s` (FULL or QUICK): the gait
    figures and f_obj, the 8-push sweep, the random pushes, the step sweep, the skill
    trials and the footing; and the same sweeps as bench push writes them (one entry of
    a gait's "controllers" in results/robustness.json). Returns (row, entry)."""
    say = say or (lambda msg: None)
    t0 = time.perf_counter()
    say(f"{gait.name} ({label}): {s.worlds} worlds x {s.seconds:g} s ...")
    row = {"gait": gait.name, "params": label, "params_file": source}
    row.update(
        evaluate_controller(
            dog,
            gait,
            params,
            seconds=s.seconds,
            worlds=s.worlds,
            after=s.measured_after,
            threads=threads,
            device=device,
        )
    )
    say(f"{gait.name} ({label}): push sweep ...")
    sw = sweep(dog, gait, params, config=s.push, threads=threads, device=device)
    row["max_push_n"] = weakest_force(sw)
    row["max_push_by_direction"] = {f"{p['leg_frame']}/{p['direction']}": p["max_force"] for p in sw["pushes"]}
    row["push_at_search_limit"] = any(p["at_search_limit"] for p in sw["pushes"])
    row["unpushed_ok"] = unpushed_ok(sw)  # False: max_push_n is 0 because it fails with no push
    say(f"{gait.name} ({label}): {s.random_pushes} random pushes ...")
    rp = random_pushes(dog, gait, s.random_pushes, params=params, config=s.push, threads=threads, device=device)
    row["random_push_n"] = rp["force_n"]
    row["random_push_survived"] = rp["survived_fraction"]
    say(f"{gait.name} ({label}): step sweep ...")
    st = step_sweep(
        dog, gait, params, heights=s.step_heights, offsets=s.step_offsets, config=s.push, threads=threads, device=device
    )
    row["step_up_m"] = st["up"]["max_height"]
    row["step_down_m"] = st["down"]["max_height"]
    entry = dict(sw, label=label, source=source, wall_s=time.perf_counter() - t0, min_force=row["max_push_n"], steps=st)
    say(f"{gait.name} ({label}): skills (turning, slopes, rough ground) ...")
    row["skills"] = run_skills(
        dog, gait, params, starts=s.skill_starts, seconds=s.skill_seconds, threads=threads, device=device
    )["trials"]
    say(f"{gait.name} ({label}): footing ...")
    row["footing"] = footing_figures(
        dog, gait, params, worlds=s.footing_worlds, seconds=s.footing_seconds, threads=threads, device=device
    )
    row["wall_s"] = time.perf_counter() - t0
    return row, entry


def run(*, quick: bool = False, gaits=GAITS, threads=None, device: str = "cpu", progress=None) -> dict:
    """The benchmark: a row per (gait, controller), and the throughput against MuJoCo."""
    say = progress or (lambda s: None)
    s = QUICK if quick else FULL
    dog = load_dog()
    t_start = time.perf_counter()
    rows = []
    robust = {}  # the sweeps as bench push writes them (results/robustness.*)
    for g in gaits:
        gait = load_gait(g)
        for label, source, params in controllers(gait):
            row, entry = controller_row(dog, gait, label, source, params, s, threads=threads, device=device, say=say)
            rows.append(row)
            robust.setdefault(gait.name, {"gait": gait.name, "target_speed": gait.target_speed, "controllers": []})[
                "controllers"
            ].append(entry)
    course_rows = []
    for name in s.courses:
        say(f"course {name}: {s.course_worlds} worlds ...")
        course_rows.append(course_row(dog, name, worlds=s.course_worlds, threads=threads, device=device))
    say(f"throughput: {s.throughput_worlds} worlds x {s.throughput_seconds:g} s, warpquad and MuJoCo ...")
    tp = TP.run(worlds=s.throughput_worlds, seconds=s.throughput_seconds, device=device, with_mujoco=True, cold=False)
    cores = tp["machine"]["cores"]
    key = f"threads_{cores}" if device.startswith("cpu") else device
    throughput = {
        "scene": tp["scene"],
        "worlds": tp["worlds"],
        "seconds": tp["seconds"],
        "warpquad_env_steps_per_s": tp["warpquad"][key]["env_steps_per_s"],
        "mujoco_env_steps_per_s": tp["mujoco"][f"threads_{cores}"]["env_steps_per_s"],
        "ratio_vs_mujoco": tp["ratio_vs_mujoco_all_cores"],
        "ratio_vs_mujoco_per_core": tp.get("ratio_vs_mujoco_per_core"),
        "warpquad_us_per_env_step_1_core": tp["warpquad"].get("threads_1", {}).get("us_per_env_step"),
        "mujoco_us_per_env_step_1_core": tp["mujoco"]["threads_1"]["us_per_env_step"],
        "controller_overhead": tp["controller_overhead"],
        "controller_env_steps_per_s": tp["warpquad_controller"][key]["env_steps_per_s"],
        "flops_per_step": tp["flops_per_step"],
        "standing_ok": all(r["standing_ok"] for e in ("warpquad", "mujoco") for r in tp[e].values()),
    }
    return {
        "benchmark": "bench",
        "mode": "quick" if quick else "full",
        "machine": machine_info(device),
        "settings": asdict(s),
        "throughput": throughput,
        "gaits": rows,
        "courses": course_rows,
        "wall_s": time.perf_counter() - t_start,
        # the same sweeps in bench push's layout (write_results: results/robustness.*)
        "robustness": {
            "benchmark": "robustness",
            "machine": machine_info(device),
            "config": s.push.__dict__,
            "gaits": list(robust.values()),
            "wall_s": sum(c["wall_s"] for g in robust.values() for c in g["controllers"]),
        },
    }


def finite_figures(res: dict) -> list[str]:
    """Names of the figures that are not finite numbers (empty when the table is sound)."""
    bad = []

    def walk(x, name):
        if isinstance(x, bool) or x is None or isinstance(x, str):
            return
        if isinstance(x, (int, float)):
            if not math.isfinite(x):
                bad.append(name)
        elif isinstance(x, dict):
            for k, v in x.items():
                walk(v, f"{name}.{k}")
        elif isinstance(x, list):
            for i, v in enumerate(x):
                walk(v, f"{name}[{i}]")

    walk(res["throughput"], "throughput")
    for r in res["gaits"]:
        walk({k: v for k, v in r.items() if k != "settings"}, f"gaits[{r['gait']}/{r['params']}]")
    return bad


def _num(x, scale, fmt):
    return "-" if x is None else format(x * scale, fmt)


def format_report(res: dict, command: str | None = None) -> str:
    """Markdown: machine and commit, the gait table, the throughput lines."""
    m = res["machine"]
    s = res["settings"]
    tp = res["throughput"]
    out = [
        f"Machine: {m['cpu']} ({m['cores']} cores), {m['platform']}; warp {m['warp']}, "
        f"mujoco {m.get('mujoco', '-')}; commit {m['commit']}.",
        f"Mode: {res['mode']}; wall time {res['wall_s']:.0f} s" + (f"; made by `{command}`." if command else "."),
        "",
        f"Each row: {s['worlds']} start perturbations x {s['seconds']:g} s from a standing start, measured after "
        f"{s['measured_after']:g} s; push: the weakest of the 8 (front/rear leg frame x front/back/left/right) "
        f"held {s['push']['duration']:g} s, {s['push']['phases']} start phase(s), every force up to it survived "
        f'(a ladder of {s["push"]["tol"]:g}-N steps up to {s["push"]["max_force"]:g} N); "fails unpushed": '
        f"with no push the controller already falls or runs more than {s['push']['speed_tol'] * 100:.0f}% "
        "off its target speed in the sweep's own "
        f"rollout. Throughput columns are those rollouts' own ({s['worlds']} worlds: a small batch).",
        "",
        "| gait | params | fell | speed [m/s] (target) | phase err | duty err | f_obj | f_d [m] | f_v [m/s] "
        "| f_h [m/s^2] | f_r [deg] | max push [N] | random pushes survived | steps up / down [cm] "
        "| max pen. [mm] | slip [m/s] | env-steps/s | sim s / wall s |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in res["gaits"]:
        push = (
            (">= " if r["push_at_search_limit"] and r["max_push_n"] >= s["push"]["max_force"] else "")
            + f"{r['max_push_n']:.0f}"
            + ("" if r["unpushed_ok"] else " (fails unpushed)")
        )
        out.append(
            f"| {r['gait']} | {r['params'].replace('_', '-')} | {r['fallen_worlds']}/{r['worlds']} | "
            f"{r['mean_speed']:.2f} ({r['target_speed']:g}) | {r['footfall_phase_error']:.3f} | "
            f"{r['duty_factor_error']:.3f} | {r['f_obj']:.2f} | {r['f_d']:.3f} | {r['f_v']:.3f} | "
            f"{r['f_h']:.2f} | {r['f_r']:.2f} | {push} | {100 * r['random_push_survived']:.0f}% at "
            f"{r['random_push_n']:g} N | {100 * r['step_up_m']:.0f} / {100 * r['step_down_m']:.0f} | "
            f"{_num(r['footing']['max_penetration_m'], 1e3, '.1f')} | "
            f"{_num(r['footing']['stance_slip_median_worst'], 1.0, '.3f')} | {r['env_steps_per_s']:,.0f} | "
            f"{r['sim_s_per_wall_s']:.0f} |"
        )
    if any(r.get("skills") for r in res["gaits"]):
        out += [
            "",
            f"Skills (warpquad.skills; {s['skill_starts']} starts x {s['skill_seconds']:g} s each): passed / starts. "
            "Turning left and right at the gait's rate after 4 s straight (passed: no fall, heading rate within 15% "
            "and speed along the path within 15% over the turn's second half; the measured rate in brackets); "
            "slopes of +-8 degrees (walk, trot, pace) and rough ground (2 cm RMS walk, trot, pace; 1 cm the others): "
            "passed = no fall and at least half the target speed along the path over the run's second half.",
            "",
            "| gait | params | turn left [deg/s] | turn right [deg/s] | slope up | slope down | rough |",
            "| --- | --- | --- | --- | --- | --- | --- |",
        ]
        for r in res["gaits"]:
            by = {t["name"]: t for t in r.get("skills", [])}

            def cell(name, by=by):
                t = by.get(name)
                if t is None:
                    return "-"
                txt = f"{t['passed']}/{t['starts']}"
                if t["kind"] == "turn":
                    rate = "-" if t["turn_rate_deg"] is None else f"{t['turn_rate_deg']:.0f}"
                    txt += f" ({rate} of {t['turn_rate_target_deg']:.0f})"
                return txt

            out.append(
                f"| {r['gait']} | {r['params'].replace('_', '-')} | {cell('turn left')} | {cell('turn right')} | "
                f"{cell('slope up')} | {cell('slope down')} | {cell('rough')} |"
            )
    if res.get("courses"):
        out += [
            "",
            f"Courses (scenes/courses, hand-set controllers, {res['courses'][0]['worlds']} starts each"
            + (
                ", their switches spread over the first gait's stride"
                if any(c.get("switch_spread_s") for c in res["courses"])
                else ""
            )
            + "): falls, the worst segment's speed and turn-rate errors over each segment's second half, the "
            "slowest transition to settle (strides of the new gait), and to settle its gait graph alone.",
            "",
            "| course | terrain | s | fell | worst speed error | worst turn-rate error | settled within "
            "[strides] | gait graph settled within [strides] | wall [s] |",
            "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
        ]

        def pct(x):
            return "-" if x is None else f"{100 * x:.1f}%"

        for c in res["courses"]:
            st = "-" if c["worst_strides_to_settle"] is None else f"{c['worst_strides_to_settle']:.1f}"
            sg = c.get("worst_strides_to_graph")  # rows made before it have none
            out.append(
                f"| {c['course']} | {c['terrain']} | {c['duration_s']:g} | {c['fallen_worlds']}/{c['worlds']} "
                f"| {pct(c['worst_speed_error'])} | {pct(c['worst_turn_rate_error'])} | {st} | "
                f"{'-' if sg is None else f'{sg:.1f}'} | {c['wall_s']:.0f} |"
            )
    # rows redone on their own (tools/bench_gaits.py, tools/bench_courses.py)
    redone = [(f"{r['gait']} ({r['params']})", r) for r in res["gaits"]]
    redone += [(c["course"], c) for c in res.get("courses", [])]
    for name, r in redone:
        m = r.get("remeasured")
        if m:
            out.append(f"\n{name}: measured again at commit {m['commit']} ({m['cpu']}): {m['why']}")
    out += [
        "",
        f"Throughput ({tp['scene']}, {tp['worlds']} worlds, {tp['seconds']:g} s, all cores): warpquad "
        f"{tp['warpquad_env_steps_per_s']:,.0f} env-steps/s, MuJoCo {tp['mujoco_env_steps_per_s']:,.0f}: "
        f"**{tp['ratio_vs_mujoco']:.2f}x**"
        + (
            f" ({tp['ratio_vs_mujoco_per_core']:.2f}x per core: {tp['warpquad_us_per_env_step_1_core']:.2f} vs "
            f"{tp['mujoco_us_per_env_step_1_core']:.2f} us per env-step)"
            if tp.get("ratio_vs_mujoco_per_core")
            else ""
        )
        + ".",
        f"With the controller (trot): {tp['controller_env_steps_per_s']:,.0f} env-steps/s, "
        f"{tp['controller_overhead']:.2f}x the physics-only time per step. "
        f"{tp['flops_per_step']:,} flops per physics step (counted).",
        "" if tp["standing_ok"] else "\nWARNING: some standing dogs fell in the throughput run.",
    ]
    return "\n".join(out).rstrip() + "\n"


def bench_md(res: dict, command: str | None = None) -> str:
    """BENCH.md's whole text: its title, then format_report."""
    return "# warpquad bench: the six gaits\n\n" + format_report(res, command)


def write_results(res: dict, out_dir: Path, argv=None) -> list[Path]:
    """results/BENCH.md and bench.json (quick runs: BENCH_quick.md, bench_quick.json); a
    full run also writes its push and step sweeps as results/robustness.{md,json,png}
    (the layout of `warpquad bench push`), so that one run regenerates both."""
    from . import robustness as R

    out_dir = Path(out_dir)
    command = "warpquad " + " ".join(shlex.quote(a) for a in (argv if argv is not None else sys.argv[1:]))
    robust = res.get("robustness")
    res = {k: v for k, v in res.items() if k != "robustness"}
    res["command"] = command
    stem = "" if res["mode"] == "full" else "_quick"
    paths = [
        atomic_write_text(out_dir / f"bench{stem}.json", json.dumps(res, indent=2) + "\n"),
        atomic_write_text(out_dir / f"BENCH{stem}.md", bench_md(res, command)),
    ]
    if res["mode"] == "full" and robust is not None:
        paths += R.write_results(robust, out_dir, argv)
    return paths
