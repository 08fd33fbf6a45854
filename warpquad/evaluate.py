"""Robust evaluation of controllers: every candidate on the same set of trials, ranked
feasibility first, then by the paper's f_obj.

A trial set (TrialConfig -> TrialSet) is fixed once per search from its seed:
- `starts` unpushed trials, each from its own seeded perturbation of the standing start;
- `pushes` pushed trials, each a draw from a fixed distribution: a uniformly random
  horizontal direction (in the dog's heading frame), a random trunk link (pelvis, a spine
  link or the chest), a random gait phase of the first cycle after `settle`, and a force
  uniform in [push_floor, 1] x the push level the gait must keep (GAIT_PUSH_LEVEL),
  held `push_duration` (push_floor defaults to PUSH_FORCE_LOW, 0.5);
- `sweep_phases` x 8 sweep trials: the push sweep's own 8 pushes (warpquad.robustness:
  the chest or the pelvis, from ahead, behind, left or right) at the full push level (or
  at `sweep_force`), at phases k / sweep_phases. Random draws can miss the one push a
  candidate cannot take, and the bench scores the weakest of these 8; a search that must
  keep them says so here. With `sweep_rungs` K > 1 they also run at the K - 1 forces
  below that on the sweep's ladder (SweepConfig.tol apart): the sweep credits a force
  only when every force below it holds too, and survival is not monotone in force (the
  walk's eighth search kept all 32 of its 75-N sweep trials and its best, at its gate,
  fell at 70 N: 65 N on the sweep);
- `skills`: the gait's skill trials of the named kinds (warpquad.skills: "turn" left and
  right at the gait's rate from TURN_START, "slope" up and down, "rough" ground), one
  each from its own seeded start, or K each for an item written "name:K" ("rough:4":
  a single rough start passes by luck what most starts fail). f_obj and its speed
  target are for straight flat running, so a skill trial only constrains: it is passed
  as warpquad.skills judges it (no fall; a turn's heading rate and path speed within
  TURN_TOL and PATH_SPEED_TOL; a slope's or rough ground's path speed at least
  UNEVEN_MIN_SPEED of the target).
  A search that sees only straight flat trials can buy f_obj with the turns it never
  tries (the canter searched at c839f96 fell in every turn of the bench's);
- `step_up`, `step_down`: a step up and one down of these heights [m] at each of the step
  sweep's `step_offsets` edge positions (one seeded start each), judged as straight
  trials: no fall, the speed within `speed_tol`. The gate and the bench measure the step
  sweep; a search that never meets an edge can lose it (the rotary gallop shipped at
  9d22e5a climbed down 2 cm against its hand-set's 6).
- `sweep_start`: "seeded" (default): the sweep and step trials each start from a seeded
  perturbation, as the drawn trials do; "exact": they run as warpquad.robustness's sweeps
  run them, which the bench and the gate measure: from the unperturbed start, the step
  trials at every rung of STEP_HEIGHTS up to `step_up` / `step_down` (the sweep credits a
  height only when every lower one holds too) and at each candidate's own edge positions
  (step_edges_of: one probe of `settle` s per candidate). The sweeps are deterministic and
  a controller's outcome at one edge or phase flips between near candidates: the walk
  searched at 12f16dd passed all 8 of its seeded step trials (5 cm up, 6 cm down) and, at
  its gate, lost the sweep's 4- or 5-cm step up or its 2- or 6-cm step down.
Every candidate runs every trial, in one batch, so no score depends on the candidate's
slot in the batch (warpquad.cases).

Feasible: no fall in any trial, in every straight trial the mean forward speed over the
last `speed_window` seconds within `speed_tol` of the target, and every skill trial
passed. Infeasible candidates rank below every feasible one, by how far they miss
(Scores.violation). Among feasible candidates the paper's f_obj (its weights unchanged)
decides, taken over the unpushed straight trials with `statistic` (mean by default: the
expected style over starts; the worst trial is what the constraints already bound).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from .cases import CaseBatch, CaseResults, LocalRunner
from .constants import PUSH_FORCE_LOW, SKILL_KINDS, SKILL_SLOPES, SKILL_TURNS, STEP_HEIGHTS, SWEEP_STARTS
from .control.gait import load_gait
from .errors import WarpquadError
from .objective import objective_terms
from .reference import Reference, load_reference
from .robustness import DIRECTIONS, LEG_FRAMES, PUSHES, SweepConfig, push_start, step_edges, step_edges_of
from .skills import PATH_SPEED_TOL, TURN_START, TURN_TOL, UNEVEN_MIN_SPEED, turn_errors
from .skills import trials as skill_trials
from .terrain import Terrain

TERMS = ("f_obj", "f_d", "f_v", "f_h", "f_r")
# The push each gait must keep (issue 12's goals): 150 N for 0.2 s from any side for the
# walk, trot and pace, 100 N for the canter and the gallops.
GAIT_PUSH_LEVEL = {
    "walk": 150.0,
    "trot": 150.0,
    "pace": 150.0,
    "canter": 100.0,
    "transverse_gallop": 100.0,
    "rotary_gallop": 100.0,
}
# the links a trial may push: the trunk
TRUNK_LINKS = ("pelvis", "spine1", "spine2", "spine3", "spine4", "chest")
# Ranking: an infeasible candidate scores INFEASIBLE + its violation, above any f_obj a
# standing gait reaches (a fall alone scores objective.FALL_PENALTY = 1e4 in f_obj).
INFEASIBLE = 1.0e6
FALL_WEIGHT = 10.0  # violation of a fall (plus how early in the trial it came)
STATISTICS = ("mean", "median", "max")
SKILL_NAMES = SKILL_KINDS + SKILL_TURNS + SKILL_SLOPES  # what `skills` may list: kinds or single trials


@dataclass
class TrialConfig:
    """The trials every candidate runs (times in s, forces in N)."""

    starts: int = 4  # unpushed trials, one start perturbation each
    pushes: int = 4  # pushed trials
    seconds: float = 12.0  # horizon of every trial: long enough to see late falls
    push_force: float | None = None  # the push level; None: GAIT_PUSH_LEVEL of the gait
    push_duration: float = 0.2
    # pushed trials draw their force uniformly from [push_floor, 1] x the level: 1 pushes
    # every trial at the full level, as `warpquad push --random` and the gate do
    push_floor: float = PUSH_FORCE_LOW
    settle: float = 4.0  # pushes start in the first gait cycle after this
    speed_window: float = 4.0  # speed measured over the last this-many seconds
    speed_tol: float = 0.05  # relative: a trial off its target speed by more is infeasible
    statistic: str = "mean"  # of f_obj over the unpushed trials
    seed: int = 0  # the trial draws (not the search's candidates)
    sweep_phases: int = 0  # + 8 x this many trials: the sweep's 8 pushes at the full level
    # the sweep trials' force [N]; None: the push level. The sweep's weakest push and the
    # random pushes' level differ by 2 x for the walk (75 against 150 N): one level cannot
    # ask both of a search
    sweep_force: float | None = None
    # the sweep trials at this many rungs of the sweep's ladder, down from their force (1:
    # that force alone)
    sweep_rungs: int = 1
    # + the gait's skill trials named here, comma-separated: kinds (turn, slope, rough) or
    # single trials (turn left, turn right, slope up, slope down), each optionally
    # ":K", run from K starts (default 1): "turn,rough:4"
    skills: str = ""
    # + step trials: an edge across the path, up `step_up` and down `step_down` [m] (0:
    # none), each at the step sweep's `step_offsets` edge positions (warpquad.robustness.
    # step_edges, of the hand-set), each from its own seeded start
    step_up: float = 0.0
    step_down: float = 0.0
    step_offsets: int = 4
    # how the sweep and step trials start: "seeded" or "exact" (the module's docstring)
    sweep_start: str = "seeded"
    # the skill trials' horizon [s]; None: `seconds`, as every trial's, judged over the
    # last `speed_window` (a turn: its second half). A number: they run this long in a
    # batch of their own and are judged over the second half of the run or of the turn,
    # as warpquad.skills (the bench's and the gate's trials, skills.SECONDS = 20 s) does:
    # at 12 s the walk's rough ground is judged 6-12 s in, short of the bumps it slows on
    skill_seconds: float | None = None

    def step_heights(self) -> tuple[float, ...]:
        """The signed heights of the step trials [m] (> 0 up, < 0 down)."""
        return tuple(h for h in (self.step_up, -self.step_down) if h != 0.0)

    def step_ladder(self) -> tuple[float, ...]:
        """The signed heights the step trials run at [m]: step_heights, and with
        sweep_start "exact" every rung of STEP_HEIGHTS below each of them too."""
        if self.sweep_start != "exact":
            return self.step_heights()
        out = []
        for h in self.step_heights():
            rungs = [r for r in STEP_HEIGHTS if r < abs(h) - 1e-9]
            out += [math.copysign(r, h) for r in rungs] + [h]
        return tuple(out)

    def skill_items(self) -> tuple[tuple[str, str], ...]:
        """The (name, starts text) pairs listed in `skills` (starts "1" when not given)."""
        out = []
        for item in self.skills.split(","):
            name, _, k = item.partition(":")
            if name.strip():
                out.append((name.strip(), k.strip() if _ else "1"))
        return tuple(out)

    def skill_names(self) -> tuple[str, ...]:
        """The kinds and trial names listed in `skills`."""
        return tuple(n for n, _ in self.skill_items())

    def skill_starts(self, trial: dict) -> int:
        """From how many starts a warpquad.skills trial runs: 0 if it is not one of this
        config's; the most that any item naming it (its kind or its name) asks."""
        return max([int(k) for n, k in self.skill_items() if n in (trial["kind"], trial["name"])], default=0)

    def takes_skill(self, trial: dict) -> bool:
        """Whether a warpquad.skills trial is one of this config's."""
        return self.skill_starts(trial) > 0

    def check(self):
        """WarpquadError naming the bad setting."""
        if self.starts < 1:
            raise WarpquadError(f"trials: starts must be >= 1, got {self.starts}")
        if self.pushes < 0:
            raise WarpquadError(f"trials: pushes must be >= 0, got {self.pushes}")
        if self.sweep_phases < 0:
            raise WarpquadError(f"trials: sweep_phases must be >= 0, got {self.sweep_phases}")
        if self.sweep_rungs < 1:
            raise WarpquadError(f"trials: sweep_rungs must be >= 1, got {self.sweep_rungs}")
        for k in ("seconds", "push_duration", "settle", "speed_window", "speed_tol"):
            v = getattr(self, k)
            if not (math.isfinite(v) and v > 0):
                raise WarpquadError(f"trials: {k} must be > 0, got {v}")
        for k in ("push_force", "sweep_force"):  # [N]; None: the default level
            v = getattr(self, k)
            if v is not None and not (math.isfinite(v) and v >= 0):
                raise WarpquadError(f"trials: {k} must be >= 0, got {v}")
        if not (math.isfinite(self.push_floor) and 0 <= self.push_floor <= 1):
            raise WarpquadError(f"trials: push_floor must be in [0, 1], got {self.push_floor}")
        if self.statistic not in STATISTICS:
            raise WarpquadError(f"trials: statistic must be one of {', '.join(STATISTICS)}, got {self.statistic!r}")
        for k, n in self.skill_items():
            if k not in SKILL_NAMES:
                raise WarpquadError(f"trials: skills: unknown kind or trial {k!r} (one of {', '.join(SKILL_NAMES)})")
            if not (n.isdigit() and int(n) >= 1):
                raise WarpquadError(f"trials: skills: {k}: starts must be a whole number >= 1, got {n!r}")
        if any(k in ("turn", *SKILL_TURNS) for k in self.skill_names()) and self.seconds <= TURN_START + 1.0:
            raise WarpquadError(
                f"trials: skills: a turn starts at {TURN_START:g} s, so seconds must exceed {TURN_START + 1:g}, "
                f"got {self.seconds}"
            )
        for k in ("step_up", "step_down"):
            v = getattr(self, k)
            if not (math.isfinite(v) and 0 <= v <= 0.5):
                raise WarpquadError(f"trials: {k} must be in [0, 0.5] m, got {v}")
        if self.step_offsets < 1:
            raise WarpquadError(f"trials: step_offsets must be >= 1, got {self.step_offsets}")
        if self.sweep_start not in SWEEP_STARTS:
            raise WarpquadError(
                f"trials: sweep_start must be one of {', '.join(SWEEP_STARTS)}, got {self.sweep_start!r}"
            )
        if self.speed_window >= self.seconds:
            raise WarpquadError(f"trials: speed_window {self.speed_window} must be shorter than seconds {self.seconds}")
        if self.skill_seconds is not None:
            v = self.skill_seconds
            if not (math.isfinite(v) and v > TURN_START + 1.0):
                raise WarpquadError(
                    f"trials: skill_seconds must exceed {TURN_START + 1:g} s (a turn starts at "
                    f"{TURN_START:g} s), got {v}"
                )


