"""The `warpquad` command line: one subcommand per job.

Errors the user can fix (a bad scene file, a bad flag value) print one line and exit 2.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from .control.gait import load_params_file  # noqa: F401  (re-exported: benchmarks use it)
from .errors import WarpquadError


def _positive_int(s):
    v = int(s)
    if v < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {s}")
    return v


def _positive_float(s):
    v = float(s)
    if not v > 0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {s}")
    return v


def _quiet_warp():
    import warp as wp

    wp.config.log_level = 30  # logging.WARNING: no init banner


# ---------------------------------------------------------------------------------------
# demo


def cmd_demo(args) -> int:
    """Drop a batch of dogs and hold them standing under PD; report what happened."""
    _quiet_warp()
    from .morphology import load_dog
    from .sim.simulator import Simulator

    dog = load_dog(args.dog)
    sim = Simulator(dog, worlds=args.worlds, threads=args.threads, device=args.device)
    q, qd = sim.get_state()
    rng = np.random.default_rng(args.seed)
    q[:, 2] += args.drop
    q[:, 0] = np.arange(args.worlds) * 1.0  # side by side, 1 m apart
    # a small random tilt of each dog so the batch is not 1 copy N times
    tilt = rng.uniform(-0.05, 0.05, (args.worlds, 2))
    q[:, 3:7] = np.column_stack([np.ones(args.worlds), tilt[:, 0] / 2, tilt[:, 1] / 2, np.zeros(args.worlds)])
    sim.set_state(q, qd)
    sim.set_pd()
    steps = int(round(args.seconds / sim.dt))
    chunk = max(1, steps // 10)
    feet = [dog.link_index(f"{leg}_toe") for leg in ("lf", "rf", "lh", "rh")]
    if not args.json:
        print(f"warpquad demo: {args.worlds} dogs ({dog.nlinks} links, {dog.nv} DOF, {dog.total_mass:.1f} kg) "
              f"dropped {args.drop * 100:.0f} cm, held standing by PD for {args.seconds:g} s at dt {sim.dt * 1e3:g} ms")
    t0 = time.perf_counter()
    done = 0
    last_feet = None
    while done < steps:
        n = min(chunk, steps - done)
        if steps - done - n < int(round(1.0 / sim.dt)) <= steps - done:
            last_feet = sim.link_states()["pos"][:, feet]
        sim.step(n)
        done += n
        if not args.json:
            q, _ = sim.get_state()
            print(f"  t = {done * sim.dt:5.2f} s   pelvis height {q[:, 2].mean():.3f} m (mean)   "
                  f"diverged {int(sim.diverged.sum())}", flush=True)
    wall = time.perf_counter() - t0
    q, qd = sim.get_state()
    c = sim.contact_state()
    pos = sim.link_states()["pos"][:, feet]
    slip = float(np.linalg.norm((pos - last_feet)[..., :2], axis=-1).max()) if last_feet is not None else float("nan")
    touching = c["depth"] > 0
    body_contacts = int(np.delete(touching, c["feet"], axis=1).any(axis=1).sum())
    summary = {
        "worlds": args.worlds,
        "seconds": args.seconds,
        "pelvis_height_mean_m": float(q[:, 2].mean()),
        "stand_height_m": dog.stand_height,
        "max_penetration_m": float(c["depth"].max()),
        "foot_slip_last_second_m": slip,
        "max_speed_end": float(np.abs(qd).max()),
        "worlds_with_body_contact": body_contacts,
        "diverged": int(sim.diverged.sum()),
        "wall_s": wall,
        "env_steps_per_s": args.worlds * steps / wall,
        "realtime_factor": args.worlds * args.seconds / wall,
        "threads": sim.threads,
        "device": str(sim.device),
    }
    sim.close()
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print(f"result: all {args.worlds} dogs standing: {summary['diverged'] == 0 and body_contacts == 0}; "
              f"pelvis {summary['pelvis_height_mean_m']:.3f} m (standing pose {dog.stand_height:.3f} m); "
              f"max penetration {summary['max_penetration_m'] * 1e3:.2f} mm; "
              f"foot slip over the last second {slip * 1e3:.3f} mm")
        print(f"throughput: {summary['env_steps_per_s']:,.0f} env-steps/s on {sim.threads} thread(s) "
              f"({summary['realtime_factor']:.0f} simulated dog-seconds per wall second)")
    return 0


# ---------------------------------------------------------------------------------------
# run


def _usd_worlds(args, n, labels):
    """(worlds, labels) to export for --usd / --usd-worlds, checked before the run."""
    if labels is not None:  # hand-set vs optimized: the first world of each half
        return [0, n // 2], list(labels)
    spec = args.usd_worlds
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


def cmd_run(args) -> int:
    """Run a gait for some seconds and summarise the motion."""
    _quiet_warp()
    from .control.gait import load_gait
    from .morphology import load_dog
    from .rollout import rollout

    dog = load_dog(args.dog)
    gait = load_gait(args.gait)
    params = load_params_file(args.params, gait) if args.params else None

    def progress(done, total, wall):
        if not args.json:
            print(f"\r  {done:6.1f} / {total:g} s simulated, {wall:6.1f} s wall", end="", file=sys.stderr, flush=True)

    labels = None
    if args.compare_optimized:
        from .control.gait import optimized_params_path

        opt = optimized_params_path(gait)
        if opt is None:
            raise WarpquadError(f"--compare-optimized: no optimized parameters for {gait.name} "
                                f"(scenes/gaits/optimized/{gait.name}.toml)")
        a = gait.params.batch(params, 1)[0]
        params = np.vstack([np.tile(a, (args.worlds, 1)), np.tile(load_params_file(opt, gait), (args.worlds, 1))])
        labels = ("params" if args.params else "hand_set", "optimized")
    n = args.worlds * (2 if labels else 1)
    usd_worlds = _usd_worlds(args, n, labels)
    traj = rollout(dog, gait, args.seconds, params=params, worlds=n, seed=args.seed,
                   threads=args.threads, device=args.device, progress=progress, record_hz=args.record_hz)
    if not args.json:
        print(file=sys.stderr)
    p0 = None if params is None else np.atleast_2d(params)[0]  # the gait graph of the first world
    if args.usd:
        from .usd import export

        w, lab = usd_worlds
        path = export(traj, dog, args.usd, worlds=w, labels=lab, params_source=args.params or str(gait.path))
        print(f"wrote {path} (worlds {', '.join(map(str, w))}; view it with: warpquad view {path} --out run.gif)",
              file=sys.stderr)
    after = min(5.0, args.seconds / 2)
    rows = traj.summary(after=after)
    if args.json:
        print(json.dumps({"gait": gait.name, "seconds": args.seconds, "measured_after_s": after,
                          "expected_footfall_phase": gait.footfall_phase(p0).tolist(),
                          "expected_duty_factor": gait.duty_factor(p0).tolist(),
                          "worlds": rows}, indent=2))
        return 0
    print(f"{gait.name}: {n} world(s), {args.seconds:g} s, target {gait.target_speed:g} m/s "
          f"(measured after {after:g} s)")
    exp_ph = gait.footfall_phase(p0)
    exp_df = gait.duty_factor(p0)
    print(f"  gait graph:  footfall phase LF RF LH RH = {' '.join(f'{x:.2f}' for x in exp_ph)}; "
          f"duty = {' '.join(f'{x:.2f}' for x in exp_df)}")

    def fmt(xs):
        return " ".join("  -  " if x is None else f"{x:.2f}" for x in xs)

    for r in rows:
        state = f"FELL at {r['fall_time']:.2f} s" if r["fallen"] else "on its feet"
        sp = "-" if r["mean_speed"] is None else f"{r['mean_speed']:.2f}"
        per = "-" if r["stride_period"] is None else f"{r['stride_period']:.3f}"
        print(f"  world {r['world']}: {state}; speed {sp} m/s; stride {per} s; "
              f"drift {r['lateral_drift']:.2f} m")
        print(f"           footfall phase {fmt(r['footfall_phase'])}; duty {fmt(r['duty_factor'])}")
    print(f"  wall {traj.wall_s:.2f} s ({n * args.seconds / max(traj.wall_s, 1e-9):.0f} simulated "
          "dog-seconds per wall second)")
    return 0


# ---------------------------------------------------------------------------------------
# optimize


def cmd_optimize(args) -> int:
    """Greedy stochastic search of a gait's controller parameters."""
    _quiet_warp()
    from .control.gait import load_gait
    from .morphology import load_dog
    from .search import SearchConfig, greedy_search

    dog = load_dog(args.dog)
    gait = load_gait(args.gait)
    start = load_params_file(args.params, gait) if args.params else None
    cfg = SearchConfig(gait=gait.name, iterations=args.iterations, population=args.population, seconds=args.seconds,
                       seed=args.seed, seeds=args.seeds)
    out = Path(args.out or f"out/optimize-{gait.name}")

    def progress(it, config, t, rate, improved):
        mark = "*" if improved else " "
        print(f"[{it + 1:4d}/{config.iterations}]{mark} best f_obj {t['f_obj']:10.4f}  (f_d {t['f_d']:.4f} "
              f"f_v {t['f_v']:.4f} f_h {t['f_h']:.3f} f_r {t['f_r']:.3f})  {rate:7.1f} rollouts/s", flush=True)

    print(f"optimize {gait.name}: {cfg.iterations} iterations x {cfg.population} candidates x {cfg.seeds} seed(s), "
          f"{cfg.seconds:g}-s rollouts; writing {out}/ (checkpoint.json, best.toml, history.json)", flush=True)
    res = greedy_search(dog, cfg, out_dir=out, resume=args.resume, threads=args.threads, device=args.device,
                        start=start, progress=progress)
    t = res["best_terms"]
    print(f"best f_obj {t['f_obj']:.4f} (f_d {t['f_d']:.4f}, f_v {t['f_v']:.4f}, f_h {t['f_h']:.3f}, "
          f"f_r {t['f_r']:.3f}) -> {out / 'best.toml'}")
    if args.usd:
        from .rollout import rollout
        from .usd import export

        traj = rollout(dog, gait, cfg.seconds, params=res["best"], worlds=1, seed=cfg.seed, threads=args.threads,
                       device=args.device)
        print(f"wrote {export(traj, dog, args.usd, params_source=str(out / 'best.toml'))} (the best candidate, "
              f"{cfg.seconds:g} s)")
    return 0


