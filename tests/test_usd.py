"""USD export (issue 6): a valid stage whose link transforms are the trajectory's."""

import numpy as np
import pytest

from warpquad import rollout
from warpquad.cli import main
from warpquad.errors import WarpquadError
from warpquad.usd import dog_prims, export

pxr = pytest.importorskip("pxr")
from pxr import Sdf, Usd, UsdGeom, UsdValidation  # noqa: E402


@pytest.fixture(scope="module")
def traj(dog):
    return rollout(dog, "trot", 1.5, worlds=2, record_hz=50)


def _validate(stage):
    validators = UsdValidation.ValidationRegistry().GetOrLoadAllValidators()
    assert len(validators) > 10
    errors = UsdValidation.ValidationContext(validators).Validate(stage)
    return [e for e in errors if e.GetType() == UsdValidation.ValidationErrorType.Error]


def _quat_to_matrix(q):
    w, x, y, z = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


@pytest.mark.parametrize("ext", [".usda", ".usdc"])
def test_stage_is_valid_and_matches_the_trajectory(dog, traj, tmp_path, ext):
    path = export(traj, dog, tmp_path / f"trot{ext}")
    stage = Usd.Stage.Open(str(path))
    assert _validate(stage) == []
    assert UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.z
    assert UsdGeom.GetStageMetersPerUnit(stage) == 1.0
    assert stage.GetTimeCodesPerSecond() == pytest.approx(50.0)
    assert stage.GetStartTimeCode() == 0 and stage.GetEndTimeCode() == len(traj.time) - 1
    assert stage.GetDefaultPrim().GetPath() == Sdf.Path("/World")
    assert [p.GetName() for p in dog_prims(stage)] == ["Dog"]
    assert stage.GetPrimAtPath("/World/Ground").IsA(UsdGeom.Mesh)
    # one Xform per link, nested as the kinematic tree
    link_prim = {}
    for p in Usd.PrimRange(stage.GetPrimAtPath("/World/Dog")):
        if p.GetName() in dog.link_names:
            link_prim[p.GetName()] = p
    assert set(link_prim) == set(dog.link_names)
    for i, name in enumerate(dog.link_names):
        assert link_prim[name].IsA(UsdGeom.Xform)
        j = dog.parent[i]
        want_parent = "Dog" if j < 0 else dog.link_names[j]
        assert link_prim[name].GetParent().GetName() == want_parent
    shapes = [
        p for p in Usd.PrimRange(stage.GetPrimAtPath("/World/Dog")) if p.IsA(UsdGeom.Capsule) or p.IsA(UsdGeom.Sphere)
    ]
    assert len(shapes) == len(dog.geoms)
    assert all(UsdGeom.Gprim(p).GetDisplayColorAttr().Get() for p in shapes)
    # world-space link transforms at sampled times: the trajectory's, to 1e-5 m
    worst_p, worst_r = 0.0, 0.0
    for t in (0, 17, len(traj.time) - 1):
        cache = UsdGeom.XformCache(Usd.TimeCode(t))
        for i, name in enumerate(dog.link_names):
            m = np.array(cache.GetLocalToWorldTransform(link_prim[name]))
            worst_p = max(worst_p, np.abs(m[3, :3] - traj.body_pos[t, 0, i]).max())
            worst_r = max(worst_r, np.abs(m[:3, :3].T - _quat_to_matrix(traj.body_quat[t, 0, i])).max())
    assert worst_p < 1e-5 and worst_r < 1e-5
    contact = stage.GetPrimAtPath("/World/Dog").GetAttribute("warpquad:footContact")
    assert list(contact.Get(Usd.TimeCode(20))) == traj.foot_contact[20, 0].astype(int).tolist()


def test_worlds_side_by_side(dog, traj, tmp_path):
    path = export(traj, dog, tmp_path / "two.usda", worlds=(0, 1), labels=("hand_set", "optimized"), spacing=1.5)
    stage = Usd.Stage.Open(str(path))
    assert _validate(stage) == []
    assert [p.GetName() for p in dog_prims(stage)] == ["Dog_hand_set", "Dog_optimized"]
    pelvis = stage.GetPrimAtPath("/World/Dog_optimized/pelvis")
    m = np.array(UsdGeom.XformCache(Usd.TimeCode(10)).GetLocalToWorldTransform(pelvis))
    np.testing.assert_allclose(m[3, :3], traj.body_pos[10, 1, 0] + [0.0, 1.5, 0.0], atol=1e-5)


def test_the_validators_do_catch_errors(tmp_path):
    # the same check on a stage without upAxis / metersPerUnit must fail
    stage = Usd.Stage.CreateInMemory()
    UsdGeom.Xform.Define(stage, "/World")
    assert _validate(stage)


def test_bad_inputs(dog, traj, tmp_path):
    with pytest.raises(WarpquadError, match="must end in"):
        export(traj, dog, tmp_path / "x.obj")
    with pytest.raises(WarpquadError, match="world 5"):
        export(traj, dog, tmp_path / "x.usda", worlds=(5,))
    with pytest.raises(WarpquadError, match="valid prim name"):
        export(traj, dog, tmp_path / "x.usda", worlds=(0,), labels=("hand set",))
    assert not list(tmp_path.iterdir())  # nothing half-written


def test_cli_run_writes_usd(tmp_path, capsys):
    out = tmp_path / "run.usdc"
    assert (
        main(
            [
                "run",
                "--gait",
                "walk",
                "--seconds",
                "1",
                "--worlds",
                "2",
                "--usd",
                str(out),
                "--usd-worlds",
                "all",
                "--record-hz",
                "30",
            ]
        )
        == 0
    )
    stage = Usd.Stage.Open(str(out))
    assert [p.GetName() for p in dog_prims(stage)] == ["Dog_w0", "Dog_w1"]
    assert main(["run", "--gait", "walk", "--seconds", "1", "--usd", str(out), "--usd-worlds", "3"]) == 2
    assert "--usd-worlds" in capsys.readouterr().err


def test_cli_optimize_writes_the_best_candidate(tmp_path):
    out = tmp_path / "best.usda"
    assert (
        main(
            [
                "optimize",
                "--gait",
                "trot",
                "--iterations",
                "1",
                "--population",
                "2",
                "--seconds",
                "1",
                "--out",
                str(tmp_path / "opt"),
                "--usd",
                str(out),
            ]
        )
        == 0
    )
    stage = Usd.Stage.Open(str(out))
    dogs = dog_prims(stage)
    assert len(dogs) == 1 and dogs[0].GetCustomDataByKey("warpquad:params").endswith("best.toml")
    assert stage.GetEndTimeCode() == 60  # 1 s at the default --usd-fps 60
    assert stage.GetTimeCodesPerSecond() == 60 and stage.GetFramesPerSecond() == 60


def test_cli_run_compare_optimized(tmp_path):
    out = tmp_path / "cmp.usda"
    assert main(["run", "--gait", "trot", "--seconds", "0.5", "--compare-optimized", "--usd", str(out)]) == 0
    stage = Usd.Stage.Open(str(out))
    assert [p.GetName() for p in dog_prims(stage)] == ["Dog_hand_set", "Dog_optimized"]
