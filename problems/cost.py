"""The paper's barrier cost V_κ (eq. 14, with erratum 1 of docs/errata.md).

``φ_κ(σ) = 1/(2σ²)`` for σ < −κ and ``aσ² + bσ + c`` otherwise, with a = 3/(2κ⁴),
b = 4/κ³, c = 3/κ², so that φ_κ is C² at σ = −κ; φ_0 is +∞ for σ ≥ 0.
``V_κ(t) = Σ_ij ω_ij φ_κ(σ_ij(t))``. κ is absolute here [N]; solvers set
κ = κ_rel · min_i fmin_i.

The formulas live in the scalar kernels ``phi_at`` (φ and its σ-derivatives) and
``phi_dkappa_at`` (∂φ'_κ/∂κ), and in the per-contact ``contact_value_at``,
``contact_cost_at`` and ``contact_cost_dkappa_at``, which address their inputs and outputs
by index (no allocation, no array views — what compiled inner loops need); ``phi`` and
``contact_cost`` are their vectorized forms. ``hard_cost_at`` is ``contact_cost_at`` of a
hard-finger contact in closed form, scalars in and out (the hot loops of the Newton
kernels and the batch lanes). All are numba-compatible.
"""

import numpy as np

from ._jit import njit
from .sigma import hard_rows, soft_rows

#: default relative margin κ_rel (κ = κ_rel · min fmin; the paper's 1e-2 N at fmin = 1 N)
KAPPA_REL = 1e-2


@njit
def phi_at(s, kappa):
    """φ_κ(σ), φ'_κ(σ), φ''_κ(σ) at one σ = ``s`` [N] for κ = ``kappa`` ≥ 0 [N].

    For κ = 0 and σ ≥ 0 all three are +∞."""
    if s < -kappa:
        v = 1.0 / s
        v2 = v * v
        return 0.5 * v2, -v2 * v, 3.0 * v2 * v2
    if kappa > 0.0:
        k2 = kappa * kappa
        a = 1.5 / (k2 * k2)
        b = 4.0 / (k2 * kappa)
        c = 3.0 / k2
        return (a * s + b) * s + c, 2.0 * a * s + b, 2.0 * a
    return np.inf, np.inf, np.inf


#: φ_κ inlined at numba's IR level (the same source), so that no call is left in the loops
#: that use it: a call stops LLVM's loop vectorizer
phi_inline = njit(getattr(phi_at, "py_func", phi_at), inline=True)


@njit
def phi_dkappa_at(s, kappa):
    """∂φ'_κ(σ)/∂κ at σ = ``s`` for κ > 0: −12(σ + κ)/κ⁵ where σ ≥ −κ, else 0 [N⁻⁴]."""
    if s < -kappa:
        return 0.0
    return -12.0 * (s + kappa) / kappa**5


@njit
def phi(S, kappa):
    """φ_κ and its first two derivatives, elementwise.

    Parameters
    ----------
    S : array of σ values [N]; kappa : κ ≥ 0 [N].

    Returns
    -------
    (φ, φ', φ'') arrays shaped like S; for κ = 0 and σ ≥ 0 all three are +∞.
    """
    flat = np.ascontiguousarray(S).reshape(-1)
    f = np.empty(flat.shape[0])
    f1 = np.empty(flat.shape[0])
    f2 = np.empty(flat.shape[0])
    for i in range(flat.shape[0]):
        f[i], f1[i], f2[i] = phi_at(flat[i], kappa)
    return f.reshape(S.shape), f1.reshape(S.shape), f2.reshape(S.shape)


@njit
def contact_value_at(S, W, i, J, kappa):
    """Σ_j ω_ij φ_κ(σ_j) of contact i: S (≥J,) its σ_j, W (·, ≥J) the weights (row i),
    J its constraint count. +∞ outside the interior when κ = 0."""
    V = 0.0
    for j in range(J):
        V += W[i, j] * phi_at(S[j], kappa)[0]
    return V


@njit
def contact_cost_at(S, D, Hs, W, i, J, d, kappa, g, o, Hb):
    """Σ_j ω_ij φ_κ(σ_j) of contact i, with its gradient and Hessian written in place.

    Parameters
    ----------
    S : (≥J,) σ_j;  D : (≥J, ≥d) ∂σ_j/∂x;  Hs : (≥J, ≥d, ≥d) ∂²σ_j/∂x²;
    W : (·, ≥J) weights, row i;  J, d : the contact's constraint and component counts;
    kappa : κ [N];  g : out, the gradient in g[o : o + d];
    Hb : out, the Hessian block in Hb[i, :d, :d].

    Returns
    -------
    The contact's cost (+∞ outside the interior when κ = 0).
    """
    V = 0.0
    for a in range(d):
        g[o + a] = 0.0
        for b in range(a + 1):
            Hb[i, a, b] = 0.0
    for j in range(J):
        f, f1, f2 = phi_at(S[j], kappa)
        V += W[i, j] * f
        w1 = W[i, j] * f1
        w2 = W[i, j] * f2
        for a in range(d):
            g[o + a] += w1 * D[j, a]
            w2a = w2 * D[j, a]
            for b in range(a + 1):
                Hb[i, a, b] += w2a * D[j, b] + w1 * Hs[j, a, b]
    for a in range(d):
        for b in range(a):
            Hb[i, b, a] = Hb[i, a, b]
    return V


