"""Warp kernels of the articulated dynamics: kinematics, ground contact, joint forces,
the articulated-body algorithm (Featherstone's ABA, O(n)) and integration.

One thread is one world. A world's whole step runs inside one thread, and the step kernel
loops over many steps per launch, so Python launches once per call of Simulator.step().
All arrays are indexed [world, ...] (structure of arrays), so the same kernels run on
"cpu" and "cuda".

The physics step is written once, as two stages that every stepping kernel calls in turn:
  step_begin(): kinematics at (q, qd) and ground contact (forces, contact state);
  step_end():   pushes, joint forces (applied + PD + passive), ABA, integration.
Between the two, a caller may read the kinematics and contact state and write its own
generalized forces (the gait controller of warpquad.rollout does), as mujoco_warp's
step1/step2 split lets a controller in.

State follows MuJoCo's qpos/qvel conventions: the free root joint is (position [m],
quaternion w-x-y-z) with qvel (linear velocity of the pelvis origin in the world frame
[m/s], angular velocity in the pelvis frame [rad/s]); a ball joint is a quaternion w-x-y-z
of the child relative to the parent with the child-frame angular velocity; a hinge is an
angle [rad] about its axis.

Internally velocities and accelerations are spatial vectors in each link's own frame.
"""

import warp as wp

from ..constants import Integrator, JointType, PushFrame
from .spatial import (
    cross_force,
    force_to_parent,
    inertia_times,
    inertia_to_parent_full,
    motion_to_child,
    quat_integrate_body,
    quat_rotvec,
    quat_wxyz,
)

# Forward simulation only: no adjoint code. Halves compile time and code size (and keeps the
# CUDA build of the big fused step kernel tractable for NVRTC).
wp.set_module_options({"enable_backward": False})


# A world whose new velocities exceed this [m/s or rad/s], or turn non-finite, is flagged
# as diverged and frozen at its last good state.
DIVERGENCE_SPEED = wp.constant(1.0e3)


@wp.struct
class Model:
    """The dog on the device (shared by all worlds)."""

    nlinks: int
    parent: wp.array(dtype=int)
    jtype: wp.array(dtype=int)
    qstart: wp.array(dtype=int)
    dstart: wp.array(dtype=int)
    jpos: wp.array(dtype=wp.vec3)  # joint origin in the parent frame [m]
    axis: wp.array(dtype=wp.vec3)  # hinge axis, link frame
    lim_lo: wp.array(dtype=float)  # hinge lower limit [rad]
    lim_hi: wp.array(dtype=float)  # hinge upper limit, or ball cone angle [rad]
    mass: wp.array(dtype=float)  # [kg]
    com: wp.array(dtype=wp.vec3)  # COM, link frame [m]
    I0_A: wp.array(dtype=wp.mat33)  # rigid spatial inertia at the link origin: A block
    dof_damping: wp.array(dtype=float)
    dof_armature: wp.array(dtype=float)
    dof_torque_limit: wp.array(dtype=float)
    dof_kp: wp.array(dtype=float)
    dof_kd: wp.array(dtype=float)
    gravity: wp.vec3  # [m/s^2]
    limit_k: float  # joint-limit penalty stiffness [N m/rad]
    limit_c: float  # joint-limit penalty damping [N m s/rad]
    # contact points: a sphere is one point; a capsule, its two end spheres
    ncontact: int
    cp_link: wp.array(dtype=int)
    cp_pos: wp.array(dtype=wp.vec3)  # sphere centre in the link frame [m]
    cp_radius: wp.array(dtype=float)  # [m]
    mu: float
    kn: float  # normal stiffness [N/m]
    cn: float  # normal damping [N s/m]
    kt: float  # tangential (anchor) stiffness [N/m]
    ct: float  # tangential damping [N s/m]
    # terrain, per world (warpquad.terrain): a step (ground at z = 0 before step_x, at
    # z = step_h from there on; step_h = 0: no step) [m], a slope z = slope x (tan of its
    # angle), and a height field (hf_index: which of the hf grids, -1: none) added to it
    step_x: wp.array(dtype=float)
    step_h: wp.array(dtype=float)
    slope: wp.array(dtype=float)
    slope_x0: wp.array(dtype=float)  # the slope starts at x = slope_x0 (flat before it) [m]
    hf_index: wp.array(dtype=int)
    hf: wp.array3d(dtype=float)  # [F, nx, ny] heights [m] on a grid of hf_cell from (hf_x0, hf_y0)
    hf_x0: float
    hf_y0: float
    hf_cell: float
    # feature switches (ints so that one compiled kernel serves every combination)
    use_contact: int
    use_limits: int
    use_damping: int


@wp.struct
class Scratch:
    """Per-world, per-link work arrays of one step (no dynamic allocation in kernels)."""

    R: wp.array2d(dtype=wp.mat33)  # link-to-world rotation
    p: wp.array2d(dtype=wp.vec3)  # link origin, world [m]
    E: wp.array2d(dtype=wp.mat33)  # child-from-parent rotation
    vw: wp.array2d(dtype=wp.vec3)  # spatial velocity, link frame: angular
    vv: wp.array2d(dtype=wp.vec3)  # ... linear (velocity of the link origin)
    cw: wp.array2d(dtype=wp.vec3)  # velocity-product acceleration term
    cv: wp.array2d(dtype=wp.vec3)
    IA: wp.array2d(dtype=wp.mat33)  # articulated inertia blocks
    IB: wp.array2d(dtype=wp.mat33)
    IC: wp.array2d(dtype=wp.mat33)
    pw: wp.array2d(dtype=wp.vec3)  # articulated bias force
    pv: wp.array2d(dtype=wp.vec3)
    fw: wp.array2d(dtype=wp.vec3)  # external force on the link, link frame: moment at origin
    fv: wp.array2d(dtype=wp.vec3)  # ... force
    Dinv: wp.array2d(dtype=wp.mat33)  # ball: (S^T I S + armature)^-1; hinge: [0,0] = 1/D
    G: wp.array2d(dtype=wp.mat33)  # ball: Dinv B
    u: wp.array2d(dtype=wp.vec3)  # joint force minus bias (hinge: x)
    Uw: wp.array2d(dtype=wp.vec3)  # hinge: U = I S
    Uv: wp.array2d(dtype=wp.vec3)
    aw: wp.array2d(dtype=wp.vec3)  # spatial acceleration, link frame
    av: wp.array2d(dtype=wp.vec3)
    tau: wp.array2d(dtype=float)  # total generalized force of the step (nv)
    qacc: wp.array2d(dtype=float)  # generalized acceleration (nv)
    qs: wp.array2d(dtype=float)  # RK4 stage state (nq), (nv)
    qds: wp.array2d(dtype=float)
    asum: wp.array2d(dtype=float)  # RK4 weighted sums of stage accelerations, velocities
    vsum: wp.array2d(dtype=float)
    solves: wp.array(dtype=int)  # re-solves of the contact laws so far (a work counter)
    events: wp.array2d(dtype=int)  # [W, 4] law changes so far: pull dropped, stick->slip, slip->stick, slip re-sized


