"""Gait references: the bundled files, clip-derived references, bad files."""

import numpy as np
import pytest
from test_mocap import _synthetic_trot

import warpquad as wq
from warpquad.control.gait import GAITS
from warpquad.mocap import load_clip
from warpquad.reference import build_from_clip, load_reference, write_reference


@pytest.mark.parametrize("gait", GAITS)
def test_bundled_references_load(gait):
    r = load_reference(gait)
    assert r.gait == gait and r.source and r.stride_period > 0 and r.speed > 0
    assert r.footfall_phase[2] == 0.0 and np.all((r.duty_factor > 0) & (r.duty_factor < 1))
    if gait in ("trot", "pace", "canter"):  # from the motion capture
        assert r.foot_path.shape == (4, 20, 3) and "CC BY-NC 4.0" in r.source
        assert np.all(r.foot_path[..., 2] < -0.1)  # feet below the hips, even tucked in swing
        assert np.all(r.foot_path[..., 2].min(axis=1) < -0.3)  # and a leg length down in stance
    assert r.weights == {"w_d": 100.0, "w_v": 5.0, "w_h": 0.5, "w_r": 5.0}


def test_build_write_load_roundtrip(dog, tmp_path):
    clip = load_clip(_synthetic_trot(tmp_path / "c.txt"))
    ref = build_from_clip(clip, "trot", dog)
    path = write_reference(ref, tmp_path / "trot.toml", note="test")
    back = load_reference("trot", path)
    assert back.stride_period == pytest.approx(ref.stride_period, abs=1e-4)
    assert np.allclose(back.foot_path, ref.foot_path, atol=1e-4)
    assert np.allclose(back.footfall_phase, ref.footfall_phase, atol=1e-4)


def test_bad_reference_file(tmp_path):
    f = tmp_path / "r.toml"
    f.write_text(
        '[reference]\ngait = "trot"\nsource = "x"\nspeed = 1.0\nstride_period = 0.5\n'
        "duty_factor = [0.5, 0.5]\nfootfall_phase = [0, 0.5, 0, 0.5]\n"
    )
    with pytest.raises(wq.SceneError, match=r"r\.toml: reference\.duty_factor: must be 4 finite numbers"):
        load_reference("trot", f)
