"""Subcommands that search the controller's parameters: optimize, sensitivity."""

from __future__ import annotations

import sys
from pathlib import Path

from ..constants import (
    CMA_SIGMA0,
    EMCEE_DE_MIX,
    EMCEE_MOVES,
    GREEDY_P_PERTURB,
    GREEDY_STEP,
    PUSH_FORCE_LOW,
    SKILL_KINDS,
    SKILL_SLOPES,
    SKILL_TURNS,
    SWEEP_STARTS,
)
from .common import common, positive_float, positive_int, quiet_warp, seed_int


def trial_options(p, *, starts=4, pushes=4, seconds=12.0):
    """The robust evaluator's trial options (warpquad.evaluate.TrialConfig)."""
    g = p.add_argument_group("trials (every candidate runs all of them)")
    g.add_argument(
        "--starts", type=positive_int, default=starts, help=f"unpushed start perturbations (default {starts})"
    )
    g.add_argument("--pushes", type=int, default=pushes, help=f"pushed trials (default {pushes})")
    g.add_argument(
        "--sweep-phases",
        type=int,
        default=0,
        help="add the push sweep's 8 pushes at the full push level at this many phases (default 0)",
    )
    g.add_argument(
        "--sweep-force",
        type=float,
        default=None,
        help="force of the sweep trials [N] (default: the push level)",
    )
    g.add_argument(
        "--sweep-rungs",
        type=int,
        default=1,
        help="run the sweep trials also at the K - 1 forces below --sweep-force on the push sweep's ladder, "
        "which the sweep credits only when every force below holds too (default 1: that force alone)",
    )
    g.add_argument(
        "--skills",
        default="",
        help="add the gait's skill trials of these kinds or names, each passed or infeasible "
        f"(comma-separated: {', '.join(SKILL_KINDS + SKILL_TURNS + SKILL_SLOPES)}; each may end in :K, "
        "run from K starts, e.g. rough:4; default none)",
    )
    for way in ("up", "down"):
        g.add_argument(
            f"--step-{way}",
            type=float,
            default=0.0,
            help=f"add a step {way} of this height [m] at each of --step-offsets edge positions (default 0: none)",
        )
    g.add_argument(
        "--skill-seconds",
        type=positive_float,
        default=None,
        help="run the --skills trials this long [s], judged over the second half of the run or of the turn as "
        "`warpquad bench`'s skill trials (20 s) are (default: --seconds, judged over its last --speed-window)",
    )
    g.add_argument(
        "--step-offsets",
        type=positive_int,
        default=4,
        help="edge positions of each step, a stride / this apart, as the step sweep's (default 4)",
    )
    g.add_argument(
        "--sweep-start",
        choices=SWEEP_STARTS,
        default=SWEEP_STARTS[0],
        help="seeded: the sweep and step trials each start from a seeded perturbation (default); exact: as the "
        "bench's sweeps run them, from the unperturbed start, the steps at every rung of the step sweep up to "
        "--step-up / --step-down and at each candidate's own edge positions",
    )
    g.add_argument("--seconds", type=positive_float, default=seconds, help=f"horizon of each trial [s] ({seconds:g})")
    g.add_argument(
        "--push-force",
        type=float,
        default=None,
        help="push level [N] (default: the gait's: 150 walk/trot/pace, 100 canter/gallops)",
    )
    g.add_argument(
        "--push-floor",
        type=float,
        default=PUSH_FORCE_LOW,
        help=f"pushed trials draw their force from [this, 1] x the push level (default {PUSH_FORCE_LOW:g}; "
        "1: all at the level)",
    )
    g.add_argument(
        "--speed-window",
        type=positive_float,
        default=None,
        help="speed measured over the last this-many seconds (default min(4, seconds / 3))",
    )
    g.add_argument(
        "--settle",
        type=positive_float,
        default=None,
        help="pushes start in the first gait cycle after this [s] (default min(4, seconds / 3))",
    )
    g.add_argument(
        "--speed-tol",
        type=positive_float,
        default=0.05,
        help="a trial off its target speed by more than this fraction is infeasible (0.05)",
    )
    g.add_argument(
        "--statistic",
        choices=("mean", "median", "max"),
        default="mean",
        help="f_obj over the unpushed trials (default mean)",
    )
    g.add_argument("--trial-seed", type=seed_int, default=0, help="seed of the trial draws")


