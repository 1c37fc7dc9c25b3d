"""σ and V_κ at a point, with their derivatives, for the compiled Newton kernels (the shared
arguments of :mod:`.layout_kernels`). σ comes from :mod:`gfobench.problems.sigma`, φ_κ and the
per-contact cost from :mod:`gfobench.problems.cost`: nothing of the model is rewritten here.
"""

import numpy as np

from gfobench.problems._jit import njit
from gfobench.problems.contacts import COMPONENTS, HARD, SOFT
from gfobench.problems.cost import (
    contact_cost_at,
    contact_cost_dkappa_at,
    contact_value_at,
    hard_cost_at,
    soft_cost_at,
)
from gfobench.problems.sigma import (
    frictionless_at,
    frictionless_values_at,
    hard_at,
    hard_values_at,
    soft_at,
    soft_values_at,
)

from .layout_kernels import GEO_MODELS, GEO_OFFSETS, GEO_WEIGHTS


@njit(inline=True)
def contact_values(i, t, geo, S):
    """σ_ij of contact i at t into S (3,); returns the contact's constraint count J."""
    models, offsets, normals, alpha, fmin, fmax, e, weights = geo
    o = offsets[i]
    if models[i] == HARD:
        hard_values_at(t[o], t[o + 1], t[o + 2], normals[i, 0], normals[i, 1], normals[i, 2],
                       alpha[i], fmin[i], fmax[i], S)
        return 3
    if models[i] == SOFT:
        soft_values_at(t[o], t[o + 1], t[o + 2], t[o + 3], normals[i, 0], normals[i, 1],
                       normals[i, 2], alpha[i], fmin[i], fmax[i], e[i], S)
        return 3
    frictionless_values_at(t[o], fmin[i], fmax[i], S)
    return 2


@njit(inline=True)
def contact_sigma(i, t, geo, S, D, H):
    """σ_ij of contact i at t with its derivatives, into the padded scratch S (3,),
    D (3, 4), H (3, 4, 4); returns the contact's constraint count J."""
    models, offsets, normals, alpha, fmin, fmax, e, weights = geo
    o = offsets[i]
    if models[i] == HARD:
        hard_at(t[o], t[o + 1], t[o + 2], normals[i, 0], normals[i, 1], normals[i, 2],
                alpha[i], fmin[i], fmax[i], S, D, H)
        return 3
    if models[i] == SOFT:
        soft_at(t[o], t[o + 1], t[o + 2], t[o + 3], normals[i, 0], normals[i, 1],
                normals[i, 2], alpha[i], fmin[i], fmax[i], e[i], S, D, H)
        return 3
    frictionless_at(t[o], fmin[i], fmax[i], S, D, H)
    return 2


@njit(inline=True)
def barrier_value(t, kappa, geo, scr):
    """V_κ(t) (+∞ outside the interior when κ = 0; NaN at p = 0)."""
    weights = geo[GEO_WEIGHTS]
    S = scr[0]
    V = 0.0
    for i in range(geo[GEO_MODELS].shape[0]):
        J = contact_values(i, t, geo, S)
        V += contact_value_at(S, weights, i, J, kappa)
    return V


@njit(inline=True)
def put_block(Hb, i, H00, H10, H20, H11, H21, H22):
    """Hb[i, :3, :3] ← the symmetric 3×3 block with lower triangle H00, H10, H20, H11,
    H21, H22."""
    Hb[i, 0, 0], Hb[i, 1, 1], Hb[i, 2, 2] = H00, H11, H22
    Hb[i, 1, 0] = Hb[i, 0, 1] = H10
    Hb[i, 2, 0] = Hb[i, 0, 2] = H20
    Hb[i, 2, 1] = Hb[i, 1, 2] = H21


