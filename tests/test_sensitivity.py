"""emcee sensitivity: runs, reports mixing honestly, resumes (and extends) to the same chain."""

import json

import numpy as np
import pytest

import warpquad as wq
from warpquad.evaluate import TrialConfig
from warpquad.sensitivity import run_sensitivity


def test_sensitivity_report_and_resume(dog, tmp_path):
    pytest.importorskip("emcee")
    pytest.importorskip("h5py")
    g = wq.load_gait("pace")
    trials = TrialConfig(starts=1, pushes=0, seconds=0.6, speed_window=0.2, speed_tol=0.9)
    kw = dict(steps=12, trials=trials, seed=3, threads=2)
    a = run_sensitivity(dog, g, g.params.default, out_dir=tmp_path / "a", **kw)
    assert len(a["parameters"]) == int(g.params.free.sum())
    spreads = [p["spread"] for p in a["parameters"]]
    assert spreads == sorted(spreads) and all(np.isfinite(spreads))
    assert len(a["matters_most"]) == 5 and a["correlations"]
    m = a["mixing"]
    assert m["mixed"] is False and "NOT MIXED" in m["verdict"]  # 12 steps cannot mix
    for f in ("sensitivity.json", "sensitivity.md", "sensitivity.png", "chain.h5"):
        assert (tmp_path / "a" / f).stat().st_size > 0
    assert json.loads((tmp_path / "a" / "sensitivity.json").read_text())["steps"] == 12
    assert "NOT MIXED" in (tmp_path / "a" / "sensitivity.md").read_text()
    # 6 steps, then resume to 12: the same chain as 12 straight
    run_sensitivity(dog, g, g.params.default, out_dir=tmp_path / "b", **dict(kw, steps=6))
    b = run_sensitivity(dog, g, g.params.default, out_dir=tmp_path / "b", resume=True, **kw)
    assert [p["mean"] for p in a["parameters"]] == [p["mean"] for p in b["parameters"]]


def test_autocorrelation_ignores_walkers_that_never_moved():
    """At a low acceptance some walkers have not accepted a move yet; they must not make
    every parameter's estimate NaN (emcee's mean autocorrelation function over walkers).
    A parameter in which no two walkers moved has no estimate (inf)."""
    import numpy as np

    from warpquad.sensitivity import autocorrelation

    rng = np.random.default_rng(0)
    chain = rng.normal(size=(200, 8, 3)).cumsum(axis=0) * 0.1
    chain[:, 0, :] = 1.0  # a walker that never moved
    chain[:, :, 2] = 0.5  # a parameter no walker moved in
    chain[:, 3, 2] = np.linspace(0.0, 1.0, 200)  # ... but one
    tau = autocorrelation(chain)
    assert np.all(np.isfinite(tau[:2])) and np.all(tau[:2] > 1.0)
    assert tau[2] == np.inf
    assert autocorrelation(chain[:5]) is None  # too short for an estimate


def test_sensitivity_subset_holds_the_rest(dog, tmp_path):
    """free: only the named parameters move (every walker, every step); the others stay
    at the start point, and the report names what was sampled."""
    pytest.importorskip("emcee")
    pytest.importorskip("h5py")
    import h5py

    g = wq.load_gait("trot")
    trials = TrialConfig(starts=1, pushes=0, seconds=0.4, speed_window=0.2, speed_tol=0.9)
    res = run_sensitivity(
        dog, g, g.params.default, steps=8, trials=trials, seed=1, threads=1, free=["lf_kp", "sfp"], out_dir=tmp_path
    )
    assert res["walkers"] == 6 and sorted(res["sampled"]) == ["lf_kp", "sfp"]
    assert res["held"] == int(g.params.free.sum()) - 2
    assert sorted(p["name"] for p in res["parameters"]) == ["lf_kp", "sfp"]
    with h5py.File(tmp_path / "chain.h5") as f:
        chain = f["mcmc"]["chain"][:]
    assert chain.shape == (8, 6, 2) and np.ptp(chain, axis=(0, 1)).min() > 0  # both moved
    settings = json.loads((tmp_path / "settings.json").read_text())
    assert settings["sampled"] == ["lf_kp", "sfp"]
    assert "2 parameters" in (tmp_path / "sensitivity.md").read_text()


def test_sensitivity_de_moves_resume_and_refuse_a_change(dog, tmp_path):
    """moves="de": emcee's differential-evolution mixture samples the same target; a chain
    resumes to the one run straight, its report names the moves, and resuming it with the
    stretch move is refused (one line naming the setting); an unknown move is refused."""
    pytest.importorskip("emcee")
    pytest.importorskip("h5py")
    g = wq.load_gait("trot")
    trials = TrialConfig(starts=1, pushes=0, seconds=0.4, speed_window=0.2, speed_tol=0.9)
    kw = dict(trials=trials, seed=2, threads=1, free=["lf_kp", "sfp"], moves="de")
    a = run_sensitivity(dog, g, g.params.default, steps=8, out_dir=tmp_path / "a", **kw)
    run_sensitivity(dog, g, g.params.default, steps=4, out_dir=tmp_path / "b", **kw)
    b = run_sensitivity(dog, g, g.params.default, steps=8, out_dir=tmp_path / "b", resume=True, **kw)
    assert [p["mean"] for p in a["parameters"]] == [p["mean"] for p in b["parameters"]]
    assert a["moves"] == "de" and "differential-evolution" in (tmp_path / "a" / "sensitivity.md").read_text()
    stretch = run_sensitivity(dog, g, g.params.default, steps=8, out_dir=tmp_path / "c", **dict(kw, moves="stretch"))
    assert [p["mean"] for p in stretch["parameters"]] != [p["mean"] for p in a["parameters"]]
    with pytest.raises(wq.WarpquadError, match="moves was 'de', now 'stretch'"):
        run_sensitivity(
            dog, g, g.params.default, steps=12, out_dir=tmp_path / "b", resume=True, **dict(kw, moves="stretch")
        )
    with pytest.raises(wq.WarpquadError, match="--moves"):
        run_sensitivity(dog, g, g.params.default, steps=2, **dict(kw, moves="walk"))
