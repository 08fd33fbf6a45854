"""pyvista viewer of warpquad USD stages: play in a window, or render PNG / GIF / MP4.

The stage is read with pxr (warpquad.usd's layout): each Capsule and Sphere becomes one
pyvista mesh built once; every frame only sets each actor's 4x4 transform from the
stage's world transforms at that time. The simulated dogs (warpquad:dog prims) and the
real dog's clip skeleton (warpquad:mocap prims, `warpquad compare --usd`) are read the
same way: shapes under the prim, its root joint, its feet and foot contacts. Around the
dogs: a ground grid (0.5 m cells), the path the root link travelled so far, and
footprints where the feet touched down (from the `warpquad:footContact` samples).
Offscreen rendering works without a display through VTK's EGL (or OSMesa) render window.
"""

from __future__ import annotations

import os
import sys
import time as _time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .constants import LEGS
from .errors import WarpquadError

CAMERAS = ("follow", "side", "top", "overview")
OUTPUTS = (".png", ".gif", ".mp4")


@dataclass
class Shape:
    """One renderable prim: its kind, size [m], colour and path."""

    path: str
    kind: str  # "capsule" or "sphere"
    radius: float
    height: float
    colour: tuple
    foot: str | None = None


@dataclass
class DogTrack:
    """One dog of a stage: its shapes, and per frame the world matrices of each shape
    (F, S, 4, 4; column-vector convention), root positions (F, 3), feet (F, 4, 3), contacts."""

    label: str
    gait: str
    shapes: list
    matrices: np.ndarray
    root: np.ndarray
    feet: np.ndarray
    contact: np.ndarray
    fallen: bool = False
    mocap: bool = False  # a clip skeleton (the real dog), not a simulated dog


@dataclass
class Scene:
    """A stage sampled at the frames to draw."""

    path: Path
    times: np.ndarray  # [s] of the frames
    dogs: list = field(default_factory=list)
    ground: tuple = ((-5.0, -5.0), (5.0, 5.0))  # xy min, max [m]
    ground_mesh: tuple | None = None  # (points (N, 3), triangles (M, 3)) of a terrain that is not flat


def _has_display() -> bool:
    if sys.platform.startswith("linux"):
        return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
    return True


