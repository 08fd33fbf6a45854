"""Subcommands that simulate: demo, run, export-mjcf."""

from __future__ import annotations

import json
import sys

import numpy as np

from ..errors import WarpquadError
from .common import common, positive_float, positive_int, quiet_warp, seed_int


def cmd_demo(args) -> int:
    """Drop a batch of dogs and hold them standing under PD; report what happened."""
    quiet_warp()
    from ..demo import drop_test
    from ..morphology import load_dog

    dog = load_dog(args.dog)
    if not args.json:
        print(
            f"warpquad demo: {args.worlds} dogs ({dog.nlinks} links, {dog.nv} DOF, {dog.total_mass:.1f} kg) "
            f"dropped {args.drop * 100:.0f} cm, held standing by PD for {args.seconds:g} s at dt 1 ms"
        )

    def progress(t, height, diverged):
        if not args.json:
            print(f"  t = {t:5.2f} s   pelvis height {height:.3f} m (mean)   diverged {diverged}", flush=True)

    s = drop_test(
        dog,
        worlds=args.worlds,
        seconds=args.seconds,
        drop=args.drop,
        seed=args.seed,
        threads=args.threads,
        device=args.device,
        progress=progress,
    )
    if args.json:
        print(json.dumps(s, indent=2))
        return 0
    print(
        f"result: all {args.worlds} dogs standing: {s['standing']}; pelvis {s['pelvis_height_mean_m']:.3f} m "
        f"(standing pose {dog.stand_height:.3f} m); max penetration {s['max_penetration_m'] * 1e3:.2f} mm; "
        f"foot slip over the last second {s['foot_slip_last_second_m'] * 1e3:.3f} mm"
    )
    print(
        f"throughput: {s['env_steps_per_s']:,.0f} env-steps/s on {s['threads']} thread(s) "
        f"({s['realtime_factor']:.0f} simulated dog-seconds per wall second)"
    )
    return 0


