"""Subcommands on motion data: reference."""

from __future__ import annotations

from pathlib import Path

from ..errors import WarpquadError
from .common import common


def parse_window(spec: str | None):
    """--window A:B -> (A, B) frames, or None."""
    if not spec:
        return None
    try:
        a, b = (int(x) for x in spec.split(":"))
    except ValueError:
        raise WarpquadError(f"--window: expected A:B (frames), got {spec!r}") from None
    return a, b


def cmd_reference(args) -> int:
    """Build a gait reference (scenes/reference/<gait>.toml) from a motion clip window."""
    from ..mocap import load_clip
    from ..morphology import load_dog
    from ..reference import build_from_clip, write_reference
    from ..resources import scenes_dir

    clip = load_clip(args.clip)
    win = parse_window(args.window)
    if win:
        clip = clip.window(*win)
    ref = build_from_clip(clip, args.gait, load_dog(args.dog))
    out = args.out or scenes_dir() / "reference" / f"{args.gait}.toml"
    note = (
        f"Made by: warpquad reference --clip {Path(clip.path).name} --window {args.window or 'all'} --gait {args.gait}"
    )
    print(
        f"wrote {write_reference(ref, out, note=note)}: period {ref.stride_period:.3f} s, speed {ref.speed:.2f} m/s, "
        f"duty {' '.join(f'{x:.2f}' for x in ref.duty_factor)}, "
        f"footfall {' '.join(f'{x:.2f}' for x in ref.footfall_phase)}"
    )
    return 0


def add_parsers(sub):
    """reference."""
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
    rf.set_defaults(func=cmd_reference)
