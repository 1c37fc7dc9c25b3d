"""Conic weak-duality bounds of the exact-cone objectives, verified by our own arithmetic.

The references of ``minmax-normal``, ``minmax-force``, ``total-normal`` and ``min-norm``
(:mod:`gfobench.benchmarks.references`) are certified by this bound. Each is Clarabel's
problem ``min f(x) = ½xᵀPx + qᵀx s.t. b − A x ∈ K`` on the grasp's conic data
(:func:`gfobench.solvers.clarabel_objectives.objective_problem`; K: the zero cone of the
equilibrium rows, non-negative rows, second-order cones; x = t, or (t, τ) for the min-max
ones). For any z in the dual cone K* (:func:`dual_cone_point`: free, ≥ 0, and the
self-dual SOC; the free equality duals refitted to cancel what they can of r below,
:func:`refit`) and every feasible x, zᵀ(b − A x) ≥ 0; for any x̂, P ⪰ 0 gives
½xᵀPx ≥ x̂ᵀP x − ½x̂ᵀPx̂. Hence, with r = P x̂ + q + Aᵀz,

    f(x) ≥ −½x̂ᵀPx̂ − bᵀz + rᵀx ≥ −½x̂ᵀPx̂ − bᵀz − Σ_i ‖r_i‖·R_i − |r_τ|·T,

The margin problem (``margin``, ``lmi-margin``: min −s on the data with one shared s) is
bounded the same way where s* ≥ 0: an optimum then has s ∈ [0, max_i fmax_i] (the
max-force row fmax_i − s ≥ ‖p_i‖; frictionless 2s ≤ fmax − fmin) and σ ≤ −s ≤ 0, so the
forces' box holds, and min over s of r_s·s is min(0, r_s)·max fmax; hence
s* ≤ max(0, −d) in every case. Or, for P = I (``min-norm``), with no box and no x̂:
f(x) ≥ ½‖x‖² + (q + Aᵀz)ᵀx − bᵀz ≥ −½‖q + Aᵀz‖² − bᵀz (the Lagrange dual function
itself),

over the box every optimal x lies in: contact i's components ‖t_i‖ ≤ R_i
(:func:`gfobench.problems.check.component_radii`, a consequence of σ_i·(t) ≤ 0) and the
bound variable |τ| ≤ T = max_i R_i (at an optimum τ = max_i n_i·p_i or max_i ‖p_i‖, each
at most R_i). So d = (that right-hand side) ≤ f* for *any* z and x̂ — a poor pair only
gives a loose bound — and the reference's proven gap is f(t) − d at its forces t. As in
:mod:`gfobench.benchmarks.pyramid_bounds`, the evaluation of r and of the inner products
carries a floating-point allowance, so that d holds as computed. Forces in N, τ in N,
f in N (min-max, total) or N² (min-norm).
"""

from __future__ import annotations

import math

import numpy as np
import scipy.sparse as sp

from gfobench.problems import Grasp
from gfobench.problems.check import component_radii
from gfobench.problems.conic import ConicData

from .pyramid_bounds import ROUNDING, fsum_dot


def dual_cone_point(data: ConicData, z: np.ndarray) -> np.ndarray:
    """z (rows,) moved into the dual cone K* of ``data``'s cones: zero-cone entries are
    free, non-negative ones clipped at 0, and each second-order block (h, v) gets
    h ≥ ‖v‖ (raised by a rounding allowance)."""
    out = np.asarray(z, dtype=float).copy()
    row = 0
    for kind, dim in data.cones:
        block = out[row : row + dim]
        if kind == "nonneg":
            np.maximum(block, 0.0, out=block)
        elif kind == "soc":
            block[0] = max(block[0], float(np.linalg.norm(block[1:])) * (1 + 4 * ROUNDING))
        row += dim
    return out


def refit(A_eq: sp.spmatrix, r: np.ndarray) -> np.ndarray:
    """δ (eq_rows,) minimizing ‖r + A_eqᵀ δ‖: the equality duals' correction that leaves
    the least residual (any δ keeps the bound valid)."""
    return np.linalg.lstsq(A_eq.toarray().T, -r, rcond=None)[0]


def dual_lower_bound(grasp: Grasp, data: ConicData, P: sp.spmatrix, q: np.ndarray,
                     x: np.ndarray, z: np.ndarray) -> float:
    """A rigorous lower bound d ≤ f* of ``min ½xᵀPx + qᵀx s.t. b − A x ∈ K``.

    Parameters
    ----------
    data : the conic data (its A, b and cones; its only variables t, the bound τ and a
        shared margin s; with s, d bounds the margin problem's −s* only where s* ≥ 0, so
        s* ≤ max(0, −d)).
    P : (n_var, n_var) positive semidefinite;  q : (n_var,).
    x : (n_var,) any point (the primal solution gives the tightest bound).
    z : (rows,) any dual vector; it is moved into K* first (:func:`dual_cone_point`).

    Returns d of the module docstring, less its rounding allowance.
    """
    margin = int(data.margin_columns.max()) if data.margin_columns.size else -1
    extra = [c for c in range(data.n_t, data.n_var) if c not in (data.bound_column, margin)]
    if extra or (margin >= 0 and np.any(data.margin_columns != margin)):
        raise ValueError("the bound covers the forces, the bound variable τ and one shared "
                         "margin s only")
    x = np.asarray(x, dtype=float)
    z = dual_cone_point(data, z)
    A = sp.csr_matrix(data.A)
    P = sp.csr_matrix(P)
    Px = P @ x
    r = Px + q + A.T @ z
    if data.eq_rows:  # the equality duals are free: cancel r's part in range(Grᵀ)
        z[: data.eq_rows] += refit(A[: data.eq_rows], r)
        r = Px + q + A.T @ z
    slack = ROUNDING * (abs(P) @ np.abs(x) + np.abs(q) + abs(A).T @ np.abs(z) + np.abs(r))
    if P.nnz:  # P = I (min-norm): min_x ½‖x‖² + (q + Aᵀz)ᵀx = −½‖q + Aᵀz‖², no box
        if not np.array_equal(P.diagonal(), np.ones(data.n_var)) or P.nnz != data.n_var:
            raise ValueError("the bound takes P = 0 or P = I")
        linear, err = fsum_dot(data.b, z)
        gradient = np.abs(r - Px) + slack + ROUNDING * np.abs(x)
        squares = math.fsum(gradient**2) * (1 + 4 * ROUNDING)
        d = -0.5 * squares - linear
        return d - err - ROUNDING * abs(d)
    R = component_radii(grasp) * (1 + ROUNDING)
    o = grasp.offsets
    spread = math.fsum(
        (float(np.linalg.norm(r[o[i]:o[i + 1]])) * (1 + ROUNDING)
         + float(np.linalg.norm(slack[o[i]:o[i + 1]]))) * float(R[i])
        for i in range(grasp.n_contacts))
    if data.bound_column >= 0:
        c = data.bound_column
        spread += (abs(float(r[c])) + float(slack[c])) * float(np.max(R))
    if margin >= 0:  # s ∈ [0, max fmax]: min over it of r_s·s is min(0, r_s)·max fmax
        cap = grasp.force_scale * (1 + ROUNDING)
        spread += (max(0.0, -float(r[margin])) + float(slack[margin])) * cap
    quadratic, err1 = fsum_dot(x, Px)
    err1 += ROUNDING * float(np.abs(x) @ (abs(P) @ np.abs(x)))
    linear, err2 = fsum_dot(data.b, z)
    d = -0.5 * quadratic - linear - spread * (1 + ROUNDING)
    return d - 0.5 * err1 - err2 - ROUNDING * abs(d)