@njit(inline=True)
def hard_cost_at(p0, p1, p2, n0, n1, n2, alpha, fmin, fmax, w0, w1, w2, kappa):
    """Σ_j ω_j φ_κ(σ_j) of one hard-finger contact at p, with its gradient and Hessian in
    p: what :func:`contact_cost_at` gives with σ and its derivatives from
    :func:`gfobench.problems.sigma.hard_at` (to rounding), in closed form.

    p0, p1, p2 : the force p [N];  n0, n1, n2 : the unit inward normal;  alpha : α;
    fmin, fmax : [N];  w0, w1, w2 : the weights ω_j;  kappa : κ [N].

    With u = p/‖p‖ the three σ have the gradients u, −n, αu − n and the Hessians
    (I − uuᵀ)/‖p‖, 0, α(I − uuᵀ)/‖p‖, so the gradient is Σ_j ω_j φ'_j ∂σ_j and the Hessian
    Σ_j ω_j φ''_j ∂σ_j ∂σ_jᵀ + (ω_0 φ'_0 + α ω_2 φ'_2)(I − uuᵀ)/‖p‖.

    Returns
    -------
    (V, g0, g1, g2, H00, H10, H20, H11, H21, H22): the cost, the gradient and the lower
    triangle of the symmetric Hessian (+∞ or NaN outside the interior when κ = 0; NaN
    derivatives at p = 0).
    """
    r = np.sqrt(p0 * p0 + p1 * p1 + p2 * p2)
    u0, u1, u2 = p0 / r, p1 / r, p2 / r
    s0, s1, s2 = hard_rows(r, p0 * n0 + p1 * n1 + p2 * n2, alpha, fmin, fmax)
    f0, a0, h0 = phi_inline(s0, kappa)
    f1, a1, h1 = phi_inline(s1, kappa)
    f2, a2, h2 = phi_inline(s2, kappa)
    a0, a1, a2 = w0 * a0, w1 * a1, w2 * a2
    h0, h1, h2 = w0 * h0, w1 * h1, w2 * h2
    cu = a0 + alpha * a2
    g0, g1, g2 = cu * u0 - (a1 + a2) * n0, cu * u1 - (a1 + a2) * n1, cu * u2 - (a1 + a2) * n2
    d0, d1, d2 = alpha * u0 - n0, alpha * u1 - n1, alpha * u2 - n2
    c = cu / r
    H00 = h0 * u0 * u0 + h1 * n0 * n0 + h2 * d0 * d0 + c * (1.0 - u0 * u0)
    H10 = h0 * u1 * u0 + h1 * n1 * n0 + h2 * d1 * d0 - c * u1 * u0
    H20 = h0 * u2 * u0 + h1 * n2 * n0 + h2 * d2 * d0 - c * u2 * u0
    H11 = h0 * u1 * u1 + h1 * n1 * n1 + h2 * d1 * d1 + c * (1.0 - u1 * u1)
    H21 = h0 * u2 * u1 + h1 * n2 * n1 + h2 * d2 * d1 - c * u2 * u1
    H22 = h0 * u2 * u2 + h1 * n2 * n2 + h2 * d2 * d2 + c * (1.0 - u2 * u2)
    return w0 * f0 + w1 * f1 + w2 * f2, g0, g1, g2, H00, H10, H20, H11, H21, H22