def load_scene(path, fps: float | None = None, times=None) -> Scene:
    """Read a warpquad USD stage and sample it at `fps` frames per second of stage time
    (default: every time code) or at the given times [s]."""
    from pxr import Usd, UsdGeom

    path = Path(path)
    if not path.exists():
        raise WarpquadError(f"{path}: no such file")
    try:
        stage = Usd.Stage.Open(str(path))
    except Exception as e:  # pxr raises Tf.ErrorException with a multi-line message
        first = str(e).strip().splitlines()
        raise WarpquadError(
            f"{path}: not a readable USD stage ({first[-1].strip() if first else 'unknown error'})"
        ) from None
    if stage is None:
        raise WarpquadError(f"{path}: not a USD stage")
    from .usd import dog_prims, mocap_prims

    dogs = dog_prims(stage) + mocap_prims(stage)
    if not dogs:
        raise WarpquadError(f"{path}: no warpquad dog under the default prim (export it with warpquad.usd.export)")
    tcps = stage.GetTimeCodesPerSecond()
    t0, t1 = stage.GetStartTimeCode(), stage.GetEndTimeCode()
    if times is not None:
        codes = np.clip(np.asarray(times, dtype=float) * tcps, t0, t1)
    elif fps is None:
        codes = np.arange(t0, t1 + 0.5)
    else:
        codes = np.arange(t0, t1 + 1e-9, tcps / fps)
    scene = Scene(path=path, times=codes / tcps)
    ground = stage.GetPrimAtPath(stage.GetDefaultPrim().GetPath().AppendChild("Ground"))
    if ground:
        mesh = UsdGeom.Mesh(ground)
        ext = mesh.GetExtentAttr().Get()
        if ext:
            scene.ground = ((ext[0][0], ext[0][1]), (ext[1][0], ext[1][1]))
        counts = mesh.GetFaceVertexCountsAttr().Get()
        if counts is not None and len(counts) > 1:  # a terrain (a flat ground is one quad)
            pts = np.array(mesh.GetPointsAttr().Get(), dtype=float)
            idx = np.array(mesh.GetFaceVertexIndicesAttr().Get(), dtype=int)
            if np.all(np.array(counts) == 3):
                scene.ground_mesh = (pts, idx.reshape(-1, 3))
    caches = [UsdGeom.XformCache(Usd.TimeCode(float(c))) for c in codes]
    for d in dogs:
        shapes, prims = [], []
        root_name = d.GetCustomDataByKey("warpquad:root") or "pelvis"
        root_prim = None
        for p in Usd.PrimRange(d):
            if p.GetName() == root_name and root_prim is None:
                root_prim = p
            if p.IsA(UsdGeom.Capsule) or p.IsA(UsdGeom.Sphere):
                g = UsdGeom.Gprim(p)
                col = g.GetDisplayColorAttr().Get()
                colour = tuple(float(x) for x in col[0]) if col else (0.8, 0.5, 0.25)
                if p.IsA(UsdGeom.Capsule):
                    c = UsdGeom.Capsule(p)
                    if c.GetAxisAttr().Get() != UsdGeom.Tokens.z:
                        raise WarpquadError(f"{path}: {p.GetPath()}: only z-axis capsules are read")
                    shapes.append(
                        Shape(str(p.GetPath()), "capsule", c.GetRadiusAttr().Get(), c.GetHeightAttr().Get(), colour)
                    )
                else:
                    shapes.append(
                        Shape(
                            str(p.GetPath()),
                            "sphere",
                            UsdGeom.Sphere(p).GetRadiusAttr().Get(),
                            0.0,
                            colour,
                            p.GetCustomDataByKey("warpquad:foot"),
                        )
                    )
                prims.append(p)
        if root_prim is None:
            raise WarpquadError(f"{path}: {d.GetPath()}: no root link {root_name!r}")
        F, S = len(codes), len(prims)
        mats = np.empty((F, S, 4, 4))
        root = np.empty((F, 3))
        for f, cache in enumerate(caches):
            for s, p in enumerate(prims):
                mats[f, s] = np.array(cache.GetLocalToWorldTransform(p)).T  # USD is row-vector
            root[f] = np.array(cache.GetLocalToWorldTransform(root_prim).ExtractTranslation())
        foot_idx = [next((i for i, sh in enumerate(shapes) if sh.foot == n), None) for n in LEGS]
        feet = np.zeros((F, 4, 3))
        for k, i in enumerate(foot_idx):
            if i is not None:
                feet[:, k] = mats[:, i, :3, 3]
        attr = d.GetAttribute("warpquad:footContact")
        contact = np.zeros((F, 4), dtype=bool)
        if attr:
            for f, c in enumerate(codes):
                v = attr.Get(Usd.TimeCode(float(np.floor(c + 1e-9))))  # held, not interpolated
                if v is not None and len(v) == 4:
                    contact[f] = np.array(v, dtype=bool)
        scene.dogs.append(
            DogTrack(
                label=d.GetCustomDataByKey("warpquad:label") or d.GetName(),
                gait=d.GetCustomDataByKey("warpquad:gait") or "",
                shapes=shapes,
                matrices=mats,
                root=root,
                feet=feet,
                contact=contact,
                fallen=bool(d.GetCustomDataByKey("warpquad:fallen")),
                mocap=bool(d.GetCustomDataByKey("warpquad:mocap")),
            )
        )
    return scene


