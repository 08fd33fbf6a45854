"""Terrains: the ground under each world (flat, a step, a slope, rough ground).

A Terrain is host-side (numpy): what the kernels get (Simulator.set_ground), what the
controller's ground queries answer, and what footing figures, USD stages and the viewer
draw. The kernels evaluate the same thing (warpquad.sim.kernels.ground_height and
ground_contact):

- flat: z = 0;
- step: z = 0 for x < step_x, z = step_height beyond (a riser across the path);
- slope: an incline along the path, z = tan(angle) (x - slope_start) beyond slope_start
  (uphill for angle > 0), flat before it, so that the dog starts on level ground;
- rough: a height field, a Gaussian random surface of the given RMS height and
  correlation length (`wavelength`), sampled on a grid of `cell` and interpolated
  bilinearly; flat for the first `flat_start` metres around the start so that the dog
  stands on level ground, blending in over `ramp` metres.

Sphere contact on a slope or a height field takes the surface's tangent plane under the
sphere's centre: exact for the slope, and for the rough ground accurate while the
correlation length is much longer than a paw (0.4 m vs 2 cm here).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .errors import WarpquadError

KINDS = ("flat", "step", "slope", "rough")
KIND_CODE = {"flat": 0, "step": 1, "slope": 2, "rough": 3}


@dataclass(frozen=True)
class Terrain:
    """One ground (SI units; see the module docstring for each kind).

    Attributes:
        kind: flat, step, slope or rough.
        step_x, step_height: the step's edge [m] and height [m] (> 0 up, < 0 down).
        angle_deg: the slope's angle [deg] (> 0 uphill along +x).
        slope_start: where the slope begins [m] (flat before).
        rms, wavelength, seed: the rough ground's RMS height [m], correlation length [m]
            and seed.
        extent: the rough ground's grid, (x0, x1, y0, y1) [m].
        cell: its grid spacing [m].
        flat_start: the rough ground is flat within this distance of the origin [m] ...
        ramp: ... and reaches its full roughness this much further out [m].
    """

    kind: str = "flat"
    step_x: float = 0.0
    step_height: float = 0.0
    angle_deg: float = 0.0
    slope_start: float = 1.0
    rms: float = 0.0
    wavelength: float = 0.4
    seed: int = 0
    extent: tuple = (-5.0, 60.0, -20.0, 20.0)
    cell: float = 0.05
    flat_start: float = 0.6
    ramp: float = 0.6

    def __post_init__(self):
        if self.kind not in KINDS:
            raise WarpquadError(f"terrain: kind must be one of {', '.join(KINDS)}, got {self.kind!r}")
        for k in (
            "step_x",
            "step_height",
            "angle_deg",
            "slope_start",
            "rms",
            "wavelength",
            "cell",
            "flat_start",
            "ramp",
        ):
            v = getattr(self, k)
            if not math.isfinite(v):
                raise WarpquadError(f"terrain: {k} must be finite, got {v}")
        if self.kind == "slope" and not abs(self.angle_deg) < 45.0:
            raise WarpquadError(f"terrain: slope angle_deg must be within +-45, got {self.angle_deg}")
        if self.kind == "rough":
            if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)) or self.seed < 0:
                raise WarpquadError(f"terrain: seed must be an integer >= 0, got {self.seed!r}")
            if self.rms < 0 or self.wavelength <= 0 or self.cell <= 0:
                raise WarpquadError("terrain: rough needs rms >= 0, wavelength > 0 and cell > 0")
            x0, x1, y0, y1 = self.extent
            if not (x1 > x0 and y1 > y0):
                raise WarpquadError(
                    f"terrain: extent must be (x0, x1, y0, y1) with x1 > x0, y1 > y0, got {self.extent}"
                )

    @property
    def slope(self) -> float:
        """tan(angle) of a slope (0 for the other kinds)."""
        return math.tan(math.radians(self.angle_deg)) if self.kind == "slope" else 0.0

    # -- the rough ground's grid -----------------------------------------------------------

    def grid(self) -> np.ndarray:
        """(nx, ny) heights [m] of the rough ground on its grid (zeros for other kinds)."""
        return _rough_grid(self) if self.kind == "rough" else np.zeros((2, 2))

    def grid_axes(self):
        """(x (nx,), y (ny,)) grid coordinates [m]."""
        x0, x1, y0, y1 = self.extent
        nx = int(round((x1 - x0) / self.cell)) + 1
        ny = int(round((y1 - y0) / self.cell)) + 1
        return x0 + self.cell * np.arange(nx), y0 + self.cell * np.arange(ny)

    # -- host-side evaluation (the kernels' ground_height) -----------------------------

    def height(self, x, y) -> np.ndarray:
        """Ground height [m] under (x, y) (arrays broadcast)."""
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        if self.kind == "flat":
            return np.zeros(np.broadcast(x, y).shape)
        if self.kind == "step":
            return np.where(x >= self.step_x, self.step_height, 0.0) * np.ones_like(y)
        if self.kind == "slope":
            return self.slope * np.maximum(x - self.slope_start, 0.0) * np.ones_like(y)
        g = self.grid()
        x0, _, y0, _ = self.extent
        return _bilinear(g, (x - x0) / self.cell, (y - y0) / self.cell)

    def describe(self) -> dict:
        """JSON-ready description."""
        d = {"kind": self.kind}
        if self.kind == "step":
            d.update(step_x=self.step_x, step_height=self.step_height)
        elif self.kind == "slope":
            d.update(angle_deg=self.angle_deg, slope_start=self.slope_start)
        elif self.kind == "rough":
            d.update(rms=self.rms, wavelength=self.wavelength, seed=self.seed, extent=list(self.extent), cell=self.cell)
        return d

    def mesh(self, x_range, y_range, cell: float = 0.1):
        """(points (N, 3), faces (M, 3)) of the ground over the given x and y ranges [m],
        a triangle grid (a step: its two levels and the riser)."""
        xs = np.arange(x_range[0], x_range[1] + cell, cell)
        ys = np.arange(y_range[0], y_range[1] + cell, cell)
        if self.kind == "step" and x_range[0] < self.step_x < x_range[1]:
            # put grid lines on both sides of the edge so the riser is vertical
            xs = np.unique(np.concatenate([xs, [self.step_x - 1e-6, self.step_x]]))
        X, Y = np.meshgrid(xs, ys, indexing="ij")
        Z = self.height(X, Y)
        if self.kind == "step":
            Z = np.where(self.step_x > X, 0.0, self.step_height)
        pts = np.stack([X.ravel(), Y.ravel(), Z.ravel()], axis=1)
        nx, ny = X.shape
        i = np.arange(nx - 1)[:, None] * ny + np.arange(ny - 1)[None, :]
        i = i.ravel()
        faces = np.concatenate([np.stack([i, i + ny, i + ny + 1], 1), np.stack([i, i + ny + 1, i + 1], 1)])
        return pts, faces


def _bilinear(g: np.ndarray, u, v) -> np.ndarray:
    """Bilinear interpolation of grid g at fractional indices (u, v), clamped to the grid."""
    nx, ny = g.shape
    u = np.clip(u, 0.0, nx - 1.000001)
    v = np.clip(v, 0.0, ny - 1.000001)
    i = np.floor(u).astype(int)
    j = np.floor(v).astype(int)
    a = u - i
    b = v - j
    return g[i, j] * (1 - a) * (1 - b) + g[i + 1, j] * a * (1 - b) + g[i, j + 1] * (1 - a) * b + g[i + 1, j + 1] * a * b


_GRID_CACHE: dict = {}


def _rough_grid(t: Terrain) -> np.ndarray:
    key = (t.rms, t.wavelength, t.seed, tuple(t.extent), t.cell, t.flat_start, t.ramp)
    g = _GRID_CACHE.get(key)
    if g is None:
        g = rough_field(t)
        _GRID_CACHE.clear()  # one field at a time is all a run needs
        _GRID_CACHE[key] = g
    return g


def rough_field(t: Terrain) -> np.ndarray:
    """The rough ground's heights on its grid: white noise filtered with a Gaussian of
    the correlation length (in the frequency domain), scaled to the RMS, faded in away
    from the start, and zero-mean."""
    xs, ys = t.grid_axes()
    nx, ny = len(xs), len(ys)
    rng = np.random.default_rng([t.seed, 5113])
    noise = rng.standard_normal((nx, ny))
    kx = np.fft.fftfreq(nx, d=t.cell) * 2 * np.pi
    ky = np.fft.fftfreq(ny, d=t.cell) * 2 * np.pi
    K2 = kx[:, None] ** 2 + ky[None, :] ** 2
    # a Gaussian covariance exp(-r^2 / l^2) has the spectrum ~ exp(-k^2 l^2 / 4)
    f = np.fft.ifft2(np.fft.fft2(noise) * np.exp(-K2 * t.wavelength**2 / 8.0)).real
    f -= f.mean()
    s = f.std()
    f = f * (t.rms / s) if s > 0 else f
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    r = np.hypot(X, Y)
    fade = np.clip((r - t.flat_start) / max(t.ramp, 1e-9), 0.0, 1.0)
    fade = fade * fade * (3 - 2 * fade)
    return (f * fade).astype(np.float64)


def from_table(table: dict, *, file: str = "<terrain>", key: str = "terrain") -> Terrain:
    """A Terrain from a course file's [terrain] table; SceneError naming file and key."""
    from .errors import SceneError
    from .io import number

    if not isinstance(table, dict):
        raise SceneError(file, key, f"must be a table, got {table!r}")
    kind = table.get("kind", "flat")
    if kind not in KINDS:
        raise SceneError(file, f"{key}.kind", f"must be one of {', '.join(KINDS)}, got {kind!r}")
    allowed = {
        "flat": {"kind"},
        "step": {"kind", "step_x", "height"},
        "slope": {"kind", "angle_deg", "slope_start"},
        "rough": {"kind", "rms", "wavelength", "seed", "cell"},
    }[kind]
    for k in table:
        if k not in allowed:
            raise SceneError(
                file, f"{key}.{k}", f"unknown key for kind {kind!r} (allowed: {', '.join(sorted(allowed))})"
            )
    try:
        if kind == "step":
            return Terrain(
                kind="step",
                step_x=number(file, f"{key}.step_x", table.get("step_x", 2.0)),
                step_height=number(file, f"{key}.height", table.get("height", 0.05)),
            )
        if kind == "slope":
            angle = number(file, f"{key}.angle_deg", table.get("angle_deg", 0.0))
            if not abs(angle) < 45.0:
                raise SceneError(file, f"{key}.angle_deg", f"must be within +-45 degrees, got {angle}")
            return Terrain(
                kind="slope",
                angle_deg=angle,
                slope_start=number(file, f"{key}.slope_start", table.get("slope_start", 1.0)),
            )
        if kind == "rough":
            seed = table.get("seed", 0)
            if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
                raise SceneError(file, f"{key}.seed", f"must be an integer >= 0, got {seed!r}")
            return Terrain(
                kind="rough",
                rms=number(file, f"{key}.rms", table.get("rms", 0.02), nonnegative=True),
                wavelength=number(file, f"{key}.wavelength", table.get("wavelength", 0.4), positive=True),
                seed=seed,
                cell=number(file, f"{key}.cell", table.get("cell", 0.05), positive=True),
            )
    except WarpquadError as e:
        if isinstance(e, SceneError):
            raise
        raise SceneError(file, key, str(e).removeprefix("terrain: ")) from None
    return Terrain()
