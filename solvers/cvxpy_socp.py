"""Exact-cone solvers through CVXPY: ``barrier:{clarabel,ecos,scs}`` and
``margin:{clarabel,ecos,scs}``.

Both are built from the grasp's conic data (:func:`gfobench.problems.conic.
conic_constraints`): variables ``x = (t, s...)``, rows ``A x + z = b`` with z in the zero
cone (the reduced equilibrium Gr t + wr = 0), one non-negative cone and second-order
cones. The equality right-hand side −wr is a :class:`cvxpy.Parameter`, so the problem is
DPP and a new wrench on the same grasp structure re-solves without canonicalizing: models
are cached per structure (:func:`gfobench.solvers.common.structure_key`).

* ``margin``: max s  s.t.  σ_ij(t) + s ≤ 0, Gr t + wr = 0 (one shared s).
* ``barrier``: min V_0 = Σ ω_ij/(2σ_ij²) in conic form: one slack per constraint,
  σ_ij(t) ≤ −f·z_ij with f = min_i fmin_i [N], and the dimensionless cost
  f²·V_0 = Σ ω_ij/2 · z_ij^(−2) (``cp.power(z, -2)``); the objective reported is V_0.
  Both scalings keep Clarabel's relative stopping tests meaningful: unscaled slacks, or
  the cost Σ ω_ij/(2f²) · z_ij^(−2) of order 1e5 on ``nosecone``, end ``optimal`` at a
  point whose equilibrium residual the checker rejects (``docs/solvers.md``).

Options: the level's tolerances (:mod:`gfobench.solvers.backend_settings`), the backend's own
options a caller gave (:mod:`gfobench.solvers.backends`), the time limit where the backend
has one (ECOS has none: a solve that ran past the limit is reported
``timeout`` afterwards). A solve with ``warm_start`` given (its forces are not used) asks
CVXPY to warm-start SCS from the previous solve of the same cached model; without it every
solve is cold, so results never depend on the order of solves. ECOS and Clarabel have no
warm start through CVXPY.
"""

from __future__ import annotations

import importlib
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass

import cvxpy as cp
import numpy as np
import scipy.sparse as sp

from gfobench.problems import Grasp
from gfobench.problems.conic import ConicData, certificate_from_duals, conic_constraints

from . import backend_settings, clarabel_direct, common
from .backends import CLARABEL, ECOS, SCS
from .base import Result, Solver

#: backend name → CVXPY's solver name
CVXPY_SOLVERS = {"clarabel": cp.CLARABEL, "ecos": cp.ECOS, "scs": cp.SCS}
#: substring of a raw status that means the backend stopped at its time limit
TIMEOUT_MARKERS = {"clarabel": "MaxTime", "scs": "time_limit"}
#: options meaning "no time limit", passed when there is none: CVXPY keeps Clarabel's
#: solver object, and its settings, from one solve of a model to the next
NO_TIME_LIMIT = {"clarabel": {"time_limit": float("inf")}}


@dataclass
class CvxpyModel:
    """A CVXPY problem for one grasp structure.

    Attributes
    ----------
    problem : the DPP problem; x : the variable (t, margin variables).
    rhs : Parameter (rank,), the equality right-hand side −wr.
    data : the conic data it was built from.
    equality, nonneg : the zero-cone and non-negative-cone constraints (or None).
    socs : (constraint, start rows (k,)) per second-order-cone dimension.
    column_scale : (n_var,) x holds the conic data's variables divided by this.
    build_time_s : time spent building the CVXPY expressions [s].
    """

    problem: cp.Problem
    x: cp.Variable
    rhs: cp.Parameter
    data: ConicData
    equality: cp.Constraint | None
    nonneg: cp.Constraint | None
    socs: list[tuple[cp.Constraint, np.ndarray]]
    column_scale: np.ndarray
    build_time_s: float

    def duals(self) -> np.ndarray | None:
        """The duals z (rows,) of ``A x + z = b`` in the conic data's row order and
        Clarabel's sign convention (only the rows a certificate reads), or None."""
        z = np.zeros(len(self.data.b))
        rows = 0
        if self.equality is not None:
            if self.equality.dual_value is None:
                return None
            rows = self.data.eq_rows
            z[:rows] = np.asarray(self.equality.dual_value).ravel()
        if self.nonneg is not None:
            if self.nonneg.dual_value is None:
                return None
            values = np.asarray(self.nonneg.dual_value).ravel()
            z[rows : rows + values.size] = values
        for constraint, starts in self.socs:
            if constraint.dual_value is None:
                return None
            z[starts] = np.asarray(constraint.dual_value[0]).ravel()
        return z


