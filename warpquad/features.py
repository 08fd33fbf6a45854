"""Per-world gait features accumulated inside the rollout kernel, and their host summary.

Copying hundreds of worlds x seconds x 30 links out of the kernel every step would cost
more memory and time than the simulation; instead each world sums, from `t_start` on:
- the pelvis displacement (mean velocity), time in contact per foot (duty factors) and
  touch-down phases (circular sums, for footfall phases relative to LH; a touch-down
  after a gap of at most CONTACT_GAP_S is not a footfall, the motion capture's rule);
- head acceleration (finite differences of the head's COM velocity every 10 ms);
- the angle between each leg frame's forward axis and its desired one [deg];
- over the normalized gait cycle (NB bins, bin 0 = the LH footfall of the gait graph):
  each foot relative to its hip/shoulder, the pelvis, chest and head heights.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from .constants import CONTACT_GAP_S
from .control import kernels as CK
from .control import layout as L
from .sim import kernels as K

wp.set_module_options({"enable_backward": False})

NB = 20  # bins of the normalized cycle
HEAD_DT_STEPS = 10  # head acceleration from velocity differences over 10 steps (10 ms)
FOOTFALL_GAP = wp.constant(CONTACT_GAP_S)  # [s]


@wp.struct
class Features:
    """Per-world sums (see the module docstring)."""

    t_start: float
    time: wp.array(dtype=float)
    start_pos: wp.array(dtype=wp.vec3)
    end_pos: wp.array(dtype=wp.vec3)
    head_v_prev: wp.array(dtype=wp.vec3)
    head_a2: wp.array(dtype=float)
    head_n: wp.array(dtype=int)
    rot_sum: wp.array(dtype=float)
    rot_n: wp.array(dtype=int)
    contact_n: wp.array2d(dtype=int)
    prev_contact: wp.array2d(dtype=int)
    off_t: wp.array2d(dtype=float)  # time since each foot left the ground [s]
    td_cos: wp.array2d(dtype=float)
    td_sin: wp.array2d(dtype=float)
    td_n: wp.array2d(dtype=int)
    foot_rel: wp.array3d(dtype=wp.vec3)
    bin_n: wp.array2d(dtype=int)
    pelvis_h: wp.array2d(dtype=float)
    chest_h: wp.array2d(dtype=float)
    head_h: wp.array2d(dtype=float)
    steps: wp.array(dtype=int)
    head: int


@wp.func
def accumulate(
    m: K.Model,
    sc: K.Scratch,
    cm: CK.ControlModel,
    st: CK.ControlState,
    fe: Features,
    contact_active: wp.array2d(dtype=int),
    params: wp.array2d(dtype=float),
    w: int,
    t: float,
    step: int,
    dt: float,
):
    """Add this step's state of world w to its feature sums (from fe.t_start on)."""
    if t < fe.t_start:
        return
    pel = sc.p[w, cm.pelvis]
    if fe.steps[w] == 0:
        fe.start_pos[w] = pel
    fe.end_pos[w] = pel
    fe.steps[w] = fe.steps[w] + 1
    fe.time[w] = fe.time[w] + dt
    phi = st.phase[w]
    # gait phase relative to the gait graph's LH footfall
    td_lh = params[w, L.P_LIFTOFF + 2] + params[w, L.P_SWING + 2]
    rel = CK.frac(phi - td_lh)
    b = wp.min(int(rel * float(NB)), NB - 1)
    fe.bin_n[w, b] = fe.bin_n[w, b] + 1
    for leg in range(4):
        foot = CK.foot_position(m, sc, cm, w, leg)
        fe.foot_rel[w, leg, b] = fe.foot_rel[w, leg, b] + (foot - sc.p[w, cm.leg_links[leg, 0]])
        c = contact_active[w, cm.foot_cp[leg]]
        if c != 0:
            fe.contact_n[w, leg] = fe.contact_n[w, leg] + 1
            if fe.prev_contact[w, leg] == 0 and fe.off_t[w, leg] > FOOTFALL_GAP:
                fe.td_cos[w, leg] = fe.td_cos[w, leg] + wp.cos(2.0 * CK.PI * rel)
                fe.td_sin[w, leg] = fe.td_sin[w, leg] + wp.sin(2.0 * CK.PI * rel)
                fe.td_n[w, leg] = fe.td_n[w, leg] + 1
            fe.off_t[w, leg] = 0.0
        else:
            fe.off_t[w, leg] = fe.off_t[w, leg] + dt
        fe.prev_contact[w, leg] = c
    fe.pelvis_h[w, b] = fe.pelvis_h[w, b] + pel[2]
    fe.chest_h[w, b] = fe.chest_h[w, b] + sc.p[w, cm.chest][2]
    h = fe.head
    head_com = sc.R[w, h] @ (sc.vv[w, h] + wp.cross(sc.vw[w, h], m.com[h]))
    fe.head_h[w, b] = fe.head_h[w, b] + (sc.p[w, h] + sc.R[w, h] @ m.com[h])[2]
    if step % HEAD_DT_STEPS == 0:
        if fe.steps[w] > HEAD_DT_STEPS:
            a = (head_com - fe.head_v_prev[w]) / (float(HEAD_DT_STEPS) * dt)
            fe.head_a2[w] = fe.head_a2[w] + wp.dot(a, a)
            fe.head_n[w] = fe.head_n[w] + 1
        fe.head_v_prev[w] = head_com
    # leg-frame forward axes against the desired ones (heading +x, desired pitch)
    for fr in range(2):
        link = cm.chest
        front = 1
        if fr == 1:
            link = cm.pelvis
            front = 0
        xd = wp.quat_to_matrix(CK.quat_y(CK.leg_frame_pitch(params, w, front, phi))) @ wp.vec3(1.0, 0.0, 0.0)
        x = sc.R[w, link] @ wp.vec3(1.0, 0.0, 0.0)
        fe.rot_sum[w] = fe.rot_sum[w] + wp.degrees(wp.acos(wp.clamp(wp.dot(x, xd), -1.0, 1.0)))
        fe.rot_n[w] = fe.rot_n[w] + 1


