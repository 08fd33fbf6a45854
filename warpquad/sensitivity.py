"""Parameter sensitivity with emcee: which controller parameters matter.

An emcee EnsembleSampler explores log p(P) = -score(P) / tau inside the bounds (-inf
outside), started in a small ball around a parameter vector; score is the robust
evaluator's (warpquad.evaluate: f_obj where feasible, ranked below every feasible score
where not). With vectorize=True each ensemble step is one batch of all walkers x trials.
A parameter whose samples spread widely (std / range large) barely changes the score:
it matters little; a tightly held one matters. Correlations show trade-offs.

Mixing: emcee's integrated autocorrelation time tau_int (per parameter, on the chain so
far) says how many steps make one independent sample. The run is called mixed when it is
at least MIX_FACTOR x the largest tau_int long (emcee's guidance: 50); otherwise the
report says plainly that it has not mixed, and how many steps it would need. Samples
after a burn-in of 2 x tau_int (or half the chain, if longer) are summarized.

Pinned: a parameter whose samples crowd one end of its bounds (PINNED_FRACTION of them
within PINNED_EDGE of the range) is flagged: the bound, not the objective, holds it.

A subset: the ensemble may sample only some parameters (`free`), the others held at the
file's values. emcee's stretch move mixes slowly in many dimensions (the trot's 69 free
parameters: acceptance 0.02 and an autocorrelation time near 50 steps, so about 2400
steps of 140 walkers to mix, hours on two cores); a handful of parameters mixes in a
budget, and answers how tightly the score holds those around the file's point.

Moves: emcee's default stretch move, or `moves="de"`, a mixture of differential-evolution
moves (constants.EMCEE_DE_MIX: emcee.moves.DEMove 0.8, DESnookerMove 0.2): a proposal
along the difference of two other walkers follows the correlations of the target (the
trot's eight-parameter subset has pairs at r = +0.84), where the stretch move's tau_int
grows with them.

The sampler's state lives in emcee's HDF backend (DIR/chain.h5), so a run resumes, also
to more steps; DIR/settings.json keeps what the chain was made with (parameters sampled,
start point, temperature, walkers, trials), and a resume with other settings is refused.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .constants import EMCEE_DE_MIX, EMCEE_MOVES
from .control.gait import load_gait
from .errors import WarpquadError
from .evaluate import Evaluator, TrialConfig
from .io import atomic_write_text, read_json

MIX_FACTOR = 50  # steps per autocorrelation time for a chain to count as mixed
PINNED_EDGE = 0.02  # within 2% of the range of a bound ...
PINNED_FRACTION = 0.3  # ... for 30% of the samples: pinned
TAU_EVERY = 50  # steps between autocorrelation estimates in the progress report


def emcee_moves(moves: str):
    """emcee's `moves` argument for an EMCEE_MOVES name (None: emcee's default stretch move)."""
    import emcee

    if moves == "stretch":
        return None
    if moves == "de":
        return [(getattr(emcee.moves, cls)(), weight) for cls, _, weight in EMCEE_DE_MIX]
    raise WarpquadError(f"sensitivity: --moves: {moves!r} is not one of {', '.join(EMCEE_MOVES)}")


def autocorrelation(chain: np.ndarray) -> np.ndarray | None:
    """emcee's integrated autocorrelation time per parameter [steps] of a (steps, walkers,
    ndim) chain, or None while the chain is too short for an estimate. Each parameter's
    estimate uses the walkers that moved in it: at a low acceptance some walkers may not
    have accepted a single proposal yet, and one constant walker makes emcee's mean
    autocorrelation function NaN for all. A parameter in which no two walkers moved gets
    inf: no estimate, and certainly not mixed."""
    import emcee

    if chain.shape[0] < 10:
        return None
    out = np.full(chain.shape[2], np.inf)
    moved = np.ptp(chain, axis=0) > 0  # (walkers, ndim); std can be 1e-17 for a constant column
    for i in range(chain.shape[2]):
        w = np.flatnonzero(moved[:, i])
        if len(w) < 2:
            continue
        try:
            with np.errstate(invalid="ignore", divide="ignore"):
                t = emcee.autocorr.integrated_time(chain[:, w, i : i + 1], tol=0, quiet=True)
        except Exception:  # emcee raises on degenerate chains
            continue
        if np.isfinite(t[0]):
            out[i] = float(t[0])
    return out


def sampled_indices(space, names=None) -> np.ndarray:
    """Indices into the parameter vector of the parameters to sample: every free one
    (names None), or those named, in the gait's order. A name the gait does not have, or
    one its bounds fix, is an error naming it."""
    if names is None:
        return np.flatnonzero(space.free)
    names = list(names)
    if not names:
        raise WarpquadError("sensitivity: --free: no parameter named")
    for n in names:
        if n not in space.names:
            raise WarpquadError(f"sensitivity: --free: {n!r} is not a controller parameter (see {space.source})")
        if not space.free[space.names.index(n)]:
            raise WarpquadError(f"sensitivity: --free: {n!r} is fixed by its bounds in {space.source}")
    if len(set(names)) != len(names):
        dup = sorted({n for n in names if names.count(n) > 1})
        raise WarpquadError(f"sensitivity: --free: {', '.join(dup)} named twice")
    return np.array(sorted(space.names.index(n) for n in names), dtype=int)


def _check_settings(path: Path, settings: dict):
    """Refuse to resume a chain made with other settings (one line naming the first that
    differs). A chain from before settings.json existed resumes on its shape alone."""
    if not path.exists():
        return
    old = read_json(path, "sensitivity settings file")
    old.setdefault("moves", "stretch")  # chains from before the option used emcee's default
    for k, v in settings.items():
        if old.get(k) != v:
            raise WarpquadError(f"{path}: cannot resume: {k} was {old.get(k)!r}, now {v!r}")


def _finite_or_none(x):
    return float(x) if np.isfinite(x) else None


def run_sensitivity(
    dog,
    gait,
    params,
    *,
    walkers: int | None = None,
    steps: int = 400,
    trials: TrialConfig | None = None,
    tau: float | None = None,
    seed: int = 0,
    free=None,
    out_dir=None,
    resume: bool = False,
    threads=None,
    device: str = "cpu",
    progress=None,
    runner=None,
    moves: str = "stretch",
) -> dict:
    """Sample around `params` (P,) and report per-parameter spread, correlations, mixing.

    Args:
        walkers: ensemble size (default 2 x free parameters + 2, emcee's minimum is 2x).
        steps: ensemble steps (each one batch of all walkers x trials).
        trials: the evaluator's trials (default: 1 unpushed start, 6 s).
        tau: temperature of log p = -score / tau (default 5% of f_obj at params, so a 5%
            worse controller is e times less likely).
        free: names of the parameters to sample (default every free one); the others
            stay at `params`.
        out_dir: where chain.h5, sensitivity.json, sensitivity.md and sensitivity.png go.
        resume: continue the chain in out_dir/chain.h5 (a larger steps extends it).
        progress: callback(step, steps, best f_obj, tau_int estimate or None).
        runner: a CaseBatch runner (default in-process; warpquad.distributed for Ray).
        moves: emcee's proposal, one of EMCEE_MOVES (module docstring).
    """
    import emcee

    move_list = emcee_moves(moves)

    gait = load_gait(gait)
    space = gait.params
    p0 = space.batch(params, 1)[0]
    free = sampled_indices(space, free)
    ndim = len(free)
    walkers = walkers or 2 * ndim + 2
    if walkers < 2 * ndim:
        raise WarpquadError(f"sensitivity: walkers must be >= 2 x {ndim} free parameters, got {walkers}")
    trials = trials or TrialConfig(starts=1, pushes=0, seconds=6.0, speed_window=2.0)
    ev = Evaluator(dog, gait, trials, runner=runner, threads=threads, device=device)
    lo, hi = space.lower[free], space.upper[free]
    out = Path(out_dir) if out_dir else None
    backend = None
    try:
        s0 = ev(p0[None])
        f0 = float(s0.f_obj[0])
        tau = float(tau or max(0.05 * f0, 1e-6))

        def log_prob(x):
            x = np.atleast_2d(x)
            res = np.full(len(x), -np.inf)
            inside = np.all((x >= lo) & (x <= hi), axis=1)
            if inside.any():
                full = np.tile(p0, (int(inside.sum()), 1))
                full[:, free] = x[inside]
                res[inside] = -ev(full).score / tau
            return res

        if out is not None:
            out.mkdir(parents=True, exist_ok=True)
            settings = {
                "gait": gait.name,
                "sampled": [space.names[i] for i in free],
                "start": [float(x) for x in p0],
                "tau": tau,
                "walkers": int(walkers),
                "seed": int(seed),
                "moves": moves,
                "trials": json.loads(json.dumps(ev.describe())),  # as settings.json will read back (lists)
            }
            if resume:
                _check_settings(out / "settings.json", settings)
            chain_file = out / "chain.h5"
            backend = emcee.backends.HDFBackend(str(chain_file))
            if not resume:
                backend.reset(walkers, ndim)
                atomic_write_text(out / "settings.json", json.dumps(settings, indent=1) + "\n")
            else:
                try:
                    shape = backend.shape
                    done_before = backend.iteration
                except Exception:  # h5py's OSError / KeyError for a missing, truncated or foreign file
                    raise WarpquadError(f"{chain_file}: cannot resume: not a readable emcee chain") from None
                if shape != (walkers, ndim):
                    raise WarpquadError(
                        f"{chain_file}: made with {shape[0]} walkers x {shape[1]} parameters, not {walkers} x {ndim}"
                    )
                del done_before
        elif resume:
            raise WarpquadError("sensitivity: --resume needs --out")
        sampler = emcee.EnsembleSampler(walkers, ndim, log_prob, vectorize=True, backend=backend, moves=move_list)
        done = backend.iteration if (backend is not None and resume) else 0
        if done == 0:
            rng = np.random.default_rng(seed)
            state = np.clip(p0[free] + rng.normal(0.0, 0.01, (walkers, ndim)) * (hi - lo), lo, hi)
            sampler.random_state = np.random.RandomState(seed).get_state()  # emcee's proposal stream
        else:
            state = backend.get_last_sample()  # positions, log p and emcee's random state
        remaining = max(0, steps - done)
        for k, _ in enumerate(sampler.sample(state, iterations=remaining, store=True), start=done + 1):
            if progress is not None:
                est = None
                if k % TAU_EVERY == 0 or k == steps:
                    t = autocorrelation(sampler.get_chain())
                    est = None if t is None else float(np.max(t))
                progress(k, steps, float(-sampler.get_log_prob()[-1].max() * tau), est)
    finally:
        ev.close()
    chain = sampler.get_chain()  # (steps, walkers, ndim)
    logp = sampler.get_log_prob()
    tau_int = autocorrelation(chain)
    n_steps = int(chain.shape[0])
    tau_max = float(np.max(tau_int)) if tau_int is not None else float("nan")
    mixed = bool(tau_int is not None and n_steps >= MIX_FACTOR * tau_max)
    burn = int(min(max(2 * tau_max, n_steps // 2), n_steps - 1)) if np.isfinite(tau_max) else n_steps // 2
    samples = chain[burn:].reshape(-1, ndim)
    finite = np.isfinite(logp[burn:].reshape(-1))
    samples = samples[finite] if finite.any() else samples
    spread = samples.std(axis=0) / (hi - lo)
    corr = np.corrcoef(samples, rowvar=False) if len(samples) > 2 else np.zeros((ndim, ndim))
    corr = np.nan_to_num(corr)
    names = [space.names[i] for i in free]
    order = np.argsort(spread)
    pairs = [(names[i], names[j], float(corr[i, j])) for i in range(ndim) for j in range(i + 1, ndim)]
    pairs.sort(key=lambda t: -abs(t[2]))
    u = (samples - lo) / (hi - lo)
    at_lo = (u < PINNED_EDGE).mean(axis=0)
    at_hi = (u > 1 - PINNED_EDGE).mean(axis=0)
    pinned = [
        {
            "name": names[i],
            "bound": "lower" if at_lo[i] >= at_hi[i] else "upper",
            "value": float(lo[i] if at_lo[i] >= at_hi[i] else hi[i]),
            "fraction": float(max(at_lo[i], at_hi[i])),
        }
        for i in range(ndim)
        if max(at_lo[i], at_hi[i]) >= PINNED_FRACTION
    ]
    if tau_int is None:
        verdict = f"NOT MIXED: {n_steps} steps are too few for even an autocorrelation estimate."
    elif not np.isfinite(tau_max):
        stuck = [space.names[free[i]] for i in np.flatnonzero(~np.isfinite(tau_int))]
        verdict = f"NOT MIXED: fewer than two walkers moved in {', '.join(stuck)} (every proposal rejected)"
    elif mixed:
        verdict = (
            f"mixed: {n_steps} steps = {n_steps / tau_max:.0f} x the largest autocorrelation time "
            f"({tau_max:.1f} steps; >= {MIX_FACTOR} needed)"
        )
    else:
        verdict = (
            f"NOT MIXED: {n_steps} steps are {n_steps / tau_max:.1f} x the largest autocorrelation time "
            f"({tau_max:.1f} steps, an estimate that itself needs a longer chain); mixing needs >= "
            f"{MIX_FACTOR} x, about {int(np.ceil(MIX_FACTOR * tau_max))} steps"
        )
    res = {
        "gait": gait.name,
        "walkers": walkers,
        "steps": n_steps,
        "moves": moves,
        "sampled": names,
        "held": int(space.free.sum()) - ndim,
        "trials": ev.describe(),
        "tau": tau,
        "f_obj_start": f0,
        "feasible_start": bool(s0.feasible[0]),
        "acceptance": float(np.mean(sampler.acceptance_fraction)),
        "mixing": {
            # null: no estimate (a parameter whose walkers never moved)
            "autocorrelation_time": None if tau_int is None else [_finite_or_none(x) for x in tau_int],
            "autocorrelation_time_max": _finite_or_none(tau_max),
            "mix_factor_needed": MIX_FACTOR,
            "mixed": mixed,
            "burn_in": burn,
            "verdict": verdict,
        },
        "parameters": [
            {
                "name": names[i],
                "value": float(p0[free[i]]),
                "mean": float(samples[:, i].mean()),
                "std": float(samples[:, i].std()),
                "spread": float(spread[i]),
                "autocorrelation_time": None if tau_int is None else _finite_or_none(tau_int[i]),
            }
            for i in order
        ],
        "pinned": pinned,
        "matters_most": [names[i] for i in order[:5]],
        "matters_least": [names[i] for i in order[::-1][:5]],
        "correlations": [{"a": a, "b": b, "r": r} for a, b, r in pairs[:10]],
    }
    if out is not None:
        atomic_write_text(out / "sensitivity.json", json.dumps(res, indent=1) + "\n")
        atomic_write_text(out / "sensitivity.md", format_report(res))
        corner_plot(samples, names, order[:6], out / "sensitivity.png")
    return res


_MOVE_WORDS = {
    "stretch": "stretch move",
    "de": "differential-evolution moves: " + ", ".join(f"{name} {w:g}" for _, name, w in EMCEE_DE_MIX),
}


def format_report(res: dict) -> str:
    """Markdown: the parameters from most to least sensitive, and the strongest correlations."""
    lines = [
        f"# Sensitivity of the {res['gait']} controller",
        "",
        f"emcee ({_MOVE_WORDS[res.get('moves', 'stretch')]}), {res['walkers']} walkers x {res['steps']} steps, "
        "each walker on "
        f"{len(res['trials']['trials'])} trial(s) of {res['trials']['config']['seconds']:g} s; "
        f"log p = -score / {res['tau']:.4g}; acceptance {res['acceptance']:.2f}; f_obj at the start "
        f"{res['f_obj_start']:.4f}. "
        + (
            f"Sampled: {len(res['sampled'])} parameters; the gait's {res['held']} other free ones held at "
            "the file's values. "
            if res.get("held")
            else ""
        )
        + "Spread = std of the chain after its burn-in "
        f"({res['mixing']['burn_in']} steps) / parameter range: small means the score holds the parameter "
        "tightly (it matters).",
        "",
        f"**Mixing**: {res['mixing']['verdict']}.",
        "",
        "| parameter | value | mean | std | spread |",
        "| --- | --- | --- | --- | --- |",
    ]
    for p in res["parameters"]:
        lines.append(f"| {p['name']} | {p['value']:.4g} | {p['mean']:.4g} | {p['std']:.3g} | {p['spread']:.3f} |")
    if res["pinned"]:
        lines += [
            "",
            "Pinned at a bound (the bound, not the score, holds them):",
            "",
            "| parameter | bound | value | samples there |",
            "| --- | --- | --- | --- |",
        ]
        for p in res["pinned"]:
            lines.append(f"| {p['name']} | {p['bound']} | {p['value']:.4g} | {p['fraction'] * 100:.0f}% |")
    lines += ["", "Strongest correlations:", "", "| a | b | r |", "| --- | --- | --- |"]
    for c in res["correlations"]:
        lines.append(f"| {c['a']} | {c['b']} | {c['r']:+.2f} |")
    return "\n".join(lines) + "\n"


def corner_plot(samples: np.ndarray, names, idx, path):
    """A corner-style PNG (histograms on the diagonal, scatter below) of the chosen parameters."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    idx = list(idx)
    k = len(idx)
    fig, axes = plt.subplots(k, k, figsize=(2.2 * k, 2.2 * k), squeeze=False)
    for r in range(k):
        for c in range(k):
            ax = axes[r][c]
            if c > r:
                ax.axis("off")
                continue
            if r == c:
                ax.hist(samples[:, idx[c]], bins=20, color="#4c72b0")
            else:
                ax.scatter(samples[:, idx[c]], samples[:, idx[r]], s=2, alpha=0.4, color="#4c72b0")
            if r == k - 1:
                ax.set_xlabel(names[idx[c]], fontsize=7)
            if c == 0 and r > 0:
                ax.set_ylabel(names[idx[r]], fontsize=7)
            ax.tick_params(labelsize=6)
    fig.suptitle("most sensitive parameters (chain after burn-in)", fontsize=9)
    fig.tight_layout()
    tmp = Path(path).with_name(f".{Path(path).name}.tmp.png")
    fig.savefig(tmp, dpi=110)
    plt.close(fig)
    tmp.replace(path)
