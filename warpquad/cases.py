"""Batches of (controller, trial) cases: the unit of work of searches, sensitivity runs
and push sweeps, run in one batched rollout here or split over Ray actors
(warpquad.distributed).

A case is a parameter vector and a trial: a start (a seeded perturbation of the standing
pose, or none), an optional push (a force held on a link for a while, in the link's
heading frame), and the window over which its mean forward speed is measured. Every
case's result depends on the case alone, never on the other cases of the batch or its
slot in it: each start has a generator of its own, worlds never share data, and a
world's arithmetic is the same on any thread. So a batch can be split and gathered in
any way and give the same numbers, bit for bit.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, fields

import numpy as np

from .control import schedule
from .control.gait import load_gait
from .errors import WarpquadError
from .morphology import Morphology
from .rollout import Rollout
from .terrain import Terrain

SPEED_RECORD_HZ = 20.0  # pelvis sampling for the speed windows [Hz]


@dataclass
class CaseBatch:
    """n cases (arrays indexed by case). Times in s, forces in N.

    Attributes:
        params: (n, P) controller parameters.
        start_seed: (n,) seed of each case's start perturbation (< 0: the unperturbed
            standing start).
        push_link: (n,) index of the pushed link (-1: no push).
        push_force: (n, 3) the push [N] in the pushed link's heading frame (x forward
            along the ground, y left, z up).
        push_start, push_duration: (n,) [s].
        speed_from, speed_to: (n,) the window of the measured mean forward speed [s].
        seconds: the horizon every case runs (a fallen case stops early, and costs less).
        features_from: accumulate the objective's features from this time [s] (None: no).
        turn_rate: (n,) commanded turn rate [rad/s] (+ = to the left) ...
        turn_start: (n,) ... from this time on [s] (0: from the start); the turn blends in
            at TURN_CHANGE_RATE (control/schedule.py), as a course's turning segment does.
        terrain: None (flat), or one warpquad.terrain.Terrain per case.
    """

    params: np.ndarray
    start_seed: np.ndarray
    push_link: np.ndarray
    push_force: np.ndarray
    push_start: np.ndarray
    push_duration: np.ndarray
    speed_from: np.ndarray
    speed_to: np.ndarray
    turn_rate: np.ndarray
    seconds: float
    turn_start: np.ndarray | None = None
    features_from: float | None = None
    terrain: tuple | None = None

    PER_CASE = (
        "params",
        "start_seed",
        "push_link",
        "push_force",
        "push_start",
        "push_duration",
        "speed_from",
        "speed_to",
        "turn_rate",
        "turn_start",
    )

    def __post_init__(self):
        if self.turn_start is None:
            self.turn_start = np.zeros(len(self.start_seed))

    def __len__(self) -> int:
        return len(self.start_seed)

    @classmethod
    def make(
        cls,
        params,
        *,
        seconds: float,
        start_seed=-1,
        push_link=-1,
        push_force=(0.0, 0.0, 0.0),
        push_start=0.0,
        push_duration=0.0,
        speed_from=None,
        speed_to=None,
        features_from=None,
        turn_rate=0.0,
        turn_start=0.0,
        terrain=None,
    ) -> CaseBatch:
        """A batch from per-case arrays or scalars (broadcast to the number of params rows).
        The speed window defaults to the last third of the horizon."""
        P = np.atleast_2d(np.asarray(params, dtype=float))
        n = len(P)

        def per(x, dtype, shape=()):
            a = np.asarray(x, dtype=dtype)
            return np.broadcast_to(a, (n, *shape)).copy()

        speed_from = 2.0 * seconds / 3.0 if speed_from is None else speed_from
        speed_to = seconds if speed_to is None else speed_to
        b = cls(
            params=P,
            start_seed=per(start_seed, np.int64),
            push_link=per(push_link, np.int64),
            push_force=per(push_force, float, (3,)),
            push_start=per(push_start, float),
            push_duration=per(push_duration, float),
            speed_from=per(speed_from, float),
            speed_to=per(speed_to, float),
            turn_rate=per(turn_rate, float),
            turn_start=per(turn_start, float),
            seconds=float(seconds),
            features_from=features_from,
            terrain=None if terrain is None else tuple(terrain),
        )
        b.check()
        return b

    def check(self):
        """WarpquadError naming the first bad field."""
        n = len(self)
        if self.params.ndim != 2 or len(self.params) != n:
            raise WarpquadError(f"CaseBatch: params must be ({n}, P), got {self.params.shape}")
        for f in self.PER_CASE[1:]:
            a = getattr(self, f)
            if len(a) != n:
                raise WarpquadError(f"CaseBatch: {f} has {len(a)} entries, not {n}")
            if a.dtype.kind == "f" and not np.all(np.isfinite(a)):
                raise WarpquadError(f"CaseBatch: {f} is not finite")
        if not (np.isfinite(self.seconds) and self.seconds > 0):
            raise WarpquadError(f"CaseBatch: seconds must be > 0, got {self.seconds}")
        if np.any(self.speed_to <= self.speed_from) or np.any(self.speed_to > self.seconds + 1e-9):
            raise WarpquadError("CaseBatch: each speed window must lie inside the horizon, from < to")
        if np.any(self.push_duration < 0):
            raise WarpquadError("CaseBatch: push_duration must be >= 0")
        if self.terrain is not None and len(self.terrain) != n:
            raise WarpquadError(f"CaseBatch: terrain must be None or {n} Terrains")

    def take(self, idx) -> CaseBatch:
        """The cases idx (an index array or slice), same horizon."""
        kw = {f.name: getattr(self, f.name) for f in fields(self)}
        for f in self.PER_CASE:
            kw[f] = kw[f][idx]
        if self.terrain is not None:
            kw["terrain"] = tuple(self.terrain[k] for k in np.arange(len(self))[idx])
        return CaseBatch(**kw)


@dataclass
class CaseResults:
    """What each case of a batch did (arrays indexed by case).

    Attributes:
        fallen: (n,) fell (or diverged) before the horizon.
        fall_time: (n,) [s], -1 where it did not fall.
        speed: (n,) mean forward speed (along +x) over the case's window [m/s]; nan if it
            fell first.
        path_speed: (n,) mean speed along the pelvis's path over the window [m/s] (a
            turning case's speed).
        yaw_rate: (n,) mean rate of the pelvis's heading over the window [rad/s].
        features: the objective's in-kernel features (warpquad.features.summarize) per
            case, or None.
        simulated_s: (n,) seconds each case was actually simulated (a fall stops it).
        wall_s: wall time of the batch [s] (for a split batch: the sum of its parts).
    """

    fallen: np.ndarray
    fall_time: np.ndarray
    speed: np.ndarray
    path_speed: np.ndarray = field(default_factory=lambda: np.zeros(0))
    yaw_rate: np.ndarray = field(default_factory=lambda: np.zeros(0))
    features: dict | None = None
    simulated_s: np.ndarray = field(default_factory=lambda: np.zeros(0))
    wall_s: float = 0.0

    def __len__(self) -> int:
        return len(self.fallen)

    @staticmethod
    def concat(parts: list[CaseResults]) -> CaseResults:
        """The results of a batch split into parts, in the parts' order."""
        feats = None
        if parts and parts[0].features is not None:
            feats = {k: np.concatenate([p.features[k] for p in parts]) for k in parts[0].features}
        return CaseResults(
            fallen=np.concatenate([p.fallen for p in parts]),
            fall_time=np.concatenate([p.fall_time for p in parts]),
            speed=np.concatenate([p.speed for p in parts]),
            path_speed=np.concatenate([p.path_speed for p in parts]),
            yaw_rate=np.concatenate([p.yaw_rate for p in parts]),
            features=feats,
            simulated_s=np.concatenate([p.simulated_s for p in parts]),
            wall_s=float(sum(p.wall_s for p in parts)),
        )


