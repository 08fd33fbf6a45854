"""Dog motion-capture clips: loading and gait-cycle features.

Format (see data/mocap/README.md): one frame per line at 60 fps, 81 comma-separated
numbers (27 joints x (x, y, z)), metres, y up. The five clips the project uses are shipped
unchanged in data/mocap/ (in the wheel: warpquad.data.mocap) under their own licence,
CC BY-NC 4.0 (Zhang, Starke, Komura, Saito 2018, "Mode-Adaptive Neural Networks for
Quadruped Motion Control", via Peng et al. 2020, motion_imitation); code takes a path or
a shipped clip's name (clip_path).

Features are the ones the objective compares with a rollout: stride period, speed, duty
factors and footfall phases (from toe height and speed), each foot's path relative to its
hip or shoulder over the normalized cycle, the pelvis, chest and head heights over the
cycle, all in warpquad's frame (z up, x forward) and scaled to warpquad's dog.

The clip skeleton is rigid: every bone of BONES keeps its length to 0.1 mm over every
shipped clip (bone_lengths), which is what lets the comparison with the simulated dog
scale it by bone lengths and draw it as rigid capsules (warpquad.usd.add_skeleton).
write_clip writes positions in the same file format (a simulated dog's motion on the clip
skeleton, warpquad.skeleton, can be compared with itself).
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import pairwise
from pathlib import Path

import numpy as np

from .constants import MOCAP_CONTACT_GAP_FRAMES
from .errors import WarpquadError
from .trajectory import close_gaps, phase_mean

FPS = 60.0
JOINTS = (
    "Hips",
    "Spine",
    "Spine1",
    "Neck",
    "Head",
    "HeadSite",
    "LeftShoulder",
    "LeftArm",
    "LeftForeArm",
    "LeftHand",
    "LeftHandSite",
    "RightShoulder",
    "RightArm",
    "RightForeArm",
    "RightHand",
    "RightHandSite",
    "LeftUpLeg",
    "LeftLeg",
    "LeftFoot",
    "LeftFootSite",
    "RightUpLeg",
    "RightLeg",
    "RightFoot",
    "RightFootSite",
    "Tail",
    "Tail1",
    "Tail1Site",
)
# feet in warpquad's order LF, RF, LH, RH: (toe joint, hip/shoulder joint)
FOOT_JOINTS = (
    ("LeftHandSite", "LeftArm"),
    ("RightHandSite", "RightArm"),
    ("LeftFootSite", "LeftUpLeg"),
    ("RightFootSite", "RightUpLeg"),
)
MOCAP_HIP_HEIGHT = 0.45  # m, the clips' pelvis (Hips) height standing (README)
# each leg's chain from the hip/shoulder joint to the toe tip, LF, RF, LH, RH
LEG_CHAINS = (
    ("LeftArm", "LeftForeArm", "LeftHand", "LeftHandSite"),
    ("RightArm", "RightForeArm", "RightHand", "RightHandSite"),
    ("LeftUpLeg", "LeftLeg", "LeftFoot", "LeftFootSite"),
    ("RightUpLeg", "RightLeg", "RightFoot", "RightFootSite"),
)
# the skeleton's bones (parent joint, child joint): the joint pairs of the shipped clips
# whose distance never changes (Hips and Spine coincide; the shoulder blades hang from
# Spine1, the thorax; the hips and the tail from Hips). A tree rooted at Hips, each bone
# after the one that reaches its parent joint.
BONES = (
    ("Hips", "Spine"),
    ("Spine", "Spine1"),
    ("Spine1", "Neck"),
    ("Neck", "Head"),
    ("Head", "HeadSite"),
    ("Spine1", "LeftShoulder"),
    ("LeftShoulder", "LeftArm"),
    ("Spine1", "RightShoulder"),
    ("RightShoulder", "RightArm"),
    ("Hips", "LeftUpLeg"),
    ("Hips", "RightUpLeg"),
    *(pair for chain in LEG_CHAINS for pair in pairwise(chain)),
    ("Hips", "Tail"),
    ("Tail", "Tail1"),
    ("Tail1", "Tail1Site"),
)
# the mocap dog's leg bones [m] (README; bone_lengths of every shipped clip to 0.1 mm):
# upper arm, forearm, paw; thigh, shank, metatarsus + toe
MOCAP_LEG_BONES = ((0.152, 0.178, 0.072), (0.152, 0.178, 0.072), (0.160, 0.180, 0.108), (0.160, 0.180, 0.108))


class MocapError(WarpquadError):
    """A clip file is malformed (one line naming file, line and problem)."""


@dataclass
class Clip:
    """A motion clip: positions (F, 27, 3) [m] in warpquad's frame (z up), 60 fps."""

    path: Path
    positions: np.ndarray
    fps: float = FPS

    @property
    def frames(self) -> int:
        """Number of frames."""
        return self.positions.shape[0]

    def joint(self, name: str) -> np.ndarray:
        """(F, 3) trajectory of one joint."""
        return self.positions[:, JOINTS.index(name)]

    def window(self, start: int, stop: int) -> Clip:
        """Frames [start, stop)."""
        if not start < stop:
            raise MocapError(f"{self.path}: window {start}:{stop} is empty (frames A:B need B > A)")
        if not 0 <= start < stop <= self.frames:
            raise MocapError(f"{self.path}: window {start}:{stop} outside 0:{self.frames}")
        return Clip(self.path, self.positions[start:stop], self.fps)


