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
import logging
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


class _Timed:
    """One runner under test and its timings [s]."""

    def __init__(self, label, runner, actors, threads, start_s=None):
        self.label, self.runner, self.actors, self.threads, self.start_s = label, runner, actors, threads, start_s
        self.walls: list[float] = []
        self.cpus: list[float] = []  # CPU time of the processes that simulated [s]
        self.warm = self.res = None

    def once(self, batch):
        t0, c0 = time.perf_counter(), time.process_time()
        res = self.runner.run(batch)
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        if hasattr(self.runner, "stats"):  # Ray: the actors' CPU time, not the driver's
            cpu = self.runner.stats[-1].actor_cpu_s
        if self.res is None:
            self.res, self.warm = res, wall
        else:
            self.walls.append(wall)
            self.cpus.append(cpu)
        return res

    def row(self, batch, tiny_ms=None) -> dict:
        cases, wall = len(batch), statistics.median(self.walls)
        st = getattr(self.runner, "stats", [])[1 : 1 + len(self.walls)]  # a RayRunner's, warm-up left out
        med = (lambda f: 1e3 * statistics.median(f(s) for s in st)) if st else (lambda f: None)
        return {
            "runner": self.label,
            "actors": self.actors,
            "threads": self.threads,
            "cores": self.actors * self.threads,
            "cases": cases,
            "start_s": self.start_s,
            "warmup_s": self.warm,
            "batch_s": wall,
            "batch_s_min": min(self.walls),
            "batch_s_max": max(self.walls),
            "cases_per_s": cases / wall,
            "dog_s_per_s": cases * batch.seconds / wall,
            "core_s_per_case": wall * self.actors * self.threads / cases,
            "cpu_s_per_case": statistics.median(self.cpus) / cases,
            "overhead_ms": med(lambda s: s.overhead_s),
            "actor_max_ms": med(lambda s: s.actor_max_s),
            "actor_mean_ms": med(lambda s: s.actor_mean_s),
            "tiny_overhead_ms": tiny_ms,
        }


def run(
    *,
    gait: str = "trot",
    population: int = 16,
    starts: int = 2,
    pushes: int = 2,
    seconds: float = 4.0,
    repeats: int = 5,
    tiny_repeats: int = 20,
    actors=(1, 2),
    scan=(1, 2, 4, 8),
    address: str = "local",
    progress=None,
) -> dict:
    """In-process (1 thread, and as many as the largest actor count) vs RayRunner with
    each count of 1-thread actors, on the same batch. All runners stay up and take turns,
    batch after batch, so that a load that drifts (a shared machine) weighs on each
    alike. Then the tiny batch's overhead for each actor count of `scan` (more actors
    than cores is fine: a tiny batch barely computes). Returns the JSON of
    results/distributed."""
    from ..distributed import RayRunner, import_ray

    say = progress or (lambda s: None)
    ray = import_ray()
    dog = load_dog()
    g = load_gait(gait)
    batch = search_batch(dog, g, population=population, starts=starts, pushes=pushes, seconds=seconds)
    own = address == "local" and not ray.is_initialized()
    if own:  # one local cluster for every actor count (RayRunner then uses it)
        cpus = max(sum(actors), max(scan, default=1))
        ray.init(
            address="local", num_cpus=cpus, include_dashboard=False, logging_level=logging.WARNING, log_to_driver=False
        )
    timed: list[_Timed] = []
    load0 = os.getloadavg()[0]
    try:
        for threads in sorted({1, max(actors)}):
            timed.append(_Timed("in-process", LocalRunner(dog, g, threads=threads), 1, threads))
        for k in actors:
            say(f"starting {k} Ray actor(s) ...")
            t0 = time.perf_counter()
            rr = RayRunner(dog, g, address=address, workers=k, threads=1)
            timed.append(_Timed(f"Ray, {k} actor{'s' if k > 1 else ''}", rr, k, 1, time.perf_counter() - t0))
        for rep in range(repeats + 1):
            say(f"batch {rep} of {repeats} (0: warm-up), {len(timed)} runners ...")
            for t in timed:
                t.once(batch)
        identical = all(_same(timed[0].res, t.res) for t in timed)
        rows = []
        for t in timed:
            tiny_ms = None
            if isinstance(t.runner, RayRunner):
                tiny = CaseBatch.make(np.tile(g.params.default, (t.actors, 1)), seconds=0.01)
                n0 = len(t.runner.stats)
                for _ in range(tiny_repeats):
                    t.runner.run(tiny)
                tiny_ms = 1e3 * statistics.median(s.overhead_s for s in t.runner.stats[n0:])
            rows.append(t.row(batch, tiny_ms))
        for t in timed:
            t.runner.close()
        timed = []
        overhead = [_tiny_overhead(dog, g, k, address, tiny_repeats, say) for k in scan]
        say("the search driver's own work per iteration ...")
        driver = [_driver_work(dog, g, pop) for pop in (32, 128)]
    finally:
        for t in timed:
            t.runner.close()
        if own:
            ray.shutdown()
    return {
        "benchmark": "distributed",
        "machine": machine_info("cpu"),
        "load_average": [load0, os.getloadavg()[0]],  # 1-min load at the start and the end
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
        "ray": ray.__version__,
        "identical": bool(identical),
        "rows": rows,
        "overhead_by_actors": overhead,
        "driver_work": driver,
    }


