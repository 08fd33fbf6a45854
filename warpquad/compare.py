"""Comparison with the real dog: controllers against a motion-capture window, cycle by cycle.

Both dogs are measured by the same code on the same 27 points (the clip skeleton; the
simulated dog on it: warpquad.skeleton) at the clip's 60 fps, so that a difference is a
difference in motion, not in how it was measured (docs/compare.md):

1. The simulation (1 kHz, recorded every step) is resampled to the clip's rate
   (Trajectory.resample: point samples) from `settle` seconds on; fallen worlds are left out.
2. Foot contacts of both come from the clip's rule (mocap.foot_contacts: the toe within
   5 cm of its lowest level and slower than 0.6 m/s), not from the simulator's contact
   state, which the real dog lacks (the simulator's are reported beside, physical_contacts).
   Contact runs shorter than BLIP_FRACTION of the foot's median run are dropped (drop_blips)
   on both dogs: the simulated paw can slide at push-off and rise almost straight up, so
   the rule sees a one-frame "stance" just after lift-off that would start a bogus cycle;
   and a left-hind touch-down sooner than STRIDE_FRACTION of the median stride after the
   last one (a paw that bounced) starts no cycle (strides). Neither changes the shipped
   clips' gait windows; both counts are reported (contact_blips_dropped, strides_merged).
3. Cycles run from one left-hind touch-down to the next; a window with at most one is
   one whole cycle that loops (as mocap.gait_features has it). Per cycle: stride period,
   speed, stride length, duty factor and footfall phase per leg (the first touch-down in
   the cycle; LH = 0), and, over the normalized cycle (SAMPLES points, linear
   interpolation between frames), each foot relative to its hip/shoulder in the cycle's
   heading frame, pelvis and head heights and pitches, and the head's acceleration.
4. Head acceleration: the second derivative of the head point (HEAD_POINT) by a
   Savitzky-Golay filter (cubic, SG_WINDOW frames: 83 ms at 60 fps), the same filter on
   both dogs; gain 0.98 at 2 Hz, 0.94 at 4 Hz, 0.65 at 10 Hz, 0.10 at 20 Hz of the true
   acceleration's.
5. The real dog is scaled to the simulated one as the references are
   (reference.clip_scale): foot paths by leg length, the rest by hip height.

Spread: the mean and standard deviation over cycles (the real dog's cycles in the window;
all cycles of all starts of a controller); circular for footfall phases.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field, replace
from itertools import pairwise
from pathlib import Path

import numpy as np

from .constants import LEGS
from .errors import WarpquadError
from .footfall_pattern import classify
from .mocap import FOOT_JOINTS, JOINTS, Clip, _touchdowns, foot_contacts, is_one_cycle
from .reference import ClipScale, clip_scale
from .resources import shown_path
from .trajectory import phase_distance, phase_mean

SAMPLES = 50  # points of the normalized cycle
SG_WINDOW = 5  # frames of the Savitzky-Golay filter of the head acceleration (83 ms at 60 fps)
SG_ORDER = 3
HEAD_POINT = ("Head", "HeadSite")  # the head point: the midpoint of the skull base and the muzzle
FILTER = (
    f"Savitzky-Golay second derivative, cubic, {SG_WINDOW} frames at the clip's rate (83 ms at 60 fps), "
    "of the midpoint of Head and HeadSite; the simulation resampled to the clip's rate first"
)
BLIP_FRACTION = 0.4  # contact runs shorter than this fraction of the foot's median run are not stances
STRIDE_FRACTION = 0.5  # a left-hind touch-down sooner than this fraction of the median stride starts none
CONTACT_RULE = (
    "toe within 5 cm of its lowest level and slower than 0.6 m/s (mocap.foot_contacts), both dogs; "
    f"runs shorter than {BLIP_FRACTION:g} x the foot's median run dropped"
)
_J = {n: i for i, n in enumerate(JOINTS)}

# The windows the gaits are compared against (benchmarks/compare.py): for each, frames of
# the shipped clips that the references in scenes/reference did NOT use (held out), so the
# comparison also checks that the controllers match the dog beyond the frames they were
# tuned to. dog_trot is dog_walk03 frames 416:449 and dog_pace is dog_walk00 frames 226:265
# (the same positions to 0.01 mm after a turn about the vertical; tests/test_compare.py).
# There is no walk: the clips' "walking" is a pace (LF with LH, RF with RH; dog_walk00
# 93:586, dog_walk03 206:349), and dog_walk03 160:206 is the first steps from standing.
WINDOWS = {
    "trot": (
        "dog_walk03",
        (449, 548),
        "held out: the trot reference is dog_trot, i.e. dog_walk03 frames 416:449; these are the trot's "
        "next two whole cycles (left-hind touch-downs at 462, 499, 532), the dog slowing from 1.8 to 1.55 m/s",
    ),
    "pace": (
        "dog_walk00",
        (265, 593),
        "held out: the pace reference is dog_pace, i.e. dog_walk00 frames 226:265; these are the pace's "
        "next eight whole cycles",
    ),
    "canter": (
        "dog_run00",
        (459, 567),
        "held out: the canter reference is dog_run00 frames 430:459; these are the canter's next three "
        "whole cycles (left-hind touch-downs at 461, 488, 516, 543), at 3.6 m/s against the reference's 3.2",
    ),
}


def sg_second_derivative(x: np.ndarray, fps: float, window: int = SG_WINDOW, order: int = SG_ORDER) -> np.ndarray:
    """Second time derivative of samples x (n, ...) at fps [Hz] by a Savitzky-Golay filter
    (least-squares polynomial of `order` over `window` samples, centred); [unit/s^2];
    nan where the window does not fit (the first and last window // 2 samples)."""
    m = window // 2
    t = np.arange(-m, m + 1, dtype=float)
    c = np.linalg.pinv(np.vander(t, order + 1, increasing=True))[2] * 2.0 * fps**2
    n = x.shape[0]
    out = np.full(x.shape, np.nan)
    if n > 2 * m:
        out[m : n - m] = sum(c[k] * x[k : n - 2 * m + k] for k in range(window))
    return out


def _runs(c: np.ndarray):
    """(starts, ends) of the runs of True in a 1-d bool array, ends exclusive."""
    d = np.diff(np.concatenate([[0], c.astype(int), [0]]))
    return np.flatnonzero(d == 1), np.flatnonzero(d == -1)


def drop_blips(contacts: np.ndarray, fraction: float = BLIP_FRACTION) -> tuple[np.ndarray, np.ndarray]:
    """(contacts (F, 4) without the runs shorter than `fraction` x each foot's median run
    length (runs at either end of the series count in neither way), dropped runs per foot
    (4,))."""
    out = contacts.copy()
    dropped = np.zeros(4, dtype=int)
    n = len(contacts)
    for k in range(4):
        on, off = _runs(contacts[:, k])
        inner = (on > 0) & (off < n)
        if not inner.any():
            continue
        least = fraction * np.median(off[inner] - on[inner])
        for a, b in zip(on[inner], off[inner]):
            if b - a < least:
                out[a:b, k] = False
                dropped[k] += 1
    return out, dropped


def strides(td: np.ndarray, fraction: float = STRIDE_FRACTION) -> tuple[np.ndarray, int]:
    """(the touch-downs that start strides, how many were passed over): each at least
    `fraction` x the median interval of `td` after the last one kept."""
    if len(td) < 3:
        return td, 0
    least = fraction * np.median(np.diff(td))
    keep = [td[0]]
    for t in td[1:]:
        if t - keep[-1] >= least:
            keep.append(t)
    return np.array(keep), len(td) - len(keep)


def _at(series: np.ndarray, f: np.ndarray) -> np.ndarray:
    """series (n, ...) at fractional indices f (linear interpolation)."""
    i = np.clip(np.floor(f).astype(int), 0, series.shape[0] - 2)
    w = (f - i).reshape((-1,) + (1,) * (series.ndim - 1))
    return series[i] * (1.0 - w) + series[i + 1] * w


def _yaw_rotate(v: np.ndarray, yaw: float) -> np.ndarray:
    """Vectors (..., 3) turned by -yaw about z (into a frame heading along yaw)."""
    c, s = np.cos(yaw), np.sin(yaw)
    out = v.copy()
    out[..., 0] = c * v[..., 0] + s * v[..., 1]
    out[..., 1] = -s * v[..., 0] + c * v[..., 1]
    return out


@dataclass
class Cycles:
    """One dog's gait cycles, measured on the clip skeleton (N cycles, S samples).

    frames: (N, 2) [start, end) frame of each cycle in `positions`; period, speed,
    stride_length (N,) [s, m/s, m]; duty, footfall (N, 4) (footfall nan where a foot did
    not land in the cycle); stance: per cycle, per leg, [(start, end)] phases on the
    ground; foot_path (N, 4, S, 3) [m] relative to the hip/shoulder, heading frame;
    pelvis_height, head_height (N, S) [m]; pelvis_pitch, head_pitch (N, S) [deg],
    front up; head_accel (N, S) [m/s^2] magnitude; head_accel_rms (N,) [m/s^2].
    positions (F, 27, 3) and contacts (F, 4): the series the frames index (a looped clip:
    three periods end to end, moved on by the period's travel), scaled by height;
    blips (4,): contact runs drop_blips left out, per foot; merged: left-hind touch-downs
    that started no cycle (strides).
    """

    label: str
    fps: float
    looped: bool
    frames: np.ndarray
    period: np.ndarray
    speed: np.ndarray
    stride_length: np.ndarray
    duty: np.ndarray
    footfall: np.ndarray
    stance: list
    foot_path: np.ndarray
    pelvis_height: np.ndarray
    head_height: np.ndarray
    pelvis_pitch: np.ndarray
    head_pitch: np.ndarray
    head_accel: np.ndarray
    head_accel_rms: np.ndarray
    positions: np.ndarray = field(repr=False)
    contacts: np.ndarray = field(repr=False)
    blips: np.ndarray = field(default_factory=lambda: np.zeros(4, dtype=int))
    merged: int = 0

    @property
    def n(self) -> int:
        """Number of cycles."""
        return len(self.period)


def measure(clip: Clip, scale: ClipScale, *, looped: bool | None = None, label: str = "", samples: int = SAMPLES):
    """The gait cycles of a clip (or a simulated dog as a clip), scaled by `scale`.

    looped: the clip is one whole cycle that repeats (default: when it holds at most one
    left-hind touch-down, as mocap.gait_features decides). Cycles with a touch-down at
    either end of the clip are whole; none: an empty Cycles (n == 0).
    """
    p = clip.positions
    F = clip.frames
    if looped is None:
        looped = len(_touchdowns(foot_contacts(clip)[:, 2], False)) <= 1
    contacts = foot_contacts(clip, looped=looped)
    no_cycle = looped and not is_one_cycle(clip)  # shorter than a stride: no cycle (n == 0)
    fps = clip.fps
    p = p * scale.height  # heights, speeds and accelerations; foot paths get the leg scale below
    head = 0.5 * (p[:, _J[HEAD_POINT[0]]] + p[:, _J[HEAD_POINT[1]]])
    acc = np.linalg.norm(sg_second_derivative(head, fps), axis=-1)
    if looped:
        # three periods end to end, each moved on by a period's travel (F frames, not F - 1);
        # the acceleration is the clip's own (nan at its ends): a cut loop need not join
        # smoothly, and differentiating across the joint would add a spike
        hips = p[:, _J["Hips"]]
        travel = np.zeros(3)
        travel[:2] = (hips[-1, :2] - hips[0, :2]) * F / (F - 1)
        p = np.concatenate([p - travel, p, p + travel])
        contacts, dropped = drop_blips(np.concatenate([contacts] * 3))
        dropped //= 3  # each run of the loop counted in every copy
        acc = np.concatenate([acc] * 3)
        td = _touchdowns(contacts[:, 2], False)
        starts = td[(td >= F) & (td < 2 * F)]
        frames = [] if no_cycle else [(int(a), int(a) + F) for a in starts[:1]]
        merged = max(0, len(starts) - 1)
    else:
        contacts, dropped = drop_blips(contacts)
        td, merged = strides(_touchdowns(contacts[:, 2], False))
        frames = [(int(a), int(b)) for a, b in pairwise(td)]
    N, S = len(frames), samples
    out = {
        k: np.full(shape, np.nan)
        for k, shape in {
            "period": (N,),
            "speed": (N,),
            "stride_length": (N,),
            "duty": (N, 4),
            "footfall": (N, 4),
            "foot_path": (N, 4, S, 3),
            "pelvis_height": (N, S),
            "head_height": (N, S),
            "pelvis_pitch": (N, S),
            "head_pitch": (N, S),
            "head_accel": (N, S),
            "head_accel_rms": (N,),
        }.items()
    }
    stance = []
    u = np.arange(S) / S
    rising = np.zeros_like(contacts)
    rising[1:] = contacts[1:] & ~contacts[:-1]
    for c, (a, b) in enumerate(frames):
        n = b - a
        T = n / fps
        d = p[b, _J["Hips"]] - p[a, _J["Hips"]]
        yaw = float(np.arctan2(d[1], d[0]))
        out["period"][c] = T
        out["speed"][c] = np.hypot(d[0], d[1]) / T
        out["stride_length"][c] = np.hypot(d[0], d[1])
        cc = contacts[a:b]
        out["duty"][c] = cc.mean(axis=0)
        legs = []
        for k in range(4):
            r = np.flatnonzero(rising[a:b, k])
            if len(r):
                out["footfall"][c, k] = r[0] / n
            # runs of contact frames, each frame standing for 1/fps
            x = np.concatenate([[0], cc[:, k].astype(int), [0]])
            on, off = np.flatnonzero(np.diff(x) == 1), np.flatnonzero(np.diff(x) == -1)
            legs.append([(float(s / n), float(e / n)) for s, e in zip(on, off)])
        stance.append(legs)
        f = a + u * n
        q = _at(p, f)
        for k, (toe, hip) in enumerate(FOOT_JOINTS):
            rel = _yaw_rotate(q[:, _J[toe]] - q[:, _J[hip]], yaw) / scale.height * scale.leg[k]
            out["foot_path"][c, k] = rel
        out["pelvis_height"][c] = q[:, _J["Hips"], 2]
        out["head_height"][c] = 0.5 * (q[:, _J[HEAD_POINT[0]], 2] + q[:, _J[HEAD_POINT[1]], 2])
        for key, (j0, j1) in (("pelvis_pitch", ("Hips", "Spine1")), ("head_pitch", HEAD_POINT)):
            v = _yaw_rotate(q[:, _J[j1]] - q[:, _J[j0]], yaw)
            out[key][c] = np.degrees(np.arctan2(v[:, 2], v[:, 0]))
        out["head_accel"][c] = _at(acc, f)
        ac = acc[a:b]
        if np.isfinite(ac).sum() * 2 >= n:  # the filter's window fits at least half the cycle
            out["head_accel_rms"][c] = np.sqrt(np.nanmean(ac**2))
    return Cycles(
        label=label,
        fps=fps,
        looped=bool(looped),
        frames=np.array(frames, dtype=int).reshape(-1, 2),
        stance=stance,
        positions=p,
        contacts=contacts,
        blips=dropped,
        merged=int(merged),
        **out,
    )


def merge(parts: list, label: str) -> Cycles:
    """The cycles of several dogs (e.g. one controller's starts) as one set; the frames,
    positions and contacts are the first part's."""
    parts = [c for c in parts if c is not None and c.n]
    if not parts:
        raise ValueError("merge: no cycles")
    first = parts[0]
    cat = {
        k: np.concatenate([getattr(c, k) for c in parts])
        for k in (
            "period",
            "speed",
            "stride_length",
            "duty",
            "footfall",
            "foot_path",
            "pelvis_height",
            "head_height",
            "pelvis_pitch",
            "head_pitch",
            "head_accel",
            "head_accel_rms",
        )
    }
    blips = np.sum([c.blips for c in parts], axis=0)
    merged = sum(c.merged for c in parts)
    stance = [s for c in parts for s in c.stance]
    return replace(first, label=label, stance=stance, blips=blips, merged=merged, **cat)


# ------------------------------------------------------------------------------------
# Summaries


def _circ_sd(x, mean, axis=0):
    return np.sqrt(np.nanmean(phase_distance(x, mean) ** 2, axis=axis))


def _stats(x) -> dict:
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    if not len(x):
        return {"mean": np.nan, "sd": np.nan, "min": np.nan, "max": np.nan}
    return {"mean": x.mean(), "sd": x.std(), "min": x.min(), "max": x.max()}


def _nanmean(x, axis=0):
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # all-nan columns stay nan
        return np.nanmean(x, axis=axis), np.nanstd(x, axis=axis)


def sagittal_rms(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(4,) RMS over the cycle of the sagittal (forward x, up z) distance between two
    foot paths (4, S, 3) [m]."""
    d = (a - b)[..., [0, 2]]
    return np.sqrt(np.nanmean((d**2).sum(axis=-1), axis=-1))


def summarize(cy: Cycles, real_mean_path: np.ndarray | None = None, *, per_cycle_paths: bool = False) -> dict:
    """JSON-ready summary of a set of cycles: scalars (mean, sd, min, max over cycles),
    per-leg means and sds, mean curves over the normalized cycle with their sds, and the
    per-cycle values. foot_path_rms_cm: against `real_mean_path` (4, S, 3) if given, else
    each cycle against the set's own mean (the real dog's scatter about itself)."""
    ff_mean = phase_mean(cy.footfall)
    ff_mean[2] = 0.0
    fp_mean, fp_sd = _nanmean(cy.foot_path)
    ref = fp_mean if real_mean_path is None else real_mean_path
    per_cycle = np.array([sagittal_rms(fp, ref) for fp in cy.foot_path]) * 100.0
    if real_mean_path is None:
        rms = _nanmean(per_cycle)[0]
    else:
        rms = sagittal_rms(fp_mean, real_mean_path) * 100.0
    curves = {"phase": np.arange(cy.foot_path.shape[2]) / cy.foot_path.shape[2]}
    curves["foot_path"] = {"mean": fp_mean, "sd": fp_sd}
    for k in ("pelvis_height", "head_height", "pelvis_pitch", "head_pitch", "head_accel"):
        m, s = _nanmean(getattr(cy, k))
        curves[k] = {"mean": m, "sd": s}
    duty_m, duty_s = _nanmean(cy.duty)
    pattern = _pattern(ff_mean, duty_m)
    out = {
        "label": cy.label,
        "cycles": cy.n,
        "contact_blips_dropped": cy.blips,
        "strides_merged": cy.merged,
        "stride_period": _stats(cy.period),
        "speed": _stats(cy.speed),
        "stride_length": _stats(cy.stride_length),
        "duty_factor": {"mean": duty_m, "sd": duty_s},
        "footfall_phase": {"mean": ff_mean, "sd": _circ_sd(cy.footfall, ff_mean)},
        # which gait the mean cycle's timing is (warpquad.footfall_pattern); None if a foot
        # made no footfall
        "footfall_pattern": None if pattern is None else {"gait": pattern.gait, "label": pattern.label},
        "head_accel_rms": _stats(cy.head_accel_rms),
        "foot_path_rms_cm": rms,
        "foot_path_rms_cm_per_cycle": {"mean": _nanmean(per_cycle)[0], "sd": _nanmean(per_cycle)[1]},
        "foot_path_rms_against": "the real dog's mean cycle" if real_mean_path is not None else "its own mean cycle",
        "curves": curves,
        "per_cycle": {
            "period": cy.period,
            "speed": cy.speed,
            "duty_factor": cy.duty,
            "footfall_phase": cy.footfall,
            "head_accel_rms": cy.head_accel_rms,
            "stance": cy.stance,
        },
    }
    if per_cycle_paths:
        out["per_cycle"]["foot_path"] = cy.foot_path
    return out


def _pattern(footfall_phase: np.ndarray, duty_factor: np.ndarray):
    """The footfall pattern of a mean cycle, or None where a foot made no footfall."""
    try:
        return classify(footfall_phase, duty_factor)
    except ValueError:
        return None


def errors_vs_real(sim: dict, real: dict) -> dict:
    """Differences of a controller's summary from the real dog's: footfall phase (circular
    distance, cycles), duty factor, stride period [s] and speed [m/s] (sim - real), foot
    path RMS [cm], head RMS acceleration ratio (sim / real)."""
    ph = phase_distance(sim["footfall_phase"]["mean"], real["footfall_phase"]["mean"])
    return {
        "footfall_phase": ph,
        "footfall_phase_max": np.nanmax(ph) if np.isfinite(ph).any() else np.nan,
        "duty_factor": np.asarray(sim["duty_factor"]["mean"]) - np.asarray(real["duty_factor"]["mean"]),
        "stride_period": sim["stride_period"]["mean"] - real["stride_period"]["mean"],
        "speed": sim["speed"]["mean"] - real["speed"]["mean"],
        "foot_path_rms_cm": sim["foot_path_rms_cm"],
        "head_accel_ratio": sim["head_accel_rms"]["mean"] / real["head_accel_rms"]["mean"],
    }


def to_json(x, digits: int = 6):
    """Numbers and arrays to JSON-ready lists, rounded to `digits` significant digits;
    nan and inf to None."""
    if isinstance(x, dict):
        return {str(k): to_json(v, digits) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [to_json(v, digits) for v in x]
    if isinstance(x, np.ndarray):
        return to_json(x.tolist(), digits)
    if isinstance(x, (bool, np.bool_)):
        return bool(x)
    if isinstance(x, (int, np.integer)):
        return int(x)
    if isinstance(x, (float, np.floating)):
        v = float(x)
        return float(f"{v:.{digits}g}") if np.isfinite(v) else None
    return x


# ------------------------------------------------------------------------------------
# Running a comparison


@dataclass
class Comparison:
    """A comparison's numbers (result: JSON-ready once through to_json) and what made them:
    the rollout (traj), the clip window, the real and simulated cycles, the dog."""

    result: dict
    traj: object
    clip: Clip
    real: Cycles
    sims: list  # per controller: a list of Cycles (None for a fallen start) per start
    dog: object
    labels: list
    settle: float
    scale: ClipScale


def label_for(path, taken) -> str:
    """A prim-safe label for a params file: its stem (letters, digits, _), unique among `taken`."""
    base = re.sub(r"[^A-Za-z0-9_]", "_", Path(str(path)).stem) or "params"
    if base[0].isdigit():
        base = "p_" + base
    label, k = base, 2
    while label in taken:
        label, k = f"{base}_{k}", k + 1
    return label


def compare(
    dog,
    gait,
    clip,
    *,
    window=None,
    controllers=None,
    seconds: float = 10.0,
    settle: float = 4.0,
    starts: int = 3,
    seed: int = 0,
    scale: str = "auto",
    samples: int = SAMPLES,
    threads=None,
    device: str = "cpu",
    note: str = "",
    progress=None,
) -> Comparison:
    """Compare controllers of a gait with a motion-capture window.

    Args:
        dog: the Morphology.
        gait: a gait name or file (control.gait.load_gait).
        clip: a clip path or shipped name (mocap.load_clip), or a Clip.
        window: (A, B) frames of the clip, or None for all of it.
        controllers: [(label, source, params or None)] (control.gait.controllers; default:
            hand-set and, where it exists, optimized).
        seconds: simulated time per start [s]; settle: the start left out [s].
        starts: starts per controller (seeded small perturbations of the standing start).
        seed: the starts' generator seed.
        scale: how the clip is scaled to the dog (reference.clip_scale: auto, mocap, none).
        samples: points of the normalized cycle.
        note: why this window (kept in the result and the report).
        progress: callback(message) once the inputs are checked, before the rollouts.

    Returns:
        A Comparison; WarpquadError (one line naming the clip and window) when the window
        holds no whole cycle.
    """
    from .control.gait import controllers as default_controllers
    from .control.gait import load_gait
    from .mocap import load_clip
    from .rollout import rollout
    from .skeleton import clip_from_trajectory

    gait = load_gait(gait)
    full = clip if isinstance(clip, Clip) else load_clip(clip)
    win = full.window(*window) if window is not None else full
    where = f"{full.path}" + (f": window {window[0]}:{window[1]}" if window is not None else "")
    if not settle >= 0 or not seconds > settle:
        raise WarpquadError(f"compare: --seconds ({seconds:g}) must exceed --settle ({settle:g}) >= 0")
    if starts < 1:
        raise WarpquadError(f"compare: --starts must be >= 1, got {starts}")
    sc = clip_scale(win, dog, scale)
    real = measure(win, sc, label="real", samples=samples)
    if real.n == 0:
        raise WarpquadError(
            f"{where}: no whole gait cycle (needs two left-hind touch-downs, or one in a one-cycle loop)"
        )
    ctrl = list(controllers) if controllers is not None else default_controllers(gait)
    labels = [c[0] for c in ctrl]
    if progress is not None:
        progress(
            f"compare: {gait.name}, {real.n} real cycle(s); {len(ctrl)} controller(s) x {starts} start(s) "
            f"x {seconds:g} s ..."
        )
    P = np.vstack([np.repeat(gait.params.batch(p, 1), starts, axis=0) for _, _, p in ctrl])
    traj = rollout(
        dog,
        gait,
        seconds,
        params=P,
        worlds=len(P),
        seed=seed,
        record_hz=1000.0,  # every 1 ms step: the 60 Hz samples interpolate neighbouring steps only
        features_from=settle,
        threads=threads,
        device=device,
    )
    none = ClipScale(np.ones(4), 1.0, "none")
    sims = []
    for c in range(len(ctrl)):
        runs = []
        for s in range(starts):
            w = c * starts + s
            if traj.fallen[w]:
                runs.append(None)
                continue
            sim_clip = clip_from_trajectory(traj, dog, w, fps=win.fps, start=settle)
            runs.append(measure(sim_clip, none, looped=False, label=f"{labels[c]} start {s}", samples=samples))
        sims.append(runs)

    real_sum = summarize(real, per_cycle_paths=True)
    real_path = real_sum["curves"]["foot_path"]["mean"]
    rows = []
    for c, (label, source, _) in enumerate(ctrl):
        ws = list(range(c * starts, (c + 1) * starts))
        ok = [w for w in ws if not traj.fallen[w]]
        entry = {
            "label": label,
            "source": str(source),
            "starts": starts,
            "fallen": int(sum(bool(traj.fallen[w]) for w in ws)),
            "fall_times": [float(traj.fall_time[w]) for w in ws if traj.fallen[w]],
        }
        parts = [r for r in sims[c] if r is not None and r.n]
        if parts:
            sm = summarize(merge(parts, label), real_path)
            entry.update(sm)
            entry["vs_real"] = errors_vs_real(sm, real_sum)
        else:
            entry["cycles"] = 0
        if ok:
            # the simulator's own contact state and the objective's head term, for reference
            entry["physical_contacts"] = {
                "duty_factor": np.nanmean(traj.duty_factor(settle)[ok], axis=0),
                "footfall_phase": phase_mean(traj.footfall_phase(settle)[ok]),
                "stride_period": np.nanmean(traj.stride_period(settle)[ok]),
            }
            entry["head_accel_rms_objective"] = float(np.mean(traj.features["head_accel_rms"][ok]))
        rows.append(entry)
    result = {
        "gait": gait.name,
        "clip": {
            "path": shown_path(full.path),
            "name": Path(str(full.path)).name,
            "window": list(window) if window is not None else None,
            "note": note,
            "frames": win.frames,
            "fps": win.fps,
            "looped": real.looped,
            "cycle_frames": real.frames,
            "scale": {"mode": sc.mode, "leg": sc.leg, "height": sc.height},
        },
        "settings": {
            "seconds": seconds,
            "settle": settle,
            "starts": starts,
            "seed": seed,
            "samples": samples,
            "record_hz": 1000.0,
            "compared_at_hz": win.fps,
            "head_filter": FILTER,
            "contact_rule": CONTACT_RULE,
            "legs": list(LEGS),
        },
        "real": real_sum,
        "controllers": rows,
    }
    return Comparison(
        result=to_json(result),
        traj=traj,
        clip=win,
        real=real,
        sims=sims,
        dog=dog,
        labels=labels,
        settle=settle,
        scale=sc,
    )


# ------------------------------------------------------------------------------------
# Tables


def _pm(s: dict | None, fmt: str = ".2f", sd: bool = True) -> str:
    if s is None or s.get("mean") is None:
        return "-"
    if not sd or s.get("sd") is None:
        return f"{s['mean']:{fmt}}"
    return f"{s['mean']:{fmt}} ± {s['sd']:{fmt}}"


def _leg(d: dict | None, k: int, fmt: str = ".2f") -> str:
    if not d or d.get("mean") is None or d["mean"][k] is None:
        return "-"
    sd = d.get("sd")
    if sd is None or sd[k] is None:
        return f"{d['mean'][k]:{fmt}}"
    return f"{d['mean'][k]:{fmt}} ± {sd[k]:{fmt}}"


def format_table(result: dict) -> str:
    """The comparison table (markdown): per dog the mean ± sd over cycles."""
    head = (
        "| dog | cycles | speed [m/s] | stride period [s] | stride length [m] | "
        + " | ".join(f"duty {leg}" for leg in LEGS)
        + " | "
        + " | ".join(f"footfall {leg}" for leg in LEGS if leg != "LH")
        + " | "
        + " | ".join(f"foot path RMS {leg} [cm]" for leg in LEGS)
        + " | head RMS accel. [m/s²] |"
    )
    lines = [head, "|" + "---|" * (head.count("|") - 1)]
    for r in [result["real"], *result["controllers"]]:
        if not r.get("cycles"):
            lines.append(f"| {r['label']} | 0 (fell {r.get('fallen', 0)} of {r.get('starts', 0)}) |" + " - |" * 15)
            continue
        rms = r["foot_path_rms_cm"]
        sd = r["foot_path_rms_cm_per_cycle"]["sd"]
        cells = [
            r["label"],
            str(r["cycles"]),
            _pm(r["speed"]),
            _pm(r["stride_period"], ".3f"),
            _pm(r["stride_length"]),
            *(_leg(r["duty_factor"], k) for k in range(4)),
            *(_leg(r["footfall_phase"], k) for k in (0, 1, 3)),
            *(
                "-" if rms[k] is None else f"{rms[k]:.1f}" + (" (self)" if r is result["real"] else f" ± {sd[k]:.1f}")
                for k in range(4)
            ),
            _pm(r["head_accel_rms"], ".1f"),
        ]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def format_report(result: dict) -> str:
    """A markdown report: what was compared, how, the table, the differences from the real dog."""
    c = result["clip"]
    s = result["settings"]
    win = f"frames {c['window'][0]}:{c['window'][1]}" if c["window"] else "all frames"
    sc = c["scale"]
    scale = (
        f"scaled to warpquad's dog as the references are: foot paths x {sc['leg'][0]:.3f} (fore), "
        f"x {sc['leg'][2]:.3f} (hind), heights and speeds x {sc['height']:.4f}"
        if sc["mode"] == "mocap"
        else "at warpquad's dog's size (not scaled)"
    )
    lines = [
        f"# {result['gait']}: controllers against the real dog",
        "",
        *([f"Made by: `{result['made_by']}`", ""] if result.get("made_by") else []),
        *([f"**{result['status']}**", ""] if result.get("status") else []),
        *([f"- Window: {c['note']}."] if c.get("note") else []),
        f"- Real dog: `{c['name']}`, {win} ({c['frames']} frames at {c['fps']:g} fps), "
        f"{result['real']['cycles']} cycle(s) (left-hind touch-down to touch-down"
        + (", one looped cycle" if c["looped"] else "")
        + f"), {scale}.",
        f"- Simulated: {s['starts']} start(s) per controller, {s['seconds']:g} s each, the first {s['settle']:g} s "
        f"left out, recorded at 1 kHz and resampled to {s['compared_at_hz']:g} Hz.",
        f"- Contacts: {s['contact_rule']}.",
        f"- Head acceleration: {s['head_filter']}.",
        "- Footfall pattern of each dog's mean cycle (warpquad.footfall_pattern): "
        + "; ".join(
            f"{r['label']}: {(r.get('footfall_pattern') or {}).get('label', '-')}"
            for r in [result["real"], *result["controllers"]]
        )
        + ".",
        "- Spread: mean ± standard deviation over cycles (footfall phases: circular). Foot-path RMS: sagittal "
        "distance between mean cycles, simulated against real; the real dog's row is its cycles' scatter about "
        "its own mean.",
        "",
        format_table(result),
        "",
        "| controller | fell | footfall phase error LF RF RH [cycles] | duty error LF RF LH RH | "
        "period error [s] | speed error [m/s] | head accel. sim/real | contacts by the simulator: duty; footfall |",
        "|---|---|---|---|---|---|---|---|",
    ]

    def fmt(v, f=".2f"):
        return "-" if v is None else f"{v:{f}}"

    for r in result["controllers"]:
        e = r.get("vs_real")
        pc = r.get("physical_contacts")
        phys = (
            " ".join(fmt(x) for x in pc["duty_factor"]) + "; " + " ".join(fmt(x) for x in pc["footfall_phase"])
            if pc
            else "-"
        )
        if e is None:
            lines.append(f"| {r['label']} | {r['fallen']} of {r['starts']} | - | - | - | - | - | {phys} |")
            continue
        lines.append(
            f"| {r['label']} | {r['fallen']} of {r['starts']} | "
            + " ".join(fmt(e["footfall_phase"][k]) for k in (0, 1, 3))
            + " | "
            + " ".join(fmt(x, "+.2f") for x in e["duty_factor"])
            + f" | {fmt(e['stride_period'], '+.3f')} | {fmt(e['speed'], '+.2f')} | {fmt(e['head_accel_ratio'])} | "
            + phys
            + " |"
        )
    return "\n".join(lines) + "\n"


def write_results(cmp: Comparison | dict, out_dir, stem: str | None = None, *, separate: bool = True) -> list[Path]:
    """Write <stem>.json (every number, the figures' included), <stem>.md (the report) and
    <stem>.png (all figures on one sheet), and with `separate` the figures one by one:
    <stem>_footfalls.png, <stem>_foot_paths.png, <stem>_trunk_head.png. Returns the paths."""
    import json

    from .compare_figures import write_figures
    from .io import atomic_write_text

    result = cmp.result if isinstance(cmp, Comparison) else cmp
    stem = stem or result["gait"]
    out = Path(out_dir)
    paths = [
        atomic_write_text(out / f"{stem}.json", json.dumps(result, indent=1) + "\n"),
        atomic_write_text(out / f"{stem}.md", format_report(result)),
    ]
    return paths + write_figures(result, out, stem, separate=separate)


# ------------------------------------------------------------------------------------
# The real dog beside the simulated ones in one USD stage


def _crop(traj, t0: float):
    """The trajectory from t0 [s] on, its time starting at 0."""
    sel = traj.time >= t0 - 1e-9
    return replace(
        traj,
        time=traj.time[sel] - traj.time[sel][0],
        body_pos=traj.body_pos[sel],
        body_quat=traj.body_quat[sel],
        foot_contact=traj.foot_contact[sel],
    )


def _phase_at_start(cy: Cycles) -> float:
    """The gait phase (relative to LH touch-down) of a non-looped dog's first frame, from
    its first cycle: its touch-down is a frames in, one cycle lasts b - a frames."""
    a, b = cy.frames[0]
    return float((-a / (b - a)) % 1.0)


def rigid_at(P: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Skeleton positions (F, 27, 3) at fractional frames f, rigid: the Hips interpolated
    linearly, then each bone (mocap.BONES, root first) at its median length along its
    direction interpolated between the frames (normalized), so that capsules of those
    lengths span their joints at every time, not only at the clip's own frames."""
    from .mocap import BONES

    i = np.clip(np.floor(f).astype(int), 0, P.shape[0] - 2)
    w = (f - i)[:, None]
    out = np.empty((len(f), P.shape[1], 3))
    out[:, _J["Hips"]] = _at(P[:, _J["Hips"]], f)
    for a, b in BONES:
        seg = P[:, _J[b]] - P[:, _J[a]]
        length = np.median(np.linalg.norm(seg, axis=-1))
        d = seg[i] * (1.0 - w) + seg[i + 1] * w
        n = np.linalg.norm(d, axis=-1, keepdims=True)
        out[:, _J[b]] = out[:, _J[a]] + np.where(n > 1e-12, d / np.maximum(n, 1e-12) * length, 0.0)
    return out


def real_playback(real: Cycles, times: np.ndarray, phase: float):
    """(positions (T, 27, 3), contacts (T, 4), start frame) of the real dog at stage times
    [s], played at real speed over its window's whole cycles end to end (each repeat moved
    on by the cycles' travel), starting at the frame whose phase in its first cycle is
    `phase`; rigid between frames (rigid_at). Positions are in the clip's frame, turned so
    the cycles' travel is +x."""
    td0, tdK = int(real.frames[0, 0]), int(real.frames[-1, 1])
    P = real.positions
    L = tdK - td0
    travel = P[tdK, _J["Hips"]] - P[td0, _J["Hips"]]
    travel[2] = 0.0
    yaw = float(np.arctan2(travel[1], travel[0]))
    first = real.frames[0, 1] - real.frames[0, 0]
    f0 = td0 + phase * first
    f = f0 + np.asarray(times) * real.fps
    m = np.floor((f - td0) / L)
    fl = f - m * L
    pos = rigid_at(P, fl) + m[:, None, None] * travel
    pos = _yaw_rotate(pos - P[td0, _J["Hips"]] * [1, 1, 0], yaw)
    contacts = real.contacts[np.clip(np.floor(fl + 1e-9).astype(int), 0, len(real.contacts) - 1)]
    return pos, contacts, float(f0)


def write_usd(cmp: Comparison, path, *, fps: float = 60.0, spacing: float = 1.0) -> Path:
    """One stage with a simulated dog per controller (its first start that stayed up) and
    the real dog's skeleton beside them (usd.add_skeleton, /World/RealDog, one lane to the
    right of the first dog), from `settle` on (stage time 0 is simulated time `settle`),
    at `fps` frames per second.

    Time is aligned by gait phase at the start: the clip plays from the frame whose phase
    in the real dog's first cycle is the first simulated dog's phase at the stage's first
    sample, then at real speed (the real dog's stride period, not the simulated one's, so
    the two drift apart by the difference). The skeleton is scaled by the clip's height
    scale (reference.clip_scale, uniform: its bones stay rigid) and starts beside the first
    simulated dog.
    """
    from .usd import add_ground, add_skeleton, build_stage, check_path, save_stage

    path = check_path(path)
    starts = cmp.result["settings"]["starts"]
    worlds, labels, phase_src = [], [], None
    for c, label in enumerate(cmp.labels):
        ok = [s for s in range(starts) if cmp.sims[c][s] is not None]
        s = ok[0] if ok else 0
        worlds.append(c * starts + s)
        labels.append(label)
        if phase_src is None and ok and cmp.sims[c][s].n:
            phase_src = (label, cmp.sims[c][s])
    traj = _crop(cmp.traj, cmp.settle)
    stage, tr = build_stage(traj, cmp.dog, worlds, labels=labels, spacing=spacing, fps=fps, ground=False)
    for label, row in zip(labels, cmp.result["controllers"]):
        stage.GetPrimAtPath(f"/World/Dog_{label}").SetCustomDataByKey("warpquad:params", row["source"])
    phase = _phase_at_start(phase_src[1]) if phase_src else 0.0
    pos, contacts, f0 = real_playback(cmp.real, tr.time, phase)
    # beside the first simulated dog at the first sample, one lane to its right (the
    # viewer's cameras look from that side)
    hips0 = pos[0, _J["Hips"]]
    pos = pos + np.array([tr.body_pos[0, worlds[0], 0, 0] - hips0[0], -spacing - hips0[1], 0.0])
    win = cmp.result["clip"]["window"]
    F = cmp.clip.frames
    clip_frame = (win[0] if win else 0) + (f0 - F if cmp.real.looped else f0)  # the loop's middle copy
    c = cmp.result["clip"]
    add_skeleton(
        stage,
        "RealDog",
        pos,
        contacts,
        label="real",
        custom={
            "gait": cmp.result["gait"],
            "clip": c["name"],
            "window": "all" if c["window"] is None else f"{c['window'][0]}:{c['window'][1]}",
            "scale": float(cmp.scale.height),
            "clipStartFrame": float(clip_frame),
            "startPhase": phase,
            "alignedTo": f"Dog_{phase_src[0]}" if phase_src else "",
        },
    )
    xy = [tr.body_pos[:, w, :, :2].reshape(-1, 2) + [0.0, k * spacing] for k, w in enumerate(worlds)]
    add_ground(stage, np.concatenate([*xy, pos[..., :2].reshape(-1, 2)]))
    stage.GetRootLayer().documentation = (
        f"warpquad compare: {cmp.result['gait']} controllers {', '.join(labels)} and the real dog "
        f"({c['name']}), {tr.time[-1]:.2f} s from simulated t = {cmp.settle:g} s at {fps:g} fps"
    )
    return save_stage(stage, path)


__all__ = [
    "WINDOWS",
    "Comparison",
    "Cycles",
    "compare",
    "format_report",
    "format_table",
    "measure",
    "real_playback",
    "sg_second_derivative",
    "summarize",
    "write_results",
    "write_usd",
]
