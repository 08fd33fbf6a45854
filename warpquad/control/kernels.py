"""The gait controller of Coros et al. 2011 as Warp functions, one world per thread.

Called once per control step (1 kHz) inside the fused rollout kernel, after the
kinematics of the step and before the joint forces; it writes generalized forces
(N, nv) that the dynamics then clamp to the torque limits and integrate.

Parts, in the order computed:
1. gait graph: phase phi += dt / T; per leg a swing window [liftoff, liftoff + swing);
   a foot that touches down late in swing (phi_sw > EARLY_STRIKE) switches to stance early.
2. leg frames (pelvis = rear, chest = front): desired orientation (heading +x, pitch a
   function of phi); PD -> the torque tau_LF the legs must exert on the leg frame.
3. swing legs: velocity-based foot placement, swing trajectory (ground-plane
   interpolation + height profile), toe-off / strike anticipation of the metacarpal /
   metatarsal, analytic IK in the leg plane, PD.
4. stance legs: IK toward the desired leg-frame height for knee, ankle and toe (PD), and
   three virtual forces on the leg frame (height F_h, velocity F_v, per-leg F_D(D))
   mapped to joint torques by tau = -J^T F over the chain leg frame -> foot.
5. spine: the rotation between the desired front and rear leg frames spread evenly over
   the spine joints (PD); neck and head on phase-dependent targets; tail to its pose.
6. gravity compensation: -m g at the COM of each link of the swing legs, spine, neck,
   head and tail, through J^T.
7. stance hips/shoulders: no PD; each takes (-(tau_LF) - (torques of the other joints
   on the leg frame)) / N so that the net torque on the leg frame is tau_LF.
"""

import warp as wp

from ..constants import JointType
from ..sim.kernels import Model, Scratch, ground_height, ground_normal, slope_run, smooth_ground, terrain_uneven
from ..sim.spatial import quat_rotvec, quat_wxyz
from . import layout as L
from .schedule import phase_lerp, smoothstep

wp.set_module_options({"enable_backward": False})

PI = wp.constant(3.14159265358979)

# Named constants of the controller (every other number is a parameter, params.py).
# A swing foot that touches down after this fraction of its swing goes to stance at once
# (strike anticipation); a foot must lift off before it to start a swing.
EARLY_STRIKE = wp.constant(0.8)
# Cap on the sideways speed [m/s] that path following may ask for: steering back to the
# path must not ask more of the legs than a gentle drift.
PATH_VY_MAX = wp.constant(0.3)
# The swing height profile ends this far below the ground [m] so the foot reaches for the
# ground and lands inside its swing window (the early-strike rule then hands it to stance),
# as a dog's paw does, instead of arriving with no load.
SWING_REACH_DEPTH = wp.constant(0.015)
# Leg IK: the hip-ankle distance is kept inside (|L1 - L2| + IK_MIN_FOLD, IK_MAX_REACH (L1 +
# L2)) so that the law of cosines stays away from its singular ends (straight or folded leg).
IK_MIN_FOLD = wp.constant(1.0e-3)  # [m]
IK_MAX_REACH = wp.constant(0.995)
# Shortest lead time [s] used as a divisor in the toe-off / strike angle ramps (guards a
# zero dta or swing time; far below any physical ramp).
MIN_RAMP_TIME = wp.constant(1.0e-3)
# Rotations smaller than this [rad] count as none (spine split: axis undefined).
TINY_ANGLE = wp.constant(1.0e-6)
# Load sharing (load_ramp): the smallest share weight of a stance leg, so that a frame
# whose every stance leg is at the start or end of its stance still divides its load.
LOAD_MIN_WEIGHT = wp.constant(0.05)
# The roll torque needs stance feet spread sideways: below this spread [m^2] (one foot, or
# feet in line) a frame gets none (1 cm apart: 5e-5 m^2).
ROLL_MIN_SPREAD = wp.constant(5.0e-5)
# Turning: the chest's heading leads the pelvis's by the heading change over the distance
# between them, turn rate x distance / speed; below this speed [m/s] the speed is taken
# as this, so a dog turning on the spot does not fold its spine ...
TURN_MIN_SPEED = wp.constant(0.5)
# ... and the bend is capped at this [rad] (the spine's joints allow 0.35 rad each).
TURN_MAX_BEND = wp.constant(0.5)
# The integral speed feedback's state is capped at this [m] (1 m/s for 1 s), so a dog
# held back (a push from the front, a slope) does not wind it up without bound.
SPEED_INT_MAX = wp.constant(1.0)
# The swing's horizontal path completes at no earlier than this fraction of the swing,
# however large swing_retract (a zero-length horizontal phase would be a jump).
SWING_MIN_REACH = wp.constant(0.5)
# Crossover guard (cross_guard): a swing foot may land at most this far [m] past its leg
# frame's midline, on the other leg's side. A trot's own steps cross too: its inner hind
# foot in a 45 deg/s turn stands up to 8 cm past the midline. Measured on the trot (12
# starts of each skill trial, seed 5; the 8-push sweep): 5 cm held 123 N but turned left
# from 7 starts of 12 (10 unguarded), 12 cm holds 130 N and turns from 12 both ways
CROSS_MARGIN = wp.constant(0.12)
# a lead change blends the gait graph to its mirror over this many strides ("about one",
# as the issue asks of a gait transition's graph; schedule.BLEND_STRIDES is 1.5). At 1 the
# transverse gallop's search best turned left from 192 of 192 starts (docs/controller.md)
LEAD_BLEND_STRIDES = wp.constant(1.0)
# Stance virtual forces are kept inside this fraction of the friction cone (mu of the
# ground): the stance-hip torques and the legs' own dynamics add ground force the virtual
# force does not count, so asking for the whole cone would make the paw slip.
FRICTION_MARGIN = wp.constant(0.8)
# Uneven ground (swing_terrain): the swing reads the terrain at this many points evenly
# spaced along its path (8: 5-10 cm apart on a trot's step, finer than the 0.4 m bumps of
# the rough ground; 4 let the trot stub more: 10 of 24 runs fell against 6) ...
SWING_LOOKAHEAD_SAMPLES = wp.constant(8)
# Slowing for rough ground (rough_slow): the ground's relief is read along the heading from
# under the pelvis to ROUGH_AHEAD_S of travel at the commanded speed ahead of the chest
# (0.75 s: at ROUGH_SPEED_RATE a dog slows by 0.56 m/s in that time, so it has slowed
# when it reaches the feature), at ROUGH_SAMPLES points (12: about 15 cm apart for the
# trot, finer than the 0.4 m bumps) ...
ROUGH_AHEAD_S = wp.constant(0.75)
ROUGH_SAMPLES = wp.constant(12)
# ... and the desired speed follows the limit it sets at no more than this [m/s^2], the
# rate at which a course's segments slow down (SLOW_DOWN_RATE, control/schedule.py)
ROUGH_SPEED_RATE = wp.constant(0.75)
# ... and lifts the paw by this many times the ground's relief under the path (its highest
# point above its lowest, relative to the line from lift-off to landing). Trot on 2 cm
# rough ground, 24 runs: 1x fell in 17, 2x in 6, 3x in 14 (a high paw lands late).
SWING_RELIEF_GAIN = wp.constant(2.0)
# A paw that stepped down a step and has not touched the lower level when its swing
# window ends stays in swing, reaching down, for up to this fraction of its swing time
# more: in stance, its hip would take its share of the leg frame's torque with no ground
# to push on and swing the paw back onto the edge (the walk, 4-cm steps down).
LATE_STRIKE = wp.constant(0.5)
# A stance foot this far [m] above the ground under it, and not touching, has missed its
# footing and reaches down for the ground (rough ground only, see there).
STANCE_REACH_GAP = wp.constant(0.02)
# flight compensation divides a frame's weight by the share of the cycle it stands on;
# this floor keeps a gait graph with (almost) no stance from asking for unbounded lift
MIN_FRAME_SUPPORT = wp.constant(0.2)
# a frame's stance share this close to 1 [cycles] is 1: no flight, no extra lift
FULL_SUPPORT_TOL = wp.constant(1.0e-5)


