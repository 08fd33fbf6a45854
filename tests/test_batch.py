"""Batch semantics: diverged worlds are flagged and isolated; results are bit-identical."""

import numpy as np
import pytest
from conftest import random_states

import warpquad as wq


def _run(dog, q, qd, tau, *, threads, steps=300):
    sim = wq.Simulator(dog, worlds=len(q), threads=threads)
    sim.set_state(q, qd)
    sim.set_pd()
    sim.step(steps, tau=tau)
    out = sim.get_state()
    flags = sim.diverged
    sim.close()
    return out, flags


@pytest.fixture(scope="module")
def inputs(dog):
    rng = np.random.default_rng(42)
    q, qd = random_states(dog, 6, rng, speed=0.5, limit_margin=0.2)
    q[:, 2] = dog.stand_height + 0.05
    tau = rng.uniform(-5.0, 5.0, (6, dog.nv))
    tau[:, :6] = 0.0
    return q, qd, tau


def test_diverging_world_is_flagged_and_isolated(dog, inputs):
    q, qd, tau = inputs
    (q_ref, qd_ref), flags = _run(dog, q, qd, tau, threads=2)
    assert not flags.any()
    bad_tau = tau.copy()
    bad_tau[3, :6] = 1e30  # an absurd force on world 3's root
    (q_bad, qd_bad), flags = _run(dog, q, qd, bad_tau, threads=2)
    assert flags.tolist() == [False, False, False, True, False, False]
    assert np.all(np.isfinite(q_bad[3])) and np.all(np.isfinite(qd_bad[3]))  # frozen, not NaN
    keep = [0, 1, 2, 4, 5]
    assert np.array_equal(q_bad[keep], q_ref[keep])
    assert np.array_equal(qd_bad[keep], qd_ref[keep])


def test_bit_identical_across_threads_and_runs(dog, inputs):
    q, qd, tau = inputs
    (a, ad), _ = _run(dog, q, qd, tau, threads=1)
    (b, bd), _ = _run(dog, q, qd, tau, threads=2)
    (c, cd), _ = _run(dog, q, qd, tau, threads=2)
    assert np.array_equal(a, b) and np.array_equal(ad, bd)
    assert np.array_equal(b, c) and np.array_equal(bd, cd)


def test_steps_split_equals_one_call(dog, inputs):
    """step(300) and step(100) x 3 give the same state: no hidden per-call state."""
    q, qd, tau = inputs
    sim = wq.Simulator(dog, worlds=len(q), threads=1)
    sim.set_state(q, qd)
    sim.set_pd()
    for _ in range(3):
        sim.step(100, tau=tau)
    a, ad = sim.get_state()
    (b, bd), _ = _run(dog, q, qd, tau, threads=1)
    assert np.array_equal(a, b) and np.array_equal(ad, bd)
