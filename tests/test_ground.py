"""Firm ground: the implicit contact against MuJoCo and against the physics it must obey
(a block on an incline, a sliding block, rest without chatter, impacts without energy
gained, the friction cone)."""

from pathlib import Path

import numpy as np
import pytest

import warpquad as wq
from warpquad.morphology import load_morphology
from warpquad.sim import kernels as K

SLED = Path(__file__).parent / "data" / "sled.toml"
G = 9.81


@pytest.fixture(scope="module")
def sled():
    return load_morphology(SLED)


def _settle_time(z, tol=1e-3, dt=1e-3):
    """Time [s] after which z stays within tol [m] of its final value."""
    out = np.flatnonzero(np.abs(z - z[-1]) > tol)
    return (out[-1] + 1) * dt if out.size else 0.0


def test_drop_matches_mujoco(dog):
    """The dog dropped 10 cm and held by joint PD: same rest height, penetration and
    settling time as MuJoCo on the exported model (its hardest recommended contact,
    solref (2 dt, 1), which export_mjcf writes)."""
    mujoco = pytest.importorskip("mujoco")
    m = mujoco.MjModel.from_xml_string(wq.export_mjcf(dog, actuators=True))
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    d.qpos[2] += 0.10
    z_mj = []
    for _ in range(2500):
        mujoco.mj_step(m, d)  # ctrl 0: the position actuators hold the standing pose
        z_mj.append(d.qpos[2])
    pen_mj = max(-c.dist for c in d.contact[: d.ncon])
    sim = wq.Simulator(dog, worlds=1)
    q, qd = sim.get_state()
    q[:, 2] += 0.10
    sim.set_state(q, qd)
    sim.set_pd()
    z = []
    for _ in range(2500):
        sim.step(1)
        z.append(sim.get_state()[0][0, 2])
    pen = sim.contact_state()["depth"].max()
    z_mj, z = np.array(z_mj), np.array(z)
    assert z[-1] == pytest.approx(z_mj[-1], abs=3e-4)  # rest pelvis height [m]
    assert pen < 2e-3 and pen == pytest.approx(pen_mj, abs=1e-4)  # rest penetration [m]
    assert _settle_time(z) == pytest.approx(_settle_time(z_mj), rel=0.2)


@pytest.mark.parametrize("deg,slides", [(44.0, False), (46.0, True)])
def test_block_on_an_incline(sled, deg, slides):
    """mu = 1: a block stays put on a 44 degree slope and slides down a 46 degree one at
    g (sin - mu cos). The slope is the ground with gravity tilted by the angle."""
    th = np.radians(deg)
    sim = wq.Simulator(sled, worlds=1, gravity=(G * np.sin(th), 0.0, -G * np.cos(th)))
    sim.step(300)
    x0 = sim.get_state()[0][0, 0]
    sim.step(1000)
    q, qd = sim.get_state()
    if not slides:
        assert abs(q[0, 0] - x0) < 1e-6 and abs(qd[0, 0]) < 1e-5
    else:
        a = G * (np.sin(th) - np.cos(th))
        assert qd[0, 0] == pytest.approx(a * 1.3, rel=0.03)  # sliding since the start


def test_sliding_block_decelerates_at_mu_g(sled):
    sim = wq.Simulator(sled, worlds=1)
    q, qd = sim.get_state()
    qd[0, 0] = 3.0
    sim.set_state(q, qd)
    t, v = [], []
    for k in range(25):
        sim.step(10)
        t.append((k + 1) * 0.01)
        v.append(sim.get_state()[1][0, 0])
    decel = -np.polyfit(t[3:], v[3:], 1)[0]
    assert decel == pytest.approx(1.0 * G, rel=0.02)
    f = sim.contact_state()["force"][0]
    assert np.linalg.norm(f[:, :2], axis=1).sum() == pytest.approx(f[:, 2].sum(), rel=0.02)  # mu N


def test_rest_without_chatter(dog):
    """Standing under PD for 10 s: after 1 s the feet never leave the ground nor change
    their contact, the depth stays put to 10 um and nothing moves."""
    sim = wq.Simulator(dog, worlds=1)
    sim.set_pd()
    sim.step(1000)
    depths, contacts, speeds = [], [], []
    for _ in range(900):
        sim.step(10)
        c = sim.contact_state()
        depths.append(c["depth"][0, c["feet"]])
        contacts.append(c["depth"][0] > 0)
        speeds.append(np.abs(sim.get_state()[1]).max())
    depths, contacts = np.array(depths), np.array(contacts)
    assert np.all(contacts == contacts[0]) and contacts[0][c["feet"]].all()
    assert np.ptp(depths, axis=0).max() < 1e-5
    assert depths.max() < 2e-3  # rest penetration <= 2 mm
    assert max(speeds) < 0.02


def test_impacts_gain_no_energy(sled):
    """A tumbling block dropped 30 cm: its energy never rises above where it started."""
    sim = wq.Simulator(sled, worlds=1)
    q, qd = sim.get_state()
    q[0, 2] += 0.30
    qd[0, :3] = [0.8, 0.3, 0.0]
    qd[0, 3:] = [2.0, 6.0, -1.0]  # body-frame angular velocity [rad/s]
    sim.set_state(q, qd)
    ke, pe = sim.energy()
    e0 = float(ke[0] + pe[0])
    worst = -np.inf
    impacts = 0
    for _ in range(1500):
        sim.step(1)
        ke, pe = sim.energy()
        worst = max(worst, float(ke[0] + pe[0]) - e0)
        impacts += int((sim.contact_state()["depth"][0] > 0).any())
    assert impacts > 0
    assert worst < 1e-3 * e0


def test_friction_cone_holds_while_sliding(sled):
    """A block pushed sideways hard enough to slide: the recorded friction never leaves
    the cone by more than the solver's tolerance (CONE_TOLERANCE + FORCE_FLOOR)."""
    sim = wq.Simulator(sled, worlds=1)
    sim.step(200)
    sim.add_push("sled", [0.0, 80.0, 0.0], start=0.25, duration=0.3)  # 2 x mu m g
    worst = 0.0
    for _ in range(500):
        sim.step(1)
        f = sim.contact_state()["force"][0]
        ft = np.linalg.norm(f[:, :2], axis=1)
        worst = max(worst, float(np.max(ft - ((1.0 + K.CONE_TOLERANCE) * f[:, 2] + K.FORCE_FLOOR))))
    assert worst <= 0.0
    assert sim.get_state()[0][0, 1] > 0.05  # it slid
