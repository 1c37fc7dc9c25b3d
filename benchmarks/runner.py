"""Supervisors, which run units in long-lived worker processes, and executors.

A :class:`Supervisor` owns one worker (:mod:`gfobench.benchmarks.worker`): a fresh
interpreter talking over a socket pair, which announces every solve before starting it.
The supervisor kills it when a solve passes its time limit (+ :data:`GRACE_S`) or notices
that it died (a segfault), turns the solve into a ``timeout`` or ``failed`` row, and starts
a fresh worker for the next unit. Executors only place supervisors: ``-j 1`` one in this
thread, ``-j N`` N in joblib threads pulling from one queue, Dask one per task, each task a
batch of units. The units come from :func:`gfobench.benchmarks.plan.plan`.
"""

from __future__ import annotations

import contextlib
import json
import os
import queue
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from multiprocessing.connection import Connection
from pathlib import Path
from typing import IO

from .environment import worker_env
from .plan import PlanError, Unit
from .rows import ResultRow
from .worker import WARMUP_LIMIT_S, compile_kernels, compile_targets

#: seconds allowed for a worker's start-up (imports)
START_LIMIT_S = 120.0
#: seconds past a solve's time limit before its worker is killed
GRACE_S = 2.0
#: Dask batches: about this many per Dask thread, at most :data:`DASK_BATCH_MAX` units each
DASK_BATCHES_PER_THREAD = 4
DASK_BATCH_MAX = 25
#: seconds to wait for a Dask scheduler
DASK_CONNECT_S = 10


class WorkerStartError(RuntimeError):
    """A worker process could not start (its imports failed)."""


class Interrupted(Exception):
    """The run was stopped (Ctrl-C) while a supervisor waited on its worker."""


# -- the supervisor ---------------------------------------------------------------------


def _describe_exit(code: int | None) -> str:
    if code is not None and code < 0:
        with contextlib.suppress(ValueError):
            return f"killed by {signal.Signals(-code).name}"
    return f"exit code {code}"


class Supervisor:
    """Runs units one at a time in one long-lived worker, replacing it when it hangs or dies.

    Parameters
    ----------
    slot : this supervisor's name (the ``worker`` column is ``<slot>:<pid>``).
    parallel : how many supervisors run at the same time (the ``parallel`` column).
    log : a file for the workers' stdout and stderr (None: discarded).
    stop : when set, the unit in flight is abandoned (its worker killed) and
        :class:`Interrupted` is raised.
    """

    #: seconds between checks of ``stop`` while waiting on the worker
    POLL_S = 0.25

    def __init__(self, slot: str, parallel: int, log: Path | None = None,
                 stop: threading.Event | None = None):
        self.slot, self.parallel, self.log = slot, parallel, log
        self.stop = stop or threading.Event()
        self._proc: subprocess.Popen | None = None
        self._conn: Connection | None = None
        self._pid = 0
        self._broken: dict[str, str] = {}

    def __enter__(self) -> Supervisor:
        return self

    def __exit__(self, kind, *exc) -> None:
        if kind is None:
            self.close()
        else:
            self._kill()

    def _start(self) -> None:
        ours, theirs = socket.socketpair()
        with contextlib.ExitStack() as stack:
            out = (stack.enter_context(open(self.log, "ab")) if self.log is not None
                   else subprocess.DEVNULL)
            self._proc = subprocess.Popen(
                [sys.executable, "-c",
                 "from gfobench.benchmarks.worker import worker_main; worker_main()",
                 str(theirs.fileno()), str(os.getpid())],
                pass_fds=(theirs.fileno(),), env=worker_env(), stdin=subprocess.DEVNULL,
                stdout=out, stderr=out)
        theirs.close()
        self._conn = Connection(ours.detach())
        if not self._conn.poll(START_LIMIT_S):
            self._kill()
            raise WorkerStartError(f"a worker did not start within {START_LIMIT_S:g} s")
        try:
            _, self._pid = self._conn.recv()
        except (EOFError, OSError):
            code = self._reap()
            where = f"; see {self.log}" if self.log else ""
            raise WorkerStartError(
                f"a worker failed to start ({_describe_exit(code)}){where}") from None

    def _reap(self) -> int | None:
        code = self._proc.wait() if self._proc else None
        if self._conn is not None:
            self._conn.close()
        self._proc = self._conn = None
        return code

    def _kill(self) -> None:
        if self._proc is not None:
            with contextlib.suppress(ProcessLookupError):
                self._proc.kill()
        self._reap()

    def close(self) -> None:
        """Stop the worker (politely, then by force)."""
        if self._proc is None:
            return
        with contextlib.suppress(OSError):
            self._conn.send(("stop",))
        try:
            self._proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            self._proc.kill()
        self._reap()

    def run(self, unit: Unit) -> dict:
        """Run one unit; its journal record (timeouts and crashes included)."""
        if unit.kind != "tracking" and unit.solver in self._broken:
            return self._record(unit, [], None, None, "failed",
                                f"not run: {self._broken[unit.solver]}")
        if self._proc is None:
            self._start()
        self._conn.send(("unit", unit))
        rows, forces, phase, limit = [], None, "start-up", WARMUP_LIMIT_S
        deadline = time.monotonic() + limit
        while True:
            left = deadline - time.monotonic()
            if not self._conn.poll(max(0.0, min(left, self.POLL_S))):
                if self.stop.is_set():
                    self._kill()
                    raise Interrupted(unit.key)
                if left > self.POLL_S:
                    continue
                self._kill()
                return self._failure(unit, rows, forces, phase, "timeout",
                                     f"killed: {phase} passed its time limit ({limit:g} s)")
            try:
                message = self._conn.recv()
            except (EOFError, OSError):
                why = f"worker died during {phase} ({_describe_exit(self._reap())})"
                return self._failure(unit, rows, forces, phase, "failed", why)
            if message[0] == "begin":
                phase, limit = message[1], message[2]
                deadline = time.monotonic() + limit + GRACE_S
            elif message[0] == "row":
                rows.append(message[1])
                forces = message[2] if message[2] is not None else forces
            elif message[0] == "done":
                return self._record(unit, rows, forces, message[1], None, "")
            else:
                return self._record(unit, rows, forces, None, "failed", message[1])

    def _failure(self, unit: Unit, rows, forces, phase: str, status: str, why: str) -> dict:
        if phase.startswith("warm-up") and unit.kind != "tracking":
            self._broken[unit.solver] = f"{why} (warm-up of {unit.solver})"
        return self._record(unit, rows, forces, None, status, why)

    def _record(self, unit: Unit, rows: list[dict], forces, series, status: str | None,
                why: str) -> dict:
        """The journal record; with ``status``, the solves not finished get rows too."""
        pid = self._pid
        if status is not None and unit.kind != "tracking":
            for index, (repeat, warm) in enumerate(unit.schedule()[len(rows):]):
                rows.append(ResultRow.not_run(repeat, warm, status,
                                              why if index == 0 else f"not run: {why}").to_dict())
        common = {**unit.meta, "unit": unit.key, "worker": f"{self.slot}:{pid}",
                  "parallel": self.parallel}
        return {"unit": unit.key, "kind": unit.kind,
                "rows": [{**common, **row} for row in rows], "forces": forces,
                "series": series, "error": why if status is not None else None}


