"""``pyramid-lp``: the margin problem with every friction cone an m-facet pyramid, as an LP.

``max s  s.t.  Gr t + wr = 0,  σ̃_r(t) + s ≤ 0`` over x = (t, s), with the rows σ̃ of
:mod:`gfobench.solvers.pyramid` (``inner`` by default, or ``outer``; m = 4, 8, 16) and the
reduced equilibrium rows of :attr:`gfobench.problems.Grasp.equilibrium`. The LP is always
feasible once w ∈ range(G) (s is free) and bounded (fmin and fmax rows bound s).

Backends, each through its own API: ``highs`` (highspy, HiGHS's default LP algorithm) and
``clarabel`` (Clarabel's interior point on the zero and non-negative cones).

Statuses: s* > 0 ``optimal`` (forces t; with ``inner`` they satisfy the exact cones with
margin ≥ s*), s* ≤ 0 ``infeasible`` (about the pyramids only; objective s*; with ``outer`` the
LP's multipliers are an exact certificate, :func:`pyramid.certificate`), a wrench outside
range(G) ``infeasible`` with objective None and the certificate (u_out, 0), the time limit
``timeout``, anything else (Clarabel's "almost solved" included) ``failed``.

Warm start (``highs``): the solver keeps the last model of each grasp structure; a warm
solve of the same structure changes only the equilibrium right-hand side and restarts the
simplex from the previous basis. Clarabel has no warm start.
"""

from __future__ import annotations

import os
import sys
import time
from dataclasses import dataclass
from importlib.metadata import PackageNotFoundError, version

import numpy as np
import scipy.sparse as sp

from gfobench.problems import Grasp

from . import backend_settings
from .backends import CLARABEL, HIGHS
from .base import Result, Solver
from .common import outside_range, structure_key
from .options import Option
from .pyramid import FACETS, VARIANTS, PyramidRows, certificate, pyramid_rows

_highs_banner_shown = False


@dataclass
class LPSolution:
    """What a backend returned for the margin LP.

    Attributes
    ----------
    status : ``solved``, ``timeout`` or ``failed``;  raw_status : the backend's own status.
    x : (len(t) + 1,) the point (t, s) or None;  y : (rank,) equilibrium multipliers;
    z : (rows,) multipliers ≥ 0 of the pyramid rows (Clarabel's sign convention).
    iterations : backend iterations;  setup_time_s : building the backend's model [s];
    solve_time_s : the backend's own solve time [s].
    """

    status: str
    raw_status: str
    x: np.ndarray | None = None
    y: np.ndarray | None = None
    z: np.ndarray | None = None
    iterations: int | None = None
    setup_time_s: float = 0.0
    solve_time_s: float = 0.0


def quiet_highs_banner() -> None:
    """Keep HiGHS's banner off stdout. HiGHS prints it on the first construction of a
    ``Highs`` object in a process, whatever its options; this makes that construction with
    file descriptor 1 pointed at /dev/null, so machine-readable output (``solve --json``)
    stays clean. Call it before anything (qpsolvers included) constructs one."""
    global _highs_banner_shown
    if _highs_banner_shown:
        return
    import highspy

    sys.stdout.flush()
    saved = os.dup(1)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 1)
            highspy.Highs()
    finally:
        os.dup2(saved, 1)
        os.close(saved)
    _highs_banner_shown = True


def new_highs():
    """A silent ``highspy.Highs`` (no banner, ``output_flag`` off)."""
    import highspy

    quiet_highs_banner()
    highs = highspy.Highs()
    highs.setOptionValue("output_flag", False)
    return highs


def pyramid_lp_highs(grasp: Grasp, rows: PyramidRows, A: sp.csc_matrix, cost: np.ndarray):
    """A silent HiGHS model of min costᵀx over free x s.t. the grasp's reduced equilibrium
    rows (the first ``rank`` rows of ``A``: Gr t = −wr) and the pyramid rows after them
    (C t + … ≤ −g); ``A`` (rank + rows, len(x)) CSC, ``cost`` (len(x),)."""
    import highspy

    wr = grasp.equilibrium.wr
    inf = highspy.kHighsInf
    lp = highspy.HighsLp()
    lp.num_col_, lp.num_row_ = A.shape[1], A.shape[0]
    lp.col_cost_ = cost
    lp.col_lower_ = np.full(A.shape[1], -inf)
    lp.col_upper_ = np.full(A.shape[1], inf)
    lp.row_lower_ = np.concatenate([-wr, np.full(rows.n_rows, -inf)])
    lp.row_upper_ = np.concatenate([-wr, -rows.g])
    lp.a_matrix_.format_ = highspy.MatrixFormat.kColwise
    lp.a_matrix_.start_ = A.indptr
    lp.a_matrix_.index_ = A.indices
    lp.a_matrix_.value_ = A.data
    lp.a_matrix_.num_row_, lp.a_matrix_.num_col_ = A.shape
    highs = new_highs()
    highs.passModel(lp)
    return highs


def margin_matrix(grasp: Grasp, rows: PyramidRows) -> sp.csc_matrix:
    """The LP's constraint matrix over x = (t, s): ``[[Gr, 0], [C, 1]]``, CSC."""
    Gr = grasp.equilibrium.Gr
    ones = sp.csr_matrix(np.ones((rows.n_rows, 1)))
    return sp.bmat(
        [[sp.csr_matrix(Gr), sp.csr_matrix((Gr.shape[0], 1))], [rows.C, ones]], format="csc"
    )