@wp.struct
class Contact:
    """Per-world, per-contact-point state. Friction anchors persist across steps; the rest
    is this step's linearized contact law (see contact_begin)."""

    stretch: wp.array2d(dtype=wp.vec3)  # tangential spring elongation: the body point's slide since touch-down [m]
    active: wp.array2d(dtype=int)  # 1 while the point touches the ground (depth > 0)
    force: wp.array2d(dtype=wp.vec3)  # the step's contact force on the body, world [N]
    depth: wp.array2d(dtype=float)  # penetration depth at the step's start [m]; < 0: a gap that this
    # step's motion closes (a speculative contact); 0 when apart
    mode: wp.array2d(dtype=int)  # CONTACT_NONE, CONTACT_STICK or CONTACT_SLIP this step
    point: wp.array2d(dtype=wp.vec3)  # contact point at the step's start, world [m]
    normal: wp.array2d(dtype=wp.vec3)  # unit ground normal there
    vel: wp.array2d(dtype=wp.vec3)  # velocity of the body's contact point, world [m/s]
    fe: wp.array2d(dtype=wp.vec3)  # the force's explicit part f0, world [N]
    fdir: wp.array2d(dtype=wp.vec3)  # slip: unit direction of the friction force (world)
    fslip: wp.array2d(dtype=float)  # slip: its magnitude mu f_n [N]
    mp: wp.array2d(dtype=wp.mat33)  # the implicit part: f = f0 - mp a_point, mp world [kg]


@wp.struct
class Pushes:
    """External forces on links over time windows, per world (K slots)."""

    link: wp.array2d(dtype=int)  # -1: slot empty
    force: wp.array2d(dtype=wp.vec3)  # [N], applied at the link's COM, in the frame below
    frame: wp.array2d(dtype=int)  # PushFrame
    t0: wp.array2d(dtype=float)  # start [s]
    t1: wp.array2d(dtype=float)  # end [s]


# ---------------------------------------------------------------------------------------
# Pieces of one step


@wp.func
def field_height(m: Model, f: int, x: float, y: float):
    """(height [m], dh/dx, dh/dy) of height field f at (x, y): bilinear in its cell,
    clamped to the grid's edge."""
    nx = m.hf.shape[1]
    ny = m.hf.shape[2]
    u = wp.clamp((x - m.hf_x0) / m.hf_cell, 0.0, float(nx - 1) - 1.0e-3)
    v = wp.clamp((y - m.hf_y0) / m.hf_cell, 0.0, float(ny - 1) - 1.0e-3)
    i = int(wp.floor(u))
    j = int(wp.floor(v))
    a = u - float(i)
    b = v - float(j)
    h00 = m.hf[f, i, j]
    h10 = m.hf[f, i + 1, j]
    h01 = m.hf[f, i, j + 1]
    h11 = m.hf[f, i + 1, j + 1]
    h = h00 * (1.0 - a) * (1.0 - b) + h10 * a * (1.0 - b) + h01 * (1.0 - a) * b + h11 * a * b
    gx = ((h10 - h00) * (1.0 - b) + (h11 - h01) * b) / m.hf_cell
    gy = ((h01 - h00) * (1.0 - a) + (h11 - h10) * a) / m.hf_cell
    return h, gx, gy


@wp.func
def slope_run(m: Model, w: int, x: float):
    """How far [m] along x world w's slope has run at x (0 before it starts); its height
    there is m.slope[w] times this."""
    return wp.max(x - m.slope_x0[w], 0.0)


@wp.func
def smooth_ground(m: Model, w: int, x: float, y: float):
    """(height [m], dh/dx, dh/dy) of world w's slope and height field at (x, y)."""
    h = m.slope[w] * slope_run(m, w, x)
    gx = float(0.0)
    gy = float(0.0)
    if x > m.slope_x0[w]:
        gx = m.slope[w]
    f = m.hf_index[w]
    if f >= 0:
        hf, fx, fy = field_height(m, f, x, y)
        h = h + hf
        gx = gx + fx
        gy = gy + fy
    return h, gx, gy


@wp.func
def ground_height(m: Model, w: int, x: float, y: float):
    """Terrain height under (x, y) in world w [m] (warpquad.terrain.Terrain.height)."""
    h = m.step_h[w]
    z = float(0.0)
    if h != 0.0 and x >= m.step_x[w]:
        z = h
    if m.slope[w] != 0.0 or m.hf_index[w] >= 0:
        hs, _gx, _gy = smooth_ground(m, w, x, y)
        z = z + hs
    return z


@wp.func
def terrain_uneven(m: Model, w: int):
    """True where world w's ground has a slope or a height field (False on flat ground and
    a step, whose levels are flat)."""
    return m.slope[w] != 0.0 or m.hf_index[w] >= 0


@wp.func
def ground_normal(m: Model, w: int, x: float, y: float):
    """Unit normal of world w's terrain at (x, y) (+z on flat ground and on a step's levels)."""
    if not terrain_uneven(m, w):
        return wp.vec3(0.0, 0.0, 1.0)
    _hs, gx, gy = smooth_ground(m, w, x, y)
    return wp.normalize(wp.vec3(-gx, -gy, 1.0))


@wp.func
def ground_contact(m: Model, w: int, c: wp.vec3, rad: float):
    """(penetration depth [m], unit contact normal) of a sphere (centre c, radius rad)
    against world w's terrain; depth <= 0: apart.

    Flat ground: depth = rad - c.z, normal +z. With a step, the terrain's profile in
    (u, z), u = distance past the edge towards the high side, is the lower plane (u < 0),
    the riser (u = 0) and the top (u >= 0); the sphere meets whichever is nearest: the
    riser pushes it back horizontally and the edge pushes it away from the corner.
    """
    h = m.step_h[w]
    if h == 0.0:
        if m.slope[w] == 0.0 and m.hf_index[w] < 0:
            return rad - c[2], wp.vec3(0.0, 0.0, 1.0)
        # a slope or a height field: the tangent plane under the centre
        hs, gx, gy = smooth_ground(m, w, c[0], c[1])
        n = wp.normalize(wp.vec3(-gx, -gy, 1.0))
        return rad - (c[2] - hs) * n[2], n
    s = float(1.0)
    if h < 0.0:
        s = -1.0
    low = wp.min(0.0, h)
    high = wp.max(0.0, h)
    u = s * (c[0] - m.step_x[w])
    z = c[2]
    d = float(0.0)  # signed distance to the solid
    nu = float(0.0)
    nz = float(1.0)
    if u >= 0.0:
        if z >= high:
            d = z - high
        elif z > low and u < high - z:  # inside the block, nearer its riser than its top
            d = -u
            nu = -1.0
            nz = 0.0
        else:
            d = z - high
    else:
        if z <= low:
            d = z - low
        elif z < high:  # in the concave corner: the lower plane and the riser at once
            a = rad - (z - low)  # penetration into the lower plane
            b = rad + u  # ... into the riser
            if a > 0.0 and b > 0.0:
                # both: the smallest move out of both is (-b, a), so the penalty force
                # along it is the sum of the two faces' forces
                depth = wp.sqrt(a * a + b * b)
                return depth, wp.vec3(-s * b / depth, 0.0, a / depth)
            if b > a:
                d = -u
                nu = -1.0
                nz = 0.0
            else:
                d = z - low
        else:  # above the top's level, before the edge: the corner or the lower plane
            dz = z - high
            dc = wp.sqrt(u * u + dz * dz)
            if dc < z - low:
                d = dc
                nu = u / wp.max(dc, 1.0e-9)
                nz = dz / wp.max(dc, 1.0e-9)
            else:
                d = z - low
    return rad - d, wp.vec3(s * nu, 0.0, nz)