class _View:
    """The actors of one scene in one (sub)plot, updated per frame."""

    def __init__(self, plotter, scene: Scene, camera: str, footprints: bool, title: str):
        import pyvista as pv

        self.pv, self.p, self.scene, self.camera, self.footprints = pv, plotter, scene, camera, footprints
        (x0, y0), (x1, y1) = scene.ground
        if scene.ground_mesh is not None:  # the terrain as the stage has it, shaded by height
            pts, tri = scene.ground_mesh
            faces = np.hstack([np.full((len(tri), 1), 3), tri]).ravel()
            surf = pv.PolyData(pts, faces)
            surf["height"] = pts[:, 2]
            plotter.add_mesh(
                surf, scalars="height", cmap="gist_earth", show_scalar_bar=False, ambient=0.3, smooth_shading=True
            )
        else:
            cells = (max(1, int((x1 - x0) / 0.5)), max(1, int((y1 - y0) / 0.5)))
            plane = pv.Plane(
                center=((x0 + x1) / 2, (y0 + y1) / 2, 0.0),
                direction=(0, 0, 1),
                i_size=x1 - x0,
                j_size=y1 - y0,
                i_resolution=cells[0],
                j_resolution=cells[1],
            )
            plotter.add_mesh(
                plane,
                color=(0.86, 0.87, 0.88),
                show_edges=True,
                edge_color=(0.70, 0.72, 0.74),
                line_width=1,
                ambient=0.3,
            )
        self.actors = []
        for dg in scene.dogs:
            acts = []
            for sh in dg.shapes:
                if sh.kind == "capsule":
                    mesh = pv.Capsule(
                        center=(0, 0, 0),
                        direction=(0, 0, 1),
                        radius=sh.radius,
                        cylinder_length=max(sh.height, 1e-6),
                        resolution=16,
                    )
                else:
                    mesh = pv.Sphere(radius=sh.radius, theta_resolution=16, phi_resolution=12)
                acts.append(plotter.add_mesh(mesh, color=sh.colour, smooth_shading=True, specular=0.2))
            self.actors.append(acts)
        plotter.add_text(title, position="upper_left", font_size=10, color="black")
        self.clock = plotter.add_text("", position="lower_right", font_size=9, color="black")
        # the path and footprints are meshes edited in place each frame (no new actors);
        # footprints: (frame of each touch-down, its point, the cloud) per dog, or None
        self.paths, self.prints = [], []
        for dg in scene.dogs:
            path = pv.lines_from_points(np.column_stack([dg.root[:, :2], np.full(len(dg.root), 0.003)]))
            self.paths.append(path)
            plotter.add_mesh(path, color=(0.15, 0.35, 0.75), line_width=3, reset_camera=False)
            c = dg.contact
            fi, leg = np.nonzero(c[1:] & ~c[:-1])  # touch-downs
            if not (footprints and fi.size):
                self.prints.append(None)
                continue
            pts = dg.feet[fi + 1, leg].copy()
            pts[:, 2] = 0.004
            cloud = pv.PolyData(pts[:1].copy())
            plotter.add_mesh(
                cloud, color=(0.35, 0.22, 0.12), point_size=7, render_points_as_spheres=True, reset_camera=False
            )
            self.prints.append((fi + 1, pts, cloud))

    def frame(self, f: int):
        t = self.scene.times[f]
        for k, (dg, acts) in enumerate(zip(self.scene.dogs, self.actors)):
            for a, m in zip(acts, dg.matrices[f]):
                a.user_matrix = m
            pts = np.column_stack([dg.root[: f + 1, :2], np.full(f + 1, 0.003)])
            if f == 0:
                pts = np.vstack([pts, pts])
            self.paths[k].copy_from(self.pv.lines_from_points(pts))
            if self.prints[k] is not None:
                when, fp, cloud = self.prints[k]
                shown = fp[when <= f]
                # none yet: park one point under the ground plane (a cloud cannot be empty)
                cloud.copy_from(self.pv.PolyData(shown if len(shown) else fp[:1] * np.array([1, 1, -1.0])))
        self.clock.SetText(1, f"t = {t:5.2f} s")  # vtkCornerAnnotation corner 1: lower right
        centre = np.mean([dg.root[f] for dg in self.scene.dogs], axis=0)
        focal = np.array([centre[0], centre[1], 0.3])
        span = max(1.0, np.ptp([dg.root[f, 1] for dg in self.scene.dogs]) if len(self.scene.dogs) > 1 else 1.0)
        if self.camera == "overview":
            # fixed, from above, framing every dog's whole path (a course's figure-eight)
            xy = np.concatenate([dg.root[:, :2] for dg in self.scene.dogs])
            lo, hi = xy.min(axis=0) - 0.8, xy.max(axis=0) + 0.8  # [m] margin: the dog's half-length
            w, h = self.p.window_size
            half = max(0.5 * (hi[1] - lo[1]), 0.5 * (hi[0] - lo[0]) * h / w)
            c = 0.5 * (lo + hi)
            focal = np.array([c[0], c[1], 0.0])
            # VTK's default view angle is 30 degrees (vertical)
            pos, up = focal + np.array([0.0, 0.0, half / np.tan(np.radians(15.0))]), (0, 1, 0)
        elif self.camera == "follow":
            pos, up = focal + np.array([-1.8, -2.6, 1.3]) * span, (0, 0, 1)
        elif self.camera == "side":
            pos, up = focal + np.array([0.0, -3.2, 0.5]) * span, (0, 0, 1)
        else:
            pos, up = focal + np.array([0.0, 0.0, 4.5]) * span, (1, 0, 0)
        self.p.camera_position = [tuple(pos), tuple(focal), up]


def _plotter(n_views: int, size, off_screen: bool):
    import pyvista as pv

    return pv.Plotter(shape=(1, n_views), off_screen=off_screen, window_size=list(size), border=False)


def _title(scene: Scene) -> str:
    parts = []
    for d in scene.dogs:
        kind = " (motion capture)" if d.mocap else ""
        parts.append(f"{d.label}: {d.gait}{kind}" + (" (fell)" if d.fallen else ""))
    return f"{scene.path.name}  " + ", ".join(parts)