def trial_config(args):
    """The TrialConfig of the trial options."""
    from ..evaluate import TrialConfig

    third = min(4.0, args.seconds / 3.0)
    cfg = TrialConfig(
        starts=args.starts,
        pushes=args.pushes,
        seconds=args.seconds,
        push_force=args.push_force,
        push_floor=args.push_floor,
        speed_window=args.speed_window or third,
        settle=args.settle or third,
        speed_tol=args.speed_tol,
        statistic=args.statistic,
        seed=args.trial_seed,
        sweep_phases=args.sweep_phases,
        sweep_force=args.sweep_force,
        sweep_rungs=args.sweep_rungs,
        skills=args.skills,
        step_up=args.step_up,
        step_down=args.step_down,
        step_offsets=args.step_offsets,
        sweep_start=args.sweep_start,
        skill_seconds=args.skill_seconds,
    )
    cfg.check()
    return cfg


def cmd_optimize(args) -> int:
    """Robust search of a gait's controller parameters: greedy (the paper's) or CMA-ES."""
    quiet_warp()
    from ..control.gait import load_gait, load_params_file
    from ..morphology import load_dog
    from ..search import SearchConfig, optimize, row_text

    dog = load_dog(args.dog)
    gait = load_gait(args.gait)
    start = load_params_file(args.params, gait) if args.params else None
    cfg = SearchConfig(
        gait=gait.name,
        method=args.method,
        iterations=args.iterations,
        population=args.population,
        seed=args.seed,
        p_perturb=args.p_perturb,
        step=args.step,
        sigma0=args.sigma0,
        trials=trial_config(args),
    )
    cfg.check()
    out = Path(args.out or f"out/optimize-{gait.name}")
    if args.usd:
        from ..usd import check_path

        check_path(args.usd)
    from . import distributed_runner, report_distributed

    runner = distributed_runner(args, dog, gait)

    def progress(it, config, row, rate, improved, eta):
        mark = "*" if improved else " "
        print(
            f"[{it + 1:4d}/{config.iterations}]{mark} best {row_text(row)}  {rate:6.1f} cases/s  "
            f"eta {eta / 60:5.1f} min",
            flush=True,
        )

    def say(s):
        print(s, flush=True)

    print(
        f"optimize {gait.name} ({cfg.method}): writing {out}/ (checkpoint.json, best.toml, history.json, trials.json)",
        flush=True,
    )
    res = optimize(
        dog,
        cfg,
        out_dir=out,
        resume=args.resume,
        threads=args.threads,
        device=args.device,
        start=start,
        progress=progress,
        say=say,
        runner=runner,
    )
    probes = f" + {res['probes']} edge probes" if res["probes"] else ""
    print(
        f"best {row_text(res['best_row'])} -> {out / 'best.toml'} "
        f"({res['wall_s'] / 60:.1f} min, {res['cases']} cases{probes})"
    )
    report_distributed(runner)
    if args.usd:
        from ..rollout import rollout
        from ..usd import export

        traj = rollout(
            dog,
            gait,
            cfg.trials.seconds,
            params=res["best"],
            worlds=1,
            seed=cfg.seed,
            threads=args.threads,
            device=args.device,
        )
        path = export(traj, dog, args.usd, params_source=str(out / "best.toml"), fps=args.usd_fps)
        print(f"wrote {path} (the best candidate, {cfg.trials.seconds:g} s)")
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
    from . import distributed_runner, report_distributed

    runner = distributed_runner(args, dog, gait)

    def progress(k, steps, best, tau_est):
        t = "-" if tau_est is None else f"{tau_est:.1f}"
        print(f"[{k:5d}/{steps}] best f_obj in the ensemble {best:.4f}; autocorrelation time {t} steps", flush=True)

    res = run_sensitivity(
        dog,
        gait,
        params,
        walkers=args.walkers,
        steps=args.steps,
        trials=trial_config(args),
        seed=args.seed,
        free=None if args.free is None else [n.strip() for n in args.free.split(",") if n.strip()],
        tau=args.temperature,
        out_dir=out,
        resume=args.resume,
        threads=args.threads,
        device=args.device,
        progress=progress,
        runner=runner,
        moves=args.moves,
    )
    print(res["mixing"]["verdict"])
    print(f"matters most: {', '.join(res['matters_most'])}")
    print(f"matters least: {', '.join(res['matters_least'])}")
    for c in res["correlations"][:3]:
        print(f"correlated: {c['a']} ~ {c['b']} (r = {c['r']:+.2f})")
    print(f"wrote {out}/sensitivity.md, sensitivity.json, sensitivity.png, chain.h5", file=sys.stderr)
    report_distributed(runner)
    return 0