def cmd_sensitivity(args) -> int:
    """emcee probe of which parameters matter, around a parameter file."""
    _quiet_warp()
    from .control.gait import load_gait
    from .morphology import load_dog
    from .sensitivity import run_sensitivity

    dog = load_dog(args.dog)
    gait = load_gait(args.gait)
    params = load_params_file(args.params, gait) if args.params else gait.params.default
    out = Path(args.out or f"out/sensitivity-{gait.name}")

    def progress(k, steps, best):
        print(f"[{k:4d}/{steps}] best f_obj in the ensemble {best:.4f}", flush=True)

    res = run_sensitivity(dog, gait, params, walkers=args.walkers, steps=args.steps, seconds=args.seconds,
                          seed=args.seed, out_dir=out, resume=args.resume, threads=args.threads, device=args.device,
                          progress=progress)
    print(f"matters most: {', '.join(res['matters_most'])}")
    print(f"matters least: {', '.join(res['matters_least'])}")
    for c in res["correlations"][:3]:
        print(f"correlated: {c['a']} ~ {c['b']} (r = {c['r']:+.2f})")
    print(f"wrote {out}/sensitivity.md, sensitivity.json, sensitivity.png, chain.h5")
    return 0


# ---------------------------------------------------------------------------------------
# view


def cmd_view(args) -> int:
    """Play a USD stage in a window, or render it to PNG / GIF / MP4."""
    from .viewer import render

    try:
        w, h = (int(x) for x in args.size.lower().split("x"))
        if w < 16 or h < 16:
            raise ValueError
    except ValueError:
        raise WarpquadError(f"--size: expected WIDTHxHEIGHT (>= 16 px), got {args.size!r}") from None
    out = render(args.file, args.out, fps=args.fps, camera=args.camera, compare=args.compare, size=(w, h),
                 time=args.time, footprints=not args.no_footprints, progress=not args.quiet)
    if out is not None:
        print(f"wrote {out}")
    return 0


