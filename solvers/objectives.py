"""The grasp-force problems of the literature beside the paper's two: what each one
optimizes, its sense, whether its optimum is unique, its objective evaluated at given
forces, and the certificate of an infeasible one.

Every formulation here keeps the grasp's constraints σ_ij(t) ≤ 0 and G t + w = 0 on the
exact cones (:func:`gfobench.problems.conic.conic_constraints`) and changes the cost:

* ``minmax-normal``: min τ s.t. n_i·p_i ≤ τ — the smallest largest normal force (Lobo,
  Vandenberghe, Boyd & Lebret 1998; Vanderbei's AMPL model ``grasp``).
* ``minmax-force``: min τ s.t. ‖p_i‖ ≤ τ — the smallest largest contact force (what a
  bisection of fmax with the margin solver finds).
* ``total-normal``: min Σ_i n_i·p_i — the total grip force of gripper vendors' sizing rule.
* ``min-norm``: min ½‖t‖² — the exact-cone counterpart of ``pyramid-qp``.
* ``lmi-margin``: max s with every cone σ + s ≤ 0 written as a linear matrix inequality
  (the arrow matrix of its second-order cone): the same s* as ``margin``.
* ``pyramid-normal``: ``total-normal`` on inscribed friction pyramids, an LP
  (:mod:`gfobench.solvers.pyramid_normal`; its objective is Σ_i n_i·p_i too).
* ``lmi-logdet``: min −Σ_k log det M_k(t) over the same matrices M_k (a log-det barrier
  of the kind used in the LMI line of work of Buss, Hashimoto & Moore 1996 and Han,
  Trinkle & Li 2000, not either paper's exact cost): a different cost from V_0 with a
  different, unique, optimum.

An objective solve that ends infeasible is certified by the margin problem: the margin
solver of the same backend is run on the grasp and its dual certificate attached
(:func:`certify`); its time is ``info["certificate_time_s"]``, apart from the solve's.
"""

from __future__ import annotations

import time

import numpy as np

from gfobench.problems import Grasp
from gfobench.problems.conic import ConicData, conic_constraints, normal_force_weights
from gfobench.problems.contacts import FRICTIONLESS

from .base import Result
from .formulations import FORMULATIONS, Formulation

#: the formulations of this module (the judge compares each by its objective, and by the
#: forces too where they are unique)
OBJECTIVES: dict[str, Formulation] = {
    name: FORMULATIONS[name]
    for name in ("minmax-normal", "minmax-force", "total-normal", "min-norm", "lmi-margin",
                 "lmi-logdet", "pyramid-normal")
}


def normal_forces(grasp: Grasp, t: np.ndarray) -> np.ndarray:
    """n_i·p_i (n,) [N] of forces t (λ_i for a frictionless contact)."""
    c = normal_force_weights(grasp) * np.asarray(t, dtype=float)
    return np.add.reduceat(c, grasp.offsets[:-1])


def force_magnitudes(grasp: Grasp, t: np.ndarray) -> np.ndarray:
    """‖p_i‖ (n,) [N] of forces t (|λ_i| frictionless; a soft contact's torsion left out)."""
    t = np.asarray(t, dtype=float)
    out = np.empty(grasp.n_contacts)
    for i in range(grasp.n_contacts):
        start = int(grasp.offsets[i])
        width = 1 if grasp.models[i] == FRICTIONLESS else 3
        out[i] = np.linalg.norm(t[start : start + width])
    return out


def log_det_cost(data: ConicData, t: np.ndarray) -> float:
    """−Σ_k log det M_k(t) over the conic data's blocks (margin=None), +∞ outside.

    A second-order cone block z = (h, v) ∈ R^k has the arrow matrix [[h, vᵀ], [v, h I]]
    with det = h^(k−2) (h² − ‖v‖²); a non-negative row z is the 1×1 matrix z."""
    return log_det_terms(data, t, derivatives=False)[0]


