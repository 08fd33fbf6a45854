"""The `warpquad` command line: one subcommand per job.

The modules here parse arguments and print; the work is in the library. Errors the user
can fix (a bad file, a bad flag value) print one line naming what is wrong and exit 2.
"""

from __future__ import annotations

import argparse
import sys

from ..errors import WarpquadError


def ray_options(p):
    """--ray, --ray-workers, --ray-threads: run the batches of cases on a Ray cluster."""
    g = p.add_argument_group("distributed (Ray; needs the ray extra)")
    g.add_argument(
        "--ray",
        default=None,
        metavar="ADDRESS",
        help='run the cases on Ray actors: "local" starts a local cluster, otherwise the address of a '
        'running one (host:port, or "auto")',
    )
    g.add_argument("--ray-workers", type=int, default=2, help="actors (default 2)")
    g.add_argument("--ray-threads", type=int, default=1, help="CPU threads per actor (default 1)")


def distributed_runner(args, dog, gait):
    """A Ray case runner for --ray (warpquad.distributed), or None to run in-process."""
    if getattr(args, "ray", None) is None:
        return None
    if args.ray_workers < 1 or args.ray_threads < 1:
        raise WarpquadError("--ray-workers and --ray-threads must be >= 1")
    from ..distributed import RayRunner

    return RayRunner(
        dog,
        gait,
        address=args.ray,
        workers=args.ray_workers,
        threads=args.ray_threads,
        device=getattr(args, "device", "cpu"),
    )


def report_distributed(runner):
    """One line on stderr after a --ray run: batches, Ray's overhead per batch, re-runs."""
    if runner is None or not runner.stats:
        return
    o = runner.overhead()
    print(
        f"ray: {o['batches']} batches, overhead {o['median_ms']:.1f} ms per batch (median; {100 * o['share']:.1f}% "
        f"of their time), {o['retries']} chunks re-run after an actor died",
        file=sys.stderr,
    )


from . import bench, data, robustness, search, sim, view  # noqa: E402  (they use the helpers above)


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
        from ..io import check_writable

        for attr, opt in (("out", "--out"), ("bench_out", "--out"), ("usd", "--usd")):
            if getattr(args, attr, None):
                check_writable(getattr(args, attr), opt)
        return args.func(args)
    except WarpquadError as e:
        print(f"warpquad: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("warpquad: interrupted", file=sys.stderr)
        return 130


__all__ = ["build_parser", "main"]
