"""Work units, the long-lived worker processes that run them, supervisors and executors.

A :class:`Unit` is one line of a run's journal (``docs/runs.md``): a ``solve`` unit (one
instance, solver and settings: ``repeats`` cold solves, then as many warm-started ones), a
``truth`` unit (one ``margin:clarabel`` solve at ``default``) or a ``tracking`` unit (one
profile × sample time × law). :func:`plan` turns a suite and the command line's narrowing
into units.

A :class:`Supervisor` owns one worker: a fresh interpreter (``python -c``, threads pinned
to 1 by :func:`gfobench.benchmarks.environment.worker_env`) talking over a socket pair. The
worker warms each solver up once, untimed, on :data:`WARMUP_INSTANCES`, then announces every
solve
before starting it; the supervisor kills it when a solve passes its time limit (+
:data:`GRACE_S`) or notices that it died (a segfault), turns the solve into a ``timeout``
or ``failed`` row, and starts a fresh worker for the next unit. Executors only place
supervisors: ``-j 1`` one in this thread, ``-j N`` N in joblib threads pulling from one
queue, Dask one per task, each task a batch of units.
"""

from __future__ import annotations

import contextlib
import fnmatch
import os
import queue
import signal
import socket
import subprocess
import sys
import threading
import time
import traceback
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from multiprocessing.connection import Connection
from pathlib import Path

import numpy as np

from gfobench.problems import Grasp

from . import suites as S
from .environment import worker_env

#: the two-disk hand: tracking units run on it
TWODISK = "twodisk-rest"
#: the instances every solver is warmed up on (untimed) before its first timed solve of a
#: worker, those it supports: hard, soft and infeasible, so that the JIT compiles every
#: kernel path here and not inside a timed solve (a worker killed while compiling never
#: writes numba's cache)
WARMUP_INSTANCES = ("twodisk-rest", "twodisk-soft", "twodisk-rest-lr2")
#: seconds allowed for a worker's start-up (imports) and for one warm-up solve
START_LIMIT_S = 120.0
WARMUP_LIMIT_S = 120.0
#: seconds past a solve's time limit before its worker is killed
GRACE_S = 2.0
#: the ground-truth solver and its settings (DESIGN.md)
TRUTH_SOLVER = "margin:clarabel"
TRUTH_SETTINGS = "default"
#: Dask batches: about this many per Dask thread, at most :data:`DASK_BATCH_MAX` units each
DASK_BATCHES_PER_THREAD = 4
DASK_BATCH_MAX = 25
#: seconds to wait for a Dask scheduler
DASK_CONNECT_S = 10


class PlanError(ValueError):
    """Bad options: one line per fault in ``faults``."""

    def __init__(self, faults: list[str]):
        super().__init__("\n".join(faults))
        self.faults = faults


class WorkerStartError(RuntimeError):
    """A worker process could not start (its imports failed)."""


class Interrupted(Exception):
    """The run was stopped (Ctrl-C) while a supervisor waited on its worker."""


# -- units ------------------------------------------------------------------------------


@dataclass(frozen=True)
class Unit:
    """One work unit.

    Attributes
    ----------
    key : the journal key (``docs/runs.md``); kind : ``solve``, ``truth`` or ``tracking``.
    instance : the instance's name (``twodisk-rest`` for tracking units). Workers build
        it themselves (a grasp that crossed a pipe would hold writeable arrays, a different
        numba specialization from the one warmed up, compiled inside the timed solve).
    solver, settings, repeats, warm : what a solve or truth unit runs.
    profile, dt, law : what a tracking unit runs (dt in s).
    time_limit : per solve (tracking: for the whole unit) [s].
    meta : the row columns fixed by the plan (instance, family, sections, …).
    """

    key: str
    kind: str
    instance: str
    solver: str = ""
    settings: str = TRUTH_SETTINGS
    repeats: int = 1
    warm: bool = False
    profile: str = ""
    dt: float = 0.0
    law: str = ""
    time_limit: float = 10.0
    meta: dict = field(default_factory=dict)

    def schedule(self) -> list[tuple[int, bool]]:
        """(repeat, warm) of each solve, in order: the cold ones, then the warm ones."""
        cold = [(r, False) for r in range(self.repeats)]
        return cold + [(r, True) for r in range(self.repeats)] if self.warm else cold


def solve_key(instance: str, solver: str, settings: str) -> str:
    return f"solve|{instance}|{solver}|{settings}"


def truth_key(instance: str) -> str:
    return f"truth|{instance}"


def tracking_key(profile: str, dt: float, law: str) -> str:
    return f"tracking|{profile}|{dt:g}|{law}"


