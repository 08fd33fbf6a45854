"""Blender imports a comparison stage (bpy.ops.wm.usd_import): where a Python with bpy is
available (this one, or the one WARPQUAD_BPY_PYTHON names: bpy 5.0 needs numpy < 2, so it
usually lives in its own environment), tools/blender_check.py imports the stage there and
the numbers are checked against the stage read with pxr; elsewhere the test skips.

Blender 5.0 keeps its scene's frame rate (24 by default) on import and maps the stage's
time codes one to one onto its frames (checked here), so a stage written at --usd-fps F
plays at real speed once the scene's frame rate is F (docs/compare.md)."""

import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from warpquad.compare import compare, write_usd

ROOT = Path(__file__).resolve().parents[1]


def _bpy_python():
    if importlib.util.find_spec("bpy") is not None:
        return sys.executable
    exe = os.environ.get("WARPQUAD_BPY_PYTHON")
    if exe and Path(exe).exists():
        return exe
    pytest.skip("no bpy: pip install bpy (Python 3.11) and set WARPQUAD_BPY_PYTHON to that python")


def test_blender_imports_the_stage(dog, tmp_path):
    exe = _bpy_python()
    pytest.importorskip("pxr")
    from pxr import Usd, UsdGeom

    cmp = compare(dog, "trot", "dog_trot", seconds=4.0, settle=3.0, starts=1)
    path = write_usd(cmp, tmp_path / "cmp.usdc", fps=60)
    tracks = ["Dog_hand_set/pelvis", "RealDog/Hips_sphere", "RealDog/LeftHandSite_sphere"]
    run = subprocess.run(
        [exe, str(ROOT / "tools" / "blender_check.py"), str(path), "--track", *tracks],
        capture_output=True,
        text=True,
        timeout=300,
    )
    line = next((ln for ln in run.stdout.splitlines() if ln.startswith("BLENDER_CHECK ")), None)
    assert line is not None, run.stdout[-2000:] + run.stderr[-2000:]
    got = json.loads(line.split(" ", 1)[1])
    stage = Usd.Stage.Open(str(path))
    assert got["result"] == ["FINISHED"]
    assert (got["frame_start"], got["frame_end"]) == (stage.GetStartTimeCode(), stage.GetEndTimeCode()) == (0, 60)
    # every link of every simulated dog, every joint and bone of the real dog, is an object
    names = [o[0].split(".")[0] for o in got["objects"]]
    for link in dog.link_names:
        assert names.count(link) == len(cmp.labels), link
    real = [o for o in got["objects"] if o[2] == "RealDog"]
    assert len(real) == 27 + 25  # spheres at the joints, capsules on the bones (Hips-Spine has none)
    # the objects move as the stage says, one Blender frame per time code
    prims = {
        "Dog_hand_set/pelvis": "/World/Dog_hand_set/pelvis",
        "RealDog/Hips_sphere": "/World/RealDog/Hips",
        "RealDog/LeftHandSite_sphere": "/World/RealDog/LeftHandSite",
    }
    for spec, prim in prims.items():
        samples = got["tracks"][spec]
        assert samples is not None and len(samples) == 3, spec
        for f, *xyz in samples:
            m = np.array(UsdGeom.XformCache(Usd.TimeCode(f)).GetLocalToWorldTransform(stage.GetPrimAtPath(prim)))
            assert np.allclose(xyz, m[3, :3], atol=1e-4), (spec, f)
        assert samples[-1][1] - samples[0][1] > 0.5, f"{spec} does not move forward"
    print(f"Blender {got['blender']}: scene {got['fps'] / got['fps_base']:g} fps after import, stage 60")
