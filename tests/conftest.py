"""Shared fixtures: the dog, its MuJoCo twin, random states; scripts as modules."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest
import warp as wp

import warpquad as wq
from warpquad.constants import JointType

wp.config.log_level = 30  # logging.WARNING: no init banner


ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="session")
def script():
    """Loads a script of the repository (benchmarks/, tools/) as a module: script(relative path)."""

    def load(rel: str):
        spec = importlib.util.spec_from_file_location(Path(rel).stem, ROOT / rel)
        mod = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)
        return mod

    return load


@pytest.fixture(scope="session")
def dog():
    return wq.load_dog()


@pytest.fixture(scope="session")
def mj_model(dog):
    mujoco = pytest.importorskip("mujoco")
    return mujoco.MjModel.from_xml_string(wq.export_mjcf(dog, actuators=False))


def random_states(dog, n, rng, *, speed=5.0, limit_margin=0.95):
    """n random states: joints within limits, every qvel component in [-speed, speed]."""
    q = np.tile(dog.stand_qpos(), (n, 1))
    qd = rng.uniform(-speed, speed, (n, dog.nv))
    for i, t in enumerate(dog.joint_type):
        s = dog.q_start[i]
        if t == JointType.FREE:
            q[:, s : s + 3] += rng.normal(0.0, 0.2, (n, 3))
            qq = rng.normal(size=(n, 4))
            q[:, s + 3 : s + 7] = qq / np.linalg.norm(qq, axis=1, keepdims=True)
        elif t == JointType.BALL:
            ax = rng.normal(size=(n, 3))
            ax /= np.linalg.norm(ax, axis=1, keepdims=True)
            ang = rng.uniform(0.0, limit_margin * dog.joint_limit[i, 1], (n, 1))
            q[:, s] = np.cos(ang[:, 0] / 2)
            q[:, s + 1 : s + 4] = ax * np.sin(ang / 2)
        elif t == JointType.HINGE:
            lo, hi = dog.joint_limit[i]
            mid, half = (lo + hi) / 2, (hi - lo) / 2 * limit_margin
            q[:, s] = rng.uniform(mid - half, mid + half, n)
    return q, qd
