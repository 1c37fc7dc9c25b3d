"""The fixed-size fast path of ``barrier:newton`` for two hard contacts (the two-disk hand
and every other two-finger grasp), chosen automatically by
:func:`gfobench.solvers.newton.solver.fast_kernel`: scalar code, no workspace, no G, no SVD.

With two hard contacts at c_1 ≠ c_2 (r_i = c_i − o), G t = (p_1 + p_2, r_1 × p_1 +
r_2 × p_2) has rank 5 and ker G is the squeeze along the line of the contacts:

* G t + w = 0 ⇔ p_2 = −w_f − p_1 and d × p_1 = b with d = c_1 − c_2, b = r_2 × w_f − w_τ,
  solvable iff d·b = 0; so t = (a_1 + y e, a_2 − y e) with a_1 = (b × d)/‖d‖²,
  a_2 = −w_f − a_1 and e = d/‖d‖, one coordinate y [N] (the lane kernel's parametrization,
  :func:`gfobench.solvers.newton.lane_kernels._setup`).
* The scaled range residual of :func:`gfobench.problems.equilibrium.reduce_equilibrium` is
  |zᵀ D w| / ‖z‖ / (1 + ‖D w‖) with z = (r_1 × d, L d) the left null vector of the scaled
  G (D w: w's torque rows divided by the grasp's length L): :func:`two_hard_residual`.

The procedure's first part (the general path's :func:`.kernels.reduced_core`) is then a
minimization in one variable (:func:`two_hard_solve`). Each σ_ij(y) is convex in y, so
max σ is, and Ω^κ̄ = {y : every σ_ij(y) < −κ̄} is an interval I (Proposition 2's region):

1. y_c = argmin max σ by :data:`BISECTIONS` bisections on the sign of the active row's
   slope over |y| ≤ ‖a_1‖ + fmax_1 (outside, ‖p_1‖ > fmax_1); y_c ∈ I whenever I is not
   empty. It is the start (deep inside Ω^κ̄ when I is wide: no loose phase is needed).
2. V_κ̄(y) is convex and C² in y: safeguarded Newton, the bracket [lo, hi] of the
   minimizer kept from the signs of ∂V/∂y at every point evaluated, a bisection where
   the Newton point leaves it; the general path's stopping rule (λ² = (∂V/∂y)²/∂²V/∂y²
   ≤ 2·eps·V, then a last full step; the rounding floor below λ² ≤ NEAR·V).
3. Proposition 2: the minimizer y* lies in I, i.e. max σ(y*) < −κ̄ (the general path's
   test) → OPTIMAL; otherwise NOT_IN_OMEGA, and the procedure goes on in Python from t*.

σ and V_κ̄ with their first two derivatives in y are the lane kernel's inline scalar math
(:mod:`gfobench.solvers.newton.lane_kernels`: ``setup_geometry``, ``_cost``,
``_max_sigma``, on the data of one lane, stride 1: 29 floats in 4 cache lines where a
block's lane 0 spans 29). Counted from the source: V_κ̄ with ∂V/∂y and ∂²V/∂y² ≈ 180
flops (two square roots, six φ_κ, a division each for 1/‖p_i‖ and the barrier's φ_κ),
max σ ≈ 80, the record's setup and the range residual ≈ 130; twodisk-rest (10
bisections, 5 Newton evaluations, the verdict) ≈ 1.9 kflop (docs/newton.md). The answers
are the general path's to the stopping rule's accuracy (``tests/test_twocontact.py``: codes,
forces ≤ 1e-10 and V on random two-finger grasps, infeasible and outside-range loads
included). Coincident contacts (‖d‖ < :data:`COINCIDENT` · L), a warm start, a point
where V_κ̄ is not finite or its curvature not positive (p_i = 0, σ's kink) and a
minimization that does not converge within ``max_iter`` steps take the general
:func:`.kernels.barrier_solve`.
"""

import numpy as np

from gfobench.problems import equilibrium
from gfobench.problems._jit import njit
from gfobench.problems.contacts import friction_alpha_kernel as friction_alpha
from gfobench.problems.grasp import record_layout

