"""The `warpquad` command line: one subcommand per job.

The modules here parse arguments and print; the work is in the library. Errors the user
can fix (a bad file, a bad flag value) print one line naming what is wrong and exit 2.
"""

from __future__ import annotations

import argparse
import sys

from ..errors import WarpquadError
from . import bench, data, robustness, search, sim, view


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of `warpquad`."""
    from .. import __version__

    p = argparse.ArgumentParser(prog="warpquad", description=__doc__.splitlines()[0])
    p.add_argument("--version", action="version", version=f"warpquad {__version__}")
    sub = p.add_subparsers(dest="command", required=True)
    for module in (sim, search, robustness, data, view, bench):
        module.add_parsers(sub)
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


__all__ = ["build_parser", "main"]
