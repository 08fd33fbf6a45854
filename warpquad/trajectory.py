"""Trajectory: what a rollout recorded, with named accessors and gait features.

Features are measured the way a gait lab would from footfalls: touch-downs are rising
edges of foot contact; the stride period is the median time between left-hind
touch-downs; footfall phases are each foot's touch-down time within the left-hind
stride; duty factors are the fraction of time each foot is down.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from itertools import pairwise

import numpy as np

from .constants import (
    CONTACT_GAP_S,
    LEGS,  # noqa: F401  (the order of foot_contact's last axis)
)


def close_gaps(c: np.ndarray, max_gap: int, looped: bool = False) -> np.ndarray:
    """Copy of a (T,) bool contact series with every off-run of at most max_gap samples
    between two contacts set True (the footfall rule, constants.CONTACT_GAP_S). An
    off-run at either end stays (it is not known to be short) unless `looped`: the series
    is one whole cycle, and its end wraps to its start."""
    c = np.asarray(c, dtype=bool).copy()
    if max_gap < 1 or c.all() or not c.any():
        return c
    if looped:  # start at a contact, close with that contact appended, rotate back
        k = int(np.argmax(c))
        r = np.roll(c, -k)
        return np.roll(close_gaps(np.append(r, True), max_gap)[:-1], k)
    d = np.diff(c.astype(np.int8))
    off = np.flatnonzero(d == -1) + 1  # first sample of each off-run
    on = np.flatnonzero(d == 1) + 1  # first sample back on
    for a in off:
        k = np.searchsorted(on, a)
        if k < len(on) and on[k] - a <= max_gap:
            c[a : on[k]] = True
    return c


def gap_samples(gap_s: float, time: np.ndarray) -> int:
    """CONTACT_GAP_S-style gap [s] in samples of the evenly spaced `time` [s]."""
    return int(np.floor(gap_s / float(time[1] - time[0]) + 1e-9)) if len(time) > 1 else 0


def phase_distance(a, b):
    """Distance between gait phases on the circle, in cycles: 0 .. 0.5 (0.95 vs 0.05 is 0.1)."""
    return np.abs((np.asarray(a) - np.asarray(b) + 0.5) % 1.0 - 0.5)


def phase_mean(x, axis=0):
    """Circular mean of gait phases [cycles] along axis, in [0, 1); nan entries are left out."""
    ang = 2 * np.pi * np.asarray(x)
    with np.errstate(invalid="ignore"):
        s, c = np.nanmean(np.sin(ang), axis=axis), np.nanmean(np.cos(ang), axis=axis)
    return (np.arctan2(s, c) / (2 * np.pi)) % 1.0


@dataclass
class Trajectory:
    """Recorded rollout. Shapes: T samples, W worlds, L links.

    time (T,) [s]; body_pos (T, W, L, 3) link origins, world [m] (z up, start heading +x);
    body_quat (T, W, L, 4) w-x-y-z; foot_contact (T, W, 4) bool, LF, RF, LH, RH;
    fallen (W,) bool; fall_time (W,) [s] (-1 if never); diverged (W,) bool.
    """

    time: np.ndarray
    body_pos: np.ndarray
    body_quat: np.ndarray
    foot_contact: np.ndarray
    fallen: np.ndarray
    fall_time: np.ndarray
    diverged: np.ndarray
    body_names: list
    gait: str = ""
    target_speed: float = 0.0
    params: np.ndarray | None = None
    param_names: list = field(default_factory=list)
    dt: float = 1e-3
    wall_s: float = 0.0
    features: dict | None = None  # in-kernel gait features (warpquad.features.summarize)

    @property
    def worlds(self) -> int:
        """Number of worlds W."""
        return self.body_pos.shape[1]

    def body(self, name: str):
        """(pos (T, W, 3), quat (T, W, 4)) of the link called name."""
        try:
            i = self.body_names.index(name)
        except ValueError:
            raise KeyError(f"no body {name!r}; bodies: {', '.join(self.body_names)}") from None
        return self.body_pos[:, :, i], self.body_quat[:, :, i]

    def resample(self, fps: float) -> Trajectory:
        """The trajectory at `fps` samples per second [Hz] over the same time span: link
        positions interpolated linearly, orientations by normalized linear interpolation
        of the quaternions (sign-aligned; at 1/fps much shorter than a stride this is
        slerp to float precision), foot contacts from the latest sample at or before each
        time. Features and the verdicts (fallen, fall_time) are kept."""
        if len(self.time) < 2:
            raise ValueError("resample: the trajectory has fewer than 2 samples")
        n = int(np.floor((self.time[-1] - self.time[0]) * fps + 1e-9)) + 1
        t = self.time[0] + np.arange(n) / fps
        k = np.clip(np.searchsorted(self.time, t, side="right") - 1, 0, len(self.time) - 2)
        a = np.clip((t - self.time[k]) / (self.time[k + 1] - self.time[k]), 0.0, 1.0)
        a4 = a[:, None, None, None]
        pos = self.body_pos[k] * (1 - a4) + self.body_pos[k + 1] * a4
        q0, q1 = self.body_quat[k], self.body_quat[k + 1]
        q1 = np.where((q0 * q1).sum(-1, keepdims=True) < 0, -q1, q1)
        quat = q0 * (1 - a4) + q1 * a4
        quat /= np.linalg.norm(quat, axis=-1, keepdims=True)
        # exact sample times keep their own contact state
        exact = np.abs(self.time[k + 1] - t) < 1e-9
        kc = np.where(exact, k + 1, k)
        return replace(self, time=t, body_pos=pos, body_quat=quat, foot_contact=self.foot_contact[kc])

    def _window(self, after: float):
        sel = self.time >= after
        if sel.sum() < 2:
            raise ValueError(f"trajectory of {self.time[-1]:.2f} s has nothing after {after} s")
        return sel

    def mean_velocity(self, after: float = 5.0) -> np.ndarray:
        """(W, 2) mean horizontal pelvis velocity (forward x, sideways y) after `after` [m/s]."""
        sel = self._window(after)
        p, _ = self.body("pelvis")
        t = self.time[sel]
        return (p[sel][-1, :, :2] - p[sel][0, :, :2]) / (t[-1] - t[0])

    def mean_speed(self, after: float = 5.0) -> np.ndarray:
        """(W,) mean forward speed of the pelvis after `after` seconds [m/s]."""
        return self.mean_velocity(after)[:, 0]

    def lateral_drift(self) -> np.ndarray:
        """(W,) largest sideways excursion of the pelvis from its start [m]."""
        p, _ = self.body("pelvis")
        return np.abs(p[:, :, 1] - p[0, :, 1]).max(axis=0)

    def touchdowns(self, world: int, foot: int, after: float = 0.0) -> np.ndarray:
        """Footfall times [s] of one foot in one world: rising edges of contact, with gaps
        of at most CONTACT_GAP_S inside a stance closed (the motion capture's rule)."""
        c = close_gaps(self.foot_contact[:, world, foot], gap_samples(CONTACT_GAP_S, self.time))
        idx = np.flatnonzero(~c[:-1] & c[1:]) + 1
        t = self.time[idx]
        return t[t >= after]

    def duty_factor(self, after: float = 5.0) -> np.ndarray:
        """(W, 4) fraction of time each foot is on the ground after `after` seconds."""
        sel = self._window(after)
        return self.foot_contact[sel].mean(axis=0)

    def stride_period(self, after: float = 5.0) -> np.ndarray:
        """(W,) median time between left-hind touch-downs [s] (nan if < 2 strides)."""
        out = np.full(self.worlds, np.nan)
        for w in range(self.worlds):
            td = self.touchdowns(w, 2, after)
            if len(td) >= 2:
                out[w] = float(np.median(np.diff(td)))
        return out

    def footfall_phase(self, after: float = 5.0) -> np.ndarray:
        """(W, 4) touch-down phase of each foot within the left-hind stride, in [0, 1)
        (circular mean over strides; LH is 0 by definition; nan if not measurable)."""
        out = np.full((self.worlds, 4), np.nan)
        for w in range(self.worlds):
            lh = self.touchdowns(w, 2, after)
            if len(lh) < 2:
                continue
            for f in range(4):
                tf = self.touchdowns(w, f, after)
                ph = []
                for a, b in pairwise(lh):
                    inside = tf[(tf >= a) & (tf < b)]
                    if len(inside):
                        ph.append((inside[0] - a) / (b - a))
                if ph:
                    out[w, f] = phase_mean(ph)
        return out

    def summary(self, after: float = 5.0) -> list[dict]:
        """Per world: fallen, mean_speed, target_speed, duty_factor [4], footfall_phase [4],
        stride_period, lateral_drift (JSON-ready)."""
        after = min(after, self.time[-1] / 2)
        speed = self.mean_speed(after)
        duty = self.duty_factor(after)
        phase = self.footfall_phase(after)
        period = self.stride_period(after)
        drift = self.lateral_drift()

        def clean(x):
            return None if not np.isfinite(x) else float(x)

        return [
            {
                "world": w,
                "fallen": bool(self.fallen[w]),
                "fall_time": clean(self.fall_time[w]) if self.fallen[w] else None,
                "mean_speed": clean(speed[w]),
                "target_speed": self.target_speed,
                "duty_factor": [clean(x) for x in duty[w]],
                "footfall_phase": [clean(x) for x in phase[w]],
                "stride_period": clean(period[w]),
                "lateral_drift": clean(drift[w]),
            }
            for w in range(self.worlds)
        ]