# ---------------------------------------------------------------------------------------
# push


def _sweep_config(args):
    from .robustness import SweepConfig

    cfg = SweepConfig(duration=args.duration, phases=args.phases, max_force=args.max_force, tol=args.tol,
                      forces_per_round=args.forces_per_round)
    cfg.check()
    return cfg


def cmd_push(args) -> int:
    """Push sweep of one gait: the largest force survived from each of the 8 directions."""
    _quiet_warp()
    from .bench import robustness as R
    from .control.gait import load_gait
    from .morphology import load_dog

    cfg = _sweep_config(args)
    dog = load_dog(args.dog)
    gait = load_gait(args.gait)
    progress = None if args.json else (lambda s: print(s, file=sys.stderr, flush=True))
    res = R.run_gait(dog, gait, cfg, params_file=args.params, compare=not args.no_compare, threads=args.threads,
                     device=args.device, progress=progress)
    main_ctl = res["controllers"][0]
    out = {"gait": res["gait"], "target_speed": res["target_speed"], "duration": cfg.duration,
           "params": main_ctl["source"], "pushes": [{k: p[k] for k in ("leg_frame", "direction", "max_force",
                                                                       "impulse", "delta_v", "at_search_limit",
                                                                       "weakest_phase", "max_force_by_phase")}
                                                    for p in main_ctl["pushes"]],
           "min_force": main_ctl["min_force"], "config": main_ctl["config"],
           "push_start_s": main_ctl["push_start_s"], "rollouts": main_ctl["rollouts"],
           "wall_s": main_ctl["wall_s"]}
    for c in res["controllers"][1:]:
        out[c["label"]] = {"params": c["source"], "min_force": c["min_force"],
                           "pushes": [{k: p[k] for k in ("leg_frame", "direction", "max_force", "impulse", "delta_v",
                                                         "at_search_limit")} for p in c["pushes"]]}
    if args.out:
        from .io import atomic_write_text

        path = Path(args.out) / f"robustness_{res['gait']}.json"
        atomic_write_text(path, json.dumps(res, indent=2) + "\n")
        if not args.json:
            print(f"wrote {path}", file=sys.stderr)
    if args.json:
        print(json.dumps(out, indent=2))
        return 0
    print(f"{res['gait']}: largest push survived (target {res['target_speed']:g} m/s)")
    print(R.describe(main_ctl["config"], res["target_speed"]))
    print()
    print(R.format_gait(res, main_ctl["config"]))
    print(f"\n{sum(c['rollouts'] for c in res['controllers'])} rollouts in "
          f"{sum(c['wall_s'] for c in res['controllers']):.0f} s wall")
    return 0


