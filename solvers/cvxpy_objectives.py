"""The literature's objectives on exact cones through CVXPY:
``{minmax-normal,minmax-force,total-normal,min-norm}:{clarabel,ecos,scs}``.

The models are those of :mod:`gfobench.solvers.cvxpy_socp` (the grasp's conic data with
σ_ij(t) ≤ 0, no margin variable; the equality right-hand side a Parameter, cached per
structure) with the costs of :mod:`gfobench.solvers.objectives`:

* ``minmax-normal``: x = (t, τ), min τ s.t. n_i·p_i ≤ τ (the data's ``bound="normal"``).
* ``minmax-force``: x = (t, τ), min τ s.t. ‖p_i‖ ≤ τ (``bound="force"``).
* ``total-normal``: min cᵀt, cᵀt = Σ n_i·p_i.
* ``min-norm``: min ½‖t‖² (``cp.sum_squares``).

The objective reported is the formulation's, evaluated at the forces
(:func:`objectives.at_forces`); an infeasible one is certified by ``margin:<backend>``
(:func:`objectives.certify`).
"""

from __future__ import annotations

import cvxpy as cp

from gfobench.problems import Grasp
from gfobench.problems.conic import ConicData, normal_force_weights

from . import objectives
from .base import Result
from .cvxpy_socp import CvxpyModel, _CvxpySolver


class _CvxpyObjective(_CvxpySolver):
    """σ_ij(t) ≤ 0 on exact cones, the formulation's cost; variables unscaled."""

    margin = None

    def _column_scale(self, grasp: Grasp) -> float:
        return 1.0

    def _objective_scale(self, grasp: Grasp) -> float:
        return 1.0

    #: whether a ``failed`` solve is decided by the margin problem (``lmi-logdet``)
    decide_failed = False

    def _certificate(self, model: CvxpyModel):
        return None  # certified by the margin problem (objectives.certify)

    def _solve(self, grasp, settings, warm_start, time_limit) -> Result:
        result = super()._solve(grasp, settings, warm_start, time_limit)
        result = objectives.certify(result, grasp, f"margin:{self.backend}", settings,
                                    time_limit, self.decide_failed)
        return objectives.at_forces(result, grasp)


class CvxpyMinmaxNormal(_CvxpyObjective):
    """``minmax-normal:<backend>``: min max_i n_i·p_i."""

    formulation = "minmax-normal"
    bound = "normal"

    def _objective(self, x: cp.Variable, data: ConicData, grasp: Grasp) -> cp.Minimize:
        return cp.Minimize(x[data.bound_column])


class CvxpyMinmaxForce(_CvxpyObjective):
    """``minmax-force:<backend>``: min max_i ‖p_i‖."""

    formulation = "minmax-force"
    bound = "force"

    def _objective(self, x: cp.Variable, data: ConicData, grasp: Grasp) -> cp.Minimize:
        return cp.Minimize(x[data.bound_column])


class CvxpyTotalNormal(_CvxpyObjective):
    """``total-normal:<backend>``: min Σ_i n_i·p_i."""

    formulation = "total-normal"

    def _objective(self, x: cp.Variable, data: ConicData, grasp: Grasp) -> cp.Minimize:
        return cp.Minimize(normal_force_weights(grasp) @ x[: data.n_t])


class CvxpyMinNorm(_CvxpyObjective):
    """``min-norm:<backend>``: min ½‖t‖²."""

    formulation = "min-norm"

    def _objective(self, x: cp.Variable, data: ConicData, grasp: Grasp) -> cp.Minimize:
        return cp.Minimize(0.5 * cp.sum_squares(x[: data.n_t]))
