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
from one segment into the next over one and a half strides of the new gait, its speed at
up to 1.0 m/s^2 up and 0.75 down (warpquad.control.schedule; a gait file's [transition]
table may set its own, as the rotary gallop's 3 strides and 0.75 m/s^2), through the
gaits of the speed ladder between them when there are any (transition_chain); a passage
through them, and a gait change within a turn, blends at the old 3 strides and 0.75
m/s^2 (passage_transition). A
Course goes wherever a gait goes: Rollout, rollout(), the case runners and so the push
sweeps.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from itertools import pairwise
from pathlib import Path

import numpy as np

from .control.gait import Gait, load_gait, load_params_file
from .errors import SceneError
from .io import number, read_toml
from .resources import shown_path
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
        """(t0 (K,), params (K, P), turn (K,) [rad/s], timing (K, 4)) for
        warpquad.control.schedule: each segment from its start, after the gaits its
        transition passes through (transition_chain), each of those held until its speed
        and turn ramps are over; where the gait and the turn rate both change, the gait
        first (at the gentler rate), then the turn. timing: how each entry blends in from
        the one before (schedule.segment_timing) with its gait's [transition] table, or
        the passages' rates (passage_transition) in a passage and in a gait change
        within a turn."""
        from .control.schedule import segment_timing

        # the entries: (segment, params, turn rate [deg/s], transition); a segment's last
        # entry is its own, the ones before it the steps of its passage
        entries = []
        for k, seg in enumerate(self.segments):
            own = seg.gait.transition  # how the segment's own entry blends in
            if k > 0:
                prev = self.segments[k - 1]
                # where the gait and the turn rate both change, the gait changes at the gentler
                # of the two rates (straight if they turn opposite ways), the turn after it
                sequenced = prev.gait.name != seg.gait.name and prev.turn_rate != seg.turn_rate
                hold = seg.turn_rate
                if sequenced:
                    gentle = min(abs(prev.turn_rate), abs(seg.turn_rate))
                    hold = gentle * math.copysign(1.0, seg.turn_rate) if prev.turn_rate * seg.turn_rate > 0 else 0.0
                chain = transition_chain(prev, seg)
                for g in chain:
                    p = _with_speed(g, g.params.default, g.target_speed)
                    entries.append((k, p, hold, passage_transition(g.transition)))
                if chain or sequenced:
                    own = passage_transition(seg.gait.transition)
                if sequenced:
                    entries.append((k, seg.params, hold, own))
                    own = seg.gait.transition  # then only the turn rate changes
            entries.append((k, seg.params, seg.turn_rate, own if k > 0 else None))
        P, r = np.stack([e[1] for e in entries]), np.radians([e[2] for e in entries])
        timing = segment_timing(P, r, [e[3] for e in entries])
        # a passage's step is held until its speed and turn ramps are over (its gait's
        # blend, lag included, ends within the speed ramp); the passage takes at most
        # CHAIN_SHARE of the segment it leads into
        held = np.maximum(timing[:, 2], timing[:, 3]).astype(float)
        t0 = np.zeros(len(entries))
        of = np.array([e[0] for e in entries])
        for k, (seg, start) in enumerate(zip(self.segments, self.starts)):
            *steps, own_entry = np.flatnonzero(of == k)
            squeeze = min(1.0, CHAIN_SHARE * seg.duration / max(float(held[steps].sum()), 1e-9))
            t = float(start)
            for j in steps:
                t0[j] = t
                t += held[j] * squeeze
            t0[own_entry] = t
        return t0, P, r, timing

    def via(self, k: int) -> list[str]:
        """Names of the gaits the transition into segment k passes through ([] for k = 0)."""
        return [] if k == 0 else [g.name for g in transition_chain(self.segments[k - 1], self.segments[k])]

    def describe(self) -> dict:
        """JSON-ready description."""
        return {
            "name": self.name,
            "path": shown_path(self.path) if self.path else None,
            "duration_s": self.duration,
            "terrain": self.terrain.describe(),
            "segments": [
                {
                    "duration": s.duration,
                    "gait": s.gait.name,
                    "speed": s.speed,
                    "turn_rate": s.turn_rate,
                    "params": shown_path(s.params_source) if s.params_source else s.params_source,
                }
                for s in self.segments
            ],
        }


# The gaits a dog passes through as its speed changes, in order (Hildebrand's gait
# studies; the tour climbs and descends them). A transition between two segments whose
# speeds have ladder gaits between them passes through those gaits, each at its hand-set
# speed and held for its own blend: a direct blend from a gallop at 4.5-5.5 m/s into the
# trot, pace or walk, or from the walk into the rotary gallop, fell in 3-4 of 4 starts
# (every pair of the six, 5 s then 6 s, 4 starts); through the gaits between, in none
# (docs/skills.md). The pace is no rung: dogs pace between the walk and the trot, but
# the chain runs through the trot's 2 m/s as the tour's pace -> trot does.
LADDER = ("walk", "trot", "canter", "transverse_gallop", "rotary_gallop")
# A passage takes at most this share of the segment it leads into (squeezed to fit, its
# blends then quicker than their rates): squeezed into half, 10 of the 120 starts of the
# transition matrix fell (the walk and pace into the rotary gallop, the rotary gallop
# into the walk and pace); given the whole segment, none.
CHAIN_SHARE = 1.0
# Every blend of a passage (into the gaits it passes through and into the segment's own)
# runs at least this slowly: over this many strides of its gait, its speed rising at no
# more than this [m/s^2] (the 3-stride, 0.75-m/s^2 blends every transition had before the
# quicker defaults of control/schedule.py), so a passage takes as long as it did. Holding
# each gait passed through as long but blending into the next one quickly, 2 of the
# transition matrix's 240 starts fell (trot -> canter -> the gallops: the canter had not
# settled when the gallop's blend began); at these rates, none. A gait change in a turn
# (sequenced: the gait, then the turn rate) blends at these rates too: a canter turning at
# 20 deg/s into a straight transverse gallop fell in 15 of 16 starts at the quick rates.
PASSAGE_BLEND_STRIDES = 3.0
PASSAGE_SPEED_UP_RATE = 0.75


def passage_transition(own: dict) -> dict:
    """A blend's transition settings inside a passage: the gait's own (its [transition]
    table, else control/schedule.py's defaults), but at least PASSAGE_BLEND_STRIDES and
    at most PASSAGE_SPEED_UP_RATE; its slowing lag its own (None: blend_timing's default)."""
    from .control import schedule

    return {
        "blend_strides": max(own.get("blend_strides", schedule.BLEND_STRIDES), PASSAGE_BLEND_STRIDES),
        "speed_up_rate": min(own.get("speed_up_rate", schedule.SPEED_UP_RATE), PASSAGE_SPEED_UP_RATE),
        "slowing_lag": own.get("slowing_lag"),
    }


def transition_chain(prev: Segment, seg: Segment) -> list[Gait]:
    """The ladder gaits (hand-set) a transition from segment prev into segment seg passes
    through: those of another gait than either end whose target speed lies strictly
    between the two segments' speeds (and, where both ends are ladder gaits, whose rung
    lies between theirs), in the order the speed passes them. None within one gait (a
    trot asked to go faster stays a trot)."""
    if prev.gait.name == seg.gait.name:
        return []
    lo, hi = sorted((prev.speed, seg.speed))
    names = [n for n in LADDER if n not in (prev.gait.name, seg.gait.name)]
    if prev.gait.name in LADDER and seg.gait.name in LADDER:
        # two rungs: only the rungs between them (a trot at 3.5 m/s slows to a walk
        # without cantering on the way)
        a, b = sorted((LADDER.index(prev.gait.name), LADDER.index(seg.gait.name)))
        names = [n for n in names if a < LADDER.index(n) < b]
    between = [g for g in (load_gait(n) for n in names) if lo < g.target_speed < hi]
    return sorted(between, key=lambda g: g.target_speed, reverse=seg.speed < prev.speed)


def spread_delay(course: Course, worlds: int) -> np.ndarray:
    """(worlds,) [s] Rollout.reset's course_delay that switches world w at w / worlds of
    the first segment's stride later than world 0: the switches spread evenly over its
    gait cycle. (A course's starts differ only by small perturbations, which die out in a
    gait's first seconds: without a spread every start meets its transitions at the same
    phase.)"""
    s0 = course.segments[0]
    return np.arange(worlds) / worlds * float(s0.params[s0.gait.params.index("stride_period")])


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
            # an unknown name or an unreadable file is the course's error; a gait file that
            # reads but is malformed keeps its own file and key, prefixed with the segment's
            if e.file in (s["gait"], spec) and e.key in ("-", "gait"):
                raise SceneError(file, f"{key}.gait", f"{s['gait']!r}: {e.problem}") from None
            raise SceneError(file, f"{key}.gait", f"{e.file}: {e.key}: {e.problem}") from None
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
            try:
                base, src = load_params_file(pf, g), str(pf)
            except SceneError as e:
                where = "" if e.key == "-" else f"{e.key}: "
                raise SceneError(
                    file, f"{key}.params", f"{s['params']!r} (for gait {g.name}): {where}{e.problem}"
                ) from None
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
    course = Course(name=name, segments=segs, terrain=terrain, path=path)
    n = len(course.schedule()[0])
    if n > MAX_SEGMENTS:
        raise SceneError(
            file, "segment", f"at most {MAX_SEGMENTS} segments with the transitions' gaits between, got {n}"
        )
    return course


def courses_dir() -> Path:
    """The bundled courses (scenes/courses)."""
    from .resources import scenes_dir

    return scenes_dir() / "courses"


def find_course(name_or_path) -> Course:
    """A bundled course by name (scenes/courses/<name>.toml) or a course file path; a
    path that does not exist but names a bundled file (scenes/courses/tour.toml, given from
    outside the repository) is the bundled one."""
    p = Path(str(name_or_path))
    if not p.exists():
        if p.suffix != ".toml":
            p = courses_dir() / f"{name_or_path}.toml"
        elif p.parent.name == "courses" and (courses_dir() / p.name).exists():
            p = courses_dir() / p.name
    return load_course(p)


# ---------------------------------------------------------------------------------------
# What a run of a course did

SETTLE_PHASE_TOL = 0.1  # a stride follows the gait graph when every footfall phase is this close [cycles]
SETTLE_SPEED_TOL = 0.1  # ... and its mean speed this close to the target (relative)


def _yaw(quat: np.ndarray) -> np.ndarray:
    """Heading angle [rad] of (..., 4) w-x-y-z quaternions: their x axis on the ground."""
    w, x, y, z = np.moveaxis(quat, -1, 0)
    return np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def _in(td: np.ndarray, t0: float, t1: float) -> np.ndarray:
    """The touch-down times td [s] in [t0, t1)."""
    return td[(td >= t0) & (td < t1)]


def stride_errors(traj, world: int, seg: Segment, t0: float, t1: float):
    """The segment's left-hind strides: (LH touch-down times (S+1,) [s], each stride's worst
    footfall-phase error against the gait graph (S,) [cycles; inf where a foot made no
    footfall], each stride's mean speed along the pelvis's path (S,) [m/s]).

    Footfalls are Trajectory.touchdowns' (a contact's flicker inside a stance or just
    after lift-off is no footfall: the gait measures use the same rule). A foot's error
    in a stride is that of its footfall nearest the instant the gait graph puts it at,
    taken within half a stride either side: a foot due at phase 0 (the trot's RF) lands
    a little before or after the LH and either way belongs to this stride."""
    feet = [traj.touchdowns(world, f) for f in range(4)]
    lh = _in(feet[2], t0, t1)
    expected = seg.gait.footfall_phase(seg.params)
    pel = traj.body("pelvis")[0][:, world, :2]
    err, speed = [], []
    for a, b in pairwise(lh):
        worst = 0.0
        for f in (0, 1, 3):
            due = a + expected[f] * (b - a)
            near = _in(feet[f], due - 0.5 * (b - a), due + 0.5 * (b - a))
            if len(near) == 0:
                worst = np.inf
                break
            worst = max(worst, float(np.min(np.abs(near - due))) / (b - a))
        err.append(worst)
        sel = (traj.time >= a) & (traj.time <= b)
        speed.append(np.linalg.norm(np.diff(pel[sel], axis=0), axis=1).sum() / (b - a))
    return lh, np.array(err), np.array(speed)


def settle_times(traj, world: int, seg: Segment, t0: float, t1: float) -> dict:
    """Seconds from the segment's start to the first stride from which every stride of the
    segment follows its gait graph (footfall phases within SETTLE_PHASE_TOL; "graph"), runs
    at its speed (within SETTLE_SPEED_TOL; "speed"), and both ("settle", the course's
    measure); nan where the segment never settles so. The parts say what holds a transition
    back: the gait graph's blend, or the speed's ramp and the gait's own speed error."""
    lh, err, speed = stride_errors(traj, world, seg, t0, t1)
    graph = err <= SETTLE_PHASE_TOL
    at_speed = np.abs(speed / seg.speed - 1.0) <= SETTLE_SPEED_TOL

    def first_of_the_rest(ok):
        if len(lh) < 3 or not ok[-1]:
            return float("nan")
        bad = np.flatnonzero(~ok)
        return float(lh[0 if bad.size == 0 else bad[-1] + 1] - t0)

    return {
        "settle": first_of_the_rest(graph & at_speed),
        "graph": first_of_the_rest(graph),
        "speed": first_of_the_rest(at_speed),
    }


def settle_time(traj, world: int, seg: Segment, t0: float, t1: float) -> float:
    """Seconds from the segment's start to the first stride from which every stride of the
    segment follows its gait graph (footfall phases within SETTLE_PHASE_TOL) at its speed
    (within SETTLE_SPEED_TOL); nan if the segment never settles (settle_times' "settle")."""
    return settle_times(traj, world, seg, t0, t1)["settle"]


def _slowest(settle_s: np.ndarray, T: float):
    """The slowest of the standing worlds' settling times [s] in strides of T [s]; None if
    there are none, or one never settles."""
    return float(np.max(settle_s)) / T if settle_s.size and np.all(np.isfinite(settle_s)) else None


def analyze(traj, course: Course, delay=None) -> dict:
    """Per world: fallen, fall_time; per segment: gait, via (the gaits its transition passes
    through), speed_target, speed, turn_rate_target,
    turn_rate (deg/s; speed and turn rate over the segment's second half, mean over the
    worlds that stand through it, and per world), settle_s (median over standing worlds,
    and per world), strides_to_settle (the slowest standing world's), and its parts
    strides_to_graph and strides_to_speed (settle_times: the gait graph alone, the speed
    alone; the slowest standing world's, None if one never settles). delay: (worlds,)
    [s], as Rollout.reset's course_delay (world w's segments after the first start that
    much later; None: none)."""
    worlds = traj.worlds
    delay = np.zeros(worlds) if delay is None else np.asarray(delay, dtype=float).reshape(worlds)
    pel, quat = traj.body("pelvis")
    yaw = np.unwrap(_yaw(quat), axis=0)
    segs = []
    for k, (seg, start) in enumerate(zip(course.segments, course.starts)):
        t0w = start + (delay if k > 0 else np.zeros(worlds))  # (worlds,) each world's segment start [s]
        t1w = start + seg.duration + delay
        up = ~(traj.fallen & (traj.fall_time < t1w))
        sp, tr, st = np.full(worlds, np.nan), np.full(worlds, np.nan), np.full(worlds, np.nan)
        st_graph, st_speed = np.full(worlds, np.nan), np.full(worlds, np.nan)
        for w in range(worlds):
            half = (traj.time >= t0w[w] + 0.5 * (t1w[w] - t0w[w])) & (traj.time <= t1w[w])
            if not up[w] or half.sum() < 2:
                continue
            tt = traj.time[half]
            seg_p = pel[half, w, :2]
            sp[w] = np.linalg.norm(np.diff(seg_p, axis=0), axis=1).sum() / (tt[-1] - tt[0])
            tr[w] = np.degrees(np.polyfit(tt, yaw[half, w], 1)[0])
            parts = settle_times(traj, w, seg, t0w[w], t1w[w])
            st[w], st_graph[w], st_speed[w] = parts["settle"], parts["graph"], parts["speed"]
        T = float(seg.params[seg.gait.params.index("stride_period")])

        def mean(x):
            x = x[np.isfinite(x)]
            return float(x.mean()) if x.size else None

        settle = st[np.isfinite(st)]
        segs.append(
            {
                "segment": k,
                "gait": seg.gait.name,
                "via": course.via(k),
                "start_s": float(start),
                "duration_s": seg.duration,
                "speed_target": seg.speed,
                "speed": mean(sp),
                "speed_by_world": [None if not np.isfinite(x) else float(x) for x in sp],
                "turn_rate_target": seg.turn_rate,
                "turn_rate": mean(tr),
                "turn_rate_by_world": [None if not np.isfinite(x) else float(x) for x in tr],
                "settle_s": float(np.median(settle)) if settle.size == up.sum() and settle.size else None,
                "settle_s_by_world": [None if not np.isfinite(x) else float(x) for x in st],
                "stride_period_s": T,
                "strides_to_settle": _slowest(st[up], T),
                # its parts: the gait graph alone, the speed alone (settle_times)
                "strides_to_graph": _slowest(st_graph[up], T),
                "strides_to_speed": _slowest(st_speed[up], T),
            }
        )
    return {
        "course": course.describe(),
        "worlds": [
            {
                "world": w,
                "fallen": bool(traj.fallen[w]),
                "fall_time": float(traj.fall_time[w]) if traj.fallen[w] else None,
            }
            for w in range(worlds)
        ],
        "segments": segs,
    }


def format_analysis(res: dict) -> str:
    """A text table of analyze()'s result."""
    c = res["course"]
    fell = [w for w in res["worlds"] if w["fallen"]]
    when = ", ".join(f"{w['fall_time']:.1f}" for w in fell)
    lines = [
        f"course {c['name']}: {c['duration_s']:g} s, terrain {c['terrain']['kind']}, {len(res['worlds'])} "
        f"world(s), {len(fell)} fell" + (f" (at {when} s)" if fell else ""),
        "  seg  gait               speed [m/s] (target)   turn [deg/s] (target)   settled after [s] (strides; "
        "gait graph / speed alone)",
    ]

    def f(x, fmt):
        return "-" if x is None else format(x, fmt)

    for s in res["segments"]:
        strides = ""
        if s["strides_to_settle"] is not None:
            parts = f"; {f(s['strides_to_graph'], '.1f')} / {f(s['strides_to_speed'], '.1f')}" if s["segment"] else ""
            strides = f" ({s['strides_to_settle']:.1f}{parts})"
        via = f"  via {', '.join(s['via'])}" if s.get("via") else ""
        lines.append(
            f"  {s['segment']:3d}  {s['gait']:18s} {f(s['speed'], '.2f'):>6s} ({s['speed_target']:g})"
            f"{'':12s}{f(s['turn_rate'], '.1f'):>6s} ({s['turn_rate_target']:g}){'':12s}"
            f"{f(s['settle_s'], '.2f')}{strides}{via}"
        )
    return "\n".join(lines)
