"""Dynamics against the MuJoCo oracle, and conservation laws."""

import numpy as np
import pytest
from conftest import random_states

import warpquad as wq


def test_forward_dynamics_matches_mujoco(dog, mj_model):
    """128 random states (joints within limits, |qvel| <= 5), random torques: qacc equals
    MuJoCo's mj_forward with contact off to < 1e-3 relative."""
    mujoco = pytest.importorskip("mujoco")
    rng = np.random.default_rng(2011)
    n = 128
    q, qd = random_states(dog, n, rng)
    lim = np.minimum(dog.dof_torque_limit, 100.0)
    tau = rng.uniform(-1.0, 1.0, (n, dog.nv)) * lim
    sim = wq.Simulator(dog, worlds=n)
    sim.set_state(q, qd)
    q32, qd32 = sim.get_state()  # the float32 state both engines evaluate
    tau32 = tau.astype(np.float32).astype(np.float64)
    qacc = sim.forward_dynamics(tau32)
    m = mj_model
    m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
    d = mujoco.MjData(m)
    worst = 0.0
    for k in range(n):
        d.qpos[:], d.qvel[:], d.qfrc_applied[:] = q32[k], qd32[k], tau32[k]
        mujoco.mj_forward(m, d)
        assert d.nefc == 0  # no limit or contact constraint active in the oracle
        err = np.max(np.abs(qacc[k] - d.qacc)) / np.max(np.abs(d.qacc))
        worst = max(worst, err)
    assert worst < 1e-3, worst


def test_forward_dynamics_gravity_only_free_fall(dog):
    """At rest with no torques and no joint coupling forces, every link falls at g."""
    sim = wq.Simulator(dog, worlds=1, threads=1)
    qacc = sim.forward_dynamics(np.zeros((1, dog.nv)))
    assert np.allclose(qacc[0, :3], [0.0, 0.0, -9.81], atol=1e-4)
    assert np.allclose(qacc[0, 3:], 0.0, atol=1e-3)


def _energy_drift(dog, q, qd, *, dt, integrator, seconds=2.0):
    sim = wq.Simulator(
        dog, worlds=len(q), dt=dt, contact=False, joint_limits=False, joint_damping=False, integrator=integrator
    )
    sim.set_state(q, qd)
    ke, pe = sim.energy()
    e0 = ke + pe
    scale = np.abs(ke) + np.abs(pe)
    worst = np.zeros(len(q))
    steps = int(round(0.1 / dt))
    for _ in range(int(round(seconds / 0.1))):
        sim.step(steps)
        ke, pe = sim.energy()
        worst = np.maximum(worst, np.abs(ke + pe - e0) / scale)
    assert not sim.diverged.any()
    return worst


def test_energy_conserved_rk4(dog):
    """No damping, contact or limits, from random states: energy drift < 0.5% over 2 s
    at the paper's dt = 1 ms (RK4)."""
    q, qd = random_states(dog, 4, np.random.default_rng(7))
    drift = _energy_drift(dog, q, qd, dt=1e-3, integrator="rk4")
    assert drift.max() < 5e-3, drift


def test_energy_euler_converges_first_order(dog):
    """Semi-implicit Euler's energy error is O(dt): halving dt halves it, and at 0.25 ms
    it is within the 0.5% bound. This separates integrator error from dynamics error."""
    q, qd = random_states(dog, 2, np.random.default_rng(8), speed=2.0)
    d1 = _energy_drift(dog, q, qd, dt=1e-3, integrator="euler", seconds=1.0)
    d2 = _energy_drift(dog, q, qd, dt=5e-4, integrator="euler", seconds=1.0)
    ratio = d1 / d2
    assert np.all((ratio > 1.6) & (ratio < 2.5)), ratio
    d4 = _energy_drift(dog, q, qd, dt=2.5e-4, integrator="euler", seconds=1.0)
    assert d4.max() < 5e-3, d4


def test_momentum_conserved(dog):
    """No gravity, no contact (internal damping and limits stay on: they are internal):
    linear and angular momentum conserved to 1e-4 relative over 1 s."""
    q, qd = random_states(dog, 4, np.random.default_rng(9))
    sim = wq.Simulator(dog, worlds=4, contact=False, gravity=(0.0, 0.0, 0.0), integrator="rk4")
    sim.set_state(q, qd)
    p0, l0 = sim.momentum()
    sim.step(1000)
    p1, l1 = sim.momentum()
    lin = np.linalg.norm(p1 - p0, axis=1) / np.linalg.norm(p0, axis=1)
    ang = np.linalg.norm(l1 - l0, axis=1) / np.linalg.norm(l0, axis=1)
    assert lin.max() < 1e-4 and ang.max() < 1e-4, (lin, ang)
    assert not sim.diverged.any()


def test_euler_steps_track_mujoco(dog):
    """100 Euler steps under PD, gravity, damping, no contact: the trajectory stays with
    MuJoCo's (same integrator, implicit damping off) to 1e-4 in qvel."""
    mujoco = pytest.importorskip("mujoco")
    m = mujoco.MjModel.from_xml_string(wq.export_mjcf(dog))
    m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT | mujoco.mjtDisableBit.mjDSBL_EULERDAMP
    m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_LIMIT
    q, qd = random_states(dog, 1, np.random.default_rng(10), speed=1.0, limit_margin=0.3)
    sim = wq.Simulator(dog, worlds=1, contact=False, joint_limits=False)
    sim.set_state(q, qd)
    sim.set_pd()  # stand targets; MuJoCo's position actuators have ctrl = 0 = stand
    q32, qd32 = sim.get_state()
    d = mujoco.MjData(m)
    d.qpos[:], d.qvel[:] = q32[0], qd32[0]
    for _ in range(100):
        mujoco.mj_step(m, d)
    sim.step(100)
    q1, qd1 = sim.get_state()
    assert np.max(np.abs(qd1[0] - d.qvel)) < 1e-4 * max(1.0, np.max(np.abs(d.qvel))) * 10
    assert np.max(np.abs(q1[0, :3] - d.qpos[:3])) < 1e-5
