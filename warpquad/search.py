"""Searches over the controller's parameters on the robust evaluator (warpquad.evaluate).

- greedy (the default; Coros et al. 2011, Sec. 4): each iteration perturbs the current
  best, every free parameter with probability `p_perturb`, by U(-step, step) x (upper -
  lower), clamped to the bounds; the best candidate replaces the incumbent if it ranks
  better (feasible first, then f_obj);
- cma: CMA-ES (the `cma` package) on the same evaluator, in coordinates scaled to each
  free parameter's bounds ([0, 1]), sigma0 `sigma0`, population `population`, the
  ranking's score as its fitness.

Both evaluate `population` candidates x the trials per iteration in one batch, so at
equal iterations and population they use the same rollouts.

Determinism: candidates come from one generator seeded by `seed` (CMA-ES: its normal
draws come from a RandomState of its own, never numpy's global one), the trials are fixed
by their own seed, every case's result is independent of the batch it runs in; so the
same seed gives the same result whatever the threads, batch slots or machines. A
checkpoint (incumbent, history, the generators' states) is written atomically after
every iteration; `resume` continues from it, also to a larger `iterations`, and ends
where an uninterrupted run would (to exactly the count done, it records that count, as a
run of that length would; to fewer, it is refused). Any other changed setting is refused.
"""

from __future__ import annotations

import base64
import math
import pickle
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from .constants import CMA_SIGMA0, GREEDY_P_PERTURB, GREEDY_STEP
from .control.gait import Gait, load_gait
from .errors import WarpquadError
from .evaluate import TERMS, Evaluator, TrialConfig
from .io import atomic_write_text, read_json

METHODS = ("greedy", "cma")


@dataclass
class SearchConfig:
    """Settings of a search (saved in the checkpoint; a resume must match them, but for
    a larger `iterations`)."""

    gait: str
    method: str = "greedy"
    iterations: int = 40
    population: int = 32
    seed: int = 0
    p_perturb: float = GREEDY_P_PERTURB  # greedy: probability that a free parameter moves
    step: float = GREEDY_STEP  # greedy: largest move, as a fraction of the parameter's range
    sigma0: float = CMA_SIGMA0  # cma: initial step, as a fraction of each parameter's range
    trials: TrialConfig = field(default_factory=TrialConfig)

    def check(self):
        """WarpquadError naming the bad setting."""
        if self.method not in METHODS:
            raise WarpquadError(f"search: method must be one of {', '.join(METHODS)}, got {self.method!r}")
        if self.iterations < 1 or self.population < 1:
            raise WarpquadError("search: iterations and population must be >= 1")
        if self.method == "cma" and self.population < 2:
            raise WarpquadError("search: CMA-ES needs a population of at least 2")
        for k in ("p_perturb", "step", "sigma0"):
            v = getattr(self, k)
            if not (math.isfinite(v) and 0 < v <= 1):
                raise WarpquadError(f"search: {k} must be in (0, 1], got {v}")
        self.trials.check()

    def as_dict(self) -> dict:
        """JSON-ready settings."""
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> SearchConfig:
        """The inverse of as_dict."""
        d = dict(d)
        trials = dict(d.get("trials", {}))
        known = (("", cls.__dataclass_fields__, d), ("trials.", TrialConfig.__dataclass_fields__, trials))
        for name, keys, given in known:
            unknown = sorted(set(given) - set(keys))
            if unknown:  # a newer warpquad's setting: refuse rather than drop what it meant
                raise WarpquadError(f"search settings: {name}{unknown[0]}: unknown setting (made by a newer warpquad?)")
        d["trials"] = TrialConfig(**trials)
        return cls(**d)


def perturb(rng: np.random.Generator, best: np.ndarray, space, n: int, *, p: float, step: float) -> np.ndarray:
    """n candidates around best: each free parameter with probability p moved by
    U(-step, step) x range, clamped."""
    rng_range = space.upper - space.lower
    mask = (rng.random((n, space.size)) < p) & space.free[None]
    delta = rng.uniform(-step, step, (n, space.size)) * rng_range[None]
    return space.clip(best[None] + np.where(mask, delta, 0.0))


PARAM_DIGITS = ".9g"  # how a parameter file writes each value


def params_toml(gait: Gait, vec: np.ndarray, *, header: str = "") -> str:
    """A parameter file loadable by `warpquad run --params`."""
    lines = [f"# {ln}" for ln in header.splitlines() if ln] + ["", "[params]"]
    for name, v in gait.params.to_dict(vec).items():
        lines.append(f"{name} = {v:{PARAM_DIGITS}}")
    return "\n".join(lines) + "\n"


def as_written(vec: np.ndarray) -> np.ndarray:
    """The parameters as params_toml writes them (and load_params_file reads them back)."""
    return np.array([float(f"{v:{PARAM_DIGITS}}") for v in vec])