@wp.func
def inside_friction_cone(F: wp.vec3, n: wp.vec3, mu: float):
    """The ground reaction F [N] a stance foot asks for, projected into the cone
    |F_t| <= mu F_n about the ground normal n: the ground can only push, and it can only
    hold a sideways pull up to mu times the push. The push is kept; the sideways part
    shrinks."""
    fn = wp.max(wp.dot(F, n), 0.0)
    ft = F - n * wp.dot(F, n)
    ftn = wp.length(ft)
    lim = mu * fn
    if ftn > lim:
        ft = ft * (lim / ftn)
    return n * fn + ft


@wp.func
def terrain_grade(m: Model, w: int, mid: wp.vec3, heading: wp.vec3, base: float):
    """The terrain's grade along the heading [rad] (+ uphill), as the mean slope of the
    smooth terrain (slope, height field) over `base` [m] centred under `mid`: the rise
    from the ground under the pelvis to the ground under the chest. On rough ground the
    slope at one point swings with every bump; the body pitches with the ground under its
    two leg frames, not with the bump under its belly. 0 on flat ground and on steps."""
    if not terrain_uneven(m, w):
        return float(0.0)
    a = mid - heading * (0.5 * base)
    b = mid + heading * (0.5 * base)
    ha, _ax, _ay = smooth_ground(m, w, a[0], a[1])
    hb, _bx, _by = smooth_ground(m, w, b[0], b[1])
    return wp.atan((hb - ha) / base)


@wp.func
def ground_relief(m: Model, w: int, a: wp.vec3, b: wp.vec3, ga: float, gb: float, n: int):
    """The relief [m] of the ground under the line from a to b (world points, their heights
    ignored; ga, gb: the ground under them), read at n points (the last one at b): its
    highest point above its lowest, measured from the straight line from ga to gb, so a
    plane has none. The swing's and the body's path both use it."""
    lo = float(0.0)
    hi = float(0.0)
    for k in range(n):
        f = float(k + 1) / float(n)
        c = a * (1.0 - f) + b * f
        dev = ground_height(m, w, c[0], c[1]) - (ga * (1.0 - f) + gb * f)
        lo = wp.min(lo, dev)
        hi = wp.max(hi, dev)
    return hi - lo


@wp.func
def swing_terrain(m: Model, w: int, pos: wp.vec3, start: wp.vec3, target: wp.vec3, g_lift: float, g_land: float):
    """What the ground along a swing asks of it (uneven ground): (the highest ground [m]
    between the foot's point on its path now and its landing target, so that a foot that
    lags its path does not stub a rising bump; the relief [m] of the ground under the whole
    path from lift-off (start, ground g_lift) to landing (target, g_land), ground_relief).
    A dog lifts its paws higher over rough ground."""
    ahead = float(-1.0e6)
    for k in range(SWING_LOOKAHEAD_SAMPLES):
        f = float(k + 1) / float(SWING_LOOKAHEAD_SAMPLES)
        a = pos * (1.0 - f) + target * f
        ahead = wp.max(ahead, ground_height(m, w, a[0], a[1]))
    return ahead, ground_relief(m, w, start, target, g_lift, g_land, SWING_LOOKAHEAD_SAMPLES)


@wp.struct
class ControlModel:
    """The controller's view of the dog (shared by all worlds)."""

    leg_links: wp.array2d(dtype=int)  # [4, 4]: upper, lower, meta, toe link of LF, RF, LH, RH
    leg_frame: wp.array(dtype=int)  # [4] leg-frame link of each leg
    leg_front: wp.array(dtype=int)  # [4] 1 for fore legs
    seg_len: wp.array2d(dtype=float)  # [4, 4] segment lengths [m]: thigh, shank, meta, toe->foot centre
    seg_beta: wp.array2d(dtype=float)  # [4, 4] zero-pose forward angle of each segment from vertical [rad]
    bend: wp.array(dtype=float)  # [4] +1 knee ahead of the hip-ankle line (hind), -1 behind (fore)
    foot_cp: wp.array(dtype=int)  # [4] contact point index of each foot sphere
    foot_radius: float
    pelvis: int
    chest: int
    spine: wp.array(dtype=int)  # links whose joints make the spine (spine1 .. chest)
    neck: wp.array(dtype=int)  # neck1, neck2, neck3, head
    tail: wp.array(dtype=int)  # tail1 .. tail4
    frame_mass: wp.array(dtype=float)  # [2] weight share of the front, rear leg frame [kg]


@wp.struct
class ControlState:
    """Per-world controller state."""

    phase: wp.array(dtype=float)  # gait phase phi in [0, 1)
    swing: wp.array2d(dtype=int)  # [W, 4] 1 while the leg swings
    liftoff_pos: wp.array2d(dtype=wp.vec3)  # foot position at lift-off (world) [m]
    tau: wp.array2d(dtype=float)  # [W, nv] controller output: generalized forces
    yaw_d: wp.array(dtype=float)  # desired heading [rad] (turns at the commanded rate)
    path: wp.array(dtype=wp.vec3)  # the point on the desired path the dog is abreast of (world) [m]
    v_int: wp.array(dtype=float)  # integrated forward speed error [m] (speed_ki)
    rough_share: wp.array(dtype=float)  # share of the commanded speed the rough ground ahead allows (rough_slow)
    segment: wp.array(dtype=int)  # the course segment v_int was integrated in
    stance_t: wp.array2d(dtype=float)  # [W, 4] time since the foot touched down [s] (load_ramp)
    lead: wp.array(dtype=float)  # 0: the gait graph as written, 1: mirrored (left <-> right legs)


@wp.func
def foot_position(m: Model, sc: Scratch, cm: ControlModel, w: int, leg: int):
    """Centre of the leg's foot sphere in world coordinates [m] (from this step's kinematics)."""
    toe = cm.leg_links[leg, 3]
    return sc.p[w, toe] + sc.R[w, toe] @ m.cp_pos[cm.foot_cp[leg]]


