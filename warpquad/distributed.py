"""Batches of cases on a Ray cluster: RayRunner, a drop-in for warpquad.cases.LocalRunner.

Each Ray actor holds a LocalRunner of its own (so Warp loads its kernels once per actor,
not once per task) running `threads` CPU threads; the actor asks Ray for that many CPUs.
RayRunner.run splits a batch into contiguous chunks of balanced size, one per actor, and
gathers the results in the chunks' order. A case's result depends on the case alone
(warpquad.cases), so the gathered results are bit-identical to LocalRunner's whatever the
number of actors.

Faults: when an actor dies with its chunk in flight, the chunk is run again on a
surviving actor (or, if none survives, on a replacement), and a replacement is started
in the background for the next batches; the batch's results are those of an undisturbed
run. Every actor checks at start that it runs the same warpquad code, Warp and NumPy as
the driver: different code on one node would break the bit-identity silently.

Ray is optional (the `ray` extra); without it RayRunner raises a WarpquadError saying so.
"""

from __future__ import annotations

import contextlib
import hashlib
import logging
import pickle
import statistics
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from .cases import CaseBatch, CaseResults, LocalRunner
from .control.gait import load_gait
from .errors import WarpquadError
from .morphology import Morphology

MISSING_RAY = '--ray needs Ray (the "ray" extra): pip install "warpquad[ray]"'
START_TIMEOUT_S = 900.0  # actors' start, a first Warp compile on a fresh node included [s]
WARMUP_SECONDS = 0.01  # the simulated horizon of an actor's warm-up case [s]


def import_ray():
    """The ray module, or a WarpquadError naming the missing extra."""
    try:
        import ray
    except ImportError as e:
        raise WarpquadError(MISSING_RAY) from e
    return ray


def code_fingerprint() -> str:
    """A hash of the warpquad package's Python sources: driver and actors must agree on
    it, or the same case could give different numbers on different nodes."""
    root = Path(__file__).resolve().parent
    h = hashlib.sha256()
    for p in sorted(root.rglob("*.py")):
        h.update(p.relative_to(root).as_posix().encode())
        h.update(p.read_bytes())
    return h.hexdigest()[:16]


def environment() -> dict:
    """What must be the same on the driver and every actor (code, Warp, NumPy)."""
    import warp

    from . import __version__

    return {
        "warpquad": __version__,
        "code": code_fingerprint(),
        "warp": warp.__version__,
        "numpy": np.__version__,
    }


def split(n: int, parts: int) -> list[tuple[int, int]]:
    """Contiguous [start, stop) ranges covering range(n), at most `parts` of them, sizes
    differing by at most one (larger first); no empty range."""
    parts = max(1, min(parts, n))
    base, extra = divmod(n, parts)
    out, a = [], 0
    for k in range(parts):
        b = a + base + (1 if k < extra else 0)
        out.append((a, b))
        a = b
    return out


def _empty_results() -> CaseResults:
    return CaseResults(np.zeros(0, bool), np.zeros(0), np.zeros(0), None, np.zeros(0), 0.0)


class CaseActor:
    """The body of a Ray actor: LocalRunners (one per gait) of one dog, in one process."""

    def __init__(self, dog: Morphology, threads: int, device: str):
        import warp as wp

        wp.config.log_level = logging.WARNING  # no init banner in the driver's log
        self.dog = dog
        self.threads = threads
        self.device = device
        self._runners: dict[str, LocalRunner] = {}

    def _runner(self, token: str, gait) -> LocalRunner:
        if token not in self._runners:
            self._runners[token] = LocalRunner(self.dog, gait, threads=self.threads, device=self.device)
        return self._runners[token]

    def ready(self, token: str, gait) -> dict:
        """Load the kernels (one one-case batch of WARMUP_SECONDS) and say who we are."""
        import os
        import socket

        from .bench.machine import cpu_model

        r = self._runner(token, gait)
        r.run(CaseBatch.make(r.gait.params.default, seconds=WARMUP_SECONDS))
        return {"pid": os.getpid(), "host": socket.gethostname(), "cpu": cpu_model(), **environment()}

    def run(self, token: str, gait, batch: CaseBatch) -> tuple[CaseResults, float]:
        """Run one chunk of a batch: its results (their wall_s: this actor's wall time on
        it) and the CPU time this process spent on it [s] (all its threads)."""
        c0 = time.process_time()
        res = self._runner(token, gait).run(batch)
        return res, time.process_time() - c0

    def close(self):
        """Stop the worker threads."""
        for r in self._runners.values():
            r.close()
        self._runners.clear()


