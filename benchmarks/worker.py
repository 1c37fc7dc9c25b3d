"""The worker process: a fresh interpreter that runs units for one supervisor.

:class:`gfobench.benchmarks.runner.Supervisor` starts it (``python -c``, threads pinned to
1 by :func:`gfobench.benchmarks.environment.worker_env`) with one end of a socket pair.
The protocol: the worker sends ``("ready", pid)`` once imported; for each
``("unit", Unit)`` it receives it warms each solver up once, untimed, on
:data:`WARMUP_INSTANCES`, announces every phase before starting it (``("begin", what,
time limit [s])``), sends each solve's results row (``("row", row, forces)``) and ends the
unit with ``("done", series)`` or ``("error", why)``; ``("stop",)`` ends the process.
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import traceback
from collections.abc import Sequence
from dataclasses import dataclass, field
from multiprocessing.connection import Connection

import numpy as np

from gfobench.problems import Grasp

from . import suites
from .plan import TRACKING_INSTANCE, TRUTH_SETTINGS, Unit
from .rows import ResultRow

#: the instances every solver is warmed up on (untimed) before its first timed solve of a
#: worker, those it supports: hard, soft and infeasible, so that the JIT compiles every
#: kernel path here and not inside a timed solve (a worker killed while compiling never
#: writes numba's cache)
WARMUP_INSTANCES = ("twodisk-rest", "twodisk-soft", "twodisk-rest-lr2")
#: seconds allowed for one warm-up (and, in the supervisor, for a unit's start)
WARMUP_LIMIT_S = 120.0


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
    grasps: dict[str, Grasp] = field(default_factory=dict)

    def grasp(self, unit: Unit) -> Grasp:
        """The unit's instance, built here once from its name or, for a user instance,
        from its document (its hash checked against the plan's)."""
        from gfobench.problems.instances import build

        from .datasets import rebuild

        name = unit.instance
        if name not in self.grasps:
            self.grasps[name] = (build(name) if unit.document is None
                                 else rebuild(unit.document, unit.file))
        if self.grasps[name].content_hash != unit.meta["instance_hash"]:
            raise RuntimeError(f"{name} built differently in the worker than in the plan")
        return self.grasps[name]


def solve_row(grasp: Grasp, result, settings: str, repeat: int, warm: bool) -> dict:
    """The measured columns of one solve's results row, judged by the checker."""
    from gfobench.problems.check import check

    report = check(grasp, result.forces, result.certificate, tol=settings)
    return ResultRow.from_result(grasp, result, report, repeat, warm).to_dict()


def warm_up(solver, settings: str, time_limit: float | None = None) -> None:
    """Solve :data:`WARMUP_INSTANCES` (those ``solver`` supports) once, untimed, and judge
    them with the checker, so that imports, caches and every JIT path of the solver and
    of the checker are warm before anything is timed."""
    from gfobench.problems.instances import build

    for grasp in filter(solver.supports, map(build, WARMUP_INSTANCES)):
        solve_row(grasp, solver.solve(grasp, settings, time_limit=time_limit), settings, 0,
                  False)


def warm_up_tracking(grasp: Grasp) -> None:
    """Track ``grasp`` with both laws over every load profile at 50 ms, and solve the last
    profile's wrenches as a batch, untimed: every path of both laws (onsets and releases)
    and of the exact batch is compiled or loaded before a tracking unit is timed."""
    from gfobench.problems.instances import load_profile
    from gfobench.solvers.newton.batch import solve_batch
    from gfobench.solvers.newton.tracking import track

    for profile in suites.LOAD_PROFILES:
        times, wrenches = load_profile(profile, suites.PAPER_DT)
        for law in suites.LAWS:
            track(grasp, times, wrenches, law=law)
    solve_batch([grasp.with_wrench(w) for w in wrenches], TRUTH_SETTINGS)


def compile_targets(units: Sequence[Unit]) -> list[tuple[str, str]]:
    """What :func:`compile_kernels` warms up for ``units``: (solver spec, settings) of each
    installed solver whose kernels are compiled (:attr:`Solver.compiled`), with the first
    settings a unit gives it, then ``("tracking", "")`` when a unit tracks."""
    from gfobench.solvers.registry import installed, solver_class

    from .references import METHODS

    settings: dict[str, str] = {}
    for unit in units:
        if unit.kind != "tracking":
            for spec in METHODS[unit.solver] if unit.kind == "reference" else [unit.solver]:
                settings.setdefault(spec, unit.settings)
    targets = [(spec, setting) for spec, setting in settings.items()
               if installed(spec) and solver_class(spec).compiled]
    if any(unit.kind == "tracking" for unit in units):
        targets.append(("tracking", ""))
    return targets


def compile_kernels(targets: Sequence[tuple[str, str]]) -> None:
    """Warm up, in this process and with no time limit, the solvers and the tracker of
    :func:`compile_targets`: numba compiles their kernels here, or loads them from its disk
    cache, so that each worker's own warm-up only loads them and stays within
    :data:`WARMUP_LIMIT_S` on a cold cache (a source's first run compiles minutes of
    kernels on one core)."""
    from gfobench.problems.instances import build
    from gfobench.solvers import get

    for spec, settings in targets:
        if spec == "tracking":
            warm_up_tracking(build(TRACKING_INSTANCE))
        else:
            warm_up(get(spec), settings)


def compile_main() -> None:
    """Entry point of the runner's compile process: ``argv`` = the JSON list of
    :func:`compile_targets`, parent pid. It ends with its parent, however that ends
    (``kill``, SIGTERM, SIGKILL), as a worker does."""
    import json

    targets, parent_pid = json.loads(sys.argv[1]), int(sys.argv[2])
    _die_with_parent(parent_pid)
    compile_kernels(targets)


def _run_solve(unit: Unit, conn: Connection, state: _WorkerState) -> None:
    from gfobench.solvers import get

    grasp = state.grasp(unit)
    if unit.solver not in state.warmed:
        conn.send(("begin", f"warm-up of {unit.solver}", WARMUP_LIMIT_S))
        warm_up(get(unit.solver), unit.settings, unit.time_limit)
        state.warmed.add(unit.solver)
    first = first_solver = None
    schedule = unit.schedule()
    for index, (repeat, warm) in enumerate(schedule):
        conn.send(("begin", f"solve {index + 1} of {len(schedule)}", unit.time_limit))
        # a cold solve starts from nothing: a fresh solver instance, which builds its model
        # (no model cached by earlier solves or units); a warm one re-solves the first cold
        # solve's cached model, warm-started from its result
        solver = first_solver if warm else get(unit.solver)
        result = solver.solve(grasp, unit.settings, warm_start=first if warm else None,
                              time_limit=unit.time_limit)
        forces = None
        if first is None:
            first, first_solver = result, solver
            forces = None if result.forces is None else grasp.contact_forces(result.forces)
        conn.send(("row", solve_row(grasp, result, unit.settings, repeat, warm), forces))
    conn.send(("done", None))


def _run_reference(unit: Unit, conn: Connection, state: _WorkerState) -> None:
    from gfobench.solvers import get
    from gfobench.solvers.registry import installed

    from .references import METHODS, reference

    grasp = state.grasp(unit)
    for method in METHODS[unit.solver]:
        if installed(method) and method not in state.warmed:
            conn.send(("begin", f"warm-up of {method}", WARMUP_LIMIT_S))
            warm_up(get(method), unit.settings, unit.time_limit)
            state.warmed.add(method)
    conn.send(("begin", f"reference of {unit.solver}", 4 * unit.time_limit))
    conn.send(("row", reference(grasp, unit.solver, unit.time_limit), None))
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
    from gfobench.problems.instances import load_profile
    from gfobench.solvers.newton.batch import solve_batch
    from gfobench.solvers.newton.tracking import track

    grasp = state.grasp(unit)
    if "tracking" not in state.warmed:
        conn.send(("begin", "warm-up of tracking", WARMUP_LIMIT_S))
        warm_up_tracking(grasp)
        state.warmed.add("tracking")
    times, wrenches = load_profile(unit.profile, unit.dt)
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
    from gfobench.problems import load_ratio  # noqa: F401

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
            run = {"tracking": _run_tracking, "reference": _run_reference}.get(unit.kind,
                                                                             _run_solve)
            run(unit, conn, state)
        except Exception as error:  # a bug outside the backend: the unit fails, not the run
            traceback.print_exc()  # into the run's workers.log
            conn.send(("error", f"runner error: {type(error).__name__}: {error}"))