def allocate(worlds: int, *, t_start: float, head: int, device) -> Features:
    """Zeroed feature sums for `worlds` worlds on `device`."""
    fe = Features()
    fe.t_start = float(t_start)
    fe.head = int(head)
    with wp.ScopedDevice(device):
        fe.time = wp.zeros(worlds, dtype=float)
        fe.start_pos = wp.zeros(worlds, dtype=wp.vec3)
        fe.end_pos = wp.zeros(worlds, dtype=wp.vec3)
        fe.head_v_prev = wp.zeros(worlds, dtype=wp.vec3)
        fe.head_a2 = wp.zeros(worlds, dtype=float)
        fe.head_n = wp.zeros(worlds, dtype=int)
        fe.rot_sum = wp.zeros(worlds, dtype=float)
        fe.rot_n = wp.zeros(worlds, dtype=int)
        for name in ("contact_n", "prev_contact", "td_n"):
            setattr(fe, name, wp.zeros((worlds, 4), dtype=int))
        # a foot already down when the sums start lands "after a long gap" (as before)
        fe.off_t = wp.full((worlds, 4), 1.0e3, dtype=float)
        fe.td_cos = wp.zeros((worlds, 4), dtype=float)
        fe.td_sin = wp.zeros((worlds, 4), dtype=float)
        fe.foot_rel = wp.zeros((worlds, 4, NB), dtype=wp.vec3)
        fe.bin_n = wp.zeros((worlds, NB), dtype=int)
        fe.pelvis_h = wp.zeros((worlds, NB), dtype=float)
        fe.chest_h = wp.zeros((worlds, NB), dtype=float)
        fe.head_h = wp.zeros((worlds, NB), dtype=float)
        fe.steps = wp.zeros(worlds, dtype=int)
    return fe


def summarize(fe: Features) -> dict:
    """Host summary (numpy) of the sums: per world

    time [s], velocity (W, 2) [m/s], head_accel_rms [m/s^2], rotation_deg, duty_factor
    (W, 4), footfall_phase (W, 4) relative to LH (nan if a foot never landed),
    foot_path (W, 4, NB, 3) [m], pelvis/chest/head_height (W, NB) [m] (nan in empty bins).
    """
    time = fe.time.numpy().astype(np.float64)
    safe_t = np.maximum(time, 1e-9)
    d = fe.end_pos.numpy() - fe.start_pos.numpy()
    vel = d[:, :2] / safe_t[:, None]
    steps = np.maximum(fe.steps.numpy(), 1)
    head_n = fe.head_n.numpy()
    head_rms = np.sqrt(fe.head_a2.numpy() / np.maximum(head_n, 1))
    rot = fe.rot_sum.numpy() / np.maximum(fe.rot_n.numpy(), 1)
    duty = fe.contact_n.numpy() / steps[:, None]
    n_td = fe.td_n.numpy()
    ang = np.arctan2(fe.td_sin.numpy(), fe.td_cos.numpy()) / (2 * np.pi)
    ang = np.where(n_td > 0, ang, np.nan)
    footfall = (ang - ang[:, 2:3]) % 1.0
    bn = fe.bin_n.numpy().astype(np.float64)
    with np.errstate(invalid="ignore", divide="ignore"):
        foot_path = fe.foot_rel.numpy() / bn[:, None, :, None]
        pel = fe.pelvis_h.numpy() / bn
        che = fe.chest_h.numpy() / bn
        hed = fe.head_h.numpy() / bn
    return {
        "time": time,
        "velocity": vel,
        "head_accel_rms": head_rms,
        "rotation_deg": rot,
        "duty_factor": duty,
        "footfall_phase": footfall,
        "foot_path": foot_path,
        "pelvis_height": pel,
        "chest_height": che,
        "head_height": hed,
    }