@njit(inline=True)
def hard_derivatives(i, t, kappa, geo, g, Hb):
    """The cost of hard contact i at t, its gradient written into g[o : o + 3] and its
    Hessian block into Hb[i, :3, :3] (o its offset in t), by the closed form
    :func:`gfobench.problems.cost.hard_cost_at`."""
    models, offsets, normals, alpha, fmin, fmax, e, weights = geo
    o = offsets[i]
    V, g[o], g[o + 1], g[o + 2], H00, H10, H20, H11, H21, H22 = hard_cost_at(
        t[o], t[o + 1], t[o + 2], normals[i, 0], normals[i, 1], normals[i, 2], alpha[i],
        fmin[i], fmax[i], weights[i, 0], weights[i, 1], weights[i, 2], kappa)
    put_block(Hb, i, H00, H10, H20, H11, H21, H22)
    return V


@njit(inline=True)
def soft_derivatives(i, t, kappa, geo, g, Hb):
    """The cost of soft contact i at t, its gradient written into g[o : o + 4] and its
    Hessian block into Hb[i, :4, :4] (o its offset in t), by the closed form
    :func:`gfobench.problems.cost.soft_cost_at`."""
    models, offsets, normals, alpha, fmin, fmax, e, weights = geo
    o = offsets[i]
    (V, g[o], g[o + 1], g[o + 2], g[o + 3], H00, H10, H20, H30, H11, H21, H31, H22, H32,
     H33) = soft_cost_at(t[o], t[o + 1], t[o + 2], t[o + 3], normals[i, 0], normals[i, 1],
                         normals[i, 2], alpha[i], fmin[i], fmax[i], e[i], weights[i, 0],
                         weights[i, 1], weights[i, 2], kappa)
    put_block(Hb, i, H00, H10, H20, H11, H21, H22)
    Hb[i, 3, 0] = Hb[i, 0, 3] = H30
    Hb[i, 3, 1] = Hb[i, 1, 3] = H31
    Hb[i, 3, 2] = Hb[i, 2, 3] = H32
    Hb[i, 3, 3] = H33
    return V


@njit(inline=True)
def barrier_derivatives(t, kappa, geo, scr, g, Hb):
    """V_κ(t), with its gradient written into g (m,) and its Hessian blocks into Hb (hard
    and soft contacts in closed form, frictionless ones through σ's derivatives)."""
    models, offsets, weights = geo[GEO_MODELS], geo[GEO_OFFSETS], geo[GEO_WEIGHTS]
    S, D, H = scr
    V = 0.0
    for i in range(models.shape[0]):
        if models[i] == HARD:
            V += hard_derivatives(i, t, kappa, geo, g, Hb)
        elif models[i] == SOFT:
            V += soft_derivatives(i, t, kappa, geo, g, Hb)
        else:
            J = contact_sigma(i, t, geo, S, D, H)
            V += contact_cost_at(S, D, H, weights, i, J, COMPONENTS[models[i]], kappa, g,
                                 offsets[i], Hb)
    return V


@njit(inline=True)
def max_sigma(t, geo, scr):
    """max_ij σ_ij(t) [N]."""
    S = scr[0]
    worst = -np.inf
    for i in range(geo[GEO_MODELS].shape[0]):
        J = contact_values(i, t, geo, S)
        for j in range(J):
            worst = max(worst, S[j])
    return worst


@njit
def sigma_matrix(t, geo, scr):
    """Every σ_ij(t), (n, 3), NaN past a model's constraint count."""
    n = geo[GEO_MODELS].shape[0]
    S = scr[0]
    out = np.full((n, 3), np.nan)
    for i in range(n):
        J = contact_values(i, t, geo, S)
        for j in range(J):
            out[i, j] = S[j]
    return out


@njit
def kappa_gradient(t, kappa, geo, scr, out):
    """∂²V_κ/∂t∂κ at t, written into ``out`` (m,)."""
    models, offsets, weights = geo[GEO_MODELS], geo[GEO_OFFSETS], geo[GEO_WEIGHTS]
    S, D, H = scr
    for i in range(models.shape[0]):
        J = contact_sigma(i, t, geo, S, D, H)
        contact_cost_dkappa_at(S, D, weights, i, J, COMPONENTS[models[i]], kappa, out,
                               offsets[i])