def log_det_terms(data: ConicData, t: np.ndarray, derivatives: bool = True
                  ) -> tuple[float, np.ndarray | None, np.ndarray | None]:
    """(cost, gradient (len(t),), Hessian (len(t), len(t))) of :func:`log_det_cost` at t.

    With z = b − A t, a block's gradient in z is −(k−2)/h − 2h/g for h and 2v/g for v
    (g = h² − ‖v‖²), its Hessian [[(k−2)/h² − 2/g + 4h²/g², −4h vᵀ/g²],
    [−4h v/g², 2I/g + 4vvᵀ/g²]]; a row's −log z has 1/z² (the chain rule: ∇ = −Aᵀ∇_z,
    ∇² = Aᵀ∇²_z A). +∞ and None outside the interior or without ``derivatives``.
    """
    x = np.zeros(data.n_var)
    x[: data.n_t] = np.asarray(t, dtype=float)
    z = data.b - data.A @ x
    total, row = 0.0, 0
    grad_z = np.zeros_like(z)
    hess_z = [] if derivatives else None
    for kind, dim in data.cones:
        block = z[row : row + dim]
        rows = slice(row, row + dim)
        row += dim
        if kind == "zero":
            continue
        if kind == "nonneg":
            if np.any(block <= 0):
                return float("inf"), None, None
            total -= float(np.sum(np.log(block)))
            grad_z[rows] = -1.0 / block
            if hess_z is not None:
                hess_z.append((rows, np.diag(1.0 / block**2)))
            continue
        h, v = block[0], block[1:]
        gap = h * h - float(v @ v)
        if h <= 0 or gap <= 0:
            return float("inf"), None, None
        total -= (dim - 2) * np.log(h) + np.log(gap)
        grad_z[rows] = np.r_[-(dim - 2) / h - 2 * h / gap, 2 * v / gap]
        if hess_z is not None:
            H = np.empty((dim, dim))
            H[0, 0] = (dim - 2) / h**2 - 2 / gap + 4 * h**2 / gap**2
            H[0, 1:] = H[1:, 0] = -4 * h * v / gap**2
            H[1:, 1:] = 2 * np.eye(dim - 1) / gap + 4 * np.outer(v, v) / gap**2
            hess_z.append((rows, H))
    if hess_z is None:
        return float(total), None, None
    A = data.A.tocsr()[:, : data.n_t]
    hessian = np.zeros((data.n_t, data.n_t))
    for rows, H in hess_z:
        block = A[rows].toarray()
        hessian += block.T @ H @ block
    return float(total), -(A.T @ grad_z), hessian


def objective_value(formulation: str, grasp: Grasp, t: np.ndarray) -> float:
    """The formulation's objective at forces t (``lmi-margin``: the margin −max σ_ij is
    the checker's; it is not evaluated here and raises ValueError)."""
    if formulation == "minmax-normal":
        return float(np.max(normal_forces(grasp, t)))
    if formulation == "minmax-force":
        return float(np.max(force_magnitudes(grasp, t)))
    if formulation in ("total-normal", "pyramid-normal"):
        return float(np.sum(normal_forces(grasp, t)))
    if formulation == "min-norm":
        return 0.5 * float(np.dot(t, t))
    if formulation == "lmi-logdet":
        return log_det_cost(conic_constraints(grasp, margin=None), t)
    raise ValueError(f"no objective to evaluate for {formulation!r}")


def at_forces(result: Result, grasp: Grasp) -> Result:
    """``result`` with an optimal one's objective evaluated at its forces (the backend's
    own value, in its epigraph variables, kept in ``info["backend_objective"]``)."""
    if result.status == "optimal" and result.forces is not None \
            and result.solver.split(":")[0] != "lmi-margin":
        result.info["backend_objective"] = result.objective
        value = objective_value(result.solver.split(":")[0], grasp, result.forces)
        result.objective = value if np.isfinite(value) else result.objective
    return result


def certify(result: Result, grasp: Grasp, margin_id: str, settings: str,
            time_limit: float | None, decide_failed: bool = False) -> Result:
    """Attach the margin problem's certificate to an ``infeasible`` ``result`` that has
    none: ``margin_id`` (e.g. ``margin:clarabel``) solves the grasp; its certificate is
    attached when it finds s* ≤ 0, with ``info["certificate_solver"]`` and
    ``info["certificate_time_s"]`` (its setup and solve). A margin solve that finds
    s* > 0 contradicts the claim: it is recorded in ``info["certificate_margin"]`` and no
    certificate is attached.

    With ``decide_failed`` (``lmi-logdet``, whose cost has no minimizer when the feasible
    set has no interior, which interior-point backends end as "almost infeasible") a
    ``failed`` result is decided the same way: when the margin solve proves s* ≤ 0 the
    result becomes ``infeasible`` with that certificate, ``info["decided_by_margin"]`` is
    set and the margin solve's time is added to ``solve_time_s`` (it decided the answer).
    """
    decide = decide_failed and result.status == "failed"
    if not decide and (result.status != "infeasible" or result.certificate is not None):
        return result
    from .registry import get

    start = time.perf_counter()
    margin = get(margin_id).solve(grasp, settings=settings, time_limit=time_limit)
    result.info["certificate_solver"] = margin_id
    result.info["certificate_time_s"] = time.perf_counter() - start
    result.info["certificate_margin"] = margin.objective
    if margin.status == "infeasible":
        result.certificate = margin.certificate
        if decide:
            result.status, result.forces, result.objective = "infeasible", None, None
            result.info["decided_by_margin"] = True
            result.solve_time_s += result.info["certificate_time_s"]
    return result