# -- executors --------------------------------------------------------------------------


@dataclass(frozen=True)
class Executor:
    """How supervisors are placed: ``serial`` (-j 1), ``joblib`` (-j N) or ``dask``."""

    kind: str
    workers: int = 1
    address: str | None = None

    def describe(self) -> dict:
        return {"kind": self.kind, "workers": self.workers, "address": self.address}


def _serial_or_joblib(units: Sequence[Unit], executor: Executor, on_record: Callable,
                      log: Path | None) -> None:
    stop = threading.Event()
    pending: queue.SimpleQueue[Unit] = queue.SimpleQueue()
    for unit in units:
        pending.put(unit)

    def loop(slot: int) -> None:
        with Supervisor(str(slot), executor.workers, log, stop) as supervisor:
            while not stop.is_set():
                try:
                    unit = pending.get_nowait()
                except queue.Empty:
                    return
                try:
                    record = supervisor.run(unit)
                except Interrupted:
                    return
                on_record(record)

    if executor.workers == 1:
        loop(0)
        return
    from joblib import Parallel, delayed

    errors: list[BaseException] = []

    def parallel() -> None:
        try:
            Parallel(n_jobs=executor.workers, backend="threading")(
                delayed(loop)(slot) for slot in range(executor.workers))
        except BaseException as error:  # re-raised in the calling thread
            errors.append(error)

    thread = threading.Thread(target=parallel, name="gfobench-supervisors")
    thread.start()
    try:
        while thread.is_alive():
            thread.join(0.2)
    except KeyboardInterrupt:
        stop.set()
        thread.join()
        raise
    if errors:
        raise errors[0]


def run_batch(units: Sequence[Unit], parallel: int) -> list[dict]:
    """A Dask task: run ``units`` through a supervisor on this Dask worker."""
    from distributed import get_worker

    compile_kernels(compile_targets(units))
    with Supervisor(f"dask-{get_worker().name}", parallel) as supervisor:
        return [supervisor.run(unit) for unit in units]


