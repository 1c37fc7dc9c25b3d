"""``pyramid-qp``: min ½‖t‖² on inscribed friction pyramids, through qpsolvers.

``min ½‖t‖²  s.t.  Gr t + wr = 0,  σ̃_r(t) ≤ 0`` with the ``inner`` rows of
:mod:`gfobench.solvers.pyramid` (m = 4, 8 (default) or 16 facets): the inscribed pyramid,
fmin ≤ n·p and the inner linear bound of ‖p‖ ≤ fmax. Every point it accepts satisfies the
exact cones and force limits, so an ``optimal`` result passes the checker up to the
backend's tolerance. The cost is strictly convex: the optimum t is unique.

One class for exactly the backends ``osqp, proxqp, piqp, daqp, quadprog, clarabel, highs``,
each called through qpsolvers' ``Problem`` / ``solve_problem``, with dense matrices for the
dense solvers (DAQP, quadprog, ProxQP's dense backend) and CSC for the others.

Statuses. ``found`` → ``optimal`` (objective ½‖t‖², forces t). ``found = False`` does not tell
infeasible from failed, so it is classified:

* OSQP, ProxQP, PIQP and Clarabel keep their own status in qpsolvers' ``extras``: their
  "primal infeasible" is ``infeasible``, their time limit ``timeout``, the rest ``failed``.
* DAQP, HiGHS and quadprog lose it: the same rows are handed to the HiGHS margin LP
  (:func:`gfobench.solvers.pyramid_lp.highs_margin`); s* < 0 (no point on the pyramids)
  is ``infeasible``, otherwise ``failed``.

A wrench outside range(G) is ``infeasible`` at once (objective None, certificate
(u_out, 0)). OSQP and Clarabel stop at the time limit and say so; the others are judged by
the clock (HiGHS stops too, but qpsolvers drops its status): a solve longer than the limit
is a ``timeout``. Warm starts (``initvals``) for OSQP and ProxQP, the
two that take one through qpsolvers.

Times: ``setup_time_s`` builds the rows and the Problem; ``solve_time_s`` is the backend's
own figure (OSQP, ProxQP, PIQP: their run time, setup and solve; Clarabel: its solve time)
or the wall-clock time of ``solve_problem`` (DAQP, HiGHS, quadprog); ``info`` says which.
"""

from __future__ import annotations

import time
import warnings
from importlib.metadata import PackageNotFoundError, version

import numpy as np
import scipy.sparse as sp

from gfobench.problems import Grasp

from . import backend_settings
from .backends import CLARABEL, DAQP, HIGHS, OSQP, PIQP, PROXQP, QUADPROG
from .base import Result, Solver
from .common import outside_range
from .options import Option
from .pyramid import FACETS, PyramidRows, pyramid_rows
from .pyramid_lp import highs_margin, quiet_highs_banner

#: backends given dense matrices
DENSE = frozenset({"daqp", "quadprog", "proxqp"})
#: backends that use ``initvals`` through qpsolvers
WARM = frozenset({"osqp", "proxqp"})
#: backends whose own status survives qpsolvers (the others: DAQP, HiGHS, quadprog)
OWN_STATUS = frozenset({"osqp", "proxqp", "piqp", "clarabel"})
#: backends that stop at the time limit and say so; the others are judged by the clock
OWN_TIMEOUT = frozenset({"osqp", "clarabel"})
#: options beyond the level's tolerances: ProxQP's duality-gap test (off by default;
#: without it ProxQP stops up to 1e-4 above the optimum at eps 1e-7) and the timings ProxQP
#: and PIQP only report on request (OSQP's polishing is its declared option ``polish``, on
#: by default: its documentation's advice for accurate solutions)
EXTRA_OPTIONS: dict[str, dict] = {
    "proxqp": {"compute_timings": True, "check_duality_gap": True},
    "piqp": {"compute_timings": True},
}


def qp_problem(grasp: Grasp, rows: PyramidRows, dense: bool):
    """The qpsolvers ``Problem``: P = I, q = 0, G = C, h = −g, A = Gr, b = −wr."""
    from qpsolvers import Problem

    m = grasp.size
    eq = grasp.equilibrium
    if dense:
        return Problem(np.eye(m), np.zeros(m), rows.C.toarray(), -rows.g, eq.Gr, -eq.wr)
    return Problem(
        sp.identity(m, format="csc"),
        np.zeros(m),
        sp.csc_matrix(rows.C),
        -rows.g,
        sp.csc_matrix(eq.Gr),
        -eq.wr,
    )