@dataclass(frozen=True)
class Request:
    """What ``gfobench run`` was asked for (None: the suite's own choice)."""

    suite: str
    solvers: tuple[str, ...] | None = None
    instances: tuple[str, ...] | None = None
    family: str | None = None
    settings: tuple[str, ...] | None = None
    repeats: int | None = None
    time_limit: float | None = None

    def options(self) -> dict:
        """The options a resumed run must repeat (``run.json`` ``options``)."""
        return {"suite": self.suite,
                "solvers": None if self.solvers is None else list(self.solvers),
                "instances": None if self.instances is None else list(self.instances),
                "family": self.family,
                "settings": None if self.settings is None else list(self.settings),
                "repeats": self.repeats, "time_limit_s": self.time_limit}


@dataclass(frozen=True)
class Plan:
    """The units of a run, the (instance, solver) pairs not run, the solvers' versions."""

    units: list[Unit]
    unsupported: list[tuple[str, str]]
    solvers: dict[str, str | None]
    time_limit: float
    notes: list[str]


def resolve_solvers(patterns: Sequence[str]) -> tuple[list[str], list[str]]:
    """Installed solver ids matching ids or shell patterns, in registry order; faults."""
    from gfobench.solvers import REGISTRY, available
    from gfobench.solvers.registry import installed

    chosen, faults = [], []
    for pattern in patterns:
        matches = [s for s in REGISTRY if fnmatch.fnmatchcase(s, pattern)]
        found = [s for s in matches if installed(s)]
        if not matches:
            faults.append(f"--solvers: {pattern!r}: no such solver; known: {', '.join(REGISTRY)}")
        elif not found:
            faults.append(f"--solvers: {pattern!r}: not installed; installed: "
                          f"{', '.join(available())}")
        chosen += [s for s in found if s not in chosen]
    return [s for s in REGISTRY if s in chosen], faults


def _sections(suite: S.Suite, request: Request) -> list[tuple[S.Section, list[str]]]:
    """The suite's sections with their instance names, after ``--instances``."""
    sections = [(section, S.instance_names(section)) for section in suite.sections]
    if request.instances is None:
        return sections
    wanted = list(dict.fromkeys(request.instances))
    kept = [(section, [n for n in names if n in wanted]) for section, names in sections]
    held = {n for _, names in kept for n in names}
    extra = [n for n in wanted if n not in held]
    if extra:
        kept.append((S.Section("agreement", tuple(extra)), extra))
    return [(section, names) for section, names in kept if names]


def instance_meta(name: str, grasp: Grasp) -> dict:
    """The row columns of an instance: hash, family, base, size, models, ratio, label."""
    from gfobench.problems import families

    from . import load_ratio

    member = load_ratio.member(name) if load_ratio.is_member_name(name) else None
    base = member.base if member else name
    return {
        "instance": name, "instance_hash": grasp.content_hash,
        "family": (families.parse_member_name(base)[0] if families.is_member_name(base)
                   else "builtin"),
        "base": base, "n_contacts": grasp.n_contacts,
        "models": ";".join(sorted(grasp.model_names)),
        "ratio": member.ratio if member else None,
        "label": member.label if member else None,
        "label_source": "construction" if member else None,
    }


def _build(names: Sequence[str], faults: list[str]) -> dict[str, Grasp]:
    from . import load_ratio

    grasps = {}
    for name in names:
        try:
            grasps[name] = load_ratio.build(name)
        except (KeyError, ValueError) as error:
            message = error.args[0] if error.args else str(error)
            faults.append(f"instance {name!r}: {message}")
    return grasps


def _option_faults(request: Request) -> list[str]:
    from gfobench.solvers import PROFILES

    faults = [f"--settings: {s!r}: must be one of {', '.join(PROFILES)}"
              for s in request.settings or () if s not in PROFILES]
    if request.repeats is not None and request.repeats < 1:
        faults.append(f"--repeats: must be ≥ 1 (got {request.repeats})")
    if request.time_limit is not None and not request.time_limit > 0:
        faults.append(f"--time-limit: must be > 0 s (got {request.time_limit})")
    families = {"builtin", *S.RANDOM_FAMILIES}
    if request.family is not None and request.family not in families:
        faults.append(f"--family: {request.family!r}: must be one of "
                      f"{', '.join(sorted(families))}")
    return faults


