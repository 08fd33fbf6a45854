"""The fall judge: when a rollout's dog has fallen (task side, not controller or physics).

A dog has fallen when anything but a paw touches the ground, or its pelvis sinks below
FALL_PELVIS_FRACTION of its standing height above the ground under it. The paw is the toe and the metacarpal /
metatarsal: the dog is digitigrade, but its pastern sits 1 cm above the ground standing
and brushes it at foot strike, which is footing, not a fall.

The judge runs every step inside the rollout kernel. It is deliberately fused there
rather than applied to a recorded trajectory afterwards: a fall can last a few
milliseconds (a knee brushing the ground), so judging it from a 100 Hz record would miss
it, and recording every step of hundreds of worlds would cost more than simulating them.
The controller never reads it; the rollout stops stepping a fallen world when asked to
(Rollout.run(stop_fallen=True)), which is how searches skip the work of lost candidates.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from .morphology import Morphology
from .sim import kernels as K

wp.set_module_options({"enable_backward": False})

FALL_PELVIS_FRACTION = 0.6  # pelvis below this fraction of its standing height: fallen


@wp.struct
class FallModel:
    """What the judge needs to know of the dog (shared by all worlds)."""

    is_paw_cp: wp.array(dtype=int)  # per contact point: 1 on a paw link (meta or toe)
    pelvis: int
    min_pelvis_height: float  # [m]


@wp.struct
class FallState:
    """Per-world verdict."""

    fallen: wp.array(dtype=int)  # 1 once fallen (it stays 1)
    fall_time: wp.array(dtype=float)  # [s], -1 while standing


@wp.func
def judge_fall(
    m: K.Model, sc: K.Scratch, fm: FallModel, fs: FallState, contact_active: wp.array2d(dtype=int), w: int, t: float
):
    """Mark world w fallen at time t [s] if a non-paw contact touches or the pelvis sank."""
    if fs.fallen[w] != 0:
        return
    down = int(0)
    for k in range(m.ncontact):
        if fm.is_paw_cp[k] == 0 and contact_active[w, k] != 0:
            down = 1
    pel = sc.p[w, fm.pelvis]
    if pel[2] - K.ground_height(m, w, pel[0], pel[1]) < fm.min_pelvis_height:
        down = 1
    if down != 0:
        fs.fallen[w] = 1
        fs.fall_time[w] = t


def paw_links(dog: Morphology) -> set[int]:
    """Indices of the paw links (each leg's metacarpal/metatarsal and toe)."""
    from .constants import LEG_PREFIXES

    return {dog.link_index(f"{pre}_{s}") for pre in LEG_PREFIXES for s in ("meta", "toe")}


def build_fall_model(dog: Morphology, contact_link: np.ndarray, device) -> FallModel:
    """The FallModel on `device`; contact_link: each contact point's link (Simulator)."""
    paws = paw_links(dog)
    fm = FallModel()
    with wp.ScopedDevice(device):
        fm.is_paw_cp = wp.array(
            np.array([1 if int(lk) in paws else 0 for lk in contact_link], dtype=np.int32), dtype=int
        )
    fm.pelvis = dog.link_index("pelvis")
    fm.min_pelvis_height = float(FALL_PELVIS_FRACTION * dog.stand_height)
    return fm


def allocate(worlds: int, device) -> FallState:
    """A FallState of `worlds` standing dogs."""
    fs = FallState()
    with wp.ScopedDevice(device):
        fs.fallen = wp.zeros(worlds, dtype=int)
        fs.fall_time = wp.full(worlds, -1.0, dtype=float)
    return fs


def reset(fs: FallState):
    """Every world standing again."""
    fs.fallen.zero_()
    fs.fall_time.fill_(-1.0)