def build_model(
    grasp: Grasp,
    margin: str,
    column_scale: float,
    objective: Callable[[cp.Variable, ConicData], cp.Minimize | cp.Maximize],
    bound: str | None = None,
) -> CvxpyModel:
    """Build the CVXPY problem ``objective(x, data)`` s.t. ``A x ≤_K b`` on ``grasp``'s
    conic data.

    Parameters
    ----------
    margin : ``"shared"`` (margin problem), ``"each"`` (barrier slacks) or None.
    column_scale : the margin variables of the data are ``column_scale`` times those of
        the CVXPY variable (1 for the margin, f = min fmin for the barrier).
    bound : the conic data's bound variable (``"normal"``, ``"force"``) or None.
    """
    start = time.perf_counter()
    data = conic_constraints(grasp, margin=margin, bound=bound)
    scale = np.ones(data.n_var)
    scale[data.n_t :] = column_scale
    A = (data.A @ sp.diags(scale)).tocsr()
    b = data.b
    x = cp.Variable(data.n_var)
    rhs = cp.Parameter(data.eq_rows)
    constraints: list[cp.Constraint] = []
    equality = nonneg = None
    socs_by_dim: dict[int, list[int]] = {}
    row = 0
    for kind, dim in data.cones:
        if kind == "zero":
            equality = A[row : row + dim] @ x == rhs
            constraints.append(equality)
        elif kind == "nonneg":
            nonneg = A[row : row + dim] @ x <= b[row : row + dim]
            constraints.append(nonneg)
        else:
            socs_by_dim.setdefault(dim, []).append(row)
        row += dim
    socs = []
    for dim, starts in socs_by_dim.items():
        starts = np.asarray(starts)
        tails = (starts[:, None] + np.arange(1, dim)[None, :]).ravel()
        head = b[starts] - A[starts] @ x
        tail = cp.reshape(b[tails] - A[tails] @ x, (dim - 1, starts.size), order="F")
        socs.append((cp.SOC(head, tail, axis=0), starts))
    constraints.extend(constraint for constraint, _ in socs)
    problem = cp.Problem(objective(x, data), constraints)
    return CvxpyModel(problem, x, rhs, data, equality, nonneg, socs, scale,
                      time.perf_counter() - start)