def _solve_work(sections, grasps: dict[str, Grasp], chosen: list[str] | None,
                solvers: dict, request: Request) -> tuple[dict[str, dict], list]:
    """Solve units as {key: instance, solver, settings, repeats, warm} (sections merged:
    the most repeats, warm if any section is) and the unsupported (instance, solver)."""
    work: dict[str, dict] = {}
    unsupported: list[tuple[str, str]] = []
    for section, names in sections:
        ids = chosen if chosen is not None else [
            s for s in (section.solvers or solvers) if s in solvers]
        for name in names:
            for solver_id in ids:
                if not solvers[solver_id].supports(grasps[name]):
                    if (name, solver_id) not in unsupported:
                        unsupported.append((name, solver_id))
                    continue
                for settings in request.settings or section.settings:
                    entry = work.setdefault(solve_key(name, solver_id, settings), {
                        "instance": name, "solver": solver_id, "settings": settings,
                        "repeats": 0, "warm": False})
                    entry["repeats"] = max(entry["repeats"], request.repeats or section.repeats)
                    entry["warm"] = entry["warm"] or section.warm
    return work, unsupported


def plan(suite: S.Suite, request: Request, run_id: str) -> Plan:
    """The units of ``suite`` narrowed or widened by ``request`` (PlanError on bad options):
    tracking units first, then truth units, then solve units, largest instances first."""
    from gfobench.solvers import REGISTRY, available, get
    from gfobench.solvers.registry import installed, solver_class

    faults = _option_faults(request)
    chosen = None
    if request.solvers is not None:
        chosen, solver_faults = resolve_solvers(request.solvers)
        faults += solver_faults
    sections = _sections(suite, request)
    names = list(dict.fromkeys(n for _, ns in sections for n in ns))
    grasps = _build([*names, TWODISK], faults)
    if faults:
        raise PlanError(faults)
    time_limit = request.time_limit or suite.time_limit
    meta = {name: {"run_id": run_id, **instance_meta(name, grasps[name])} for name in names}
    if request.family is not None:
        sections = [(sec, [n for n in ns if meta[n]["family"] == request.family])
                    for sec, ns in sections]
    in_sections: dict[str, list[str]] = {}
    for section, ns in sections:
        for name in ns:
            if section.name not in in_sections.setdefault(name, []):
                in_sections[name].append(section.name)
    for name, joined in in_sections.items():
        meta[name]["sections"] = ";".join(joined)
    solvers = {s: get(s) for s in (chosen if chosen is not None else available())}
    work, unsupported = _solve_work(sections, grasps, chosen, solvers, request)
    units: list[Unit] = []
    if suite.tracking is not None and request.instances is None and request.family is None:
        tracking_meta = {"run_id": run_id, **instance_meta(TWODISK, grasps[TWODISK])}
        units += [Unit(tracking_key(p, dt, law), "tracking", TWODISK, profile=p, dt=dt,
                       law=law, time_limit=suite.tracking_time_limit, meta=tracking_meta)
                  for p in suite.tracking.profiles for dt in suite.tracking.dts
                  for law in suite.tracking.laws]
    notes: list[str] = []
    truth_names = [n for n in in_sections if meta[n]["label_source"] is None]
    if truth_names and not installed(TRUTH_SOLVER):
        notes.append(f"{TRUTH_SOLVER} is not installed: instances without a load ratio "
                     "have no ground truth")
    elif truth_names:
        limit = max(time_limit, suite.time_limit)
        units += [Unit(truth_key(n), "truth", n, TRUTH_SOLVER, TRUTH_SETTINGS,
                       time_limit=limit,
                       meta={**meta[n], **_solver_meta(TRUTH_SOLVER),
                             "settings": TRUTH_SETTINGS, "time_limit_s": limit})
                  for n in truth_names]
    solves = [Unit(key, "solve", e["instance"], e["solver"], e["settings"],
                   e["repeats"], e["warm"], time_limit=time_limit,
                   meta={**meta[e["instance"]], **_solver_meta(e["solver"]),
                         "settings": e["settings"], "time_limit_s": time_limit})
              for key, e in work.items()]
    solves.sort(key=lambda u: -u.meta["n_contacts"])
    used = [*solvers, *([TRUTH_SOLVER] if any(u.kind == "truth" for u in units) else [])]
    versions = {s: solver_class(s).backend_version(**REGISTRY[s][2]) for s in used}
    return Plan(units + solves, unsupported, versions, time_limit, notes)


def _solver_meta(solver_id: str) -> dict:
    formulation, backend = solver_id.split(":", 1)
    return {"solver": solver_id, "formulation": formulation, "backend": backend}


# -- the worker process -----------------------------------------------------------------


def _die_with_parent(parent_pid: int) -> None:
    """Ask Linux to SIGKILL this process when its parent goes (no orphaned hung solves)."""
    with contextlib.suppress(OSError, AttributeError):
        import ctypes

        ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGKILL))  # PR_SET_PDEATHSIG
    if os.getppid() != parent_pid:
        os._exit(0)