def cmd_steps(args) -> int:
    """Step sweep of one gait: which steps up and down it runs over."""
    _quiet_warp()
    from .bench import robustness as R
    from .control.gait import load_gait
    from .morphology import load_dog
    from .robustness import SweepConfig, step_sweep

    dog = load_dog(args.dog)
    gait = load_gait(args.gait)
    rows = []
    for label, source, params in R.controllers(gait, args.params, compare=not args.no_compare):
        r = step_sweep(dog, gait, params, heights=args.heights, offsets=args.offsets, config=SweepConfig(),
                       threads=args.threads, device=args.device)
        rows.append(dict(r, label=label, params=source))
    if args.json:
        print(json.dumps({"gait": gait.name, "controllers": rows}, indent=2))
        return 0
    print(f"{gait.name}: steps across the path, {args.offsets} edge positions over a stride; survived = no fall, "
          "speed within 20% over the last 2 s")
    print(R.format_steps(rows))
    return 0


def cmd_bench_push(args) -> int:
    """Push sweeps of several gaits, hand-set vs optimized: results/robustness.*"""
    _quiet_warp()
    from .bench import robustness as R

    cfg = _sweep_config(args)
    progress = None if args.json else (lambda s: print(s, file=sys.stderr, flush=True))
    res = R.run(gaits=args.gaits, cfg=cfg, threads=args.threads, device=args.device, progress=progress)
    if args.out:
        paths = R.write_results(res, Path(args.out))
        if not args.json:
            print("wrote " + ", ".join(str(p) for p in paths), file=sys.stderr)
    print(json.dumps(res, indent=2) if args.json else R.format_report(res))
    return 0


