"""The simulated dog on the motion-capture skeleton: each of the clip's 27 joints
(warpquad.mocap.JOINTS) as a point fixed in one of warpquad's links.

The comparison with the real dog (warpquad.compare) measures both dogs on the same 27
points with the same code, so that a difference in a figure is a difference in motion,
not in how it was measured. The points, all taken from the dog's own geometry:

- Hips, Spine: the pelvis origin (the rear leg frame point; in the clips Hips and Spine
  coincide). Spine1: spine2's origin, 0.16 m ahead (the clip's Spine1 is 0.19 m ahead).
  Neck: the chest origin (the front leg frame point; scenes/dog.toml spans the clip's
  Hips -> Neck with the spine). Shoulder blades: on the chest, above each shoulder joint.
- Head: the head link's origin (skull base); HeadSite: the far end of the head's capsule
  (the muzzle, 0.17 m ahead as the clip's).
- Legs: shoulder/hip joint, elbow/knee, wrist/hock = the upper, lower and meta links'
  origins; the toe tip = the foot sphere's centre, the point the controller and the
  objective track (warpquad.features), so the foot paths here are the objective's.
- Tail: tail1's origin, tail3's origin, the far end of tail4's capsule.

The simulated leg has four segments where the clip's has three bones, so the clip's
"paw" bone (wrist -> toe tip) spans the sim's meta and toe links and bends with the toe
joint: the simulated dog on this skeleton is rigid except there.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .constants import LEG_PREFIXES, LEGS
from .mocap import FPS, JOINTS, LEG_CHAINS, Clip
from .morphology import Morphology
from .quat import rotate
from .trajectory import Trajectory


def joint_points(dog: Morphology) -> tuple[np.ndarray, np.ndarray]:
    """(links (27,) int, offsets (27, 3) [m] in each link's frame): where each clip joint
    (mocap.JOINTS order) sits on the dog (see the module docstring)."""
    L = dog.link_index
    zero = np.zeros(3)

    def far_end(link):
        # the end of the link's capsule away from its joint
        g = next(g for g in dog.geoms if g.link == L(link) and g.kind == "capsule")
        return np.asarray(g.p1, float)

    pts = {
        "Hips": ("pelvis", zero),
        "Spine": ("pelvis", zero),
        "Spine1": ("spine2", zero),
        "Neck": ("chest", zero),
        "Head": ("head", zero),
        "HeadSite": ("head", far_end("head")),
        "Tail": ("tail1", zero),
        "Tail1": ("tail3", zero),
        "Tail1Site": ("tail4", far_end("tail4")),
    }
    for side, pre in (("Left", "lf"), ("Right", "rf")):
        shoulder = dog.joint_pos[L(f"{pre}_upper")]
        pts[f"{side}Shoulder"] = ("chest", np.array([shoulder[0], shoulder[1], 0.0]))
    for k, chain in enumerate(LEG_CHAINS):
        pre = LEG_PREFIXES[k]
        for name, seg in zip(chain[:3], ("upper", "lower", "meta")):
            pts[name] = (f"{pre}_{seg}", zero)
        foot = dog.geoms[dog.feet[LEGS[k]]]
        pts[chain[3]] = (dog.link_names[foot.link], np.asarray(foot.p0, float))
    links = np.array([L(pts[j][0]) for j in JOINTS])
    offsets = np.array([pts[j][1] for j in JOINTS], dtype=float)
    return links, offsets


def skeleton_positions(traj: Trajectory, dog: Morphology, world: int = 0) -> np.ndarray:
    """(T, 27, 3) world positions [m] of the clip's joints on one world's dog, at the
    trajectory's samples."""
    links, offsets = joint_points(dog)
    p = traj.body_pos[:, world][:, links]
    q = traj.body_quat[:, world][:, links]
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    return p + rotate(q, np.broadcast_to(offsets, p.shape))


def standing_leg_bones(dog: Morphology) -> np.ndarray:
    """(4, 3) lengths [m] of each leg's three clip bones (mocap.LEG_CHAINS) on the dog's
    standing (zero) pose, LF, RF, LH, RH: what mocap.leg_bone_lengths measures on a clip
    written from a simulation."""
    links, offsets = joint_points(dog)
    origin, _ = dog.zero_pose_kinematics()  # link frames are the pelvis's in this pose
    pos = origin[links] + offsets
    out = np.zeros((4, 3))
    for k, chain in enumerate(LEG_CHAINS):
        for b in range(3):
            out[k, b] = np.linalg.norm(pos[JOINTS.index(chain[b + 1])] - pos[JOINTS.index(chain[b])])
    return out


def clip_from_trajectory(
    traj: Trajectory, dog: Morphology, world: int = 0, *, fps: float = FPS, start: float = 0.0
) -> Clip:
    """One world's dog as a clip on the mocap skeleton: the trajectory resampled to `fps`
    [Hz] (Trajectory.resample: point samples, as a motion-capture system takes them), from
    `start` [s] on, in the trajectory's world frame (z up, the start heading +x)."""
    r = traj.resample(fps)
    sel = r.time >= start - 1e-9
    if sel.sum() < 2:
        raise ValueError(f"clip_from_trajectory: fewer than 2 samples after {start} s")
    pos = skeleton_positions(r, dog, world)[sel]
    return Clip(Path(f"<{traj.gait or 'rollout'} world {world}>"), pos, float(fps))


__all__ = ["clip_from_trajectory", "joint_points", "skeleton_positions", "standing_leg_bones"]
