"""Command schedules: what the controller is asked to do over time, per world.

A schedule is a list of segments, each from its start time on: a full parameter vector
(its gait: gait graph, speed, every gain) and a turn rate. A plain gait rollout is one
segment; a course (warpquad.course) is several. At each step the controller gets the
parameters of the current segment, blended from the previous segment's over the first
BLEND_STRIDES x the new segment's stride period:
- phases (the gait graph's lift-off phases and every other parameter whose unit is a
  phase) along the shorter way round the cycle, so the footfall pattern slides from one
  gait to the next;
- everything else linearly, the stride period included, so the gait clock (phi += dt / T)
  changes pace smoothly;
- the turn rate likewise, over the blend or |change| / TURN_CHANGE_RATE, whichever is
  longer;
- the desired speed over the blend or |change| / SPEED_CHANGE_RATE, whichever is longer;
  slowing down, the gait's blend starts later in that ramp (SLOWING_GAIT_LAG).
The blend factor follows a smoothstep, so rates of change start and end at zero.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from . import layout as L
from .params import PARAM_NAMES, PARAMS

wp.set_module_options({"enable_backward": False})

# A transition blends over this many strides of the new gait. One stride (the first
# choice) tipped the dog in the tour course: the pace -> trot blend at 1.4 m/s fell in 2
# of 4 starts; over three strides none fell (tour 4/4, with the speed rate below).
BLEND_STRIDES = wp.constant(3.0)
# ... and the desired speed changes no faster than this [m/s^2] (a dog takes a few strides
# to go from a canter to a gallop). At 1.5 m/s^2 the rotary gallop fell in every start
# when sped up from 4.5 to 5.5 m/s (inside the gait, no transition); at 0.75 none did.
SPEED_CHANGE_RATE = wp.constant(0.75)
# ... and the turn rate no faster than this [rad/s^2]: the figure-eight's reversal from
# 45 deg/s left to 45 deg/s right (1.57 rad/s) over the 3 strides alone (1.2 s) tipped the
# trot onto its nose in 5 of 48 starts; at 0.55 rad/s^2 in 3; at 0.4 (3.9 s) in none.
# Steady turns (the skill trials) pass as often either way.
TURN_CHANGE_RATE = wp.constant(0.4)
# Slowing down, the dog first slows in its old gait and changes gait later in the speed
# ramp: the gait blend starts this fraction of (ramp - blend) after the segment starts (1:
# it ends with the ramp). Blending at the segment's start, the tour's transverse gallop
# -> canter (4.5 -> 3 m/s: a 2-s ramp, a 1-s blend) put the canter's footfalls under a
# dog still running 4 m/s, and 2 of its 16 starts fell there; a lag of 0.5 or 1: none.
# Blending the gait over the whole ramp instead (the pattern halfway between the gaits
# for longer) fell in all 16. Speeding up needs no lag: the faster gait's pattern at the
# slower speed holds (the transition matrix's chains up: none of their starts fell).
SLOWING_GAIT_LAG = wp.constant(0.5)
MAX_SEGMENTS = 32  # per world


@wp.struct
class Schedule:
    """Per-world segments (K slots; arrays [W, K, ...])."""

    nseg: wp.array(dtype=int)  # [W] segments in use (>= 1)
    t0: wp.array2d(dtype=float)  # [W, K] start time of each segment [s]
    params: wp.array3d(dtype=float)  # [W, K, P] each segment's parameter vector
    turn: wp.array2d(dtype=float)  # [W, K] each segment's turn rate [rad/s], + = to the left
    circular: wp.array(dtype=int)  # [P] 1 for parameters measured in phase (cycles)


@wp.func
def _smoothstep(x: float):
    t = wp.clamp(x, 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


@wp.func
def schedule_segment(sch: Schedule, w: int, t: float):
    """Index of world w's segment at time t [s] (0 for a one-segment schedule)."""
    k = int(0)
    for i in range(1, sch.nseg[w]):
        if t >= sch.t0[w, i]:
            k = i
    return k