@wp.func
def joint_rotation(m: Model, q: wp.array2d(dtype=float), w: int, i: int):
    """Rotation of link i relative to its parent (parent-from-child) from qpos."""
    s = m.qstart[i]
    if m.jtype[i] == JointType.BALL:
        return wp.quat_to_matrix(wp.normalize(quat_wxyz(q[w, s], q[w, s + 1], q[w, s + 2], q[w, s + 3])))
    return wp.quat_to_matrix(wp.quat_from_axis_angle(m.axis[i], q[w, s]))


@wp.func
def kinematics(m: Model, sc: Scratch, q: wp.array2d(dtype=float), qd: wp.array2d(dtype=float), w: int):
    """Link poses, spatial velocities, velocity-product terms; rigid inertias into IA."""
    for i in range(m.nlinks):
        d = m.dstart[i]
        if i == 0:
            s = m.qstart[0]
            R = wp.quat_to_matrix(wp.normalize(quat_wxyz(q[w, s + 3], q[w, s + 4], q[w, s + 5], q[w, s + 6])))
            sc.R[w, 0] = R
            sc.p[w, 0] = wp.vec3(q[w, s], q[w, s + 1], q[w, s + 2])
            sc.E[w, 0] = wp.transpose(R)
            sc.vw[w, 0] = wp.vec3(qd[w, d + 3], qd[w, d + 4], qd[w, d + 5])
            sc.vv[w, 0] = wp.transpose(R) @ wp.vec3(qd[w, d], qd[w, d + 1], qd[w, d + 2])
            sc.cw[w, 0] = wp.vec3()
            sc.cv[w, 0] = wp.vec3()
        else:
            par = m.parent[i]
            Rj = joint_rotation(m, q, w, i)
            E = wp.transpose(Rj)
            r = m.jpos[i]
            Rp = sc.R[w, par]
            sc.R[w, i] = Rp @ Rj
            sc.p[w, i] = sc.p[w, par] + Rp @ r
            sc.E[w, i] = E
            wj = wp.vec3()
            if m.jtype[i] == JointType.BALL:
                wj = wp.vec3(qd[w, d], qd[w, d + 1], qd[w, d + 2])
            else:
                wj = m.axis[i] * qd[w, d]
            xw, xv = motion_to_child(E, r, sc.vw[w, par], sc.vv[w, par])
            vw = xw + wj
            sc.vw[w, i] = vw
            sc.vv[w, i] = xv
            sc.cw[w, i] = wp.cross(vw, wj)
            sc.cv[w, i] = wp.cross(xv, wj)
        sc.fw[w, i] = wp.vec3()
        sc.fv[w, i] = wp.vec3()


@wp.func
def add_world_force(m: Model, sc: Scratch, w: int, i: int, point: wp.vec3, force: wp.vec3):
    """Add a world-frame force [N] acting at a world point [m] to link i's external force."""
    Rt = wp.transpose(sc.R[w, i])
    sc.fw[w, i] = sc.fw[w, i] + Rt @ wp.cross(point - sc.p[w, i], force)
    sc.fv[w, i] = sc.fv[w, i] + Rt @ force


CONTACT_NONE = wp.constant(0)  # no force this step (apart, or separating)
CONTACT_STICK = wp.constant(1)  # held by the anchored spring-damper, inside the friction cone
CONTACT_SLIP = wp.constant(2)  # sliding: Coulomb friction mu f_n against the slip velocity

# Slides slower than this [m/s] have no direction of their own: friction takes the
# direction of the force that could not hold the point.
SLIP_SPEED_FLOOR = wp.constant(1.0e-3)
# A solved force outside the friction cone by more than this fraction, or a slip force off
# mu f_n by more than it, triggers a re-solve (smaller errors stand for the step).
CONE_TOLERANCE = wp.constant(0.05)
# A slide's friction may fall short of mu f_n by this fraction for the step without a
# re-solve (it is sized from the last step's push, and a paw's push rises fast at a
# strike); it never exceeds mu f_n by more than CONE_TOLERANCE.
SLIP_UNDERSHOOT = wp.constant(0.25)
# Friction errors below this [N] never trigger a re-solve (they are far below what any
# motion here can notice: 1 N for 1 ms moves a 0.3 kg toe by 2 um).
FORCE_FLOOR = wp.constant(1.0)
# A solved normal pull up to this [N] stands for the step (the paw lifting off is held
# back for one millisecond); a larger one drops the contact and re-solves.
PULL_TOLERANCE = wp.constant(25.0)
# A point still apart becomes a speculative contact only if, at its present speed, it
# would be more than this deep [m] at the step's end: fast strikes, not a swing paw
# skimming the ground (which usually turns away by itself).
SPECULATIVE_DEPTH = wp.constant(5.0e-4)
# A point more than this [m] above the ground cannot reach it within one step (that would
# take over 20 m/s), so it is skipped before its velocity is computed.
FAR_GAP = wp.constant(0.02)
# At most this many solves of a step's dynamics (the first, and re-solves while a contact's
# law changes: a pulling contact dropped, a stick turned to slip, a slip re-sized).
CONTACT_SOLVES = wp.constant(4)


@wp.func
def point_mass_inertia(Mp: wp.mat33, r: wp.vec3):
    """Spatial inertia blocks (A, B, C) at a link origin of a point of mass tensor Mp [kg]
    (link frame) at r [m]: the velocity there is v - r^ w, so A = r^T Mp r^, B = r^ Mp,
    C = Mp in the code's [[A, B], [B^T, C]] convention."""
    rx = wp.skew(r)
    return wp.transpose(rx) @ Mp @ rx, rx @ Mp, Mp


@wp.func
def normal_damping(m: Model, depth: float, vn: float):
    """The normal damper acts while the point presses into the ground (touching, v_n <=
    0); a speculative contact (still apart) and a separating one have only the spring,
    taken at the step's end depth, which pushes while the point is in the ground and
    never pulls it back into it (a damper would hold a lifting paw down)."""
    if depth > 0.0:
        return m.cn
    return 0.0


