"""Per-gait reference features: scenes/reference/<gait>.toml.

A reference holds what the objective's data term f_d compares a rollout with: the stride
period [s], speed [m/s], duty factors and footfall phases (LF, RF, LH, RH, relative to
LH), and where motion capture exists each foot's path relative to its hip/shoulder over
the normalized cycle [m], the pelvis height and head height profiles [m].

References for trot, pace and canter are derived from the motion-capture clips
(build_from_clip / `warpquad reference`); walk and the gallops, which the clips lack,
hold published figures only (stride period, duty factors, limb phases, with citations).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import SceneError
from .io import atomic_write_text, number, read_toml, table
from .mocap import MOCAP_HIP_HEIGHT, MOCAP_LEG_BONES, Clip, MocapError, gait_features, leg_bone_lengths
from .resources import scenes_dir

MOCAP_CREDIT = (
    "Derived from motion capture by Zhang, Starke, Komura and Saito 2018 (Mode-Adaptive Neural "
    "Networks for Quadruped Motion Control), as trimmed in google-research/motion_imitation; "
    "CC BY-NC 4.0."
)
# the mocap dog's leg lengths (README bone lengths): fore 0.152+0.178+0.072, hind 0.160+0.180+0.108 [m]
MOCAP_LEG = {"front": sum(MOCAP_LEG_BONES[0]), "rear": sum(MOCAP_LEG_BONES[2])}
SCALE_MODES = ("auto", "mocap", "none")
BONE_MATCH = 0.005  # [m] a clip's thigh/shank bones within this of a skeleton's are that skeleton's


@dataclass(frozen=True)
class ClipScale:
    """Factors from a clip's lengths to warpquad's dog.

    leg (4,): each foot's path relative to its hip/shoulder (LF, RF, LH, RH): the ratio of
    leg lengths. height: heights, speeds, stride lengths and accelerations: the ratio of
    standing hip heights. mode: "mocap" (the shipped clips' dog) or "none" (the clip is
    already at warpquad's dog's size, e.g. written from a rollout by warpquad.skeleton).
    """

    leg: np.ndarray
    height: float
    mode: str


def clip_scale(clip: Clip, dog, mode: str = "auto") -> ClipScale:
    """How `clip` is scaled to `dog` (ClipScale).

    mode "mocap": the clip is of the motion-capture dog of data/mocap: foot paths by the
    ratio of leg lengths (hip/shoulder to foot centre, the controller's segment lengths,
    over MOCAP_LEG; fore and hind separately), everything else by the ratio of standing
    hip heights (dog.stand_height / MOCAP_HIP_HEIGHT). "none": factors 1. "auto": "mocap"
    when the clip's upper and lower leg bones (rigid in both skeletons) are the mocap
    dog's to BONE_MATCH, "none" when they are this dog's (warpquad.skeleton), otherwise a
    MocapError naming the clip.
    """
    if mode not in SCALE_MODES:
        raise MocapError(f"{clip.path}: clip scale must be one of {', '.join(SCALE_MODES)}, got {mode!r}")
    if mode == "auto":
        from .skeleton import standing_leg_bones

        bones = leg_bone_lengths(clip)[:, :2]
        if np.all(np.abs(bones - np.asarray(MOCAP_LEG_BONES)[:, :2]) < BONE_MATCH):
            mode = "mocap"
        elif np.all(np.abs(bones - standing_leg_bones(dog)[:, :2]) < BONE_MATCH):
            mode = "none"
        else:
            raise MocapError(
                f"{clip.path}: leg bones {np.round(bones[[0, 2]].ravel(), 3).tolist()} m (fore, hind) are "
                "neither the mocap dog's nor this dog's: say how to scale it (mocap or none)"
            )
    if mode == "none":
        return ClipScale(np.ones(4), 1.0, "none")
    from .control.model import leg_geometry

    _, seg_len, _, _ = leg_geometry(dog)
    leg = np.array([seg_len[k].sum() / MOCAP_LEG["front" if k < 2 else "rear"] for k in range(4)])
    return ClipScale(leg, float(dog.stand_height / MOCAP_HIP_HEIGHT), "mocap")


@dataclass
class Reference:
    """Reference gait features (see the module docstring). Optional parts are None."""

    gait: str
    source: str
    speed: float
    stride_period: float
    duty_factor: np.ndarray
    footfall_phase: np.ndarray
    foot_path: np.ndarray | None = None  # (4, NB, 3)
    pelvis_height: np.ndarray | None = None  # (NB,)
    head_height: np.ndarray | None = None  # (NB,)
    weights: dict | None = None  # objective weights w_d, w_v, w_h, w_r


DEFAULT_WEIGHTS = {"w_d": 100.0, "w_v": 5.0, "w_h": 0.5, "w_r": 5.0}  # Coros et al. 2011


def _vec(file, key, v, n):
    try:
        a = np.asarray(v, dtype=float)
    except (TypeError, ValueError):
        a = np.zeros(0)
    if a.shape != (n,) or not np.all(np.isfinite(a)):
        raise SceneError(file, key, f"must be {n} finite numbers")
    return a


def load_reference(gait: str, path=None) -> Reference:
    """Load scenes/reference/<gait>.toml (or `path`). SceneError names file and key."""
    path = Path(path) if path is not None else scenes_dir() / "reference" / f"{gait}.toml"
    file = str(path)
    data = read_toml(path)
    r = data.get("reference")
    if not isinstance(r, dict):
        raise SceneError(file, "reference", "missing table [reference]")
    for k in ("gait", "source", "speed", "stride_period", "duty_factor", "footfall_phase"):
        if k not in r:
            raise SceneError(file, f"reference.{k}", "missing")
    weights = dict(DEFAULT_WEIGHTS)
    for k, v in table(file, "weights", data.get("weights", {})).items():
        if k not in DEFAULT_WEIGHTS:
            raise SceneError(file, f"weights.{k}", f"unknown (allowed: {', '.join(DEFAULT_WEIGHTS)})")
        weights[k] = number(file, f"weights.{k}", v, nonnegative=True)
    ref = Reference(
        gait=str(r["gait"]),
        source=str(r["source"]),
        speed=number(file, "reference.speed", r["speed"], nonnegative=True),
        stride_period=number(file, "reference.stride_period", r["stride_period"], positive=True),
        duty_factor=_vec(file, "reference.duty_factor", r["duty_factor"], 4),
        footfall_phase=_vec(file, "reference.footfall_phase", r["footfall_phase"], 4),
        weights=weights,
    )
    cyc = data.get("cycle")
    if cyc is not None:
        table(file, "cycle", cyc)
        for k in ("pelvis_height", "head_height", "foot_path"):
            if k not in cyc:
                raise SceneError(file, f"cycle.{k}", "missing")
        nb = len(cyc["pelvis_height"]) if isinstance(cyc["pelvis_height"], list) else 0
        if nb < 4:
            raise SceneError(file, "cycle.pelvis_height", "needs at least 4 bins")
        ref.pelvis_height = _vec(file, "cycle.pelvis_height", cyc["pelvis_height"], nb)
        ref.head_height = _vec(file, "cycle.head_height", cyc["head_height"], nb)
        try:
            fp = np.asarray(cyc["foot_path"], dtype=float)
        except (TypeError, ValueError):
            fp = np.zeros(0)
        if fp.shape != (4, nb, 3) or not np.all(np.isfinite(fp)):
            raise SceneError(file, "cycle.foot_path", f"must be 4 x {nb} x 3 numbers")
        ref.foot_path = fp
    return ref


def build_from_clip(clip: Clip, gait: str, dog, *, bins: int = 20, source: str = "") -> Reference:
    """A Reference from a clip window, scaled to `dog`: foot paths by the ratio of leg
    lengths (fore and hind separately), heights by the ratio of standing hip heights."""
    f = gait_features(clip, scale=1.0, bins=bins)
    sc = clip_scale(clip, dog, "mocap")
    height_scale, leg_scale = sc.height, sc.leg
    foot_path = f["foot_path"] * leg_scale[:, None, None]
    return Reference(
        gait=gait,
        source=source or MOCAP_CREDIT,
        speed=f["speed"] * height_scale,
        stride_period=f["stride_period"],
        duty_factor=f["duty_factor"],
        footfall_phase=f["footfall_phase"],
        foot_path=foot_path,
        pelvis_height=f["pelvis_height"] * height_scale,
        head_height=f["head_height"] * height_scale,
        weights=dict(DEFAULT_WEIGHTS),
    )


def _fmt(a):
    return "[" + ", ".join(f"{float(x):.4f}" for x in np.ravel(a)) + "]"


def write_reference(ref: Reference, path, *, note: str = "") -> Path:
    """Write a Reference as TOML (atomically)."""
    lines = [
        f"# Reference features of the {ref.gait} for warpquad's objective (f_d).",
        *(f"# {ln}" for ln in note.splitlines() if ln),
        "",
        "[reference]",
        f'gait = "{ref.gait}"',
        f"source = {ref.source!r}".replace("'", '"'),
        f"speed = {ref.speed:.4f}  # m/s",
        f"stride_period = {ref.stride_period:.4f}  # s",
        f"duty_factor = {_fmt(ref.duty_factor)}  # LF, RF, LH, RH",
        f"footfall_phase = {_fmt(ref.footfall_phase)}  # relative to LH",
        "",
        "[weights]",
    ]
    for k, v in (ref.weights or DEFAULT_WEIGHTS).items():
        lines.append(f"{k} = {v}")
    if ref.foot_path is not None:
        lines += [
            "",
            "# over the normalized cycle (bin 0 = the LH footfall)",
            "[cycle]",
            f"pelvis_height = {_fmt(ref.pelvis_height)}  # m",
            f"head_height = {_fmt(ref.head_height)}  # m",
            "# each foot relative to its hip/shoulder (x forward, y left, z up) [m], LF, RF, LH, RH",
            "foot_path = [",
        ]
        for k in range(4):
            lines.append("  [" + ", ".join(_fmt(p) for p in ref.foot_path[k]) + "],")
        lines.append("]")
    return atomic_write_text(path, "\n".join(lines) + "\n")