def add_parsers(sub):
    """optimize, sensitivity."""
    from . import ray_options

    o = sub.add_parser(
        "optimize",
        parents=[common(json=False)],
        help="robust search of a gait's controller parameters (greedy or CMA-ES)",
    )
    o.add_argument("--gait", required=True)
    o.add_argument(
        "--method",
        choices=("greedy", "cma"),
        default="greedy",
        help="greedy: the paper's stochastic local search (default); cma: CMA-ES",
    )
    o.add_argument("--iterations", type=positive_int, default=40)
    o.add_argument("--population", type=positive_int, default=32)
    o.add_argument("--seed", type=seed_int, default=0)
    o.add_argument(
        "--step",
        type=float,
        default=GREEDY_STEP,
        help="greedy: a moved parameter's largest move, as a fraction of its range "
        f"(default {GREEDY_STEP:g}); a gait whose hand-set sits at the edge of what it holds "
        "needs a smaller one",
    )
    o.add_argument(
        "--p-perturb",
        type=float,
        default=GREEDY_P_PERTURB,
        help=f"greedy: probability that a free parameter moves (default {GREEDY_P_PERTURB:g})",
    )
    o.add_argument(
        "--sigma0",
        type=float,
        default=CMA_SIGMA0,
        help=f"cma: initial step, as a fraction of each parameter's range (default {CMA_SIGMA0:g})",
    )
    o.add_argument("--params", default=None, help="start from this parameter file (default: the gait's)")
    o.add_argument("--out", default=None, help="output folder (default out/optimize-<gait>)")
    o.add_argument(
        "--resume",
        action="store_true",
        help="continue from OUT/checkpoint.json (a larger --iterations extends the search)",
    )
    o.add_argument("--usd", default=None, help="write the best candidate's rollout as a USD stage")
    o.add_argument("--usd-fps", type=positive_float, default=60.0, help="frame rate of the stage [Hz]")
    trial_options(o)
    ray_options(o)
    o.set_defaults(func=cmd_optimize)

    se = sub.add_parser(
        "sensitivity", parents=[common(json=False)], help="emcee probe of which controller parameters matter"
    )
    se.add_argument("--gait", required=True)
    se.add_argument("--params", default=None, help="parameter file (e.g. best.toml); default the gait's")
    se.add_argument("--walkers", type=positive_int, default=None, help="default 2 x free parameters + 2")
    se.add_argument("--steps", type=positive_int, default=400)
    se.add_argument("--seed", type=seed_int, default=0)
    se.add_argument("--out", default=None, help="default out/sensitivity-<gait>")
    se.add_argument("--resume", action="store_true", help="continue the chain (a larger --steps extends it)")
    se.add_argument(
        "--free",
        default=None,
        help="comma-separated parameters to sample, the others held at --params' values (default: every free one)",
    )
    se.add_argument(
        "--temperature",
        type=positive_float,
        default=None,
        help="log p = -score / this (default 5%% of f_obj at the start)",
    )
    se.add_argument(
        "--moves",
        choices=EMCEE_MOVES,
        default=EMCEE_MOVES[0],
        help="emcee's proposal: its stretch move (default) or differential evolution ("
        + ", ".join(f"{name} {w:g}" for _, name, w in EMCEE_DE_MIX)
        + ")",
    )
    trial_options(se, starts=1, pushes=0, seconds=6.0)
    ray_options(se)
    se.set_defaults(func=cmd_sensitivity)
