"""The paper's barrier cost V_κ (eq. 14, with erratum 1 of DESIGN.md).

``φ_κ(σ) = 1/(2σ²)`` for σ < −κ and ``aσ² + bσ + c`` otherwise, with a = 3/(2κ⁴),
b = 4/κ³, c = 3/κ², so that φ_κ is C² at σ = −κ; φ_0 is +∞ for σ ≥ 0.
``V_κ(t) = Σ_ij ω_ij φ_κ(σ_ij(t))``. κ is absolute here [N]; solvers set
κ = κ_rel · min_i fmin_i.

The kernels are numba-compatible and vectorized over the contacts of one model.
"""

import numpy as np

from ._jit import njit

#: default relative margin κ_rel (κ = κ_rel · min fmin; the paper's 1e-2 N at fmin = 1 N)
KAPPA_REL = 1e-2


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
    if kappa > 0.0:
        inner = S < -kappa
        s = np.minimum(S, -kappa)
        a = 1.5 / kappa**4
        b = 4.0 / kappa**3
        c = 3.0 / kappa**2
        f = np.where(inner, 0.5 / (s * s), (a * S + b) * S + c)
        f1 = np.where(inner, -1.0 / (s * s * s), 2.0 * a * S + b)
        f2 = np.where(inner, 3.0 / (s * s * s * s), 2.0 * a)
        return f, f1, f2
    inner = S < 0.0
    s = np.where(inner, S, -1.0)
    f = np.where(inner, 0.5 / (s * s), np.inf)
    f1 = np.where(inner, -1.0 / (s * s * s), np.inf)
    f2 = np.where(inner, 3.0 / (s * s * s * s), np.inf)
    return f, f1, f2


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
    f, f1, f2 = phi(S, kappa)
    V = np.sum(W * f, axis=1)
    g = np.zeros((k, d))
    H = np.zeros((k, d, d))
    for j in range(J):
        w1 = (W[:, j] * f1[:, j]).reshape((k, 1))
        w2 = (W[:, j] * f2[:, j]).reshape((k, 1, 1))
        Dj = np.ascontiguousarray(D[:, j, :])
        g += w1 * Dj
        H += w2 * (Dj.reshape((k, d, 1)) * Dj.reshape((k, 1, d))) + w1.reshape((k, 1, 1)) * Hs[:, j]
    return V, g, H
