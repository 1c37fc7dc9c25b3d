"""SCS without a modelling layer: ``margin:scs-direct``, the margin SOCP on the conic data
of :func:`gfobench.problems.conic.conic_constraints` through SCS's own API.

Why beside ``margin:scs`` (the same SCS through CVXPY): on the grasps of the suite SCS
itself takes about a millisecond, a fraction of what CVXPY's canonicalization costs, so
through CVXPY a run times the modelling layer, not the first-order method; and SCS's own
API keeps its factorization when only the right-hand side changes, which is what a
sequence of loads on one grasp needs. This is the fair timing of an operator-splitting
method on the exact cones, as ``margin:clarabel-direct`` is for an interior-point one.

SCS solves ``min cᵀx  s.t.  A x + s = b,  s ∈ K`` with K the zero cone, the nonnegative
orthant and second-order cones in that order — the order of the conic data's rows. Here
x = (t, s), c = −e_s: max s s.t. σ_ij(t) + s ≤ 0, Gr t + wr = 0.

Each solver instance keeps one SCS workspace per grasp structure, accuracy level and time
limit (SCS takes its settings when the workspace is built): a
new wrench on the same structure only updates b's equality rows (−wr), and SCS starts
from its previous solution (its own warm start; ``warm_start`` forces are not used). SCS
stops at its ``eps_abs``, ``eps_rel`` and ``eps_infeas`` of the accuracy level
(:func:`gfobench.solvers.backend_settings.tolerances`) and at ``time_limit_secs``; its
options ``max_iters`` and ``acceleration_lookback`` pass through. Its statuses: ``solved``
is solved (s* ≤ 0 makes the verdict ``infeasible``, :func:`gfobench.solvers.common.conclude`),
a time-limit stop is ``timeout``, anything else (``solved_inaccurate`` among them) is
``failed``. The dual y of the solve (SCS's y satisfies Aᵀy + c = 0, y ∈ K*, Clarabel's
convention) gives the infeasibility certificate
(:func:`gfobench.problems.conic.certificate_from_duals`). Times: ``setup_time_s`` =
building the conic data and the workspace (SCS's factorization included, its own
``setup_time``), ``solve_time_s`` = SCS's ``solve_time``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import scs

from gfobench.problems.conic import ConicData, certificate_from_duals, conic_constraints

from . import backend_settings, common
from .backends import SCS
from .base import Result, Solver


@dataclass
class ScsModel:
    """One SCS workspace for one grasp structure, accuracy level and time limit.

    Attributes
    ----------
    solver : the ``scs.SCS`` workspace;  data : the grasp's conic data.
    b : (rows,) the right-hand side, its equality rows updated per wrench.
    options : the settings the workspace was built with (SCS's names).
    """

    solver: scs.SCS
    data: ConicData
    b: np.ndarray
    options: dict


def scs_cones(data: ConicData) -> dict:
    """The conic data's cones as SCS's cone dictionary: ``z`` (zero cone rows), ``l``
    (nonnegative rows), ``q`` (the second-order cones' sizes, in row order)."""
    cone: dict = {"z": 0, "l": 0, "q": []}
    for kind, dim in data.cones:
        if kind == "soc":
            cone["q"].append(dim)
        else:
            cone["z" if kind == "zero" else "l"] += dim
    return cone


class ScsMargin(Solver):
    """``margin:scs-direct``: max s s.t. σ_ij(t) + s ≤ 0, Gr t + wr = 0, by SCS's own API."""

    formulation = "margin"
    backend = "scs-direct"
    backends = {"scs-direct": SCS}

    def __init__(self, **options):
        super().__init__(**options)
        self._models = common.ModelCache()

    @classmethod
    def backend_version(cls, **options) -> str | None:
        """The installed SCS's version."""
        return scs.__version__

    def _solve(self, grasp, settings, warm_start, time_limit) -> Result:
        if not grasp.equilibrium.in_range:
            return common.outside_range(self.id, grasp)
        # SCS takes its settings when the workspace is built: the time limit is in the key
        key = (common.structure_key(grasp), settings, time_limit)
        start = time.perf_counter()
        model = self._models.get(key)
        built = model is None
        if built:
            data = conic_constraints(grasp, margin="shared")
            c = np.zeros(data.n_var)
            c[-1] = -1.0
            options = {"verbose": False, **backend_settings.tolerances("scs", settings),
                       **backend_settings.time_limit_options("scs", time_limit),
                       **self.native_options()}
            b = data.b.copy()
            model = self._models.put(key, ScsModel(
                scs.SCS({"A": data.A, "b": b, "c": c}, scs_cones(data), **options),
                data, b, options))
        else:
            model.b[: model.data.eq_rows] = -np.asarray(grasp.equilibrium.wr)
            model.solver.update(b=model.b)
        setup = time.perf_counter() - start
        solution = model.solver.solve(warm_start=not built)
        info = solution["info"]
        raw = str(info["status"])
        x = np.asarray(solution["x"])
        fields = {
            "iterations": int(info["iter"]),
            "setup_time_s": setup,
            "solve_time_s": float(info["solve_time"]) / 1e3,
            "info": {"raw_status": raw, "backend_options": model.options,
                     "model_built": built},
        }
        return common.conclude(
            self.id, self.formulation_record(), grasp, self._outcome(raw), x[: model.data.n_t],
            float(x[-1]), lambda: certificate_from_duals(model.data, np.asarray(solution["y"])),
            **fields,
        )

    @staticmethod
    def _outcome(raw: str) -> str:
        """One of :data:`gfobench.solvers.common.OUTCOMES` from SCS's status string."""
        if "time_limit" in raw:
            return "timeout"
        return "solved" if raw == "solved" else "failed"
