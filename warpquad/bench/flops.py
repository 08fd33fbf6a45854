"""Floating-point work of one Euler step of the dog, counted from the kernels' code.

The count is per operation as written in warpquad/sim/kernels.py and spatial.py (a 3x3
matrix product is 27 multiplies + 18 adds = 45 flops, a 3x3 matrix-vector product 15, a
cross product 9, a 3x3 inverse ~45, a quaternion-to-matrix 25, a sqrt/sin/atan2 1 each),
summed per link by joint type and per contact point. It is the floor that the measured
time per step is compared with: flops / time says how close to the core's limit we run.
"""

from __future__ import annotations

from ..constants import JointType
from ..morphology import Morphology

# per link, by pass (see the functions of the same names in sim/kernels.py)
_BALL = {
    "kinematics": 170,  # q->R (37), R and p to world (63), motion transform (42), c terms (21)
    "joint_forces": 120,  # PD on the rotation vector, damping, cone limit, clamps
    "bias_forces": 140,  # I v (66), v x* I v (30), gravity in link frame (27), sums
    "backward": 815,  # D^-1 (45), G (45), Ia blocks (90), pa (110), X^T Ia X (440), to parent (75)
    "forward": 117,  # motion transform (48), qdd (69)
    "integrate": 66,  # velocity update (6), exponential-map quaternion update (60)
}
_HINGE = {
    "kinematics": 170,
    "joint_forces": 15,
    "bias_forces": 140,
    "backward": 725,  # U (30), D (7), rank-1 Ia (81), pa (86), X^T Ia X (440), to parent (75)
    "forward": 67,
    "integrate": 4,
}
_ROOT = {"kinematics": 55, "bias_forces": 140, "root_solve": 310, "integrate": 70}
_CONTACT_TEST = 20  # sphere centre to world, depth
_CONTACT_FORCE = 160  # point velocity, normal + anchored friction, force to the link
_PER_DOF = 5  # divergence check (3) + velocity update (2)


def flops_per_step(dog: Morphology, *, active_contacts: int = 4) -> dict:
    """Flops of one semi-implicit Euler step with PD and contact.

    Args:
        dog: the Morphology.
        active_contacts: contact spheres touching the ground (4 for a standing dog).

    Returns:
        {"total": int, "by_pass": {pass: flops}}.
    """
    by = {}

    def add(table, n):
        for k, v in table.items():
            by[k] = by.get(k, 0) + v * n

    nball = int((dog.joint_type == JointType.BALL).sum())
    nhinge = int((dog.joint_type == JointType.HINGE).sum())
    add(_BALL, nball)
    add(_HINGE, nhinge)
    add(_ROOT, 1)
    npoints = sum(1 if g.kind == "sphere" else 2 for g in dog.geoms)
    by["contact"] = npoints * _CONTACT_TEST + active_contacts * _CONTACT_FORCE
    by["per_dof"] = dog.nv * _PER_DOF
    return {
        "total": int(sum(by.values())),
        "by_pass": by,
        "ball_joints": nball,
        "hinge_joints": nhinge,
        "contact_points": npoints,
    }
