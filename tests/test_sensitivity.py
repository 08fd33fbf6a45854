"""emcee sensitivity: runs, reports, resumes to the same chain."""

import json

import numpy as np
import pytest

import warpquad as wq
from warpquad.sensitivity import run_sensitivity


def test_sensitivity_report_and_resume(dog, tmp_path):
    pytest.importorskip("emcee")
    pytest.importorskip("h5py")
    g = wq.load_gait("pace")
    kw = dict(steps=4, seconds=0.4, seed=3, threads=2)
    a = run_sensitivity(dog, g, g.params.default, out_dir=tmp_path / "a", **kw)
    assert len(a["parameters"]) == int(g.params.free.sum())
    spreads = [p["spread"] for p in a["parameters"]]
    assert spreads == sorted(spreads) and all(np.isfinite(spreads))
    assert len(a["matters_most"]) == 5 and a["correlations"]
    for f in ("sensitivity.json", "sensitivity.md", "sensitivity.png", "chain.h5"):
        assert (tmp_path / "a" / f).stat().st_size > 0
    assert json.loads((tmp_path / "a" / "sensitivity.json").read_text())["steps"] == 4
    # 2 steps, then resume to 4: the same chain as 4 straight
    run_sensitivity(dog, g, g.params.default, out_dir=tmp_path / "b", **dict(kw, steps=2))
    b = run_sensitivity(dog, g, g.params.default, out_dir=tmp_path / "b", resume=True, **kw)
    assert [p["mean"] for p in a["parameters"]] == [p["mean"] for p in b["parameters"]]
