"""Subcommands that search the controller's parameters: optimize, sensitivity."""

from __future__ import annotations

from pathlib import Path

from .common import common, positive_float, positive_int, quiet_warp


def cmd_optimize(args) -> int:
    """Greedy stochastic search of a gait's controller parameters."""
    quiet_warp()
    from ..control.gait import load_gait, load_params_file
    from ..morphology import load_dog
    from ..search import SearchConfig, greedy_search

    dog = load_dog(args.dog)
    gait = load_gait(args.gait)
    start = load_params_file(args.params, gait) if args.params else None
    cfg = SearchConfig(
        gait=gait.name,
        iterations=args.iterations,
        population=args.population,
        seconds=args.seconds,
        seed=args.seed,
        seeds=args.seeds,
    )
    out = Path(args.out or f"out/optimize-{gait.name}")
    if args.usd:
        from ..usd import check_path

        check_path(args.usd)

    def progress(it, config, t, rate, improved):
        mark = "*" if improved else " "
        print(
            f"[{it + 1:4d}/{config.iterations}]{mark} best f_obj {t['f_obj']:10.4f}  (f_d {t['f_d']:.4f} "
            f"f_v {t['f_v']:.4f} f_h {t['f_h']:.3f} f_r {t['f_r']:.3f})  {rate:7.1f} rollouts/s",
            flush=True,
        )

    print(
        f"optimize {gait.name}: {cfg.iterations} iterations x {cfg.population} candidates x {cfg.seeds} seed(s), "
        f"{cfg.seconds:g}-s rollouts; writing {out}/ (checkpoint.json, best.toml, history.json)",
        flush=True,
    )
    res = greedy_search(
        dog,
        cfg,
        out_dir=out,
        resume=args.resume,
        threads=args.threads,
        device=args.device,
        start=start,
        progress=progress,
    )
    t = res["best_terms"]
    print(
        f"best f_obj {t['f_obj']:.4f} (f_d {t['f_d']:.4f}, f_v {t['f_v']:.4f}, f_h {t['f_h']:.3f}, "
        f"f_r {t['f_r']:.3f}) -> {out / 'best.toml'}"
    )
    if args.usd:
        from ..rollout import rollout
        from ..usd import export

        traj = rollout(
            dog,
            gait,
            cfg.seconds,
            params=res["best"],
            worlds=1,
            seed=cfg.seed,
            threads=args.threads,
            device=args.device,
        )
        path = export(traj, dog, args.usd, params_source=str(out / "best.toml"), fps=args.usd_fps)
        print(f"wrote {path} (the best candidate, {cfg.seconds:g} s)")
    return 0


def cmd_sensitivity(args) -> int:
    """emcee probe of which parameters matter, around a parameter file."""
    quiet_warp()
    from ..control.gait import load_gait, load_params_file
    from ..morphology import load_dog
    from ..sensitivity import run_sensitivity

    dog = load_dog(args.dog)
    gait = load_gait(args.gait)
    params = load_params_file(args.params, gait) if args.params else gait.params.default
    out = Path(args.out or f"out/sensitivity-{gait.name}")

    def progress(k, steps, best):
        print(f"[{k:4d}/{steps}] best f_obj in the ensemble {best:.4f}", flush=True)

    res = run_sensitivity(
        dog,
        gait,
        params,
        walkers=args.walkers,
        steps=args.steps,
        seconds=args.seconds,
        seed=args.seed,
        out_dir=out,
        resume=args.resume,
        threads=args.threads,
        device=args.device,
        progress=progress,
    )
    print(f"matters most: {', '.join(res['matters_most'])}")
    print(f"matters least: {', '.join(res['matters_least'])}")
    for c in res["correlations"][:3]:
        print(f"correlated: {c['a']} ~ {c['b']} (r = {c['r']:+.2f})")
    print(f"wrote {out}/sensitivity.md, sensitivity.json, sensitivity.png, chain.h5")
    return 0


def add_parsers(sub):
    """optimize, sensitivity."""
    o = sub.add_parser(
        "optimize", parents=[common(json=False)], help="greedy stochastic search of a gait's controller parameters"
    )
    o.add_argument("--gait", required=True)
    o.add_argument("--iterations", type=positive_int, default=100)
    o.add_argument("--population", type=positive_int, default=128)
    o.add_argument("--seconds", type=positive_float, default=5.0)
    o.add_argument("--seeds", type=positive_int, default=1, help="start perturbations per candidate")
    o.add_argument("--seed", type=int, default=0)
    o.add_argument("--params", default=None, help="start from this parameter file (default: the gait's)")
    o.add_argument("--out", default=None, help="output folder (default out/optimize-<gait>)")
    o.add_argument("--resume", action="store_true", help="continue from OUT/checkpoint.json")
    o.add_argument("--usd", default=None, help="write the best candidate's rollout as a USD stage")
    o.add_argument("--usd-fps", type=positive_float, default=60.0, help="frame rate of the stage [Hz]")
    o.set_defaults(func=cmd_optimize)

    se = sub.add_parser(
        "sensitivity", parents=[common(json=False)], help="emcee probe of which controller parameters matter"
    )
    se.add_argument("--gait", required=True)
    se.add_argument("--params", default=None, help="parameter file (e.g. best.toml); default the gait's")
    se.add_argument("--walkers", type=positive_int, default=None, help="default 2 x free parameters + 2")
    se.add_argument("--steps", type=positive_int, default=40)
    se.add_argument("--seconds", type=positive_float, default=4.0)
    se.add_argument("--seed", type=int, default=0)
    se.add_argument("--out", default=None, help="default out/sensitivity-<gait>")
    se.add_argument("--resume", action="store_true")
    se.set_defaults(func=cmd_sensitivity)
