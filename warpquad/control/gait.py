"""Gait files: scenes/gaits/<gait>.toml -> Gait (target speed, gait graph, ParamSpace)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..constants import LEGS
from ..errors import SceneError
from ..io import read_toml
from ..resources import scenes_dir, shown_path
from .params import PARAM_NAMES, ParamSpace

GAITS = ("walk", "trot", "pace", "canter", "transverse_gallop", "rotary_gallop")


def gaits_dir() -> Path:
    """The bundled gait files (scenes/gaits); optimized/ holds the optimizer's best
    parameters per gait (benchmarks/optimization.py writes them)."""
    return scenes_dir() / "gaits"


@dataclass
class Gait:
    """A gait: its name, target speed [m/s] and the controller's parameter space."""

    name: str
    path: Path
    target_speed: float
    params: ParamSpace
    reference: str
    # how a course's transitions into this gait, and its speed changes within it, depart
    # from control/schedule.py's defaults ([transition] in the gait file): blend_strides,
    # the gait's blend [strides]; speed_up_rate, the desired speed's rise [m/s^2];
    # slowing_lag, where in a slowing ramp its blend starts (SLOWING_GAIT_LAG's share)
    transition: dict = field(default_factory=dict)

    def footfall_phase(self, vec=None) -> np.ndarray:
        """(4,) touch-down phase of LF, RF, LH, RH relative to LH's, in [0, 1)."""
        d = self.params.to_dict(self.params.default if vec is None else vec)
        td = np.array([(d[f"liftoff_{leg}"] + d[f"swing_{leg}"]) % 1.0 for leg in LEGS])
        return (td - td[2]) % 1.0

    def duty_factor(self, vec=None) -> np.ndarray:
        """(4,) fraction of the cycle each foot is on the ground, LF, RF, LH, RH."""
        d = self.params.to_dict(self.params.default if vec is None else vec)
        return np.array([1.0 - d[f"swing_{leg}"] for leg in LEGS])


# [transition] keys of a gait file: (lower, upper, unit, whether the lower bound is allowed)
TRANSITION_KEYS = {
    "blend_strides": (0.0, 10.0, "strides", False),
    "speed_up_rate": (0.0, 10.0, "m/s^2", False),
    "slowing_lag": (0.0, 1.0, "-", True),
}


def load_gait(gait) -> Gait:
    """Load a gait by name (walk, trot, pace, canter, transverse_gallop, rotary_gallop) or
    path. Raises SceneError naming file, key and problem."""
    if isinstance(gait, Gait):
        return gait
    path = Path(gait)
    if path.suffix != ".toml":
        if str(gait) not in GAITS:
            raise SceneError(str(gait), "gait", f"unknown gait (known: {', '.join(GAITS)}; or a .toml path)")
        path = gaits_dir() / f"{gait}.toml"
    file = str(path)
    data = read_toml(path)
    for k in data:
        if k not in ("gait", "params", "transition"):
            raise SceneError(file, k, "unknown key (allowed: gait, params, transition)")
    g = data.get("gait")
    if not isinstance(g, dict):
        raise SceneError(file, "gait", "missing table [gait]")
    for k in ("name", "target_speed", "reference"):
        if k not in g:
            raise SceneError(file, f"gait.{k}", "missing")
    transition = {}
    raw_tr = data.get("transition", {})
    if not isinstance(raw_tr, dict):
        raise SceneError(file, "transition", "must be a table")
    for k, v in raw_tr.items():
        if k not in TRANSITION_KEYS:
            raise SceneError(file, f"transition.{k}", f"unknown key (allowed: {', '.join(TRANSITION_KEYS)})")
        lo, hi, unit, lo_ok = TRANSITION_KEYS[k]
        number = not isinstance(v, bool) and isinstance(v, (int, float))
        if not number or not (lo <= v if lo_ok else lo < v) or not v <= hi:
            span = f"{'[' if lo_ok else '('}{lo:g}, {hi:g}]"
            raise SceneError(file, f"transition.{k}", f"must be a number in {span} {unit}, got {v!r}")
        transition[k] = float(v)
    raw = data.get("params")
    if not isinstance(raw, dict):
        raise SceneError(file, "params", "missing table [params]")
    defaults, lower, upper = {}, {}, {}
    for k, v in raw.items():
        if k not in PARAM_NAMES:
            raise SceneError(file, f"params.{k}", "unknown parameter")
        if not isinstance(v, dict) or set(v) != {"default", "lower", "upper"}:
            raise SceneError(file, f"params.{k}", "must be { default = x, lower = a, upper = b }")
        for kk in ("default", "lower", "upper"):
            if isinstance(v[kk], bool) or not isinstance(v[kk], (int, float)):
                raise SceneError(file, f"params.{k}.{kk}", f"must be a number, got {v[kk]!r}")
        defaults[k], lower[k], upper[k] = v["default"], v["lower"], v["upper"]
    space = ParamSpace(defaults, lower, upper, source=file)
    for leg in LEGS:
        i = space.index(f"swing_{leg}")
        if not (space.lower[i] > 0.0 and space.upper[i] < 1.0):
            raise SceneError(file, f"params.swing_{leg}", "bounds must lie inside (0, 1)")
    if space.lower[space.index("stride_period")] <= 0:
        raise SceneError(file, "params.stride_period.lower", "must be > 0")
    return Gait(
        name=str(g["name"]),
        path=path,
        target_speed=float(g["target_speed"]),
        params=space,
        reference=str(g["reference"]),
        transition=transition,
    )


def load_params_file(path, gait) -> np.ndarray:
    """A params TOML ([params] name = value for every parameter, or the gait-file form
    name = {default = ...}) -> flat parameter vector for `gait`; SceneError naming file
    and key on bad input (a missing parameter included)."""
    gait = load_gait(gait)
    file = str(path)
    data = read_toml(path)
    raw = data.get("params")
    if not isinstance(raw, dict):
        raise SceneError(file, "params", "missing table [params]")
    values = {k: (v["default"] if isinstance(v, dict) and "default" in v else v) for k, v in raw.items()}
    vec = gait.params.from_dict(values, source=file)
    # every parameter, so that a truncated file (or one from an older controller) is
    # refused rather than silently completed with defaults
    missing = [n for n in PARAM_NAMES if n not in values]
    if missing:
        raise SceneError(
            file,
            f"params.{missing[0]}",
            f"missing ({len(values)} of {len(PARAM_NAMES)} parameters given; a parameter file lists all)",
        )
    return vec


def optimized_params_path(gait) -> Path | None:
    """scenes/gaits/optimized/<gait>.toml if the optimizer has written one, else None."""
    p = gaits_dir() / "optimized" / f"{load_gait(gait).name}.toml"
    return p if p.exists() else None


def controllers(gait, params_file=None, compare: bool = True) -> list[tuple[str, str, np.ndarray | None]]:
    """[(label, source, params)] to evaluate for a gait: the given parameter file
    ("params"), or the hand-set defaults ("hand_set", params None) and, where the
    optimizer has written one and compare is set, scenes/gaits/optimized/<gait>.toml
    ("optimized"). source: the file, as resources.shown_path names it."""
    g = load_gait(gait)
    if params_file is not None:
        return [("params", shown_path(params_file), load_params_file(params_file, g))]
    out = [("hand_set", shown_path(g.path), None)]
    opt = optimized_params_path(g) if compare else None
    if opt is not None:
        out.append(("optimized", shown_path(opt), load_params_file(opt, g)))
    return out
