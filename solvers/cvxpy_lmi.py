"""The LMI formulation through CVXPY's SDP support: ``lmi-margin:{clarabel,scs}`` and
``lmi-logdet:{clarabel,scs}`` (ECOS has no semidefinite cone).

Every second-order cone of the grasp's conic data, z = (h, v) ∈ SOC with z = b − A x
affine in x, is written as the linear matrix inequality of its arrow matrix

    M(z) = [[h, vᵀ], [v, h·I]] ⪰ 0      (⇔ h ≥ ‖v‖),

the friction cones of soft fingers (z ∈ R⁵) included; the linear rows (fmin, a
frictionless contact's limits) are 1×1 matrices, kept as linear inequalities.

* ``lmi-margin``: the conic data with the shared margin s (σ_ij(t) + s ≤ 0 in every
  row), max s: each LMI is the cone of σ + s ≤ 0 itself, shifted by s, so s* is the
  margin problem's s* — not an eigenvalue margin (max s with M(z) ⪰ s·I), which measures
  something else.
* ``lmi-logdet``: the conic data without a margin, min −Σ_k log det M_k − Σ_r log z_r
  over the arrow matrices and the linear rows (``cp.log_det``, ``cp.log``) — a log-det
  barrier of the kind used in the LMI line of work (Buss, Hashimoto & Moore 1996; Han,
  Trinkle & Li 2000), named neutrally because it is neither paper's exact cost. Its
  optimum is unique and differs from the paper's V_0 optimum: log det M = (k−2) log h +
  log(h² − ‖v‖²) weighs each cone's distance to its boundary logarithmically, V_0 by
  1/(2σ²).

The cone rows are divided by max_i fmax_i, so the matrices are of order one whatever the
grasp's force scale: the same constraints, and for the log-det cost a constant shift
(k log fmax per k×k block), so the same optimum; the objective reported is the unscaled
cost at the forces. Without it SCS needs 10–30 times the iterations (``twojaw-mu0.2-sf1``:
2,675 against over 80,000, "inaccurate").

Statuses as the other CVXPY solvers (:mod:`gfobench.solvers.cvxpy_socp`): ``lmi-margin``
s* ≤ 0 is ``infeasible``; a problem without an interior point is ``infeasible`` for
``lmi-logdet``: its cost has no minimizer there, and an interior-point backend ends such a
solve "almost infeasible" (Clarabel's ``AlmostPrimalInfeasible`` on every infeasible
load), so a ``failed`` log-det solve is decided by the margin problem
(:func:`objectives.certify` with ``decide_failed``; it stays ``failed`` when s* > 0).
Certificates come from the margin problem solved by ``margin:<backend>``: PSD duals are
not mapped.
"""

from __future__ import annotations

import time
from dataclasses import replace

import cvxpy as cp
import numpy as np
import scipy.sparse as sp

from gfobench.problems import Grasp
from gfobench.problems.conic import ConicData, conic_constraints

from .backends import CLARABEL, SCS
from .cvxpy_objectives import _CvxpyObjective
from .cvxpy_socp import CvxpyModel


def arrow_map(dim: int) -> sp.csr_matrix:
    """K (dim², dim) with K z = vec M(z), the arrow matrix [[h, vᵀ], [v, h I]] of
    z = (h, v) flattened column-major."""
    rows, cols = [], []
    for i in range(dim):
        rows.append(i * dim + i)
        cols.append(0)
    for j in range(1, dim):
        rows += [j, j * dim]
        cols += [j, j]
    return sp.csr_matrix((np.ones(len(rows)), (rows, cols)), shape=(dim * dim, dim))


def arrow_matrices(x: cp.Variable, data: ConicData) -> list[cp.Expression]:
    """M(z) (dim, dim) of every second-order cone z = b − A x of ``data``, in row order."""
    out, row = [], 0
    for kind, dim in data.cones:
        if kind == "soc":
            z = data.b[row : row + dim] - data.A[row : row + dim] @ x
            out.append(cp.reshape(arrow_map(dim) @ z, (dim, dim), order="F"))
        row += dim
    return out


def build_lmi_model(grasp: Grasp, margin: str | None, logdet: bool) -> CvxpyModel:
    """The LMI problem of ``grasp``: max s (``margin="shared"``) or the log-det barrier
    (``logdet``, ``margin=None``), subject to the equality rows, the linear rows and one
    LMI per second-order cone; the model's ``data`` holds the cone rows divided by
    max fmax (see the module docstring)."""
    start = time.perf_counter()
    data = conic_constraints(grasp, margin=margin)
    row_scale = np.ones(len(data.b))
    row_scale[data.eq_rows :] = 1.0 / grasp.force_scale
    data = replace(data, A=(sp.diags(row_scale) @ data.A).tocsc(), b=row_scale * data.b)
    A = data.A.tocsr()
    x = cp.Variable(data.n_var)
    rhs = cp.Parameter(data.eq_rows)
    equality = A[: data.eq_rows] @ x == rhs if data.eq_rows else None
    constraints = [] if equality is None else [equality]
    linear = []
    row = 0
    for kind, dim in data.cones:
        if kind == "nonneg":
            linear.append(data.b[row : row + dim] - A[row : row + dim] @ x)
        row += dim
    matrices = arrow_matrices(x, data)
    if logdet:
        cost = -sum(cp.log_det(M) for M in matrices)
        for z in linear:
            cost = cost - cp.sum(cp.log(z))
        objective = cp.Minimize(cost)
    else:
        constraints += [z >= 0 for z in linear]
        constraints += [M >> 0 for M in matrices]
        objective = cp.Maximize(x[data.n_t])
    problem = cp.Problem(objective, constraints)
    return CvxpyModel(problem, x, rhs, data, equality, None, [], np.ones(data.n_var),
                      time.perf_counter() - start)


class _CvxpyLmi(_CvxpyObjective):
    """Shared: the LMI model instead of the SOC one; the objective solvers' certificates
    (by the margin SOCP) and objective at the forces."""

    logdet: bool
    backends = {"clarabel": CLARABEL, "scs": SCS}

    def _model(self, grasp: Grasp) -> tuple[CvxpyModel, bool]:
        from . import common

        key = common.structure_key(grasp)
        model = self._models.get(key)
        if model is not None:
            return model, False
        return self._models.put(key, build_lmi_model(grasp, self.margin, self.logdet)), True


class CvxpyLmiMargin(_CvxpyLmi):
    """``lmi-margin:<backend>``: max s, every cone of σ + s ≤ 0 as its arrow LMI."""

    formulation = "lmi-margin"
    margin = "shared"
    logdet = False


class CvxpyLmiLogdet(_CvxpyLmi):
    """``lmi-logdet:<backend>``: min −Σ log det of the cones' arrow matrices."""

    formulation = "lmi-logdet"
    margin = None
    logdet = True
    decide_failed = True
