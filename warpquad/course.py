"""Courses: a sequence of commanded segments (gait, speed, turn rate) over a terrain.

A course file is TOML:

    [[segment]]
    duration = 6.0        # s
    gait = "trot"         # walk, trot, pace, canter, transverse_gallop, rotary_gallop (or a gait file)
    speed = 2.0           # m/s, desired forward speed
    turn_rate = 0.0       # deg/s, + = to the left

    [terrain]             # optional; default flat
    kind = "rough"        # flat | slope | rough | steps
    rms = 0.02            # rough: height RMS [m]
    wavelength = 0.4      # rough: correlation length [m]
    seed = 1
    # slope: angle_deg; steps: step_x [m], height [m] (a step across the path, as the step sweep)

Each segment runs its gait's hand-set parameters (or a parameter file's: `params =
"FILE"` in the segment) with the segment's speed, from its start on; the controller blends
from one segment into the next over about one stride (warpquad.control.schedule). A
Course goes wherever a gait goes: Rollout, rollout(), the case runners and so the push
sweeps.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .control.gait import Gait, load_gait, load_params_file
from .errors import SceneError
from .io import number, read_toml
from .terrain import Terrain, from_table

MAX_SPEED = 8.0  # m/s: faster than any dog of this size runs
MAX_TURN_RATE = 180.0  # deg/s


@dataclass
class Segment:
    """One commanded stretch of a course.

    Attributes:
        duration: [s]; gait: the Gait; speed: desired forward speed [m/s]; turn_rate: [deg/s],
        + = to the left; params: the gait's parameter vector with the speed set (P,).
    """

    duration: float
    gait: Gait
    speed: float
    turn_rate: float
    params: np.ndarray
    params_source: str = ""


@dataclass
class Course:
    """Segments and a terrain; t0 of each segment in `starts` [s]."""

    name: str
    segments: list[Segment]
    terrain: Terrain = field(default_factory=Terrain)
    path: Path | None = None

    @property
    def duration(self) -> float:
        """Total duration [s]."""
        return float(sum(s.duration for s in self.segments))

    @property
    def starts(self) -> np.ndarray:
        """(K,) start time of each segment [s]."""
        return np.concatenate([[0.0], np.cumsum([s.duration for s in self.segments])[:-1]])

    @property
    def gait(self) -> Gait:
        """The first segment's gait (the ParamSpace a rollout of the course is built on)."""
        return self.segments[0].gait

    def schedule(self):
        """(t0 (K,), params (K, P), turn (K,) [rad/s]) for warpquad.control.schedule."""
        return (
            self.starts,
            np.stack([s.params for s in self.segments]),
            np.radians([s.turn_rate for s in self.segments]),
        )

    def describe(self) -> dict:
        """JSON-ready description."""
        return {
            "name": self.name,
            "path": str(self.path) if self.path else None,
            "duration_s": self.duration,
            "terrain": self.terrain.describe(),
            "segments": [
                {
                    "duration": s.duration,
                    "gait": s.gait.name,
                    "speed": s.speed,
                    "turn_rate": s.turn_rate,
                    "params": s.params_source,
                }
                for s in self.segments
            ],
        }


def make_course(segments, *, terrain: Terrain | None = None, name: str = "course") -> Course:
    """A Course from (duration [s], gait, speed [m/s], turn_rate [deg/s]) tuples."""
    segs = []
    for dur, gait, speed, turn in segments:
        g = load_gait(gait)
        segs.append(
            Segment(float(dur), g, float(speed), float(turn), _with_speed(g, g.params.default, speed), str(g.path))
        )
    return Course(name=name, segments=segs, terrain=terrain or Terrain())


def _with_speed(g: Gait, vec, speed) -> np.ndarray:
    v = np.array(vec, dtype=float)
    v[g.params.index("speed")] = speed
    return v


_SEGMENT_KEYS = {"duration", "gait", "speed", "turn_rate", "params"}