SHIPPED_CLIPS = ("dog_pace", "dog_trot", "dog_walk00", "dog_walk03", "dog_run00")


def clip_path(name) -> Path:
    """The path of a clip: a shipped clip's name (SHIPPED_CLIPS, with or without
    "_joint_pos.txt"), or any other path as given."""
    s = str(name)
    stem = s[: -len("_joint_pos.txt")] if s.endswith("_joint_pos.txt") else s
    if stem in SHIPPED_CLIPS and not Path(s).exists():
        from .resources import data_dir

        return data_dir() / "mocap" / f"{stem}_joint_pos.txt"
    return Path(s)


def load_clip(path) -> Clip:
    """Read a *_joint_pos.txt clip (a path, or a shipped clip's name: clip_path) and turn
    it into warpquad's frame.

    The clips are y-up and the dog travels mostly along -x (or z); the clip is rotated
    about the vertical so that its mean travel direction is +x, and z is up.
    """
    from .io import read_text

    path = clip_path(path)
    lines = read_text(path).splitlines()
    rows = []
    for n, line in enumerate(lines, 1):
        line = line.replace("\t", "").strip().rstrip(",")
        if not line:
            continue
        try:
            vals = [float(x) for x in line.split(",")]
        except ValueError:
            raise MocapError(f"{path}: line {n}: not comma-separated numbers") from None
        if len(vals) != 81:
            raise MocapError(f"{path}: line {n}: expected 81 numbers (27 joints x 3), got {len(vals)}")
        rows.append(vals)
    if len(rows) < 2:
        raise MocapError(f"{path}: fewer than 2 frames")
    p = np.array(rows).reshape(-1, 27, 3)
    # y-up -> z-up: (x, y, z) -> (x, -z, y) keeps the frame right-handed
    p = np.stack([p[..., 0], -p[..., 2], p[..., 1]], axis=-1)
    return Clip(path, face_forward(p))


def face_forward(p: np.ndarray) -> np.ndarray:
    """Positions (F, 27, 3) [m] (z up) turned about the vertical through the origin so that
    the Hips' travel from the first frame to the last is along +x (standing still: the
    mean Hips -> Neck direction)."""
    hips = p[:, 0]
    travel = hips[-1, :2] - hips[0, :2]
    if np.linalg.norm(travel) < 1e-6:  # standing still: face along the spine instead
        travel = (p[:, JOINTS.index("Neck"), :2] - hips[:, :2]).mean(axis=0)
    yaw = np.arctan2(travel[1], travel[0])
    c, s = np.cos(-yaw), np.sin(-yaw)
    R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return p @ R.T


def write_clip(path, positions) -> Path:
    """Write positions (F, 27, 3) [m] in warpquad's frame (z up, travelling along +x) as a
    clip file of the shipped format: y up, travelling along -x, one frame per line, 81
    numbers separated by a comma and a tab, 0.01 mm resolution (load_clip reads it back to
    the same positions, up to the turn about the vertical that faces its travel along +x)."""
    from .io import atomic_write_text

    p = np.asarray(positions, dtype=float)
    if p.ndim != 3 or p.shape[1:] != (27, 3) or p.shape[0] < 2 or not np.all(np.isfinite(p)):
        raise MocapError(f"{path}: write_clip needs (frames >= 2, 27, 3) finite positions, got {p.shape}")
    # half a turn about z (+x travel -> -x), then z up -> y up: (x, y, z) -> (-x, z, y),
    # the inverse of load_clip's (x, y, z) -> (x, -z, y) after the turn
    q = np.stack([-p[..., 0], p[..., 2], p[..., 1]], axis=-1)
    lines = [",\t".join(f"{v:.5f}" for v in frame.ravel()) for frame in q]
    return atomic_write_text(path, "\n".join(lines) + "\n")


def bone_lengths(clip: Clip) -> np.ndarray:
    """(len(BONES),) median length of each bone over the clip's frames [m]."""
    i = np.array([[JOINTS.index(a), JOINTS.index(b)] for a, b in BONES])
    d = np.linalg.norm(clip.positions[:, i[:, 1]] - clip.positions[:, i[:, 0]], axis=-1)
    return np.median(d, axis=0)


def leg_bone_lengths(clip: Clip) -> np.ndarray:
    """(4, 3) median lengths [m] of each leg's three bones (LEG_CHAINS), LF, RF, LH, RH."""
    out = np.zeros((4, 3))
    for k, chain in enumerate(LEG_CHAINS):
        for b in range(3):
            d = np.linalg.norm(clip.joint(chain[b + 1]) - clip.joint(chain[b]), axis=-1)
            out[k, b] = np.median(d)
    return out