class TrialSet:
    """The trials of a TrialConfig for one gait, drawn once from its seed."""

    def __init__(self, dog, gait, cfg: TrialConfig, *, threads=None, device: str = "cpu"):
        cfg.check()
        self.cfg = cfg
        self.dog, self.threads, self.device = dog, threads, device  # exact step trials' probes
        self.gait = load_gait(gait)
        exact = cfg.sweep_start == "exact"
        n = cfg.starts + cfg.pushes  # the drawn trials
        rng = np.random.default_rng([cfg.seed, 7411])  # the trials' own stream
        # every trial has its own start perturbation
        start_seed = rng.integers(0, 2**31 - 1, n)
        pushed = np.arange(n) >= cfg.starts
        level = GAIT_PUSH_LEVEL.get(self.gait.name, 100.0) if cfg.push_force is None else cfg.push_force
        self.level = float(level)
        angle = rng.uniform(0.0, 2.0 * np.pi, n)
        link_names = [TRUNK_LINKS[i] for i in rng.integers(0, len(TRUNK_LINKS), n)]
        phase = rng.uniform(0.0, 1.0, n)
        force = rng.uniform(cfg.push_floor, 1.0, n) * level
        push_dir = np.stack([np.cos(angle), np.sin(angle), np.zeros(n)], axis=1)
        kind = ["start" if not p else "push" for p in pushed]
        # the sweep trials (appended, from a stream of their own: the drawn trials stay
        # what they were without them)
        ns1 = len(PUSHES) * cfg.sweep_phases  # at the sweep force ...
        ns = ns1 * cfg.sweep_rungs  # ... and at the rungs below it, after those
        if ns:
            srng = np.random.default_rng([cfg.seed, 7412])
            seeds = np.full(ns1, -1) if exact else srng.integers(0, 2**31 - 1, ns1)
            if cfg.sweep_rungs > 1:  # drawn after the first rung's: those stay as they were
                more = ns - ns1
                seeds = np.concatenate([seeds, np.full(more, -1) if exact else srng.integers(0, 2**31 - 1, more)])
            start_seed = np.concatenate([start_seed, seeds])
            pushed = np.concatenate([pushed, np.ones(ns, dtype=bool)])
            sweep = [(lf, d, k / cfg.sweep_phases) for k in range(cfg.sweep_phases) for lf, d in PUSHES]
            sweep_level = float(level if cfg.sweep_force is None else cfg.sweep_force)
            rung_force = [sweep_level - r * SweepConfig.tol for r in range(cfg.sweep_rungs)]
            if rung_force[-1] <= 0.0:
                raise WarpquadError(
                    f"trials: sweep_rungs {cfg.sweep_rungs} x {SweepConfig.tol:g} N reach below 0 from "
                    f"the sweep force {sweep_level:g} N"
                )
            for r, f_r in enumerate(rung_force):
                link_names += [LEG_FRAMES[lf] for lf, _, _ in sweep]
                phase = np.concatenate([phase, [ph for _, _, ph in sweep]])
                force = np.concatenate([force, np.full(ns1, f_r)])
                push_dir = np.concatenate([push_dir, [DIRECTIONS[d] for _, d, _ in sweep]])
                kind += [f"sweep {lf}/{d}" + ("" if r == 0 else f" at {f_r:g} N") for lf, d, _ in sweep]
        # unpushed trials appended after those, in groups, each from a stream of its own
        # (so a group leaves the other trials' draws as they were): (group, stream,
        # [(kind, turn rate [rad/s], turn start [s], terrain)])
        # - the skill trials: each trial's first start, then the further starts of those
        #   run from several (so a config without ":K" draws the same starts as before
        #   the option);
        # - the step trials: straight runs over an edge, judged as the straight trials are
        #   (no fall, speed within speed_tol), and no style trials (f_obj is for flat
        #   ground). The edges are the step sweep's for the hand-set, the same for every
        #   candidate
        skills = [t for t in skill_trials(self.gait) if cfg.takes_skill(t)]
        most = max([cfg.skill_starts(t) for t in skills], default=1)
        skills += [t for r in range(1, most) for t in skills if cfg.skill_starts(t) > r]
        rows = [(f"skill {t['name']}", t.get("turn", 0.0), t.get("turn_start", 0.0), t.get("terrain")) for t in skills]
        groups = [("skill", 7413, rows)]
        # the step trials' (height [m], edge position index) pairs; their edges are the
        # hand-set's (seeded) or each candidate's own (exact: TrialSet.edges_for)
        self.step_rows = []
        self.probes_run = 0  # edge probes run (edges_for)
        self.hand_edges = None
        if cfg.step_heights():
            edges, _ = step_edges(dog, self.gait, None, cfg.settle, cfg.step_offsets)
            self.hand_edges = edges
            self.step_rows = [(h, j) for h in cfg.step_ladder() for j in range(cfg.step_offsets)]
            # exact: each candidate's edges are its own, so a trial names its position only
            at = (lambda j: f"edge {j + 1} of {cfg.step_offsets}") if exact else (lambda j: f"{edges[j]:.2f} m")
            rows = [
                (
                    f"step {'up' if h > 0 else 'down'} {abs(h) * 100:g} cm at {at(j)}",
                    0.0,
                    0.0,
                    Terrain(kind="step", step_x=float(edges[j]), step_height=h),
                )
                for h, j in self.step_rows
            ]
            groups.append(("step", 7414, rows))
        group = ["drawn"] * (n + ns)
        turn_rate, turn_start, self.terrain = [0.0] * (n + ns), [0.0] * (n + ns), [None] * (n + ns)
        for name, stream, rows in groups:
            k = len(rows)
            if not k:
                continue
            grng = np.random.default_rng([cfg.seed, stream])
            seeds = np.full(k, -1) if exact and name == "step" else grng.integers(0, 2**31 - 1, k)
            start_seed = np.concatenate([start_seed, seeds])
            pushed = np.concatenate([pushed, np.zeros(k, dtype=bool)])
            link_names += [TRUNK_LINKS[0]] * k  # (unused: not pushed)
            phase = np.concatenate([phase, np.zeros(k)])
            force = np.concatenate([force, np.zeros(k)])
            push_dir = np.concatenate([push_dir, np.zeros((k, 3))])
            group += [name] * k
            for label, rate, t0, ground in rows:
                kind.append(label)
                turn_rate.append(rate)
                turn_start.append(t0)
                self.terrain.append(ground)
        self.turn_rate, self.turn_start = np.array(turn_rate), np.array(turn_start)  # [rad/s], [s]
        self.skill = np.array(group) == "skill"
        self.stepped = np.array(group) == "step"
        self.n = len(group)
        self.start_seed, self.pushed, self.push_phase = start_seed, pushed, phase
        self.push_dir, self.kind = push_dir, kind
        self.push_force = np.where(pushed[:, None], push_dir * force[:, None], 0.0)
        self.push_link = np.where(pushed, [dog.link_index(x) for x in link_names], -1)
        self.push_link_name = [x if p else None for x, p in zip(link_names, pushed)]
        self.push_magnitude = np.where(pushed, force, 0.0)

    def edges_for(self, cands: np.ndarray) -> np.ndarray:
        """(m, step_offsets) [m]: the x of the step edges each candidate meets: the
        hand-set's for every candidate (seeded), or each one's own, as the step sweep
        places them for it (exact: one batched probe of `settle` s)."""
        if self.cfg.sweep_start != "exact":
            return np.broadcast_to(self.hand_edges, (len(cands), len(self.hand_edges)))
        edges, _ = step_edges_of(
            self.dog, self.gait, cands, self.cfg.settle, self.cfg.step_offsets, threads=self.threads, device=self.device
        )
        # the probes are rollouts too: counted apart from the cases (each `settle` s long,
        # not `seconds`), and run here, not on the case runner (Ray)
        self.probes_run += len(cands)
        return edges

    @property
    def probe_sim_s(self) -> float:
        """Simulated time of the edge probes run so far [s]."""
        return self.probes_run * self.cfg.settle

    @property
    def probes_per_candidate(self) -> int:
        """Edge probes each candidate costs: 1 in exact mode with step trials, else 0."""
        return int(bool(self.step_rows) and self.cfg.sweep_start == "exact")

    def describe(self) -> list[dict]:
        """The trials as JSON-ready rows."""
        return [
            {
                "trial": k,
                "kind": self.kind[k],
                "start_seed": int(self.start_seed[k]),
                "pushed": bool(self.pushed[k]),
                "link": self.push_link_name[k],
                "direction_deg": float(np.degrees(np.arctan2(self.push_dir[k, 1], self.push_dir[k, 0])) % 360.0)
                if self.pushed[k]
                else None,
                "phase": float(self.push_phase[k]) if self.pushed[k] else None,
                "force_n": float(self.push_magnitude[k]) if self.pushed[k] else None,
            }
            for k in range(self.n)
        ]

    def horizon(self) -> np.ndarray:
        """(n,) [s] each trial's horizon: `seconds`, the skill trials' `skill_seconds` where set."""
        T = np.full(self.n, float(self.cfg.seconds))
        if self.cfg.skill_seconds is not None:
            T[self.skill] = float(self.cfg.skill_seconds)
        return T

    def batches(self, cands: np.ndarray, *, features_from: float) -> list[CaseBatch]:
        """Every candidate on every trial, as batches of one horizon each whose cases,
        concatenated, are in batch()'s order: batch() alone, or with `skill_seconds` the
        trials before the skill trials, the skill trials, and the trials after them."""
        if self.cfg.skill_seconds is None or not self.skill.any():
            return [self.batch(cands, features_from=features_from)]
        at = np.flatnonzero(self.skill)
        parts = (np.arange(0, at[0]), at, np.arange(at[-1] + 1, self.n))
        return [self.batch(cands, features_from=features_from, trials=t) for t in parts if len(t)]

    def batch(self, cands: np.ndarray, *, features_from: float, trials=None) -> CaseBatch:
        """Every candidate on every trial (or on the trials indexed by `trials`, of one
        horizon: batches()). Case order is trial-major (case = trial x n_cands +
        candidate), so a candidate's cases spread over the whole batch and the CPU
        threads' contiguous slices share the work of candidates that fall early."""
        cands = np.atleast_2d(cands)
        m, cfg = len(cands), self.cfg
        trials = np.arange(self.n) if trials is None else np.asarray(trials, dtype=int)
        T = self.horizon()[trials]
        if np.any(T[0] != T):
            raise WarpquadError("TrialSet.batch: trials of different horizons (use batches())")
        seconds = float(T[0])
        P = np.tile(cands, (len(trials), 1))
        trial = np.repeat(trials, m)
        t_push = push_start(self.gait, P, self.push_phase[trial], cfg.settle)
        # a turn is measured over its second half (as warpquad.skills does); the other
        # trials over the last speed_window, or, skill trials at their own horizon, over
        # the run's second half (as warpquad.skills does)
        turning = self.turn_rate != 0.0
        ts = self.turn_start
        own = self.skill & (cfg.skill_seconds is not None)
        rest = np.where(own, 0.5 * seconds, seconds - cfg.speed_window)
        speed_from = np.where(turning, ts + 0.5 * (seconds - ts), rest)
        terrain = None
        if any(self.terrain[k] is not None for k in trials):
            terrain = [Terrain() if self.terrain[k] is None else self.terrain[k] for k in trial]
        if self.step_rows and self.stepped[trials].any():
            edges = self.edges_for(cands)
            first = int(np.flatnonzero(self.stepped)[0])
            for c, k in enumerate(trial):
                if self.stepped[k]:
                    h, j = self.step_rows[k - first]
                    terrain[c] = Terrain(kind="step", step_x=float(edges[c % m, j]), step_height=h)
        return CaseBatch.make(
            P,
            seconds=seconds,
            start_seed=self.start_seed[trial],
            push_link=self.push_link[trial],
            push_force=self.push_force[trial],
            push_start=np.where(self.pushed[trial], t_push, 0.0),
            push_duration=np.where(self.pushed[trial], cfg.push_duration, 0.0),
            speed_from=speed_from[trial],
            speed_to=seconds,
            features_from=features_from,
            turn_rate=self.turn_rate[trial],
            turn_start=self.turn_start[trial],
            terrain=terrain,
        )


