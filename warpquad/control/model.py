"""Build the controller's view of the dog (ControlModel) from a Morphology."""

from __future__ import annotations

import math

import numpy as np
import warp as wp

from ..constants import LEG_PREFIXES, LEGS
from ..morphology import Morphology
from .kernels import ControlModel


def leg_geometry(dog: Morphology):
    """Per leg: link indices (upper, lower, meta, toe), segment lengths and zero-pose
    forward angles from vertical (thigh, shank, meta, toe->foot centre), knee bend sign."""
    links = np.zeros((4, 4), dtype=np.int32)
    seg_len = np.zeros((4, 4))
    seg_beta = np.zeros((4, 4))
    bend = np.zeros(4)
    for k, pre in enumerate(LEG_PREFIXES):
        idx = [dog.link_index(f"{pre}_{s}") for s in ("upper", "lower", "meta", "toe")]
        links[k] = idx
        foot_geom = dog.geoms[dog.feet[LEGS[k]]]
        offs = [dog.joint_pos[idx[1]], dog.joint_pos[idx[2]], dog.joint_pos[idx[3]], foot_geom.p0]
        for s, o in enumerate(offs):
            seg_len[k, s] = math.hypot(o[0], o[2])
            seg_beta[k, s] = math.atan2(o[0], -o[2])
        # knee ahead of the hip->ankle line (hind legs) or behind it (fore legs)
        ankle = offs[0] + offs[1]
        bend[k] = 1.0 if seg_beta[k, 0] > math.atan2(ankle[0], -ankle[2]) else -1.0
    return links, seg_len, seg_beta, bend


def weight_shares(dog: Morphology) -> tuple[float, float]:
    """(front, rear) static weight carried by the fore and hind feet [kg], standing."""
    origin, com = dog.zero_pose_kinematics()
    x_com = float((com[:, 0] * dog.mass).sum() / dog.total_mass)
    feet_x = {}
    for f in ("LF", "LH"):
        g = dog.geoms[dog.feet[f]]
        feet_x[f] = origin[g.link][0] + g.p0[0]
    a = (x_com - feet_x["LH"]) / (feet_x["LF"] - feet_x["LH"])
    return a * dog.total_mass, (1 - a) * dog.total_mass


def build_control_model(dog: Morphology, foot_contact_index: np.ndarray, device) -> ControlModel:
    """The ControlModel on `device`. foot_contact_index: each foot's contact point (Simulator)."""
    links, seg_len, seg_beta, bend = leg_geometry(dog)
    cm = ControlModel()
    with wp.ScopedDevice(device):
        cm.leg_links = wp.array(links, dtype=int)
        cm.leg_frame = wp.array(
            np.array([dog.link_index(n) for n in ("chest", "chest", "pelvis", "pelvis")], dtype=np.int32), dtype=int
        )
        cm.leg_front = wp.array(np.array([1, 1, 0, 0], dtype=np.int32), dtype=int)
        cm.seg_len = wp.array(seg_len.astype(np.float32), dtype=float)
        cm.seg_beta = wp.array(seg_beta.astype(np.float32), dtype=float)
        cm.bend = wp.array(bend.astype(np.float32), dtype=float)
        cm.foot_cp = wp.array(np.asarray(foot_contact_index, dtype=np.int32), dtype=int)
        cm.foot_radius = float(dog.geoms[dog.feet["LF"]].radius)
        cm.pelvis = dog.link_index("pelvis")
        cm.chest = dog.link_index("chest")
        cm.spine = wp.array(
            np.array([dog.link_index(n) for n in ("spine1", "spine2", "spine3", "spine4", "chest")], dtype=np.int32),
            dtype=int,
        )
        cm.neck = wp.array(
            np.array([dog.link_index(n) for n in ("neck1", "neck2", "neck3", "head")], dtype=np.int32), dtype=int
        )
        cm.tail = wp.array(np.array([dog.link_index(f"tail{i}") for i in range(1, 5)], dtype=np.int32), dtype=int)
        front, rear = weight_shares(dog)
        cm.frame_mass = wp.array(np.array([front, rear], dtype=np.float32), dtype=float)
    return cm