@wp.func
def step_grade(m: Model, sc: Scratch, cm: ControlModel, st: ControlState, w: int, heading: wp.vec3):
    """The grade [rad] (+ uphill) a step puts between the leg frames: the rise from the
    ground the rear frame stands on to the ground the front frame stands on, over the
    distance between them. A leg stands on the ground under its foot in stance and, in
    swing, on the ground it lifted off from (so a frame in flight keeps the ground it left,
    and the grade changes only as feet land); a frame stands on the mean of its two legs'.
    The stance legs hold each frame at its height above the ground under its feet, so with
    the front feet on the step and the hind feet below it the trunk is pitched nose up; a
    level orientation target then fights the height targets (the shoulders' torques that
    pitch the chest down push the front feet forward against the ground: a brake, and the
    walk stopped dead at a 5-cm step). 0 off steps."""
    if m.step_h[w] == 0.0:
        return float(0.0)
    gf = float(0.0)
    gr = float(0.0)
    for leg in range(4):
        f = st.liftoff_pos[w, leg]
        if st.swing[w, leg] == 0:
            f = foot_position(m, sc, cm, w, leg)
        if cm.leg_front[leg] != 0:
            gf = gf + 0.5 * ground_height(m, w, f[0], f[1])
        else:
            gr = gr + 0.5 * ground_height(m, w, f[0], f[1])
    d = sc.p[w, cm.chest] - sc.p[w, cm.pelvis]
    run = wp.max(wp.dot(d, heading), 0.5 * wp.length(d))
    return wp.atan((gf - gr) / run)


@wp.func
def stepped_down(m: Model, sc: Scratch, cm: ControlModel, st: ControlState, w: int, leg: int):
    """True where a step's ground under the leg's foot is lower than where the foot last
    lifted off: it swung from the top down over the edge (False off steps)."""
    if m.step_h[w] == 0.0:
        return False
    f = foot_position(m, sc, cm, w, leg)
    a = st.liftoff_pos[w, leg]
    return ground_height(m, w, a[0], a[1]) > ground_height(m, w, f[0], f[1])


@wp.func
def load_weight(p: wp.array2d(dtype=float), w: int, leg: int, t_stance: float, t_to_lo: float):
    """A stance leg's load-sharing weight in [LOAD_MIN_WEIGHT, 1]: ramps up over load_ramp
    [s] after touch-down (t_stance) and down over load_ramp before lift-off (t_to_lo);
    load_ramp = 0: 1 (an even split)."""
    r = p[w, L.P_LOAD_RAMP]
    if r <= 0.0:
        return 1.0
    return wp.clamp(wp.min(t_stance, t_to_lo) / r, LOAD_MIN_WEIGHT, 1.0)


@wp.func
def frac(x: float):
    return x - wp.floor(x)


@wp.func
def quat_y(a: float):
    return wp.quat_from_axis_angle(wp.vec3(0.0, 1.0, 0.0), a)


@wp.func
def quat_x(a: float):
    return wp.quat_from_axis_angle(wp.vec3(1.0, 0.0, 0.0), a)


@wp.func
def quat_z(a: float):
    return wp.quat_from_axis_angle(wp.vec3(0.0, 0.0, 1.0), a)


@wp.func
def pd_ball(
    m: Model,
    st: ControlState,
    q: wp.array2d(dtype=float),
    qd: wp.array2d(dtype=float),
    w: int,
    link: int,
    target: wp.quat,
    gain: wp.vec3,
):
    """PD torque on a ball joint toward target (parent-relative), gains = dog's x gain[k] about
    axis k of the joint's rotation vector (x roll, y pitch, z yaw; wp.vec3(g): g on all three)."""
    s = m.qstart[link]
    d = m.dstart[link]
    qj = wp.normalize(quat_wxyz(q[w, s], q[w, s + 1], q[w, s + 2], q[w, s + 3]))
    e = quat_rotvec(wp.quat_inverse(target) * qj)
    for k in range(3):
        st.tau[w, d + k] = st.tau[w, d + k] - gain[k] * (m.dof_kp[d + k] * e[k] + m.dof_kd[d + k] * qd[w, d + k])


@wp.func
def pd_hinge(
    m: Model,
    st: ControlState,
    q: wp.array2d(dtype=float),
    qd: wp.array2d(dtype=float),
    w: int,
    link: int,
    target: float,
    gain: float,
):
    """PD torque on a hinge toward target [rad]."""
    s = m.qstart[link]
    d = m.dstart[link]
    st.tau[w, d] = st.tau[w, d] + gain * (m.dof_kp[d] * (target - q[w, s]) - m.dof_kd[d] * qd[w, d])


@wp.func
def add_point_force(
    m: Model, sc: Scratch, st: ControlState, w: int, link: int, point: wp.vec3, force: wp.vec3, sign: float
):
    """tau += sign * J_j^T force for the joint of `link` (the joint between link and its
    parent), with force acting at a world point: a virtual force through J^T."""
    r = point - sc.p[w, link]
    tw = wp.cross(r, force) * sign  # world torque about the joint
    d = m.dstart[link]
    if m.jtype[link] == JointType.BALL:
        tl = wp.transpose(sc.R[w, link]) @ tw
        for k in range(3):
            st.tau[w, d + k] = st.tau[w, d + k] + tl[k]
    else:
        st.tau[w, d] = st.tau[w, d] + wp.dot(sc.R[w, link] @ m.axis[link], tw)


@wp.func
def compensate_link(m: Model, sc: Scratch, st: ControlState, w: int, link: int, base: int, frac: float):
    """Gravity compensation of one link: -frac m g at its COM through J^T over the joints
    from `base` (an ancestor, held fixed) down to `link`."""
    com = sc.p[w, link] + sc.R[w, link] @ m.com[link]
    f = -frac * m.mass[link] * m.gravity
    j = link
    while j != base:
        add_point_force(m, sc, st, w, j, com, f, 1.0)
        j = m.parent[j]


@wp.func
def joint_torque_world(m: Model, sc: Scratch, st: ControlState, w: int, link: int):
    """The controller's current torque at link's joint, as a world vector (ball) [N m]."""
    d = m.dstart[link]
    if m.jtype[link] == JointType.BALL:
        return sc.R[w, link] @ wp.vec3(st.tau[w, d], st.tau[w, d + 1], st.tau[w, d + 2])
    return (sc.R[w, link] @ m.axis[link]) * st.tau[w, d]