def _push_options(p):
    p.add_argument("--duration", type=_positive_float, default=0.2, help="how long the force is held [s]")
    p.add_argument("--phases", type=_positive_int, default=4, help="push start phases over the gait cycle")
    p.add_argument("--max-force", type=_positive_float, default=2000.0, help="top of the search [N]")
    p.add_argument("--tol", type=_positive_float, default=5.0, help="search resolution [N]")
    p.add_argument("--forces-per-round", type=_positive_int, default=8,
                   help="forces tried per bracket in each batched rollout")
    p.add_argument("--threads", type=_positive_int, default=None)
    p.add_argument("--device", default="cpu")
    p.add_argument("--json", action="store_true")


# ---------------------------------------------------------------------------------------
# reference


def cmd_reference(args) -> int:
    """Build a gait reference (scenes/reference/<gait>.toml) from a motion clip window."""
    from .mocap import load_clip
    from .morphology import load_dog
    from .reference import build_from_clip, write_reference

    clip = load_clip(args.clip)
    if args.window:
        try:
            a, b = (int(x) for x in args.window.split(":"))
        except ValueError:
            raise WarpquadError(f"--window: expected A:B (frames), got {args.window!r}") from None
        clip = clip.window(a, b)
    ref = build_from_clip(clip, args.gait, load_dog(args.dog))
    out = args.out or f"scenes/reference/{args.gait}.toml"
    note = f"Made by: warpquad reference --clip {Path(args.clip).name} --window {args.window or 'all'} --gait {args.gait}"
    print(f"wrote {write_reference(ref, out, note=note)}: period {ref.stride_period:.3f} s, speed {ref.speed:.2f} m/s, "
          f"duty {' '.join(f'{x:.2f}' for x in ref.duty_factor)}, "
          f"footfall {' '.join(f'{x:.2f}' for x in ref.footfall_phase)}")
    return 0


# ---------------------------------------------------------------------------------------
# export-mjcf


def cmd_export_mjcf(args) -> int:
    """Write the dog as MJCF (stdout or --out)."""
    from .morphology import export_mjcf, load_dog

    text = export_mjcf(load_dog(args.dog), actuators=not args.no_actuators)
    if args.out:
        from .io import atomic_write_text

        print(f"wrote {atomic_write_text(args.out, text)}")
    else:
        sys.stdout.write(text)
    return 0


# ---------------------------------------------------------------------------------------
# bench


def cmd_bench(args) -> int:
    """The six-gait benchmark with the MuJoCo baseline (results/BENCH.md)."""
    _quiet_warp()
    from .bench import suite

    progress = None if args.bench_json else (lambda s: print(s, file=sys.stderr, flush=True))
    res = suite.run(quick=args.quick, gaits=args.bench_gaits,
                    threads=args.bench_threads, device=args.bench_device, progress=progress)
    bad = suite.finite_figures(res)
    if args.bench_out:
        paths = suite.write_results(res, Path(args.bench_out))
        if not args.bench_json:
            print("wrote " + ", ".join(str(p) for p in paths), file=sys.stderr)
    print(json.dumps(res, indent=2) if args.bench_json else suite.format_report(res))
    if bad:
        print(f"warpquad: bench: figures not finite: {', '.join(bad[:5])}", file=sys.stderr)
        return 1
    return 0


