"""Throughput of one search batch in-process and on local Ray actors, and what Ray adds
per batch: `warpquad bench distributed` writes results/distributed.{md,json}.

The batch is an evaluation of the robust search (warpquad.evaluate): `population`
candidates around the gait's defaults x (`starts` + `pushes`) trials of `seconds`. Each
runner runs it once to warm up (kernels loaded, arrays built), then `repeats` times; the
median wall time gives the throughput. Ray's overhead per batch is the driver's wall time
less the slowest actor's own (warpquad.distributed.BatchStats), on the search batch and
on a tiny batch (one WARMUP-length case per actor) where it is nearly all there is.
Every runner must give the same results bit for bit; the report says whether they did.
"""

from __future__ import annotations

import json
import os
import shlex
import statistics
import sys
import time
from pathlib import Path

import numpy as np

from ..cases import CaseBatch, LocalRunner
from ..control.gait import load_gait
from ..evaluate import TrialConfig, TrialSet, measured_from
from ..io import atomic_write_text
from ..morphology import load_dog
from .machine import machine_info


def search_batch(dog, gait, *, population: int, starts: int, pushes: int, seconds: float, seed: int = 0) -> CaseBatch:
    """The evaluator's batch of `population` candidates drawn around the defaults."""
    g = load_gait(gait)
    third = min(4.0, seconds / 3.0)
    cfg = TrialConfig(starts=starts, pushes=pushes, seconds=seconds, speed_window=third, settle=third, seed=seed)
    ts = TrialSet(dog, g, cfg)
    rng = np.random.default_rng(seed)
    span = g.params.upper - g.params.lower
    step = np.where(g.params.free, rng.normal(0.0, 0.02, (population, g.params.size)), 0.0)
    cands = g.params.clip(g.params.default + step * span)
    return ts.batch(cands, features_from=measured_from(g, seconds))


def _same(a, b) -> bool:
    keys = ("fallen", "fall_time", "speed", "simulated_s")
    if not all(np.array_equal(getattr(a, k), getattr(b, k), equal_nan=True) for k in keys):
        return False
    return all(np.array_equal(a.features[k], b.features[k], equal_nan=True) for k in a.features)


def _time(runner, batch, repeats: int):
    """(results, warm-up wall, median wall of the repeats) [s]."""
    t0 = time.perf_counter()
    res = runner.run(batch)
    warm = time.perf_counter() - t0
    walls = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        runner.run(batch)
        walls.append(time.perf_counter() - t0)
    return res, warm, statistics.median(walls)


def _row(label, kind, actors, threads, batch, wall, warm, start_s=None, overhead=None, tiny=None):
    cases = len(batch)
    return {
        "runner": label,
        "kind": kind,
        "actors": actors,
        "threads": threads,
        "cores": actors * threads,
        "cases": cases,
        "start_s": start_s,
        "warmup_s": warm,
        "batch_s": wall,
        "cases_per_s": cases / wall,
        "dog_s_per_s": cases * batch.seconds / wall,
        "core_s_per_case": wall * actors * threads / cases,
        "overhead_ms": overhead,
        "tiny_overhead_ms": tiny,
    }


