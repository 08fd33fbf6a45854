"""The objective f_obj = w_d f_d + w_v f_v + w_h f_h + w_r f_r (Coros et al. 2011, Sec. 4).

- f_d [m]: deviation from the gait's reference: foot paths relative to the hips and
  shoulders over the normalized cycle (RMS), pelvis height profile (RMS), head height
  oscillation (RMS, mean removed: the heads differ in shape), and the gait graph's
  timing turned into lengths: footfall-phase and duty-factor errors x the reference's
  stride length. The stride period itself is not compared (every f_obj in results/ was
  scored so). Parts the reference lacks are left out.
- f_v [m/s]: || mean velocity - (v_d, 0) || over the measured window (sagittal and
  coronal).
- f_h [m/s^2]: RMS head acceleration.
- f_r [deg]: mean angle between each leg frame's forward axis and its desired one.
- A fallen or diverged rollout scores FALL_PENALTY + (how early it fell) instead: large,
  finite, and still ordered (falling later is better), so the search always has an order.
"""

from __future__ import annotations

import warnings

import numpy as np

from .reference import Reference
from .trajectory import phase_distance

FALL_PENALTY = 1.0e4


def objective_terms(
    features: dict, ref: Reference, *, target_speed: float, fallen: np.ndarray, fall_time: np.ndarray, seconds: float
) -> dict:
    """Per-world terms and f_obj from in-kernel features (warpquad.features.summarize).

    Returns {"f_obj", "f_d", "f_v", "f_h", "f_r"} arrays of shape (W,), all finite.
    """
    w = ref.weights
    with np.errstate(invalid="ignore"), warnings.catch_warnings():
        # worlds that fell before the measured window have empty cycle bins (nan): they
        # score by the fall penalty below, so their empty means are expected
        warnings.simplefilter("ignore", RuntimeWarning)
        return _terms(features, ref, w, target_speed=target_speed, fallen=fallen, fall_time=fall_time, seconds=seconds)


def _terms(features, ref, w, *, target_speed, fallen, fall_time, seconds) -> dict:
    vel = features["velocity"]
    f_v = np.hypot(vel[:, 0] - target_speed, vel[:, 1])
    f_h = features["head_accel_rms"]
    f_r = features["rotation_deg"]
    stride_len = max(ref.speed, 1e-3) * ref.stride_period
    parts = [
        np.abs(np.nan_to_num(phase_distance(features["footfall_phase"], ref.footfall_phase), nan=0.5)).mean(axis=1)
        * stride_len,
        np.abs(features["duty_factor"] - ref.duty_factor).mean(axis=1) * stride_len,
    ]
    if ref.foot_path is not None:
        fp = features["foot_path"]
        nb = fp.shape[2]
        if ref.foot_path.shape[1] != nb:
            raise ValueError(f"reference has {ref.foot_path.shape[1]} cycle bins, features {nb}")
        d = np.nan_to_num(fp - ref.foot_path[None], nan=0.5)
        parts.append(np.sqrt((d**2).sum(axis=-1).mean(axis=(1, 2))))
        parts.append(np.sqrt(np.nanmean((features["pelvis_height"] - ref.pelvis_height[None]) ** 2, axis=1)))
        hh = features["head_height"] - np.nanmean(features["head_height"], axis=1, keepdims=True)
        hr = ref.head_height - ref.head_height.mean()
        parts.append(np.sqrt(np.nanmean((hh - hr[None]) ** 2, axis=1)))
    f_d = np.sum(parts, axis=0)
    f_obj = w["w_d"] * f_d + w["w_v"] * f_v + w["w_h"] * f_h + w["w_r"] * f_r
    bad = fallen | ~np.isfinite(f_obj)
    early = np.clip(1.0 - np.where(fall_time >= 0, fall_time, 0.0) / seconds, 0.0, 1.0)
    f_obj = np.where(bad, FALL_PENALTY * (1.0 + early), f_obj)
    clean = lambda x: np.where(np.isfinite(x), x, FALL_PENALTY)
    return {"f_obj": f_obj, "f_d": clean(f_d), "f_v": clean(f_v), "f_h": clean(f_h), "f_r": clean(f_r)}