def _path_and_turn(tr, batch):
    """Per case: path speed [m/s] and heading rate [rad/s] of the pelvis over its window."""
    pel, quat = tr.body("pelvis")
    w_, x_, y_, z_ = np.moveaxis(quat, -1, 0)
    yaw = np.unwrap(np.arctan2(2 * (w_ * z_ + x_ * y_), 1 - 2 * (y_ * y_ + z_ * z_)), axis=0)
    n = tr.worlds
    ps, yr = np.full(n, np.nan), np.full(n, np.nan)
    for w in range(n):
        sel = (tr.time >= batch.speed_from[w]) & (tr.time <= batch.speed_to[w])
        if sel.sum() >= 2:
            t = tr.time[sel]
            ps[w] = np.linalg.norm(np.diff(pel[sel, w, :2], axis=0), axis=1).sum() / (t[-1] - t[0])
            yr[w] = (yaw[sel, w][-1] - yaw[sel, w][0]) / (t[-1] - t[0])
    return ps, yr


class LocalRunner:
    """Runs CaseBatches in this process: one batched Rollout per batch (reused while the
    batch size stays the same, so the arrays are built once), sized to the batch exactly:
    a batch is never padded."""

    def __init__(self, dog: Morphology, gait, *, threads=None, device: str = "cpu"):
        from .course import Course

        self.dog = dog
        # a course runs its own schedule and terrain: the cases' params then only time
        # the pushes (use course_params()), their turn rates and terrains are ignored
        self.course = gait if isinstance(gait, Course) else None
        self.task = gait if self.course is not None else load_gait(gait)
        self.gait = self.course.gait if self.course is not None else self.task
        self.threads = threads
        self.device = device
        self.stop_fallen = True  # a fallen case stops costing time (False only to measure the saving)
        self._rollout: Rollout | None = None

    def _rollout_for(self, n: int) -> Rollout:
        if self._rollout is None or self._rollout.worlds != n:
            if self._rollout is not None:
                self._rollout.close()
            self._rollout = Rollout(self.dog, self.task, worlds=n, threads=self.threads, device=self.device)
        return self._rollout

    def run(self, batch: CaseBatch) -> CaseResults:
        """Simulate every case of the batch; fallen cases stop where they fell."""
        n = len(batch)
        if n == 0:
            return CaseResults(np.zeros(0, bool), np.zeros(0), np.zeros(0), features=None)
        t0 = time.perf_counter()
        r = self._rollout_for(n)
        if self.course is not None:
            r.reset(None, start_seeds=batch.start_seed)  # the course's schedule and terrain
        else:
            r.reset(batch.params, start_seeds=batch.start_seed)
            ts = batch.turn_start
            late = (batch.turn_rate != 0) & (ts > 0)
            if np.any(late):
                # straight until turn_start, then the turn: a second segment of the same
                # parameters (only the turn rate blends), for those cases alone (a case
                # runs the same whatever else its batch holds)
                P2 = np.repeat(batch.params[:, None, :], 2, axis=1)
                seg_t0 = np.stack([np.zeros(n), np.where(late, ts, 0.0)], axis=1)
                turn = np.stack([np.where(late, 0.0, batch.turn_rate), batch.turn_rate], axis=1)
                r.schedule = schedule.build(seg_t0, P2, turn, r.sim.device, nseg=np.where(late, 2, 1))
            elif np.any(batch.turn_rate != 0):
                r.schedule.turn.assign(batch.turn_rate.reshape(n, 1).astype(np.float32))
            r.sim.set_ground(list(batch.terrain) if batch.terrain is not None else Terrain())
        r.sim.clear_pushes()
        for link in np.unique(batch.push_link[batch.push_link >= 0]):
            sel = np.flatnonzero((batch.push_link == link) & (batch.push_duration > 0))
            if sel.size:
                r.sim.add_push(
                    int(link),
                    batch.push_force[sel],
                    batch.push_start[sel],
                    batch.push_duration[sel],
                    worlds=sel,
                    frame="heading",
                )
        tr = r.run(
            batch.seconds, record_hz=SPEED_RECORD_HZ, features_from=batch.features_from, stop_fallen=self.stop_fallen
        )
        steps = r.sim.device_state.step_count.numpy()
        x = tr.body("pelvis")[0][:, :, 0]  # (T, n) forward position [m]
        speed = np.array(
            [
                (np.interp(batch.speed_to[w], tr.time, x[:, w]) - np.interp(batch.speed_from[w], tr.time, x[:, w]))
                / (batch.speed_to[w] - batch.speed_from[w])
                for w in range(n)
            ]
        )
        fell_early = tr.fallen & ((tr.fall_time < batch.speed_to) | tr.diverged)
        speed = np.where(fell_early, np.nan, speed)
        path_speed, yaw_rate = _path_and_turn(tr, batch)
        return CaseResults(
            fallen=tr.fallen.copy(),
            fall_time=np.where(tr.fallen, tr.fall_time, -1.0),
            speed=speed,
            path_speed=np.where(fell_early, np.nan, path_speed),
            yaw_rate=np.where(fell_early, np.nan, yaw_rate),
            features=tr.features,
            simulated_s=steps * r.sim.dt,
            wall_s=time.perf_counter() - t0,
        )

    def for_gait(self, gait) -> LocalRunner:
        """A runner of another gait with this one's dog, threads and device (close it
        too; RayRunner.for_gait shares its actors the same way)."""
        return LocalRunner(self.dog, gait, threads=self.threads, device=self.device)

    def close(self):
        """Stop the worker threads."""
        if self._rollout is not None:
            self._rollout.close()
            self._rollout = None


def run_batch(dog: Morphology, task, batch: CaseBatch, *, runner=None, threads=None, device: str = "cpu"):
    """Run a batch on `runner` (a LocalRunner or a distributed RayRunner, kept open for
    the caller), or, without one, on a LocalRunner of `task` made for this batch alone."""
    if runner is not None:
        return runner.run(batch)
    own = LocalRunner(dog, task, threads=threads, device=device)
    try:
        return own.run(batch)
    finally:
        own.close()
