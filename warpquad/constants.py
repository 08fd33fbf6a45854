"""Names and enumerations shared by the host code and the Warp kernels (one home each).

The enums are `IntEnum`s: Warp reads their members as integer constants inside kernels,
so `m.jtype[i] == JointType.BALL` means the same thing on the host and on the device.
"""

from __future__ import annotations

import enum

# The legs, in the order every per-leg array uses (feet, gait-graph parameters, contacts,
# the controller's leg tables, recorded foot contacts): left fore, right fore, left hind,
# right hind. The dog's link names use the lower-case prefix ("lf_upper", ...).
LEGS = ("LF", "RF", "LH", "RH")
LEG_PREFIXES = tuple(leg.lower() for leg in LEGS)
FRONT_LEGS = ("LF", "RF")

# A footfall is a touch-down after the foot was off the ground for longer than this [s]:
# shorter gaps inside a stance are closed, as the motion capture's contact rule closes
# dropouts of up to 2 frames at its 60 fps (mocap.foot_contacts), so the simulated and the
# real dog's footfalls are counted the same way. (On the firm ground a planted paw can
# unload for a few ms when the diagonal paw strikes; that is not a step.)
MOCAP_CONTACT_GAP_FRAMES = 2
MOCAP_FPS = 60.0
CONTACT_GAP_S = MOCAP_CONTACT_GAP_FRAMES / MOCAP_FPS


# The skill trials (warpquad.skills): their kinds, and the names of the single trials of
# the turn and slope kinds (the rough kind is one trial, "rough"). Here, not in skills.py,
# so the command line lists them without importing the simulator.
SKILL_KINDS = ("turn", "slope", "rough")
SKILL_TURNS = ("turn left", "turn right")
SKILL_SLOPES = ("slope up", "slope down")

# The robust evaluator's pushed trials draw their force from [PUSH_FORCE_LOW, 1] x the
# gait's push level by default (TrialConfig.push_floor, `--push-floor`). Here, not in
# evaluate.py, so the command line shows the default without importing the simulator.
PUSH_FORCE_LOW = 0.5

# The search's step sizes by default (warpquad.search.SearchConfig; `--step`,
# `--p-perturb`, `--sigma0`), as fractions of each parameter's range. Here for the same
# reason.
GREEDY_STEP = 0.1  # greedy: a moved parameter's largest move
GREEDY_P_PERTURB = 0.2  # greedy: the probability that a free parameter moves
CMA_SIGMA0 = 0.1  # cma: the initial step

# How the robust evaluator's sweep and step trials start (TrialConfig.sweep_start,
# `--sweep-start`): each from a seeded perturbation, or exactly as the sweeps run.
SWEEP_STARTS = ("seeded", "exact")

# emcee's proposal moves in the sensitivity probe (warpquad.sensitivity, `--moves`): its
# stretch move, or a differential-evolution mixture.
EMCEE_MOVES = ("stretch", "de")
# ... "de": emcee.moves' (class, name in reports, weight), the mixture emcee's documentation
# suggests for correlated targets
EMCEE_DE_MIX = (("DEMove", "DE", 0.8), ("DESnookerMove", "snooker", 0.2))

# The step sweep's heights [m], each up and down (warpquad.robustness.step_sweep, the
# bench, `warpquad steps`, the search's exact step trials): 2-cm rungs, and issue 12's
# 5-cm target. A gait's step height is the highest rung with every rung up to it held.
STEP_HEIGHTS = (0.02, 0.04, 0.05, 0.06, 0.08, 0.10)


class JointType(enum.IntEnum):
    """Joint of a link to its parent (MuJoCo's qpos/qvel layout)."""

    FREE = 0  # the root: position (3) + quaternion w-x-y-z (4); 6 velocity DOFs
    BALL = 1  # quaternion w-x-y-z of the child in the parent (4); 3 DOFs (child-frame angular velocity)
    HINGE = 2  # angle about an axis (1); 1 DOF


JOINT_NAMES = {"free": JointType.FREE, "ball": JointType.BALL, "hinge": JointType.HINGE}
JOINT_NQ = {JointType.FREE: 7, JointType.BALL: 4, JointType.HINGE: 1}
JOINT_NV = {JointType.FREE: 6, JointType.BALL: 3, JointType.HINGE: 1}


class Integrator(enum.IntEnum):
    """Time integrator of a physics step."""

    EULER = 0  # semi-implicit Euler (MuJoCo's "Euler"): velocities first, then positions with them
    RK4 = 1  # classic 4-stage Runge-Kutta, a loop over its tableau (accuracy studies)


INTEGRATOR_NAMES = {"euler": Integrator.EULER, "rk4": Integrator.RK4}


class PushFrame(enum.IntEnum):
    """Axes in which a push's force is given."""

    WORLD = 0  # world x, y, z
    # the pushed link's heading frame: x = its forward axis projected on the ground plane,
    # y = left, z = up; so "from the side" stays sideways whatever the dog's yaw
    HEADING = 1


PUSH_FRAME_NAMES = {"world": PushFrame.WORLD, "heading": PushFrame.HEADING}
