"""Greedy stochastic local search over the controller's parameters (Coros et al. 2011, Sec. 4).

Each iteration perturbs the current best: every free parameter with probability
`p_perturb`, by U(-step, step) x (upper - lower), clamped to the bounds; the whole
population (x `seeds` start perturbations per candidate) is one batched rollout; the best
candidate replaces the incumbent if its mean f_obj is lower.

Determinism: the candidates come from one numpy Generator seeded by `seed`, the rollouts
are bit-identical whatever the thread count, and each candidate's start perturbations are
the same every iteration; so the same seed gives the same result. A checkpoint (best,
history, the Generator's state) is written atomically after every iteration; `resume`
continues from it and ends where an uninterrupted run would.
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from .control.gait import Gait, load_gait
from .errors import WarpquadError
from .io import atomic_write_text, read_json
from .objective import objective_terms
from .reference import Reference, load_reference
from .rollout import Rollout

TERMS = ("f_obj", "f_d", "f_v", "f_h", "f_r")


@dataclass
class SearchConfig:
    """Settings of a search (saved in the checkpoint; a resume must match them)."""

    gait: str
    iterations: int = 100
    population: int = 128
    seconds: float = 5.0
    seed: int = 0
    seeds: int = 1  # start perturbations per candidate (averaged)
    p_perturb: float = 0.2
    step: float = 0.1
    features_from: float | None = None  # default: after the speed ramp + 0.5 s

    def measured_from(self, gait: Gait) -> float:
        """Start of the measured window [s]."""
        if self.features_from is not None:
            return self.features_from
        ramp = gait.params.upper[gait.params.index("speed_ramp")]
        return min(ramp + 0.5, 0.6 * self.seconds)


class Evaluator:
    """f_obj and its terms for a batch of parameter vectors: one batched rollout."""

    def __init__(
        self,
        dog,
        gait,
        *,
        reference: Reference,
        worlds: int,
        seconds: float,
        features_from: float,
        seeds: int = 1,
        seed: int = 0,
        threads=None,
        device="cpu",
    ):
        self.gait = load_gait(gait)
        self.ref = reference
        self.seconds = seconds
        self.features_from = features_from
        self.seeds = seeds
        self.seed = seed
        self.rollout = Rollout(dog, self.gait, worlds=worlds * seeds, threads=threads, device=device)
        self.capacity = worlds

    def __call__(self, cands: np.ndarray) -> dict:
        """cands (N, P), N <= capacity -> {term: (N,)} averaged over the start seeds."""
        n = len(cands)
        if n > self.capacity:
            raise WarpquadError(f"Evaluator: {n} candidates > capacity {self.capacity}")
        full = np.tile(self.gait.params.default, (self.capacity * self.seeds, 1))
        full[: n * self.seeds] = np.repeat(cands, self.seeds, axis=0)
        self.rollout.reset(full, seed=self.seed)
        traj = self.rollout.run(self.seconds, record_hz=0, features_from=self.features_from)
        terms = objective_terms(
            traj.features,
            self.ref,
            target_speed=self.gait.target_speed,
            fallen=traj.fallen,
            fall_time=traj.fall_time,
            seconds=self.seconds,
        )
        out = {k: v[: n * self.seeds].reshape(n, self.seeds).mean(axis=1) for k, v in terms.items()}
        out["fallen"] = traj.fallen[: n * self.seeds].reshape(n, self.seeds).any(axis=1)
        out["wall_s"] = traj.wall_s
        return out

    def close(self):
        """Stop worker threads."""
        self.rollout.close()


def perturb(rng: np.random.Generator, best: np.ndarray, space, n: int, *, p: float, step: float) -> np.ndarray:
    """n candidates around best: each free parameter with probability p moved by
    U(-step, step) x range, clamped."""
    rng_range = space.upper - space.lower
    mask = (rng.random((n, space.size)) < p) & space.free[None]
    delta = rng.uniform(-step, step, (n, space.size)) * rng_range[None]
    return space.clip(best[None] + np.where(mask, delta, 0.0))


def params_toml(gait: Gait, vec: np.ndarray, *, header: str = "") -> str:
    """A parameter file loadable by `warpquad run --params`."""
    lines = [f"# {ln}" for ln in header.splitlines() if ln] + ["", "[params]"]
    for name, v in gait.params.to_dict(vec).items():
        lines.append(f"{name} = {v:.9g}")
    return "\n".join(lines) + "\n"


def greedy_search(
    dog,
    config: SearchConfig,
    *,
    out_dir=None,
    resume: bool = False,
    threads=None,
    device: str = "cpu",
    start=None,
    progress=None,
) -> dict:
    """Run (or resume) the search. Returns {"best": (P,), "best_terms": {...}, "history": [...]}.

    Files in out_dir (if given): checkpoint.json (every iteration), best.toml and
    history.json (every iteration, and at the end).
    """
    gait = load_gait(config.gait)
    space = gait.params
    ref = load_reference(gait.name)
    out = Path(out_dir) if out_dir is not None else None
    ckpt_path = out / "checkpoint.json" if out else None
    rng = np.random.default_rng(config.seed)
    history = []
    best = space.default.copy() if start is None else space.batch(start, 1)[0]
    best_terms = None
    it0 = 0
    if resume:
        if ckpt_path is None or not ckpt_path.exists():
            raise WarpquadError(f"--resume: no checkpoint at {ckpt_path}")
        ck = read_json(ckpt_path, "checkpoint")
        missing = [k for k in ("config", "iteration", "best", "best_terms", "history", "rng_state") if k not in ck]
        if missing:
            raise WarpquadError(f"{ckpt_path}: {missing[0]}: missing (not a warpquad optimize checkpoint)")
        if ck["config"] != asdict(config):
            diff = {k: (ck["config"].get(k), v) for k, v in asdict(config).items() if ck["config"].get(k) != v}
            raise WarpquadError(f"--resume: {ckpt_path} was made with other settings: {diff}")
        best = np.array(ck["best"], dtype=float)
        best_terms = ck["best_terms"]
        history = ck["history"]
        rng.bit_generator.state = ck["rng_state"]
        it0 = ck["iteration"] + 1
    ev = Evaluator(
        dog,
        gait,
        reference=ref,
        worlds=config.population,
        seconds=config.seconds,
        features_from=config.measured_from(gait),
        seeds=config.seeds,
        seed=config.seed,
        threads=threads,
        device=device,
    )
    try:
        if best_terms is None:  # evaluate the start point
            r = ev(best[None])
            best_terms = {k: float(r[k][0]) for k in TERMS}
        t_start = time.perf_counter()
        for it in range(it0, config.iterations):
            t0 = time.perf_counter()
            cands = perturb(rng, best, space, config.population, p=config.p_perturb, step=config.step)
            r = ev(cands)
            i = int(np.argmin(r["f_obj"]))
            improved = bool(r["f_obj"][i] < best_terms["f_obj"])
            if improved:
                best = cands[i].copy()
                best_terms = {k: float(r[k][i]) for k in TERMS}
            wall = time.perf_counter() - t0
            history.append(
                {
                    "iteration": it,
                    "best_f_obj": best_terms["f_obj"],
                    **{k: best_terms[k] for k in TERMS[1:]},
                    "evaluations": (it + 1) * config.population * config.seeds,
                    "seconds": time.perf_counter() - t_start,
                    "improved": improved,
                    "alive": int((~r["fallen"]).sum()),
                }
            )
            if out is not None:
                _save(out, gait, config, it, best, best_terms, history, rng)
            if progress is not None:
                progress(it, config, best_terms, config.population * config.seeds / wall, improved)
    finally:
        ev.close()
    return {"best": best, "best_terms": best_terms, "history": history, "gait": gait.name}


def _save(out: Path, gait, config, it, best, best_terms, history, rng):
    """checkpoint.json (atomically, last), best.toml and history.json."""
    out.mkdir(parents=True, exist_ok=True)
    header = (
        f"Best parameters of `warpquad optimize --gait {gait.name}` after iteration {it}: "
        f"f_obj {best_terms['f_obj']:.4f} (f_d {best_terms['f_d']:.4f}, f_v {best_terms['f_v']:.4f}, "
        f"f_h {best_terms['f_h']:.3f}, f_r {best_terms['f_r']:.3f})"
    )
    atomic_write_text(out / "best.toml", params_toml(gait, best, header=header))
    atomic_write_text(out / "history.json", json.dumps({"gait": gait.name, "iterations": history}, indent=1) + "\n")
    atomic_write_text(
        out / "checkpoint.json",
        json.dumps(
            {
                "config": asdict(config),
                "iteration": it,
                "best": best.tolist(),
                "best_terms": best_terms,
                "history": history,
                "rng_state": rng.bit_generator.state,
            }
        )
        + "\n",
    )