class _TimedLocal(LocalRunner):
    """A LocalRunner that keeps the wall time of each batch [s]."""

    def __init__(self, *a, **kw):
        super().__init__(*a, **kw)
        self.spent: list[float] = []

    def run(self, batch):
        t0 = time.perf_counter()
        res = super().run(batch)
        self.spent.append(time.perf_counter() - t0)
        return res


def _driver_work(dog, g, population: int, iterations: int = 12) -> dict:
    """What a greedy search does per iteration besides running its batch [ms]: draw the
    candidates, build the batch, score, checkpoint (best.toml, history.json,
    checkpoint.json). 8 trials of 0.3 s keep the simulation short; the driver's work does
    not depend on the horizon."""
    import tempfile

    from ..search import SearchConfig, optimize

    trials = TrialConfig(starts=4, pushes=4, seconds=0.3, speed_window=0.1, settle=0.1)
    cfg = SearchConfig(gait=g.name, iterations=iterations, population=population, seed=0, trials=trials)
    r = _TimedLocal(dog, g, threads=1)
    with tempfile.TemporaryDirectory() as tmp:
        res = optimize(dog, cfg, out_dir=tmp, runner=r)
    ends = [h["seconds"] for h in res["history"]]
    per_it = np.diff(ends)  # iteration k's whole time, its checkpoint included (the first has no start)
    driver = per_it - np.array(r.spent[2:])  # spent[0]: the start point; spent[1]: the first iteration
    return {
        "population": population,
        "cases": population * trials.starts + population * trials.pushes,
        "driver_ms_median": 1e3 * float(np.median(driver)),
        "driver_ms_max": 1e3 * float(np.max(driver)),
    }


def _tiny_overhead(dog, g, k: int, address: str, repeats: int, say) -> dict:
    """Ray's overhead on a batch of one 0.01-s case per actor, k actors [ms]."""
    from ..distributed import RayRunner

    say(f"overhead of a tiny batch on {k} actor(s) ...")
    rr = RayRunner(dog, g, address=address, workers=k, threads=1)
    try:
        tiny = CaseBatch.make(np.tile(g.params.default, (k, 1)), seconds=0.01)
        rr.run(tiny)  # warm-up: the arrays for this chunk size
        for _ in range(repeats):
            rr.run(tiny)
    finally:
        rr.close()
    st = rr.stats[1:]
    med = lambda f: 1e3 * statistics.median(f(s) for s in st)
    return {
        "actors": k,
        "overhead_ms": med(lambda s: s.overhead_s),
        "submit_ms": med(lambda s: s.submit_s),
        "gather_ms": med(lambda s: s.gather_s),
        "driver_ms": med(lambda s: s.driver_s),
    }


