"""What the subcommands share: argument types, the common options (one parent parser),
progress printing, and the warp log level."""

from __future__ import annotations

import argparse
import math
import sys


def positive_int(s):
    """argparse type: an int >= 1."""
    v = int(s)
    if v < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {s}")
    return v


def positive_float(s):
    """argparse type: a finite float > 0."""
    v = float(s)
    if not (v > 0 and math.isfinite(v)):
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {s}")
    return v


def finite_float(s):
    """argparse type: a finite float."""
    v = float(s)
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"must be a finite number, got {s}")
    return v


def seed_int(s):
    """argparse type: a random seed, an int >= 0 (numpy's generators take no negative seed)."""
    v = int(s)
    if v < 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {s}")
    return v


def common(
    *, threads: bool = True, device: bool = True, dog: bool = True, json: bool = True
) -> argparse.ArgumentParser:
    """A parent parser with the options the subcommands share (pass as parents=[...])."""
    p = argparse.ArgumentParser(add_help=False)
    if threads:
        p.add_argument("--threads", type=positive_int, default=None, help="CPU threads (default: all cores)")
    if device:
        p.add_argument("--device", default="cpu", help='Warp device: "cpu" or "cuda[:k]" (default cpu)')
    if dog:
        p.add_argument("--dog", default=None, help="dog scene file (default: the bundled scenes/dog.toml)")
    if json:
        p.add_argument("--json", action="store_true", help="print JSON instead of text")
    return p


def quiet_warp():
    """No Warp init banner on stdout (it would break --json)."""
    import warp as wp

    wp.config.log_level = 30  # logging.WARNING


def say(quiet: bool = False):
    """A progress printer to stderr (None when quiet, e.g. with --json)."""
    if quiet:
        return None
    return lambda s: print(s, file=sys.stderr, flush=True)