def foot_contacts(
    clip: Clip, *, height: float = 0.05, speed: float = 0.6, gap: int = MOCAP_CONTACT_GAP_FRAMES, looped: bool = False
) -> np.ndarray:
    """(F, 4) bool: a toe is down when it is within `height` [m] of its lowest level in
    the clip and slower than `speed` [m/s] (the README's rule); dropouts of up to `gap`
    frames inside a contact are closed (marker noise). looped: the clip is one whole
    cycle, so contacts wrap around its ends."""
    out = np.zeros((clip.frames, 4), dtype=bool)
    for k, (toe, _) in enumerate(FOOT_JOINTS):
        tp = clip.joint(toe)
        z = tp[:, 2] - np.percentile(tp[:, 2], 5)
        v = np.linalg.norm(np.gradient(tp, 1.0 / clip.fps, axis=0)[:, :2], axis=1)
        out[:, k] = close_gaps((z < height) & (v < speed), gap, looped)  # short dropouts closed
    return out


def _touchdowns(c: np.ndarray, looped: bool = False) -> np.ndarray:
    if looped:
        return np.flatnonzero(~np.roll(c, 1) & c)
    return np.flatnonzero(~c[:-1] & c[1:]) + 1


def is_one_cycle(clip: Clip) -> bool:
    """Whether a clip taken as a loop is one whole gait cycle: each foot touches down
    exactly once around it (a window shorter than a stride has a foot that never
    lifts or never lands, and is no cycle)."""
    c = foot_contacts(clip, looped=True)
    return all(len(_touchdowns(c[:, k], True)) == 1 for k in range(c.shape[1]))


def gait_features(clip: Clip, *, scale: float | None = None, bins: int = 20, looped: bool | None = None) -> dict:
    """Gait-cycle features of a clip (a whole number of cycles works best).

    Args:
        clip: the clip (or a window of it).
        scale: length scale to warpquad's dog (default: hip height 0.45 / the clip's).
        bins: samples of the normalized cycle.
        looped: the clip is exactly one cycle (default: when it holds a single LH
            touch-down, as the README's clean loops do).

    Returns:
        dict with stride_period [s], speed [m/s], duty_factor (4,), footfall_phase (4,)
        relative to LH, foot_path (4, bins, 3) [m] relative to the hip/shoulder in the
        pelvis heading frame, pelvis/chest/head height (bins,) [m], scale.
    """
    if scale is None:
        scale = 1.0
    if looped is None:  # one left-hind touch-down at most (the whole (F, 4) array counted every foot's)
        looped = len(_touchdowns(foot_contacts(clip)[:, 2], False)) <= 1
    if looped and not is_one_cycle(clip):
        raise WarpquadError(
            f"{clip.path}: no whole gait cycle in {clip.frames} frames "
            "(a one-cycle loop needs each foot to touch down once)"
        )
    contacts = foot_contacts(clip, looped=looped)
    dt = 1.0 / clip.fps
    T = clip.frames * dt
    hips = clip.joint("Hips")
    speed = float(np.linalg.norm(hips[-1, :2] - hips[0, :2]) / ((clip.frames - 1) * dt)) * scale
    lh = _touchdowns(contacts[:, 2], looped)
    if len(lh) >= 2 and not looped:
        period = float(np.median(np.diff(lh))) * dt
        ref0 = lh[0]
    else:  # a single-cycle clip: the clip is one period
        period = T
        ref0 = lh[0] if len(lh) else 0
    phase_of = lambda f: ((f - ref0) * dt / period) % 1.0
    ff = np.full(4, np.nan)
    for k in range(4):
        td = _touchdowns(contacts[:, k], looped)
        if len(td):
            ff[k] = phase_mean(phase_of(td))
    ff[2] = 0.0
    phase = phase_of(np.arange(clip.frames))
    idx = np.minimum((phase * bins).astype(int), bins - 1)
    path = np.zeros((4, bins, 3))
    for k, (toe, hip) in enumerate(FOOT_JOINTS):
        rel = (clip.joint(toe) - clip.joint(hip)) * scale
        for b in range(bins):
            sel = idx == b
            path[k, b] = rel[sel].mean(axis=0) if sel.any() else np.nan

    def binned(z):
        return np.array([z[idx == b].mean() if (idx == b).any() else np.nan for b in range(bins)]) * scale

    return {
        "stride_period": period,
        "speed": speed,
        "duty_factor": contacts.mean(axis=0),
        "footfall_phase": ff,
        "foot_path": path,
        "pelvis_height": binned(hips[:, 2]),
        "chest_height": binned(clip.joint("Spine1")[:, 2]),
        "head_height": binned(clip.joint("HeadSite")[:, 2]),
        "scale": scale,
        "bins": bins,
    }
