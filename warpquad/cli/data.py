"""Subcommands on motion data: reference, compare."""

from __future__ import annotations

from pathlib import Path

from ..errors import WarpquadError
from .common import common, positive_float, positive_int, quiet_warp, say, seed_int


def parse_window(spec: str | None):
    """--window A:B -> (A, B) frames; None or "all" -> None (the whole clip)."""
    if not spec or spec == "all":
        return None
    try:
        a, b = (int(x) for x in spec.split(":"))
    except ValueError:
        raise WarpquadError(f"--window: expected A:B (frames), got {spec!r}") from None
    return a, b


def cmd_reference(args) -> int:
    """Build a gait reference (scenes/reference/<gait>.toml) from a motion clip window."""
    from ..control.gait import load_gait
    from ..footfall_pattern import classify
    from ..mocap import load_clip
    from ..morphology import load_dog
    from ..reference import build_from_clip, write_reference
    from ..resources import scenes_dir

    gait = load_gait(args.gait).name  # an unknown gait fails here, before anything is written
    clip = load_clip(args.clip)
    win = parse_window(args.window)
    if win:
        clip = clip.window(*win)
    ref = build_from_clip(clip, gait, load_dog(args.dog))
    # a window of another gait would pull the controller toward that gait's timing, which
    # its gait graph's bounds cannot reach (the canter's reference window is a gallop's)
    pattern = classify(ref.footfall_phase, ref.duty_factor)  # the same gait on either lead
    mismatch = None
    if pattern.gait != gait:
        mismatch = (
            f"its footfalls ({pattern.describe()}) are those of a {pattern.label}, "
            f"not of a {gait.replace('_', ' ')} (warpquad.footfall_pattern)"
        )
    name, window = Path(clip.path).name, args.window or "all"
    if mismatch and not args.any_pattern:
        raise WarpquadError(f"{name} {window}: {mismatch}; --any-pattern builds the reference anyway")
    out = args.out or scenes_dir() / "reference" / f"{gait}.toml"
    flag = " --any-pattern" if args.any_pattern else ""
    note = f"Made by: warpquad reference --clip {name} --window {window} --gait {gait}{flag}"
    if mismatch:
        note += f"\n{mismatch[0].upper()}{mismatch[1:]}."
    print(
        f"wrote {write_reference(ref, out, note=note)}: period {ref.stride_period:.3f} s, speed {ref.speed:.2f} m/s, "
        f"duty {' '.join(f'{x:.2f}' for x in ref.duty_factor)}, "
        f"footfall {' '.join(f'{x:.2f}' for x in ref.footfall_phase)}"
    )
    return 0


def cmd_compare(args) -> int:
    """Controllers of a gait against the real dog's clip window: table, figures, JSON, USD."""
    quiet_warp()
    from ..compare import compare, format_report, label_for, write_results, write_usd
    from ..control.gait import controllers, load_gait, load_params_file
    from ..mocap import load_clip
    from ..morphology import load_dog

    dog = load_dog(args.dog)
    gait = load_gait(args.gait)
    window = parse_window(args.window)
    clip = load_clip(args.clip)  # bad clips fail before anything runs
    if args.params:
        ctrl, taken = [], set()
        for f in args.params:
            label = label_for(f, taken)
            taken.add(label)
            ctrl.append((label, str(f), load_params_file(f, gait)))
    else:
        ctrl = controllers(gait)
    if args.usd:
        from ..usd import check_path

        check_path(args.usd)
    log = say(args.json)
    cmp = compare(
        dog,
        gait,
        clip,
        window=window,
        controllers=ctrl,
        seconds=args.seconds,
        settle=args.settle,
        starts=args.starts,
        seed=args.seed,
        scale=args.scale,
        threads=args.threads,
        device=args.device,
        progress=log,
    )
    paths = write_results(cmp, args.out, gait.name)
    if args.usd:
        paths.append(write_usd(cmp, args.usd, fps=args.usd_fps))
    if log:
        log("wrote " + ", ".join(str(p) for p in paths))
    if args.json:
        import json

        print(json.dumps(cmp.result, indent=1))
    else:
        print(format_report(cmp.result), end="")
    return 0


def add_parsers(sub):
    """reference, compare."""
    rf = sub.add_parser(
        "reference",
        parents=[common(threads=False, device=False, json=False)],
        help="build a gait reference from a motion-capture clip window",
    )
    rf.add_argument(
        "--clip",
        required=True,
        help="a shipped clip name (dog_trot, dog_pace, dog_walk00, dog_walk03, dog_run00) or a *_joint_pos.txt path",
    )
    rf.add_argument("--window", default=None, help="frames A:B (default: the whole clip)")
    rf.add_argument("--gait", required=True)
    rf.add_argument("--out", default=None, help="default: the bundled scenes/reference/<gait>.toml")
    rf.add_argument(
        "--any-pattern",
        action="store_true",
        help="build it even where the window's footfalls are another gait's "
        "(warpquad.footfall_pattern; refused otherwise)",
    )
    rf.set_defaults(func=cmd_reference)

    cp = sub.add_parser(
        "compare",
        parents=[common()],
        help="controllers of a gait against the real dog's clip: footfalls, foot paths, trunk and head, table",
        description="Runs the controllers (several starts), cuts the clip window into gait cycles and compares "
        "them over the normalized cycle (docs/compare.md). Writes DIR/<gait>.json, .md, .png (all figures) and "
        "<gait>_footfalls.png, _foot_paths.png, _trunk_head.png; prints the table (or the JSON).",
    )
    cp.add_argument(
        "--gait", required=True, help="walk, trot, pace, canter, transverse_gallop, rotary_gallop, or a .toml"
    )
    cp.add_argument(
        "--clip",
        required=True,
        help="a shipped clip name (dog_trot, dog_pace, dog_walk00, dog_walk03, dog_run00) or a *_joint_pos.txt path",
    )
    cp.add_argument("--window", default=None, help="frames A:B of the clip (default: all)")
    cp.add_argument(
        "--params",
        nargs="+",
        default=None,
        metavar="FILE",
        help="parameter files to compare (default: the hand-set gait and, where it exists, the optimized one)",
    )
    cp.add_argument(
        "--out", default="out/compare", help="folder for the figures, JSON and report (default out/compare)"
    )
    cp.add_argument(
        "--usd", default=None, help="also write one stage with the simulated dogs and the real dog (.usda/.usdc)"
    )
    cp.add_argument(
        "--usd-fps",
        type=positive_float,
        default=60.0,
        help="frame rate of the stage's time samples [Hz] (default 60, real speed in Blender and usdview)",
    )
    cp.add_argument("--seconds", type=positive_float, default=10.0, help="simulated time per start [s] (default 10)")
    cp.add_argument("--settle", type=float, default=4.0, help="the start of each run left out [s] (default 4)")
    cp.add_argument("--starts", type=positive_int, default=3, help="starts per controller (default 3)")
    cp.add_argument("--seed", type=seed_int, default=0, help="seed of the starts' small perturbations")
    cp.add_argument(
        "--scale",
        choices=("auto", "mocap", "none"),
        default="auto",
        help="how the clip is scaled to the dog: mocap (the shipped clips' dog, as the references), none (a clip "
        "at this dog's size), auto (by its leg bones; default)",
    )
    cp.set_defaults(func=cmd_compare)
