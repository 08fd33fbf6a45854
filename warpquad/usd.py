"""USD export of rollouts: the dog as nested, time-sampled Xforms with its collision shapes.

Stage layout (z up, metres, timeCodesPerSecond = the trajectory's record rate, one time
code per recorded sample):

    /World                      default prim (Xform)
      /Ground                   a 1-sided quad Mesh at z = 0 under the whole path
      /Dog                      one dog (or /Dog_<label> for each of several worlds),
        /pelvis                 Xform per link, nested as the kinematic tree; each holds
          /shape0               its collision shapes (Capsule, Sphere) with displayColor
          /spine1 ...           time-sampled translate + orient, relative to the parent

The dog prim carries the run's metadata in customData (gait, world, label, params) and
the foot contacts as a time-sampled int[4] attribute `warpquad:footContact` (LF, RF, LH,
RH), which the viewer draws as footprints. Foot spheres carry customData
`warpquad:foot` = LF/RF/LH/RH.

Opens in usdview, Omniverse and Blender (shapes are UsdGeom Capsule/Sphere, transforms
are plain translate/orient ops in double precision).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from .errors import WarpquadError
from .morphology import Morphology
from .trajectory import Trajectory

BODY_COLOUR = (0.80, 0.52, 0.25)  # tan: the dog's coat (the viewer's tests look for it)
PAW_COLOUR = (0.30, 0.20, 0.12)
# each extra world side by side gets its own coat so the comparison reads at a glance
WORLD_COLOURS = [BODY_COLOUR, (0.32, 0.50, 0.78), (0.45, 0.68, 0.35), (0.70, 0.35, 0.55)]
GROUND_COLOUR = (0.62, 0.64, 0.66)
FORMATS = (".usda", ".usdc", ".usd")


def _quat_between(a, b) -> np.ndarray:
    """Unit quaternion (w, x, y, z) rotating unit vector a onto unit vector b."""
    a = a / np.linalg.norm(a)
    b = b / np.linalg.norm(b)
    c = np.cross(a, b)
    d = float(np.dot(a, b))
    if d < -1.0 + 1e-12:  # opposite: any perpendicular axis
        axis = np.cross(a, [1.0, 0.0, 0.0])
        if np.linalg.norm(axis) < 1e-6:
            axis = np.cross(a, [0.0, 1.0, 0.0])
        axis /= np.linalg.norm(axis)
        return np.array([0.0, *axis])
    q = np.array([1.0 + d, *c])
    return q / np.linalg.norm(q)


def _quat_mul(a, b):
    """Hamilton product of (..., 4) w-x-y-z quaternions."""
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        axis=-1,
    )


def _quat_conj(q):
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def _rotate(q, v):
    """Rotate (..., 3) vectors v by (..., 4) unit quaternions q."""
    w = q[..., :1]
    u = q[..., 1:]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def local_poses(traj: Trajectory, dog: Morphology, world: int):
    """(pos (T, L, 3), quat (T, L, 4) w-x-y-z) of each link relative to its parent (the
    root: relative to the world), from the trajectory's world poses."""
    p = traj.body_pos[:, world]
    q = traj.body_quat[:, world] / np.linalg.norm(traj.body_quat[:, world], axis=-1, keepdims=True)
    lp, lq = p.copy(), q.copy()
    for i, j in enumerate(dog.parent):
        if j >= 0:
            qj = _quat_conj(q[:, j])
            lp[:, i] = _rotate(qj, p[:, i] - p[:, j])
            lq[:, i] = _quat_mul(qj, q[:, i])
    return lp, lq


def check_path(path) -> Path:
    """The output path if its extension is a USD format; WarpquadError naming it otherwise
    (call before a long run, so that nothing is simulated for a file that cannot be written)."""
    path = Path(path)
    if path.suffix not in FORMATS:
        raise WarpquadError(f"{path}: USD file must end in {', '.join(FORMATS)}")
    return path


