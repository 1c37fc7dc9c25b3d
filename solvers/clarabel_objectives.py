"""The literature's objectives on exact cones through Clarabel's own API:
``{minmax-normal,minmax-force,total-normal,min-norm}:clarabel-direct``.

The machinery is :mod:`gfobench.solvers.clarabel_direct`'s (one Clarabel solver per
structure and accuracy level, presolve off, a new wrench an update of b) on the conic data with
σ_ij(t) ≤ 0 and no margin variable; Clarabel solves ``min ½xᵀPx + qᵀx``:

* ``minmax-normal``: x = (t, τ), q = e_τ, the data's ``bound="normal"`` rows.
* ``minmax-force``: x = (t, τ), q = e_τ, ``bound="force"`` (one more SOC per contact).
* ``total-normal``: x = t, q = c with cᵀt = Σ n_i·p_i.
* ``min-norm``: x = t, P = I, q = 0.

An infeasible problem is certified by Clarabel's infeasibility ray z mapped onto the
margin problem's multipliers (:func:`gfobench.problems.conic.certificate_from_duals`; the
bound rows carry no weight in a ray, since τ is free), as for ``barrier:clarabel-direct``;
the objective reported is the formulation's at the forces (:func:`objectives.at_forces`).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from gfobench.problems import Grasp
from gfobench.problems.conic import conic_constraints, normal_force_weights

from . import objectives
from .base import Result
from .clarabel_direct import _ClarabelSolver


class _ClarabelObjective(_ClarabelSolver):
    """σ_ij(t) ≤ 0 on exact cones; subclasses set ``bound`` and the cost."""

    bound: str | None = None

    def _cost(self, grasp: Grasp, n_var: int, n_t: int,
              bound_column: int) -> tuple[sp.csc_matrix, np.ndarray]:
        raise NotImplementedError

    def _problem(self, grasp: Grasp):
        data = conic_constraints(grasp, margin=None, bound=self.bound)
        P, q = self._cost(grasp, data.n_var, data.n_t, data.bound_column)
        return P, q, data.A, data.b.copy(), data.clarabel_cones(), data, 1.0

    def _solve(self, grasp, settings, warm_start, time_limit) -> Result:
        result = super()._solve(grasp, settings, warm_start, time_limit)
        return objectives.at_forces(result, grasp)


def _bound_cost(n_var: int, bound_column: int) -> tuple[sp.csc_matrix, np.ndarray]:
    q = np.zeros(n_var)
    q[bound_column] = 1.0
    return sp.csc_matrix((n_var, n_var)), q


class ClarabelMinmaxNormal(_ClarabelObjective):
    """``minmax-normal:clarabel-direct``: min max_i n_i·p_i."""

    formulation = "minmax-normal"
    bound = "normal"

    def _cost(self, grasp, n_var, n_t, bound_column):
        return _bound_cost(n_var, bound_column)


class ClarabelMinmaxForce(_ClarabelObjective):
    """``minmax-force:clarabel-direct``: min max_i ‖p_i‖."""

    formulation = "minmax-force"
    bound = "force"

    def _cost(self, grasp, n_var, n_t, bound_column):
        return _bound_cost(n_var, bound_column)


class ClarabelTotalNormal(_ClarabelObjective):
    """``total-normal:clarabel-direct``: min Σ_i n_i·p_i."""

    formulation = "total-normal"

    def _cost(self, grasp, n_var, n_t, bound_column):
        return sp.csc_matrix((n_var, n_var)), normal_force_weights(grasp)


class ClarabelMinNorm(_ClarabelObjective):
    """``min-norm:clarabel-direct``: min ½‖t‖²."""

    formulation = "min-norm"

    def _cost(self, grasp, n_var, n_t, bound_column):
        return sp.identity(n_var, format="csc"), np.zeros(n_var)