def load_course(path) -> Course:
    """Read and validate a course file; SceneError "file: key: problem" on bad input."""
    path = Path(path)
    file = str(path)
    data = read_toml(path)
    for k in data:
        if k not in ("segment", "terrain", "course"):
            raise SceneError(file, k, "unknown key (allowed: segment, terrain, course)")
    raw = data.get("segment")
    if not isinstance(raw, list) or not raw:
        raise SceneError(file, "segment", "missing: a course needs at least one [[segment]]")
    from .control.schedule import MAX_SEGMENTS

    if len(raw) > MAX_SEGMENTS:
        raise SceneError(file, "segment", f"at most {MAX_SEGMENTS} segments, got {len(raw)}")
    segs = []
    for n, s in enumerate(raw):
        key = f"segment[{n}]"
        if not isinstance(s, dict):
            raise SceneError(file, key, "must be a table")
        for k in s:
            if k not in _SEGMENT_KEYS:
                raise SceneError(file, f"{key}.{k}", f"unknown key (allowed: {', '.join(sorted(_SEGMENT_KEYS))})")
        for k in ("duration", "gait", "speed"):
            if k not in s:
                raise SceneError(file, f"{key}.{k}", "missing")
        dur = number(file, f"{key}.duration", s["duration"], positive=True)
        if not isinstance(s["gait"], str):
            raise SceneError(file, f"{key}.gait", f"must be a gait name or file, got {s['gait']!r}")
        spec = s["gait"]
        if spec.endswith(".toml") and not Path(spec).is_absolute():
            spec = str(path.parent / spec)
        try:
            g = load_gait(spec)
        except SceneError as e:
            if e.file == s["gait"]:
                raise SceneError(file, f"{key}.gait", e.problem) from None
            raise
        speed = number(file, f"{key}.speed", s["speed"], positive=True)
        if speed > MAX_SPEED:
            raise SceneError(file, f"{key}.speed", f"must be <= {MAX_SPEED:g} m/s, got {speed:g}")
        turn = number(file, f"{key}.turn_rate", s.get("turn_rate", 0.0))
        if abs(turn) > MAX_TURN_RATE:
            raise SceneError(file, f"{key}.turn_rate", f"must be within +-{MAX_TURN_RATE:g} deg/s, got {turn:g}")
        base, src = g.params.default, str(g.path)
        if "params" in s:
            if not isinstance(s["params"], str):
                raise SceneError(file, f"{key}.params", f"must be a parameter file path, got {s['params']!r}")
            pf = Path(s["params"])
            pf = pf if pf.is_absolute() else path.parent / pf
            base, src = load_params_file(pf, g), str(pf)
        segs.append(Segment(dur, g, speed, turn, _with_speed(g, base, speed), src))
    terrain = Terrain()
    if "terrain" in data:
        t = dict(data["terrain"]) if isinstance(data["terrain"], dict) else data["terrain"]
        if isinstance(t, dict) and t.get("kind") == "steps":
            t["kind"] = "step"
        terrain = from_table(t, file=file, key="terrain")
    name = path.stem
    if "course" in data:
        c = data["course"]
        if not isinstance(c, dict) or set(c) - {"name"}:
            raise SceneError(file, "course", "must be a table with at most a name")
        name = str(c.get("name", name))
    if not math.isfinite(sum(s.duration for s in segs)):
        raise SceneError(file, "segment", "durations must be finite")
    return Course(name=name, segments=segs, terrain=terrain, path=path)


def courses_dir() -> Path:
    """The bundled courses (scenes/courses)."""
    from .resources import scenes_dir

    return scenes_dir() / "courses"


def find_course(name_or_path) -> Course:
    """A bundled course by name (scenes/courses/<name>.toml) or a course file path."""
    p = Path(str(name_or_path))
    if p.suffix != ".toml" and not p.exists():
        p = courses_dir() / f"{name_or_path}.toml"
    return load_course(p)