from . import kernels
from .lane_kernels import (
    ALPHA,
    FMAX_,
    FMIN_,
    HALF,
    KAPPA,
    NRM,
    ROWS,
    A,
    E,
    W,
    _cost,
    _max_sigma,
    setup_geometry,
)

#: the record's columns of a grasp with two contacts
_START = {name: start for name, start, _ in record_layout(2)}
POSITIONS, NORMALS, MU, FMIN, FMAX, WEIGHTS, REFERENCE, WRENCH = (
    _START[k] for k in ("positions", "normals", "mu", "fmin", "fmax", "weights",
                        "reference_point", "external_wrench"))

#: contacts closer than this, relative to the grasp's length, take the general path
COINCIDENT = 1e-6
#: bisections for y_c = argmin max σ: a start, not an answer (the bracket of 2 (‖a_1‖ +
#: fmax_1) shrinks by 2⁻¹⁰; on 60 random two-finger loads 6, 10, 16 and 24 bisections gave
#: 6.19, 5.64, 5.64 and 5.64 Newton steps, 10 the fastest solve)
BISECTIONS = 10


@njit
def two_hard_residual(record):
    """The scaled range residual of a grasp of two hard contacts in closed form (module
    docstring), read from its record (13 n + 9 = 35 floats, :attr:`Grasp.record`).

    Returns
    -------
    (ok, residual): ok False when the contacts coincide (‖d‖ < COINCIDENT · L); residual
    as :func:`gfobench.problems.equilibrium.reduce_equilibrium`'s (NaN when not ok).
    """
    ox, oy, oz = record[REFERENCE], record[REFERENCE + 1], record[REFERENCE + 2]
    r1x, r1y, r1z = record[POSITIONS] - ox, record[POSITIONS + 1] - oy, record[POSITIONS + 2] - oz
    r2x = record[POSITIONS + 3] - ox
    r2y = record[POSITIONS + 4] - oy
    r2z = record[POSITIONS + 5] - oz
    L = equilibrium.grasp_length(record[POSITIONS:POSITIONS + 6].reshape((2, 3)),
                                 record[REFERENCE:REFERENCE + 3])
    dx, dy, dz = r1x - r2x, r1y - r2y, r1z - r2z
    dd = dx * dx + dy * dy + dz * dz
    if not np.sqrt(dd) >= COINCIDENT * L:
        return False, np.nan
    f0, f1, f2 = record[WRENCH], record[WRENCH + 1], record[WRENCH + 2]
    m0, m1, m2 = record[WRENCH + 3], record[WRENCH + 4], record[WRENCH + 5]
    # z = (r1 × d, L d), zᵀ D w = (r1 × d)·w_f + d·w_τ
    z0 = r1y * dz - r1z * dy
    z1 = r1z * dx - r1x * dz
    z2 = r1x * dy - r1y * dx
    zw = z0 * f0 + z1 * f1 + z2 * f2 + dx * m0 + dy * m1 + dz * m2
    znorm = np.sqrt(z0 * z0 + z1 * z1 + z2 * z2 + L * L * dd)
    ws = f0 * f0 + f1 * f1 + f2 * f2 + (m0 / L) ** 2 + (m1 / L) ** 2 + (m2 / L) ** 2
    return True, abs(zw) / znorm / (1.0 + np.sqrt(ws))


@njit
def forces_at(y, X, t):
    """t (6,) ← (a_1 + y e, a_2 − y e) [N] from the lane data X of one grasp."""
    for c in range(3):
        t[c] = X[A + c] + y * X[E + c]
        t[3 + c] = X[A + 3 + c] - y * X[E + c]


@njit
def center(X):
    """y_c = argmin_y max σ(y) over |y| ≤ ‖a_1‖ + fmax_1 by :data:`BISECTIONS` bisections
    on the active row's slope (max σ is convex in y) [N]."""
    lo = -X[HALF]
    hi = X[HALF]
    for _ in range(BISECTIONS):
        mid = 0.5 * (lo + hi)
        _, slope = _max_sigma(mid, X, 0, 1)
        if slope > 0.0:
            hi = mid
        else:
            lo = mid
    return 0.5 * (lo + hi)