@wp.func
def contact_law(m: Model, ct: Contact, w: int, k: int, mode: int, fn_ref: float, fdir: wp.vec3, dt: float, rw: wp.vec3):
    """This step's linearized force law of contact k in `mode`: f = fe - mp a, with a the
    acceleration of the body's contact point over the step (semi-implicit Euler).

    Normal: the spring-damper f_n = kn d - cn v_n taken at the step's end: with
    v_n' = v_n + dt a_n and d' = d - dt v_n', f_n = kn d - (cn + kn dt) v_n - (cn dt + kn dt^2) a_n.
    Stick: the tangential spring-damper the same way, its spring stretched by the body
    point's slide since touch-down (ct.stretch, the tangential integral of its velocity:
    rolling stretches nothing, a paw spinning or skidding in place does).
    Slip: Coulomb friction of magnitude mu fn_ref along the unit direction fdir, against
    the slide at the step's start (contact_check re-sizes it to the solved normal force
    and turns it to stick where the slide would stop within the step).
    The stiffness and damping act through the body's own (articulated) inertia, so they
    can be as stiff as a real paw on the ground at 1 kHz.
    rw: the link's angular velocity (world); the ABA's spatial acceleration of a moving
    point lacks w x v, which is added here so that a is the point's true acceleration."""
    n = ct.normal[w, k]
    v = ct.vel[w, k]
    vn = wp.dot(v, n)
    vt = v - n * vn
    Pn = wp.outer(n, n)
    Pt = wp.identity(3, dtype=float) - Pn
    d = ct.depth[w, k]
    cn = normal_damping(m, d, vn)
    mp = Pn * (cn * dt + m.kn * dt * dt)
    fe = n * (m.kn * d - (cn + m.kn * dt) * vn)
    if mode == CONTACT_STICK:
        dp = ct.stretch[w, k]
        dp = dp - n * wp.dot(dp, n)
        fe = fe - m.kt * dp - (m.ct + m.kt * dt) * vt
        mp = mp + Pt * (m.ct * dt + m.kt * dt * dt)
    else:
        fs = m.mu * wp.max(fn_ref, 0.0)
        fe = fe + fs * fdir
        ct.fdir[w, k] = fdir
        ct.fslip[w, k] = fs
    # the spatial-acceleration bias of a moving point (see above)
    fe = fe - mp @ wp.cross(rw, v)
    ct.fe[w, k] = fe
    ct.mp[w, k] = mp


@wp.func
def slip_direction(vt: wp.vec3, f_stick: wp.vec3):
    """Unit direction of sliding friction: against the slide v_t, or, for a point about to
    slide from rest, along the tangential force that could not hold it."""
    vtn = wp.length(vt)
    if vtn > SLIP_SPEED_FLOOR:
        return -vt / vtn
    fl = wp.length(f_stick)
    if fl > 0.0:
        return f_stick / fl
    return wp.vec3()


@wp.func
def contact_begin(m: Model, sc: Scratch, ct: Contact, w: int, dt: float):
    """Detect each contact sphere's ground contact at the step's start and set its force
    law for the step (contact_law): the explicit part goes into the links' external
    forces now; the implicit part (a point mass tensor) enters the articulated inertias in
    the ABA (articulated_dynamics), which so solves all contacts with their exact coupling
    through the body in O(n). contact_check() then checks the solved forces.

    Mode: a touching point whose normal law would pull (separating fast) takes no force;
    otherwise it sticks, unless it slid last step (then it slides on); contact_check
    turns a stick outside the cone to slip. A point still apart but closing its gap within the step
    (depth - dt v_n > 0) is a speculative contact: its spring acts at the step's end depth,
    so a paw striking at several m/s stops at the surface instead of one step inside it."""
    for k in range(m.ncontact):
        i = m.cp_link[k]
        R = sc.R[w, i]
        centre = sc.p[w, i] + R @ m.cp_pos[k]
        rad = m.cp_radius[k]
        depth, nrm = ground_contact(m, w, centre, rad)
        was_loaded = ct.mode[w, k] != CONTACT_NONE
        was_slipping = ct.mode[w, k] == CONTACT_SLIP
        if depth < -FAR_GAP:
            # far above the ground (most of the body, most of the time): nothing to do
            ct.active[w, k] = 0
            ct.mode[w, k] = CONTACT_NONE
            ct.force[w, k] = wp.vec3()
            ct.depth[w, k] = 0.0
            continue
        point = centre - nrm * rad
        rl = wp.transpose(R) @ (point - sc.p[w, i])
        vel = R @ (sc.vv[w, i] + wp.cross(sc.vw[w, i], rl))
        vn = wp.dot(vel, nrm)
        ct.active[w, k] = int(depth > 0.0)
        if depth <= 0.0 and depth - dt * vn <= SPECULATIVE_DEPTH:
            ct.mode[w, k] = CONTACT_NONE
            ct.force[w, k] = wp.vec3()
            ct.depth[w, k] = 0.0
            continue
        if not was_loaded:
            ct.stretch[w, k] = wp.vec3()  # a new contact sticks where it began
        ct.depth[w, k] = depth
        ct.point[w, k] = point
        ct.normal[w, k] = nrm
        ct.vel[w, k] = vel
        fn0 = m.kn * depth - (normal_damping(m, depth, vn) + m.kn * dt) * vn
        mode = CONTACT_NONE
        vt = vel - nrm * vn
        ft0 = wp.vec3()
        # a point that took no force last step (new, or dropped for pulling) and moves away
        # from the ground stays free: a lifting paw is not re-caught every step
        if fn0 > 0.0 and (was_loaded or vn <= 0.0):
            # a new contact, or one that stuck, starts as stick (its law is implicit and
            # cannot overshoot; contact_check turns it to slip if the cone cannot hold
            # it); one that slid goes on sliding, sized by last step's solved normal force
            mode = CONTACT_STICK
            fn_ref = wp.dot(ct.force[w, k], nrm)
            if was_slipping and fn_ref > 0.0:
                mode = CONTACT_SLIP
                dp = ct.stretch[w, k]
                dp = dp - nrm * wp.dot(dp, nrm)
                ft0 = -m.kt * dp - (m.ct + m.kt * dt) * vt
        ct.mode[w, k] = mode
        if mode != CONTACT_NONE:
            contact_law(m, ct, w, k, mode, fn_ref, slip_direction(vt, ft0), dt, R @ sc.vw[w, i])
            add_world_force(m, sc, w, i, point, ct.fe[w, k])
        else:
            ct.force[w, k] = wp.vec3()


@wp.func
def contact_hold(m: Model, sc: Scratch, ct: Contact, w: int):
    """The step's solved contact forces, held: applied at the contact points of the
    current kinematics (the inner stages of RK4)."""
    for k in range(m.ncontact):
        if ct.mode[w, k] != CONTACT_NONE:
            i = m.cp_link[k]
            centre = sc.p[w, i] + sc.R[w, i] @ m.cp_pos[k]
            add_world_force(m, sc, w, i, centre - ct.normal[w, k] * m.cp_radius[k], ct.force[w, k])


@wp.func
def point_acceleration(sc: Scratch, w: int, i: int, point: wp.vec3):
    """Spatial acceleration of the body-fixed point of link i at a world point [m/s^2, world]."""
    R = sc.R[w, i]
    rl = wp.transpose(R) @ (point - sc.p[w, i])
    return R @ (sc.av[w, i] + wp.cross(sc.aw[w, i], rl))


@wp.func
def contact_solved_force(m: Model, sc: Scratch, ct: Contact, w: int, k: int):
    """Contact k's force [N, world] for the accelerations the ABA just solved."""
    a = point_acceleration(sc, w, m.cp_link[k], ct.point[w, k])
    return ct.fe[w, k] - ct.mp[w, k] @ a