@dataclass
class Scores:
    """Per candidate (arrays of length m) and per case (m x trials, trial-major).

    Attributes:
        f_obj, f_d, f_v, f_h, f_r: the statistic of each term over the unpushed trials.
        feasible: no fall and every trial's speed within tolerance.
        violation: how far from feasible (0 when feasible): FALL_WEIGHT per fall (+ how
            early it came, as a fraction of the horizon) and, per trial, the relative
            speed error beyond the tolerance in units of the tolerance.
        score: the ranking key: f_obj if feasible, else INFEASIBLE + violation (lower is
            better); CMA-ES takes it as the fitness, the greedy search compares it.
        falls: trials fallen; speed_error: the largest relative speed error.
        results: the raw CaseResults of the batch.
    """

    f_obj: np.ndarray
    f_d: np.ndarray
    f_v: np.ndarray
    f_h: np.ndarray
    f_r: np.ndarray
    feasible: np.ndarray
    violation: np.ndarray
    score: np.ndarray
    falls: np.ndarray
    speed_error: np.ndarray
    results: CaseResults

    def row(self, i: int) -> dict:
        """Candidate i's figures as a JSON-ready dict."""
        return {
            "score": float(self.score[i]),
            "feasible": bool(self.feasible[i]),
            "violation": float(self.violation[i]),
            "falls": int(self.falls[i]),
            "speed_error": float(self.speed_error[i]),
            **{k: float(getattr(self, k)[i]) for k in TERMS},
        }


