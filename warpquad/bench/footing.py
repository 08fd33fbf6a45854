"""Footing of the six gaits: how deep the paws sink and how fast they slide (issue: firm
footing). Each gait's hand-set defaults, several starts x 20 s recorded at 1 kHz
(warpquad.footing), and the standing dog's rest penetration. Writes
results/footing.{md,json}."""

from __future__ import annotations

import json
import shlex
import sys
import time
from pathlib import Path

import numpy as np

from ..constants import LEGS
from ..control.gait import GAITS, load_gait
from ..footing import footing
from ..io import atomic_write_text
from ..morphology import load_dog
from ..rollout import rollout
from ..sim.simulator import Simulator
from .machine import machine_info

# the targets: peak penetration, median stance slip of every leg, rest penetration
MAX_PENETRATION = 5e-3  # [m]
MAX_SLIP = 0.03  # [m/s]
MAX_REST = 2e-3  # [m]
# the first wave's soft ground, measured the same way (10 s, 4 starts; commit cee92d6):
# the issue's own table, for the comparison
BEFORE = {
    "trot": (9.9, (0.05, 0.06, 0.10, 0.12)),
    "canter": (15.4, (0.97, 0.14, 0.10, 0.09)),
    "transverse_gallop": (22.7, None),
    "rotary_gallop": (21.3, (0.93, 0.60, 0.63, 0.19)),
}


def rest_penetration(dog, seconds: float = 3.0) -> float:
    """Deepest foot [m] of the dog standing under PD after a 10 cm drop, at the end."""
    sim = Simulator(dog, worlds=1)
    q, qd = sim.get_state()
    q[:, 2] += 0.10
    sim.set_state(q, qd)
    sim.set_pd()
    sim.step(int(seconds / sim.dt))
    c = sim.contact_state()
    sim.close()
    return float(c["depth"][0, c["feet"]].max())


def run(*, gaits=GAITS, seconds: float = 20.0, worlds: int = 4, threads=None, device="cpu", progress=None) -> dict:
    """The footing table."""
    dog = load_dog()
    rows = []
    t0 = time.perf_counter()
    for g in gaits:
        if progress:
            progress(f"{g}: {worlds} worlds x {seconds:g} s at 1 kHz ...")
        gait = load_gait(g)
        tr = rollout(dog, gait, seconds, worlds=worlds, seed=0, record_hz=1000.0, threads=threads, device=device)
        f = footing(tr, dog)
        clean = {
            k: [None if isinstance(x, float) and not np.isfinite(x) else x for x in v] if isinstance(v, list) else v
            for k, v in f.items()
        }
        pen = max(x for x in f["max_penetration_m"] if np.isfinite(x))
        slip = [x for x in f["stance_slip_median"] if np.isfinite(x)]
        rows.append(
            {
                "gait": gait.name,
                "fallen_worlds": int(tr.fallen.sum()),
                **clean,
                "max_penetration_worst_m": float(pen),
                "stance_slip_median_worst": float(max(slip)),
                "pass": bool(pen <= MAX_PENETRATION and max(slip) <= MAX_SLIP and not tr.fallen.any()),
            }
        )
    rest = rest_penetration(dog)
    return {
        "benchmark": "footing",
        "machine": machine_info(device),
        "seconds": seconds,
        "worlds": worlds,
        "rest_penetration_m": rest,
        "targets": {"max_penetration_m": MAX_PENETRATION, "slip_m_s": MAX_SLIP, "rest_penetration_m": MAX_REST},
        "gaits": rows,
        "all_pass": all(r["pass"] for r in rows) and rest <= MAX_REST,
        "wall_s": time.perf_counter() - t0,
    }


def format_report(res: dict, command: str | None = None) -> str:
    """Markdown: the table, with the soft ground's figures beside it."""
    m = res["machine"]
    t = res["targets"]
    out = ([f"Made by: `{command}`", ""] if command else []) + [
        f"Machine: {m['cpu']} ({m['cores']} cores), warp {m['warp']}, commit {m['commit']}. Hand-set defaults, "
        f"{res['worlds']} starts x {res['seconds']:g} s recorded at 1 kHz (warpquad.footing; the first 0.5 s left "
        "out). Penetration: how deep the foot sphere is in the ground. Slip: the horizontal speed of the body point "
        "at the bottom of the foot sphere (rolling removed) while the foot touches the ground, median per leg; the "
        "90th percentile shows the skids at strikes.",
        "",
        f"Targets: peak penetration <= {t['max_penetration_m'] * 1e3:g} mm, median stance slip of every leg <= "
        f"{t['slip_m_s']:g} m/s, rest penetration <= {t['rest_penetration_m'] * 1e3:g} mm. Standing rest "
        f"penetration: **{res['rest_penetration_m'] * 1e3:.2f} mm**.",
        "",
    ]
    return "\n".join(out + table_lines(res)) + "\n"


def table_lines(res: dict) -> list[str]:
    """The footing table's Markdown lines (the report's, and the README's generated block)."""
    out = [
        "| gait | fell | max penetration [mm] "
        + " ".join(LEGS)
        + " | median slip [m/s] "
        + " ".join(LEGS)
        + " | 90th pct slip [m/s] | soft ground before: max pen. [mm], median slip | pass |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]

    def f3(v):
        return " ".join("-" if x is None else f"{x:.3f}" for x in v)

    for r in res["gaits"]:
        b = BEFORE.get(r["gait"])
        before = (
            "-"
            if b is None
            else f"{b[0]:.1f}, " + ("centre 0.34" if b[1] is None else " ".join(f"{x:.2f}" for x in b[1]))
        )
        out.append(
            f"| {r['gait']} | {r['fallen_worlds']}/{res['worlds']} | "
            + " ".join("-" if x is None else f"{x * 1e3:.1f}" for x in r["max_penetration_m"])
            + f" | {f3(r['stance_slip_median'])} | {f3(r['stance_slip_p90'])} | {before} | "
            + ("yes" if r["pass"] else "no")
            + " |"
        )
    return out


def write_results(res: dict, out_dir: Path, argv=None) -> list[Path]:
    """results/footing.json and footing.md."""
    command = "warpquad " + " ".join(shlex.quote(a) for a in (argv if argv is not None else sys.argv[1:]))
    res = dict(res, command=command)
    return [
        atomic_write_text(Path(out_dir) / "footing.json", json.dumps(res, indent=2) + "\n"),
        atomic_write_text(Path(out_dir) / "footing.md", "# Footing\n\n" + format_report(res, command)),
    ]
