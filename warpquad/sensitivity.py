"""Parameter sensitivity with emcee: which controller parameters matter.

An emcee EnsembleSampler explores log p(P) = -f_obj(P) / tau inside the bounds (-inf
outside), started in a small ball around an optimized parameter vector. With
vectorize=True each ensemble step is one batched rollout of all walkers. A parameter
whose samples spread widely (std / range large) barely changes f_obj: it matters
little; a tightly held one matters. Correlations between parameters show trade-offs.

The sampler's state lives in emcee's HDF backend (DIR/chain.h5), so a run resumes.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .control.gait import load_gait
from .errors import WarpquadError
from .io import atomic_write_text
from .reference import load_reference
from .search import Evaluator, SearchConfig


def run_sensitivity(
    dog,
    gait,
    params,
    *,
    walkers: int | None = None,
    steps: int = 40,
    seconds: float = 4.0,
    tau: float | None = None,
    seed: int = 0,
    out_dir=None,
    resume: bool = False,
    threads=None,
    device: str = "cpu",
    progress=None,
) -> dict:
    """Sample around `params` (P,) and report per-parameter spread and correlations.

    Args:
        walkers: ensemble size (default 2 x free parameters + 2, emcee's minimum is 2x).
        steps: ensemble steps (each one batched rollout of all walkers).
        seconds: rollout length [s].
        tau: temperature of log p = -f_obj / tau (default 5% of f_obj at params, so a
            5% worse controller is e times less likely).
        out_dir: where chain.h5, sensitivity.json, sensitivity.md and sensitivity.png go.
        resume: continue the chain in out_dir/chain.h5.
    """
    import emcee

    gait = load_gait(gait)
    space = gait.params
    p0 = space.batch(params, 1)[0]
    free = np.flatnonzero(space.free)
    ndim = len(free)
    walkers = walkers or 2 * ndim + 2
    if walkers < 2 * ndim:
        raise WarpquadError(f"sensitivity: walkers must be >= 2 x {ndim} free parameters, got {walkers}")
    cfg = SearchConfig(gait=gait.name, seconds=seconds)
    ev = Evaluator(
        dog,
        gait,
        reference=load_reference(gait.name),
        worlds=walkers,
        seconds=seconds,
        features_from=cfg.measured_from(gait),
        seed=seed,
        threads=threads,
        device=device,
    )
    lo, hi = space.lower[free], space.upper[free]
    f0 = float(ev(p0[None])["f_obj"][0])
    tau = tau or max(0.05 * f0, 1e-6)

    def log_prob(x):
        x = np.atleast_2d(x)
        out = np.full(len(x), -np.inf)
        inside = np.all((x >= lo) & (x <= hi), axis=1)
        if inside.any():
            full = np.tile(p0, (int(inside.sum()), 1))
            full[:, free] = x[inside]
            out[inside] = -ev(full)["f_obj"] / tau
        return out

    out = Path(out_dir) if out_dir else None
    backend = None
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        backend = emcee.backends.HDFBackend(str(out / "chain.h5"))
        if not resume:
            backend.reset(walkers, ndim)
        else:
            chain_file = out / "chain.h5"
            try:
                shape = (backend.shape, backend.iteration)
            except Exception:  # h5py's OSError / KeyError for a missing, truncated or foreign file
                raise WarpquadError(f"{chain_file}: cannot resume: not a readable emcee chain") from None
            if shape[0] != (walkers, ndim):
                raise WarpquadError(
                    f"{chain_file}: made with {shape[0][0]} walkers x {shape[0][1]} parameters, not {walkers} x {ndim}"
                )
    elif resume:
        raise WarpquadError("sensitivity: --resume needs --out")
    sampler = emcee.EnsembleSampler(walkers, ndim, log_prob, vectorize=True, backend=backend)
    done = backend.iteration if (backend is not None and resume) else 0
    if done == 0:
        rng = np.random.default_rng(seed)
        start = np.clip(p0[free] + rng.normal(0.0, 0.01, (walkers, ndim)) * (hi - lo), lo, hi)
        sampler.random_state = np.random.RandomState(seed).get_state()  # emcee's proposal stream
        state = start
    else:
        state = backend.get_last_sample()  # positions, log p and emcee's random state
    try:
        remaining = max(0, steps - done)
        for k, _ in enumerate(sampler.sample(state, iterations=remaining, store=True), start=done + 1):
            if progress is not None:
                progress(k, steps, float(-sampler.get_log_prob()[-1].max() * tau))
    finally:
        ev.close()
    chain = sampler.get_chain()  # (steps, walkers, ndim)
    logp = sampler.get_log_prob()
    burn = chain.shape[0] // 2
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
    res = {
        "gait": gait.name,
        "walkers": walkers,
        "steps": int(chain.shape[0]),
        "seconds": seconds,
        "tau": tau,
        "f_obj_start": f0,
        "acceptance": float(np.mean(sampler.acceptance_fraction)),
        "parameters": [
            {
                "name": names[i],
                "value": float(p0[free[i]]),
                "mean": float(samples[:, i].mean()),
                "std": float(samples[:, i].std()),
                "spread": float(spread[i]),
            }
            for i in order
        ],
        "matters_most": [names[i] for i in order[:5]],
        "matters_least": [names[i] for i in order[::-1][:5]],
        "correlations": [{"a": a, "b": b, "r": r} for a, b, r in pairs[:10]],
    }
    if out is not None:
        atomic_write_text(out / "sensitivity.json", json.dumps(res, indent=1) + "\n")
        atomic_write_text(out / "sensitivity.md", format_report(res))
        corner_plot(samples, names, order[:6], out / "sensitivity.png")
    return res


def format_report(res: dict) -> str:
    """Markdown: the parameters from most to least sensitive, and the strongest correlations."""
    lines = [
        f"# Sensitivity of the {res['gait']} controller",
        "",
        f"emcee, {res['walkers']} walkers x {res['steps']} steps of {res['seconds']:g}-s rollouts, "
        f"log p = -f_obj / {res['tau']:.4g}; acceptance {res['acceptance']:.2f}; f_obj at the start "
        f"{res['f_obj_start']:.4f}. Spread = std of the second half of the chain / parameter range: small "
        "means f_obj holds the parameter tightly (it matters).",
        "",
        "| parameter | value | mean | std | spread |",
        "| --- | --- | --- | --- | --- |",
    ]
    for p in res["parameters"]:
        lines.append(f"| {p['name']} | {p['value']:.4g} | {p['mean']:.4g} | {p['std']:.3g} | {p['spread']:.3f} |")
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
    fig.suptitle("most sensitive parameters (second half of the chain)", fontsize=9)
    fig.tight_layout()
    tmp = Path(path).with_name(f".{Path(path).name}.tmp.png")
    fig.savefig(tmp, dpi=110)
    plt.close(fig)
    tmp.replace(path)
