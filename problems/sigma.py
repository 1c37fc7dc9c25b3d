"""The constraint functions σ_ij(t) ≤ 0 of paper eq. (12), with gradients and Hessians.

This module is the only place σ is written. Each function handles all contacts of one
model at once (``k`` contacts) and is written in the numpy subset numba compiles, so the
same source serves the numba kernels and the pure-numpy path.

Rows j (DESIGN.md, "Constraint functions"):

* ``hard``:   ‖p‖ − fmax,   fmin − n·p,   α‖p‖ − n·p
* ``soft``:   ‖p‖ − fmax,   fmin − n·p,   α‖(p, m/e)‖ − n·p   (e = μ_τ/μ)
* ``frictionless``: λ − fmax,   fmin − λ

All forces in N, torsions in N·m, e in m. ‖p‖ has a kink at p = 0: callers keep p ≠ 0.
"""

import numpy as np

from ._jit import njit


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
    r = np.sqrt(np.sum(P * P, axis=1))
    pn = np.sum(P * N, axis=1)
    u = P / r.reshape((k, 1))
    S = np.empty((k, 3))
    S[:, 0] = r - fmax
    S[:, 1] = fmin - pn
    S[:, 2] = alpha * r - pn
    D = np.empty((k, 3, 3))
    D[:, 0, :] = u
    D[:, 1, :] = -N
    D[:, 2, :] = alpha.reshape((k, 1)) * u - N
    curvature = (np.eye(3).reshape((1, 3, 3)) - u.reshape((k, 3, 1)) * u.reshape((k, 1, 3))) / (
        r.reshape((k, 1, 1))
    )
    H = np.zeros((k, 3, 3, 3))
    H[:, 0] = curvature
    H[:, 2] = alpha.reshape((k, 1, 1)) * curvature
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
    P = X[:, :3]
    m = X[:, 3]
    r = np.sqrt(np.sum(P * P, axis=1))
    pn = np.sum(P * N, axis=1)
    rho = np.sqrt(r * r + (m / e) ** 2)
    u = P / r.reshape((k, 1))
    S = np.empty((k, 3))
    S[:, 0] = r - fmax
    S[:, 1] = fmin - pn
    S[:, 2] = alpha * rho - pn
    D = np.zeros((k, 3, 4))
    D[:, 0, :3] = u
    D[:, 1, :3] = -N
    grad_rho = np.empty((k, 4))
    grad_rho[:, :3] = P / rho.reshape((k, 1))
    grad_rho[:, 3] = m / (e * e * rho)
    D[:, 2, :] = alpha.reshape((k, 1)) * grad_rho
    D[:, 2, :3] -= N
    H = np.zeros((k, 3, 4, 4))
    H[:, 0, :3, :3] = (
        np.eye(3).reshape((1, 3, 3)) - u.reshape((k, 3, 1)) * u.reshape((k, 1, 3))
    ) / r.reshape((k, 1, 1))
    metric = np.zeros((k, 4, 4))
    for a in range(3):
        metric[:, a, a] = 1.0
    metric[:, 3, 3] = 1.0 / (e * e)
    outer = grad_rho.reshape((k, 4, 1)) * grad_rho.reshape((k, 1, 4))
    H[:, 2] = alpha.reshape((k, 1, 1)) * (metric - outer) / rho.reshape((k, 1, 1))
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
    lam = X[:, 0]
    S = np.empty((k, 2))
    S[:, 0] = lam - fmax
    S[:, 1] = fmin - lam
    D = np.empty((k, 2, 1))
    D[:, 0, 0] = 1.0
    D[:, 1, 0] = -1.0
    return S, D, np.zeros((k, 2, 1, 1))