def _usd_worlds(spec: str, n: int, labels):
    """(worlds, labels) to export for --usd / --usd-worlds, checked before the run."""
    if labels is not None:  # hand-set vs optimized: the first world of each half
        return [0, n // 2], list(labels)
    if spec == "all":
        return list(range(n)), None
    try:
        w = [int(x) for x in spec.split(",")]
    except ValueError:
        raise WarpquadError(f"--usd-worlds: expected 'all' or a list like 0,2, got {spec!r}") from None
    bad = [x for x in w if not 0 <= x < n]
    if bad:
        raise WarpquadError(f"--usd-worlds: world {bad[0]} not in 0..{n - 1}")
    return w, None


def cmd_run_course(args) -> int:
    """Run a course (segments of gaits, speeds, turns over a terrain) and report per segment."""
    from ..course import analyze, find_course, format_analysis, spread_delay
    from ..morphology import load_dog
    from ..rollout import rollout

    if args.params or args.compare_optimized:
        raise WarpquadError(
            "--course: its segments choose the parameters (--params and --compare-optimized are for --gait)"
        )
    course = find_course(args.course)
    dog = load_dog(args.dog)
    if args.usd:
        from ..usd import check_path

        check_path(args.usd)
    usd_worlds = _usd_worlds(args.usd_worlds, args.worlds, None)

    def progress(done, total, wall):
        if not args.json:
            print(f"\r  {done:6.1f} / {total:g} s simulated, {wall:6.1f} s wall", end="", file=sys.stderr, flush=True)

    delay = spread_delay(course, args.worlds) if args.spread else None
    late = 0.0 if delay is None else float(delay.max())  # the last world's switches come this much later [s]
    seconds = args.seconds  # None: the course's duration, its delayed worlds' too (rollout)
    if seconds is not None and seconds < course.duration + late and not args.json:
        # segment k > 0 of the last world starts `late` after the course's own start
        unreached = [k for k, t0 in enumerate(course.starts) if t0 + (late if k > 0 else 0.0) >= seconds]
        print(
            f"note: --seconds {seconds:g} stops before the course's end ({course.duration + late:g} s"
            + (", the last world's, its switches spread" if late else "")
            + f"); segment(s) {', '.join(map(str, unreached)) or '-'} are not reached (by every world) "
            "and report no speed",
            file=sys.stderr,
        )
    traj = rollout(
        dog,
        course,
        seconds,
        worlds=args.worlds,
        seed=args.seed,
        threads=args.threads,
        device=args.device,
        progress=progress,
        record_hz=args.record_hz,
        course_delay=delay,
    )
    if not args.json:
        print(file=sys.stderr)
    res = analyze(traj, course, delay=delay)
    if delay is not None:
        res["switch_delay_s"] = [float(x) for x in delay]
    if args.usd:
        from ..usd import export

        w, lab = usd_worlds
        path = export(
            traj,
            dog,
            args.usd,
            worlds=w,
            labels=lab,
            params_source=str(course.path),
            fps=args.usd_fps,
            terrain=course.terrain,
        )
        print(f"wrote {path}", file=sys.stderr)
    if args.json:
        print(json.dumps(res, indent=2))
    else:
        print(format_analysis(res))
        print(f"  wall {traj.wall_s:.2f} s")
    return 0


def cmd_run(args) -> int:
    """Run a gait for some seconds and summarise the motion."""
    quiet_warp()
    if args.course:
        if args.gait:
            raise WarpquadError("run: give --gait or --course, not both")
        return cmd_run_course(args)
    if args.spread:
        raise WarpquadError("run: --spread is for a --course (it spreads the course's switches)")
    if not args.gait:
        raise WarpquadError("run: --gait (or --course) is required")
    if args.seconds is None:
        args.seconds = 10.0
    from ..control.gait import load_gait, load_params_file, optimized_params_path
    from ..morphology import load_dog
    from ..rollout import rollout

    dog = load_dog(args.dog)
    gait = load_gait(args.gait)
    params = load_params_file(args.params, gait) if args.params else None

    def progress(done, total, wall):
        if not args.json:
            print(f"\r  {done:6.1f} / {total:g} s simulated, {wall:6.1f} s wall", end="", file=sys.stderr, flush=True)

    labels = None
    if args.compare_optimized:
        opt = optimized_params_path(gait)
        if opt is None:
            raise WarpquadError(
                f"--compare-optimized: no optimized parameters for {gait.name} "
                f"(scenes/gaits/optimized/{gait.name}.toml)"
            )
        a = gait.params.batch(params, 1)[0]
        params = np.vstack([np.tile(a, (args.worlds, 1)), np.tile(load_params_file(opt, gait), (args.worlds, 1))])
        labels = ("params" if args.params else "hand_set", "optimized")
    n = args.worlds * (2 if labels else 1)
    usd_worlds = _usd_worlds(args.usd_worlds, n, labels)
    if args.usd:
        from ..usd import check_path

        check_path(args.usd)
    traj = rollout(
        dog,
        gait,
        args.seconds,
        params=params,
        worlds=n,
        seed=args.seed,
        threads=args.threads,
        device=args.device,
        progress=progress,
        record_hz=args.record_hz,
    )
    if not args.json:
        print(file=sys.stderr)
    p0 = None if params is None else np.atleast_2d(params)[0]  # the gait graph of the first world
    if args.usd:
        from ..usd import export

        w, lab = usd_worlds
        path = export(
            traj, dog, args.usd, worlds=w, labels=lab, params_source=args.params or str(gait.path), fps=args.usd_fps
        )
        print(
            f"wrote {path} (worlds {', '.join(map(str, w))}; view it with: warpquad view {path} --out run.gif)",
            file=sys.stderr,
        )
    after = min(5.0, args.seconds / 2)
    rows = traj.summary(after=after)
    if args.json:
        print(
            json.dumps(
                {
                    "gait": gait.name,
                    "seconds": args.seconds,
                    "measured_after_s": after,
                    "expected_footfall_phase": gait.footfall_phase(p0).tolist(),
                    "expected_duty_factor": gait.duty_factor(p0).tolist(),
                    "worlds": rows,
                },
                indent=2,
            )
        )
        return 0
    print(
        f"{gait.name}: {n} world(s), {args.seconds:g} s, target {gait.target_speed:g} m/s (measured after {after:g} s)"
    )
    exp_ph = gait.footfall_phase(p0)
    exp_df = gait.duty_factor(p0)
    print(
        f"  gait graph:  footfall phase LF RF LH RH = {' '.join(f'{x:.2f}' for x in exp_ph)}; "
        f"duty = {' '.join(f'{x:.2f}' for x in exp_df)}"
    )

    def fmt(xs):
        return " ".join("  -  " if x is None else f"{x:.2f}" for x in xs)

    for r in rows:
        state = f"FELL at {r['fall_time']:.2f} s" if r["fallen"] else "on its feet"
        sp = "-" if r["mean_speed"] is None else f"{r['mean_speed']:.2f}"
        per = "-" if r["stride_period"] is None else f"{r['stride_period']:.3f}"
        print(f"  world {r['world']}: {state}; speed {sp} m/s; stride {per} s; drift {r['lateral_drift']:.2f} m")
        print(f"           footfall phase {fmt(r['footfall_phase'])}; duty {fmt(r['duty_factor'])}")
    print(
        f"  wall {traj.wall_s:.2f} s ({n * args.seconds / max(traj.wall_s, 1e-9):.0f} simulated "
        "dog-seconds per wall second)"
    )
    return 0


def cmd_export_mjcf(args) -> int:
    """Write the dog as MJCF (stdout or --out)."""
    from ..morphology import export_mjcf, load_dog

    text = export_mjcf(load_dog(args.dog), actuators=not args.no_actuators)
    if args.out:
        from ..io import atomic_write_text

        print(f"wrote {atomic_write_text(args.out, text)}")
    else:
        sys.stdout.write(text)
    return 0


def add_parsers(sub):
    """demo, run, export-mjcf."""
    d = sub.add_parser(
        "demo", parents=[common()], help="drop a batch of dogs and hold them standing; print what happened"
    )
    d.add_argument("--worlds", type=positive_int, default=64)
    d.add_argument("--seconds", type=positive_float, default=3.0)
    d.add_argument("--drop", type=float, default=0.10, help="drop height [m]")
    d.add_argument("--seed", type=seed_int, default=0)
    d.set_defaults(func=cmd_demo)

    r = sub.add_parser(
        "run", parents=[common()], help="run a gait (or a course) and summarise speed, footfalls, duty factors"
    )
    r.add_argument(
        "--gait", default=None, help="walk, trot, pace, canter, transverse_gallop, rotary_gallop, or a .toml"
    )
    r.add_argument(
        "--course",
        default=None,
        help="a course file (segments of gait, speed, turn rate; terrain), or a bundled course's name "
        "(tour, figure_eight, rough, slope): see scenes/courses",
    )
    r.add_argument("--seconds", type=positive_float, default=None, help="default 10 (a course: its duration)")
    r.add_argument("--worlds", type=positive_int, default=1)
    r.add_argument(
        "--spread",
        action="store_true",
        help="a course: world w switches w / worlds of the first gait's stride later (the transitions meet "
        "every phase of its cycle; the starts' perturbations alone die out), as the bench's course rows do",
    )
    r.add_argument("--params", default=None, help="parameter file (e.g. an optimizer's best.toml)")
    r.add_argument("--seed", type=seed_int, default=0)
    r.add_argument("--record-hz", type=positive_float, default=100.0, help="trajectory sample rate [Hz]")
    r.add_argument("--usd", default=None, help="write the run as a USD stage (.usda, .usdc or .usd)")
    r.add_argument("--usd-worlds", default="0", help="worlds to put in the stage side by side: 0,1,... or all")
    r.add_argument(
        "--usd-fps",
        type=positive_float,
        default=60.0,
        help="frame rate of the stage's time samples [Hz] (default 60, real speed in Blender and usdview)",
    )
    r.add_argument(
        "--compare-optimized",
        action="store_true",
        help="also run the optimized parameters (scenes/gaits/optimized), side by side in the stage",
    )
    r.set_defaults(func=cmd_run)

    e = sub.add_parser(
        "export-mjcf",
        parents=[common(threads=False, device=False, json=False)],
        help="write the dog as MJCF for MuJoCo",
    )
    e.add_argument("--out", default=None)
    e.add_argument("--no-actuators", action="store_true")
    e.set_defaults(func=cmd_export_mjcf)
