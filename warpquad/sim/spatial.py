"""Spatial algebra in compact form: a spatial vector is a pair of vec3 (angular, linear),
a spatial transform is a rotation E plus a translation r, and a spatial inertia is three
3x3 blocks [[A, B], [B^T, C]] (A, C symmetric).

Conventions (Featherstone): motion vectors [w; v] with v the velocity of the point at the
frame origin; force vectors [n; f] with n the moment about the origin. X = (E, r) is the
child-from-parent motion transform: E rotates parent coordinates into child coordinates and
r is the child origin in parent coordinates, X = [[E, 0], [-E r^, E]].

Working on blocks instead of 6x6 matrices skips the structural zeros and symmetry, which is
most of the floating-point work of a plain 6x6 ABA.
"""

import warp as wp


@wp.func
def motion_to_child(E: wp.mat33, r: wp.vec3, w: wp.vec3, v: wp.vec3):
    """X m for a motion vector m = (w, v) in the parent frame; returns (w', v')."""
    return E @ w, E @ (v - wp.cross(r, w))


@wp.func
def force_to_parent(E: wp.mat33, r: wp.vec3, n: wp.vec3, f: wp.vec3):
    """X^T f for a force vector (n, f) in the child frame; returns (n', f') in the parent."""
    fp = wp.transpose(E) @ f
    return wp.transpose(E) @ n + wp.cross(r, fp), fp


@wp.func
def inertia_to_parent_full(E: wp.mat33, r: wp.vec3, A: wp.mat33, B: wp.mat33, C: wp.mat33):
    """X^T I X for a general symmetric spatial inertia (A, B, C) in the child frame."""
    Et = wp.transpose(E)
    A1 = Et @ A @ E
    B1 = Et @ B @ E
    C1 = Et @ C @ E
    rx = wp.skew(r)
    rxC = rx @ C1
    # A' = A1 + rx B1^T - B1 rx - rx C1 rx; the middle pair is M + M^T with M = rx B1^T.
    M = rx @ wp.transpose(B1)
    A2 = A1 + M + wp.transpose(M) - rxC @ rx
    B2 = B1 + rxC
    return A2, B2, C1


@wp.func
def inertia_times(A: wp.mat33, B: wp.mat33, C: wp.mat33, w: wp.vec3, v: wp.vec3):
    """I m for a spatial inertia (A, B, C) and motion vector (w, v); returns a force."""
    return A @ w + B @ v, wp.transpose(B) @ w + C @ v


@wp.func
def cross_force(w: wp.vec3, v: wp.vec3, n: wp.vec3, f: wp.vec3):
    """(w, v) x* (n, f) = (w x n + v x f, w x f)."""
    return wp.cross(w, n) + wp.cross(v, f), wp.cross(w, f)


@wp.func
def quat_wxyz(w: float, x: float, y: float, z: float):
    """A Warp quaternion (stored x, y, z, w) from MuJoCo's (w, x, y, z) order."""
    return wp.quat(x, y, z, w)


@wp.func
def quat_rotvec(q: wp.quat):
    """Rotation vector (axis * angle, angle in [0, pi]) of a unit quaternion [rad]."""
    x = q[0]
    y = q[1]
    z = q[2]
    w = q[3]
    if w < 0.0:
        x = -x
        y = -y
        z = -z
        w = -w
    s = wp.sqrt(x * x + y * y + z * z)
    if s < 1.0e-7:
        return wp.vec3(2.0 * x, 2.0 * y, 2.0 * z)
    k = 2.0 * wp.atan2(s, w) / s
    return wp.vec3(k * x, k * y, k * z)


@wp.func
def quat_integrate_body(q: wp.quat, w: wp.vec3, dt: float):
    """q * exp(w dt / 2): rotate by a body-frame angular velocity w [rad/s] for dt [s]."""
    angle = wp.length(w) * dt
    if angle < 1.0e-9:
        return wp.normalize(q)
    dq = wp.quat_from_axis_angle(w / wp.length(w), angle)
    return wp.normalize(q * dq)
