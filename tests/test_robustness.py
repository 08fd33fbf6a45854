"""Push sweeps (issue 5): heading-frame pushes, a real survival boundary, determinism, CLI."""

import json

import numpy as np
import pytest

from warpquad import Simulator, load_gait
from warpquad.cli import main
from warpquad.errors import WarpquadError
from warpquad.robustness import PUSHES, SweepConfig, grid, run_cases, sweep


def _yawed_sim(dog, yaw):
    sim = Simulator(dog, worlds=1, contact=False, gravity=(0.0, 0.0, 0.0))
    q, qd = sim.get_state()
    q[0, 3:7] = [np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)]
    sim.set_state(q, qd)
    return sim


def test_heading_frame_push_turns_with_the_dog(dog):
    # a dog yawed 90 deg heads +y: a forward push in its heading frame is +y in the world
    a = _yawed_sim(dog, np.pi / 2)
    a.add_push("pelvis", [100.0, 0.0, 0.0], start=0.0, duration=0.05, frame="heading")
    b = _yawed_sim(dog, np.pi / 2)
    b.add_push("pelvis", [0.0, 100.0, 0.0], start=0.0, duration=0.05)
    a.step(60)
    b.step(60)
    np.testing.assert_allclose(a.get_state()[1], b.get_state()[1], atol=1e-4)
    p = a.momentum()[0][0]
    assert p[1] == pytest.approx(100.0 * 0.05, rel=0.02) and abs(p[0]) < 0.05
    with pytest.raises(WarpquadError, match="frame"):
        a.add_push("pelvis", [1.0, 0.0, 0.0], 0.0, 0.1, frame="body")


def test_default_trot_survives_50N_and_not_3000N(dog):
    g = grid(dog, "trot", [50.0, 3000.0], phases=2)
    surv = g["survived"]  # (8 pushes, 2 forces, 2 phases)
    assert surv.shape == (8, 2, 2)
    weak = [PUSHES[k] for k in range(8) if not surv[k, 0].all()]
    assert not weak, f"default trot falls under a 50 N, 0.2 s push: {weak}"
    assert not surv[:, 1].any(), "a 3000 N, 0.2 s push (18 m/s of the whole body) was survived"
    assert g["fallen"][:, 1].all()


def test_sweep_climbs_a_ladder_and_is_deterministic(dog):
    """Each push's result is the largest force up to which every rung of the ladder (tol,
    2 tol, ...) survived: re-run in a fresh batch, every rung up to it survives and the
    next one fails (survival is not monotone in force, so no bisection can promise this)."""
    cfg = SweepConfig(phases=1, max_force=600.0, tol=60.0, forces_per_round=3)
    a = sweep(dog, "trot", config=cfg)
    b = sweep(dog, "trot", config=SweepConfig(**cfg.__dict__))
    assert [p["max_force"] for p in a["pushes"]] == [p["max_force"] for p in b["pushes"]]
    assert len(a["pushes"]) == 8 and a["rounds"] >= 2
    rows = [(k, p) for k, p in enumerate(a["pushes"]) if p["failed_force"] is not None]
    assert rows, "every push survived 600 N"
    ks, fs, want = [], [], []
    for k, p in rows:
        assert p["failed_force"] - p["max_force"] == pytest.approx(cfg.tol)
        assert p["impulse"] == pytest.approx(p["max_force"] * cfg.duration)
        assert p["delta_v"] == pytest.approx(p["impulse"] / dog.total_mass)
        rungs = np.arange(cfg.tol, p["max_force"] + 1e-9, cfg.tol)
        ks += [k] * (len(rungs) + 1)
        fs += [*rungs, p["failed_force"]]
        want += [True] * len(rungs) + [False]
    out = run_cases(dog, "trot", None, np.array(ks), np.zeros(len(ks)), np.array(fs), cfg)
    assert list(out["survived"]) == want