@wp.func
def contact_drop(sc: Scratch, ct: Contact, w: int, k: int):
    """Contact k takes no force after all (it pulled): no law, no force."""
    ct.mode[w, k] = CONTACT_NONE
    ct.fe[w, k] = wp.vec3()
    ct.mp[w, k] = wp.mat33()
    ct.force[w, k] = wp.vec3()
    sc.events[w, 0] = sc.events[w, 0] + 1


@wp.func
def contact_check(m: Model, sc: Scratch, ct: Contact, w: int, dt: float):
    """After a solve: does every contact's force obey its mode (a discrete complementarity
    check)? Returns 1 when any law changed (the caller solves again), else 0.

    Stick: a force outside the friction cone (a pulling one included) turns to slip at
    mu times the solved push, along the force that could not be held; a plain pull (the
    paw lifting off, friction inside the cone) drops the contact.
    Slip: friction is re-sized to mu times the solved push (none when it pulls; a slip
    that still pulls without friction is dropped); a slide that would reverse within the
    step sticks instead: friction stops a slide, it never drives one."""
    again = int(0)
    for k in range(m.ncontact):
        mode = ct.mode[w, k]
        if mode == CONTACT_NONE:
            continue
        i = m.cp_link[k]
        rw = sc.R[w, i] @ sc.vw[w, i]
        a = point_acceleration(sc, w, i, ct.point[w, k])
        f = ct.fe[w, k] - ct.mp[w, k] @ a
        n = ct.normal[w, k]
        fn = wp.dot(f, n)
        ft = f - n * fn
        ftn = wp.length(ft)
        push = wp.max(fn, 0.0)
        speculative = ct.depth[w, k] <= 0.0
        if mode == CONTACT_STICK:
            if (fn < -PULL_TOLERANCE and ftn <= -m.mu * fn) or (fn <= 0.0 and speculative):
                contact_drop(sc, ct, w, k)
                again = 1
            elif ftn > m.mu * push * (1.0 + CONE_TOLERANCE) + FORCE_FLOOR:
                ct.mode[w, k] = CONTACT_SLIP
                contact_law(m, ct, w, k, CONTACT_SLIP, push, ft / ftn, dt, rw)
                again = 1
                sc.events[w, 1] = sc.events[w, 1] + 1
        elif fn <= 0.0:
            if ct.fslip[w, k] > 0.0:
                contact_law(m, ct, w, k, CONTACT_SLIP, 0.0, ct.fdir[w, k], dt, rw)
                again = 1
                sc.events[w, 3] = sc.events[w, 3] + 1
            elif fn < -PULL_TOLERANCE or speculative:
                contact_drop(sc, ct, w, k)
                again = 1
        else:
            v = ct.vel[w, k]
            v1 = v + dt * (a + wp.cross(rw, v))  # the point's velocity at the step's end
            vt1 = v1 - n * wp.dot(v1, n)
            if wp.dot(vt1, ct.fdir[w, k]) > SLIP_SPEED_FLOOR:
                # the slide would reverse: it stops within the step, so the point sticks,
                # its spring starting from the friction force it had
                ct.mode[w, k] = CONTACT_STICK
                ct.stretch[w, k] = -(ct.fslip[w, k] * ct.fdir[w, k]) / m.kt
                contact_law(m, ct, w, k, CONTACT_STICK, fn, ct.fdir[w, k], dt, rw)
                again = 1
                sc.events[w, 2] = sc.events[w, 2] + 1
            elif (
                ct.fslip[w, k] > m.mu * fn * (1.0 + CONE_TOLERANCE) + FORCE_FLOOR
                or ct.fslip[w, k] < m.mu * fn * (1.0 - SLIP_UNDERSHOOT) - FORCE_FLOOR
            ):
                contact_law(m, ct, w, k, CONTACT_SLIP, fn, ct.fdir[w, k], dt, rw)
                again = 1
                sc.events[w, 3] = sc.events[w, 3] + 1
    return again


@wp.func
def contact_finish(m: Model, sc: Scratch, ct: Contact, w: int, dt: float):
    """Record the solved forces and advance the tangential springs: a sticking contact's
    spring stretches by the body point's slide over the step (its velocity at the step's
    end x dt); a sliding contact's is reset to give the friction force on its own, so that
    sticking again starts from it."""
    for k in range(m.ncontact):
        mode = ct.mode[w, k]
        if mode == CONTACT_NONE:
            continue
        i = m.cp_link[k]
        a = point_acceleration(sc, w, i, ct.point[w, k])
        f = ct.fe[w, k] - ct.mp[w, k] @ a
        ct.force[w, k] = f
        n = ct.normal[w, k]
        if mode == CONTACT_SLIP:
            ft = f - n * wp.dot(f, n)
            ct.stretch[w, k] = -ft / m.kt
        else:
            v = ct.vel[w, k]
            v1 = v + dt * (a + wp.cross(sc.R[w, i] @ sc.vw[w, i], v))  # the true acceleration (contact_law)
            s1 = ct.stretch[w, k] + dt * v1
            ct.stretch[w, k] = s1 - n * wp.dot(s1, n)


@wp.func
def contact_inertias(m: Model, sc: Scratch, ct: Contact, w: int):
    """Add each contact's implicit point mass (contact_law) to its link's inertia."""
    for k in range(m.ncontact):
        if ct.mode[w, k] != CONTACT_NONE:
            i = m.cp_link[k]
            Rt = wp.transpose(sc.R[w, i])
            A, B, C = point_mass_inertia(Rt @ ct.mp[w, k] @ sc.R[w, i], Rt @ (ct.point[w, k] - sc.p[w, i]))
            sc.IA[w, i] = sc.IA[w, i] + A
            sc.IB[w, i] = sc.IB[w, i] + B
            sc.IC[w, i] = sc.IC[w, i] + C


@wp.func
def push_forces(m: Model, sc: Scratch, pu: Pushes, w: int, t: float):
    """External pushes whose time window holds t [s], at each link's COM."""
    for k in range(pu.link.shape[1]):
        i = pu.link[w, k]
        if i >= 0 and t >= pu.t0[w, k] and t < pu.t1[w, k]:
            f = pu.force[w, k]
            if pu.frame[w, k] == PushFrame.HEADING:
                ax = sc.R[w, i] @ wp.vec3(1.0, 0.0, 0.0)
                h = wp.vec3(ax[0], ax[1], 0.0)
                n = wp.length(h)
                if n > 1.0e-6:
                    h = h / n
                else:  # the link points straight up or down: fall back to world x
                    h = wp.vec3(1.0, 0.0, 0.0)
                f = h * f[0] + wp.vec3(-h[1], h[0], 0.0) * f[1] + wp.vec3(0.0, 0.0, f[2])
            add_world_force(m, sc, w, i, sc.p[w, i] + sc.R[w, i] @ m.com[i], f)


@wp.func
def clamp_abs(x: float, lim: float):
    return wp.clamp(x, -lim, lim)