def cmd_bench_throughput(args) -> int:
    """Throughput of the standing dog, warpquad vs MuJoCo."""
    _quiet_warp()
    from .bench import throughput

    progress = None if args.json else (lambda s: print(s, file=sys.stderr, flush=True))
    res = throughput.run(worlds=args.worlds, seconds=args.seconds, device=args.device,
                         with_mujoco=not args.no_mujoco, cold=not args.no_cold, progress=progress)
    if args.out:
        out = Path(args.out)
        if not args.device.startswith("cpu"):
            out = out / "cuda"
        paths = throughput.write_results(res, out)
        if not args.json:
            print("wrote " + ", ".join(str(p) for p in paths), file=sys.stderr)
    print(json.dumps(res, indent=2) if args.json else throughput.format_report(res))
    return 0


def cmd_bench_search(args) -> int:
    """Rollouts/s of the search's batched evaluations."""
    _quiet_warp()
    from .bench import search_speed as S

    r = S.run(gait=args.gait, population=args.population, seconds=args.seconds, threads=args.threads,
              device=args.device)
    if args.out:
        S.write_results(r, Path(args.out))
    print(json.dumps(r, indent=2) if args.json else S.format_report(r))
    return 0


def cmd_bench_gaits(args) -> int:
    """The six gaits on their own: fall, speed, drift, footfalls, duty factors."""
    _quiet_warp()
    from .bench import gaits as G

    progress = None if args.json else (lambda s: print(s, file=sys.stderr, flush=True))
    res = G.run(gaits=args.gaits, seconds=args.seconds, worlds=args.worlds, seed=args.seed, device=args.device,
                progress=progress)
    if args.out:
        G.write_results(res, Path(args.out))
    print(json.dumps(res, indent=2) if args.json else G.format_report(res))
    return 0


