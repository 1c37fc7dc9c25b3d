"""Duality bounds of the pyramid problems, verified by our own arithmetic.

The pyramid references (:mod:`gfobench.benchmarks.references`) are certified by these
bounds: multipliers are recovered from the reference forces alone (bounded least squares
on the active rows, :func:`qp_multipliers`, :func:`lp_multipliers`), and the bound is a
plain Lagrange-duality inequality that holds for *any* multipliers of the right signs, so
nothing depends on the solver that produced the forces or on the quality of the fit (a poor
fit only gives a loose bound). Rows σ̃_r(t) = C_r t + g_r come from
:func:`gfobench.solvers.pyramid.pyramid_rows`, the equilibrium Gr t + wr = 0 from
:attr:`gfobench.problems.Grasp.equilibrium`. Forces in N, Gr dimensionless (orthonormal
rows), wr in N, C in N per N, g in N.

``pyramid-qp``, min ½‖t‖² s.t. Gr t + wr = 0, C t + g ≤ 0. For ν ∈ ℝ^rank and μ ≥ 0,
L(t, ν, μ) = ½‖t‖² + νᵀ(Gr t + wr) + μᵀ(C t + g) is minimized at t = −r, r = Grᵀν + Cᵀμ, so

    d(ν, μ) = −½‖r‖² + νᵀwr + μᵀg  ≤  ½‖t*‖²      (weak duality, no other condition).

``pyramid-lp``, max s s.t. Gr t + wr = 0, C t + s·1 + g ≤ 0. For every feasible (t, s),
ν ∈ ℝ^rank and μ ≥ 0: s ≤ s − νᵀ(Gr t + wr) − μᵀ(C t + s·1 + g) (the second term is 0,
the third ≥ 0), that is, with r = Grᵀν + Cᵀμ,

    s ≤ −νᵀwr − μᵀg − rᵀt + (1 − Σμ)·s.

Only points with s ≥ 0 matter (s* ≤ max(0, U) below covers s* < 0), and there every row of
the ``inner`` or ``outer`` pyramid holds with σ̃_r ≤ −s ≤ 0, which bounds each contact force
‖p_i‖ ≤ R_i (:func:`force_radius`) and s ≤ s_max (:func:`margin_cap`). Hence

    s* ≤ max(0, U),  U = −νᵀwr − μᵀg + Σ_i ‖r_i‖·R_i + max(0, 1 − Σμ)·s_max,

r_i the components of r on contact i. Both bounds add a floating-point allowance for the
evaluation of r and of the inner products (:data:`ROUNDING` times the sums of absolute
values), so they hold as computed, not just in exact arithmetic.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.sparse as sp
from scipy.optimize import lsq_linear

from gfobench.problems import Grasp
from gfobench.problems.contacts import HARD

#: relative allowance for rounding in a sum of products (a generous multiple of the unit
#: roundoff for the few dozen terms per entry of these sparse products)
ROUNDING = 256 * np.finfo(float).eps
#: the activity tolerances [N] tried for the active rows, relative to max(1, max fmax);
#: every one gives a valid bound, the best is kept
ACTIVE_TOLS = (1e-10, 1e-8, 1e-6)


def fsum_dot(a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    """(aᵀb summed accurately, an upper bound on its rounding error)."""
    products = np.asarray(a, dtype=float) * np.asarray(b, dtype=float)
    return math.fsum(products), ROUNDING * math.fsum(np.abs(products))


def _residual(grasp: Grasp, C: sp.spmatrix, nu: np.ndarray, mu: np.ndarray):
    """r = Grᵀν + Cᵀμ, (len(t),), and a bound (len(t),) on each entry's rounding error."""
    Gr = grasp.equilibrium.Gr
    r = Gr.T @ nu + C.T @ mu
    slack = ROUNDING * (np.abs(Gr).T @ np.abs(nu) + abs(C).T @ np.abs(mu) + np.abs(r))
    return r, slack