@wp.func
def joint_forces(
    m: Model,
    sc: Scratch,
    q: wp.array2d(dtype=float),
    qd: wp.array2d(dtype=float),
    tau_in: wp.array2d(dtype=float),
    pd_on: int,
    pd_target: wp.array2d(dtype=float),
    w: int,
):
    """Generalized forces of the step: applied + PD (clamped to torque limits), damping, limits."""
    for i in range(m.nlinks):
        d = m.dstart[i]
        s = m.qstart[i]
        jt = m.jtype[i]
        if jt == JointType.FREE:
            for k in range(6):
                sc.tau[w, d + k] = tau_in[w, d + k]
        elif jt == JointType.BALL:
            qj = wp.normalize(quat_wxyz(q[w, s], q[w, s + 1], q[w, s + 2], q[w, s + 3]))
            om = wp.vec3(qd[w, d], qd[w, d + 1], qd[w, d + 2])
            act = wp.vec3(tau_in[w, d], tau_in[w, d + 1], tau_in[w, d + 2])
            if pd_on != 0:
                qt = wp.normalize(
                    quat_wxyz(pd_target[w, s], pd_target[w, s + 1], pd_target[w, s + 2], pd_target[w, s + 3])
                )
                e = quat_rotvec(wp.quat_inverse(qt) * qj)
                for k in range(3):
                    act[k] = act[k] - m.dof_kp[d + k] * e[k] - m.dof_kd[d + k] * om[k]
            pas = wp.vec3()
            if m.use_damping != 0:
                for k in range(3):
                    pas[k] = -m.dof_damping[d + k] * om[k]
            if m.use_limits != 0:
                rv = quat_rotvec(qj)
                ang = wp.length(rv)
                if ang > m.lim_hi[i]:
                    ax = rv / ang
                    wa = wp.dot(om, ax)
                    tl = -m.limit_k * (ang - m.lim_hi[i])
                    if wa > 0.0:
                        tl = tl - m.limit_c * wa
                    pas = pas + ax * tl
            for k in range(3):
                sc.tau[w, d + k] = clamp_abs(act[k], m.dof_torque_limit[d + k]) + pas[k]
        else:
            th = q[w, s]
            thd = qd[w, d]
            act1 = tau_in[w, d]
            if pd_on != 0:
                act1 = act1 + m.dof_kp[d] * (pd_target[w, s] - th) - m.dof_kd[d] * thd
            pas1 = float(0.0)
            if m.use_damping != 0:
                pas1 = -m.dof_damping[d] * thd
            if m.use_limits != 0:
                if th > m.lim_hi[i]:
                    pas1 = pas1 - m.limit_k * (th - m.lim_hi[i]) - m.limit_c * wp.max(thd, 0.0)
                elif th < m.lim_lo[i]:
                    pas1 = pas1 - m.limit_k * (th - m.lim_lo[i]) - m.limit_c * wp.min(thd, 0.0)
            sc.tau[w, d] = clamp_abs(act1, m.dof_torque_limit[d]) + pas1


@wp.func
def solve_sym6(A: wp.mat33, B: wp.mat33, C: wp.mat33, n: wp.vec3, f: wp.vec3):
    """Solve [[A, B], [B^T, C]] (x, y) = (n, f) for a symmetric positive definite system."""
    Ci = wp.inverse(C)
    BCi = B @ Ci
    S = A - BCi @ wp.transpose(B)  # Schur complement of C
    x = wp.inverse(S) @ (n - BCi @ f)
    y = Ci @ (f - wp.transpose(B) @ x)
    return x, y