# ---------------------------------------------------------------------------------------


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of `warpquad`."""
    p = argparse.ArgumentParser(prog="warpquad", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True)

    d = sub.add_parser("demo", help="drop a batch of dogs and hold them standing; print what happened")
    d.add_argument("--worlds", type=_positive_int, default=64)
    d.add_argument("--seconds", type=_positive_float, default=3.0)
    d.add_argument("--drop", type=float, default=0.10, help="drop height [m]")
    d.add_argument("--threads", type=_positive_int, default=None)
    d.add_argument("--device", default="cpu")
    d.add_argument("--seed", type=int, default=0)
    d.add_argument("--dog", default=None, help="scene file (default scenes/dog.toml)")
    d.add_argument("--json", action="store_true")
    d.set_defaults(func=cmd_demo)

    r = sub.add_parser("run", help="run a gait and summarise speed, footfalls, duty factors")
    r.add_argument("--gait", required=True, help="walk, trot, pace, canter, transverse_gallop, rotary_gallop, or a .toml")
    r.add_argument("--seconds", type=_positive_float, default=10.0)
    r.add_argument("--worlds", type=_positive_int, default=1)
    r.add_argument("--params", default=None, help="parameter file (e.g. an optimizer's best.toml)")
    r.add_argument("--seed", type=int, default=0)
    r.add_argument("--threads", type=_positive_int, default=None)
    r.add_argument("--device", default="cpu")
    r.add_argument("--record-hz", type=_positive_float, default=100.0, help="trajectory sample rate [Hz]")
    r.add_argument("--usd", default=None, help="write the run as a USD stage (.usda or .usdc)")
    r.add_argument("--usd-worlds", default="0", help="worlds to put in the stage side by side: 0,1,... or all")
    r.add_argument("--compare-optimized", action="store_true",
                   help="also run the optimized parameters (scenes/gaits/optimized), side by side in the stage")
    r.add_argument("--dog", default=None)
    r.add_argument("--json", action="store_true")
    r.set_defaults(func=cmd_run)

    o = sub.add_parser("optimize", help="greedy stochastic search of a gait's controller parameters")
    o.add_argument("--gait", required=True)
    o.add_argument("--iterations", type=_positive_int, default=100)
    o.add_argument("--population", type=_positive_int, default=128)
    o.add_argument("--seconds", type=_positive_float, default=5.0)
    o.add_argument("--seeds", type=_positive_int, default=1, help="start perturbations per candidate")
    o.add_argument("--seed", type=int, default=0)
    o.add_argument("--params", default=None, help="start from this parameter file (default: the gait's)")
    o.add_argument("--out", default=None, help="output folder (default out/optimize-<gait>)")
    o.add_argument("--resume", action="store_true", help="continue from OUT/checkpoint.json")
    o.add_argument("--threads", type=_positive_int, default=None)
    o.add_argument("--device", default="cpu")
    o.add_argument("--usd", default=None, help="write the best candidate's rollout as a USD stage")
    o.add_argument("--dog", default=None)
    o.set_defaults(func=cmd_optimize)

    se = sub.add_parser("sensitivity", help="emcee probe of which controller parameters matter")
    se.add_argument("--gait", required=True)
    se.add_argument("--params", default=None, help="parameter file (e.g. best.toml); default the gait's")
    se.add_argument("--walkers", type=_positive_int, default=None, help="default 2 x free parameters + 2")
    se.add_argument("--steps", type=_positive_int, default=40)
    se.add_argument("--seconds", type=_positive_float, default=4.0)
    se.add_argument("--seed", type=int, default=0)
    se.add_argument("--out", default=None, help="default out/sensitivity-<gait>")
    se.add_argument("--resume", action="store_true")
    se.add_argument("--threads", type=_positive_int, default=None)
    se.add_argument("--device", default="cpu")
    se.add_argument("--dog", default=None)
    se.set_defaults(func=cmd_sensitivity)

    st = sub.add_parser("steps", help="step sweep: which steps up and down (2-10 cm) a gait runs over")
    st.add_argument("--gait", required=True)
    st.add_argument("--params", default=None, help="parameter file (default: hand-set, and optimized where present)")
    st.add_argument("--no-compare", action="store_true")
    st.add_argument("--heights", type=_positive_float, nargs="+", default=[0.02, 0.04, 0.06, 0.08, 0.10],
                    help="step heights [m]")
    st.add_argument("--offsets", type=_positive_int, default=4, help="edge positions over a stride length")
    st.add_argument("--threads", type=_positive_int, default=None)
    st.add_argument("--device", default="cpu")
    st.add_argument("--dog", default=None)
    st.add_argument("--json", action="store_true")
    st.set_defaults(func=cmd_steps)

    from .viewer import CAMERAS

    v = sub.add_parser("view", help="play a USD stage, or render it offscreen to .png/.gif/.mp4")
    v.add_argument("file", help="a stage written by --usd (warpquad.usd.export)")
    v.add_argument("--out", default=None, help="PATH.png (one frame), .gif or .mp4; default: a window")
    v.add_argument("--fps", type=_positive_float, default=30.0)
    v.add_argument("--camera", choices=CAMERAS, default="follow")
    v.add_argument("--compare", default=None, help="a second stage, drawn side by side")
    v.add_argument("--size", default="800x450", help="WIDTHxHEIGHT per view [px]")
    v.add_argument("--time", type=float, default=None, help="time of the PNG frame [s] (default: the end)")
    v.add_argument("--no-footprints", action="store_true")
    v.add_argument("--quiet", action="store_true", help="no progress bar")
    v.set_defaults(func=cmd_view)

    pu = sub.add_parser("push", help="push sweep: the largest force survived on each leg frame from 4 directions")
    pu.add_argument("--gait", required=True)
    pu.add_argument("--params", default=None, help="parameter file (default: hand-set, and optimized where present)")
    pu.add_argument("--no-compare", action="store_true", help="hand-set only, even where optimized params exist")
    pu.add_argument("--out", default=None, help="folder for robustness_<gait>.json")
    pu.add_argument("--dog", default=None)
    _push_options(pu)
    pu.set_defaults(func=cmd_push)

    rf = sub.add_parser("reference", help="build a gait reference from a motion-capture clip window")
    rf.add_argument("--clip", required=True, help="a *_joint_pos.txt clip (e.g. ../shared/mocap/dog_trot_joint_pos.txt)")
    rf.add_argument("--window", default=None, help="frames A:B (default: the whole clip)")
    rf.add_argument("--gait", required=True)
    rf.add_argument("--out", default=None, help="default scenes/reference/<gait>.toml")
    rf.add_argument("--dog", default=None)
    rf.set_defaults(func=cmd_reference)

    e = sub.add_parser("export-mjcf", help="write the dog as MJCF for MuJoCo")
    e.add_argument("--dog", default=None)
    e.add_argument("--out", default=None)
    e.add_argument("--no-actuators", action="store_true")
    e.set_defaults(func=cmd_export_mjcf)

    from .control.gait import GAITS

    b = sub.add_parser("bench", help="the six-gait benchmark (or one part: throughput, gaits, search, push)",
                       description="Without a subcommand: each gait, hand-set and optimized (fell, speed, footfalls, "
                                   "f_obj and its terms, max push, throughput) and the throughput against MuJoCo.")
    b.add_argument("--quick", action="store_true", help="the smoke-test size (under 3 minutes on 2 cores)")
    b.add_argument("--gaits", nargs="+", choices=GAITS, default=list(GAITS), dest="bench_gaits")
    b.add_argument("--threads", type=_positive_int, default=None, dest="bench_threads")
    b.add_argument("--device", default="cpu", dest="bench_device")
    b.add_argument("--out", default=None, dest="bench_out", help="folder for BENCH.md and bench.json")
    b.add_argument("--json", action="store_true", dest="bench_json")
    b.set_defaults(func=cmd_bench)
    bsub = b.add_subparsers(dest="bench", required=False)
    t = bsub.add_parser("throughput", help="standing dog under PD: warpquad vs MuJoCo env-steps/s")
    t.add_argument("--worlds", type=_positive_int, default=256)
    t.add_argument("--seconds", type=_positive_float, default=2.0)
    t.add_argument("--device", default="cpu")
    t.add_argument("--no-mujoco", action="store_true")
    t.add_argument("--no-cold", action="store_true", help="skip the cold-start compile timing")
    t.add_argument("--out", default=None, help="folder for throughput.json and throughput.md")
    t.add_argument("--json", action="store_true")
    t.set_defaults(func=cmd_bench_throughput)

    gt = bsub.add_parser("gaits", help="the six gaits on their own: falls, speed, footfalls, duty factors")
    gt.add_argument("--gaits", nargs="+", choices=GAITS, default=list(GAITS))
    gt.add_argument("--seconds", type=_positive_float, default=20.0)
    gt.add_argument("--worlds", type=_positive_int, default=4)
    gt.add_argument("--seed", type=int, default=0)
    gt.add_argument("--device", default="cpu")
    gt.add_argument("--out", default=None, help="folder for gaits.json and gaits.md")
    gt.add_argument("--json", action="store_true")
    gt.set_defaults(func=cmd_bench_gaits)
    bp = bsub.add_parser("push", help="push sweeps of several gaits, hand-set vs optimized")
    bp.add_argument("--gaits", nargs="+", choices=GAITS, default=list(GAITS))
    bp.add_argument("--out", default=None, help="folder for robustness.json, .md and .png")
    _push_options(bp)
    bp.set_defaults(func=cmd_bench_push)
    sb = bsub.add_parser("search", help="rollouts/s of the optimizer's batched evaluations")
    sb.add_argument("--gait", default="trot", choices=GAITS)
    sb.add_argument("--population", type=_positive_int, default=256)
    sb.add_argument("--seconds", type=_positive_float, default=5.0)
    sb.add_argument("--threads", type=_positive_int, default=None)
    sb.add_argument("--device", default="cpu")
    sb.add_argument("--out", default=None)
    sb.add_argument("--json", action="store_true")
    sb.set_defaults(func=cmd_bench_search)
    return p


def main(argv=None) -> int:
    """Entry point of the `warpquad` console script."""
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except WarpquadError as e:
        print(f"warpquad: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("warpquad: interrupted", file=sys.stderr)
        return 130
