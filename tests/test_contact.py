"""Ground contact: a dropped dog held in its standing pose by PD comes to rest."""

import numpy as np

import warpquad as wq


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
    feet_links = [dog.link_index(f"{leg}_toe") for leg in ("lf", "rf", "lh", "rh")]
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