@wp.func
def articulated_dynamics(
    m: Model,
    sc: Scratch,
    ct: Contact,
    q: wp.array2d(dtype=float),
    qd: wp.array2d(dtype=float),
    w: int,
    implicit_contact: int,
):
    """ABA: generalized accelerations sc.qacc from sc.tau, sc.f* and the kinematics; with
    implicit_contact, the contacts' implicit point masses (contact_law) join the links'
    inertias after the bias forces (they are the contact law's, not bodies': no
    velocity-product forces of their own)."""
    g = m.gravity
    # bias forces: velocity products, gravity, external forces
    for i in range(m.nlinks):
        # rigid-body spatial inertia at the link origin: [[I0_A, h^], [h^T, m 1]], h = m c
        hm = m.mass[i] * m.com[i]
        sc.IA[w, i] = m.I0_A[i]
        sc.IB[w, i] = wp.skew(hm)
        sc.IC[w, i] = wp.diag(wp.vec3(m.mass[i]))
        vw = sc.vw[w, i]
        vv = sc.vv[w, i]
        Lw, Lv = inertia_times(sc.IA[w, i], sc.IB[w, i], sc.IC[w, i], vw, vv)
        bw, bv = cross_force(vw, vv, Lw, Lv)
        gl = wp.transpose(sc.R[w, i]) @ g
        h = m.mass[i] * m.com[i]
        # gravity as a force on the link: I [0; g] = (h x g, m g)
        sc.pw[w, i] = bw - wp.cross(h, gl) - sc.fw[w, i]
        sc.pv[w, i] = bv - m.mass[i] * gl - sc.fv[w, i]
    if implicit_contact != 0:
        contact_inertias(m, sc, ct, w)
    # backward pass: articulated inertias and bias forces, leaves to root
    for k in range(m.nlinks - 1):
        i = m.nlinks - 1 - k
        par = m.parent[i]
        d = m.dstart[i]
        A = sc.IA[w, i]
        B = sc.IB[w, i]
        C = sc.IC[w, i]
        pw = sc.pw[w, i]
        pv = sc.pv[w, i]
        cw = sc.cw[w, i]
        cv = sc.cv[w, i]
        Aa = wp.mat33()
        Ba = wp.mat33()
        Ca = wp.mat33()
        paw = wp.vec3()
        pav = wp.vec3()
        if m.jtype[i] == JointType.BALL:
            arm = m.dof_armature[d]
            Dinv = wp.inverse(A + wp.diag(wp.vec3(arm)))
            G = Dinv @ B
            u = wp.vec3(sc.tau[w, d], sc.tau[w, d + 1], sc.tau[w, d + 2]) - pw
            sc.Dinv[w, i] = Dinv
            sc.G[w, i] = G
            sc.u[w, i] = u
            # Ia = I - U D^-1 U^T with U = [A; B^T], D = A + arm 1, in closed form:
            # A' = arm (1 - arm D^-1), B' = arm D^-1 B, C' = C - B^T D^-1 B
            Aa = arm * (wp.identity(3, dtype=float) - arm * Dinv)
            Ba = arm * G
            Ca = C - wp.transpose(B) @ G
            Du = Dinv @ u
            # pa = p + Ia c + U D^-1 u
            paw = pw + Aa @ cw + Ba @ cv + A @ Du
            pav = pv + wp.transpose(Ba) @ cw + Ca @ cv + wp.transpose(B) @ Du
        else:
            s = m.axis[i]
            Uw = A @ s
            Uv = wp.transpose(B) @ s
            D = wp.dot(s, Uw) + m.dof_armature[d]
            Di = 1.0 / D
            uh = sc.tau[w, d] - wp.dot(s, pw)
            sc.Uw[w, i] = Uw
            sc.Uv[w, i] = Uv
            sc.Dinv[w, i] = wp.mat33(Di, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
            sc.u[w, i] = wp.vec3(uh, 0.0, 0.0)
            Aa = A - wp.outer(Uw, Uw) * Di
            Ba = B - wp.outer(Uw, Uv) * Di
            Ca = C - wp.outer(Uv, Uv) * Di
            paw = pw + Aa @ cw + Ba @ cv + Uw * (uh * Di)
            pav = pv + wp.transpose(Ba) @ cw + Ca @ cv + Uv * (uh * Di)
        E = sc.E[w, i]
        r = m.jpos[i]
        A2, B2, C2 = inertia_to_parent_full(E, r, Aa, Ba, Ca)
        sc.IA[w, par] = sc.IA[w, par] + A2
        sc.IB[w, par] = sc.IB[w, par] + B2
        sc.IC[w, par] = sc.IC[w, par] + C2
        fw, fv = force_to_parent(E, r, paw, pav)
        sc.pw[w, par] = sc.pw[w, par] + fw
        sc.pv[w, par] = sc.pv[w, par] + fv
    # root: IA_0 a_0 = f_root - pA_0, f_root = (body torque, world force rotated into body)
    d0 = m.dstart[0]
    R0 = sc.R[w, 0]
    fr_w = wp.vec3(sc.tau[w, d0 + 3], sc.tau[w, d0 + 4], sc.tau[w, d0 + 5])
    fr_v = wp.transpose(R0) @ wp.vec3(sc.tau[w, d0], sc.tau[w, d0 + 1], sc.tau[w, d0 + 2])
    a0w, a0v = solve_sym6(sc.IA[w, 0], sc.IB[w, 0], sc.IC[w, 0], fr_w - sc.pw[w, 0], fr_v - sc.pv[w, 0])
    sc.aw[w, 0] = a0w
    sc.av[w, 0] = a0v
    # MuJoCo's free-joint qacc: world-frame derivative of the origin velocity, body-frame
    # angular acceleration. The spatial linear acceleration misses the w x v term.
    lin = R0 @ (a0v + wp.cross(sc.vw[w, 0], sc.vv[w, 0]))
    for k in range(3):
        sc.qacc[w, d0 + k] = lin[k]
        sc.qacc[w, d0 + 3 + k] = a0w[k]
    # forward pass: accelerations, root to leaves
    for i in range(1, m.nlinks):
        par = m.parent[i]
        d = m.dstart[i]
        xw, xv = motion_to_child(sc.E[w, i], m.jpos[i], sc.aw[w, par], sc.av[w, par])
        aw = xw + sc.cw[w, i]
        av = xv + sc.cv[w, i]
        if m.jtype[i] == JointType.BALL:
            # qdd = D^-1 (u - U^T a), U^T a = A aw + B av
            qdd3 = sc.Dinv[w, i] @ sc.u[w, i] - sc.Dinv[w, i] @ (sc.IA[w, i] @ aw) - sc.G[w, i] @ av
            aw = aw + qdd3
            for k in range(3):
                sc.qacc[w, d + k] = qdd3[k]
        else:
            qdd1 = (sc.u[w, i][0] - wp.dot(sc.Uw[w, i], aw) - wp.dot(sc.Uv[w, i], av)) * sc.Dinv[w, i][0, 0]
            aw = aw + m.axis[i] * qdd1
            sc.qacc[w, d] = qdd1
        sc.aw[w, i] = aw
        sc.av[w, i] = av


@wp.func
def velocities_ok(m: Model, sc: Scratch, qd: wp.array2d(dtype=float), w: int, nv: int, dt: float):
    """True when qd + dt qacc is finite and below DIVERGENCE_SPEED everywhere."""
    ok = int(1)
    for d in range(nv):
        x = qd[w, d] + dt * sc.qacc[w, d]
        if not (wp.abs(x) < DIVERGENCE_SPEED):  # also catches NaN
            ok = 0
    return ok


@wp.func
def advance_positions(
    m: Model, q0: wp.array2d(dtype=float), q1: wp.array2d(dtype=float), v: wp.array2d(dtype=float), w: int, h: float
):
    """q1 = q0 (+) h v: positions moved along velocities v for h [s] (quaternions by the
    exponential map of the body-frame angular velocity). q1 may alias q0."""
    for i in range(m.nlinks):
        d = m.dstart[i]
        s = m.qstart[i]
        jt = m.jtype[i]
        if jt == JointType.HINGE:
            q1[w, s] = q0[w, s] + h * v[w, d]
        else:
            o = int(0)
            od = int(0)
            if jt == JointType.FREE:
                for k in range(3):
                    q1[w, s + k] = q0[w, s + k] + h * v[w, d + k]
                o = 3
                od = 3
            qn = quat_integrate_body(
                quat_wxyz(q0[w, s + o], q0[w, s + o + 1], q0[w, s + o + 2], q0[w, s + o + 3]),
                wp.vec3(v[w, d + od], v[w, d + od + 1], v[w, d + od + 2]),
                h,
            )
            q1[w, s + o] = qn[3]
            q1[w, s + o + 1] = qn[0]
            q1[w, s + o + 2] = qn[1]
            q1[w, s + o + 3] = qn[2]


@wp.func
def forces_and_dynamics(
    m: Model,
    sc: Scratch,
    ct: Contact,
    pu: Pushes,
    q: wp.array2d(dtype=float),
    qd: wp.array2d(dtype=float),
    tau_in: wp.array2d(dtype=float),
    pd_on: int,
    pd_target: wp.array2d(dtype=float),
    w: int,
    t: float,
    implicit_contact: int,
):
    """sc.qacc from the state's kinematics and contact forces (already in sc): pushes at
    time t [s], joint forces (tau_in + PD + damping + limits), ABA (with the contacts'
    implicit point masses when implicit_contact)."""
    push_forces(m, sc, pu, w, t)
    joint_forces(m, sc, q, qd, tau_in, pd_on, pd_target, w)
    articulated_dynamics(m, sc, ct, q, qd, w, implicit_contact)


@wp.func
def contact_forces_again(m: Model, sc: Scratch, ct: Contact, w: int):
    """The links' external forces rebuilt from the contacts' (changed) explicit parts,
    for another solve of the step (the caller adds the pushes again)."""
    for i in range(m.nlinks):
        sc.fw[w, i] = wp.vec3()
        sc.fv[w, i] = wp.vec3()
    for k in range(m.ncontact):
        if ct.mode[w, k] != CONTACT_NONE:
            add_world_force(m, sc, w, m.cp_link[k], ct.point[w, k], ct.fe[w, k])


@wp.func
def evaluate(
    m: Model,
    sc: Scratch,
    ct: Contact,
    pu: Pushes,
    q: wp.array2d(dtype=float),
    qd: wp.array2d(dtype=float),
    tau_in: wp.array2d(dtype=float),
    pd_on: int,
    pd_target: wp.array2d(dtype=float),
    w: int,
    t: float,
):
    """sc.qacc at an intermediate state (q, qd) of a step (an RK4 stage): kinematics,
    the step's solved contact forces held (contact_hold), and forces_and_dynamics()."""
    kinematics(m, sc, q, qd, w)
    if m.use_contact != 0:
        contact_hold(m, sc, ct, w)
    forces_and_dynamics(m, sc, ct, pu, q, qd, tau_in, pd_on, pd_target, w, t, 0)


# Classic RK4 as a tableau: stage s (1..3) is evaluated at q (+) c_s dt v_{s-1}, with
# velocity v_s = qd + c_s dt a_{s-1}; the step uses sum_s b_s (a_s, v_s) / 6 (b x 6 here,
# so the sums stay the textbook 1, 2, 2, 1).
RK4_C = wp.constant(wp.vec4(0.0, 0.5, 0.5, 1.0))
RK4_B6 = wp.constant(wp.vec4(1.0, 2.0, 2.0, 1.0))


@wp.func
def step_begin(
    m: Model, sc: Scratch, ct: Contact, q: wp.array2d(dtype=float), qd: wp.array2d(dtype=float), w: int, dt: float
):
    """First stage of a physics step of world w: kinematics at (q, qd) and the ground
    contacts found, with their force laws for the step (contact_begin). A controller
    reads sc and ct now (ct.active: which points touch)."""
    kinematics(m, sc, q, qd, w)
    if m.use_contact != 0:
        contact_begin(m, sc, ct, w, dt)


@wp.func
def step_end(
    m: Model,
    sc: Scratch,
    ct: Contact,
    pu: Pushes,
    q: wp.array2d(dtype=float),
    qd: wp.array2d(dtype=float),
    tau_in: wp.array2d(dtype=float),
    pd_on: int,
    pd_target: wp.array2d(dtype=float),
    w: int,
    t: float,
    dt: float,
    integrator: int,
):
    """Second stage of a physics step of world w at time t [s]: forces, ABA and the update
    of (q, qd) over dt [s] with the given Integrator. tau_in (generalized forces) is held
    over the step (RK4: over its stages). Returns 1, or 0 with nothing written when the
    step would diverge."""
    nv = qd.shape[1]
    forces_and_dynamics(m, sc, ct, pu, q, qd, tau_in, pd_on, pd_target, w, t, m.use_contact)
    if m.use_contact != 0:
        # the contacts solved with the body: check each force against its law (pulling,
        # friction cone) and, where one changed, solve once more with the new laws
        for _p in range(CONTACT_SOLVES - 1):
            if contact_check(m, sc, ct, w, dt) == 0:
                break
            contact_forces_again(m, sc, ct, w)
            push_forces(m, sc, pu, w, t)  # the joint forces of the step stand (sc.tau)
            articulated_dynamics(m, sc, ct, q, qd, w, 1)
            sc.solves[w] = sc.solves[w] + 1
        contact_finish(m, sc, ct, w, dt)
    if integrator == Integrator.EULER:
        # semi-implicit Euler: velocities first, then positions with the new velocities
        if velocities_ok(m, sc, qd, w, nv, dt) == 0:
            return 0
        for d in range(nv):
            qd[w, d] = qd[w, d] + dt * sc.qacc[w, d]
        advance_positions(m, q, q, qd, w, dt)
        return 1
    # RK4: stage 0 is the evaluation above (a_0 at (q, qd), v_0 = qd)
    for d in range(nv):
        sc.asum[w, d] = RK4_B6[0] * sc.qacc[w, d]
        sc.vsum[w, d] = qd[w, d]
        sc.qds[w, d] = qd[w, d]
    for st in range(1, 4):
        h = RK4_C[st] * dt
        advance_positions(m, q, sc.qs, sc.qds, w, h)  # with the previous stage's velocity
        for d in range(nv):
            sc.qds[w, d] = qd[w, d] + h * sc.qacc[w, d]
        evaluate(m, sc, ct, pu, sc.qs, sc.qds, tau_in, pd_on, pd_target, w, t + h)
        for d in range(nv):
            sc.asum[w, d] = sc.asum[w, d] + RK4_B6[st] * sc.qacc[w, d]
            sc.vsum[w, d] = sc.vsum[w, d] + RK4_B6[st] * sc.qds[w, d]
    for d in range(nv):
        sc.qacc[w, d] = sc.asum[w, d] / 6.0  # mean acceleration of the step
    if velocities_ok(m, sc, qd, w, nv, dt) == 0:
        return 0
    for d in range(nv):
        sc.vsum[w, d] = sc.vsum[w, d] / 6.0
    advance_positions(m, q, q, sc.vsum, w, dt)
    for d in range(nv):
        qd[w, d] = qd[w, d] + dt * sc.qacc[w, d]
    return 1


# ---------------------------------------------------------------------------------------
# Kernels


@wp.kernel
def step_kernel(
    m: Model,
    sc: Scratch,
    ct: Contact,
    pu: Pushes,
    q: wp.array2d(dtype=float),
    qd: wp.array2d(dtype=float),
    tau_in: wp.array2d(dtype=float),
    pd_on: int,
    pd_target: wp.array2d(dtype=float),
    step_count: wp.array(dtype=int),
    diverged: wp.array(dtype=int),
    nsteps: int,
    dt: float,
    integrator: int,
    world_offset: int,
    world_stride: int,
):
    """Advance each world by nsteps steps of dt [s] with the given Integrator, generalized
    forces tau_in and (pd_on) joint PD toward pd_target; a diverged world stays frozen."""
    w = world_offset + wp.tid() * world_stride
    for _s in range(nsteps):
        if diverged[w] != 0:
            return
        t = float(step_count[w]) * dt
        step_begin(m, sc, ct, q, qd, w, dt)
        if step_end(m, sc, ct, pu, q, qd, tau_in, pd_on, pd_target, w, t, dt, integrator) == 0:
            diverged[w] = 1
            return
        step_count[w] = step_count[w] + 1


@wp.kernel
def forward_dynamics_kernel(
    m: Model,
    sc: Scratch,
    ct: Contact,
    q: wp.array2d(dtype=float),
    qd: wp.array2d(dtype=float),
    tau_in: wp.array2d(dtype=float),
    qacc: wp.array2d(dtype=float),
    world_offset: int,
    world_stride: int,
):
    """qacc of each world for generalized forces tau_in, without contact or PD."""
    w = world_offset + wp.tid() * world_stride
    kinematics(m, sc, q, qd, w)
    joint_forces(m, sc, q, qd, tau_in, 0, q, w)
    articulated_dynamics(m, sc, ct, q, qd, w, 0)
    for d in range(qd.shape[1]):
        qacc[w, d] = sc.qacc[w, d]


@wp.kernel
def link_state_kernel(
    m: Model,
    sc: Scratch,
    q: wp.array2d(dtype=float),
    qd: wp.array2d(dtype=float),
    pos: wp.array2d(dtype=wp.vec3),
    rot: wp.array2d(dtype=wp.mat33),
    com_vel: wp.array2d(dtype=wp.vec3),
    ang_vel: wp.array2d(dtype=wp.vec3),
    world_offset: int,
    world_stride: int,
):
    """World-frame link origins [m], rotations, COM velocities [m/s], angular velocities [rad/s]."""
    w = world_offset + wp.tid() * world_stride
    kinematics(m, sc, q, qd, w)
    for i in range(m.nlinks):
        R = sc.R[w, i]
        pos[w, i] = sc.p[w, i]
        rot[w, i] = R
        com_vel[w, i] = R @ (sc.vv[w, i] + wp.cross(sc.vw[w, i], m.com[i]))
        ang_vel[w, i] = R @ sc.vw[w, i]