def rank_key(score: float) -> tuple:
    """Sort key of a score: feasible (by f_obj) before infeasible (by violation)."""
    return (score >= INFEASIBLE, score)


class Evaluator:
    """Scores a population on a fixed TrialSet: one CaseBatch per call, run by `runner`
    (in-process by default; a Ray runner splits it over actors, same numbers)."""

    def __init__(
        self,
        dog,
        gait,
        trials: TrialConfig,
        *,
        reference: Reference | None = None,
        features_from: float | None = None,
        runner=None,
        threads=None,
        device: str = "cpu",
    ):
        self.gait = load_gait(gait)
        self.ref = reference or load_reference(self.gait.name)
        self.trials = TrialSet(dog, self.gait, trials, threads=threads, device=device)
        self.cfg = trials
        self.features_from = features_from if features_from is not None else measured_from(self.gait, trials.seconds)
        self.runner = runner or LocalRunner(dog, self.gait, threads=threads, device=device)
        self.cases_run = 0
        self.sim_seconds = 0.0
        self.wall_s = 0.0

    @property
    def trials_per_candidate(self) -> int:
        """Cases each candidate costs."""
        return self.trials.n

    @property
    def probes_per_candidate(self) -> int:
        """Edge probes (of `settle` s) each candidate costs besides its cases (TrialSet)."""
        return self.trials.probes_per_candidate

    def __call__(self, cands: np.ndarray) -> Scores:
        cands = np.atleast_2d(np.asarray(cands, dtype=float))
        m, n, cfg = len(cands), self.trials.n, self.cfg
        probe_s = self.trials.probe_sim_s
        batches = self.trials.batches(cands, features_from=self.features_from)
        res = CaseResults.concat([self.runner.run(b) for b in batches])
        self.cases_run += sum(len(b) for b in batches)
        self.sim_seconds += float(res.simulated_s.sum()) + (self.trials.probe_sim_s - probe_s)
        self.wall_s += res.wall_s
        terms = objective_terms(
            res.features,
            self.ref,
            target_speed=self.gait.target_speed,
            fallen=res.fallen,
            fall_time=res.fall_time,
            seconds=cfg.seconds,
        )
        shape = (n, m)  # trial-major
        tr = self.trials
        unpushed = ~tr.pushed & ~tr.skill & ~tr.stepped  # the style trials: straight, flat, unpushed
        stat = {"mean": np.mean, "median": np.median, "max": np.max}[cfg.statistic]
        out = {k: stat(terms[k].reshape(shape)[unpushed], axis=0) for k in TERMS}
        fallen = res.fallen.reshape(shape)
        T = tr.horizon()[:, None]  # each trial's horizon [s]
        early = np.where(fallen, 1.0 - np.clip(res.fall_time.reshape(shape), 0.0, T) / T, 0.0)
        rel = np.abs(res.speed.reshape(shape) / self.gait.target_speed - 1.0)
        rel = np.where(np.isfinite(rel), rel, 1.0)
        straight = ~tr.skill[:, None]
        speed_miss = np.where(fallen | ~straight, 0.0, np.maximum(rel - cfg.speed_tol, 0.0) / cfg.speed_tol)
        # a turn (skill trial): its heading rate and path speed, each beyond its tolerance
        # in units of it (warpquad.skills.judge's pass criterion); unmeasured counts as 1
        turning = (tr.turn_rate != 0.0)[:, None]
        turn_rel, path_rel = turn_errors(
            np.broadcast_to(tr.turn_rate[:, None], shape),
            res.yaw_rate.reshape(shape),
            res.path_speed.reshape(shape),
            self.gait.target_speed,
        )
        path_rel, turn_rel = (np.where(np.isfinite(x), x, 1.0) for x in (path_rel, turn_rel))
        turn_miss = np.where(
            fallen | ~turning,
            0.0,
            np.maximum(path_rel - PATH_SPEED_TOL, 0.0) / PATH_SPEED_TOL
            + np.maximum(turn_rel - TURN_TOL, 0.0) / TURN_TOL,
        )
        # a slope or rough ground (skill trial, not a turn): the path speed short of
        # UNEVEN_MIN_SPEED of the target, in units of it (warpquad.skills.judge's floor)
        uneven = tr.skill[:, None] & ~turning
        path_share = np.where(np.isfinite(res.path_speed), res.path_speed, 0.0).reshape(shape) / self.gait.target_speed
        slow_miss = np.where(fallen | ~uneven, 0.0, np.maximum(UNEVEN_MIN_SPEED - path_share, 0.0) / UNEVEN_MIN_SPEED)
        violation = (
            (fallen * (FALL_WEIGHT + early)).sum(axis=0)
            + speed_miss.sum(axis=0)
            + turn_miss.sum(axis=0)
            + slow_miss.sum(axis=0)
        )
        feasible = violation == 0.0
        score = np.where(feasible, out["f_obj"], INFEASIBLE + violation)
        return Scores(
            **out,
            feasible=feasible,
            violation=violation,
            score=score,
            falls=fallen.sum(axis=0),
            speed_error=np.where(fallen.any(axis=0), np.nan, np.where(straight, rel, 0.0).max(axis=0)),
            results=res,
        )

    def describe(self) -> dict:
        """The trial settings and draws (JSON-ready)."""
        return {
            "config": asdict(self.cfg),
            "push_level_n": self.trials.level,
            "features_from_s": self.features_from,
            "trials": self.trials.describe(),
        }

    def close(self):
        """Release the runner."""
        self.runner.close()


def measured_from(gait, seconds: float) -> float:
    """Start of the window of the objective's features [s]: after the slowest speed ramp
    the gait allows and half a second more, and no later than 60% of the horizon."""
    g = load_gait(gait)
    ramp = g.params.upper[g.params.index("speed_ramp")]
    return float(min(ramp + 0.5, 0.6 * seconds))
