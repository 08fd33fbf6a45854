"""Subcommands that test robustness: push, steps."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from ..constants import STEP_HEIGHTS
from ..errors import WarpquadError
from .common import common, finite_float, positive_float, positive_int, quiet_warp, say, seed_int


def sweep_config(args):
    """The SweepConfig of the push options (checked)."""
    from ..robustness import SweepConfig

    cfg = SweepConfig(
        duration=args.duration,
        phases=args.phases,
        max_force=args.max_force,
        tol=args.tol,
        forces_per_round=args.forces_per_round,
    )
    cfg.check()
    return cfg


def push_options(p):
    """The options of a push sweep (push and bench push)."""
    p.add_argument("--duration", type=positive_float, default=0.2, help="how long the force is held [s]")
    p.add_argument("--phases", type=positive_int, default=4, help="push start phases over the gait cycle")
    p.add_argument("--max-force", type=positive_float, default=200.0, help="top of the force ladder [N]")
    p.add_argument("--tol", type=positive_float, default=5.0, help="the ladder's step [N]")
    p.add_argument(
        "--forces-per-round", type=positive_int, default=8, help="ladder rungs per case in each batched rollout"
    )


def cmd_push_random(args, dog, gait, cfg) -> int:
    """N random pushes (direction, trunk link, phase) of one force: the fraction survived."""
    from ..control.gait import controllers
    from ..robustness import plot_random, random_pushes
    from . import distributed_runner, report_distributed

    runner = distributed_runner(args, dog, gait)
    rows = []
    try:
        for label, source, params in controllers(gait, args.params, compare=not args.no_compare):
            r = random_pushes(
                dog,
                gait,
                args.random,
                args.force,
                params,
                seed=args.seed,
                config=cfg,
                threads=args.threads,
                device=args.device,
                runner=runner,
                links=args.link.split(",") if args.link else None,
                direction_deg=args.direction,
            )
            rows.append(dict(r, label=label, params=source))
    finally:
        if runner is not None:
            runner.close()
    report_distributed(runner)
    if args.out:
        from ..io import atomic_write_text

        out = Path(args.out)
        atomic_write_text(out / f"random_pushes_{gait.name}.json", json.dumps(rows, indent=2) + "\n")
        png = plot_random(rows, out / f"random_pushes_{gait.name}.png")
        if not args.json:
            print(f"wrote {out / f'random_pushes_{gait.name}.json'}, {png}", file=sys.stderr)
    if args.json:
        print(
            json.dumps([{k: v for k, v in r.items() if k != "cases"} | {"cases": r["cases"]} for r in rows], indent=2)
        )
        return 0
    for r in rows:
        sec = r["by_direction"]
        worst = min((k for k in range(16) if sec["n"][k]), key=lambda k: sec["survived"][k] / sec["n"][k])
        on = "" if args.link is None else f" on {', '.join(r['links'])}"
        if r["direction_deg"] is not None:
            where = f"all at {r['direction_deg']:g} deg"
        else:
            where = (
                f"weakest direction {sec['edges_deg'][worst]:.0f}-{sec['edges_deg'][worst + 1]:.0f} deg "
                f"({sec['survived'][worst]}/{sec['n'][worst]})"
            )
        print(
            f"{gait.name} ({r['label']}): {r['n']} random pushes of {r['force_n']:g} N for {cfg.duration:g} s{on} "
            f"(seed {r['seed']}): {100 * r['survived_fraction']:.1f}% survived; {where}"
        )
    return 0


def cmd_push(args) -> int:
    """Push sweep of one gait: the largest force survived from each of the 8 directions."""
    quiet_warp()
    from ..bench import robustness as R
    from ..control.gait import load_gait
    from ..morphology import load_dog
    from . import distributed_runner, report_distributed

    cfg = sweep_config(args)
    dog = load_dog(args.dog)
    gait = load_gait(args.gait)
    if args.random is not None:
        if args.random < 1:
            raise WarpquadError(f"--random: must be >= 1, got {args.random}")
        return cmd_push_random(args, dog, gait, cfg)
    if args.force is not None:
        raise WarpquadError("--force is for --random (the sweep searches the force)")
    if args.link is not None or args.direction is not None:
        raise WarpquadError("--link and --direction are for --random (the sweep pushes its own 8)")
    runner = distributed_runner(args, dog, gait)
    try:
        res = R.run_gait(
            dog,
            gait,
            cfg,
            params_file=args.params,
            compare=not args.no_compare,
            threads=args.threads,
            device=args.device,
            progress=say(args.json),
            runner=runner,
        )
    finally:
        if runner is not None:
            runner.close()
    report_distributed(runner)
    if args.out:
        from ..io import atomic_write_text

        path = Path(args.out) / f"robustness_{res['gait']}.json"
        atomic_write_text(path, json.dumps(res, indent=2) + "\n")
        if not args.json:
            print(f"wrote {path}", file=sys.stderr)
    if args.json:
        print(json.dumps(R.summary(res), indent=2))
        return 0
    main_ctl = res["controllers"][0]
    print(f"{res['gait']}: largest push survived (target {res['target_speed']:g} m/s)")
    print(R.describe(main_ctl["config"], res["target_speed"]))
    print()
    print(R.format_gait(res, main_ctl["config"]))
    print(
        f"\n{sum(c['rollouts'] for c in res['controllers'])} rollouts in "
        f"{sum(c['wall_s'] for c in res['controllers']):.0f} s wall"
    )
    return 0


def cmd_steps(args) -> int:
    """Step sweep of one gait: which steps up and down it runs over."""
    quiet_warp()
    from ..bench import robustness as R
    from ..control.gait import controllers, load_gait
    from ..morphology import load_dog
    from ..robustness import SweepConfig, step_sweep

    dog = load_dog(args.dog)
    gait = load_gait(args.gait)
    rows = []
    for label, source, params in controllers(gait, args.params, compare=not args.no_compare):
        r = step_sweep(
            dog,
            gait,
            params,
            heights=args.heights,
            offsets=args.offsets,
            config=SweepConfig(),
            threads=args.threads,
            device=args.device,
        )
        rows.append(dict(r, label=label, params=source))
    if args.json:
        print(json.dumps({"gait": gait.name, "controllers": rows}, indent=2))
        return 0
    print(
        f"{gait.name}: steps across the path, {args.offsets} edge positions over a stride; survived = no fall, "
        "speed within 20% over the last 2 s"
    )
    print(R.format_steps(rows))
    return 0


def add_parsers(sub):
    """push, steps."""
    from . import ray_options

    pu = sub.add_parser(
        "push", parents=[common()], help="push sweep: the largest force survived on each leg frame from 4 directions"
    )
    pu.add_argument("--gait", required=True)
    pu.add_argument("--params", default=None, help="parameter file (default: hand-set, and optimized where present)")
    pu.add_argument("--no-compare", action="store_true", help="hand-set only, even where optimized params exist")
    pu.add_argument("--out", default=None, help="folder for robustness_<gait>.json (random: random_pushes_<gait>.*)")
    pu.add_argument(
        "--random",
        type=int,
        default=None,
        metavar="N",
        help="instead of the sweep: N pushes of one force, each a random direction, trunk link and phase",
    )
    pu.add_argument(
        "--force",
        type=positive_float,
        default=None,
        help="--random: the force [N] (default the gait's push level: 150 walk/trot/pace, 100 others)",
    )
    pu.add_argument("--seed", type=seed_int, default=0, help="--random: seed of the draws")
    pu.add_argument(
        "--link",
        default=None,
        help="--random: the link(s) pushed, comma-separated (default: pelvis, spine1-4, chest, drawn at random)",
    )
    pu.add_argument(
        "--direction",
        type=finite_float,
        default=None,
        help="--random: one push direction [deg] for all (0 toward the front, 90 toward the left; default random)",
    )
    push_options(pu)
    ray_options(pu)
    pu.set_defaults(func=cmd_push)

    st = sub.add_parser(
        "steps", parents=[common()], help="step sweep: which steps up and down (2-10 cm) a gait runs over"
    )
    st.add_argument("--gait", required=True)
    st.add_argument("--params", default=None, help="parameter file (default: hand-set, and optimized where present)")
    st.add_argument("--no-compare", action="store_true")
    st.add_argument("--heights", type=positive_float, nargs="+", default=list(STEP_HEIGHTS), help="step heights [m]")
    st.add_argument("--offsets", type=positive_int, default=4, help="edge positions over a stride length")
    st.set_defaults(func=cmd_steps)