@dataclass
class BatchStats:
    """Where one batch's time went (s).

    Attributes:
        cases, chunks: the batch's size and how many actors ran it.
        driver_s: the driver's wall time from the call to the gathered results.
        actor_max_s, actor_mean_s: the longest and the mean of the actors' own wall time
            on their chunk (LocalRunner.run).
        actor_cpu_s: the CPU time the actors' processes spent on their chunks, summed (on
            a machine shared with other work, wall time exceeds it).
        overhead_s: driver_s - actor_max_s: splitting, serializing, sending, scheduling,
            receiving and gathering, i.e. what Ray adds on the critical path.
        submit_s: of which the driver spent splitting the batch and sending the chunks
            (serial in the driver: it grows with the number of chunks).
        gather_s: of which the driver spent concatenating the parts.
        retries: chunks run again after their actor died.
    """

    cases: int
    chunks: int
    driver_s: float
    actor_max_s: float
    actor_mean_s: float
    actor_cpu_s: float
    overhead_s: float
    submit_s: float
    gather_s: float
    retries: int


class _Pool:
    """The actors, their starts and replacements, and the Ray connection if we made it."""

    def __init__(self, dog, gait, token, *, address, workers, threads, device, max_restarts, start_timeout_s):
        ray = import_ray()
        self.ray = ray
        self.closed = False
        self.workers, self.threads, self.device = workers, threads, device
        self.start_timeout_s = start_timeout_s
        self.max_restarts = max_restarts
        self.restarts = 0
        self.owns_ray = False
        self.env = environment()
        if not ray.is_initialized():
            kw = dict(include_dashboard=False, logging_level=logging.WARNING, log_to_driver=False)
            try:
                if address == "local":  # a new cluster, even if one is running here already
                    ray.init(address="local", num_cpus=workers * threads, **kw)
                else:
                    ray.init(address=address, **kw)
            except (ConnectionError, RuntimeError, ValueError) as e:
                raise WarpquadError(f"--ray {address}: cannot start or reach the cluster: {e}") from e
            self.owns_ray = True
        try:
            have = ray.cluster_resources().get("CPU", 0.0)
            if have < workers * threads:  # fail now rather than wait for actors that cannot be placed
                raise WarpquadError(
                    f"--ray {address}: the cluster has {have:g} CPUs; {workers} actors x {threads} threads need "
                    f"{workers * threads} (add nodes, or lower --ray-workers / --ray-threads)"
                )
            gpu = device.startswith("cuda")
            # Ray gives each actor its own GPU as its only visible one: it is cuda:0 there
            self.actor_cls = ray.remote(num_cpus=threads, num_gpus=1 if gpu else 0, max_restarts=0)(CaseActor)
            self.actor_device = "cuda:0" if gpu else device
            self.dog_ref = ray.put(dog)
            self.warm = (token, ray.put(gait))  # what an actor warms up with
            self.live: list = []
            self.infos: list[dict] = []  # every actor admitted, replacements included
            self.starting: dict = {}  # ready ref -> actor being started
            for _ in range(workers):
                self._start()
            self._await(self.start_timeout_s, every=True)
        except BaseException:
            self.close()
            raise

    def _start(self):
        a = self.actor_cls.remote(self.dog_ref, self.threads, self.actor_device)
        self.starting[a.ready.remote(*self.warm)] = a

    def _check(self, info: dict):
        bad = {k: (info.get(k), v) for k, v in self.env.items() if info.get(k) != v}
        if bad:
            raise WarpquadError(
                f"Ray actor on {info.get('host')}: not the driver's software (actor, driver): {bad}; install the "
                "same warpquad, warp and numpy on every node (results must be bit-identical)"
            )

    def _admit(self, refs):
        for ref in refs:
            a = self.starting.pop(ref)
            try:
                info = self.ray.get(ref)
            except self.ray.exceptions.RayActorError:
                self._replace(None)  # died while starting: try another, within the restart budget
                continue
            self._check(info)
            self.live.append(a)
            self.infos.append(info)

    def _await(self, timeout: float, *, every: bool = False):
        """Admit started actors: those ready now (timeout 0), or wait up to timeout for
        every start (every) or the first one."""
        deadline = time.monotonic() + timeout
        while self.starting:
            left = max(0.0, deadline - time.monotonic())
            want = len(self.starting) if every else 1
            done, _ = self.ray.wait(list(self.starting), num_returns=want, timeout=left)
            self._admit(done)
            if timeout == 0 or (not every and self.live) or left == 0:
                break
        if every and self.starting:
            raise WarpquadError(
                f"Ray: {len(self.starting)} of {self.workers} actors not started after {timeout:.0f} s "
                f"(each needs {self.threads} CPUs; the cluster has {self.ray.cluster_resources().get('CPU', 0):g})"
            )

    def _replace(self, dead):
        if dead is not None:
            if dead not in self.live:
                return  # already replaced (two of its chunks failed)
            self.live.remove(dead)
            with contextlib.suppress(Exception):  # already gone: nothing to free
                self.ray.kill(dead)
        if self.restarts < self.max_restarts:
            self.restarts += 1
            self._start()

    def admit_ready(self):
        """Replacements that have finished starting join the pool."""
        if self.starting:
            self._await(0.0)

    def lost(self, actor):
        """An actor died: drop it and start a replacement (within the restart budget)."""
        self._replace(actor)

    def pick(self, load: dict):
        """The live actor with the fewest chunks in flight (load: actor id -> chunks);
        with none alive, wait for a replacement."""
        self.admit_ready()
        if not self.live:
            if not self.starting:
                raise WarpquadError(f"Ray: every actor died ({self.restarts} restarted); giving up")
            self._await(self.start_timeout_s)
            if not self.live:
                raise WarpquadError(f"Ray: no actor alive, and none restarted within {self.start_timeout_s:.0f} s")
        return min(self.live, key=lambda a: load.get(id(a), 0))

    def close(self):
        for a in getattr(self, "live", []) + list(getattr(self, "starting", {}).values()):
            with contextlib.suppress(Exception):  # already gone
                self.ray.kill(a)
        self.live, self.starting = [], {}
        if self.owns_ray and self.ray.is_initialized():
            self.ray.shutdown()
        self.owns_ray = False
        self.closed = True


