"""Compiled kernels of the tracking laws (paper §5): one update per wrench sample with the
Newton core of :mod:`gfobench.solvers.newton.kernels` (its shared arguments ``geo``,
``GrT``, ``T``, ``scr``, ``work``). Used by :func:`gfobench.solvers.newton.tracking.track`.
"""

import numpy as np

from gfobench.problems._jit import njit

from .layout_kernels import (
    GEO_ALPHA,
    GEO_E,
    GEO_FMAX,
    GEO_FMIN,
    GEO_MODELS,
    GEO_NORMALS,
    GEO_OFFSETS,
    GEO_WEIGHTS,
    W_BORDER,
    W_C,
    W_GRAD,
    W_HESS,
    W_STEP,
    W_TRIAL,
    WORK_ALIGN,
    work_from,
    work_size,
)
from .step_kernels import kkt_step, null_basis, null_space_step
from .value_kernels import barrier_derivatives

#: the tracking laws
PREDICTOR, PAPER = 0, 1

# -- the flat state of a tracker (:func:`make_state`) ----------------------------------
#: the integer state: the law, n, m = len(t), r = rank G, dk = dim ker G when the
#: predictor steps through the null space (m − r ≤ r; else −1), then the model codes (n,)
#: and the contacts' offsets in t (n + 1,)
I_LAW, I_N, I_M, I_R, I_DK, I_MODELS = range(6)
#: the float state's head: gain = λΔt, ζΔt_max, κ [N], then t (m,) from F_T on, and
#: after it the previous wrench (6,), GrT (m, r), T (6, r), the basis A (m, 6) of ker G
#: (:func:`gfobench.solvers.newton.kernels.null_basis`), the contacts' normals (n, 3),
#: α, fmin, fmax, e (n,), weights (n, 3), the σ scratch (3 + 12 + 48) and the Newton
#: work (:func:`gfobench.solvers.newton.kernels.work_from`, on a 32-byte boundary)
F_GAIN, F_ZETA_MAX, F_KAPPA, F_T = range(4)


def _float_sizes(n: int, m: int, r: int) -> tuple[int, ...]:
    """The float state's parts after its head, in order (see :data:`F_T`)."""
    return (m, 6, m * r, 6 * r, 6 * m, 3 * n, n, n, n, n, 3 * n, 3, 12, 48)


