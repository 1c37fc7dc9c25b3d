"""The literature's objectives on exact cones through Clarabel's own API:
``{minmax-normal,minmax-force,total-normal,min-norm}:clarabel-direct``.

The machinery is :mod:`gfobench.solvers.clarabel_direct`'s (the conic data kept per
structure and accuracy level, a new wrench a new b, Clarabel set up afresh for every
solve) on the conic data with σ_ij(t) ≤ 0 and no margin variable; Clarabel solves
``min ½xᵀPx + qᵀx``:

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
from gfobench.problems.conic import ConicData, conic_constraints, normal_force_weights

from . import objectives
from .base import Result
from .clarabel_direct import _ClarabelSolver

#: formulation → the bound variable τ its conic data needs (None: no τ)
BOUNDS = {"minmax-normal": "normal", "minmax-force": "force", "total-normal": None,
          "min-norm": None}


def objective_problem(grasp: Grasp, formulation: str) -> tuple[sp.csc_matrix, np.ndarray,
                                                               ConicData]:
    """(P, q, data): Clarabel's ``min ½xᵀPx + qᵀx`` of ``formulation`` (a key of
    :data:`BOUNDS`) on the conic data with σ_ij(t) ≤ 0, no margin variable and the
    formulation's bound variable τ; P (n_var, n_var), q (n_var,)."""
    data = conic_constraints(grasp, margin=None, bound=BOUNDS[formulation])
    n = data.n_var
    P = sp.identity(n, format="csc") if formulation == "min-norm" else sp.csc_matrix((n, n))
    q = np.zeros(n)
    if formulation == "total-normal":
        q[: data.n_t] = normal_force_weights(grasp)
    elif data.bound_column >= 0:
        q[data.bound_column] = 1.0
    return P, q, data


class _ClarabelObjective(_ClarabelSolver):
    """σ_ij(t) ≤ 0 on exact cones, the cost of :func:`objective_problem`."""

    def _problem(self, grasp: Grasp):
        P, q, data = objective_problem(grasp, self.formulation)
        return P, q, data.A, data.b.copy(), data.clarabel_cones(), data, 1.0

    def _solve(self, grasp, settings, warm_start, time_limit) -> Result:
        result = super()._solve(grasp, settings, warm_start, time_limit)
        return objectives.at_forces(result, grasp)


class ClarabelMinmaxNormal(_ClarabelObjective):
    """``minmax-normal:clarabel-direct``: min max_i n_i·p_i."""

    formulation = "minmax-normal"


class ClarabelMinmaxForce(_ClarabelObjective):
    """``minmax-force:clarabel-direct``: min max_i ‖p_i‖."""

    formulation = "minmax-force"


class ClarabelTotalNormal(_ClarabelObjective):
    """``total-normal:clarabel-direct``: min Σ_i n_i·p_i."""

    formulation = "total-normal"


class ClarabelMinNorm(_ClarabelObjective):
    """``min-norm:clarabel-direct``: min ½‖t‖²."""

    formulation = "min-norm"