def highs_margin(
    grasp: Grasp,
    rows: PyramidRows,
    settings: str,
    time_limit: float | None,
    highs=None,
    native: dict | None = None,
) -> tuple[LPSolution, object]:
    """Solve the margin LP with HiGHS (``native``: HiGHS options by its own names).

    ``highs`` is a model built by an earlier call on a grasp of the same structure (same G
    and rows): only the equilibrium right-hand side is changed and the simplex restarts
    from its basis. Returns the solution and the model (for reuse).
    """
    import highspy

    start = time.perf_counter()
    wr = grasp.equilibrium.wr
    rank = wr.size
    if highs is None:
        A = margin_matrix(grasp, rows)
        cost = np.zeros(A.shape[1])
        cost[-1] = -1.0
        highs = pyramid_lp_highs(grasp, rows, A, cost)
    elif rank:
        highs.changeRowsBounds(rank, np.arange(rank, dtype=np.int32), -wr, -wr)
    for name, value in {
        **backend_settings.tolerances("highs", settings),
        **backend_settings.time_limit_options("highs", time_limit),
        **(native or {}),
    }.items():
        highs.setOptionValue(name, value)
    setup = time.perf_counter() - start
    clock = highs.getRunTime()  # HiGHS's run clock accumulates over the model's runs
    highs.run()
    model_status = highs.getModelStatus()
    info = highs.getInfo()
    solution = LPSolution(
        "failed",
        highs.modelStatusToString(model_status),
        iterations=int(info.simplex_iteration_count) + max(int(info.ipm_iteration_count), 0),
        setup_time_s=setup,
        solve_time_s=highs.getRunTime() - clock,
    )
    if model_status == highspy.HighsModelStatus.kTimeLimit:
        solution.status = "timeout"
    elif model_status == highspy.HighsModelStatus.kOptimal:
        values = highs.getSolution()
        duals = -np.asarray(values.row_dual)
        solution.status = "solved"
        solution.x = np.asarray(values.col_value)
        solution.y, solution.z = duals[:rank], np.maximum(duals[rank:], 0.0)
    return solution, highs


def clarabel_margin(
    grasp: Grasp, rows: PyramidRows, settings: str, time_limit: float | None,
    native: dict | None = None,
) -> LPSolution:
    """Solve the margin LP with Clarabel's own API (zero cone, then non-negative cone;
    ``native``: Clarabel settings by its own names)."""
    import clarabel

    from .clarabel_api import clarabel_settings, maximize_last

    start = time.perf_counter()
    wr = grasp.equilibrium.wr
    rank = wr.size
    A = margin_matrix(grasp, rows)
    cones = ([clarabel.ZeroConeT(rank)] if rank else []) + [clarabel.NonnegativeConeT(rows.n_rows)]
    options = clarabel_settings(settings, time_limit=time_limit, native=native)
    solver = maximize_last(A, np.concatenate([-wr, -rows.g]), cones, options)
    setup = time.perf_counter() - start
    result = solver.solve()
    solution = LPSolution(
        "failed",
        str(result.status),
        iterations=int(result.iterations),
        setup_time_s=setup,
        solve_time_s=float(result.solve_time),
    )
    if result.status == clarabel.SolverStatus.MaxTime:
        solution.status = "timeout"
    elif result.status == clarabel.SolverStatus.Solved:
        z = np.asarray(result.z)
        solution.status = "solved"
        solution.x = np.asarray(result.x)
        solution.y, solution.z = z[:rank], np.maximum(z[rank:], 0.0)
    return solution


class PyramidLP(Solver):
    """``pyramid-lp:<backend>``: options ``variant`` (``inner`` or ``outer``), ``facets``
    (4, 8 or 16) and the backend's own; ``backend`` is fixed by the registry."""

    formulation = "pyramid-lp"
    models = frozenset({"hard", "frictionless"})
    backends = {"highs": HIGHS, "clarabel": CLARABEL}
    parameters = (
        Option("variant", str, "inner", "inscribed (inner) or circumscribed (outer) "
               "pyramids", choices=VARIANTS),
        Option("facets", int, 8, "facets m of every friction pyramid", choices=FACETS),
    )

    def __init__(self, backend: str, **options):
        super().__init__(backend=backend, **options)
        self.variant = self.options["variant"]
        self.facets = self.options["facets"]
        self._models: dict[str, tuple[PyramidRows, object]] = {}

    @classmethod
    def backend_version(cls, backend: str = "highs", **_) -> str | None:
        try:
            return version(cls.backends[backend].package)
        except (KeyError, PackageNotFoundError):
            return None

    def _solve(self, grasp, settings, warm_start, time_limit) -> Result:
        start = time.perf_counter()
        if not grasp.equilibrium.in_range:
            return outside_range(self.id, grasp)
        cached = None
        if self.backend == "highs":
            key = structure_key(grasp)
            cached = self._models.get(key) if warm_start is not None else None
        rows = cached[0] if cached else pyramid_rows(grasp, self.variant, self.facets)
        rows_time = time.perf_counter() - start
        if self.backend == "highs":
            solution, model = highs_margin(
                grasp, rows, settings, time_limit, cached[1] if cached else None,
                self.native_options(),
            )
            self._models = {key: (rows, model)}
        else:
            solution = clarabel_margin(grasp, rows, settings, time_limit,
                                       self.native_options())
        status, forces, objective, proof = solution.status, None, None, None
        if status == "solved":
            objective = float(solution.x[-1])
            if objective > 0.0:
                status, forces = "optimal", solution.x[:-1]
            else:
                status = "infeasible"
                if self.variant == "outer":
                    proof = certificate(grasp, rows, solution.y, solution.z)
        return Result(
            self.id,
            grasp.name,
            status,
            forces=forces,
            objective=objective,
            iterations=solution.iterations,
            setup_time_s=rows_time + solution.setup_time_s,
            solve_time_s=solution.solve_time_s,
            certificate=proof,
            info={"raw_status": solution.raw_status, "rows": rows.n_rows, "warm": bool(cached)},
        )
