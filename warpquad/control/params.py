"""ParamSpace: the controller's named parameters <-> flat vectors, with bounds.

Every gait uses the same parameter layout (PARAM_NAMES), so one compiled rollout kernel
runs any gait, and a batch (worlds, P) can mix gaits or candidates. A gait file gives
each parameter's default and bounds; lower == upper marks a fixed parameter (the search
does not move it).
"""

from __future__ import annotations

import numpy as np

from ..constants import LEGS
from ..errors import SceneError

FRAMES = ("front", "rear")

# name: (unit, what it is). Order = position in the flat vector; the kernels read it
# through the P_* index constants generated below.
PARAMS: dict[str, tuple[str, str]] = {
    "speed": ("m/s", "desired forward speed v_d"),
    "speed_ramp": ("s", "time over which v_d ramps up from 0 at the start"),
    "start_duty": ("-", "duty factor at v = 0; it shortens to the gait graph's as v_d ramps up"),
    "stride_period": ("s", "gait cycle period T"),
    **{f"liftoff_{leg}": ("phase", f"gait phase at which {leg} lifts off") for leg in LEGS},
    **{f"swing_{leg}": ("phase", f"fraction of the cycle {leg} spends in swing (1 - duty factor)") for leg in LEGS},
    **{f"height_{f}": ("m", f"{f} leg-frame height h_LF above the ground") for f in FRAMES},
    **{f"height_amp_{f}": ("m", f"amplitude of the {f} leg-frame height over phi") for f in FRAMES},
    **{f"height_phase_{f}": ("phase", f"phase of the {f} height oscillation") for f in FRAMES},
    **{f"pitch_{f}": ("rad", f"desired pitch of the {f} leg frame (+ nose down)") for f in FRAMES},
    **{f"pitch_amp_{f}": ("rad", f"amplitude of the {f} leg-frame pitch over phi") for f in FRAMES},
    "lf_kp": ("N m/rad", "leg-frame orientation PD stiffness"),
    "lf_kd": ("N m s/rad", "leg-frame orientation PD damping"),
    "vf_kp_height": ("N/m", "height virtual force stiffness"),
    "vf_kd_height": ("N s/m", "height virtual force damping"),
    "vf_kv": ("N s/m", "velocity virtual force gain k_v"),
    **{f"fd0_{f}": ("N", f"F_D(D) forward force per {f} stance leg at D = 0") for f in FRAMES},
    **{f"fd1_{f}": ("N/m", f"F_D(D) slope in D (forward progress) for the {f} legs") for f in FRAMES},
    "sfp": ("s", "velocity-based foot placement gain s_fp"),
    "sfp_lateral": ("s", "lateral foot placement gain"),
    "path_kp": ("1/s", "steering back to the straight path: desired sideways velocity = -path_kp y"),
    **{f"fp_offset_{f}": ("m", f"forward offset of the {f} footfall target") for f in FRAMES},
    **{f"swing_height_{f}": ("m", f"peak foot clearance of a {f} swing") for f in FRAMES},
    **{f"theta_a_{f}": ("rad", f"toe-off angle of the {f} metacarpal/metatarsal (+ backward)") for f in FRAMES},
    **{f"dta_{f}": ("s", f"lead time before lift-off at which theta_a is reached ({f})") for f in FRAMES},
    **{f"theta_b_{f}": ("rad", f"foot-strike angle of the {f} metacarpal/metatarsal") for f in FRAMES},
    **{f"dtb_{f}": ("s", f"lead time before strike at which theta_b is reached ({f})") for f in FRAMES},
    "swing_gain": ("-", "scale of the dog's joint kp/kd on swing legs"),
    "stance_gain": ("-", "scale of the dog's joint kp/kd on stance knees, ankles, toes"),
    "spine_gain": ("-", "scale of the dog's spine kp/kd"),
    "neck_pitch": ("rad", "neck pitch offset (+ nose down), spread over the 3 neck joints"),
    "neck_amp": ("rad", "neck pitch amplitude over phi"),
    "neck_phase": ("phase", "neck pitch oscillation phase"),
    "head_pitch": ("rad", "head pitch offset"),
    "neck_gain": ("-", "scale of the dog's neck and head kp/kd"),
    "tail_pitch": ("rad", "tail root pitch (+ tail down)"),
    "tail_gain": ("-", "scale of the dog's tail kp/kd"),
    "gravity_comp": ("-", "fraction of gravity compensation (0 off, 1 full)"),
    "roll_kp": ("N m/rad", "leg-frame roll stiffness, through the stance legs' vertical forces"),
    "roll_kd": ("N m s/rad", "leg-frame roll damping, through the stance legs' vertical forces"),
    "speed_ki": ("N/m", "integral speed feedback: F_v grows by speed_ki x the integrated speed error"),
    "swing_retract": ("-", "last fraction of the swing in which the foot comes straight down (retraction)"),
    "stance_widen": ("s", "sideways foot placement away from the body per m/s of sideways speed"),
    "turn_spine": ("-", "fraction of a turn's geometric spine bend (chest heading ahead of the pelvis's)"),
    "load_ramp": ("s", "a stance leg's load share ramps up over this after touch-down, down before lift-off"),
    "cross_guard": ("-", "share undone of a swing foot's crossing past CROSS_MARGIN over the midline"),
    "slope_carry": (
        "-",
        "share of a slope's rise, stance foot to leg frame, added to the frame's ground",
    ),
    "step_pitch": ("-", "share of a step's rise, rear to front frame's ground, in the leg frames' pitch"),
    "flight_comp": ("-", "share of the weight a frame's flight leaves unsupported, added to its lift"),
    "rough_ki": ("-", "share of speed_ki used on rough ground (a height field)"),
    "rough_slow": (
        "1/m",
        "rough ground: desired speed / (1 + rough_slow x the ground's relief ahead)",
    ),
    "turn_frame_lateral": (
        "-",
        "share of its own turn heading in each frame's lateral-placement velocity",
    ),
    "lead_change": ("-", "> 0: turning away from its lead, the gait graph blends to its mirror image"),
    "spine_yaw_gain": ("-", "added to spine_gain about the spine joints' yaw axis alone"),
    "speed_int0": ("m", "the integrated speed error a course segment of this gait starts from (speed_ki)"),
    "speed_int0_slowing": ("-", "share of speed_int0 a slowing course segment phases in over its speed ramp"),
}
PARAM_NAMES = tuple(PARAMS)
P = len(PARAM_NAMES)
INDEX = {n: i for i, n in enumerate(PARAM_NAMES)}