@wp.func
def leg_ik(cm: ControlModel, leg: int, d: wp.vec3, alpha_m: float, alpha_t: float):
    """Analytic IK in the leg plane. d: foot-sphere centre relative to the hip, leg-frame
    coordinates [m]; alpha_m, alpha_t: desired forward angles from vertical of the
    metacarpal/metatarsal and toe [rad]. Returns (roll, hip pitch, knee, ankle, toe)
    joint targets [rad] as a vec4 (pitch..toe) and the roll."""
    roll = wp.atan2(d[1], -d[2])
    X = d[0]
    Z = -wp.sqrt(d[1] * d[1] + d[2] * d[2])
    Lt = cm.seg_len[leg, 3]
    Lm = cm.seg_len[leg, 2]
    L1 = cm.seg_len[leg, 0]
    L2 = cm.seg_len[leg, 1]
    ax = X - Lt * wp.sin(alpha_t) - Lm * wp.sin(alpha_m)
    az = Z + Lt * wp.cos(alpha_t) + Lm * wp.cos(alpha_m)
    r = wp.sqrt(ax * ax + az * az)
    r = wp.clamp(r, wp.abs(L1 - L2) + IK_MIN_FOLD, IK_MAX_REACH * (L1 + L2))
    alpha_a = wp.atan2(ax, -az)
    c = wp.clamp((L1 * L1 + r * r - L2 * L2) / (2.0 * L1 * r), -1.0, 1.0)
    alpha1 = alpha_a + cm.bend[leg] * wp.acos(c)
    kx = L1 * wp.sin(alpha1)
    kz = -L1 * wp.cos(alpha1)
    alpha2 = wp.atan2(ax - kx, -(az - kz))
    th_h = cm.seg_beta[leg, 0] - alpha1
    th_k = cm.seg_beta[leg, 1] - alpha2 - th_h
    th_m = cm.seg_beta[leg, 2] - alpha_m - th_h - th_k
    th_t = cm.seg_beta[leg, 3] - alpha_t - th_h - th_k - th_m
    return roll, wp.vec4(th_h, th_k, th_m, th_t)


@wp.func
def mirror_leg(leg: int):
    """LF <-> RF, LH <-> RH (constants.LEGS order)."""
    return leg + 1 - 2 * (leg % 2)


@wp.func
def leg_liftoff(p: wp.array2d(dtype=float), st: ControlState, w: int, leg: int):
    """The leg's lift-off phase, blended towards its mirror leg's by st.lead."""
    lo = p[w, L.P_LIFTOFF + leg]
    b = st.lead[w]
    if b == 0.0:
        return lo
    return frac(phase_lerp(lo, p[w, L.P_LIFTOFF + mirror_leg(leg)], b))


@wp.func
def swing_fraction(p: wp.array2d(dtype=float), st: ControlState, w: int, leg: int, ramp_frac: float):
    """The leg's swing fraction now: 1 - start_duty at v = 0, the gait graph's at full
    speed (dogs shorten their stance as they speed up)."""
    sw = p[w, L.P_SWING + leg]
    b = st.lead[w]
    if b != 0.0:
        sw = sw + b * (p[w, L.P_SWING + mirror_leg(leg)] - sw)
    sw0 = 1.0 - p[w, L.P_START_DUTY]
    return sw0 + (sw - sw0) * ramp_frac


@wp.func
def stance_overlap(a1: float, d1: float, a2: float, d2: float):
    """Length [cycles] of the overlap of two stance windows on the gait cycle, [a1, a1 + d1)
    and [a2, a2 + d2) (a in [0, 1), d in [0, 1]): the second shifted by -1, 0 and +1."""
    o = float(0.0)
    for k in range(3):
        b = a2 + float(k - 1)
        o = o + wp.max(0.0, wp.min(a1 + d1, b + d2) - wp.max(a1, b))
    return o


@wp.func
def frame_support(p: wp.array2d(dtype=float), st: ControlState, cm: ControlModel, w: int, front: int, ramp_frac: float):
    """Fraction [0, 1] of the gait cycle in which the leg frame has a leg in stance, by the
    gait graph now (its duty factors shorten as v_d ramps up): the union of its two legs'
    stance windows. 1: never in flight (the walk, the pace); a gallop's frames: 0.37-0.4."""
    a0 = float(0.0)
    d0 = float(0.0)
    a1 = float(0.0)
    d1 = float(0.0)
    n = int(0)
    for leg in range(4):
        if cm.leg_front[leg] == front:
            sw = swing_fraction(p, st, w, leg, ramp_frac)
            if n == 0:
                a0 = frac(leg_liftoff(p, st, w, leg) + sw)  # touch-down
                d0 = 1.0 - sw
            else:
                a1 = frac(leg_liftoff(p, st, w, leg) + sw)
                d1 = 1.0 - sw
            n = n + 1
    u = d0 + d1 - stance_overlap(a0, d0, a1, d1)
    if u >= 1.0 - FULL_SUPPORT_TOL:
        return 1.0  # no flight (the pace's 0.5 + 0.5 may sum to a hair under 1)
    return u


@wp.func
def frame_param(p: wp.array2d(dtype=float), w: int, front: int, i_front: int, i_rear: int):
    if front != 0:
        return p[w, i_front]
    return p[w, i_rear]


@wp.func
def leg_frame_pitch(p: wp.array2d(dtype=float), w: int, front: int, phi: float):
    base = frame_param(p, w, front, L.P_PITCH_FRONT, L.P_PITCH_REAR)
    amp = frame_param(p, w, front, L.P_PITCH_AMP_FRONT, L.P_PITCH_AMP_REAR)
    return base + amp * wp.sin(2.0 * PI * phi)