@dataclass
class _WorkerState:
    warmed: set[str] = field(default_factory=set)
    solvers: dict = field(default_factory=dict)
    grasps: dict[str, Grasp] = field(default_factory=dict)

    def grasp(self, unit: Unit) -> Grasp:
        """The unit's instance, built here once (its hash checked against the plan's)."""
        from .load_ratio import build

        name = unit.instance
        if name not in self.grasps:
            self.grasps[name] = build(name)
        if self.grasps[name].content_hash != unit.meta["instance_hash"]:
            raise RuntimeError(f"{name} built differently in the worker than in the plan")
        return self.grasps[name]


def solve_row(grasp: Grasp, result, settings: str, repeat: int, warm: bool) -> dict:
    """The measured columns of one solve's results row, judged by the checker."""
    from gfobench.problems.check import check

    from .store import finite_or_none

    report = check(grasp, result.forces, result.certificate, tol=settings)
    has_forces = result.forces is not None
    message = result.info.get("message") or result.info.get("raw_status") or ""
    return {
        "repeat": repeat, "warm": warm, "status": result.status,
        "objective": finite_or_none(result.objective),
        "iterations": finite_or_none(result.iterations),
        "setup_time_s": finite_or_none(result.setup_time_s),
        "solve_time_s": finite_or_none(result.solve_time_s),
        "barrier_cost": finite_or_none(report.barrier_cost) if has_forces else None,
        "min_margin": finite_or_none(report.min_margin) if has_forces else None,
        "equilibrium_residual": (finite_or_none(report.equilibrium_residual)
                                 if has_forces else None),
        "check_passed": bool(report.passed) if has_forces else False,
        "certificate_given": result.certificate is not None,
        "certificate_verified": bool(report.certificate_verified),
        "message": str(message)[:300],
    }


def warm_up(solver, settings: str, time_limit: float | None = None) -> None:
    """Solve :data:`WARMUP_INSTANCES` (those ``solver`` supports) once, untimed, and judge
    them with the checker, so that imports, caches and every JIT path of the solver and
    of the checker are warm before anything is timed."""
    from .load_ratio import build

    for grasp in filter(solver.supports, map(build, WARMUP_INSTANCES)):
        solve_row(grasp, solver.solve(grasp, settings, time_limit=time_limit), settings, 0,
                  False)


def _run_solve(unit: Unit, conn: Connection, state: _WorkerState) -> None:
    from gfobench.solvers import get

    grasp = state.grasp(unit)
    if unit.solver not in state.solvers:
        state.solvers[unit.solver] = get(unit.solver)
    solver = state.solvers[unit.solver]
    if unit.solver not in state.warmed:
        conn.send(("begin", f"warm-up of {unit.solver}", WARMUP_LIMIT_S))
        warm_up(solver, unit.settings, unit.time_limit)
        state.warmed.add(unit.solver)
    first = None
    schedule = unit.schedule()
    for index, (repeat, warm) in enumerate(schedule):
        conn.send(("begin", f"solve {index + 1} of {len(schedule)}", unit.time_limit))
        result = solver.solve(grasp, unit.settings, warm_start=first if warm else None,
                              time_limit=unit.time_limit)
        forces = None
        if first is None:
            first = result
            forces = None if result.forces is None else grasp.contact_forces(result.forces)
        conn.send(("row", solve_row(grasp, result, unit.settings, repeat, warm), forces))
    conn.send(("done", None))


