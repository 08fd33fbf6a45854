"""Subcommand bench: the six-gait benchmark, and its parts (throughput, gaits, search, push)."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from .common import common, positive_float, positive_int, quiet_warp, say, seed_int
from .robustness import push_options, sweep_config


def emit(part, res: dict, out, as_json: bool) -> None:
    """Write a bench part's results to the folder `out` (if given; the files' names on
    stderr) and print its report, or the JSON."""
    if out:
        paths = part.write_results(res, Path(out))
        if paths and not as_json:
            print("wrote " + ", ".join(str(p) for p in paths), file=sys.stderr)
    print(json.dumps(res, indent=2) if as_json else part.format_report(res))


def cmd_bench(args) -> int:
    """The six-gait benchmark with the MuJoCo baseline (results/BENCH.md)."""
    quiet_warp()
    from ..bench import suite

    res = suite.run(
        quick=args.quick,
        gaits=args.bench_gaits,
        threads=args.bench_threads,
        device=args.bench_device,
        progress=say(args.bench_json),
    )
    bad = suite.finite_figures(res)
    emit(suite, res, args.bench_out, args.bench_json)
    if bad:
        print(f"warpquad: bench: figures not finite: {', '.join(bad[:5])}", file=sys.stderr)
        return 1
    return 0


def cmd_bench_throughput(args) -> int:
    """Throughput of the standing dog, warpquad vs MuJoCo."""
    quiet_warp()
    from ..bench import throughput

    res = throughput.run(
        worlds=args.worlds,
        seconds=args.seconds,
        device=args.device,
        with_mujoco=not args.no_mujoco,
        cold=not args.no_cold,
        progress=say(args.json),
    )
    out = args.out and (Path(args.out) if args.device.startswith("cpu") else Path(args.out) / "cuda")
    emit(throughput, res, out, args.json)
    return 0


def cmd_bench_search(args) -> int:
    """Rollouts/s of the search's batched evaluations."""
    quiet_warp()
    from ..bench import search_speed as S

    trials = None
    if args.seconds is not None:
        from ..evaluate import TrialConfig

        d = TrialConfig()
        trials = TrialConfig(
            seconds=args.seconds,
            settle=min(d.settle, args.seconds / 2),
            speed_window=min(d.speed_window, args.seconds / 2),
        )
    r = S.run(gait=args.gait, population=args.population, trials=trials, threads=args.threads, device=args.device)
    emit(S, r, args.out, args.json)
    return 0


def cmd_bench_gaits(args) -> int:
    """The six gaits on their own: fall, speed, drift, footfalls, duty factors."""
    quiet_warp()
    from ..bench import gaits as G

    res = G.run(
        gaits=args.gaits,
        seconds=args.seconds,
        worlds=args.worlds,
        seed=args.seed,
        threads=args.threads,
        device=args.device,
        progress=say(args.json),
    )
    emit(G, res, args.out, args.json)
    return 0


def cmd_bench_footing(args) -> int:
    """Footing of the six gaits: penetration and slip, results/footing.*"""
    quiet_warp()
    from ..bench import footing as F

    res = F.run(
        gaits=args.gaits,
        seconds=args.seconds,
        worlds=args.worlds,
        threads=args.threads,
        device=args.device,
        progress=say(args.json),
    )
    emit(F, res, args.out, args.json)
    return 0


def cmd_bench_push(args) -> int:
    """Push sweeps of several gaits, hand-set vs optimized: results/robustness.*"""
    quiet_warp()
    from ..bench import robustness as R
    from ..morphology import load_dog
    from . import distributed_runner, report_distributed

    cfg = sweep_config(args)
    dog = load_dog()
    runner = distributed_runner(args, dog, args.gaits[0])  # run_gait moves it to each gait (for_gait)
    try:
        res = R.run(
            gaits=args.gaits,
            cfg=cfg,
            threads=args.threads,
            device=args.device,
            progress=say(args.json),
            dog=dog,
            runner=runner,
        )
    finally:
        if runner is not None:
            runner.close()
    report_distributed(runner)
    emit(R, res, args.out, args.json)
    return 0


def cmd_bench_distributed(args) -> int:
    """In-process vs Ray actors on one search batch: throughput and overhead per batch."""
    quiet_warp()
    from ..bench import distributed as D

    res = D.run(
        gait=args.gait,
        population=args.population,
        starts=args.starts,
        pushes=args.pushes,
        seconds=args.seconds,
        repeats=args.repeats,
        actors=args.actors,
        scan=args.scan,
        address=args.ray,
        progress=say(args.json),
    )
    emit(D, res, args.out, args.json)
    return 0 if res["identical"] else 1