def qp_dual_bound(grasp: Grasp, C: sp.spmatrix, g: np.ndarray, nu: np.ndarray,
                  mu: np.ndarray) -> float:
    """A rigorous lower bound on the pyramid QP's optimum ½‖t*‖² [N²].

    Parameters
    ----------
    C : (rows, len(t)) and g : (rows,) the rows σ̃ = C t + g.
    nu : (rank,) any equilibrium multipliers;  mu : (rows,) multipliers, clipped at 0.

    Returns d(ν, μ) of the module docstring, less its rounding allowance.
    """
    nu = np.asarray(nu, dtype=float)
    mu = np.maximum(np.asarray(mu, dtype=float), 0.0)
    r, slack = _residual(grasp, C, nu, mu)
    norm = float(np.linalg.norm(r)) * (1 + ROUNDING) + float(np.linalg.norm(slack))
    linear, err1 = fsum_dot(nu, grasp.equilibrium.wr)
    constant, err2 = fsum_dot(mu, g)
    return -0.5 * norm**2 * (1 + ROUNDING) + linear + constant - err1 - err2


def force_radius(grasp: Grasp, variant: str, facets: int) -> np.ndarray:
    """R_i (n,) [N]: ‖p_i‖ ≤ R_i wherever contact i's pyramid rows hold with σ̃_r ≤ 0.

    Hard contacts, ``inner``: the friction rows give r ≤ μ pₙ (r = ‖p_t‖, since the
    inscribed m-gon's gauge max_k d_k·p_t / cos(π/m) ≥ r) and the max-force rows give
    pₙ + c·r ≤ fmax, c = (√(1+μ²) − 1)/μ; ‖p‖ is convex, so its maximum over that triangle is
    at a vertex: (0, 0), (fmax, 0) or pₙ = fmax/√(1+μ²), r = μ pₙ, each of norm ≤ fmax.
    ``outer``: d_k·p_t ≤ μ pₙ gives r ≤ μ pₙ / cos(π/m), and n·p ≤ fmax, so
    ‖p‖ ≤ fmax·√(1 + (μ/cos(π/m))²). Frictionless: fmin ≤ λ ≤ fmax, R = max(|fmin|, |fmax|).
    """
    R = np.maximum(np.abs(grasp.fmin), np.abs(grasp.fmax)).astype(float)
    hard = grasp.models == HARD
    if variant == "inner":
        R[hard] = grasp.fmax[hard]
    else:
        R[hard] = grasp.fmax[hard] * np.sqrt(1 + (grasp.mu[hard] / np.cos(np.pi / facets)) ** 2)
    return np.abs(R) * (1 + ROUNDING)


def margin_cap(grasp: Grasp) -> float:
    """s_max [N]: an upper bound of the pyramid margin s, min_i (fmax_i − fmin_i)/2.

    fmin − n·p + s ≤ 0 and the mean over k of the max-force rows (Σ_k d_k = 0), n·p − fmax
    + s ≤ 0 (``inner``; ``outer`` has the row n·p − fmax itself; frictionless: λ − fmax and
    fmin − λ), add up to 2s ≤ fmax − fmin.
    """
    return float(np.min(grasp.fmax - grasp.fmin)) / 2 * (1 + ROUNDING)


def lp_dual_bound(grasp: Grasp, C: sp.spmatrix, g: np.ndarray, nu: np.ndarray,
                  mu: np.ndarray, radius: np.ndarray) -> float:
    """A rigorous upper bound on the pyramid margin LP's optimum s* [N].

    Parameters
    ----------
    C : (rows, len(t)) and g : (rows,) the rows σ̃ = C t + g.
    nu : (rank,) any equilibrium multipliers;  mu : (rows,) multipliers, clipped at 0
    (Σμ = 1 for a dual-feasible pair, but any sum is valid).
    radius : (n,) the contact-force bounds R_i of :func:`force_radius` [N].

    Returns max(0, U) of the module docstring.
    """
    nu = np.asarray(nu, dtype=float)
    mu = np.maximum(np.asarray(mu, dtype=float), 0.0)
    r, slack = _residual(grasp, C, nu, mu)
    o = grasp.offsets
    spread = math.fsum(
        (float(np.linalg.norm(r[o[i]:o[i + 1]])) * (1 + ROUNDING)
         + float(np.linalg.norm(slack[o[i]:o[i + 1]]))) * float(radius[i])
        for i in range(grasp.n_contacts)
    )
    linear, err1 = fsum_dot(nu, grasp.equilibrium.wr)
    constant, err2 = fsum_dot(mu, g)
    total = math.fsum(mu)
    cap = max(0.0, 1.0 - total + ROUNDING * total) * margin_cap(grasp)
    U = -linear - constant + spread * (1 + ROUNDING) + cap + err1 + err2
    return max(0.0, U + ROUNDING * abs(U))


