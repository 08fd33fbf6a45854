"""Ground contact: a dropped dog held in its standing pose by PD comes to rest."""

import numpy as np
import pytest

import warpquad as wq
from warpquad.constants import LEG_PREFIXES


def test_drop_and_stand(dog):
    """Dropped 10 cm in the PD-held standing pose: at rest after 3 s with penetration
    < 5 mm, foot slip < 1 mm over the last second, feet the only contacts, no NaN."""
    n = 2
    sim = wq.Simulator(dog, worlds=n)
    q, qd = sim.get_state()
    q[:, 2] += 0.10
    q[1, 0] += 1.0  # a second dog elsewhere: same result expected
    sim.set_state(q, qd)
    sim.set_pd()
    sim.step(2000)
    feet_links = [dog.link_index(f"{leg}_toe") for leg in LEG_PREFIXES]
    before = sim.link_states()["pos"][:, feet_links]
    depth_max = np.zeros(n)
    for _ in range(10):
        sim.step(100)
        c = sim.contact_state()
        depth_max = np.maximum(depth_max, c["depth"].max(axis=1))
    after = sim.link_states()["pos"][:, feet_links]
    q, qd = sim.get_state()
    assert np.all(np.isfinite(q)) and np.all(np.isfinite(qd)) and not sim.diverged.any()
    assert depth_max.max() < 5e-3, depth_max
    slip = np.linalg.norm((after - before)[..., :2], axis=-1)
    assert slip.max() < 1e-3, slip
    c = sim.contact_state()
    touching = c["depth"] > 0
    assert np.all(touching[:, c["feet"]])  # all four feet down
    others = np.delete(touching, c["feet"], axis=1)
    assert not others.any()  # nothing but the feet touches the ground
    assert np.all(np.abs(q[:, 2] - dog.stand_height) < 0.02)
    assert np.max(np.abs(qd)) < 0.05  # at rest
    # total normal force carries the weight
    fz = c["force"][:, :, 2].sum(axis=1)
    assert np.allclose(fz, dog.total_mass * 9.81, rtol=0.02)


def test_friction_cone_respected(dog):
    """A strong sideways push makes feet slide; the tangential force never exceeds mu N."""
    sim = wq.Simulator(dog, worlds=1)
    sim.set_pd()
    sim.step(300)
    sim.add_push("pelvis", [0.0, 600.0, 0.0], start=0.3, duration=0.2)
    sim.add_push("chest", [0.0, 600.0, 0.0], start=0.3, duration=0.2)
    worst = 0.0
    for _ in range(40):
        sim.step(5)
        f = sim.contact_state()["force"][0]
        ft = np.linalg.norm(f[:, :2], axis=1)
        worst = max(worst, float(np.max(ft - dog.friction * f[:, 2])))
    assert worst < 1e-3
    q, _ = sim.get_state()
    assert q[0, 1] > 0.01  # it moved sideways


def test_push_moves_momentum(dog):
    """A push of F for T seconds on a free-floating dog (no gravity) adds F T of momentum."""
    sim = wq.Simulator(dog, worlds=1, contact=False, gravity=(0.0, 0.0, 0.0), integrator="rk4")
    p0, _ = sim.momentum()
    sim.add_push("head", [30.0, -20.0, 10.0], start=0.01, duration=0.2)
    sim.step(300)
    p1, _ = sim.momentum()
    assert np.allclose(p1[0] - p0[0], [6.0, -4.0, 2.0], atol=2e-3)


def _stand(dog, worlds):
    from warpquad import Simulator

    sim = Simulator(dog, worlds=worlds)
    sim.set_pd()
    return sim


def test_a_far_away_step_changes_nothing(dog):
    sim = _stand(dog, 2)
    sim.set_terrain([100.0, 0.0], [0.1, 0.0])  # world 0: a step 100 m ahead; world 1: flat
    q, qd = sim.get_state()
    q[:, 2] += 0.05
    sim.set_state(q, qd)
    sim.step(500)
    q, qd = sim.get_state()
    np.testing.assert_array_equal(q[0], q[1])
    np.testing.assert_array_equal(qd[0], qd[1])


@pytest.mark.parametrize("h", [0.05, -0.05])
def test_standing_on_a_step_level(dog, h):
    # the whole dog past the edge: it stands h higher (or lower), carried by its feet
    sim = _stand(dog, 1)
    sim.set_terrain(-5.0, h)
    q, qd = sim.get_state()
    q[:, 2] += h + 0.02
    sim.set_state(q, qd)
    sim.step(2500)
    q, _ = sim.get_state()
    c = sim.contact_state()
    flat = _stand(dog, 1)
    flat.step(2500)
    assert q[0, 2] - flat.get_state()[0][0, 2] == pytest.approx(h, abs=2e-4)
    assert c["force"][0, :, 2].sum() == pytest.approx(dog.total_mass * 9.81, rel=0.01)
    assert set(np.flatnonzero(c["depth"][0] > 0)) <= set(c["feet"])


def test_the_riser_pushes_back(dog):
    # a 10 cm step just in front of the fore feet; push the dog forward into it: the
    # riser stops the fore feet with horizontal forces while the floor still carries them
    sim = _stand(dog, 1)
    sim.step(300)
    c = sim.contact_state()
    feet = c["feet"]
    pos = sim.link_states()["pos"]
    toe_x = max(pos[0, dog.link_index("lf_toe"), 0], pos[0, dog.link_index("rf_toe"), 0])
    sim.set_terrain(toe_x + 0.03, 0.10)
    sim.add_push("pelvis", [80.0, 0.0, 0.0], start=0.3, duration=1.0)
    fx_min, fz_front = 0.0, 0.0
    for _ in range(40):
        sim.step(10)
        f = sim.contact_state()["force"][0]
        fx_min = min(fx_min, f[feet[:2], 0].sum())
        fz_front = max(fz_front, f[feet[:2], 2].sum())
    assert fx_min < -20.0, "the riser did not push the fore feet back"
    assert fz_front > 50.0, "the fore feet lost the floor"
    q, _ = sim.get_state()
    assert q[0, 0] < toe_x  # the pelvis did not pass through the step
    with pytest.raises(Exception, match="finite"):
        sim.set_terrain(float("nan"), 0.1)
