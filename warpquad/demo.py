"""The drop test behind `warpquad demo`: a batch of dogs dropped onto the ground and held
standing by joint PD, with what a user wants to know about it (did they stand, how deep
the feet sank, whether they slid, how fast it ran)."""

from __future__ import annotations

import time

import numpy as np

from .constants import LEG_PREFIXES
from .morphology import Morphology
from .sim.simulator import Simulator


def drop_test(
    dog: Morphology,
    *,
    worlds: int = 64,
    seconds: float = 3.0,
    drop: float = 0.10,
    seed: int = 0,
    threads: int | None = None,
    device: str = "cpu",
    progress=None,
) -> dict:
    """Drop `worlds` dogs from `drop` [m] above their standing height, side by side 1 m
    apart with a small random tilt each, and hold the standing pose by PD for `seconds`.

    Args:
        progress: callback(t [s], mean pelvis height [m], diverged worlds), about 10 times.

    Returns:
        worlds, seconds, pelvis_height_mean_m, stand_height_m, max_penetration_m (at the
        end), foot_slip_last_second_m (largest horizontal foot travel over the last
        second), max_speed_end [m/s or rad/s], worlds_with_body_contact, diverged, wall_s,
        env_steps_per_s, realtime_factor, threads, device, standing (all dogs up).
    """
    sim = Simulator(dog, worlds=worlds, threads=threads, device=device)
    try:
        q, qd = sim.get_state()
        rng = np.random.default_rng(seed)
        q[:, 2] += drop
        q[:, 0] = np.arange(worlds) * 1.0  # side by side, 1 m apart
        # a small random tilt of each dog so the batch is not 1 copy N times
        tilt = rng.uniform(-0.05, 0.05, (worlds, 2))
        q[:, 3:7] = np.column_stack([np.ones(worlds), tilt[:, 0] / 2, tilt[:, 1] / 2, np.zeros(worlds)])
        sim.set_state(q, qd)
        sim.set_pd()
        steps = int(round(seconds / sim.dt))
        chunk = max(1, steps // 10)
        feet = [dog.link_index(f"{pre}_toe") for pre in LEG_PREFIXES]
        one_second = int(round(1.0 / sim.dt))
        t0 = time.perf_counter()
        done = 0
        last_feet = None
        while done < steps:
            n = min(chunk, steps - done)
            if steps - done - n < one_second <= steps - done:
                last_feet = sim.link_states()["pos"][:, feet]
            sim.step(n)
            done += n
            if progress is not None:
                q, _ = sim.get_state()
                progress(done * sim.dt, float(q[:, 2].mean()), int(sim.diverged.sum()))
        wall = time.perf_counter() - t0
        q, qd = sim.get_state()
        c = sim.contact_state()
        pos = sim.link_states()["pos"][:, feet]
        slip = (
            float(np.linalg.norm((pos - last_feet)[..., :2], axis=-1).max()) if last_feet is not None else float("nan")
        )
        touching = c["depth"] > 0
        body_contacts = int(np.delete(touching, c["feet"], axis=1).any(axis=1).sum())
        diverged = int(sim.diverged.sum())
        return {
            "worlds": worlds,
            "seconds": seconds,
            "pelvis_height_mean_m": float(q[:, 2].mean()),
            "stand_height_m": dog.stand_height,
            "max_penetration_m": float(c["depth"].max()),
            "foot_slip_last_second_m": slip,
            "max_speed_end": float(np.abs(qd).max()),
            "worlds_with_body_contact": body_contacts,
            "diverged": diverged,
            "standing": diverged == 0 and body_contacts == 0,
            "wall_s": wall,
            "env_steps_per_s": worlds * steps / wall,
            "realtime_factor": worlds * seconds / wall,
            "threads": sim.threads,
            "device": str(sim.device),
        }
    finally:
        sim.close()