def _active(values: np.ndarray, grasp: Grasp, tol: float) -> np.ndarray:
    return np.flatnonzero(values >= -tol * grasp.force_scale)


def qp_multipliers(grasp: Grasp, C: sp.spmatrix, g: np.ndarray, t: np.ndarray,
                   tol: float) -> tuple[np.ndarray, np.ndarray]:
    """(ν (rank,), μ (rows,) ≥ 0) from QP forces t: bounded least squares of
    Grᵀν + C_Aᵀμ_A = −t on the rows A active within ``tol`` (μ = 0 elsewhere)."""
    A = _active(C @ t + g, grasp, tol)
    Gr = grasp.equilibrium.Gr
    M = np.hstack([Gr.T, C[A].toarray().T])
    lower = np.concatenate([np.full(Gr.shape[0], -np.inf), np.zeros(A.size)])
    x = lsq_linear(M, -np.asarray(t, dtype=float), bounds=(lower, np.inf), method="bvls",
                   tol=1e-15).x
    mu = np.zeros(C.shape[0])
    mu[A] = x[Gr.shape[0]:]
    return x[: Gr.shape[0]], mu


def lp_multipliers(grasp: Grasp, C: sp.spmatrix, g: np.ndarray, t: np.ndarray, s: float,
                   tol: float) -> tuple[np.ndarray, np.ndarray]:
    """(ν (rank,), μ (rows,) ≥ 0, Σμ = 1) from LP forces t and margin s: bounded least
    squares of Grᵀν + C_Aᵀμ_A = 0, Σμ_A = 1 on the rows A with C_r t + s + g_r ≥ −tol."""
    A = _active(C @ t + s + g, grasp, tol)
    Gr = grasp.equilibrium.Gr
    scale = max(1.0, float(np.max(np.abs(C.data)))) if C.nnz else 1.0
    M = np.vstack([np.hstack([Gr.T, C[A].toarray().T]),
                   np.concatenate([np.zeros(Gr.shape[0]), np.full(A.size, scale)])])
    rhs = np.zeros(M.shape[0])
    rhs[-1] = scale
    lower = np.concatenate([np.full(Gr.shape[0], -np.inf), np.zeros(A.size)])
    x = lsq_linear(M, rhs, bounds=(lower, np.inf), method="bvls", tol=1e-15).x
    nu, mu = x[: Gr.shape[0]], np.zeros(C.shape[0])
    mu[A] = np.maximum(x[Gr.shape[0]:], 0.0)
    total = mu.sum()
    if total > 0.0:
        nu, mu = nu / total, mu / total
    return nu, mu


def qp_certificate(grasp: Grasp, C: sp.spmatrix, g: np.ndarray, t: np.ndarray) -> float:
    """The best lower bound d ≤ ½‖t*‖² [N²] over the multipliers of :data:`ACTIVE_TOLS`."""
    t = np.asarray(t, dtype=float)
    return max(qp_dual_bound(grasp, C, g, *qp_multipliers(grasp, C, g, t, tol))
               for tol in ACTIVE_TOLS)


def lp_certificate(grasp: Grasp, C: sp.spmatrix, g: np.ndarray, t: np.ndarray, s: float,
                   radius: np.ndarray) -> float:
    """The best upper bound U ≥ s* [N] over the multipliers of :data:`ACTIVE_TOLS`."""
    t = np.asarray(t, dtype=float)
    return min(lp_dual_bound(grasp, C, g, *lp_multipliers(grasp, C, g, t, s, tol), radius)
               for tol in ACTIVE_TOLS)
