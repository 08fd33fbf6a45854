"""Robustness: how hard a push each gait survives (Coros et al. 2011, Sec. 6).

The paper's test pushes the front and the rear leg frame (chest, pelvis) from the front,
the back, the left and the right: 8 perturbations. Here each is a constant force held for
`duration` seconds at the link's centre of mass, given in the link's heading frame (so a
push from the left is sideways whatever the dog's yaw), starting at one of several gait
phases once the gait has settled.

A push is survived when, counted from the end of the push,
  - the dog does not fall within `recover` seconds (5 s), and
  - its mean forward speed over the last `speed_window` seconds (2 s) of that interval is
    within `speed_tol` (20%) of the gait's target speed.

sweep() finds, for every (push, phase), the largest force F such that every force up to
F survives, on a ladder of `tol` steps (5, 10, 15, ... N up to `max_force`): each round
runs one batched rollout of the next `forces_per_round` rungs for every case that has not
yet failed, and a case stops at its first failure. Survival is not monotone in force (a
push that lands a foot well can be survived at 130 N and one that does not can fail at
90), so a bisection, which tries few forces, can report a force above one that fails:
it gave the trot's hand-set 130 N where the ladder finds a failure at 90. The weakest
phase sets each push's result. grid() runs a forces x phases table for plots.

All worlds start from the same unperturbed standing pose, so, before its push, every
world is the same dog; the result is deterministic (the rollouts are bit-identical
whatever the batch size or thread count).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from .cases import CaseBatch, run_batch
from .constants import STEP_HEIGHTS
from .control.gait import load_gait
from .errors import WarpquadError
from .morphology import Morphology
from .rollout import Rollout

LEG_FRAMES = {"front": "chest", "rear": "pelvis"}  # leg frame -> pushed link
# direction = the side the push comes from; the unit force in the heading frame (x fwd, y left)
DIRECTIONS = {
    "front": (-1.0, 0.0, 0.0),  # from ahead: pushes the dog backwards
    "back": (1.0, 0.0, 0.0),  # from behind: pushes it forwards
    "left": (0.0, -1.0, 0.0),  # from its left side: pushes it to its right
    "right": (0.0, 1.0, 0.0),  # from its right side: pushes it to its left
}
PUSHES = tuple((lf, d) for lf in LEG_FRAMES for d in DIRECTIONS)  # the 8, in table order


@dataclass
class SweepConfig:
    """Settings of a push sweep (times in s, forces in N)."""

    duration: float = 0.2  # how long the force is held [s]
    phases: int = 4  # push start phases, evenly spread over the gait cycle
    settle: float = 4.0  # earliest push start [s]: the speed ramp is over and the gait steady
    recover: float = 5.0  # the dog must not fall for this long after the push [s]
    speed_window: float = 2.0  # mean speed measured over the last part of `recover` [s]
    speed_tol: float = 0.2  # relative speed error allowed at the end
    # top of the ladder [N]; survived there -> reported as ">=" (above the 150-N target and
    # every weakest push measured; a 2000-N top would cost 400 rungs at 5 N)
    max_force: float = 200.0
    tol: float = 5.0  # the ladder's step [N]
    forces_per_round: int = 8  # rungs per case in each batched rollout
    record_hz: float = 20.0  # pelvis sampling for the speed check [Hz]

    def check(self):
        """WarpquadError naming the bad setting."""
        for k in ("duration", "settle", "recover", "speed_window", "max_force", "tol", "record_hz"):
            v = getattr(self, k)
            if not (math.isfinite(v) and v > 0):
                raise WarpquadError(f"push sweep: {k} must be > 0, got {v}")
        if self.speed_window > self.recover:
            raise WarpquadError(f"push sweep: speed_window {self.speed_window} must not exceed recover {self.recover}")
        if not 0 < self.speed_tol < 1:
            raise WarpquadError(f"push sweep: speed_tol must be in (0, 1), got {self.speed_tol}")
        if self.max_force < self.tol:  # the ladder would have no rung
            raise WarpquadError(f"push sweep: max_force {self.max_force:g} N must be >= tol {self.tol:g} N")
        if self.phases < 1 or self.forces_per_round < 1:
            raise WarpquadError("push sweep: phases and forces_per_round must be >= 1")


def task_of(gait_or_course):
    """(task, Gait, default params (P,)): a gait name/file/Gait, or a Course (its first
    segment's gait and parameters time the pushes; the course's schedule and terrain run)."""
    from .course import Course

    if isinstance(gait_or_course, Course):
        return gait_or_course, gait_or_course.gait, gait_or_course.segments[0].params
    g = load_gait(gait_or_course)
    return g, g, g.params.default


def push_start(gait, params, phase, settle: float) -> np.ndarray:
    """Push start times [s] at gait phase(s) `phase` (fractions of the cycle) of the first
    gait cycle that begins after `settle` [s] (the gait phase is a clock: phi = t / T mod 1).
    params: (P,) or (n, P)."""
    T = np.asarray(params, dtype=float)[..., gait.params.index("stride_period")]
    return np.ceil(settle / T - 1e-9) * T + np.asarray(phase, dtype=float) * T


def weakest_force(sweep_result: dict) -> float:
    """The weakest of a sweep's 8 pushes [N]: the smallest max_force over its rows (each
    already the weakest of its phases). The bench's and the gate's headline figure."""
    return float(min(p["max_force"] for p in sweep_result["pushes"]))


def _judge(traj, t_end, target: float, cfg: SweepConfig):
    """The survival criterion per world, judged at t_end [s] (scalar or (W,)): (survived,
    fell before t_end, mean forward speed [m/s] over [t_end - speed_window, t_end])."""
    t_end = np.broadcast_to(np.asarray(t_end, dtype=float), (traj.worlds,))
    x = traj.body("pelvis")[0][:, :, 0]  # (T, W) forward position [m]
    speed = np.array(
        [
            (np.interp(t_end[w], traj.time, x[:, w]) - np.interp(t_end[w] - cfg.speed_window, traj.time, x[:, w]))
            / cfg.speed_window
            for w in range(traj.worlds)
        ]
    )
    fell = traj.fallen & ((traj.fall_time < t_end) | traj.diverged)
    return ~fell & (np.abs(speed - target) <= cfg.speed_tol * target), fell, speed


def push_cases(gait, params, link, direction, phase, force, cfg: SweepConfig) -> tuple[CaseBatch, np.ndarray]:
    """(CaseBatch, judge time [s] per case) of push cases from the unperturbed standing start.

    Case i: controller params[i] ((n, P), or (P,) for all), a push on link index link[i]
    along direction[i] (a horizontal unit vector in the link's heading frame: +x the
    direction the link faces, +y its left), starting at phase[i] (fraction of the cycle)
    of the first gait cycle after cfg.settle, force[i] [N] held cfg.duration. Judged at
    the end of the recovery: no fall before it, and the mean forward speed over its last
    cfg.speed_window within cfg.speed_tol of the target. gait may be a Course (see task_of)."""
    task, gait, p0 = task_of(gait)
    force = np.atleast_1d(np.asarray(force, dtype=float))
    n = force.size
    if task is gait:
        P = gait.params.batch(params, n)
    else:  # a course's parameters are its segments' (speeds beyond a gait's search bounds included)
        P = np.tile(p0 if params is None else np.asarray(params, dtype=float).reshape(-1, len(p0))[0], (n, 1))
    t_push = push_start(gait, P, phase, cfg.settle)
    t_end = t_push + cfg.duration + cfg.recover
    d = np.broadcast_to(np.asarray(direction, dtype=float), (n, 3))
    batch = CaseBatch.make(
        P,
        seconds=float(t_end.max()),
        start_seed=-1,
        push_link=link,
        push_force=d * force[:, None],
        push_start=t_push,
        push_duration=cfg.duration,
        speed_from=t_end - cfg.speed_window,
        speed_to=t_end,
    )
    return batch, t_end


def judge(res, t_end, target: float, cfg: SweepConfig, *, along_path: bool = False):
    """The survival criterion per case (CaseResults, judge times (n,) [s]): (survived,
    fell before the judge time, mean speed [m/s] over the end window: forward, or along
    the pelvis's path for a course, which may turn)."""
    fell = res.fallen & (res.fall_time < t_end)
    speed = res.path_speed if along_path else res.speed
    ok = ~fell & np.isfinite(speed) & (np.abs(speed - target) <= cfg.speed_tol * target)
    return ok, fell, speed


def run_cases(
    dog: Morphology,
    gait,
    params,
    push,
    phase,
    force,
    cfg: SweepConfig,
    *,
    threads=None,
    device: str = "cpu",
    runner=None,
) -> dict:
    """One batch of the sweep's push cases; which were survived.

    Case i: controller params[i] ((n, P), or (P,) for all), push index push[i] (into
    PUSHES), start phase phase[i] (fraction of the cycle), force force[i] [N] held for
    cfg.duration. runner: a CaseBatch runner (default in-process; see
    warpquad.distributed).

    Returns per case: survived, fallen (within the recovery time), speed [m/s] over the
    end window, fall_time [s] (-1: none), push_start [s]; and "seconds" simulated."""
    push = np.atleast_1d(np.asarray(push, dtype=int))
    links = np.array([dog.link_index(LEG_FRAMES[PUSHES[k][0]]) for k in push])
    dirs = np.array([DIRECTIONS[PUSHES[k][1]] for k in push], dtype=float)
    return _run(
        dog,
        gait,
        *push_cases(gait, params, links, dirs, phase, force, cfg),
        cfg,
        threads=threads,
        device=device,
        runner=runner,
    )


def _run(dog, gait, batch, t_end, cfg, *, threads, device, runner) -> dict:
    task, g, _ = task_of(gait)
    res = run_batch(dog, task, batch, runner=runner, threads=threads, device=device)
    target = batch.params[:, g.params.index("speed")] if task is not g else g.target_speed
    ok, fell, speed = judge(res, t_end, target, cfg, along_path=task is not g)
    return {
        "survived": ok,
        "fallen": fell,
        "speed": speed,
        "push_start": batch.push_start,
        "fall_time": res.fall_time,
        "seconds": batch.seconds,
        "simulated_s": float(res.simulated_s.sum()),
    }


class _Batch:
    """One controller's push cases, run batch by batch, with the work counted."""

    def __init__(self, dog: Morphology, gait, params, cfg: SweepConfig, *, threads=None, device="cpu", runner=None):
        self.task, self.gait, p0 = task_of(gait)
        self.dog, self.cfg = dog, cfg
        self.runner = runner
        self.params = self.gait.params.batch(params, 1)[0] if self.task is self.gait else p0
        self.phases = np.arange(cfg.phases) / cfg.phases
        self.starts = push_start(self.gait, self.params, self.phases, cfg.settle)
        self.threads, self.device = threads, device
        self.mass = dog.total_mass
        self.rollouts = 0
        self.sim_seconds = 0.0

    def run(self, push: np.ndarray, phase: np.ndarray, force: np.ndarray) -> dict:
        """Cases: push index, phase index (into self.phases), force [N]."""
        out = run_cases(
            self.dog,
            self.task,
            self.params,
            push,
            self.phases[phase],
            force,
            self.cfg,
            threads=self.threads,
            device=self.device,
            runner=self.runner,
        )
        self.rollouts += len(force)
        self.sim_seconds += len(force) * out["seconds"]
        return out


def _result_rows(
    best: np.ndarray, failed: np.ndarray, censored: np.ndarray, cfg: SweepConfig, mass: float, baseline_ok: np.ndarray
) -> list[dict]:
    rows = []
    for k, (lf, d) in enumerate(PUSHES):
        weakest = int(np.argmin(best[k]))
        f = float(best[k, weakest])
        rows.append(
            {
                "leg_frame": lf,
                "direction": d,
                "link": LEG_FRAMES[lf],
                "max_force": f,  # [N], weakest phase
                "impulse": f * cfg.duration,  # [N s]
                "delta_v": f * cfg.duration / mass,  # [m/s] of the whole body
                "at_search_limit": bool(censored[k, weakest]),  # survived max_force: a lower bound
                # [N] the first rung that failed
                "failed_force": None if censored[k, weakest] else float(failed[k, weakest]),
                "weakest_phase": weakest / cfg.phases,
                # per phase, the ladder's force reached (a phase stops at the weakest's failure)
                "max_force_by_phase": [float(x) for x in best[k]],
                "survives_unpushed": bool(baseline_ok[weakest]),
            }
        )
    return rows


def sweep(
    dog: Morphology,
    gait,
    params=None,
    duration: float = 0.2,
    *,
    phases: int = 4,
    max_force: float = 200.0,
    tol: float = 5.0,
    forces_per_round: int = 8,
    config: SweepConfig | None = None,
    threads=None,
    device: str = "cpu",
    progress=None,
    runner=None,
) -> dict:
    """Largest push force F [N] held for `duration` [s] such that the dog survives every
    force up to F (on a ladder of `tol` steps), for each of the 8 pushes (front/rear leg
    frame x front/back/left/right), weakest start phase.

    Args:
        dog: the Morphology.
        gait: gait name, file or Gait.
        params: controller parameters (P,); None = the gait's defaults.
        duration, phases, max_force, tol, forces_per_round: see SweepConfig (config, if
            given, overrides them all).
        progress: callback(round, the ladder's force reached [N], rollouts so far), after each round.
        runner: a CaseBatch runner (default in-process; see warpquad.distributed).

    Returns:
        {"gait", "config", "push_start_s", "target_speed", "pushes": [8 rows {leg_frame,
        direction, link, max_force [N], impulse [N s], delta_v [m/s], at_search_limit,
        failed_force [N] (the first rung that failed at the weakest phase), weakest_phase,
        max_force_by_phase, survives_unpushed}], "rounds", "rollouts",
        "simulated_s"}.
    """
    cfg = config or SweepConfig(
        duration=duration, phases=phases, max_force=max_force, tol=tol, forces_per_round=forces_per_round
    )
    cfg.check()
    b = _Batch(dog, gait, params, cfg, threads=threads, device=device, runner=runner)
    npush, nph, K = len(PUSHES), cfg.phases, cfg.forces_per_round
    # the scan's forces: tol, 2 tol, ... up to max_force
    ladder = cfg.tol * np.arange(1, int(math.floor(cfg.max_force / cfg.tol + 1e-9)) + 1)
    best = np.zeros((npush, nph))  # largest force up to which every force on the ladder survived
    failed = np.full((npush, nph), np.inf)  # the first force on the ladder that failed
    done = np.zeros((npush, nph), dtype=bool)
    baseline_ok = np.ones(nph, dtype=bool)
    rnd = 0
    while True:
        lo_i, hi_i = rnd * K, min((rnd + 1) * K, len(ladder))
        todo = np.argwhere(~done)
        if lo_i >= len(ladder) or len(todo) == 0:
            break
        cases = [(k, p, f) for k, p in todo for f in ladder[lo_i:hi_i]]
        if rnd == 0:  # and the unpushed gait, one world per phase
            cases += [(0, p, 0.0) for p in range(nph)]
        push, phase, force = (np.array(c) for c in zip(*cases))
        push, phase = push.astype(int), phase.astype(int)
        out = b.run(push, phase, force)
        ok = out["survived"]
        if rnd == 0:
            base = force == 0.0
            baseline_ok[phase[base]] = ok[base]
            keep = ~base
            push, phase, force, ok = push[keep], phase[keep], force[keep], ok[keep]
        for k, p in todo:
            if not baseline_ok[p]:  # the unpushed gait already fails at this phase: 0
                best[k, p], failed[k, p], done[k, p] = 0.0, 0.0, True
                continue
            sel = (push == k) & (phase == p)
            f, sv = force[sel], ok[sel]  # this round's rungs, in ladder order
            if sv.all():
                best[k, p] = f[-1]
            else:
                first = int(np.argmin(sv))
                failed[k, p] = f[first]
                if first:
                    best[k, p] = f[first - 1]
                done[k, p] = True
        # a push's result is its weakest phase's: the other phases need not climb past
        # the lowest rung that has failed at one of them (they stop there, not censored)
        low = failed.min(axis=1, keepdims=True)  # [N] each push's lowest failed rung (inf: none yet)
        done |= best >= low
        rnd += 1
        if progress is not None:
            progress(rnd, float(ladder[hi_i - 1]), b.rollouts)
    censored = ~done  # survived every force up to max_force: a lower bound
    return {
        "gait": b.gait.name,
        "target_speed": b.gait.target_speed,
        "config": asdict(cfg),
        "push_start_s": [float(t) for t in b.starts],
        "pushes": _result_rows(best, failed, censored, cfg, b.mass, baseline_ok),
        "rounds": rnd,
        "rollouts": b.rollouts,
        "simulated_s": b.sim_seconds,
    }


def grid(
    dog: Morphology,
    gait,
    forces,
    params=None,
    duration: float = 0.2,
    *,
    phases: int = 4,
    config: SweepConfig | None = None,
    threads=None,
    device: str = "cpu",
    runner=None,
) -> dict:
    """Survival of every (push, force, phase) in one batched rollout, for plots.

    Returns {"gait", "forces" [N], "phases" (fractions of the cycle), "push_start_s",
    "pushes": [(leg_frame, direction)] x 8, "survived" (8, F, phases) bool, "fallen",
    "speed" [m/s] (8, F, phases)}."""
    cfg = config or SweepConfig(duration=duration, phases=phases)
    cfg.check()
    forces = np.asarray(forces, dtype=float)
    if forces.ndim != 1 or forces.size == 0 or np.any(forces < 0) or not np.all(np.isfinite(forces)):
        raise WarpquadError("push grid: forces must be a non-empty list of finite values >= 0")
    b = _Batch(dog, gait, params, cfg, threads=threads, device=device, runner=runner)
    npush, nf, nph = len(PUSHES), forces.size, cfg.phases
    k, fi, p = (a.ravel() for a in np.meshgrid(np.arange(npush), np.arange(nf), np.arange(nph), indexing="ij"))
    out = b.run(k, p, forces[fi])
    shape = (npush, nf, nph)
    return {
        "gait": b.gait.name,
        "forces": forces.tolist(),
        "phases": (np.arange(nph) / nph).tolist(),
        "push_start_s": [float(t) for t in b.starts],
        "pushes": list(PUSHES),
        "survived": out["survived"].reshape(shape),
        "fallen": out["fallen"].reshape(shape),
        "speed": out["speed"].reshape(shape),
    }


# the step sweep's first edge lies this far ahead of where the pelvis is at the settle time
STEP_EDGE_AHEAD = 0.9  # [m]: ahead of the fore feet, so that the dog meets it running


def step_edges(
    dog: Morphology, gait, params, settle: float, offsets: int, *, record_hz=20.0, threads=None, device="cpu"
):
    """(edges, offsets) [m]: the x of `offsets` step edges across the path, STEP_EDGE_AHEAD
    plus k / offsets of a stride length (target speed x the stride period of `params`,
    k = 0 .. offsets - 1, so that different feet meet them first) ahead of where the
    pelvis of the unperturbed dog running `params` is at `settle` [s] (one probe rollout)."""
    edges, offs = step_edges_of(
        dog,
        gait,
        load_gait(gait).params.batch(params, 1)[:1],
        settle,
        offsets,
        record_hz=record_hz,
        threads=threads,
        device=device,
    )
    return edges[0], offs[0]


def step_edges_of(
    dog: Morphology, gait, P: np.ndarray, settle: float, offsets: int, *, record_hz=20.0, threads=None, device="cpu"
):
    """step_edges of each row of the (m, params) array P, in one probe batch of m worlds:
    (edges, offsets), each (m, offsets) [m]. A world's probe does not depend on its slot,
    so row i's edges are step_edges' of P[i]."""
    g = load_gait(gait)
    P = np.atleast_2d(np.asarray(P, dtype=float))
    T = P[:, g.params.index("stride_period")]
    probe = Rollout(dog, g, worlds=len(P), threads=threads, device=device)
    try:
        probe.reset(P, seed=None)
        tr = probe.run(settle, record_hz=record_hz)
    finally:
        probe.close()
    x_settle = tr.body("pelvis")[0][-1, :, 0]
    offs = STEP_EDGE_AHEAD + g.target_speed * T[:, None] * np.arange(offsets)[None, :] / offsets
    return x_settle[:, None] + offs, offs


def step_sweep(
    dog: Morphology,
    gait,
    params=None,
    heights=STEP_HEIGHTS,
    *,
    offsets: int = 4,
    config: SweepConfig | None = None,
    threads=None,
    device: str = "cpu",
) -> dict:
    """Which steps up and down [m] the gait runs over, in one batched rollout.

    The edge lies across the path at one of step_edges' `offsets` positions
    (STEP_EDGE_AHEAD plus k / offsets of a stride ahead of where the pelvis is at
    cfg.settle). Survived: no fall over the whole run, which goes on cfg.recover after the
    pelvis is due at the edge, and the mean speed over its last cfg.speed_window within
    cfg.speed_tol of the target.

    Returns {"gait", "heights" [m], "offsets_m", "step_x" (probe-based, per offset),
    "up": {"survived": [per height: offsets survived], "max_height": [m] (the largest
    height with every height up to it survived at every offset; 0 if none)}, "down":
    {...}, "rollouts"}.
    """
    cfg = config or SweepConfig()
    cfg.check()
    heights = np.asarray(heights, dtype=float)
    if heights.ndim != 1 or heights.size == 0 or np.any(heights <= 0) or not np.all(np.isfinite(heights)):
        raise WarpquadError("step sweep: heights must be a non-empty list of positive numbers [m]")
    if offsets < 1:
        raise WarpquadError("step sweep: offsets must be >= 1")
    g = load_gait(gait)
    P = g.params.batch(params, 1)[0]
    speed = g.target_speed
    edge, offs = step_edges(dog, g, P, cfg.settle, offsets, record_hz=cfg.record_hz, threads=threads, device=device)
    seconds = float(cfg.settle + (offs.max() + 0.3) / speed + cfg.recover)
    signs = np.array([1.0, -1.0])
    s_i, h_i, o_i = (
        a.ravel() for a in np.meshgrid(np.arange(2), np.arange(heights.size), np.arange(offsets), indexing="ij")
    )
    n = s_i.size
    r = Rollout(dog, g, worlds=n, threads=threads, device=device)
    try:
        r.reset(P, seed=None)
        r.sim.set_terrain(edge[o_i], signs[s_i] * heights[h_i])
        out = r.run(seconds, record_hz=cfg.record_hz)
    finally:
        r.close()
    # judged just past the end, so that a fall in the last step still counts
    ok = _judge(out, out.time[-1] + 1e-9, speed, cfg)[0].reshape(2, heights.size, offsets)
    res = {
        "gait": g.name,
        "heights": heights.tolist(),
        "offsets_m": offs.tolist(),
        "step_x": edge.tolist(),
        "seconds": seconds,
        "rollouts": n + 1,
    }
    for k, name in enumerate(("up", "down")):
        every = ok[k].all(axis=1)
        upto = np.cumprod(every).astype(bool)
        res[name] = {
            "survived": ok[k].sum(axis=1).tolist(),
            "of": offsets,
            "max_height": float(heights[upto].max()) if upto.any() else 0.0,
        }
    return res


def random_pushes(
    dog: Morphology,
    gait,
    n: int = 256,
    force: float | None = None,
    params=None,
    *,
    seed: int = 0,
    config: SweepConfig | None = None,
    threads=None,
    device: str = "cpu",
    runner=None,
    links=None,
    direction_deg: float | None = None,
) -> dict:
    """n pushes of `force` [N] (default: the gait's push level) held cfg.duration, one batch:
    each a uniformly random horizontal direction (in the pushed link's heading frame), a
    random trunk link (pelvis, a spine link, the chest) and a random start phase of the
    first gait cycle after cfg.settle, from the unperturbed standing start. Seeded: the
    same seed draws the same pushes. Survived: the sweep's criterion.

    links: the links drawn from (default the trunk's, TRUNK_LINKS; any of the dog's links,
    e.g. ["head"] or ["lf_upper"]); direction_deg: one direction for every push instead
    of random ones (0 = toward the dog's front, 90 = toward its left). The draws of the
    phases do not change with either, so the same seed pushes at the same phases.

    Returns {"gait", "force_n", "n", "seed", "links", "direction_deg", "survived_fraction",
    "cases": [{direction_deg, link, phase, survived, fell, speed}], "by_direction":
    {"edges_deg", "survived", "n"}}."""
    from .evaluate import GAIT_PUSH_LEVEL, TRUNK_LINKS

    cfg = config or SweepConfig()
    cfg.check()
    task, g, _ = task_of(gait)
    if n < 1:
        raise WarpquadError(f"random pushes: n must be >= 1, got {n}")
    force = GAIT_PUSH_LEVEL.get(g.name, 100.0) if force is None else float(force)
    if not (math.isfinite(force) and force >= 0):
        raise WarpquadError(f"random pushes: force must be >= 0 N, got {force}")
    pool = tuple(TRUNK_LINKS if links is None else links)
    if not pool:
        raise WarpquadError("random pushes: links must name at least one link")
    for x in pool:
        if x not in dog.link_names:
            raise WarpquadError(f"random pushes: no link {x!r} (links: {', '.join(dog.link_names)})")
    if direction_deg is not None and not math.isfinite(direction_deg):
        raise WarpquadError(f"random pushes: direction must be a finite angle [deg], got {direction_deg}")
    rng = np.random.default_rng([seed, 3301])
    ang = rng.uniform(0.0, 2.0 * np.pi, n)
    names = [pool[i] for i in rng.integers(0, len(pool), n)]
    phase = rng.uniform(0.0, 1.0, n)
    if direction_deg is not None:
        ang = np.full(n, np.radians(direction_deg))
    dirs = np.stack([np.cos(ang), np.sin(ang), np.zeros(n)], axis=1)
    links = np.array([dog.link_index(x) for x in names])
    out = _run(
        dog,
        task,
        *push_cases(task, params, links, dirs, phase, np.full(n, force), cfg),
        cfg,
        threads=threads,
        device=device,
        runner=runner,
    )
    deg = np.degrees(ang) % 360.0
    edges = np.linspace(0.0, 360.0, 17)
    b = np.clip(np.digitize(deg, edges) - 1, 0, 15)
    return {
        "gait": getattr(task, "name", g.name),
        "force_n": force,
        "duration_s": cfg.duration,
        "n": n,
        "seed": seed,
        "links": list(pool),
        "direction_deg": None if direction_deg is None else float(direction_deg) % 360.0,
        "survived_fraction": float(out["survived"].mean()),
        "cases": [
            {
                "direction_deg": float(deg[i]),
                "link": names[i],
                "phase": float(phase[i]),
                "survived": bool(out["survived"][i]),
                "fell": bool(out["fallen"][i]),
                "speed": None if not np.isfinite(out["speed"][i]) else float(out["speed"][i]),
            }
            for i in range(n)
        ],
        "by_direction": {
            "edges_deg": edges.tolist(),
            "survived": [int(out["survived"][b == k].sum()) for k in range(16)],
            "n": [int((b == k).sum()) for k in range(16)],
        },
        "simulated_s": out["simulated_s"],
        "config": asdict(cfg),
    }


def plot_random(results: list[dict], path):
    """Survival against push direction (polar bars, one ring per controller): 0 deg = a push
    toward the dog's front (from behind), 90 = toward its left (from its right)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(4.2 * len(results), 4.2))
    for k, r in enumerate(results):
        ax = fig.add_subplot(1, len(results), k + 1, projection="polar")
        e = np.radians(r["by_direction"]["edges_deg"])
        s = np.array(r["by_direction"]["survived"], dtype=float)
        m = np.maximum(np.array(r["by_direction"]["n"], dtype=float), 1)
        ax.bar(0.5 * (e[:-1] + e[1:]), s / m, width=np.diff(e), color="#4c72b0", alpha=0.8, edgecolor="w")
        ax.set_ylim(0, 1)
        ax.set_title(
            f"{r['gait']} {r.get('label', '')}: {r['force_n']:g} N, {r['n']} pushes, "
            f"{100 * r['survived_fraction']:.0f}% survived",
            fontsize=8,
        )
        ax.tick_params(labelsize=7)
    fig.tight_layout()
    from pathlib import Path

    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp.png")
    fig.savefig(tmp, dpi=110)
    plt.close(fig)
    tmp.replace(path)
    return path
