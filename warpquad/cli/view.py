"""Subcommand view: play or render a USD stage."""

from __future__ import annotations

from ..errors import WarpquadError
from .common import positive_float


def cmd_view(args) -> int:
    """Play a USD stage in a window, or render it to PNG / GIF / MP4."""
    from ..viewer import render

    try:
        w, h = (int(x) for x in args.size.lower().split("x"))
        if w < 16 or h < 16:
            raise ValueError
    except ValueError:
        raise WarpquadError(f"--size: expected WIDTHxHEIGHT (>= 16 px), got {args.size!r}") from None
    out = render(
        args.file,
        args.out,
        fps=args.fps,
        camera=args.camera,
        compare=args.compare,
        size=(w, h),
        time=args.time,
        footprints=not args.no_footprints,
        progress=not args.quiet,
    )
    if out is not None:
        print(f"wrote {out}")
    return 0


def add_parsers(sub):
    """view."""
    from ..viewer import CAMERAS

    v = sub.add_parser("view", help="play a USD stage, or render it offscreen to .png/.gif/.mp4")
    v.add_argument("file", help="a stage written by --usd (warpquad.usd.export)")
    v.add_argument("--out", default=None, help="PATH.png (one frame), .gif or .mp4; default: a window")
    v.add_argument("--fps", type=positive_float, default=30.0)
    v.add_argument("--camera", choices=CAMERAS, default="follow")
    v.add_argument("--compare", default=None, help="a second stage, drawn side by side")
    v.add_argument("--size", default="800x450", help="WIDTHxHEIGHT per view [px]")
    v.add_argument("--time", type=float, default=None, help="time of the PNG frame [s] (default: the end)")
    v.add_argument("--no-footprints", action="store_true")
    v.add_argument("--quiet", action="store_true", help="no progress bar")
    v.set_defaults(func=cmd_view)
