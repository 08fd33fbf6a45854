"""Bad scene files and bad arrays give one clear line naming file, key and problem."""

import re
import subprocess
import sys

import numpy as np
import pytest

import warpquad as wq
from warpquad.resources import scenes_dir

TEXT = (scenes_dir() / "dog.toml").read_text()


def _edit(old, new, count=1):
    assert old in TEXT, old
    return TEXT.replace(old, new, count)


CASES = {
    "negative_mass": (_edit("mass = 4.0", "mass = -4.0"), r"link\[0\] 'pelvis'\.mass: must be > 0"),
    "zero_mass": (_edit("mass = 0.8", "mass = 0"), r"'neck1'\.mass: must be > 0"),
    "unknown_parent": (_edit('parent = "spine1"', 'parent = "spine9"'), r"'spine2'\.parent: unknown link 'spine9'"),
    "cycle": (
        _edit('name = "spine1"\nparent = "pelvis"', 'name = "spine1"\nparent = "chest"'),
        r"parent: forms a cycle",
    ),
    "bad_joint": (_edit('joint = "hinge"', 'joint = "slider"'), r"'lf_lower'\.joint: unknown joint type 'slider'"),
    "missing_key": (_edit("mass = 0.6\n", ""), r"'lf_lower'\.mass: missing"),
    "unknown_key": (_edit("mass = 4.0", "mass = 4.0\ncolour = 3"), r"'pelvis'\.colour: unknown key"),
    "bad_range": (_edit("range = [-1.5, 0.6]", "range = [0.6, -1.5]"), r"'lf_lower'\.range: needs lo < hi"),
    "bad_vector": (_edit("pos = [0.07, 0, 0.004]", "pos = [0.07, 0]"), r"'spine1'\.pos: must be a list of 3 numbers"),
    "not_toml": ("[dog\nname=", r"not valid TOML"),
    "missing_foot": (_edit('foot = "RH"\n', ""), r"link: no link marks foot RH"),
    "bad_contact": (_edit("friction = 1.0", "friction = -1.0"), r"contact\.friction: must be >= 0"),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_bad_scene_one_line(tmp_path, case):
    text, pattern = CASES[case]
    f = tmp_path / f"{case}.toml"
    f.write_text(text)
    with pytest.raises(wq.SceneError) as e:
        wq.load_dog(f)
    msg = str(e.value)
    assert "\n" not in msg
    assert msg.startswith(str(f) + ": ")
    assert re.search(pattern, msg), msg


def test_missing_file(tmp_path):
    with pytest.raises(wq.SceneError, match="cannot read"):
        wq.load_dog(tmp_path / "nope.toml")


def test_cli_prints_one_line_and_exits_2(tmp_path):
    f = tmp_path / "bad.toml"
    f.write_text(CASES["negative_mass"][0])
    r = subprocess.run(
        [sys.executable, "-m", "warpquad", "export-mjcf", "--dog", str(f)], capture_output=True, text=True
    )
    assert r.returncode == 2
    assert "Traceback" not in r.stderr
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "pelvis'.mass: must be > 0" in lines[0]


def test_wrong_shapes(dog):
    sim = wq.Simulator(dog, worlds=3, threads=1)
    with pytest.raises(wq.ShapeError, match=r"qpos: expected shape \(3, 87\)"):
        sim.set_state(np.zeros((3, 86)), np.zeros((3, 69)))
    with pytest.raises(wq.ShapeError, match=r"qvel: expected shape \(3, 69\)"):
        sim.set_state(np.tile(dog.stand_qpos(), (3, 1)), np.zeros((2, 69)))
    with pytest.raises(wq.ShapeError, match="tau"):
        sim.step(1, tau=np.zeros((3, 70)))
    with pytest.raises(wq.ShapeError, match="NaN"):
        sim.forward_dynamics(np.full((3, 69), np.nan))
    with pytest.raises(wq.WarpquadError, match="integrator"):
        wq.Simulator(dog, integrator="verlet")