def contact_quantities(grasp: Grasp, forces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Normal force n_i·p_i and magnitude ‖p_i‖ of every contact at every sample.

    Parameters
    ----------
    forces : (T, len(t)) t at T samples [N, N·m] (NaN rows allowed).

    Returns
    -------
    normal, norm : (T, n) [N].
    """
    from gfobench.problems.contacts import FRICTIONLESS

    T = forces.shape[0]
    normal, norm = np.empty((T, grasp.n_contacts)), np.empty((T, grasp.n_contacts))
    for i in range(grasp.n_contacts):
        o = grasp.offsets[i]
        if grasp.models[i] == FRICTIONLESS:
            p = forces[:, o : o + 1] * grasp.normals[i][None, :]
        else:
            p = forces[:, o : o + 3]
        normal[:, i] = p @ grasp.normals[i]
        norm[:, i] = np.linalg.norm(p, axis=1)
    return normal, norm


def tracking_series(unit: Unit, grasp: Grasp, times: np.ndarray, wrenches: np.ndarray,
                    tracked, exact_forces: np.ndarray) -> dict:
    """The compact ``series`` of a tracking unit's journal record (``docs/runs.md``): what
    is the same on every row once, each per-sample column once, each per-contact column
    sample-major (T·n values); :func:`gfobench.benchmarks.store.series_frame` expands it
    into the long-form ``tracking`` table."""
    from .store import finite_floats

    normal, norm = contact_quantities(grasp, np.asarray(tracked.forces, dtype=float))
    exact_normal, exact_norm = contact_quantities(grasp, exact_forces)
    samples = {
        "time": times, **{f"wrench_{k}": wrenches[:, k] for k in range(6)},
        "grad_norm": tracked.grad_norm, "update_time_s": tracked.update_time_s,
        "zeta": np.full(len(times), np.nan) if tracked.zeta is None else tracked.zeta,
        "squeeze": normal.mean(axis=1), "exact_squeeze": exact_normal.mean(axis=1),
    }
    per_contact = {"normal_force": normal, "force_norm": norm,
                   "exact_normal_force": exact_normal, "exact_force_norm": exact_norm}
    return {"instance": unit.meta["instance"], "profile": unit.profile, "dt": unit.dt,
            "law": unit.law, "contacts": grasp.n_contacts,
            "samples": {name: finite_floats(v) for name, v in samples.items()},
            "per_contact": {name: finite_floats(v) for name, v in per_contact.items()}}


def _run_tracking(unit: Unit, conn: Connection, state: _WorkerState) -> None:
    from gfobench.problems.instances import disturbance_profile
    from gfobench.solvers.batch import solve_batch
    from gfobench.solvers.tracking import track

    grasp = state.grasp(unit)
    if "tracking" not in state.warmed:
        conn.send(("begin", "warm-up of tracking", WARMUP_LIMIT_S))
        for profile in S.PROFILES:  # onsets and releases: every path of both laws
            times, wrenches = disturbance_profile(profile, S.PAPER_DT)
            for law in S.LAWS:
                track(grasp, times, wrenches, law=law)
        solve_batch([grasp.with_wrench(w) for w in wrenches], TRUTH_SETTINGS)
        state.warmed.add("tracking")
    times, wrenches = disturbance_profile(unit.profile, unit.dt)
    conn.send(("begin", "tracking", unit.time_limit))
    tracked = track(grasp, times, wrenches, law=unit.law)
    exact = solve_batch([grasp.with_wrench(w) for w in wrenches], TRUTH_SETTINGS)
    exact_forces = np.array([np.full(grasp.size, np.nan) if f is None else f
                             for f in exact.forces], dtype=float)
    conn.send(("done", tracking_series(unit, grasp, times, wrenches, tracked, exact_forces)))


def worker_main() -> None:
    """Entry point of a worker process: ``argv`` = socket fd, parent pid."""
    fd, parent_pid = int(sys.argv[1]), int(sys.argv[2])
    _die_with_parent(parent_pid)
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the supervisor's to handle
    conn = Connection(fd)
    import gfobench.solvers  # noqa: F401  (imports before "ready": untimed)

    from . import load_ratio  # noqa: F401

    conn.send(("ready", os.getpid()))
    state = _WorkerState()
    while True:
        try:
            message = conn.recv()
        except (EOFError, OSError):
            return
        if message[0] == "stop":
            return
        unit = message[1]
        try:
            (_run_tracking if unit.kind == "tracking" else _run_solve)(unit, conn, state)
        except Exception as error:  # a bug outside the backend: the unit fails, not the run
            traceback.print_exc()  # into the run's workers.log
            conn.send(("error", f"runner error: {type(error).__name__}: {error}"))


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
                 "from gfobench.benchmarks.runner import worker_main; worker_main()",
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
                rows.append({
                    "repeat": repeat, "warm": warm, "status": status, "objective": None,
                    "iterations": None, "setup_time_s": None, "solve_time_s": None,
                    "barrier_cost": None, "min_margin": None, "equilibrium_residual": None,
                    "check_passed": False, "certificate_given": False,
                    "certificate_verified": False,
                    "message": why if index == 0 else f"not run: {why}",
                })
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


def execute(units: Sequence[Unit], executor: Executor, on_record: Callable[[dict], None],
            log: Path | None = None) -> None:
    """Run ``units`` under ``executor``, calling ``on_record`` (from any thread) per unit.

    Ctrl-C stops handing out units and kills the workers of the units in flight.
    """
    if executor.kind == "dask":
        _dask(units, executor, on_record)
    else:
        _serial_or_joblib(units, executor, on_record, log)