def run(
    *,
    gait: str = "trot",
    population: int = 16,
    starts: int = 2,
    pushes: int = 2,
    seconds: float = 4.0,
    repeats: int = 3,
    tiny_repeats: int = 20,
    actors=(1, 2),
    address: str = "local",
    progress=None,
) -> dict:
    """In-process (1 thread, and as many as actors' largest count) vs RayRunner with each
    count of 1-thread actors on the same batch. Returns the JSON of results/distributed."""
    from ..distributed import RayRunner

    say = progress or (lambda s: None)
    dog = load_dog()
    g = load_gait(gait)
    batch = search_batch(dog, g, population=population, starts=starts, pushes=pushes, seconds=seconds)
    rows, ref, identical = [], None, True
    for threads in sorted({1, max(actors)}):
        say(f"in-process, {threads} thread(s) ...")
        r = LocalRunner(dog, g, threads=threads)
        try:
            res, warm, wall = _time(r, batch, repeats)
        finally:
            r.close()
        if ref is None:
            ref = res
        identical &= _same(ref, res)
        rows.append(_row("in-process", "local", 1, threads, batch, wall, warm))
    for k in actors:
        say(f"Ray ({address}), {k} actor(s) x 1 thread ...")
        t0 = time.perf_counter()
        rr = RayRunner(dog, g, address=address, workers=k, threads=1)
        start = time.perf_counter() - t0
        try:
            res, warm, wall = _time(rr, batch, repeats)
            over = statistics.median(s.overhead_s for s in rr.stats[1:]) * 1e3
            tiny = CaseBatch.make(np.tile(g.params.default, (k, 1)), seconds=0.01)
            n0 = len(rr.stats)
            for _ in range(tiny_repeats):
                rr.run(tiny)
            tiny_ms = statistics.median(s.overhead_s for s in rr.stats[n0:]) * 1e3
        finally:
            rr.close()
        identical &= _same(ref, res)
        rows.append(_row(f"Ray, {k} actor(s)", "ray", k, 1, batch, wall, warm, start, over, tiny_ms))
    return {
        "benchmark": "distributed",
        "machine": machine_info("cpu"),
        "load_average": list(os.getloadavg()),
        "batch": {
            "gait": g.name,
            "population": population,
            "trials": starts + pushes,
            "cases": len(batch),
            "seconds": batch.seconds,
            "repeats": repeats,
            "tiny_repeats": tiny_repeats,
        },
        "address": address,
        "identical": bool(identical),
        "rows": rows,
    }


def format_report(res: dict, command: str | None = None) -> str:
    """Markdown: machine, batch, the table, whether the results matched."""
    m, b = res["machine"], res["batch"]
    out = []
    if command:
        out += [f"Made by: `{command}`", ""]
    out += [
        f"Machine: {m['cpu']} ({m['cores']} cores), Python {m['python']}, warp {m['warp']}, commit {m['commit']}; "
        f"load average at the start {res['load_average'][0]:.2f} (the machine is shared).",
        "",
        f"Batch: one search evaluation of {b['gait']}: {b['population']} candidates x {b['trials']} trials = "
        f"{b['cases']} cases of {b['seconds']:g} s; median of {b['repeats']} runs after a warm-up. Ray overhead: "
        f"driver wall time less the slowest actor's own, median over the timed batches, and over "
        f"{b['tiny_repeats']} tiny batches (one 0.01-s case per actor).",
        "",
        "| runner | CPU cores | batch [s] | cases/s | dog-s/s | core-s per case | overhead / batch [ms] | "
        "tiny-batch overhead [ms] | start [s] |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in res["rows"]:
        ms = "-" if r["overhead_ms"] is None else f"{r['overhead_ms']:.1f}"
        tiny = "-" if r["tiny_overhead_ms"] is None else f"{r['tiny_overhead_ms']:.1f}"
        start = "-" if r["start_s"] is None else f"{r['start_s']:.1f}"
        out.append(
            f"| {r['runner']} | {r['cores']} | {r['batch_s']:.3f} | {r['cases_per_s']:.1f} | {r['dog_s_per_s']:.0f} | "
            f"{r['core_s_per_case']:.4f} | {ms} | {tiny} | {start} |"
        )
    out += ["", f"Results bit-identical across all runners: {'yes' if res['identical'] else 'NO'}."]
    return "\n".join(out) + "\n"


def write_results(res: dict, out_dir: Path, argv=None) -> list[Path]:
    """results/distributed.json and .md, with the command that made them."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    command = "warpquad " + " ".join(shlex.quote(a) for a in (argv if argv is not None else sys.argv[1:]))
    res = dict(res, command=command)
    return [
        atomic_write_text(out_dir / "distributed.json", json.dumps(res, indent=2) + "\n"),
        atomic_write_text(out_dir / "distributed.md", "# Distributed runs (Ray)\n\n" + format_report(res, command)),
    ]