@njit(inline=True)
def soft_cost_at(p0, p1, p2, m, n0, n1, n2, alpha, fmin, fmax, e, w0, w1, w2, kappa):
    """Σ_j ω_j φ_κ(σ_j) of one soft-finger contact at x = (p, m), with its gradient and
    Hessian in x: what :func:`contact_cost_at` gives with σ and its derivatives from
    :func:`gfobench.problems.sigma.soft_at` (to rounding), in closed form.

    p0, p1, p2 : the force p [N];  m : the torsional moment about n [N·m];  n0, n1, n2 :
    the unit inward normal;  alpha : α;  fmin, fmax : [N];  e : μ_τ/μ [m];  w0, w1, w2 :
    the weights ω_j;  kappa : κ [N].

    With u = p/‖p‖, ρ = ‖(p, m/e)‖ and q = (p/ρ, m/(e²ρ)) the three σ have the gradients
    (u, 0), (−n, 0), αq − (n, 0) and the Hessians (I − uuᵀ)/‖p‖ on the p block, 0 and
    α(M − qqᵀ)/ρ with M = diag(1, 1, 1, 1/e²), so the gradient is Σ_j ω_j φ'_j ∂σ_j and
    the Hessian Σ_j ω_j φ''_j ∂σ_j ∂σ_jᵀ plus those curvatures weighted by ω_j φ'_j.

    Returns
    -------
    (V, g0, g1, g2, g3, H00, H10, H20, H30, H11, H21, H31, H22, H32, H33): the cost, the
    gradient and the lower triangle of the symmetric 4×4 Hessian (+∞ or NaN outside the
    interior when κ = 0; NaN derivatives at p = 0).
    """
    r = np.sqrt(p0 * p0 + p1 * p1 + p2 * p2)
    me = m / e
    rho = np.sqrt(r * r + me * me)
    u0, u1, u2 = p0 / r, p1 / r, p2 / r
    q0, q1, q2, q3 = p0 / rho, p1 / rho, p2 / rho, me / (e * rho)
    s0, s1, s2 = soft_rows(r, rho, p0 * n0 + p1 * n1 + p2 * n2, alpha, fmin, fmax)
    f0, a0, h0 = phi_inline(s0, kappa)
    f1, a1, h1 = phi_inline(s1, kappa)
    f2, a2, h2 = phi_inline(s2, kappa)
    a0, a1, a2 = w0 * a0, w1 * a1, w2 * a2
    h0, h1, h2 = w0 * h0, w1 * h1, w2 * h2
    an = a1 + a2
    aq = alpha * a2
    g0 = a0 * u0 - an * n0 + aq * q0
    g1 = a0 * u1 - an * n1 + aq * q1
    g2 = a0 * u2 - an * n2 + aq * q2
    g3 = aq * q3
    d0, d1, d2, d3 = alpha * q0 - n0, alpha * q1 - n1, alpha * q2 - n2, alpha * q3
    c, k = a0 / r, aq / rho
    H00 = h0 * u0 * u0 + h1 * n0 * n0 + h2 * d0 * d0 + c * (1.0 - u0 * u0) + k * (1.0 - q0 * q0)
    H10 = h0 * u1 * u0 + h1 * n1 * n0 + h2 * d1 * d0 - c * u1 * u0 - k * q1 * q0
    H20 = h0 * u2 * u0 + h1 * n2 * n0 + h2 * d2 * d0 - c * u2 * u0 - k * q2 * q0
    H11 = h0 * u1 * u1 + h1 * n1 * n1 + h2 * d1 * d1 + c * (1.0 - u1 * u1) + k * (1.0 - q1 * q1)
    H21 = h0 * u2 * u1 + h1 * n2 * n1 + h2 * d2 * d1 - c * u2 * u1 - k * q2 * q1
    H22 = h0 * u2 * u2 + h1 * n2 * n2 + h2 * d2 * d2 + c * (1.0 - u2 * u2) + k * (1.0 - q2 * q2)
    H30 = h2 * d3 * d0 - k * q3 * q0
    H31 = h2 * d3 * d1 - k * q3 * q1
    H32 = h2 * d3 * d2 - k * q3 * q2
    H33 = h2 * d3 * d3 + k * (1.0 / (e * e) - q3 * q3)
    return (w0 * f0 + w1 * f1 + w2 * f2, g0, g1, g2, g3, H00, H10, H20, H30, H11, H21, H31,
            H22, H32, H33)


@njit
def contact_cost_dkappa_at(S, D, W, i, J, d, kappa, out, o):
    """∂²V_κ/∂x∂κ of contact i, Σ_j ω_ij ∂φ'_κ(σ_j)/∂κ · ∂σ_j/∂x, written into
    out[o : o + d] (arguments as in :func:`contact_cost_at`; κ > 0) [N⁻³ per unit of x]."""
    for a in range(d):
        out[o + a] = 0.0
    for j in range(J):
        w = W[i, j] * phi_dkappa_at(S[j], kappa)
        if w != 0.0:
            for a in range(d):
                out[o + a] += w * D[j, a]


@njit
def contact_cost(S, D, Hs, W, kappa):
    """Σ_j ω_ij φ_κ(σ_ij) for the k contacts of one model, with derivatives in t.

    Parameters
    ----------
    S : (k, J) σ_ij;  D : (k, J, d) ∂σ/∂x;  Hs : (k, J, d, d) ∂²σ/∂x²;
    W : (k, J) weights ω_ij;  kappa : κ [N].

    Returns
    -------
    V : (k,) each contact's cost;  g : (k, d) its gradient;  H : (k, d, d) its Hessian
    (the Hessian of V in t is block diagonal with these blocks).
    """
    k, J, d = D.shape
    V = np.empty(k)
    g = np.empty((k, d))
    H = np.empty((k, d, d))
    flat = g.reshape(-1)
    for i in range(k):
        V[i] = contact_cost_at(S[i], D[i], Hs[i], W, i, J, d, kappa, flat, i * d, H)
    return V, g, H
