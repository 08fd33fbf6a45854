"""The six gaits on their own: the controller issue's acceptance table.

For each gait with its default parameters, flat ground, from a standing start: did any
world fall (a body part other than a paw on the ground, or the pelvis below 60% of its
standing height), mean forward speed after 5 s against the target (within 15%),
sideways drift (under 0.5 m), footfall phases (within 0.08 of the gait graph) and duty
factors (within 0.1).
"""

from __future__ import annotations

import json
import shlex
import sys
from pathlib import Path

import numpy as np

from ..control.gait import GAITS, load_gait
from ..io import atomic_write_text
from ..morphology import load_dog
from ..rollout import rollout
from ..trajectory import phase_distance
from .machine import machine_info

SPEED_TOL = 0.15  # relative
DRIFT_TOL = 0.5  # m
PHASE_TOL = 0.08  # cycles
DUTY_TOL = 0.1


def graph_errors(traj, gait, params=None, after: float = 5.0):
    """(W,) largest footfall-phase error [cycles] and (W,) largest duty-factor error of
    each world after `after` [s], against the gait graph of its params: None (the gait's
    defaults), (P,) for all worlds, or (W, P). An unmeasurable phase counts 0.5."""
    phase = traj.footfall_phase(after)
    duty = traj.duty_factor(after)
    P = gait.params.batch(params, traj.worlds)
    exp_phase = np.array([gait.footfall_phase(v) for v in P])
    exp_duty = np.array([gait.duty_factor(v) for v in P])
    phase_err = np.nan_to_num(phase_distance(phase, exp_phase), nan=0.5).max(axis=1)
    return phase_err, np.abs(duty - exp_duty).max(axis=1)


def evaluate_gait(
    dog, name: str, *, seconds: float, worlds: int, seed: int = 0, threads=None, device: str = "cpu", params=None
) -> dict:
    """Run one gait and measure it against its gait graph and target speed."""
    gait = load_gait(name)
    traj = rollout(dog, gait, seconds, params=params, worlds=worlds, seed=seed, threads=threads, device=device)
    after = 5.0 if seconds > 7.5 else seconds / 2
    speed = traj.mean_speed(after)
    phase = traj.footfall_phase(after)
    duty = traj.duty_factor(after)
    period = traj.stride_period(after)
    drift = traj.lateral_drift()
    exp_phase = gait.footfall_phase(params)
    exp_duty = gait.duty_factor(params)
    phase_err, duty_err = graph_errors(traj, gait, params, after)
    speed_err = np.abs(speed - gait.target_speed) / gait.target_speed
    pelvis_min = traj.body("pelvis")[0][:, :, 2].min(axis=0)
    checks = {
        "no_fall": bool(not traj.fallen.any()),
        "speed": bool(np.all(speed_err <= SPEED_TOL)),
        "drift": bool(np.all(drift < DRIFT_TOL)),
        "footfall_phase": bool(np.all(phase_err <= PHASE_TOL)),
        "duty_factor": bool(np.all(duty_err <= DUTY_TOL)),
    }
    return {
        "gait": gait.name,
        "worlds": worlds,
        "seconds": seconds,
        "measured_after_s": after,
        "target_speed": gait.target_speed,
        "fallen_worlds": int(traj.fallen.sum()),
        "fall_times": [float(t) for t in traj.fall_time[traj.fallen]],
        "pelvis_min_height": float(pelvis_min.min()),
        "mean_speed": [float(x) for x in speed],
        "speed_error": float(speed_err.max()),
        "lateral_drift": float(drift.max()),
        "expected_footfall_phase": exp_phase.tolist(),
        "footfall_phase": np.nan_to_num(phase, nan=-1).tolist(),
        "footfall_phase_error": float(phase_err.max()),
        "expected_duty_factor": exp_duty.tolist(),
        "duty_factor": duty.tolist(),
        "duty_factor_error": float(duty_err.max()),
        "stride_period": [None if not np.isfinite(x) else float(x) for x in period],
        "expected_stride_period": float(
            gait.params.to_dict(gait.params.default if params is None else params)["stride_period"]
        ),
        "checks": checks,
        "pass": all(checks.values()),
        "wall_s": traj.wall_s,
    }


def run(
    *, gaits=GAITS, seconds: float = 20.0, worlds: int = 4, seed: int = 0, threads=None, device="cpu", progress=None
) -> dict:
    """The table for the given gaits."""
    dog = load_dog()
    rows = []
    for g in gaits:
        if progress:
            progress(f"{g}: {worlds} worlds x {seconds:g} s ...")
        rows.append(evaluate_gait(dog, g, seconds=seconds, worlds=worlds, seed=seed, threads=threads, device=device))
    return {
        "benchmark": "gaits",
        "machine": machine_info(device),
        "seconds": seconds,
        "worlds": worlds,
        "seed": seed,
        "tolerances": {
            "speed_relative": SPEED_TOL,
            "drift_m": DRIFT_TOL,
            "footfall_phase": PHASE_TOL,
            "duty_factor": DUTY_TOL,
        },
        "gaits": rows,
        "all_pass": all(r["pass"] for r in rows),
    }


def format_report(res: dict, command: str | None = None) -> str:
    """Markdown table of a gaits result."""
    m = res["machine"]
    out = []
    if command:
        out += [f"Made by: `{command}`", ""]
    out += [
        f"Machine: {m['cpu']} ({m['cores']} cores), warp {m['warp']}, commit {m['commit']}. "
        f"{res['worlds']} worlds per gait, {res['seconds']:g} s from a standing start, seed {res['seed']}; "
        f"speed, phases and duty measured after {res['gaits'][0]['measured_after_s']:g} s.",
        "",
        "| gait | fell | speed [m/s] (target) | drift [m] | footfall phase LF RF LH RH (graph) | phase err "
        "| duty (graph) | duty err | stride [s] (graph) | pass |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in res["gaits"]:
        ph = " ".join("-" if x < 0 else f"{x:.2f}" for x in np.mean(r["footfall_phase"], axis=0))
        eph = " ".join(f"{x:.2f}" for x in r["expected_footfall_phase"])
        du = " ".join(f"{x:.2f}" for x in np.mean(r["duty_factor"], axis=0))
        edu = f"{np.mean(r['expected_duty_factor']):.2f}"
        per = [x for x in r["stride_period"] if x is not None]
        per_s = f"{np.mean(per):.3f}" if per else "-"
        fell = f"{r['fallen_worlds']}/{r['worlds']}"
        failed = [k for k, v in r["checks"].items() if not v]
        out.append(
            f"| {r['gait']} | {fell} | {np.mean(r['mean_speed']):.2f} ({r['target_speed']:g}) | "
            f"{r['lateral_drift']:.2f} | {ph} ({eph}) | {r['footfall_phase_error']:.3f} | {du} ({edu}) | "
            f"{r['duty_factor_error']:.3f} | {per_s} ({r['expected_stride_period']:.3f}) | "
            f"{'yes' if r['pass'] else 'no: ' + ', '.join(failed)} |"
        )
    return "\n".join(out) + "\n"


def write_results(res: dict, out_dir: Path, argv=None) -> list[Path]:
    """results/gaits.json and gaits.md, with the command that made them at the top."""
    command = "warpquad " + " ".join(shlex.quote(a) for a in (argv if argv is not None else sys.argv[1:]))
    res = dict(res, command=command)
    return [
        atomic_write_text(out_dir / "gaits.json", json.dumps(res, indent=2) + "\n"),
        atomic_write_text(out_dir / "gaits.md", "# The six gaits on their own\n\n" + format_report(res, command)),
    ]
