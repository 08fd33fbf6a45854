"""The dog's build: counts, mass, heights, inertias, and its MJCF twin in MuJoCo."""

import numpy as np
import pytest

import warpquad as wq
from warpquad.constants import LEG_PREFIXES, JointType


def test_link_counts_and_order(dog):
    names = dog.link_names
    assert len(names) == 30
    assert names[0] == "pelvis" and dog.joint_type[0] == JointType.FREE
    spine = ["pelvis", "spine1", "spine2", "spine3", "spine4", "chest"]
    assert all(n in names for n in spine)
    for leg in LEG_PREFIXES:
        chain = [f"{leg}_{s}" for s in ("upper", "lower", "meta", "toe")]
        idx = [dog.link_index(n) for n in chain]
        assert [dog.parent[i] for i in idx[1:]] == idx[:-1]
        root = "chest" if leg.endswith("f") else "pelvis"
        assert dog.parent[idx[0]] == dog.link_index(root)
    assert sum(n.startswith("tail") for n in names) == 4
    assert sum(n.startswith("neck") or n == "head" for n in names) == 4
    # depth-first preorder: every parent precedes its children
    assert all(dog.parent[i] < i for i in range(1, 30))


def test_dofs_mass_heights(dog):
    internal = dog.nv - 6
    assert 60 <= internal <= 70
    assert dog.total_mass == pytest.approx(34.0, abs=1e-9)
    origin, _ = dog.zero_pose_kinematics()
    assert dog.stand_height == pytest.approx(0.45, abs=0.005)  # hip (rear leg frame) height
    chest = origin[dog.link_index("chest")][2] + dog.stand_height
    assert chest == pytest.approx(0.47, abs=0.005)  # shoulder (front leg frame) height


def test_inertias_physical(dog):
    for i in range(dog.nlinks):
        ev = np.linalg.eigvalsh(dog.inertia[i])
        assert np.all(ev > 0)
        a, b, c = np.sort(ev)
        assert a + b >= c * (1 - 1e-9)  # triangle inequality of principal moments


def test_joint_types(dog):
    names = dog.link_names
    for n in ("lf_upper", "rh_upper", "spine3", "neck1", "tail2"):
        assert dog.joint_type[names.index(n)] == JointType.BALL
    for n in ("lf_lower", "lf_meta", "lh_toe"):
        assert dog.joint_type[names.index(n)] == JointType.HINGE
    assert np.all(dog.dof_torque_limit[6:] > 0) and np.all(dog.dof_armature[6:] > 0)


def test_mjcf_matches_model(dog):
    mujoco = pytest.importorskip("mujoco")
    m = mujoco.MjModel.from_xml_string(wq.export_mjcf(dog))
    assert (m.nq, m.nv, m.nbody - 1) == (dog.nq, dog.nv, dog.nlinks)
    assert [m.body(i + 1).name for i in range(dog.nlinks)] == dog.link_names
    assert m.nu == sum(3 if t == JointType.BALL else 1 for t in dog.joint_type[1:])
    assert np.allclose(m.body_mass[1:], dog.mass)
    for i in range(dog.nlinks):
        # MuJoCo stores principal moments; compare the spectra
        assert np.allclose(np.sort(m.body_inertia[i + 1]), np.sort(np.linalg.eigvalsh(dog.inertia[i])), rtol=1e-6)
        assert np.allclose(m.body_ipos[i + 1], dog.com[i], atol=1e-9)
    for i in range(1, dog.nlinks):
        j = m.body_jntadr[i + 1]
        assert m.jnt_qposadr[j] == dog.q_start[i] and m.jnt_dofadr[j] == dog.dof_start[i]
    assert np.allclose(m.dof_armature, dog.dof_armature)
    assert np.allclose(m.dof_damping, dog.dof_damping)
    assert np.allclose(m.key_qpos[0], dog.stand_qpos())