class _CvxpySolver(Solver):
    """Shared machinery of the CVXPY solvers; ``backend`` is a key of
    :data:`CVXPY_SOLVERS`."""

    margin: str | None
    bound: str | None = None
    backends = {"clarabel": CLARABEL, "ecos": ECOS, "scs": SCS}
    #: Clarabel's ``tol_feas`` per accuracy level where it is not the level's own (tried
    #: first, then :func:`gfobench.solvers.clarabel_direct.relaxations` of it)
    tol_feas: dict[str, float] = {}

    def __init__(self, backend: str = "clarabel", **options):
        super().__init__(backend=backend, **options)
        self._models = common.ModelCache()

    @classmethod
    def backend_version(cls, backend: str = "clarabel", **options) -> str | None:
        if CVXPY_SOLVERS.get(backend) not in cp.installed_solvers():
            return None
        module = importlib.import_module(backend)
        return f"{module.__version__} (cvxpy {cp.__version__})"

    def _objective(self, x: cp.Variable, data: ConicData,
                   grasp: Grasp) -> cp.Minimize | cp.Maximize:
        raise NotImplementedError

    def _column_scale(self, grasp: Grasp) -> float:
        """The margin variables of the conic data are this times those of x."""
        raise NotImplementedError

    def _objective_scale(self, grasp: Grasp) -> float:
        """The formulation's objective is this times the CVXPY objective's value."""
        raise NotImplementedError

    def _model(self, grasp: Grasp) -> tuple[CvxpyModel, bool]:
        """The cached model of ``grasp``'s structure, and whether it was built now."""
        key = common.structure_key(grasp)
        model = self._models.get(key)
        if model is not None:
            return model, False
        model = build_model(grasp, self.margin, self._column_scale(grasp),
                            lambda x, data: self._objective(x, data, grasp), self.bound)
        return self._models.put(key, model), True

    def _solve(self, grasp, settings, warm_start, time_limit) -> Result:
        if not grasp.equilibrium.in_range:
            return common.outside_range(self.id, grasp)
        model, built = self._model(grasp)
        model.rhs.value = -np.asarray(grasp.equilibrium.wr)
        options = backend_settings.tolerances(self.backend, settings) | self.native_options()
        options |= backend_settings.time_limit_options(self.backend, time_limit) \
            if time_limit is not None else NO_TIME_LIMIT.get(self.backend, {})
        level_feas = options.get("tol_feas")
        ladder = []
        if self.backend == "clarabel" and settings in self.tol_feas \
                and "tol_feas" not in self.native_options():
            options["tol_feas"] = self.tol_feas[settings]
            ladder = clarabel_direct.relaxations(options["tol_feas"], level_feas)
        problem = model.problem
        start = time.perf_counter()
        iterations = solve_time = 0.0
        while True:
            error = self._call(problem, warm_start is not None, options)
            stats = problem.solver_stats if error is None else None
            raw = self._raw_status(problem, error)
            if stats is not None:
                iterations += stats.num_iters or 0
                solve_time += stats.solve_time or 0.0
            if not ladder or raw not in clarabel_direct.RELAXED:
                break
            # the stricter feasibility was not reached: the same model at the next looser
            # one, in what is left of the time limit (as barrier:clarabel-direct)
            options["tol_feas"] = ladder.pop(0)
            if time_limit is not None:
                options |= backend_settings.time_limit_options(
                    self.backend, max(1e-9, start + time_limit - time.perf_counter()))
        elapsed = time.perf_counter() - start
        compile_s = problem.compilation_time or 0.0
        outcome = self._outcome(problem.status if error is None else None, raw,
                                time_limit, elapsed)
        fields = {
            "iterations": None if stats is None else int(iterations),
            "setup_time_s": compile_s + (model.build_time_s if built else 0.0),
            "solve_time_s": elapsed - compile_s if stats is None or stats.solve_time is None
            else solve_time,
            "info": {"raw_status": raw, "cvxpy_status": None if error else problem.status,
                     "backend_options": options, "model_built": built},
        }
        if error is not None:
            fields["info"]["message"] = str(error)
        x = None if model.x.value is None else np.asarray(model.x.value) * model.column_scale
        forces = None if x is None else x[: model.data.n_t]
        objective = None if problem.value is None or not np.isfinite(problem.value) \
            else float(problem.value) * self._objective_scale(grasp)
        return common.conclude(self.id, self.formulation_record(), grasp, outcome, forces,
                               objective, lambda: self._certificate(model), **fields)

    def _call(self, problem: cp.Problem, warm: bool, options: dict) -> Exception | None:
        """One ``problem.solve`` with the backend and ``options``; CVXPY's SolverError, or
        None."""
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            try:
                problem.solve(solver=CVXPY_SOLVERS[self.backend], warm_start=warm, **options)
            except cp.error.SolverError as exc:
                return exc
        return None

    def _raw_status(self, problem: cp.Problem, error: Exception | None) -> str:
        """The backend's own status string."""
        if self.backend == "clarabel":
            # CVXPY keeps the Clarabel solver object, not its status, after the solve
            solver = problem._solver_cache.get(cp.CLARABEL)
            return str(solver.get_info().status) if solver is not None else str(error)
        if error is not None:
            return str(error)
        extra = problem.solver_stats.extra_stats or {}
        info = extra.get("info", {})
        if self.backend == "ecos":
            return f"{info.get('exitFlag')}: {info.get('infostring')}"
        return str(info.get("status"))

    def _outcome(self, status: str | None, raw: str, time_limit: float | None,
                 elapsed: float) -> str:
        """One of :data:`common.OUTCOMES` from CVXPY's status and the raw one."""
        marker = TIMEOUT_MARKERS.get(self.backend)
        if marker is not None and marker in raw:
            return "timeout"
        if not backend_settings.has_time_limit(self.backend) and time_limit is not None \
                and elapsed > time_limit:
            return "timeout"
        if status == cp.OPTIMAL:
            return "solved"
        if status == cp.INFEASIBLE:
            return "infeasible"
        return "failed"

    def _certificate(self, model: CvxpyModel):
        z = model.duals()
        return None if z is None else certificate_from_duals(model.data, z)


class CvxpyMargin(_CvxpySolver):
    """``margin:<backend>``: max s s.t. σ_ij(t) + s ≤ 0, Gr t + wr = 0 (an SOCP).

    Through Clarabel it asks for ``margin:clarabel-direct``'s strict ``tol_feas``
    (:data:`gfobench.solvers.clarabel_direct.STRICT_TOL_FEAS`, with the same ladder of
    looser ones where it ends short): a margin far below the forces is judged relative to
    itself (``nosecone``: 1.3e-6 of s* low at the level's own 1e-7)."""

    formulation = "margin"
    margin = "shared"
    tol_feas = clarabel_direct.STRICT_TOL_FEAS

    def _column_scale(self, grasp: Grasp) -> float:
        return 1.0

    def _objective_scale(self, grasp: Grasp) -> float:
        return 1.0

    def _objective(self, x: cp.Variable, data: ConicData, grasp: Grasp) -> cp.Maximize:
        return cp.Maximize(x[data.n_t])


class CvxpyBarrier(_CvxpySolver):
    """``barrier:<backend>``: min V_0 in conic form, slacks scaled by f = min fmin."""

    formulation = "barrier"
    margin = "each"

    def _column_scale(self, grasp: Grasp) -> float:
        return float(np.min(grasp.fmin))

    def _objective_scale(self, grasp: Grasp) -> float:
        return self._column_scale(grasp) ** -2

    def _objective(self, x: cp.Variable, data: ConicData, grasp: Grasp) -> cp.Minimize:
        return cp.Minimize(common.barrier_weights(grasp, data) / 2.0
                           @ cp.power(x[data.n_t :], -2))
