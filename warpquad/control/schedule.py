"""Command schedules: what the controller is asked to do over time, per world.

A schedule is a list of segments, each from its start time on: a full parameter vector
(its gait: gait graph, speed, every gain) and a turn rate. A plain gait rollout is one
segment; a course (warpquad.course) is several. At each step the controller gets the
parameters of the current segment, blended from the previous segment's over the first
BLEND_STRIDES x the new segment's stride period (a gait file's [transition] table may
set its own: warpquad.control.gait):
- phases (the gait graph's lift-off phases and every other parameter whose unit is a
  phase) along the shorter way round the cycle, so the footfall pattern slides from one
  gait to the next;
- everything else linearly, the stride period included, so the gait clock (phi += dt / T)
  changes pace smoothly;
- the turn rate likewise, over the blend or |change| / TURN_CHANGE_RATE, whichever is
  longer;
- the desired speed over the blend or |change| / SPEED_UP_RATE (SLOW_DOWN_RATE), whichever
  is longer; slowing down, the gait's blend starts later in that ramp (SLOWING_GAIT_LAG).
The blend factor follows a smoothstep, so rates of change start and end at zero. How
long each blend takes is planned on the host (blend_timing, segment_timing: one home for
the rule) and read by the kernel from Schedule.timing.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from . import layout as L
from .params import PARAM_NAMES, PARAMS

wp.set_module_options({"enable_backward": False})

# A transition blends over this many strides of the new gait (the paper: about one).
# Until this default (3 strides, 0.75 m/s^2 both ways) the tour's walk -> pace, pace ->
# trot and trot -> canter settled in 4.9, 3.4 and 5.4 strides; at 1.5 strides (and the
# rates below) in 3.1, 2.4 and 5.1 (16 starts, their switches spread over the walk's
# stride), and none of the transition matrix's 240 starts fell (docs/skills.md). One
# stride tipped the tour's canter -> trot in 8 of 16 starts. The rotary gallop keeps 3
# ([transition] in its gait file): blended over 2 or 2.5 strides, the tour's transverse ->
# rotary gallop fell in 10 and 3 of 16.
BLEND_STRIDES = 1.5
# ... and the desired speed rises no faster than this [m/s^2]: at 1.0 the tour's canter ->
# transverse gallop settles in 6.3 strides (7.9 at 0.75); at 1.5 in 5.1, but the slope
# course's walk -> trot 8 degrees up fell in 2 of 16 starts (at 1.25 a walk -> trot ->
# canter -> trot course on 1-cm rough ground in 1 of 16), and at 2.5 the tour's
# transverse gallop fell. The rotary gallop has its own, 1.25 (its gait file: at 0.75 and
# 1.0 a transverse -> rotary gallop fell from 5 of 128 and of 64 spread starts).
SPEED_UP_RATE = 1.0
# ... and falls no faster than this [m/s^2] (a dog takes a few strides to go from a gallop
# to a canter): at 1.0, 6 of the transition matrix's 120 starts fell, in the passages
# down from the gallops.
SLOW_DOWN_RATE = 0.75
# ... and the turn rate no faster than this [rad/s^2]: the figure-eight's reversal from
# 45 deg/s left to 45 deg/s right (1.57 rad/s) over 3 strides of the trot of then (1.2 s) tipped the
# trot onto its nose in 5 of 48 starts; at 0.55 rad/s^2 in 3; at 0.4 (3.9 s) in none.
# Steady turns (the skill trials) pass as often either way.
TURN_CHANGE_RATE = 0.4
# Slowing down, the dog first slows in its old gait and changes gait later in the speed
# ramp: the gait blend starts this fraction of (ramp - blend) after the segment starts (1:
# it ends with the ramp). Blending at the segment's start, the tour's transverse gallop
# -> canter (4.5 -> 3 m/s: a 2-s ramp, the 1-s blend of 3 strides) put the canter's footfalls under a
# dog still running 4 m/s, and 2 of its 16 starts fell there; a lag of 0.5 or 1: none.
# Blending the gait over the whole ramp instead (the pattern halfway between the gaits
# for longer) fell in all 16. Speeding up needs no lag: the faster gait's pattern at the
# slower speed holds (the transition matrix's chains up: none of their starts fell).
# A gait file's [transition] slowing_lag sets its own (the pace: 0).
SLOWING_GAIT_LAG = 0.5
MAX_SEGMENTS = 32  # per world


@wp.struct
class Schedule:
    """Per-world segments (K slots; arrays [W, K, ...])."""

    nseg: wp.array(dtype=int)  # [W] segments in use (>= 1)
    t0: wp.array2d(dtype=float)  # [W, K] start time of each segment [s]
    params: wp.array3d(dtype=float)  # [W, K, P] each segment's parameter vector
    turn: wp.array2d(dtype=float)  # [W, K] each segment's turn rate [rad/s], + = to the left
    circular: wp.array(dtype=int)  # [P] 1 for parameters measured in phase (cycles)
    # [W, K, 4] how each segment blends in from the last: the gait's blend [s], its lag [s],
    # the speed ramp [s], the turn's ramp [s] (planned on the host: blend_timing)
    timing: wp.array3d(dtype=float)


@wp.func
def phase_lerp(x0: float, x1: float, a: float):
    """x0 + a (x1 - x0) for phases [cycles], along the shorter way round the cycle (a
    course's gait blends; a lead change's mirrored graph, control/kernels.py)."""
    d = x1 - x0
    d = d - wp.floor(d + 0.5)
    return x0 + a * d


@wp.func
def smoothstep(x: float):
    """0 below 0, 1 above 1, and between them 3x^2 - 2x^3 (zero slope at both ends)."""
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
def segment_speed_int0(sch: Schedule, w: int, k: int):
    """The integrated speed error [m] world w's segment k (> 0) starts its speed loop
    from: its own parameters' speed_int0 (not the blend's, which at the segment's start
    are still the last segment's) where it is no slower than the last segment, 0 where it
    slows down (its speed ramp runs below the dog's speed and the integral winds down from
    there; from the canter's 1 m, a transverse gallop slowing to a canter fell in 4 of 16
    tour starts): there its gait may phase the preload in instead
    (segment_speed_int0_step)."""
    if sch.params[w, k, L.P_SPEED] < sch.params[w, k - 1, L.P_SPEED]:
        return float(0.0)
    return sch.params[w, k, L.P_SPEED_INT0]


@wp.func
def segment_speed_int0_step(sch: Schedule, w: int, t: float, k: int, dt: float):
    """What world w's speed integral [m] gains over the step from t to t + dt [s] in its
    segment k where that segment slows down: speed_int0_slowing x its speed_int0, phased in
    along the speed's ramp (the ramp's smoothstep), so the loop reaches the new gait's
    steady integral as the dog reaches its speed (from 0, the walk after a trot ran 17%
    slow and took 5 s to come back to within 10%; docs/skills.md, Transitions). The share
    is the gait's: the gallops' and the canter's preload, phased in so, held the rotary
    gallop's passages down fast and 12 of their 32 starts fell. 0 in a segment that does
    not slow down (it starts from speed_int0 outright: segment_speed_int0) and in a
    one-segment schedule."""
    if k == 0 or sch.nseg[w] <= 1:
        return float(0.0)
    if sch.params[w, k, L.P_SPEED] >= sch.params[w, k - 1, L.P_SPEED]:
        return float(0.0)
    t_speed = wp.max(sch.timing[w, k, 2], 1.0e-3)
    a0 = smoothstep((t - sch.t0[w, k]) / t_speed)
    a1 = smoothstep((t + dt - sch.t0[w, k]) / t_speed)
    return sch.params[w, k, L.P_SPEED_INT0_SLOWING] * sch.params[w, k, L.P_SPEED_INT0] * (a1 - a0)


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
    t_gait = sch.timing[w, k, 0]  # the gait's own blend [s]
    lag = sch.timing[w, k, 1]  # ... which starts this long after the segment [s]
    t_speed = sch.timing[w, k, 2]  # the speed ramp [s]
    t_turn = sch.timing[w, k, 3]  # the turn's ramp [s]
    a_speed = smoothstep((t - sch.t0[w, k]) / wp.max(t_speed, 1.0e-3))
    a_all = smoothstep((t - sch.t0[w, k] - lag) / wp.max(t_gait, 1.0e-3))
    for i in range(p_now.shape[1]):
        x0 = sch.params[w, k - 1, i]
        x1 = sch.params[w, k, i]
        a = a_all
        if i == L.P_SPEED:
            a = a_speed
        if a >= 1.0:
            p_now[w, i] = x1  # the blend is over: the segment's own values, exactly
        elif sch.circular[i] != 0:
            p_now[w, i] = phase_lerp(x0, x1, a)
        else:
            p_now[w, i] = x0 + a * (x1 - x0)
    a_turn = smoothstep((t - sch.t0[w, k]) / wp.max(t_turn, 1.0e-3))
    return sch.turn[w, k - 1] + a_turn * (sch.turn[w, k] - sch.turn[w, k - 1])


def blend_timing(stride_period, dv, dturn=0.0, blend_strides=None, speed_up_rate=None, slowing_lag=None) -> np.ndarray:
    """(4,) float32: how schedule_step blends into a segment of this stride period [s] from
    the last, for a desired-speed change dv [m/s] and a turn-rate change dturn [rad/s]:
    - the gait's blend [s]: blend_strides (None: BLEND_STRIDES) of its strides;
    - the lag before it starts [s]: slowing, slowing_lag (None: SLOWING_GAIT_LAG) x
      (ramp - blend), else 0;
    - the speed ramp [s]: the blend, or as long as speed_up_rate (None: SPEED_UP_RATE)
      [m/s^2] or SLOW_DOWN_RATE needs;
    - the turn's ramp [s]: the blend, or as long as TURN_CHANGE_RATE needs.
    In float32 as the kernel reads them (dv and dturn as differences of float32 values)."""
    f = np.float32
    bs = f(BLEND_STRIDES if blend_strides is None else blend_strides)
    t_gait = bs * f(stride_period)
    dv = f(dv)
    rate = f(SPEED_UP_RATE if speed_up_rate is None else speed_up_rate) if dv > 0 else f(SLOW_DOWN_RATE)
    t_speed = max(t_gait, abs(dv) / rate)
    share = f(SLOWING_GAIT_LAG if slowing_lag is None else slowing_lag)
    lag = share * (t_speed - t_gait) if dv < 0 else f(0.0)
    t_turn = max(t_gait, abs(f(dturn)) / f(TURN_CHANGE_RATE))
    return np.array([t_gait, lag, t_speed, t_turn], dtype=np.float32)


def segment_timing(params: np.ndarray, turn: np.ndarray, transitions=None) -> np.ndarray:
    """(K, 4) blend_timing of each of K segments from the one before (row 0: zeros), from
    their parameters (K, P), turn rates (K,) [rad/s] and transitions (K,: per segment None
    or a dict of blend_timing's blend_strides, speed_up_rate and slowing_lag; None: the
    defaults)."""
    P = np.asarray(params, dtype=np.float32)
    r = np.asarray(turn, dtype=np.float32)
    K = P.shape[0]
    out = np.zeros((K, 4), dtype=np.float32)
    for k in range(1, K):
        tr = (None if transitions is None else transitions[k]) or {}
        out[k] = blend_timing(P[k, L.P_STRIDE_PERIOD], P[k, L.P_SPEED] - P[k - 1, L.P_SPEED], r[k] - r[k - 1], **tr)
    return out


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
        sch.timing = wp.zeros((worlds, 1, 4), dtype=float)
    return sch


def build(
    t0: np.ndarray,
    params: np.ndarray,
    turn: np.ndarray,
    device,
    timing: np.ndarray | None = None,
    nseg: np.ndarray | None = None,
) -> Schedule:
    """A schedule from per-world segments: t0 (W, K) [s] (t0[:, 0] = 0), params
    (W, K, P), turn (W, K) [rad/s]; timing (W, K, 4): how each segment blends in
    (segment_timing's; None: segment_timing's with BLEND_STRIDES for every segment);
    nseg (W,): the segments world w uses, its first nseg[w] (None: all K)."""
    W, K, _P = params.shape
    if K > MAX_SEGMENTS:
        raise ValueError(f"schedule: at most {MAX_SEGMENTS} segments, got {K}")
    if timing is None:
        timing = np.stack([segment_timing(params[w], turn[w]) for w in range(W)])
    sch = Schedule()
    with wp.ScopedDevice(device):
        n = np.full(W, K) if nseg is None else np.asarray(nseg)
        if n.shape != (W,) or np.any((n < 1) | (n > K)):
            raise ValueError(f"schedule: nseg must be (W,) = ({W},) values in [1, {K}]")
        sch.nseg = wp.array(n.astype(np.int32), dtype=int)
        sch.t0 = wp.array(np.asarray(t0, dtype=np.float32), dtype=float)
        sch.params = wp.array(np.asarray(params, dtype=np.float32), dtype=float)
        sch.turn = wp.array(np.asarray(turn, dtype=np.float32), dtype=float)
        sch.circular = wp.array(circular_mask(), dtype=int)
        sch.timing = wp.array(np.asarray(timing, dtype=np.float32), dtype=float)
    return sch