def export(
    traj: Trajectory,
    dog: Morphology,
    path,
    worlds=(0,),
    *,
    labels=None,
    spacing: float = 1.0,
    params_source: str | None = None,
    fps: float | None = None,
    terrain=None,
) -> Path:
    """Write the trajectory's worlds as a USD stage (usda or usdc by the extension).

    Args:
        traj: a Trajectory from rollout().
        dog: the Morphology it ran (names, tree, shapes).
        path: output file (.usda, .usdc or .usd); written atomically.
        worlds: which worlds to export; several are placed side by side.
        labels: a name per exported world (prim /World/Dog_<label>); default "w<index>".
            One world without labels is /World/Dog.
        spacing: sideways distance between dogs side by side [m].
        params_source: recorded in the dog's customData (e.g. the params file).
        fps: frame rate of the stage's time samples [Hz]; the trajectory is resampled to
            it (Trajectory.resample) so that the stage plays at real speed in applications
            that play one time code per frame at their own rate (Blender: 24, 30 or 60).
            None: one time code per recorded sample.
        terrain: the warpquad.terrain.Terrain the dogs ran on (None: flat): the ground
            mesh follows it (a step's two levels and riser, a slope, the rough surface).

    Returns:
        The path written.
    """
    from pxr import Gf, Sdf, Usd, UsdGeom, Vt

    path = check_path(path)
    if fps is not None:
        if not (np.isfinite(fps) and fps > 0):
            raise WarpquadError(f"usd export: fps must be > 0, got {fps}")
        traj = traj.resample(fps)
    worlds = [int(w) for w in np.atleast_1d(worlds)]
    for w in worlds:
        if not 0 <= w < traj.worlds:
            raise WarpquadError(f"usd export: world {w} not in the trajectory (0..{traj.worlds - 1})")
    if labels is not None and len(labels) != len(worlds):
        raise WarpquadError(f"usd export: {len(labels)} labels for {len(worlds)} worlds")
    if len(traj.time) < 2:
        raise WarpquadError("usd export: the trajectory has fewer than 2 samples (record_hz = 0?)")
    if list(traj.body_names) != list(dog.link_names):
        raise WarpquadError("usd export: the trajectory's bodies are not this dog's links")
    dt_rec = float(traj.time[1] - traj.time[0])
    fps = 1.0 / dt_rec
    T = len(traj.time)

    stage = Usd.Stage.CreateInMemory()
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    stage.SetTimeCodesPerSecond(fps)
    stage.SetFramesPerSecond(fps)
    stage.SetStartTimeCode(0)
    stage.SetEndTimeCode(T - 1)
    world_prim = UsdGeom.Xform.Define(stage, "/World")
    stage.SetDefaultPrim(world_prim.GetPrim())
    stage.GetRootLayer().documentation = (
        f"warpquad rollout: {traj.gait or 'dog'}, {traj.time[-1]:.2f} s at {fps:g} Hz, worlds {worlds}"
    )

    # ground: a quad under every exported dog's path, with a margin
    offsets = [np.array([0.0, k * spacing, 0.0]) for k in range(len(worlds))]
    xy = np.concatenate([traj.body_pos[:, w, :, :2].reshape(-1, 2) + o[:2] for w, o in zip(worlds, offsets)])
    lo, hi = xy.min(axis=0) - 2.0, xy.max(axis=0) + 2.0
    ground = UsdGeom.Mesh.Define(stage, "/World/Ground")
    if terrain is None or terrain.kind == "flat":
        pts = np.array([(lo[0], lo[1], 0.0), (hi[0], lo[1], 0.0), (hi[0], hi[1], 0.0), (lo[0], hi[1], 0.0)])
        counts, idx = [4], [0, 1, 2, 3]
    else:
        cell = terrain.cell if terrain.kind == "rough" else 0.25
        pts, faces = terrain.mesh((lo[0], hi[0]), (lo[1], hi[1]), cell=cell)
        counts, idx = [3] * len(faces), faces.ravel().tolist()
    ground.CreatePointsAttr(Vt.Vec3fArray([Gf.Vec3f(*map(float, p)) for p in pts]))
    ground.CreateFaceVertexCountsAttr(counts)
    ground.CreateFaceVertexIndicesAttr(idx)
    ground.CreateExtentAttr(
        Vt.Vec3fArray([Gf.Vec3f(*map(float, pts.min(axis=0))), Gf.Vec3f(*map(float, pts.max(axis=0)))])
    )
    ground.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    ground.CreateDisplayColorAttr([Gf.Vec3f(*GROUND_COLOUR)])
    if terrain is not None:
        import json

        ground.GetPrim().SetCustomDataByKey("warpquad:terrain", json.dumps(terrain.describe()))

    foot_geom = {g: f for f, g in dog.feet.items()}
    children = [[] for _ in range(dog.nlinks)]
    for i, j in enumerate(dog.parent):
        if j >= 0:
            children[j].append(i)
    root = int(np.flatnonzero(np.asarray(dog.parent) < 0)[0])

    for k, w in enumerate(worlds):
        if labels is not None:
            name = f"Dog_{labels[k]}"
        else:
            name = "Dog" if len(worlds) == 1 else f"Dog_w{w}"
        if not Sdf.Path.IsValidIdentifier(name):
            raise WarpquadError(f"usd export: label {name!r} is not a valid prim name (letters, digits, _)")
        dog_path = Sdf.Path("/World").AppendChild(name)
        dog_x = UsdGeom.Xform.Define(stage, dog_path)
        if k:
            dog_x.AddTranslateOp(UsdGeom.XformOp.PrecisionDouble).Set(Gf.Vec3d(*offsets[k]))
        prim = dog_x.GetPrim()
        prim.SetCustomDataByKey("warpquad:dog", True)
        prim.SetCustomDataByKey("warpquad:world", w)
        prim.SetCustomDataByKey("warpquad:label", labels[k] if labels is not None else f"w{w}")
        prim.SetCustomDataByKey("warpquad:gait", traj.gait)
        prim.SetCustomDataByKey("warpquad:fallen", bool(traj.fallen[w]))
        prim.SetCustomDataByKey("warpquad:root", dog.link_names[root])
        if params_source:
            prim.SetCustomDataByKey("warpquad:params", str(params_source))
        contact = prim.CreateAttribute("warpquad:footContact", Sdf.ValueTypeNames.IntArray, custom=True)
        contact.SetDocumentation("1 where the foot (LF, RF, LH, RH) touches the ground")
        fc = traj.foot_contact[:, w].astype(int)
        for t in range(T):
            contact.Set(Vt.IntArray([int(x) for x in fc[t]]), Usd.TimeCode(t))
        colour = WORLD_COLOURS[k % len(WORLD_COLOURS)]
        lp, lq = local_poses(traj, dog, w)

        link_path = {}

        def define(i, parent_path, lp=lp, lq=lq, link_path=link_path):
            pth = parent_path.AppendChild(dog.link_names[i])
            link_path[i] = pth
            x = UsdGeom.Xform.Define(stage, pth)
            tr = x.AddTranslateOp(UsdGeom.XformOp.PrecisionDouble)
            orient = x.AddOrientOp(UsdGeom.XformOp.PrecisionDouble)
            for t in range(T):
                tc = Usd.TimeCode(t)
                tr.Set(Gf.Vec3d(*lp[t, i]), tc)
                orient.Set(Gf.Quatd(float(lq[t, i, 0]), Gf.Vec3d(*lq[t, i, 1:])), tc)
            for c in children[i]:
                define(c, pth)

        define(root, dog_path)
        n_shape = [0] * dog.nlinks
        for gi, g in enumerate(dog.geoms):
            sp = link_path[g.link].AppendChild(f"shape{n_shape[g.link]}")
            n_shape[g.link] += 1
            centre = 0.5 * (np.asarray(g.p0, float) + np.asarray(g.p1, float))
            if g.kind == "sphere":
                s = UsdGeom.Sphere.Define(stage, sp)
                s.CreateRadiusAttr(float(g.radius))
                s.AddTranslateOp(UsdGeom.XformOp.PrecisionDouble).Set(Gf.Vec3d(*centre))
            else:
                seg = np.asarray(g.p1, float) - np.asarray(g.p0, float)
                s = UsdGeom.Capsule.Define(stage, sp)
                s.CreateAxisAttr(UsdGeom.Tokens.z)
                s.CreateRadiusAttr(float(g.radius))
                s.CreateHeightAttr(float(np.linalg.norm(seg)))
                s.AddTranslateOp(UsdGeom.XformOp.PrecisionDouble).Set(Gf.Vec3d(*centre))
                if np.linalg.norm(seg) > 1e-9:
                    qz = _quat_between(np.array([0.0, 0.0, 1.0]), seg)
                    s.AddOrientOp(UsdGeom.XformOp.PrecisionDouble).Set(Gf.Quatd(float(qz[0]), Gf.Vec3d(*qz[1:])))
            ext = UsdGeom.Boundable.ComputeExtentFromPlugins(s, Usd.TimeCode.Default())
            s.CreateExtentAttr(ext)
            foot = foot_geom.get(gi)
            s.CreateDisplayColorAttr([Gf.Vec3f(*(PAW_COLOUR if foot else colour))])
            if foot:
                s.GetPrim().SetCustomDataByKey("warpquad:foot", foot)

    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.tmp{os.getpid()}{path.suffix}")
    try:
        if not stage.GetRootLayer().Export(str(tmp)):
            raise WarpquadError(f"{path}: USD export failed")
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
    return path


def dog_prims(stage) -> list:
    """The dog prims of a warpquad stage: children of the default prim whose customData
    has warpquad:dog."""
    root = stage.GetDefaultPrim()
    if not root:
        return []
    return [p for p in root.GetChildren() if p.GetCustomDataByKey("warpquad:dog")]


__all__ = ["dog_prims", "export", "local_poses"]
