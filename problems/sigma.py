"""The constraint functions σ_ij(t) ≤ 0 of paper eq. (12), with gradients and Hessians.

This module is the only place σ is written. The formulas live in one per-contact kernel
per model — ``hard_values_at``/``hard_at``, ``soft_values_at``/``soft_at``,
``frictionless_values_at``/``frictionless_at``: σ alone, or σ with its derivatives, of
one contact given as scalars and written into caller-provided arrays. They allocate
nothing and take no array views, which is what compiled inner loops need (numba's
reference counting of views costs more than the arithmetic). The vectorized functions
``sigma_hard``, ``sigma_soft`` and ``sigma_frictionless`` handle all ``k`` contacts of one
model by looping over them. All are written in the numpy subset numba compiles, so the
same source serves the numba kernels and the pure-numpy path.

Rows j (docs/model.md, "The constraint functions σ"):

* ``hard``:   ‖p‖ − fmax,   fmin − n·p,   α‖p‖ − n·p
* ``soft``:   ‖p‖ − fmax,   fmin − n·p,   α‖(p, m/e)‖ − n·p   (e = μ_τ/μ)
* ``frictionless``: λ − fmax,   fmin − λ

All forces in N, torsions in N·m, e in m. ‖p‖ has a kink at p = 0: callers keep p ≠ 0.
Outputs may be larger than a model needs (one padded scratch S (3,), D (3, 4),
H (3, 4, 4) serves every model); only the leading entries are written.
"""

import numpy as np

from ._jit import njit


@njit
def hard_values_at(p0, p1, p2, n0, n1, n2, alpha, fmin, fmax, S):
    """σ of one hard-finger contact, written into S[:3] [N].

    Parameters
    ----------
    p0, p1, p2 : the force on the object p [N];  n0, n1, n2 : the unit inward normal n;
    alpha : α = (1+μ²)^(-1/2);  fmin, fmax : force limits [N];  S : out.
    """
    r = np.sqrt(p0 * p0 + p1 * p1 + p2 * p2)
    pn = p0 * n0 + p1 * n1 + p2 * n2
    S[0], S[1], S[2] = hard_rows(r, pn, alpha, fmin, fmax)


@njit(inline=True)
def hard_rows(r, pn, alpha, fmin, fmax):
    """The three σ of a hard-finger contact from r = ‖p‖ and pn = n·p [N], as a tuple
    (for the lane loops of the batch kernels, which keep no scratch arrays)."""
    return r - fmax, fmin - pn, alpha * r - pn


@njit
def hard_at(p0, p1, p2, n0, n1, n2, alpha, fmin, fmax, S, D, H):
    """σ of one hard-finger contact with its derivatives (arguments as in
    :func:`hard_values_at`): S[:3] σ_j, D[:3, :3] ∂σ_j/∂p, H[:3, :3, :3] ∂²σ_j/∂p²."""
    hard_values_at(p0, p1, p2, n0, n1, n2, alpha, fmin, fmax, S)
    r = np.sqrt(p0 * p0 + p1 * p1 + p2 * p2)
    u = (p0 / r, p1 / r, p2 / r)
    nrm = (n0, n1, n2)
    for a in range(3):
        D[0, a] = u[a]
        D[1, a] = -nrm[a]
        D[2, a] = alpha * u[a] - nrm[a]
        for b in range(3):
            curvature = ((1.0 if a == b else 0.0) - u[a] * u[b]) / r
            H[0, a, b] = curvature
            H[1, a, b] = 0.0
            H[2, a, b] = alpha * curvature


@njit
def soft_values_at(p0, p1, p2, m, n0, n1, n2, alpha, fmin, fmax, e, S):
    """σ of one soft-finger contact (elliptic friction model), written into S[:3].

    Parameters
    ----------
    p0, p1, p2 : the force p [N];  m : the torsional moment about n [N·m];
    n0, n1, n2 : the unit inward normal;  alpha : α;  fmin, fmax : [N];
    e : e = μ_τ/μ [m];  S : out.
    """
    r = np.sqrt(p0 * p0 + p1 * p1 + p2 * p2)
    pn = p0 * n0 + p1 * n1 + p2 * n2
    me = m / e
    S[0], S[1], S[2] = soft_rows(r, np.sqrt(r * r + me * me), pn, alpha, fmin, fmax)


@njit(inline=True)
def soft_rows(r, rho, pn, alpha, fmin, fmax):
    """The three σ of a soft-finger contact from r = ‖p‖, ρ = ‖(p, m/e)‖ and pn = n·p [N],
    as a tuple (for the closed-form cost, :func:`gfobench.problems.cost.soft_cost_at`)."""
    return r - fmax, fmin - pn, alpha * rho - pn