class _CMA:
    """CMA-ES over the free parameters scaled to [0, 1], with its own normal generator."""

    def __init__(self, space, start: np.ndarray, cfg: SearchConfig):
        import cma

        self.free = np.flatnonzero(space.free)
        self.lo, self.hi = space.lower[self.free], space.upper[self.free]
        self.base = start.copy()
        self.rs = np.random.RandomState(cfg.seed)
        x0 = (start[self.free] - self.lo) / (self.hi - self.lo)
        opts = {
            "bounds": [0.0, 1.0],
            "popsize": cfg.population,
            "randn": self.rs.randn,
            "seed": np.nan,
            "verbose": -9,
            "maxiter": 10**9,
            "tolx": 0.0,
            "tolfun": 0.0,
            "tolfunhist": 0.0,
            "tolstagnation": 10**9,
            "tolflatfitness": 10**9,
        }
        self.es = cma.CMAEvolutionStrategy(np.clip(x0, 0.0, 1.0), cfg.sigma0, opts)
        self._asked = None

    def ask(self) -> np.ndarray:
        self._asked = self.es.ask()
        X = np.clip(np.array(self._asked), 0.0, 1.0)
        cands = np.tile(self.base, (len(X), 1))
        cands[:, self.free] = self.lo + X * (self.hi - self.lo)
        return cands

    def tell(self, scores: np.ndarray):
        self.es.tell(self._asked, [float(s) for s in scores])

    def state(self) -> str:
        return base64.b64encode(pickle.dumps(self)).decode("ascii")

    @staticmethod
    def from_state(s: str) -> _CMA:
        return pickle.loads(base64.b64decode(s.encode("ascii")))


def _describe_estimate(cfg: SearchConfig, per_case_s: float, trials: int) -> str:
    total = cfg.iterations * cfg.population * trials * per_case_s
    return (
        f"{cfg.iterations} iterations x {cfg.population} candidates x {trials} trials of {cfg.trials.seconds:g} s"
        + ("" if cfg.trials.skill_seconds is None else f" (the skill trials {cfg.trials.skill_seconds:g} s)")
        + "; "
        f"estimated {total / 60:.1f} min at {per_case_s * 1e3:.0f} ms per case (less where candidates fall)"
    )


