"""Figures of a comparison with the real dog (warpquad.compare), drawn from its JSON-ready
result only, so that every number in a figure is in the JSON.

- footfalls: the gait graph per dog, one above the other: per leg a bar from the mean
  touch-down phase for the mean duty factor, over every cycle's stance drawn thin;
- foot paths: each foot relative to its hip/shoulder in the sagittal plane (forward x,
  up z) over the mean cycle, real (its cycles thin) against each controller, RMS in cm;
- trunk and head: pelvis and head height, pelvis and head pitch (less their mean, which
  depends on where the skeleton's points sit), head acceleration over the cycle (mean ±
  sd bands), and the head's RMS acceleration per dog;
- the sheet: all three side by side (results/compare/<gait>.png).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .constants import LEGS

REAL_COLOUR = "black"
COLOURS = ["tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown"]


def _arr(x):
    """A JSON list (None for nan) as a float array."""
    return np.array(x if x is not None else np.nan, dtype=float)


def _dogs(result: dict):
    """(label, summary, colour) of the real dog and every controller that has cycles."""
    out = [("real", result["real"], REAL_COLOUR)]
    for k, r in enumerate(result["controllers"]):
        if r.get("cycles"):
            out.append((r["label"], r, COLOURS[k % len(COLOURS)]))
    return out


def draw_footfalls(fig, result: dict):
    """The gait graphs, one panel per dog, stacked."""
    dogs = _dogs(result)
    axes = fig.subplots(len(dogs), 1, sharex=True, squeeze=False)[:, 0]
    for ax, (label, s, colour) in zip(axes, dogs):
        duty = _arr(s["duty_factor"]["mean"])
        ff = _arr(s["footfall_phase"]["mean"])
        stance = s["per_cycle"]["stance"]
        n = max(1, len(stance))
        for k in range(4):
            y = 3 - k  # LF on top
            # every cycle's stance, a thin stripe each, inside the leg's row
            for c, legs in enumerate(stance):
                yy = y - 0.4 + 0.8 * (c + 0.5) / n
                for a, b in legs[k]:
                    ax.plot([a, b], [yy, yy], color=colour, alpha=0.35, lw=max(0.6, 6.0 / n), solid_capstyle="butt")
            if np.isfinite(ff[k]) and np.isfinite(duty[k]):
                a, b = ff[k], ff[k] + duty[k]
                for lo, hi in ((a, min(b, 1.0)), (0.0, b - 1.0)) if b > 1.0 else ((a, b),):
                    ax.add_patch(_rect(lo, y - 0.42, hi - lo, 0.84, colour))
        ax.set_yticks([3, 2, 1, 0], list(LEGS))
        ax.set_ylim(-0.6, 3.6)
        ax.set_xlim(0, 1)
        per = s["stride_period"]["mean"]
        sp = s["speed"]["mean"]
        title = f"{label}: {s['cycles']} cycle(s)"
        if per is not None and sp is not None:
            title += f", stride {per:.3f} s, {sp:.2f} m/s"
        ax.set_title(title, fontsize=9, loc="left")
        ax.grid(axis="x", alpha=0.3)
    axes[-1].set_xlabel("gait cycle (0 = left-hind touch-down)")
    fig.suptitle("Footfalls: mean stance (box), each cycle's (stripes)", fontsize=10)


def _rect(x, y, w, h, colour):
    from matplotlib.patches import Rectangle

    return Rectangle((x, y), w, h, fill=False, edgecolor=colour, lw=1.6)


def draw_foot_paths(fig, result: dict):
    """Each foot relative to its hip/shoulder, sagittal plane, real against controllers."""
    axes = fig.subplots(2, 2, squeeze=False)
    real = result["real"]
    rpaths = _arr(real["curves"]["foot_path"]["mean"])  # (4, S, 3)
    per_cycle = real["per_cycle"].get("foot_path")
    for k in range(4):
        ax = axes[k // 2, k % 2]
        if per_cycle is not None:
            for fp in per_cycle:
                p = _arr(fp[k])
                ax.plot(_closed(p[:, 0]) * 100, _closed(p[:, 2]) * 100, color="0.6", lw=0.7, alpha=0.7)
        ax.plot(_closed(rpaths[k, :, 0]) * 100, _closed(rpaths[k, :, 2]) * 100, color=REAL_COLOUR, lw=2.0, label="real")
        ax.plot(rpaths[k, 0, 0] * 100, rpaths[k, 0, 2] * 100, "o", color=REAL_COLOUR, ms=4)
        for label, s, colour in _dogs(result)[1:]:
            p = _arr(s["curves"]["foot_path"]["mean"])[k]
            rms = s["foot_path_rms_cm"][k]
            name = f"{label}: RMS {rms:.1f} cm" if rms is not None else label
            ax.plot(_closed(p[:, 0]) * 100, _closed(p[:, 2]) * 100, color=colour, lw=1.6, label=name)
            ax.plot(p[0, 0] * 100, p[0, 2] * 100, "o", color=colour, ms=4)
        ax.set_title(f"{LEGS[k]} (relative to the {'shoulder' if k < 2 else 'hip'})", fontsize=9)
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="upper right")
        if k >= 2:
            ax.set_xlabel("forward [cm]")
        if k % 2 == 0:
            ax.set_ylabel("up [cm]")
    fig.suptitle("Foot paths (dot: left-hind touch-down; grey: the real dog's cycles)", fontsize=10)


def _closed(x):
    return np.append(x, x[0])


def draw_trunk_head(fig, result: dict):
    """Pelvis and head height and pitch, head acceleration over the cycle; head RMS acceleration."""
    axes = fig.subplots(2, 3, squeeze=False)
    panels = [
        ("pelvis_height", "pelvis height [m]", False),
        ("head_height", "head height [m]", False),
        ("head_accel", "head acceleration [m/s²]", False),
        ("pelvis_pitch", "pelvis pitch − its mean [deg]", True),
        ("head_pitch", "head pitch − its mean [deg]", True),
    ]
    dogs = _dogs(result)
    for i, (key, name, demean) in enumerate(panels):
        ax = axes[i // 3, i % 3]
        for label, s, colour in dogs:
            cu = s["curves"]
            x = _arr(cu["phase"])
            m, sd = _arr(cu[key]["mean"]), _arr(cu[key]["sd"])
            off = np.nanmean(m) if demean else 0.0
            lab = f"{label} (mean {off:+.1f}°)" if demean else label
            ax.plot(x, m - off, color=colour, lw=1.8 if label == "real" else 1.4, label=lab)
            ax.fill_between(x, m - off - sd, m - off + sd, color=colour, alpha=0.12, lw=0)
        ax.set_title(name, fontsize=9)
        ax.set_xlim(0, 1)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
        if i >= 3:
            ax.set_xlabel("gait cycle")
    ax = axes[1, 2]
    names = [d[0] for d in dogs]
    means = [d[1]["head_accel_rms"]["mean"] for d in dogs]
    sds = [d[1]["head_accel_rms"]["sd"] for d in dogs]
    ax.bar(
        range(len(dogs)),
        [np.nan if m is None else m for m in means],
        yerr=[0.0 if s is None else s for s in sds],
        color=[d[2] for d in dogs],
        alpha=0.8,
        capsize=3,
    )
    ax.set_xticks(range(len(dogs)), names, fontsize=8)
    ax.set_title("head RMS acceleration [m/s²] (± sd over cycles)", fontsize=9)
    ax.grid(axis="y", alpha=0.3)
    fig.suptitle("Trunk and head over the cycle (bands: ± sd over cycles)", fontsize=10)


DRAW = {"footfalls": draw_footfalls, "foot_paths": draw_foot_paths, "trunk_head": draw_trunk_head}
SIZES = {"footfalls": (6.0, 7.5), "foot_paths": (8.0, 7.5), "trunk_head": (12.0, 7.5)}


def figure(result: dict, which: str):
    """One of the figures (footfalls, foot_paths, trunk_head) or the sheet of all three."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if which == "sheet":
        w = sum(SIZES[k][0] for k in DRAW)
        fig = plt.figure(figsize=(w, 8.0), layout="constrained")
        subs = fig.subfigures(1, 3, width_ratios=[SIZES[k][0] for k in DRAW])
        for sub, draw in zip(subs, DRAW.values()):
            draw(sub, result)
        c = result["clip"]
        win = f" {c['window'][0]}:{c['window'][1]}" if c["window"] else ""
        fig.suptitle(f"{result['gait']}: controllers against the real dog ({c['name']}{win})", fontsize=12)
        return fig
    fig = plt.figure(figsize=SIZES[which], layout="constrained")
    DRAW[which](fig, result)
    return fig


def write_figures(result: dict, out_dir, stem: str, *, separate: bool = True) -> list[Path]:
    """<stem>.png (the sheet) and, with `separate`, <stem>_<figure>.png each; the paths."""
    import matplotlib.pyplot as plt

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for which in ["sheet", *(DRAW if separate else ())]:
        fig = figure(result, which)
        p = out / (f"{stem}.png" if which == "sheet" else f"{stem}_{which}.png")
        tmp = p.with_name(f".{p.stem}.tmp.png")
        fig.savefig(tmp, dpi=110)
        plt.close(fig)
        tmp.replace(p)
        paths.append(p)
    return paths


__all__ = ["draw_foot_paths", "draw_footfalls", "draw_trunk_head", "figure", "write_figures"]
