"""Footing: how far the feet sink and how fast they skate, from a 1 kHz trajectory.

For each foot sphere (LF, RF, LH, RH), from the recorded link poses:
- penetration: how deep the sphere is in the ground, radius - (centre height above the
  ground under it) [m];
- the slide of its contact point: the horizontal speed of the body point at the bottom
  of the sphere, centre velocity + omega x (-r z) [m/s]. A sphere that rolls without
  slipping has none; a paw that skates, skids or spins in place does.

"In stance" is while the foot touches the ground (the recorded foot contact), without the
first sample of each touch-down (the step in which the impact stops the paw). The issue
that introduced these figures measured the slide while the sphere was more than 1 mm in
the ground; on a soft ground that is the stance, on a firm one only the impacts, so both
are reported.

Velocities come from central differences of the poses, so record at the simulation rate
(record_hz = 1 / dt) for figures that mean what they say.
"""

from __future__ import annotations

import numpy as np

from .constants import LEGS
from .morphology import Morphology
from .trajectory import Trajectory


def _quat_to_mat(q: np.ndarray) -> np.ndarray:
    w, x, y, z = np.moveaxis(q, -1, 0)
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
            np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
            np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
        ],
        -2,
    )


def foot_kinematics(traj: Trajectory, dog: Morphology, leg: int, ground=None):
    """(penetration (T, W) [m], contact-point horizontal speed (T, W) [m/s]) of one foot.

    ground: callable (x, y) -> terrain height [m] on arrays, or None (flat at z = 0)."""
    g = dog.geoms[dog.feet[LEGS[leg]]]
    i = g.link
    R = _quat_to_mat(traj.body_quat[:, :, i])
    c = traj.body_pos[:, :, i] + np.einsum("twij,j->twi", R, g.p0)
    h = 0.0 if ground is None else ground(c[..., 0], c[..., 1])
    pen = g.radius - (c[..., 2] - h)
    dt = float(traj.time[1] - traj.time[0])
    v = np.gradient(c, dt, axis=0)
    W = np.einsum("twij,twkj->twik", np.gradient(R, dt, axis=0), R)  # R' R^T = omega^
    om = 0.5 * np.stack([W[..., 2, 1] - W[..., 1, 2], W[..., 0, 2] - W[..., 2, 0], W[..., 1, 0] - W[..., 0, 1]], -1)
    vc = v + np.cross(om, np.array([0.0, 0.0, -g.radius]))
    return pen, np.linalg.norm(vc[..., :2], axis=-1)


def footing(traj: Trajectory, dog: Morphology, *, after: float = 0.5, ground=None) -> dict:
    """Footing figures of a trajectory, per leg (LF, RF, LH, RH), worlds that fell left out.

    Args:
        traj: a Trajectory recorded at (about) the simulation rate.
        dog: the Morphology it ran.
        after: skip the first seconds [s] (the start perturbation can place a foot a few
            mm into the ground at t = 0).
        ground: terrain height callable (x, y) -> z, or None for flat ground.

    Returns:
        {"max_penetration_m": [4], "stance_slip_median": [4] [m/s], "stance_slip_p90": [4],
         "slip_deep_median": [4] (the 1-mm criterion; nan where never that deep),
         "stance_samples": [4], "record_hz"}.
    """
    if len(traj.time) < 3:
        raise ValueError("footing: the trajectory needs at least 3 samples")
    sel = traj.time >= after
    alive = ~traj.fallen
    out = {
        k: []
        for k in ("max_penetration_m", "stance_slip_median", "stance_slip_p90", "slip_deep_median", "stance_samples")
    }
    for leg in range(4):
        pen, slide = foot_kinematics(traj, dog, leg, ground)
        down = traj.foot_contact[:, :, leg]
        stance = down & np.roll(down, 1, axis=0)  # touching now and the sample before
        stance[0] = False
        m = stance & sel[:, None] & alive[None]
        deep = (pen > 1e-3) & sel[:, None] & alive[None]
        live_pen = pen[sel][:, alive]
        out["max_penetration_m"].append(float(live_pen.max()) if live_pen.size else float("nan"))
        out["stance_slip_median"].append(float(np.median(slide[m])) if m.any() else float("nan"))
        out["stance_slip_p90"].append(float(np.percentile(slide[m], 90)) if m.any() else float("nan"))
        out["slip_deep_median"].append(float(np.median(slide[deep])) if deep.any() else float("nan"))
        out["stance_samples"].append(int(m.sum()))
    out["record_hz"] = float(1.0 / (traj.time[1] - traj.time[0]))
    return out