class ParamSpace:
    """Named controller parameters with defaults and bounds.

    Args:
        defaults, lower, upper: dicts name -> value covering every name of PARAM_NAMES.
        source: where they came from (for messages).
    """

    def __init__(self, defaults: dict, lower: dict, upper: dict, *, source: str = "<params>"):
        self.names = PARAM_NAMES
        self.source = source
        for n in PARAM_NAMES:
            for d, what in ((defaults, "default"), (lower, "lower"), (upper, "upper")):
                if n not in d:
                    raise SceneError(source, f"params.{n}", f"missing {what}")
        self.default = np.array([float(defaults[n]) for n in PARAM_NAMES])
        self.lower = np.array([float(lower[n]) for n in PARAM_NAMES])
        self.upper = np.array([float(upper[n]) for n in PARAM_NAMES])
        for i, n in enumerate(PARAM_NAMES):
            if not self.lower[i] <= self.default[i] <= self.upper[i]:
                raise SceneError(
                    source, f"params.{n}", f"default {self.default[i]} outside [{self.lower[i]}, {self.upper[i]}]"
                )

    @property
    def size(self) -> int:
        """Number of parameters P."""
        return P

    @property
    def free(self) -> np.ndarray:
        """(P,) bool: parameters the search may move (lower < upper)."""
        return self.upper > self.lower

    def index(self, name: str) -> int:
        """Position of a parameter in the flat vector."""
        try:
            return INDEX[name]
        except KeyError:
            raise KeyError(f"unknown parameter {name!r}") from None

    def to_dict(self, vec) -> dict:
        """Flat vector (P,) -> {name: value}."""
        v = np.asarray(vec, dtype=float)
        return {n: float(v[i]) for i, n in enumerate(PARAM_NAMES)}

    def from_dict(self, values: dict, *, source: str | None = None, base=None) -> np.ndarray:
        """{name: value} (a subset is fine: the rest from base or the defaults) -> (P,).

        Raises SceneError for unknown names or values outside the bounds.
        """
        src = source or self.source
        out = (np.array(base, dtype=float) if base is not None else self.default).copy()
        for k, v in values.items():
            if k not in INDEX:
                raise SceneError(src, f"params.{k}", "unknown parameter")
            try:
                x = float(v)
            except (TypeError, ValueError):
                raise SceneError(src, f"params.{k}", f"must be a number, got {v!r}") from None
            i = INDEX[k]
            if not (self.lower[i] - 1e-12 <= x <= self.upper[i] + 1e-12):
                raise SceneError(src, f"params.{k}", f"{x} outside bounds [{self.lower[i]}, {self.upper[i]}]")
            out[i] = x
        return out

    def batch(self, params, worlds: int) -> np.ndarray:
        """params None, (P,) or (worlds, P) -> (worlds, P), bounds checked."""
        if params is None:
            return np.tile(self.default, (worlds, 1))
        a = np.asarray(params, dtype=float)
        if a.ndim == 1:
            a = np.tile(a, (worlds, 1))
        if a.shape != (worlds, P):
            from ..errors import ShapeError

            raise ShapeError(f"params: expected shape ({worlds}, {P}) or ({P},), got {np.shape(params)}")
        bad = np.argwhere((a < self.lower - 1e-9) | (a > self.upper + 1e-9))
        if bad.size:
            w, i = bad[0]
            raise SceneError(
                self.source,
                f"params.{PARAM_NAMES[i]}",
                f"world {w}: {a[w, i]} outside bounds [{self.lower[i]}, {self.upper[i]}]",
            )
        return a

    def clip(self, vec) -> np.ndarray:
        """Clamp to the bounds."""
        return np.clip(vec, self.lower, self.upper)