def _token(gait) -> str:
    return hashlib.sha256(pickle.dumps(gait)).hexdigest()[:16]


class RayRunner:
    """Runs CaseBatches on Ray actors, with LocalRunner's interface (run, close) and its
    results, bit for bit.

    Args:
        dog: the Morphology (sent to every actor).
        gait: gait name, file or Gait (sent as a Gait: nodes need no scene files).
        address: "local" starts a local cluster of workers x threads CPUs (stopped by
            close); anything else is ray.init's address of a running cluster ("auto",
            "host:6379"). Already connected (ray.init called before): that cluster.
        workers: actors; threads: CPU threads of each (its num_cpus).
        device: Warp device of the actors ("cpu"; "cuda" gives each actor a GPU).
        max_retries: how often one chunk may be re-run after its actor died.
        max_restarts: replacement actors started over the runner's life.
        start_timeout_s: how long the actors may take to start [s].

    Attributes:
        stats: a BatchStats per batch run (overhead() summarises them); for_gait's
            runners add theirs to the same list.
        after_submit: None or callback(actors) right after a batch's chunks went out
            (tests kill an actor there, with its chunk in flight).
    """

    def __init__(
        self,
        dog: Morphology,
        gait,
        *,
        address: str = "local",
        workers: int = 2,
        threads: int = 1,
        device: str = "cpu",
        max_retries: int = 3,
        max_restarts: int | None = None,
        start_timeout_s: float = START_TIMEOUT_S,
    ):
        if workers < 1 or threads < 1:
            raise WarpquadError("RayRunner: workers and threads must be >= 1")
        self.dog = dog
        self.gait = load_gait(gait)
        self.max_retries = max_retries
        self._owner = True
        self._closed = False
        self._pool = None
        self._gait_ref = None
        self.stats: list[BatchStats] = []
        self.after_submit = None
        restarts = 2 * workers if max_restarts is None else max_restarts
        self._token = _token(self.gait)
        self._pool = _Pool(
            dog,
            self.gait,
            self._token,
            address=address,
            workers=workers,
            threads=threads,
            device=device,
            max_restarts=restarts,
            start_timeout_s=start_timeout_s,
        )
        self._gait_ref = self._pool.warm[1]

    @property
    def workers(self) -> int:
        """Actors alive now (0 once closed)."""
        return 0 if self._closed or self._pool.closed else len(self._pool.live)

    @property
    def actors(self) -> list[dict]:
        """Every actor started so far (replacements too): pid, host, CPU model, versions.
        Warp compiles CPU kernels for each node's own CPU (-march=native): bit-identity
        across actors holds where they share a CPU type."""
        return list(self._pool.infos)

    @property
    def restarts(self) -> int:
        """Replacement actors started so far (shared by for_gait's runners)."""
        return self._pool.restarts

    def for_gait(self, gait) -> RayRunner:
        """A runner of another gait on the same actors (close it when done; that leaves
        the actors to this runner)."""
        view = object.__new__(RayRunner)
        view.dog, view.gait, view.max_retries = self.dog, load_gait(gait), self.max_retries
        view._owner, view._pool, view.stats, view.after_submit = False, self._pool, self.stats, None
        view._closed = False
        view._token = _token(view.gait)
        view._gait_ref = self._pool.ray.put(view.gait)
        return view

    def run(self, batch: CaseBatch) -> CaseResults:
        """Simulate every case of the batch on the actors; the results in case order."""
        if self._closed or self._pool.closed:
            raise WarpquadError("RayRunner: run after close")
        n = len(batch)
        if n == 0:
            return _empty_results()
        ray, pool = self._pool.ray, self._pool
        t0 = time.perf_counter()
        pool.admit_ready()
        if not pool.live:
            pool.pick({})
        bounds = split(n, len(pool.live))
        chunks = [batch.take(slice(a, b)) for a, b in bounds]
        pending: dict = {}  # result ref -> (chunk index, actor)
        load: dict = {}

        def submit(i, actor):
            pending[actor.run.remote(self._token, self._gait_ref, chunks[i])] = (i, actor)
            load[id(actor)] = load.get(id(actor), 0) + 1

        for i, actor in enumerate(pool.live[: len(chunks)]):
            submit(i, actor)
        t_sent = time.perf_counter()
        if self.after_submit is not None:
            self.after_submit([a for _, a in pending.values()])
        parts: list = [None] * len(chunks)
        cpu: list = [0.0] * len(chunks)
        tries = [0] * len(chunks)
        retries = 0
        while pending:
            (ref,), _ = ray.wait(list(pending), num_returns=1)
            i, actor = pending.pop(ref)
            load[id(actor)] -= 1
            try:
                parts[i], cpu[i] = ray.get(ref)
            except ray.exceptions.RayTaskError as e:  # the actor's code raised: not a fault of the cluster
                if isinstance(e.cause, WarpquadError):
                    raise e.cause from e  # its one-line message, not the remote traceback
                raise
            except (ray.exceptions.RayActorError, ray.exceptions.WorkerCrashedError) as e:
                tries[i] += 1
                retries += 1
                if tries[i] > self.max_retries:
                    raise WarpquadError(
                        f"Ray: cases {bounds[i][0]}-{bounds[i][1] - 1} failed on {tries[i]} actors; last: "
                        f"{type(e).__name__}"
                    ) from e
                pool.lost(actor)
                submit(i, pool.pick(load))
        t_got = time.perf_counter()
        res = CaseResults.concat(parts)
        driver = time.perf_counter() - t0
        walls = [p.wall_s for p in parts]
        self.stats.append(
            BatchStats(
                cases=n,
                chunks=len(chunks),
                driver_s=driver,
                actor_max_s=max(walls),
                actor_mean_s=float(np.mean(walls)),
                actor_cpu_s=float(sum(cpu)),
                overhead_s=driver - max(walls),
                submit_s=t_sent - t0,
                gather_s=t0 + driver - t_got,
                retries=retries,
            )
        )
        return res

    def overhead(self) -> dict:
        """The batches' overhead (BatchStats.overhead_s) in ms: median, mean, max, and
        the share of the driver's time it took."""
        if not self.stats:
            return {"batches": 0}
        o = [s.overhead_s for s in self.stats]
        return {
            "batches": len(o),
            "median_ms": 1e3 * statistics.median(o),
            "mean_ms": 1e3 * statistics.fmean(o),
            "max_ms": 1e3 * max(o),
            "share": sum(o) / max(sum(s.driver_s for s in self.stats), 1e-12),
            "retries": sum(s.retries for s in self.stats),
            "last": asdict(self.stats[-1]),
        }

    def close(self):
        """Stop the actors (and the local cluster if this runner started it); a
        for_gait runner releases nothing. stats, actors and restarts stay readable."""
        if not self._closed and self._owner:
            self._pool.close()
        self._closed = True
