"""Clarabel without a modelling layer: ``margin:clarabel-direct`` and
``barrier:clarabel-direct``, on the conic data of :func:`gfobench.problems.conic.
conic_constraints` — the fair timing baseline for an interior-point method.

Clarabel solves ``min ½xᵀPx + qᵀx  s.t.  A x + z = b,  z ∈ K`` (here P = 0).

* ``margin``: x = (t, s), q = −e_s: max s s.t. σ_ij(t) + s ≤ 0, Gr t + wr = 0.
* ``barrier``: x = (t, z, τ) with one slack z_ij and one epigraph variable τ_ij per
  constraint: σ_ij(t) + f·z_ij ≤ 0 (f = min_i fmin_i [N], the same scaling as
  ``barrier:clarabel``), τ_ij ≥ z_ij^(−2) as the 3-D power cone
  ``(τ, z, 1) ∈ K_pow(1/3)`` (τ^(1/3) z^(2/3) ≥ 1), and the same dimensionless cost
  as ``barrier:clarabel``, Σ ω_ij/2 · τ_ij = f²·V_0 (the objective reported is V_0).

Each solver instance keeps the conic data per grasp structure and accuracy level: a new
wrench on the same structure only changes b's equality rows (−wr), and a Clarabel solver
is set up afresh on the kept data for every solve. Clarabel's own data update
(``update(b=…)``, with its presolve off) would skip that setup, but its answer then
depends on the b the solver was set up with: on the soft-finger grasp
``cylinder-soft-n12-s7499`` at load ratio 0.99, set up at ratio 0.3 and updated, it ended
AlmostSolved at the strict ``tol_feas`` where a fresh setup ends Solved, and at the
level's own tolerance V_0 fell 3.7e-5 below the optimum with an equilibrium residual of
1.4e-6 N (2.3e-8 fresh). A benchmark's answer must not depend on what its solver solved
before. Clarabel has no warm start; ``warm_start`` is ignored. Clarabel's own options
``max_iter`` and ``equilibrate_enable`` pass through. Times: ``setup_time_s`` = building
the conic data (when not kept) and Clarabel's setup, ``solve_time_s`` = Clarabel's own
``solve_time``. The margin's dual z gives the infeasibility certificate
(:func:`gfobench.problems.conic.certificate_from_duals`).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import clarabel
import numpy as np
import scipy.sparse as sp

from gfobench.problems import Grasp
from gfobench.problems.conic import ConicData, certificate_from_duals, conic_constraints

from . import backend_settings, common
from .backends import CLARABEL
from .base import Result, Solver
from .clarabel_api import clarabel_settings, margin_objective

#: Clarabel status → outcome (anything else, e.g. AlmostSolved, is ``failed``)
OUTCOME = {"Solved": "solved", "PrimalInfeasible": "infeasible", "MaxTime": "timeout"}
#: Clarabel's statuses of a solve that did not reach a stricter ``tol_feas`` than the
#: accuracy level's: the same model is solved again at the next of :func:`relaxations`
RELAXED = ("AlmostSolved", "InsufficientProgress", "NumericalError")
#: Clarabel's ``tol_feas`` per accuracy level of both formulations: a thousandth of the
#: level's tolerance at ``low`` and ``default``, 1e-10 at ``high`` too (where a thousandth
#: ends AlmostSolved); a solve that ends in a status of :data:`RELAXED` there is solved
#: again ten times looser at a time, up to the level's own (:func:`relaxations`)
STRICT_TOL_FEAS = {"low": 1e-7, "default": 1e-10, "high": 1e-10}


@dataclass
class ClarabelModel:
    """Clarabel's problem for one grasp structure and accuracy level (``min ½xᵀPx + qᵀx
    s.t. A x + z = b, z ∈ cones``).

    Attributes
    ----------
    P, q, A, cones : the problem's data but b (x of length P.shape[0]).
    b : (rows,) the full right-hand side (the data's rows, then any extra rows); its
        equality rows are the current wrench's.
    data : the grasp's conic data;  settings : the ``clarabel.DefaultSettings``.
    objective_scale : the formulation's objective is this times Clarabel's qᵀx.
    """

    P: sp.csc_matrix
    q: np.ndarray
    A: sp.csc_matrix
    cones: list
    b: np.ndarray
    data: ConicData
    settings: clarabel.DefaultSettings
    objective_scale: float


def relaxations(strict: float, level: float) -> list[float]:
    """The ``tol_feas`` values tried after ``strict`` ends in a status of :data:`RELAXED`
    (``AlmostSolved``, ``InsufficientProgress``, ``NumericalError``), loosest last:
    every power of ten between ``strict`` and the accuracy level's own ``level``, then
    ``level`` (none when ``strict`` is not stricter). A factor of ten at a time, because the
    level's own can be far worse than the strictest one that ends Solved: on
    ``cylinder-soft-n12-s8378-lr0.99`` 1e-10 ends AlmostSolved, 1e-9 Solved with an
    equilibrium residual of 9.3e-7 and V_0 1.8e-6 below the optimum, and the level's 1e-7
    Solved with 6.5e-5 and 1.2e-4 below (docs/solvers.md)."""
    if not strict < level:
        return []
    powers = [10.0 ** e for e in range(math.floor(math.log10(strict)) + 1,
                                       math.ceil(math.log10(level)))]
    return [tol for tol in powers if strict < tol < level] + [level]


class _ClarabelSolver(Solver):
    """Shared machinery: the per-structure cache of the data, the solve and the status
    mapping."""

    backend = "clarabel-direct"
    backends = {"clarabel-direct": CLARABEL}
    #: Clarabel's ``tol_feas`` per accuracy level where it is not the level's tolerance
    tol_feas: dict[str, float] = {}

    def __init__(self, **options):
        super().__init__(**options)
        self._models = common.ModelCache()

    @classmethod
    def backend_version(cls, **options) -> str | None:
        return clarabel.__version__

    def _problem(self, grasp: Grasp):
        """(P, q, A, b, cones, data, objective_scale) of ``grasp`` for Clarabel."""
        raise NotImplementedError

    def _solve(self, grasp, settings, warm_start, time_limit) -> Result:
        if not grasp.equilibrium.in_range:
            return common.outside_range(self.id, grasp)
        key = (common.structure_key(grasp), settings)
        start = time.perf_counter()
        model = self._models.get(key)
        built = model is None
        if built:
            P, q, A, b, cones, data, objective_scale = self._problem(grasp)
            options = clarabel_settings(settings, time_limit=time_limit,
                                        native=self.native_options())
            options.tol_feas = self.tol_feas.get(settings, options.tol_feas)
            model = self._models.put(key, ClarabelModel(P, q, A, cones, b, data, options,
                                                        objective_scale))
        else:
            model.b[: model.data.eq_rows] = -np.asarray(grasp.equilibrium.wr)
            model.settings.time_limit = float("inf") if time_limit is None \
                else float(time_limit)
        solver = clarabel.DefaultSolver(model.P, model.q, model.A, model.b, model.cones,
                                        model.settings)
        setup = time.perf_counter() - start
        solution = solver.solve()
        iterations, solve_time = int(solution.iterations), float(solution.solve_time)
        strict = model.settings.tol_feas
        for looser in relaxations(strict, backend_settings.tolerances("clarabel",
                                                                      settings)["tol_feas"]):
            if str(solution.status) not in RELAXED:
                break
            # the stricter feasibility was not reached: the same model at the next looser
            # one (each answer judged by the checker and the reference like any other),
            # in what is left of the time limit
            model.settings.tol_feas = looser
            if time_limit is not None:
                model.settings.time_limit = max(0.0, start + time_limit - time.perf_counter())
            solver.update(settings=model.settings)
            solution = solver.solve()
            iterations += int(solution.iterations)
            solve_time += float(solution.solve_time)
        answered_at, model.settings.tol_feas = model.settings.tol_feas, strict
        raw = str(solution.status)
        x = np.asarray(solution.x)
        fields = {
            "iterations": iterations,
            "setup_time_s": setup,
            "solve_time_s": solve_time,
            "info": {"raw_status": raw, "backend_options": backend_settings.tolerances(
                "clarabel", settings) | {"tol_feas": answered_at}
                | self.native_options(), "model_built": built},
        }
        return common.conclude(
            self.id, self.formulation_record(), grasp, OUTCOME.get(raw, "failed"),
            x[: model.data.n_t],
            model.objective_scale * float(solution.obj_val),
            lambda: certificate_from_duals(model.data, np.asarray(solution.z)), **fields,
        )


class ClarabelMargin(_ClarabelSolver):
    """``margin:clarabel-direct``: max s s.t. σ_ij(t) + s ≤ 0, Gr t + wr = 0.

    Its ``tol_feas`` is :data:`STRICT_TOL_FEAS`: Clarabel's feasibility test is relative to
    the data's norms, of the order of the grasp's forces, and a margin far below them is
    judged relative to itself. At the level's own 1e-7, ``nosecone``'s s* = 4.8e-3 N (with
    forces near 0.5 N) came out 6.2e-9 N low, 1.3e-6 of s* (docs/solvers.md)."""

    formulation = "margin"
    tol_feas = STRICT_TOL_FEAS

    def _problem(self, grasp: Grasp):
        data = conic_constraints(grasp, margin="shared")
        P, q = margin_objective(data.n_var)
        return P, q, data.A, data.b.copy(), data.clarabel_cones(), data, -1.0


class ClarabelBarrier(_ClarabelSolver):
    """``barrier:clarabel-direct``: min V_0 with power-cone epigraphs, slacks scaled by
    f = min fmin.

    Its ``tol_feas`` is :data:`STRICT_TOL_FEAS`
    (``info["backend_options"]["tol_feas"]`` is the one answered at): Clarabel measures
    primal feasibility relative to the norms of the equilibrated data, which the
    power-cone rows dominate, and near the boundary of the feasible set (V_0 in the
    thousands) the equilibrium residual at the level's own tolerance reached 200 times
    it and V_0 fell up to 5.6e-5 below the optimum (load ratio 0.99 members;
    docs/solvers.md)."""

    formulation = "barrier"
    tol_feas = STRICT_TOL_FEAS

    def _problem(self, grasp: Grasp):
        data = conic_constraints(grasp, margin="each")
        f = float(np.min(grasp.fmin))
        k = data.n_var - data.n_t
        slack_cols = data.n_t + np.arange(k)
        tau_cols = data.n_var + np.arange(k)
        A_data = sp.hstack([data.A @ sp.diags(np.r_[np.ones(data.n_t), np.full(k, f)]),
                            sp.csc_matrix((data.A.shape[0], k))])
        # rows (τ, z, 1) of each power cone: z = b − A x with A = (−e_τ, −e_z, 0), b = (0, 0, 1)
        rows = np.arange(3 * k).reshape(k, 3)
        A_pow = sp.csc_matrix(
            (-np.ones(2 * k), (np.r_[rows[:, 0], rows[:, 1]], np.r_[tau_cols, slack_cols])),
            shape=(3 * k, data.n_var + k),
        )
        b_pow = np.tile([0.0, 0.0, 1.0], k)
        q = np.zeros(data.n_var + k)
        q[tau_cols] = common.barrier_weights(grasp, data) / 2.0
        A = sp.vstack([A_data, A_pow]).tocsc()
        cones = data.clarabel_cones() + [clarabel.PowerConeT(1.0 / 3.0)] * k
        P = sp.csc_matrix((data.n_var + k, data.n_var + k))
        return P, q, A, np.r_[data.b, b_pow], cones, data, 1.0 / (f * f)