class _Progress:
    """A one-line progress bar on stderr, redrawn at most 4 times a second."""

    def __init__(self, n: int):
        self.n, self.t0, self.last = n, _time.perf_counter(), 0.0

    def __call__(self, k: int):
        now = _time.perf_counter()
        if self.n < 2 or (k < self.n and now - self.last < 0.25):
            return
        self.last = now
        w = 30
        done = int(w * k / self.n)
        print(
            f"\r  rendering [{'#' * done}{'.' * (w - done)}] {k}/{self.n} frames, {now - self.t0:5.1f} s",
            end="" if k < self.n else "\n",
            file=sys.stderr,
            flush=True,
        )


def render(
    path,
    out=None,
    *,
    fps: float = 30.0,
    camera: str = "follow",
    compare=None,
    size=(800, 450),
    time: float | None = None,
    footprints: bool = True,
    progress: bool = True,
) -> Path | None:
    """Show or render a warpquad USD stage.

    Args:
        path: the stage (.usda/.usdc/.usd).
        out: None: play in a window (needs a display); .png: one frame (at `time`, default
            the end); .gif / .mp4: the whole run at `fps`.
        fps: frames per second of stage time for animations.
        camera: "follow" (three-quarter view behind the dog), "side" or "top", which track
            it, or "overview": fixed, from above, framing the whole path.
        compare: a second stage, drawn side by side (e.g. hand-set vs optimized).
        size: image size (width, height) [px] (per view x number of views).
        footprints: mark where the feet touched down.

    Returns:
        The file written, or None after the window closes.
    """
    if camera not in CAMERAS:
        raise WarpquadError(f"--camera must be one of {', '.join(CAMERAS)}, got {camera!r}")
    if not (np.isfinite(fps) and fps > 0):
        raise WarpquadError(f"--fps must be > 0, got {fps}")
    out = None if out is None else Path(out)
    if out is not None and out.suffix.lower() not in OUTPUTS:
        raise WarpquadError(f"{out}: output must end in {', '.join(OUTPUTS)}")
    if out is None and not _has_display():
        raise WarpquadError("no display to open a window on: give --out PATH.png, .gif or .mp4 to render offscreen")
    writer = None
    if out is not None and out.suffix.lower() == ".mp4":
        try:
            import imageio.v2 as imageio
            import imageio_ffmpeg  # noqa: F401
        except ImportError:
            raise WarpquadError(
                "MP4 output needs imageio and imageio-ffmpeg: pip install 'warpquad[video]' (or write a .gif)"
            ) from None
    single = out is not None and out.suffix.lower() == ".png"
    paths = [Path(path)] + ([Path(compare)] if compare else [])
    # a still frame draws the path and footprints so far, so it samples the history too
    scenes = [load_scene(p, fps=fps) for p in paths]
    n = min(len(s.times) for s in scenes)
    still = n - 1
    if time is not None:
        still = int(np.argmin(np.abs(scenes[0].times[:n] - time)))
    w, h = size
    if out is not None and not _has_display():
        # headless: go straight to EGL instead of failing (and warning) on X first
        os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")
    p = _plotter(len(scenes), (w * len(scenes), h), off_screen=out is not None)
    p.set_background((0.97, 0.97, 0.98))
    views = []
    for k, s in enumerate(scenes):
        p.subplot(0, k)
        views.append(_View(p, s, camera, footprints, _title(s)))

    def draw(f):
        for k, v in enumerate(views):
            p.subplot(0, k)
            v.frame(f)
        p.render()  # in-place edits do not mark the window for a redraw by themselves

    if out is None:  # interactive: a timer plays the run once at `fps`, then the window stays open
        draw(0)
        p.add_timer_event(max_steps=n, duration=max(1, int(1000 / fps)), callback=lambda step: draw(min(step, n - 1)))
        p.show()
        return None
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f".{out.stem}.tmp{os.getpid()}{out.suffix}")
    bar = _Progress(n) if progress and not single else None
    try:
        if single:
            draw(still)
            p.screenshot(str(tmp))
        else:
            frames = []
            if out.suffix.lower() == ".mp4":
                writer = imageio.get_writer(str(tmp), fps=fps, macro_block_size=8)
            for f in range(n):
                draw(f)
                img = p.screenshot(return_img=True)
                if writer is not None:
                    writer.append_data(img)
                else:
                    from PIL import Image

                    frames.append(Image.fromarray(img).quantize(colors=128, method=Image.Quantize.MEDIANCUT))
                if bar is not None:
                    bar(f + 1)
            if writer is not None:
                writer.close()
                writer = None
            else:
                frames[0].save(
                    str(tmp),
                    save_all=True,
                    append_images=frames[1:],
                    loop=0,
                    duration=max(20, int(round(1000 / fps))),
                    disposal=1,
                )
        os.replace(tmp, out)
    finally:
        if writer is not None:
            writer.close()
        p.close()
        if tmp.exists():
            tmp.unlink()
    return out