def backend_report(backend: str, solution) -> tuple[str, str | None, int | None, float | None]:
    """What the backend itself reported through qpsolvers' ``extras``.

    Returns
    -------
    raw status (or ``""``), verdict when not found (``infeasible``, ``timeout`` or None),
    iterations or None, and the backend's own time [s] or None.
    """
    extras = solution.extras or {}
    if backend == "osqp":
        from osqp import SolverStatus

        info = extras["info"]
        verdicts = {
            SolverStatus.OSQP_PRIMAL_INFEASIBLE: "infeasible",
            SolverStatus.OSQP_TIME_LIMIT_REACHED: "timeout",
        }
        status = SolverStatus(info.status_val)
        return info.status, verdicts.get(status), int(info.iter), float(info.run_time)
    if backend == "proxqp":
        from proxsuite import proxqp

        info = extras["info"]
        infeasible = info.status == proxqp.QPSolverOutput.PROXQP_PRIMAL_INFEASIBLE
        # ProxQP reports its timings in microseconds
        return (str(info.status), "infeasible" if infeasible else None, int(info.iter),
                float(info.run_time) * 1e-6)
    if backend == "piqp":
        import piqp

        info = extras["info"]
        infeasible = info.status == piqp.PIQP_PRIMAL_INFEASIBLE
        return (str(info.status), "infeasible" if infeasible else None, int(info.iter),
                float(info.run_time))
    if backend == "clarabel":
        import clarabel

        status = extras["status"]
        verdicts = {
            clarabel.SolverStatus.PrimalInfeasible: "infeasible",
            clarabel.SolverStatus.MaxTime: "timeout",
        }
        return str(status), verdicts.get(status), None, float(extras["solve_time"])
    if backend == "quadprog" and "iterations" in extras:
        return "", None, int(np.ravel(extras["iterations"])[0]), None
    return "", None, None, None


class PyramidQP(Solver):
    """``pyramid-qp:<backend>``: options ``facets`` (4, 8 or 16) and the backend's own;
    ``backend`` is fixed by the registry."""

    formulation = "pyramid-qp"
    models = frozenset({"hard", "frictionless"})
    backends = {"osqp": OSQP, "proxqp": PROXQP, "piqp": PIQP, "daqp": DAQP,
                "quadprog": QUADPROG, "clarabel": CLARABEL, "highs": HIGHS}
    parameters = (
        Option("facets", int, 8, "facets m of every inscribed friction pyramid",
               choices=FACETS),
    )

    def __init__(self, backend: str, **options):
        super().__init__(backend=backend, **options)
        self.facets = self.options["facets"]

    @classmethod
    def backend_version(cls, backend: str = "osqp", **_) -> str | None:
        try:
            import qpsolvers

            if backend not in qpsolvers.available_solvers:
                return None
            return version(cls.backends[backend].package)
        except (ImportError, KeyError, PackageNotFoundError):
            return None

    def _solve(self, grasp, settings, warm_start, time_limit) -> Result:
        from qpsolvers import solve_problem

        start = time.perf_counter()
        if not grasp.equilibrium.in_range:
            return outside_range(self.id, grasp)
        backend = self.backend
        rows = pyramid_rows(grasp, "inner", self.facets)
        problem = qp_problem(grasp, rows, backend in DENSE)
        options = {
            **backend_settings.tolerances(backend, settings),
            **backend_settings.time_limit_options(backend, time_limit),
            **EXTRA_OPTIONS.get(backend, {}),
            **{o.name: self.options[o.name] for o in self.facts.native
               if o.name in self.options},
        }
        initvals = None
        if backend in WARM and warm_start is not None and np.shape(warm_start) == (grasp.size,):
            initvals = np.asarray(warm_start, dtype=float)
        if backend == "highs":
            quiet_highs_banner()
        setup = time.perf_counter() - start
        clock = time.perf_counter()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # qpsolvers warns on every unsolved problem
            solution = solve_problem(problem, solver=backend, initvals=initvals, **options)
        wall = time.perf_counter() - clock
        raw, verdict, iterations, own_time = backend_report(backend, solution)
        result = Result(
            self.id,
            grasp.name,
            "failed",
            iterations=iterations,
            setup_time_s=setup,
            solve_time_s=wall if own_time is None else own_time,
            info={
                "raw_status": raw,
                "found": bool(solution.found),
                "solve_time_source": "wall-clock" if own_time is None else "backend",
                "warm": initvals is not None,
            },
        )
        late = time_limit is not None and backend not in OWN_TIMEOUT and wall > time_limit
        if late:
            result.status = "timeout"
        elif solution.found:
            t = np.asarray(solution.x, dtype=float)
            result.status, result.forces, result.objective = "optimal", t, 0.5 * float(t @ t)
        elif backend in OWN_STATUS:
            result.status = verdict or "failed"
        else:
            lp, _ = highs_margin(grasp, rows, settings, time_limit)
            result.info["classifier"] = f"highs margin LP: {lp.raw_status}"
            if lp.status == "solved":
                margin = float(lp.x[-1])
                result.info["classifier_margin"] = margin
                result.status = "infeasible" if margin < 0.0 else "failed"
        return result