@njit
def soft_at(p0, p1, p2, m, n0, n1, n2, alpha, fmin, fmax, e, S, D, H):
    """σ of one soft-finger contact with its derivatives (arguments as in
    :func:`soft_values_at`): S[:3], D[:3, :4], H[:3, :4, :4] in x = (p, m)."""
    soft_values_at(p0, p1, p2, m, n0, n1, n2, alpha, fmin, fmax, e, S)
    r = np.sqrt(p0 * p0 + p1 * p1 + p2 * p2)
    me = m / e
    rho = np.sqrt(r * r + me * me)
    x = (p0, p1, p2)
    nrm = (n0, n1, n2)
    # ∂ρ/∂x with ρ = ‖(p, m/e)‖, and the metric diag(1, 1, 1, 1/e²) of its Hessian
    grad_rho = (p0 / rho, p1 / rho, p2 / rho, me / (e * rho))
    for a in range(4):
        if a < 3:
            D[0, a] = x[a] / r
            D[1, a] = -nrm[a]
            D[2, a] = alpha * grad_rho[a] - nrm[a]
        else:
            D[0, a] = 0.0
            D[1, a] = 0.0
            D[2, a] = alpha * grad_rho[a]
        for b in range(4):
            if a < 3 and b < 3:
                H[0, a, b] = ((1.0 if a == b else 0.0) - x[a] * x[b] / (r * r)) / r
            else:
                H[0, a, b] = 0.0
            H[1, a, b] = 0.0
            metric = 0.0 if a != b else (1.0 if a < 3 else 1.0 / (e * e))
            H[2, a, b] = alpha * (metric - grad_rho[a] * grad_rho[b]) / rho


@njit
def frictionless_values_at(lam, fmin, fmax, S):
    """σ of one frictionless contact with normal force magnitude λ = ``lam`` [N],
    written into S[:2]."""
    S[0] = lam - fmax
    S[1] = fmin - lam


@njit
def frictionless_at(lam, fmin, fmax, S, D, H):
    """σ of one frictionless contact with its derivatives: S[:2], D[:2, :1],
    H[:2, :1, :1] (zero: both rows are affine)."""
    frictionless_values_at(lam, fmin, fmax, S)
    D[0, 0] = 1.0
    D[1, 0] = -1.0
    H[0, 0, 0] = 0.0
    H[1, 0, 0] = 0.0


@njit
def sigma_hard(P, N, alpha, fmin, fmax):
    """σ of hard-finger contacts.

    Parameters
    ----------
    P : (k, 3) forces on the object [N]; N : (k, 3) unit inward normals;
    alpha : (k,) α = (1+μ²)^(-1/2); fmin, fmax : (k,) force limits [N].

    Returns
    -------
    S : (k, 3) σ_ij [N];  D : (k, 3, 3) ∂σ_ij/∂p;  H : (k, 3, 3, 3) ∂²σ_ij/∂p².
    """
    k = P.shape[0]
    S = np.empty((k, 3))
    D = np.empty((k, 3, 3))
    H = np.empty((k, 3, 3, 3))
    for i in range(k):
        hard_at(P[i, 0], P[i, 1], P[i, 2], N[i, 0], N[i, 1], N[i, 2], alpha[i], fmin[i],
                fmax[i], S[i], D[i], H[i])
    return S, D, H


@njit
def sigma_soft(X, N, alpha, fmin, fmax, e):
    """σ of soft-finger contacts (elliptic friction model).

    Parameters
    ----------
    X : (k, 4) contact wrenches (p [N], m [N·m]); N : (k, 3) unit inward normals;
    alpha : (k,); fmin, fmax : (k,) [N]; e : (k,) e = μ_τ/μ [m].

    Returns
    -------
    S : (k, 3);  D : (k, 3, 4);  H : (k, 3, 4, 4).
    """
    k = X.shape[0]
    S = np.empty((k, 3))
    D = np.empty((k, 3, 4))
    H = np.empty((k, 3, 4, 4))
    for i in range(k):
        soft_at(X[i, 0], X[i, 1], X[i, 2], X[i, 3], N[i, 0], N[i, 1], N[i, 2], alpha[i],
                fmin[i], fmax[i], e[i], S[i], D[i], H[i])
    return S, D, H


@njit
def sigma_frictionless(X, fmin, fmax):
    """σ of frictionless contacts.

    Parameters
    ----------
    X : (k, 1) normal force magnitudes λ [N]; fmin, fmax : (k,) [N].

    Returns
    -------
    S : (k, 2);  D : (k, 2, 1);  H : (k, 2, 1, 1) (zero: both rows are affine).
    """
    k = X.shape[0]
    S = np.empty((k, 2))
    D = np.empty((k, 2, 1))
    H = np.empty((k, 2, 1, 1))
    for i in range(k):
        frictionless_at(X[i, 0], fmin[i], fmax[i], S[i], D[i], H[i])
    return S, D, H