@wp.func
def control(
    m: Model,
    sc: Scratch,
    cm: ControlModel,
    st: ControlState,
    contact_active: wp.array2d(dtype=int),
    q: wp.array2d(dtype=float),
    qd: wp.array2d(dtype=float),
    p: wp.array2d(dtype=float),
    w: int,
    t: float,
    dt: float,
    turn: float,
):
    """One control step of world w at time t [s] with parameters p[w] and commanded turn
    rate turn [rad/s] (+ = to the left): writes st.tau[w, :]."""
    nv = qd.shape[1]
    for k in range(nv):
        st.tau[w, k] = 0.0
    T = p[w, L.P_STRIDE_PERIOD]
    ramp = p[w, L.P_SPEED_RAMP]
    vd = p[w, L.P_SPEED]
    ramp_frac = float(1.0)
    if ramp > 0.0:
        ramp_frac = wp.min(t / ramp, 1.0)
    vd = vd * ramp_frac
    phi = st.phase[w]
    g = m.gravity
    # the heading frame: the desired heading turns at the commanded rate; the dog follows
    # the path it traces, so one that drifted sideways aims back at it
    yaw = st.yaw_d[w]
    heading = wp.vec3(wp.cos(yaw), wp.sin(yaw), 0.0)
    lateral = wp.vec3(-wp.sin(yaw), wp.cos(yaw), 0.0)
    p_pel = sc.p[w, cm.pelvis]
    # slowing for rough ground: a dog slows where the ground ahead is broken rather than
    # crossing it at its flat-ground speed (the trot at 2 m/s fell in 11 of 96 runs on 2 cm
    # ground, at 1.6 m/s in none; docs/controller.md). The desired speed is divided by
    # 1 + rough_slow x the relief ahead, and follows that limit at ROUGH_SPEED_RATE.
    if m.hf_index[w] >= 0 and p[w, L.P_ROUGH_SLOW] > 0.0:
        v_cmd = p[w, L.P_SPEED]
        p_ahead = sc.p[w, cm.chest] + heading * (v_cmd * ROUGH_AHEAD_S)
        g_pel = ground_height(m, w, p_pel[0], p_pel[1])
        g_ahead = ground_height(m, w, p_ahead[0], p_ahead[1])
        relief = ground_relief(m, w, p_pel, p_ahead, g_pel, g_ahead, ROUGH_SAMPLES + 1)
        share_d = 1.0 / (1.0 + p[w, L.P_ROUGH_SLOW] * relief)
        ds = ROUGH_SPEED_RATE * dt / wp.max(v_cmd, TURN_MIN_SPEED)
        st.rough_share[w] = wp.clamp(share_d, st.rough_share[w] - ds, st.rough_share[w] + ds)
        vd = vd * st.rough_share[w]
    e_lat = wp.dot(p_pel - st.path[w], lateral)
    vyd = wp.clamp(-p[w, L.P_PATH_KP] * e_lat, -PATH_VY_MAX, PATH_VY_MAX)
    gc = p[w, L.P_GRAVITY_COMP]
    v_pel = sc.R[w, cm.pelvis] @ sc.vv[w, cm.pelvis]
    v_fwd = wp.dot(v_pel, heading)
    # integral speed feedback (after the start's ramp, capped: SPEED_INT_MAX)
    if ramp_frac >= 1.0:
        st.v_int[w] = wp.clamp(st.v_int[w] + (vd - v_fwd) * dt, -SPEED_INT_MAX, SPEED_INT_MAX)
    f_int = p[w, L.P_SPEED_KI] * st.v_int[w]
    if m.hf_index[w] >= 0:
        # rough ground slows the dog (bumps, higher paws), the integral winds up, and the
        # harder push tipped the walk (14 of 24 runs fell at 2 cm; docs/controller.md);
        # a dog on rough ground goes slower rather than pushing harder
        f_int = f_int * p[w, L.P_ROUGH_KI]

    # lead change (lead_change > 0): a galloping dog turns on its inside lead and changes
    # lead to turn the other way; turning away from its lead, the gait graph blends to its
    # mirror image (left and right legs swapped) over LEAD_BLEND_STRIDES, and keeps the new
    # lead until a turn the other way (the transverse gallop lost left turns to its right
    # lead; docs/controller.md). The lead is the side whose front leg lands second.
    if p[w, L.P_LEAD_CHANGE] > 0.0 and turn != 0.0:
        td_l = frac(p[w, L.P_LIFTOFF + 0] + p[w, L.P_SWING + 0])
        td_r = frac(p[w, L.P_LIFTOFF + 1] + p[w, L.P_SWING + 1])
        right_lead = frac(td_r - td_l) < 0.5
        lead_to = float(0.0)
        if (right_lead and turn > 0.0) or ((not right_lead) and turn < 0.0):
            lead_to = 1.0
        rate = dt / (T * LEAD_BLEND_STRIDES)
        st.lead[w] = wp.clamp(lead_to, st.lead[w] - rate, st.lead[w] + rate)

    # -- 1. gait graph ------------------------------------------------------------------
    for leg in range(4):
        lo = leg_liftoff(p, st, w, leg)
        sw = swing_fraction(p, st, w, leg, ramp_frac)
        s = frac(phi - lo)
        in_window = s < sw
        phi_sw = s / sw
        foot_down = contact_active[w, cm.foot_cp[leg]] != 0
        if st.swing[w, leg] != 0:
            ends = (not in_window) or (phi_sw > EARLY_STRIKE and foot_down)
            # (late strike: a paw that stepped down keeps reaching for the lower level)
            if ends and not foot_down and s < sw * (1.0 + LATE_STRIKE) and stepped_down(m, sc, cm, st, w, leg):
                ends = False
            if ends:
                st.swing[w, leg] = 0
                st.stance_t[w, leg] = 0.0
        else:
            if in_window and phi_sw < EARLY_STRIKE:
                st.swing[w, leg] = 1
                st.liftoff_pos[w, leg] = foot_position(m, sc, cm, w, leg)
            else:
                st.stance_t[w, leg] = st.stance_t[w, leg] + dt

    # -- 2. leg frames: desired orientation, PD -> tau_LF (world) ---------------------
    # the chest's heading leads the pelvis's through a turn (the spine bends), and both
    # pitch with the ground's grade along the heading (nose up uphill)
    bend = p[w, L.P_TURN_SPINE] * turn * wp.length(sc.p[w, cm.chest] - p_pel) / wp.max(vd, TURN_MIN_SPEED)
    bend = wp.clamp(bend, -TURN_MAX_BEND, TURN_MAX_BEND)
    mid = 0.5 * (sc.p[w, cm.chest] + p_pel)
    grade = terrain_grade(m, w, mid, heading, wp.length(sc.p[w, cm.chest] - p_pel))
    if p[w, L.P_STEP_PITCH] != 0.0:
        grade = grade + p[w, L.P_STEP_PITCH] * step_grade(m, sc, cm, st, w, heading)
    q_front_d = quat_z(yaw + 0.5 * bend) * quat_y(leg_frame_pitch(p, w, 1, phi) - grade)
    q_rear_d = quat_z(yaw - 0.5 * bend) * quat_y(leg_frame_pitch(p, w, 0, phi) - grade)
    # the sideways axis of each frame's lateral foot placement: in a turn the spine bends,
    # the chest's heading leading the middle one by half the bend and the pelvis's lagging
    # by as much, so a frame running on its own arc has a sideways velocity against the
    # middle heading that the placement then fights (the walk's pelvis moved 13 degrees off
    # its heading at 60 deg/s, 37 at sfp_lateral 0.2); turn_frame_lateral measures it in
    # the frame's own heading (0: the middle heading, bit for bit; a straight path has no
    # bend)
    lat_front = lateral
    lat_rear = lateral
    k_tf = p[w, L.P_TURN_FRAME_LATERAL]
    if k_tf != 0.0:
        hb = 0.5 * bend * k_tf
        lat_front = wp.vec3(-wp.sin(yaw + hb), wp.cos(yaw + hb), 0.0)
        lat_rear = wp.vec3(-wp.sin(yaw - hb), wp.cos(yaw - hb), 0.0)
    tau_lf_front = wp.vec3()
    tau_lf_rear = wp.vec3()
    roll_front = float(0.0)
    roll_rear = float(0.0)
    for fr in range(2):  # 0: front (chest), 1: rear (pelvis)
        link = cm.chest
        qd_ = q_front_d
        if fr == 1:
            link = cm.pelvis
            qd_ = q_rear_d
        Rd = wp.quat_to_matrix(qd_)
        e = quat_rotvec(wp.quat_from_matrix(Rd @ wp.transpose(sc.R[w, link])))
        om = sc.R[w, link] @ sc.vw[w, link]
        tlf = p[w, L.P_LF_KP] * e - p[w, L.P_LF_KD] * om
        # roll about the heading, held also by the stance legs' vertical forces (below)
        troll = p[w, L.P_ROLL_KP] * wp.dot(e, heading) - p[w, L.P_ROLL_KD] * wp.dot(om, heading)
        if fr == 0:
            tau_lf_front = tlf
            roll_front = troll
        else:
            tau_lf_rear = tlf
            roll_rear = troll

    # heading: the yaw parts of tau_LF cannot pass through point feet under the hips; a
    # quadruped turns by pushing sideways in opposite directions front and rear, so the
    # yaw torque becomes a lateral force couple on the two leg frames (added to F_v)
    half_len = 0.5 * wp.length(sc.p[w, cm.chest] - sc.p[w, cm.pelvis])
    yaw_couple = (tau_lf_front[2] + tau_lf_rear[2]) / (2.0 * half_len)

    # -- 5. spine, neck, head, tail -----------------------------------------------------
    q_rel = wp.quat_inverse(q_rear_d) * q_front_d
    rv = quat_rotvec(q_rel)
    nsp = cm.spine.shape[0]
    ang = wp.length(rv)
    q_step = wp.quat_identity()
    if ang > TINY_ANGLE:
        q_step = wp.quat_from_axis_angle(rv / ang, ang / float(nsp))
    # the back can be stiffer in yaw than in pitch and roll (spine_yaw_gain): stiff in yaw
    # it holds the leg frames' headings, but stiff in roll it will not lean into a turn
    # (docs/controller.md)
    g_sp = p[w, L.P_SPINE_GAIN]
    g_axes = wp.vec3(g_sp, g_sp, g_sp + p[w, L.P_SPINE_YAW_GAIN])
    for k in range(nsp):
        pd_ball(m, st, q, qd, w, cm.spine[k], q_step, g_axes)
    npitch = p[w, L.P_NECK_PITCH] + p[w, L.P_NECK_AMP] * wp.sin(2.0 * PI * (phi + p[w, L.P_NECK_PHASE]))
    nneck = cm.neck.shape[0]
    for k in range(nneck - 1):
        pd_ball(m, st, q, qd, w, cm.neck[k], quat_y(npitch / float(nneck - 1)), wp.vec3(p[w, L.P_NECK_GAIN]))
    pd_ball(m, st, q, qd, w, cm.neck[nneck - 1], quat_y(p[w, L.P_HEAD_PITCH]), wp.vec3(p[w, L.P_NECK_GAIN]))
    for k in range(cm.tail.shape[0]):
        tp = float(0.0)
        if k == 0:
            tp = p[w, L.P_TAIL_PITCH]
        pd_ball(m, st, q, qd, w, cm.tail[k], quat_y(tp), wp.vec3(p[w, L.P_TAIL_GAIN]))

    # -- 3./4. legs -----------------------------------------------------------------
    n_stance_front = int(0)
    n_stance_rear = int(0)
    # each leg frame's stance feet: their mean sideways offset [m] and spread about it
    # (sum of squared deviations [m^2]); the roll torque is shared in proportion to the
    # deviation, so it changes no frame's net vertical force (a frame on one foot: none)
    y_front = float(0.0)
    y_rear = float(0.0)
    yy_front = float(0.0)
    yy_rear = float(0.0)
    # load sharing: a stance leg takes its share of the frame's virtual force and of
    # tau_LF in proportion to a weight that ramps up over load_ramp after touch-down and
    # down over load_ramp before lift-off; on firm ground a share that jumps when the
    # other leg of the frame lands or lifts unloads or slams the foot (walk: the planted
    # paw left the ground for 20-40 ms at each contralateral strike)
    wsum_front = float(0.0)
    wsum_rear = float(0.0)
    # the ground a leg frame stands on, on uneven ground: the mean terrain height under its
    # stance feet [m]; its height is held above that, so the trunk stays level and a foot
    # on a bump bends its leg while one in a hollow reaches (flat ground and steps: the
    # ground under each foot, as before; on a step the mean cost the trot and the pace
    # 2 cm of the highest step up they pass)
    gz_front = float(0.0)
    gz_rear = float(0.0)
    uneven = terrain_uneven(m, w)
    for leg in range(4):
        if st.swing[w, leg] == 0:
            f_leg = foot_position(m, sc, cm, w, leg)
            p_frame = sc.p[w, cm.leg_frame[leg]]
            y = wp.dot(f_leg - p_frame, lateral)
            gz_leg = float(0.0)
            if uneven:  # only uneven ground uses the frame's mean ground (stance, below)
                # on a slope, slope_carry of the plane's rise from the foot on to under
                # the frame: the frame climbs as it passes over its planted feet (held at
                # the feet's own ground, the PD pulls it down through each stance: the
                # walk ran at 0.40 m/s of 1.0 up 8 degrees; docs/skills.md)
                rise = m.slope[w] * (slope_run(m, w, p_frame[0]) - slope_run(m, w, f_leg[0]))
                gz_leg = ground_height(m, w, f_leg[0], f_leg[1]) + p[w, L.P_SLOPE_CARRY] * rise
            wl = load_weight(p, w, leg, st.stance_t[w, leg], frac(leg_liftoff(p, st, w, leg) - phi) * T)
            if cm.leg_front[leg] != 0:
                wsum_front = wsum_front + wl
                n_stance_front = n_stance_front + 1
                y_front = y_front + y
                yy_front = yy_front + y * y
                gz_front = gz_front + gz_leg
            else:
                wsum_rear = wsum_rear + wl
                n_stance_rear = n_stance_rear + 1
                y_rear = y_rear + y
                yy_rear = yy_rear + y * y
                gz_rear = gz_rear + gz_leg
    if n_stance_front > 0:
        y_front = y_front / float(n_stance_front)
        yy_front = yy_front - float(n_stance_front) * y_front * y_front
        gz_front = gz_front / float(n_stance_front)
    if n_stance_rear > 0:
        y_rear = y_rear / float(n_stance_rear)
        yy_rear = yy_rear - float(n_stance_rear) * y_rear * y_rear
        gz_rear = gz_rear / float(n_stance_rear)
    # flight compensation: a frame in flight for part of the cycle has its weight carried
    # by its stance legs alone; over a cycle they must lift frame mass x g / support, not
    # x g, or the height PD makes up the rest by sagging (the transverse gallop's frames,
    # in stance 40% of the cycle, ran 3-6.5 cm low at speed; docs/controller.md). Once
    # per frame and step, applied to each stance leg's share below
    lift_front = float(1.0)
    lift_rear = float(1.0)
    k_fl = p[w, L.P_FLIGHT_COMP]
    if k_fl != 0.0:
        lift_front = 1.0 + k_fl * (1.0 / wp.max(frame_support(p, st, cm, w, 1, ramp_frac), MIN_FRAME_SUPPORT) - 1.0)
        lift_rear = 1.0 + k_fl * (1.0 / wp.max(frame_support(p, st, cm, w, 0, ramp_frac), MIN_FRAME_SUPPORT) - 1.0)
    for leg in range(4):
        front = cm.leg_front[leg]
        lf = cm.leg_frame[leg]
        up = cm.leg_links[leg, 0]
        toe = cm.leg_links[leg, 3]
        R_lf = sc.R[w, lf]
        p_lf = sc.p[w, lf]
        v_lf = R_lf @ sc.vv[w, lf]
        p_hip = sc.p[w, up]
        foot = foot_position(m, sc, cm, w, leg)
        lo = leg_liftoff(p, st, w, leg)
        sw = swing_fraction(p, st, w, leg, ramp_frac)
        t_sw = sw * T
        t_st = (1.0 - sw) * T
        s = frac(phi - lo)
        phi_sw = wp.clamp(s / sw, 0.0, 1.0)
        theta_a = frame_param(p, w, front, L.P_THETA_A_FRONT, L.P_THETA_A_REAR)
        theta_b = frame_param(p, w, front, L.P_THETA_B_FRONT, L.P_THETA_B_REAR)
        dta = frame_param(p, w, front, L.P_DTA_FRONT, L.P_DTA_REAR)
        dtb = frame_param(p, w, front, L.P_DTB_FRONT, L.P_DTB_REAR)
        beta_m = cm.seg_beta[leg, 2]
        beta_t = cm.seg_beta[leg, 3]
        h_des = frame_param(p, w, front, L.P_HEIGHT_FRONT, L.P_HEIGHT_REAR) + frame_param(
            p, w, front, L.P_HEIGHT_AMP_FRONT, L.P_HEIGHT_AMP_REAR
        ) * wp.sin(2.0 * PI * (phi + frame_param(p, w, front, L.P_HEIGHT_PHASE_FRONT, L.P_HEIGHT_PHASE_REAR)))
        if st.swing[w, leg] != 0:
            # foot placement: where the foot should land, relative to where the hip will
            # be at touch-down, corrected by the velocity error (faster -> further ahead)
            t_left = (1.0 - phi_sw) * t_sw
            v_h = wp.vec3(v_lf[0], v_lf[1], 0.0)
            offs = frame_param(p, w, front, L.P_FP_OFFSET_FRONT, L.P_FP_OFFSET_REAR)
            target = p_hip + heading * (vd * t_left + 0.5 * vd * t_st + offs)
            target = target + heading * (wp.dot(v_h, heading) - vd) * p[w, L.P_SFP]
            lat_v = lat_rear
            if front != 0:
                lat_v = lat_front
            v_side = wp.dot(v_h, lat_v)
            target = target + lat_v * (v_side - vyd) * p[w, L.P_SFP_LATERAL]
            # a turn: the hip will have moved along an arc, not a line
            tau_arc = t_left + 0.5 * t_st
            target = target + lateral * (0.5 * vd * turn * tau_arc * tau_arc)
            # after a sideways shove, step wider (away from the body's midline)
            side = wp.sign(wp.dot(p_hip - p_lf, lateral))
            target = target + lateral * (side * p[w, L.P_STANCE_WIDEN] * wp.abs(v_side))
            # crossover guard: after a shove the velocity feedback above asks the far leg
            # to cross under the body (a trot's right hind, 33 cm past the midline after
            # a 150-N push from the right), where it holds the trunk rolled and the near
            # leg then has nowhere to go; a foot is kept from landing more than
            # CROSS_MARGIN past the midline, so the near leg's next step catches the body
            cross = CROSS_MARGIN + wp.dot(target - p_lf, lateral) * side
            if cross < 0.0 and p[w, L.P_CROSS_GUARD] > 0.0:
                target = target - lateral * (side * p[w, L.P_CROSS_GUARD] * cross)
            start = st.liftoff_pos[w, leg]
            # swing-leg retraction: the horizontal path completes early and the foot
            # comes straight down, landing without sliding
            reach = wp.max(1.0 - p[w, L.P_SWING_RETRACT], SWING_MIN_REACH)
            a = smoothstep(phi_sw / reach)
            pos = start * (1.0 - a) + target * a
            # the terrain: under the foot now, and where it lifted off and will land
            g_lift = ground_height(m, w, start[0], start[1])
            g_land = ground_height(m, w, target[0], target[1])
            gz = wp.max(ground_height(m, w, pos[0], pos[1]), g_lift * (1.0 - a) + g_land * a)
            hsw = frame_param(p, w, front, L.P_SWING_HEIGHT_FRONT, L.P_SWING_HEIGHT_REAR)
            if uneven or m.step_h[w] != 0.0:
                # uneven ground and steps: clear the ground ahead (a foot bound for the top
                # of a step rises to it before it reaches the riser, and one that lags its
                # path does not stub a rising bump); uneven ground also lifts the paw higher
                # over relief (on a step that cost the trot and the pace 2 cm, see there)
                ahead, relief = swing_terrain(m, w, pos, start, target, g_lift, g_land)
                gz = wp.max(gz, ahead)
                if m.step_h[w] != 0.0:
                    # ... and the paw is a sphere: it clears an edge once its centre is
                    # its radius past it, not before (a paw stepping down caught the
                    # corner with its back and hung on it through its stance)
                    r = cm.foot_radius
                    gz = wp.max(gz, ground_height(m, w, pos[0] - r, pos[1]))
                    gz = wp.max(gz, ground_height(m, w, pos[0] + r, pos[1]))
                if uneven:
                    hsw = hsw + SWING_RELIEF_GAIN * relief
            # the height profile ends SWING_REACH_DEPTH below the ground (see there)
            pos = wp.vec3(
                pos[0], pos[1], gz + cm.foot_radius + hsw * wp.sin(PI * phi_sw) - SWING_REACH_DEPTH * phi_sw * phi_sw
            )
            # toe-off to strike: theta_a at lift-off, theta_b reached dtb before strike
            sb = wp.clamp((phi_sw * t_sw) / wp.max(t_sw - dtb, MIN_RAMP_TIME), 0.0, 1.0)
            th_off = theta_a * (1.0 - sb) + theta_b * sb
            d = wp.transpose(R_lf) @ (pos - p_hip)
            roll, th = leg_ik(cm, leg, d, beta_m - th_off, beta_t)
            gain = p[w, L.P_SWING_GAIN]
            pd_ball(m, st, q, qd, w, up, quat_x(roll) * quat_y(th[0]), wp.vec3(gain))
            for k in range(3):
                pd_hinge(m, st, q, qd, w, cm.leg_links[leg, k + 1], th[k + 1], gain)
            # gravity compensation of the swing leg's links, from the leg frame
            if gc > 0.0:
                for k in range(4):
                    compensate_link(m, sc, st, w, cm.leg_links[leg, k], lf, gc)
        else:
            # stance: knee/ankle/toe by IK toward the desired leg-frame height
            t_to_lo = frac(lo - phi) * T
            th_off = float(0.0)
            if t_to_lo < dta:
                th_off = theta_a * (1.0 - t_to_lo / wp.max(dta, MIN_RAMP_TIME))
            gz = ground_height(m, w, foot[0], foot[1])
            if uneven:
                gz = gz_rear
                if front != 0:
                    gz = gz_front
            hip_des = p_hip + wp.vec3(0.0, 0.0, (gz + h_des) - p_lf[2])
            # on rough ground (a height field), a stance foot that has missed the ground
            # (its swing ended over a hollow) reaches down for it, as a dog's paw does,
            # instead of holding its height. Not on a plane (flat, a slope), which has no
            # hollows: there a stance foot in the air was lifted by the body (a push, a
            # turn's roll, a trot's flight), and reaching pushes the body further (the
            # trot turning left at 45 deg/s fell in 3 of 4 starts with it, the optimized
            # trot going down an 8-degree slope in 4 of 4). On a step, a foot whose swing
            # began on the top and ended over the lower level has missed the ground the
            # same way (the walk's swing ended 11 cm above the lower level of a 4-cm step
            # down, then the stance hip swung the paw back onto the top)
            goal = foot
            if contact_active[w, cm.foot_cp[leg]] == 0 and (m.hf_index[w] >= 0 or stepped_down(m, sc, cm, st, w, leg)):
                g_foot = ground_height(m, w, foot[0], foot[1])
                if foot[2] - (g_foot + cm.foot_radius) > STANCE_REACH_GAP:
                    goal = wp.vec3(foot[0], foot[1], g_foot + cm.foot_radius - SWING_REACH_DEPTH)
            d = wp.transpose(R_lf) @ (goal - hip_des)
            roll, th = leg_ik(cm, leg, d, beta_m - th_off, beta_t)
            for k in range(3):
                pd_hinge(m, st, q, qd, w, cm.leg_links[leg, k + 1], th[k + 1], p[w, L.P_STANCE_GAIN])
            # virtual forces on the leg frame, shared by its stance legs
            n = n_stance_rear
            ym = y_rear
            yy = yy_rear
            troll = roll_rear
            if front != 0:
                n = n_stance_front
                ym = y_front
                yy = yy_front
                troll = roll_front
            # this leg's share of the frame's load is 1 / fn (load sharing, above)
            wsum = wsum_rear
            if front != 0:
                wsum = wsum_front
            fn = wsum / load_weight(p, w, leg, st.stance_t[w, leg], t_to_lo)
            h = p_lf[2] - gz
            lift = lift_rear
            if front != 0:
                lift = lift_front
            fh = (
                -cm.frame_mass[1 - front] * g[2] * lift
                + p[w, L.P_VF_KP_HEIGHT] * (h_des - h)
                - p[w, L.P_VF_KD_HEIGHT] * v_lf[2]
            )
            F = wp.vec3(0.0, 0.0, fh / fn)
            F = F + heading * ((p[w, L.P_VF_KV] * (vd - wp.dot(v_lf, heading)) + f_int) / fn)
            F = F + lateral * (p[w, L.P_VF_KV] * (vyd - wp.dot(v_lf, lateral)) / fn)
            # a turn needs the centripetal force m v omega toward its centre
            F = F + lateral * (cm.frame_mass[1 - front] * vd * turn / fn)
            # a slope: the legs carry gravity's pull along it (uphill: push forward)
            F = F + heading * (-cm.frame_mass[1 - front] * g[2] * wp.sin(grade) / fn)
            if front != 0:
                F = F + lateral * (yaw_couple / fn)
            else:
                F = F - lateral * (yaw_couple / fn)
            Dfwd = wp.dot(p_lf - foot, heading)
            F = F + heading * (
                frame_param(p, w, front, L.P_FD0_FRONT, L.P_FD0_REAR)
                + frame_param(p, w, front, L.P_FD1_FRONT, L.P_FD1_REAR) * Dfwd
            )
            # roll: a torque troll about the heading from the feet's vertical forces, each
            # in proportion to its sideways deviation from the frame's mean foot (least
            # squares, zero net force)
            if yy > ROLL_MIN_SPREAD:
                F = F + wp.vec3(0.0, 0.0, troll * (wp.dot(foot - p_lf, lateral) - ym) / yy)
            # the ground must push the foot with F: keep it inside the friction cone
            F = inside_friction_cone(F, ground_normal(m, w, foot[0], foot[1]), FRICTION_MARGIN * m.mu)
            # the foot pushes the ground with -F: tau = J^T (-F) over leg frame -> foot
            j = toe
            while j != lf:
                add_point_force(m, sc, st, w, j, foot, -F, 1.0)
                j = m.parent[j]

    # spine, neck, head and tail gravity compensation (spine links half from each frame)
    if gc > 0.0:
        for k in range(nsp - 1):  # spine1..spine4 (the chest is a leg frame)
            lk = cm.spine[k]
            com = sc.p[w, lk] + sc.R[w, lk] @ m.com[lk]
            f = -0.5 * gc * m.mass[lk] * g
            compensate_link(m, sc, st, w, lk, cm.pelvis, 0.5 * gc)
            # the other half from the chest: joints between lk and the chest, traversed
            # against the tree (sign -1)
            j = cm.chest
            while j != lk:
                add_point_force(m, sc, st, w, j, com, f, -1.0)
                j = m.parent[j]
        for k in range(nneck):
            compensate_link(m, sc, st, w, cm.neck[k], cm.chest, gc)
        for k in range(cm.tail.shape[0]):
            compensate_link(m, sc, st, w, cm.tail[k], cm.pelvis, gc)

    # -- 7. stance hips: the net torque of all joints on each leg frame is tau_LF --------
    for fr in range(2):
        front = 1 - fr
        n = n_stance_front
        tlf = tau_lf_front
        lf = cm.chest
        if fr == 1:
            n = n_stance_rear
            tlf = tau_lf_rear
            lf = cm.pelvis
        if n > 0:
            other = wp.vec3()
            for leg in range(4):
                if cm.leg_front[leg] == front and st.swing[w, leg] != 0:
                    other = other + joint_torque_world(m, sc, st, w, cm.leg_links[leg, 0])
            if fr == 0:
                other = other + joint_torque_world(m, sc, st, w, cm.neck[0])
                other = other - joint_torque_world(m, sc, st, w, cm.chest)  # chest is that joint's child
            else:
                other = other + joint_torque_world(m, sc, st, w, cm.spine[0])
                other = other + joint_torque_world(m, sc, st, w, cm.tail[0])
            wsum = wsum_front
            if fr == 1:
                wsum = wsum_rear
            for leg in range(4):
                if cm.leg_front[leg] == front and st.swing[w, leg] == 0:
                    t_to_lo = frac(leg_liftoff(p, st, w, leg) - phi) * T
                    share = (-tlf - other) / (wsum / load_weight(p, w, leg, st.stance_t[w, leg], t_to_lo))
                    up = cm.leg_links[leg, 0]
                    d0 = m.dstart[up]
                    foot = foot_position(m, sc, cm, w, leg)
                    # a point foot cannot resist a twist about the hip->foot axis: that
                    # part of the share would only spin the leg, so it is removed, and
                    # the twist is held by a PD of its own
                    u = wp.normalize(foot - sc.p[w, up])
                    tl = wp.transpose(sc.R[w, up]) @ (share - u * wp.dot(share, u))
                    ul = wp.transpose(sc.R[w, up]) @ u
                    s0 = m.qstart[up]
                    e = quat_rotvec(wp.normalize(quat_wxyz(q[w, s0], q[w, s0 + 1], q[w, s0 + 2], q[w, s0 + 3])))
                    om = wp.vec3(qd[w, d0], qd[w, d0 + 1], qd[w, d0 + 2])
                    g_st = p[w, L.P_STANCE_GAIN]
                    tl = tl - ul * (g_st * (m.dof_kp[d0] * wp.dot(e, ul) + m.dof_kd[d0] * wp.dot(om, ul)))
                    for k in range(3):
                        st.tau[w, d0 + k] = st.tau[w, d0 + k] + tl[k]

    # -- phase, heading, path ------------------------------------------------------------
    st.phase[w] = frac(phi + dt / T)
    st.yaw_d[w] = yaw + turn * dt
    st.path[w] = st.path[w] + heading * (v_fwd * dt)
