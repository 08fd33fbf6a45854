"""The command line: demo and the throughput benchmark run end to end (small sizes)."""

import json
import subprocess
import sys

import numpy as np
import pytest

import warpquad as wq
from warpquad.sim.simulator import _mat_to_quat


def _cli(*args):
    r = subprocess.run([sys.executable, "-m", "warpquad", *args], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    return r.stdout


def test_demo_json():
    out = json.loads(_cli("demo", "--worlds", "3", "--seconds", "1.5", "--json"))
    assert out["worlds"] == 3 and out["diverged"] == 0 and out["worlds_with_body_contact"] == 0
    assert out["max_penetration_m"] < 5e-3
    assert out["env_steps_per_s"] > 0 and np.isfinite(out["realtime_factor"])


def test_bench_throughput_smoke(tmp_path):
    pytest.importorskip("mujoco")
    out = json.loads(
        _cli("bench", "throughput", "--worlds", "4", "--seconds", "0.05", "--no-cold", "--json", "--out", str(tmp_path))
    )
    for eng in ("warpquad", "mujoco"):
        for r in out[eng].values():
            assert r["standing_ok"] and r["env_steps_per_s"] > 0
    assert out["ratio_vs_mujoco_per_core"] > 0 and out["flops_per_step"] > 10_000
    assert all(r["env_steps_per_s"] > 0 for r in out["warpquad_controller"].values())
    assert out["controller_overhead"] > 0
    assert out["machine"]["cores"] >= 1 and out["machine"]["warp"]
    saved = json.loads((tmp_path / "throughput.json").read_text())
    assert saved["flops_per_step"] == out["flops_per_step"]
    assert (tmp_path / "throughput.md").read_text().startswith("```")


def test_export_mjcf_roundtrip(tmp_path):
    mujoco = pytest.importorskip("mujoco")
    f = tmp_path / "dog.xml"
    _cli("export-mjcf", "--out", str(f))
    m = mujoco.MjModel.from_xml_path(str(f))
    assert m.nbody == 31 and abs(m.body_mass.sum() - 34.0) < 1e-9


def test_link_quaternions_match_rotations(dog):
    rng = np.random.default_rng(0)
    qs = rng.normal(size=(500, 4))
    qs /= np.linalg.norm(qs, axis=1, keepdims=True)
    qs *= np.where(qs[:, :1] < 0, -1, 1)
    w, x, y, z = qs.T
    R = np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
            np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
            np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
        ],
        -2,
    )
    assert np.allclose(_mat_to_quat(R), qs, atol=1e-9)
    sim = wq.Simulator(dog, worlds=1, threads=1)
    s = sim.link_states()
    assert s["quat"].shape == (1, 30, 4) and np.allclose(s["quat"][0, :, 0], 1.0)


def test_bench_search_smoke(tmp_path):
    out = json.loads(_cli("bench", "search", "--population", "4", "--seconds", "0.3", "--json", "--out", str(tmp_path)))
    assert out["cases_per_s"] > 0 and out["default_search_minutes"] > 0 and out["trials"]["seconds"] == 0.3
    assert json.loads((tmp_path / "search_speed.json").read_text())["population"] == 4