def test_sweep_config_errors():
    with pytest.raises(WarpquadError, match="duration"):
        SweepConfig(duration=0.0).check()
    with pytest.raises(WarpquadError, match="speed_window"):
        SweepConfig(recover=1.0, speed_window=2.0).check()
    with pytest.raises(WarpquadError, match="max_force"):
        SweepConfig(max_force=4.0, tol=5.0).check()


def test_cli_push_json(capsys):
    rc = main(
        [
            "push",
            "--gait",
            "trot",
            "--phases",
            "1",
            "--max-force",
            "300",
            "--tol",
            "150",
            "--forces-per-round",
            "1",
            "--no-compare",
            "--json",
        ]
    )
    assert rc == 0
    out = json.loads(capsys.readouterr().out)
    assert [(p["leg_frame"], p["direction"]) for p in out["pushes"]] == list(PUSHES)
    for p in out["pushes"]:
        assert set(p) >= {"leg_frame", "direction", "max_force", "impulse", "delta_v"}
        assert 0.0 <= p["max_force"] <= 300.0 and np.isfinite(p["delta_v"])


def test_cli_push_bad_params_file(tmp_path, capsys):
    bad = tmp_path / "p.toml"
    bad.write_text("[params]\nspeed = 'fast'\n")
    assert main(["push", "--gait", "trot", "--params", str(bad)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "p.toml" in err[0] and "speed" in err[0]
    assert load_gait("trot").target_speed > 0


def test_step_sweep_finds_a_real_boundary(dog):
    from warpquad.robustness import step_sweep

    r = step_sweep(dog, "trot", heights=[0.001, 0.30], offsets=2)
    assert r["up"]["survived"] == [2, 0], "a 1 mm step must be run over and a 30 cm wall must stop the trot"
    assert r["down"]["survived"][0] == 2
    assert r["up"]["max_height"] == 0.001
    assert r == step_sweep(dog, "trot", heights=[0.001, 0.30], offsets=2)  # deterministic
    with pytest.raises(WarpquadError, match="heights"):
        step_sweep(dog, "trot", heights=[-0.02])


def test_walk_steps_five_cm_up_and_down(dog):
    """The step mechanisms (docs/controller.md, "Steps"): the hand-set walk runs over a 5-cm
    step up and down at (nearly) every position its feet meet the edge. Without step_pitch (the leg frames
    held level while the stance legs hold each frame above its own ground) it stalls
    against the step up."""
    from warpquad.robustness import step_sweep

    g = load_gait("walk")
    r = step_sweep(dog, g, heights=[0.05], offsets=4)
    assert r["up"]["survived"][0] >= 3 and r["down"]["survived"][0] >= 3, r
    level = g.params.default.copy()
    level[g.params.index("step_pitch")] = 0.0
    assert step_sweep(dog, g, level, heights=[0.05], offsets=4)["up"]["survived"][0] <= 1


def test_cli_steps_json(capsys):
    assert main(["steps", "--gait", "walk", "--heights", "0.02", "--offsets", "1", "--no-compare", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    (c,) = out["controllers"]
    assert c["label"] == "hand_set" and c["heights"] == [0.02] and set(c) >= {"up", "down"}


def test_random_pushes_are_seeded_and_judged(dog, tmp_path, capsys):
    """push --random: N pushes of one force in random directions, links and phases; the
    same seed draws the same pushes and gives the same verdicts; a huge force fails all."""
    from warpquad.robustness import random_pushes

    a = random_pushes(dog, "trot", 6, 60.0, seed=3)
    b = random_pushes(dog, "trot", 6, 60.0, seed=3)
    assert a["cases"] == b["cases"] and a["survived_fraction"] == b["survived_fraction"]
    c = random_pushes(dog, "trot", 6, 60.0, seed=4)
    assert [x["direction_deg"] for x in c["cases"]] != [x["direction_deg"] for x in a["cases"]]
    assert {x["link"] for x in a["cases"] + c["cases"]} <= {"pelvis", "spine1", "spine2", "spine3", "spine4", "chest"}
    assert sum(a["by_direction"]["n"]) == 6
    huge = random_pushes(dog, "trot", 4, 3000.0, seed=3)
    assert huge["survived_fraction"] == 0.0
    assert (
        main(
            [
                "push",
                "--gait",
                "trot",
                "--random",
                "4",
                "--force",
                "50",
                "--no-compare",
                "--json",
                "--out",
                str(tmp_path),
            ]
        )
        == 0
    )
    out = json.loads(capsys.readouterr().out)
    assert out[0]["n"] == 4 and out[0]["force_n"] == 50.0 and len(out[0]["cases"]) == 4
    assert (tmp_path / "random_pushes_trot.png").stat().st_size > 0
    assert main(["push", "--gait", "trot", "--force", "50"]) == 2  # --force is for --random
    # other links and one direction: the phases drawn are the same as the default's
    h = random_pushes(dog, "trot", 6, 60.0, seed=3, links=["head", "lf_upper"], direction_deg=450.0)
    assert {x["link"] for x in h["cases"]} <= {"head", "lf_upper"} and h["links"] == ["head", "lf_upper"]
    assert all(x["direction_deg"] == 90.0 for x in h["cases"]) and h["direction_deg"] == 90.0
    assert [x["phase"] for x in h["cases"]] == [x["phase"] for x in a["cases"]]
    assert h["by_direction"]["n"][4] == 6  # the 90-112.5 degree bin
    assert main(["push", "--gait", "trot", "--link", "chest"]) == 2  # --link is for --random


def test_crossover_guard_keeps_the_far_hind_foot_from_crossing_under(dog):
    # a 150-N push from the right at the pelvis, held 0.2 s from the start of a trot cycle:
    # unguarded, the velocity feedback sends the right hind foot far across under the body
    # (landing on the left of the left hind one) and the dog falls within 2 s; with the
    # guard no hind foot stands more than CROSS_MARGIN (plus what the body's roll and yaw
    # add after landing) past the pelvis's midline, and the dog recovers
    from warpquad.control.kernels import CROSS_MARGIN
    from warpquad.robustness import push_start
    from warpquad.rollout import rollout

    g = load_gait("trot")
    P = np.tile(g.params.default, (2, 1))
    P[:, g.params.index("cross_guard")] = [0.0, 1.0]
    # at the trot's earlier cadence (0.4045-s strides), where the unguarded trot does
    # cross and fall: at the hand-set's 0.315 s its quicker steps catch this push unguarded
    P[:, g.params.index("stride_period")] = 0.4045
    t0 = float(push_start(g, P[0], 0.0, 4.0))
    push = dict(link=dog.link_index("pelvis"), force=(0.0, 150.0, 0.0), start=t0, duration=0.2, frame="heading")
    tr = rollout(dog, g, seconds=t0 + 2.5, params=P, worlds=2, seed=None, pushes=[push], record_hz=100)
    pel, q = tr.body("pelvis")
    w, x, y, z = np.moveaxis(q, -1, 0)
    yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    lateral = np.stack([-np.sin(yaw), np.cos(yaw)], -1)  # (T, W, 2)
    k = (tr.time > t0) & (tr.time < t0 + 1.2)
    crossing = []
    for name, side, leg in (("lh_toe", 1.0, 2), ("rh_toe", -1.0, 3)):
        off = np.einsum("twi,twi->tw", tr.body(name)[0][..., :2] - pel[..., :2], lateral) * side
        standing = tr.foot_contact[:, :, leg] & k[:, None]
        crossing.append(np.where(standing, -off, -np.inf).max(axis=0))
    crossing = np.max(crossing, axis=0)  # (W,) [m] furthest a standing hind foot crossed
    assert crossing[0] > 0.2 and tr.fallen[0], f"unguarded: crossed {crossing[0]:.2f} m, fell {tr.fallen[0]}"
    assert crossing[1] < CROSS_MARGIN + 0.05 and not tr.fallen[1], f"guarded: crossed {crossing[1]:.2f} m"