def make_state(law: int, gain: float, zeta_dt_max: float, kappa: float, geo, GrT, T, t):
    """The flat state (floats (·,), integers (·,)) of a tracker at t (m,): the law's
    parameters, the grasp's geometry ``geo``, its reduction GrT (m, r) and T (6, r), the
    previous wrench (zero until :func:`state_views`' caller sets it) and every scratch
    array an update needs, so that an update allocates nothing of its own and its
    compiled call takes three arguments."""
    models, offsets = geo[GEO_MODELS], geo[GEO_OFFSETS]
    n, (m, r) = len(models), GrT.shape
    head = F_T + sum(_float_sizes(n, m, r))
    start = -(-head // WORK_ALIGN) * WORK_ALIGN
    F = np.zeros(start + work_size(n, m))
    A = np.zeros((m, 6))
    dk = null_basis(GrT, A) if law == PREDICTOR else -1
    parts = (t, np.zeros(6), GrT, T, A, geo[GEO_NORMALS], geo[GEO_ALPHA], geo[GEO_FMIN],
             geo[GEO_FMAX], geo[GEO_E], geo[GEO_WEIGHTS])
    F[:F_T] = gain, zeta_dt_max, kappa
    o = F_T
    for part in parts:
        size = np.size(part)
        F[o:o + size] = np.ravel(part)
        o += size
    ints = np.concatenate([[law, n, m, r, dk], models, offsets]).astype(np.int64)
    return F, ints


@njit(inline=True)
def state_views(F, I):
    """The arrays of a flat state (:func:`make_state`) as views: (law, t, w_prev, gain,
    ζΔt_max, κ, geo, GrT, T, A, dk, scr, work)."""
    law, n, m, r = I[I_LAW], I[I_N], I[I_M], I[I_R]
    models = I[I_MODELS:I_MODELS + n]
    offsets = I[I_MODELS + n:I_MODELS + 2 * n + 1]
    o = F_T
    t = F[o:o + m]
    o += m
    w_prev = F[o:o + 6]
    o += 6
    GrT = F[o:o + m * r].reshape((m, r))
    o += m * r
    T = F[o:o + 6 * r].reshape((6, r))
    o += 6 * r
    A = F[o:o + 6 * m].reshape((m, 6))
    o += 6 * m
    normals = F[o:o + 3 * n].reshape((n, 3))
    o += 3 * n
    alpha = F[o:o + n]
    fmin = F[o + n:o + 2 * n]
    fmax = F[o + 2 * n:o + 3 * n]
    e = F[o + 3 * n:o + 4 * n]
    o += 4 * n
    weights = F[o:o + 3 * n].reshape((n, 3))
    o += 3 * n
    scr = (F[o:o + 3], F[o + 3:o + 15].reshape((3, 4)), F[o + 15:o + 63].reshape((3, 4, 4)))
    o += 63
    o = (o + WORK_ALIGN - 1) // WORK_ALIGN * WORK_ALIGN
    work = work_from(F[o:], n, m)
    geo = (models, offsets, normals, alpha, fmin, fmax, e, weights)
    return (law, t, w_prev, F[F_GAIN], F[F_ZETA_MAX], F[F_KAPPA], geo, GrT, T, A, I[I_DK],
            scr, work)


@njit
def state_update(F, I, w):
    """One update of the tracker whose flat state is (F, I) at the new wrench w (6,):
    :func:`track_update` with the law and parameters of the state, then w becomes the
    previous wrench. Returns ζΔt (NaN for the predictor)."""
    law, t, w_prev, gain, zeta_dt_max, kappa, geo, GrT, T, A, dk, scr, work = \
        state_views(F, I)
    if dk >= 0:
        predictor_null_space(t, w, gain, kappa, geo, GrT, T, A, dk, scr, work)
        zeta_dt = np.nan
    else:
        zeta_dt = track_update(law, t, w_prev, w, gain, zeta_dt_max, kappa, geo, GrT, T,
                               scr, work)
    for q in range(6):
        w_prev[q] = w[q]
    return zeta_dt


@njit
def state_gradient_norm(F, I):
    """:func:`reduced_gradient_norm` at the state's t."""
    law, t, w_prev, gain, zeta_dt_max, kappa, geo, GrT, T, A, dk, scr, work = \
        state_views(F, I)
    return reduced_gradient_norm(t, kappa, geo, GrT, scr, work)


@njit(inline=True)
def residual_at(t, w, GrT, T, out):
    """out (r,) ← Gr t + wr(w), wr(w) = Tᵀ w: the equality residual of t at the wrench w
    (6,), the correction both predictor steps take back to the new affine set."""
    m, r = GrT.shape
    for k in range(r):
        v = 0.0
        for a in range(m):
            v += GrT[a, k] * t[a]
        for q in range(6):
            v += T[q, k] * w[q]
        out[k] = v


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
        residual_at(t, w_new, GrT, T, c)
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
def predictor_null_space(t, w_new, gain, kappa, geo, GrT, T, A, dk, scr, work):
    """The ``PREDICTOR`` update of :func:`track_update` through the dk×dk reduced Hessian
    in the basis A (m, dk) of ker G (dk ≤ r; :func:`gfobench.solvers.newton.kernels.
    null_space_step`): the same step, Δt = Δt_c + A Δy with Δt_c = −Grᵀ c the least-norm
    correction onto {Gr Δt = −c}, c = Gr t + wr(w_new), and Δy = −(AᵀHA)⁻¹ Aᵀ(gain·g +
    H Δt_c), so that Aᵀ(H Δt + gain·g) = 0. t (m,) is overwritten; the Hessian blocks
    are kept when the reduced factor fails (t is then only corrected onto the set)."""
    g, Hb, dc = work[W_GRAD], work[W_HESS], work[W_TRIAL]
    models, offsets = geo[GEO_MODELS], geo[GEO_OFFSETS]
    m, r = GrT.shape
    barrier_derivatives(t, kappa, geo, scr, g, Hb)
    c = work[W_C]
    residual_at(t, w_new, GrT, T, c)
    for a in range(m):
        v = 0.0
        for k in range(r):
            v -= GrT[a, k] * c[k]
        dc[a] = v
    for i in range(models.shape[0]):
        o = offsets[i]
        di = offsets[i + 1] - o
        for a in range(di):
            v = gain * g[o + a]
            for b in range(di):
                v += Hb[i, a, b] * dc[o + b]
            g[o + a] = v
    ok, _ = null_space_step(g, Hb, A, dk, geo, work)
    d = work[W_STEP]
    for a in range(m):
        t[a] += dc[a] + (d[a] if ok else 0.0)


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