def format_report(res: dict, command: str | None = None) -> str:
    """Markdown: machine, batch, the table, whether the results matched."""
    m, b = res["machine"], res["batch"]
    out = []
    if command:
        out += [f"Made by: `{command}`", ""]
    out += [
        f"Machine: {m['cpu']} ({m['cores']} cores), Python {m['python']}, warp {m['warp']}, Ray {res['ray']}, "
        f"commit {m['commit']}; 1-min load average {res['load_average'][0]:.2f} at the start, "
        f"{res['load_average'][1]:.2f} at the end (the machine is shared: other work ran meanwhile).",
        "",
        f"Batch: one search evaluation of {b['gait']}: {b['population']} candidates x {b['trials']} trials = "
        f"{b['cases']} cases of {b['seconds']:g} s. Every runner ran it once to warm up, then the runners took "
        f"turns, {b['repeats']} batches each; the table gives the median (and the range). Ray overhead per batch: "
        "the driver's wall time less the slowest actor's own time on its chunk (split, serialize, send, schedule, "
        f"receive, gather), median over the timed batches and over {b['tiny_repeats']} tiny batches (one 0.01-s "
        "case per actor). CPU per case: the CPU time of the simulating processes (in-process: this one; Ray: the "
        "actors) per case; on a machine shared with other work it is the cost a free core would have, where the "
        "wall time is not.",
        "",
        "| runner | CPU cores | batch [s] (range) | cases/s | dog-s/s | wall x cores per case [s] | CPU per case [s] "
        "| slowest / mean actor [s] | overhead / batch [ms] | tiny-batch overhead [ms] | start [s] |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in res["rows"]:
        fmt = lambda v, f: "-" if v is None else format(v, f)
        actor = "-" if r["actor_max_ms"] is None else f"{r['actor_max_ms'] / 1e3:.3f} / {r['actor_mean_ms'] / 1e3:.3f}"
        out.append(
            f"| {r['runner']} | {r['cores']} | {r['batch_s']:.3f} ({r['batch_s_min']:.3f}-{r['batch_s_max']:.3f}) "
            f"| {r['cases_per_s']:.1f} | {r['dog_s_per_s']:.0f} | {r['core_s_per_case']:.4f} | "
            f"{r['cpu_s_per_case']:.4f} | {actor} "
            f"| {fmt(r['overhead_ms'], '.1f')} | {fmt(r['tiny_overhead_ms'], '.1f')} | {fmt(r['start_s'], '.1f')} |"
        )
    out += ["", f"Results bit-identical across all runners: {'yes' if res['identical'] else 'NO'}."]
    scan = res.get("overhead_by_actors") or []
    if scan:
        out += [
            "",
            f"Overhead of a tiny batch (one 0.01-s case per actor) against the number of 1-thread actors, median of "
            f"{b['tiny_repeats']} (more actors than cores: an upper bound, they share the 2 cores with the driver):",
            "",
            "| actors | overhead / batch [ms] | of which split + send [ms] | gather [ms] | driver wall [ms] |",
            "| --- | --- | --- | --- | --- |",
        ]
        out += [
            f"| {o['actors']} | {o['overhead_ms']:.1f} | {o['submit_ms']:.2f} | {o['gather_ms']:.2f} | "
            f"{o['driver_ms']:.1f} |"
            for o in scan
        ]
    for d in res.get("driver_work") or []:
        out.append(
            f"\nThe search driver's own work per iteration (candidates, batch, scores, checkpoint; population "
            f"{d['population']}, {d['cases']} cases): {d['driver_ms_median']:.1f} ms median, "
            f"{d['driver_ms_max']:.1f} ms max."
        )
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