def add_parsers(sub):
    """bench and its subcommands."""
    from ..control.gait import GAITS
    from . import ray_options

    # The suite's own options keep dest names of their own (bench_*): argparse lets a
    # subcommand's defaults overwrite its parent's parsed values of the same name.
    b = sub.add_parser(
        "bench",
        help="the six-gait benchmark (or one part: throughput, gaits, search, push, distributed)",
        description="Without a subcommand: each gait, hand-set and optimized (fell, speed, footfalls, "
        "f_obj and its terms, max push, throughput) and the throughput against MuJoCo.",
    )
    b.add_argument("--quick", action="store_true", help="the smoke-test size (under 3 minutes on 2 cores)")
    b.add_argument("--gaits", nargs="+", choices=GAITS, default=list(GAITS), dest="bench_gaits")
    b.add_argument("--threads", type=positive_int, default=None, dest="bench_threads")
    b.add_argument("--device", default="cpu", dest="bench_device")
    b.add_argument("--out", default=None, dest="bench_out", help="folder for BENCH.md and bench.json")
    b.add_argument("--json", action="store_true", dest="bench_json")
    b.set_defaults(func=cmd_bench)
    bsub = b.add_subparsers(dest="bench", required=False)

    t = bsub.add_parser(
        "throughput",
        parents=[common(threads=False, dog=False)],
        help="standing dog under PD: warpquad vs MuJoCo env-steps/s",
    )
    t.add_argument("--worlds", type=positive_int, default=256)
    t.add_argument("--seconds", type=positive_float, default=2.0)
    t.add_argument("--no-mujoco", action="store_true")
    t.add_argument("--no-cold", action="store_true", help="skip the cold-start compile timing")
    t.add_argument("--out", default=None, help="folder for throughput.json and throughput.md")
    t.set_defaults(func=cmd_bench_throughput)

    gt = bsub.add_parser(
        "gaits", parents=[common(dog=False)], help="the six gaits on their own: falls, speed, footfalls, duty factors"
    )
    gt.add_argument("--gaits", nargs="+", choices=GAITS, default=list(GAITS))
    gt.add_argument("--seconds", type=positive_float, default=20.0)
    gt.add_argument("--worlds", type=positive_int, default=4)
    gt.add_argument("--seed", type=seed_int, default=0)
    gt.add_argument("--out", default=None, help="folder for gaits.json and gaits.md")
    gt.set_defaults(func=cmd_bench_gaits)

    ft = bsub.add_parser(
        "footing", parents=[common(dog=False)], help="footing of the gaits: penetration and stance slip at 1 kHz"
    )
    ft.add_argument("--gaits", nargs="+", choices=GAITS, default=list(GAITS))
    ft.add_argument("--seconds", type=positive_float, default=20.0)
    ft.add_argument("--worlds", type=positive_int, default=4)
    ft.add_argument("--out", default=None, help="folder for footing.json and footing.md")
    ft.set_defaults(func=cmd_bench_footing)

    bp = bsub.add_parser(
        "push", parents=[common(dog=False)], help="push sweeps of several gaits, hand-set vs optimized"
    )
    bp.add_argument("--gaits", nargs="+", choices=GAITS, default=list(GAITS))
    bp.add_argument("--out", default=None, help="folder for robustness.json, .md and .png")
    push_options(bp)
    ray_options(bp)
    bp.set_defaults(func=cmd_bench_push)

    sb = bsub.add_parser(
        "search", parents=[common(dog=False)], help="rollouts/s of the optimizer's batched evaluations"
    )
    sb.add_argument("--gait", default="trot", choices=GAITS)
    sb.add_argument("--population", type=positive_int, default=None, help="default: the default search's")
    sb.add_argument(
        "--seconds",
        type=positive_float,
        default=None,
        help="trial horizon [s] (default the search's 12; shorter: the settle and speed window shrink to half)",
    )
    sb.add_argument("--out", default=None)
    sb.set_defaults(func=cmd_bench_search)

    bd = bsub.add_parser(
        "distributed",
        parents=[common(threads=False, device=False, dog=False)],
        help="one search batch in-process vs on Ray actors: throughput, overhead per batch (needs the ray extra)",
    )
    bd.add_argument("--gait", default="trot", choices=GAITS)
    bd.add_argument("--population", type=positive_int, default=16)
    bd.add_argument("--starts", type=positive_int, default=2)
    bd.add_argument("--pushes", type=int, default=2)
    bd.add_argument("--seconds", type=positive_float, default=4.0, help="horizon of each case [s]")
    bd.add_argument("--repeats", type=positive_int, default=5, help="timed batches per runner (after a warm-up)")
    bd.add_argument("--actors", type=positive_int, nargs="+", default=[1, 2], help="actor counts to time")
    bd.add_argument(
        "--scan", type=positive_int, nargs="*", default=[1, 2, 4, 8], help="actor counts of the tiny-batch scan"
    )
    bd.add_argument("--ray", default="local", metavar="ADDRESS", help='"local" (default) or a running cluster')
    bd.add_argument("--out", default=None, help="folder for distributed.json and distributed.md")
    bd.set_defaults(func=cmd_bench_distributed)