@wp.func
def schedule_step(sch: Schedule, p_now: wp.array2d(dtype=float), w: int, t: float, k: int):
    """Write world w's parameters at time t [s], in its segment k (schedule_segment), into
    p_now[w, :]; return its turn rate [rad/s]. One segment: p_now already holds it
    (Rollout fills it) and nothing moves."""
    if sch.nseg[w] <= 1:
        return sch.turn[w, 0]
    if k == 0:
        for i in range(p_now.shape[1]):
            p_now[w, i] = sch.params[w, 0, i]
        return sch.turn[w, 0]
    T_new = sch.params[w, k, L.P_STRIDE_PERIOD]
    t_gait = BLEND_STRIDES * T_new  # the gait's own blend [s]
    dv = sch.params[w, k, L.P_SPEED] - sch.params[w, k - 1, L.P_SPEED]
    t_speed = wp.max(t_gait, wp.abs(dv) / SPEED_CHANGE_RATE)  # the speed ramp [s]
    a_speed = _smoothstep((t - sch.t0[w, k]) / wp.max(t_speed, 1.0e-3))
    lag = float(0.0)  # speeding up, the new gait blends in over the ramp's first strides
    if dv < 0.0:
        lag = SLOWING_GAIT_LAG * (t_speed - t_gait)
    a_all = _smoothstep((t - sch.t0[w, k] - lag) / wp.max(t_gait, 1.0e-3))
    for i in range(p_now.shape[1]):
        x0 = sch.params[w, k - 1, i]
        x1 = sch.params[w, k, i]
        a = a_all
        if i == L.P_SPEED:
            a = a_speed
        if a >= 1.0:
            p_now[w, i] = x1  # the blend is over: the segment's own values, exactly
        elif sch.circular[i] != 0:
            d = x1 - x0
            d = d - wp.floor(d + 0.5)  # the shorter way round the cycle
            p_now[w, i] = x0 + a * d
        else:
            p_now[w, i] = x0 + a * (x1 - x0)
    dturn = wp.abs(sch.turn[w, k] - sch.turn[w, k - 1])
    a_turn = _smoothstep((t - sch.t0[w, k]) / wp.max(wp.max(BLEND_STRIDES * T_new, dturn / TURN_CHANGE_RATE), 1.0e-3))
    return sch.turn[w, k - 1] + a_turn * (sch.turn[w, k] - sch.turn[w, k - 1])


def blend_length(stride_period: float, dv: float) -> float:
    """[s] how long schedule_step's blend into a segment of this stride period [s] takes
    for a desired-speed change dv [m/s]: BLEND_STRIDES of its strides, or as long as
    SPEED_CHANGE_RATE needs (the host's reading of the kernel's rule, for schedules
    planned on the host: warpquad.course's passages)."""
    return max(float(BLEND_STRIDES) * float(stride_period), abs(float(dv)) / float(SPEED_CHANGE_RATE))


def circular_mask() -> np.ndarray:
    """(P,) 1 where a parameter's unit is a phase."""
    return np.array([1 if PARAMS[n][0] == "phase" else 0 for n in PARAM_NAMES], dtype=np.int32)


def allocate(worlds: int, params: np.ndarray, device) -> Schedule:
    """A one-segment schedule of `params` (W, P) with no turn."""
    sch = Schedule()
    P = params.shape[1]
    with wp.ScopedDevice(device):
        sch.nseg = wp.ones(worlds, dtype=int)
        sch.t0 = wp.zeros((worlds, 1), dtype=float)
        sch.params = wp.array(params.reshape(worlds, 1, P).astype(np.float32), dtype=float)
        sch.turn = wp.zeros((worlds, 1), dtype=float)
        sch.circular = wp.array(circular_mask(), dtype=int)
    return sch


def build(t0: np.ndarray, params: np.ndarray, turn: np.ndarray, device) -> Schedule:
    """A schedule from per-world segments: t0 (W, K) [s] (t0[:, 0] = 0), params
    (W, K, P), turn (W, K) [rad/s]."""
    W, K, _P = params.shape
    if K > MAX_SEGMENTS:
        raise ValueError(f"schedule: at most {MAX_SEGMENTS} segments, got {K}")
    sch = Schedule()
    with wp.ScopedDevice(device):
        sch.nseg = wp.array(np.full(W, K, dtype=np.int32), dtype=int)
        sch.t0 = wp.array(np.asarray(t0, dtype=np.float32), dtype=float)
        sch.params = wp.array(np.asarray(params, dtype=np.float32), dtype=float)
        sch.turn = wp.array(np.asarray(turn, dtype=np.float32), dtype=float)
        sch.circular = wp.array(circular_mask(), dtype=int)
    return sch