def _dask(units: Sequence[Unit], executor: Executor, on_record: Callable) -> None:
    from distributed import Client, LocalCluster, as_completed

    with contextlib.ExitStack() as stack:
        if executor.address.startswith("local:"):
            cluster = stack.enter_context(LocalCluster(
                n_workers=executor.workers, threads_per_worker=1, processes=True,
                host="127.0.0.1", dashboard_address=None))
            client = stack.enter_context(Client(cluster))
        else:
            client = stack.enter_context(Client(executor.address, timeout=DASK_CONNECT_S))
        per_batch = -(-len(units) // (DASK_BATCHES_PER_THREAD * executor.workers))
        size = min(DASK_BATCH_MAX, max(1, per_batch))
        batches = [list(units[i : i + size]) for i in range(0, len(units), size)]
        futures = [client.submit(run_batch, batch, executor.workers, pure=False)
                   for batch in batches]
        for future in as_completed(futures):
            for record in future.result():
                on_record(record)


def dask_parallel(address: str) -> int:
    """The number of Dask threads of the scheduler at ``address``."""
    from distributed import Client

    try:
        with Client(address, timeout=DASK_CONNECT_S) as client:
            workers = client.scheduler_info()["workers"].values()
            return max(1, sum(w["nthreads"] for w in workers))
    except (OSError, TimeoutError, ValueError) as error:
        raise PlanError([f"--dask: {address!r}: cannot connect ({error})"]) from None


def parse_executor(jobs: int, dask: str | None) -> Executor:
    """The executor of ``-j N`` / ``--dask ADDRESS|local:N`` (PlanError on bad values)."""
    if jobs < 1:
        raise PlanError([f"-j: must be ≥ 1 (got {jobs})"])
    if dask is None:
        return Executor("serial" if jobs == 1 else "joblib", jobs)
    if dask.startswith("local:"):
        count = dask.split(":", 1)[1]
        if not count.isdigit() or int(count) < 1:
            raise PlanError([f"--dask: {dask!r}: local:N needs N ≥ 1"])
        return Executor("dask", int(count), dask)
    return Executor("dask", dask_parallel(dask), dask)


def compile_groups(targets: Sequence[tuple[str, str]], cpus: int) -> list[list]:
    """The compile processes' shares of ``targets`` (:func:`compile_targets`'s order): one
    target each, the last process taking those left when there are fewer CPUs than
    targets. The targets share kernels (``barrier:newton``'s box test runs phase I, the
    tracker's batch runs the whole procedure), so a process compiles what another also
    compiles; measured with empty caches on 2 cores (docs/runs.md), ``barrier:newton`` |
    ``barrier:newton-phase1`` + tracking took 219 s beside 315 s for the three in one
    process, and ``barrier:newton`` + ``barrier:newton-phase1`` | tracking 259 s."""
    count = max(1, min(cpus, len(targets)))
    return [[target] for target in targets[:count - 1]] + [list(targets[count - 1:])]


def compile_ahead(units: Sequence[Unit], executor: Executor,
                  on_start: Callable[[], None] | None = None) -> list[str]:
    """Compile the kernels of ``units`` (:func:`gfobench.benchmarks.worker.compile_targets`)
    before any worker starts (:func:`compile_in_processes`); the solver ids (and
    ``tracking``) warmed up, none when no unit needs compiled kernels. ``on_start`` is
    called first when there is something to compile. Under Dask nothing here: each Dask
    worker compiles for its own machine in :func:`run_batch`."""
    targets = [] if executor.kind == "dask" else compile_targets(units)
    if targets:
        if on_start is not None:
            on_start()
        compile_in_processes(targets)
    return [spec for spec, _ in targets]


def compile_in_processes(targets: Sequence[tuple[str, str]]) -> None:
    """Warm up ``targets`` (:func:`compile_targets`'s pairs) in processes of their own
    (:func:`compile_groups`, one per CPU whatever ``-j``: nothing is timed yet) with the
    workers' environment and no time limit: numba compiles their kernels there or loads
    them from its disk cache. numba writes each cache file whole (a temporary file, then a
    rename), so the processes share one cache.

    Raises RuntimeError (the last line of stderr of the first process that failed) when a
    process fails. The processes end with this one: killed on a failure or Ctrl-C, and by
    the kernel when this process is terminated (``kill``; :func:`worker.compile_main`)."""
    command = [sys.executable, "-c", "from gfobench.benchmarks.worker import compile_main; "
               "compile_main()"]
    started: list[tuple[subprocess.Popen, IO[str]]] = []
    with contextlib.ExitStack() as stack:
        try:
            for group in compile_groups(targets, os.cpu_count() or 1):
                stderr = stack.enter_context(tempfile.TemporaryFile("w+"))
                started.append((subprocess.Popen(
                    [*command, json.dumps(group), str(os.getpid())], env=worker_env(),
                    stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=stderr,
                    text=True), stderr))
            for process, stderr in started:
                if process.wait() != 0:
                    stderr.seek(0)
                    lines = stderr.read().strip().splitlines()
                    raise RuntimeError(lines[-1] if lines
                                       else _describe_exit(process.returncode))
        finally:  # a failure or Ctrl-C leaves no compile process behind
            for process, _ in started:
                if process.poll() is None:
                    process.kill()
                    process.wait()


def execute(units: Sequence[Unit], executor: Executor, on_record: Callable[[dict], None],
            log: Path | None = None) -> None:
    """Run ``units`` under ``executor``, calling ``on_record`` (from any thread) per unit.

    Ctrl-C stops handing out units and kills the workers of the units in flight.
    """
    if executor.kind == "dask":
        _dask(units, executor, on_record)
    else:
        _serial_or_joblib(units, executor, on_record, log)
