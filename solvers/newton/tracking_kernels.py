"""Compiled kernels of the tracking laws (paper §5): one update per wrench sample with the
Newton core of :mod:`gfobench.solvers.newton.kernels` (its shared arguments ``geo``,
``GrT``, ``T``, ``scr``, ``work``). Used by :func:`gfobench.solvers.newton.tracking.track`.
"""

import numpy as np

from gfobench.problems._jit import njit

from .kernels import (
    W_BORDER,
    W_GRAD,
    W_HESS,
    W_STEP,
    barrier_derivatives,
    kkt_step,
)

#: the tracking laws
PREDICTOR, PAPER = 0, 1


@njit
def track_update(law, t, w_prev, w_new, gain, zeta_dt_max, kappa, geo, GrT, T, scr, work):
    """One update of a tracking law at a new wrench sample, t (m,) overwritten.

    ``PREDICTOR``: the corrected predictor ẏ = −H⁻¹(λ ∂V/∂y + ∂²V/∂y∂w ẇ) over one
    sample: with H, g at t, the step solves ``H Δt + Grᵀν = −gain·g``,
    ``Gr Δt = −(Gr t + wr(w_new))`` (gain = λΔt; wr(w) = Tᵀw).

    ``PAPER``: the paper's law (15) with ζ of (16): t is first carried to the new affine
    set with y fixed (t += Δt_p, Δt_p = −Grᵀ Tᵀ(w_new − w_prev), the least-norm
    particular solution's change), then ``t += ζΔt · Δt_N`` with Δt_N the Newton step at
    that point, ``ζΔt = gain + ∇Vᵀ Δt_p / λ²`` (∂V/∂wᵀẇ·Δt over gᵀH⁻¹g), clamped to
    [0, zeta_dt_max] (erratum 3).

    Returns ζΔt (NaN for the predictor).
    """
    g, Hb = work[W_GRAD], work[W_HESS]
    d = work[W_STEP]
    m, r = GrT.shape
    c = np.empty(r)
    if law == PREDICTOR:
        barrier_derivatives(t, kappa, geo, scr, g, Hb)
        for a in range(m):
            g[a] *= gain
        for k in range(r):
            v = 0.0
            for a in range(m):
                v += GrT[a, k] * t[a]
            for q in range(6):
                v += T[q, k] * w_new[q]
            c[k] = v
        ok, lam2, _ = kkt_step(g, c, Hb, GrT, geo, work, work[W_BORDER], 0.0, 1.0)
        if ok:
            for a in range(m):
                t[a] += d[a]
        return np.nan
    dwr = np.zeros(r)
    for k in range(r):
        for q in range(6):
            dwr[k] += T[q, k] * (w_new[q] - w_prev[q])
    shift = np.zeros(m)
    for a in range(m):
        for k in range(r):
            shift[a] -= GrT[a, k] * dwr[k]
        t[a] += shift[a]
    barrier_derivatives(t, kappa, geo, scr, g, Hb)
    dV = 0.0
    for a in range(m):
        dV += g[a] * shift[a]
    for k in range(r):
        c[k] = 0.0
    ok, lam2, _ = kkt_step(g, c, Hb, GrT, geo, work, work[W_BORDER], 0.0, 1.0)
    if not ok:
        return np.nan
    if lam2 > 0.0:
        zdt = gain + dV / lam2
    elif dV == 0.0:
        zdt = gain
    else:
        zdt = np.inf if dV > 0.0 else -np.inf
    zdt = min(max(zdt, 0.0), zeta_dt_max)
    for a in range(m):
        t[a] += zdt * d[a]
    return zdt


@njit
def reduced_gradient_norm(t, kappa, geo, GrT, scr, work):
    """‖∂V_κ/∂y‖ = ‖(I − GrᵀGr) ∇V_κ(t)‖ (y in any orthonormal basis of ker G)."""
    g, Hb = work[W_GRAD], work[W_HESS]
    barrier_derivatives(t, kappa, geo, scr, g, Hb)
    m, r = GrT.shape
    coef = np.zeros(r)
    for k in range(r):
        for a in range(m):
            coef[k] += GrT[a, k] * g[a]
    total = 0.0
    for a in range(m):
        v = g[a]
        for k in range(r):
            v -= GrT[a, k] * coef[k]
        total += v * v
    return np.sqrt(total)
