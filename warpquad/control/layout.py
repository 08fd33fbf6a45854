"""Warp constants P_<NAME> giving each controller parameter's position in the flat vector.

Generated from params.PARAM_NAMES, so the kernels and ParamSpace cannot disagree. Per-leg
parameters are contiguous in the order LF, RF, LH, RH: P_LIFTOFF + leg, P_SWING + leg.
"""

import warp as wp

from .params import PARAM_NAMES

for _i, _n in enumerate(PARAM_NAMES):
    globals()["P_" + _n.upper()] = wp.constant(_i)

P_LIFTOFF = wp.constant(PARAM_NAMES.index("liftoff_LF"))
P_SWING = wp.constant(PARAM_NAMES.index("swing_LF"))
P_COUNT = wp.constant(len(PARAM_NAMES))