def optimize(
    dog,
    config: SearchConfig,
    *,
    out_dir=None,
    resume: bool = False,
    threads=None,
    device: str = "cpu",
    start=None,
    progress=None,
    say=None,
    runner=None,
) -> dict:
    """Run (or resume) a search. Returns {"best": (P,), "best_terms": {...}, "history": [...],
    "gait", "method", "wall_s", "cases", "probes", "simulated_s"} (probes: the exact step
    trials' edge probes, one of `settle` s per candidate evaluated, cases' start point
    included; simulated_s includes them).

    Args:
        config: the SearchConfig.
        out_dir: where checkpoint.json (every iteration), best.toml, history.json and
            trials.json go.
        resume: continue from out_dir/checkpoint.json (also to more iterations; to the
            count done, finish there; never to fewer).
        start: the start point (P,); default the gait's defaults.
        progress: callback(iteration, config, best_row, cases_per_s, improved, eta_s).
        say: callback(text) for the start-of-run estimate.
        runner: a CaseBatch runner (default in-process; see warpquad.distributed).
    """
    config.check()
    gait = load_gait(config.gait)
    space = gait.params
    out = Path(out_dir) if out_dir is not None else None
    ckpt_path = out / "checkpoint.json" if out else None
    rng = np.random.default_rng(config.seed)
    history: list = []
    best = space.default.copy() if start is None else space.batch(start, 1)[0]
    best_row = None
    it0 = 0
    cma_state = None
    if resume:
        if ckpt_path is None:
            raise WarpquadError("--resume needs --out")
        if not ckpt_path.exists():
            raise WarpquadError(f"{ckpt_path}: --resume: no checkpoint there")
        ck = read_json(ckpt_path, "checkpoint")
        missing = [k for k in ("config", "iteration", "best", "best_row", "history", "rng_state") if k not in ck]
        if missing:
            raise WarpquadError(f"{ckpt_path}: {missing[0]}: missing (not a warpquad optimize checkpoint)")
        # the checkpoint's settings with today's defaults for any it predates (a setting
        # added since, at its default, is the same search)
        try:
            theirs = SearchConfig.from_dict(ck["config"]).as_dict()
        except WarpquadError as e:
            raise WarpquadError(f"{ckpt_path}: {e}") from None
        mine = config.as_dict()
        diff = {k: (theirs.get(k), v) for k, v in mine.items() if k != "iterations" and theirs.get(k) != v}
        if diff:
            raise WarpquadError(f"{ckpt_path}: --resume: made with other settings (checkpoint, now): {diff}")
        best = np.array(ck["best"], dtype=float)
        best_row = ck["best_row"]
        history = ck["history"]
        rng.bit_generator.state = ck["rng_state"]
        cma_state = ck.get("cma_state")
        it0 = ck["iteration"] + 1
        if config.iterations < it0:
            raise WarpquadError(
                f"{ckpt_path}: --resume: --iterations {config.iterations} is fewer than the {it0} done there"
            )
    ev = Evaluator(dog, gait, config.trials, runner=runner, threads=threads, device=device)
    cma_es = None
    try:
        if out is not None:
            import json

            atomic_write_text(out / "trials.json", json.dumps(ev.describe(), indent=1) + "\n")
        if best_row is None:  # evaluate the start point
            t0 = time.perf_counter()
            best_row = ev(best[None]).row(0)
            per_case = (time.perf_counter() - t0) / ev.trials_per_candidate
            if say:
                say(
                    f"start point: {_row_text(best_row)}; "
                    + _describe_estimate(config, per_case, ev.trials_per_candidate)
                )
        if config.method == "cma":
            cma_es = _CMA.from_state(cma_state) if cma_state else _CMA(space, best, config)
        t_start = time.perf_counter()
        wall0 = history[-1]["seconds"] if history else 0.0
        for it in range(it0, config.iterations):
            t0 = time.perf_counter()
            cands = (
                cma_es.ask()
                if cma_es is not None
                else perturb(rng, best, space, config.population, p=config.p_perturb, step=config.step)
            )
            sc = ev(cands)
            if cma_es is not None:
                cma_es.tell(sc.score)
            i = int(np.argmin(sc.score))
            improved = bool(sc.score[i] < best_row["score"])
            if improved:
                best = cands[i].copy()
                best_row = sc.row(i)
            wall = time.perf_counter() - t0
            cases = len(cands) * ev.trials_per_candidate
            history.append(
                {
                    "iteration": it,
                    **{f"best_{k}": best_row[k] for k in ("score", "feasible", *TERMS)},
                    "cases": (it + 1) * cases,
                    "seconds": wall0 + time.perf_counter() - t_start,
                    "improved": improved,
                    "feasible_candidates": int(sc.feasible.sum()),
                    "falls": int(sc.falls.sum()),
                    "simulated_s": float(sc.results.simulated_s.sum()),
                    "wall_s": wall,
                }
            )
            if out is not None:
                _save(out, gait, config, it, best, best_row, history, rng, cma_es)
            if progress is not None:
                eta = wall * (config.iterations - it - 1)
                progress(it, config, best_row, cases / max(wall, 1e-9), improved, eta)
        if resume and it0 == config.iterations and out is not None:
            # resumed exactly at its end (a run stopped after that many iterations): the
            # checkpoint now records the count asked for, as a run of that count writes it
            _save(out, gait, config, it0 - 1, best, best_row, history, rng, cma_es)
    finally:
        ev.close()
    best_terms = {k: best_row[k] for k in TERMS}
    # over all of the search's runs, as wall_s (a resumed run's own evaluator saw only its
    # iterations): the start point's trials + population x trials per iteration
    cases = ev.trials_per_candidate + history[-1]["cases"] if history else ev.cases_run
    return {
        "best": best,
        "best_row": best_row,
        "best_terms": best_terms,
        "history": history,
        "gait": gait.name,
        "method": config.method,
        "cases": cases,
        "probes": ev.probes_per_candidate * cases // ev.trials_per_candidate,  # one per candidate evaluated
        "simulated_s": ev.sim_seconds,  # this run's
        "wall_s": history[-1]["seconds"] if history else 0.0,
    }


def greedy_search(dog, config: SearchConfig, **kw) -> dict:
    """optimize() with method "greedy" (the paper's search)."""
    if config.method != "greedy":
        raise WarpquadError(f"greedy_search: config.method is {config.method!r}")
    return optimize(dog, config, **kw)


def _row_text(r: dict) -> str:
    feas = "feasible" if r["feasible"] else f"infeasible (violation {r['violation']:.2f}, {r['falls']} falls)"
    return (
        f"f_obj {r['f_obj']:.3f} (f_d {r['f_d']:.4f} f_v {r['f_v']:.4f} f_h {r['f_h']:.3f} f_r {r['f_r']:.3f}), {feas}"
    )


def _save(out: Path, gait, config, it, best, best_row, history, rng, cma_es):
    """checkpoint.json (atomically, last), best.toml and history.json."""
    import json

    out.mkdir(parents=True, exist_ok=True)
    header = (
        f"Best parameters of `warpquad optimize --gait {gait.name} --method {config.method}` after iteration "
        f"{it}: {_row_text(best_row)}"
    )
    atomic_write_text(out / "best.toml", params_toml(gait, best, header=header))
    atomic_write_text(
        out / "history.json",
        json.dumps({"gait": gait.name, "method": config.method, "iterations": history}, indent=1) + "\n",
    )
    ck = {
        "config": config.as_dict(),
        "iteration": it,
        "best": best.tolist(),
        "best_row": best_row,
        "history": history,
        "rng_state": rng.bit_generator.state,
    }
    if cma_es is not None:
        ck["cma_state"] = cma_es.state()
    atomic_write_text(out / "checkpoint.json", json.dumps(ck) + "\n")


def row_text(r: dict) -> str:
    """One line describing a best_row (for progress printing)."""
    return _row_text(r)