@njit
def minimize_y(y, X, eps, max_iter):
    """Safeguarded Newton on V_κ̄(y) from y (module docstring, step 2).

    Returns
    -------
    (ok, y*, V_κ̄(y*), steps): ok False when V_κ̄ or its curvature is not usable at a
    point (not finite, curvature ≤ 0) or ``max_iter`` steps did not converge.
    """
    V, g, H = _cost(y, X, 0, 1)
    lo = -np.inf
    hi = np.inf
    lam2_prev = np.inf
    for step in range(max_iter):
        if not (np.isfinite(V) and H > 0.0):
            return False, y, V, step
        lam2 = g * g / H
        if g > 0.0:
            hi = y
        else:
            lo = y
        y2 = y - g / H
        final = lam2 <= 2.0 * eps * V
        if final or lam2 <= kernels.NEAR * V:
            V2, g2, H2 = _cost(y2, X, 0, 1)
            if not V2 <= V + kernels.ROUNDING * abs(V):
                return True, y, V, step
            y, V, g, H = y2, V2, g2, H2
            if final or lam2 >= lam2_prev:
                return True, y, V, step + 1
            lam2_prev = lam2
            continue
        if not (lo < y2 < hi):
            y2 = 0.5 * (lo + hi)
        y = y2
        V, g, H = _cost(y, X, 0, 1)
        lam2_prev = lam2
    return False, y, V, max_iter


@njit(inline=True)
def setup_from_record(record, X, kappa_rel):
    """The lane kernel's data X for one grasp (ROWS,: one lane, stride 1) from its record
    (35 floats): the fields copied as :func:`gfobench.solvers.newton.lane_kernels._setup`
    copies them from a struct of arrays, then its
    :func:`~gfobench.solvers.newton.lane_kernels.setup_geometry` (scalars read in place:
    no array views, ≈ 0.5 µs less per solve than a batch of one)."""
    for q in range(6):
        X[NRM + q] = record[NORMALS + q]
        X[W + q] = record[WEIGHTS + q]
    for i in range(2):
        X[ALPHA + i] = friction_alpha(record[MU + i])
        X[FMIN_ + i] = record[FMIN + i]
        X[FMAX_ + i] = record[FMAX + i]
    p, r, w = POSITIONS, REFERENCE, WRENCH
    return setup_geometry(X, 0, 1, kappa_rel, record[p], record[p + 1], record[p + 2],
                          record[p + 3], record[p + 4], record[p + 5], record[r],
                          record[r + 1], record[r + 2], record[w], record[w + 1],
                          record[w + 2], record[w + 3], record[w + 4], record[w + 5])


@njit
def two_hard_solve(record, models, kappa_rel, eps, max_iter, warm, t):
    """:func:`gfobench.solvers.newton.kernels.barrier_solve` for a grasp of two hard
    contacts (same arguments and returns: the forces into t (6,), (code, V, steps, κ̄)
    returned) as scalar code in the coordinate y of ker G (module docstring); codes
    OPTIMAL, NOT_IN_OMEGA (t the minimizer of V_κ̄) and OUTSIDE_RANGE (t NaN) here,
    everything else from ``barrier_solve`` itself."""
    ok, residual = two_hard_residual(record)
    if not ok or warm.shape[0] != 0:
        return kernels.barrier_solve(record, models, kappa_rel, eps, max_iter, warm, t)
    X = np.empty(ROWS)
    setup_from_record(record, X, kappa_rel)
    kappa = X[KAPPA]
    if residual > equilibrium.RANGE_TOL:
        t[:] = np.nan
        return kernels.OUTSIDE_RANGE, np.nan, 0, kappa
    ok, y, V, steps = minimize_y(center(X), X, eps, max_iter)
    if not ok:
        return kernels.barrier_solve(record, models, kappa_rel, eps, max_iter, warm, t)
    forces_at(y, X, t)
    top, _ = _max_sigma(y, X, 0, 1)
    return (kernels.OPTIMAL if top < -kappa else kernels.NOT_IN_OMEGA), V, steps, kappa
