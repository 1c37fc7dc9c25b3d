"""Compiled kernels of the tracking laws (paper §5): one update per wrench sample with the
Newton core of :mod:`gfobench.solvers.newton.kernels` (its shared arguments ``geo``,
``GrT``, ``T``, ``scr``, ``work``), on a tracker's flat state (:func:`make_state`), and
the predictor's fixed-size update for two hard contacts on a smaller flat state
(:func:`make_two_hard_state`, :func:`two_hard_update`). Used by
:class:`gfobench.solvers.newton.tracking.Tracker`.
"""

import numpy as np

from gfobench.problems._jit import njit
from gfobench.problems.cost import hard_cost_at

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
    W_ZERO,
    WORK_ALIGN,
    work_from,
    work_size,
)
from .step_kernels import kkt_step, null_basis, null_space_step
from .value_kernels import barrier_derivatives, put_block

#: the tracking laws
PREDICTOR, PAPER = 0, 1

# -- the flat state of a tracker (:func:`make_state`) ----------------------------------
#: the integer state: the law, n, m = len(t), r = rank G, dk = dim ker G when the
#: predictor steps through the null space (m − r ≤ r; else −1), the float offsets of the
#: parts after t (:data:`F_T`), then the model codes (n,) and the contacts' offsets in t
#: (n + 1,)
(I_LAW, I_N, I_M, I_R, I_DK, I_W_PREV, I_GRT, I_TMAP, I_BASIS, I_NORMALS, I_SCR,
 I_WORK, I_MODELS) = range(13)
#: the float state's head: gain = λΔt, ζΔt_max, κ [N], then t (m,) from F_T on, and
#: after it the previous wrench (6,), GrT (m, r), T (6, r), the basis A (m, 6) of ker G
#: (:func:`gfobench.solvers.newton.kernels.null_basis`), the contacts' normals (n, 3),
#: α, fmin, fmax, e (n,), weights (n, 3), the σ scratch (3 + 12 + 48) and the Newton
#: work (:func:`gfobench.solvers.newton.kernels.work_from`, on a 32-byte boundary)
F_GAIN, F_ZETA_MAX, F_KAPPA, F_T = range(4)


def _float_sizes(n: int, m: int, r: int) -> tuple[int, ...]:
    """The float state's parts after its head, in order (see :data:`F_T`)."""
    return (m, 6, m * r, 6 * r, 6 * m, 3 * n, n, n, n, n, 3 * n, 63)


def make_state(law: int, gain: float, zeta_dt_max: float, kappa: float, geo, GrT, T, t):
    """The flat state (floats (·,), integers (·,)) of a tracker at t (m,): the law's
    parameters, the grasp's geometry ``geo``, its reduction GrT (m, r) and T (6, r), the
    previous wrench (zero until the caller sets it) and every scratch array an update
    needs, so that an update allocates nothing of its own and its compiled call takes
    three arguments. The integer state holds the float offset of every part, so that an
    update builds the views its law reads, and only those, without recomputing them."""
    models, offsets = geo[GEO_MODELS], geo[GEO_OFFSETS]
    n, (m, r) = len(models), GrT.shape
    starts = np.cumsum((F_T, *_float_sizes(n, m, r)))
    work_start = -(-int(starts[-1]) // WORK_ALIGN) * WORK_ALIGN
    F = np.zeros(work_start + work_size(n, m))
    A = np.zeros((m, 6))
    dk = null_basis(GrT, A) if law == PREDICTOR else -1
    parts = (t, np.zeros(6), GrT, T, A, geo[GEO_NORMALS], geo[GEO_ALPHA], geo[GEO_FMIN],
             geo[GEO_FMAX], geo[GEO_E], geo[GEO_WEIGHTS])
    F[:F_T] = gain, zeta_dt_max, kappa
    for start, part in zip(starts[:len(parts)], parts, strict=True):
        F[start:start + np.size(part)] = np.ravel(part)
    # the previous wrench, GrT, T, A, the normals (the geometry follows), the σ scratch
    part_starts = (*starts[1:6], starts[-2], work_start)
    ints = np.concatenate([[law, n, m, r, dk], part_starts, models, offsets]).astype(np.int64)
    return F, ints


@njit(inline=True)
def state_views(F, I):
    """The views of a flat state (:func:`make_state`) that every law and the gradient
    norm read: (t (m,), geo, GrT (m, r), scr)."""
    n, m, r = I[I_N], I[I_M], I[I_R]
    o = I[I_GRT]
    GrT = F[o:o + m * r].reshape((m, r))
    o = I[I_NORMALS]
    geo = (I[I_MODELS:I_MODELS + n], I[I_MODELS + n:I_MODELS + 2 * n + 1],
           F[o:o + 3 * n].reshape((n, 3)), F[o + 3 * n:o + 4 * n], F[o + 4 * n:o + 5 * n],
           F[o + 5 * n:o + 6 * n], F[o + 6 * n:o + 7 * n],
           F[o + 7 * n:o + 10 * n].reshape((n, 3)))
    o = I[I_SCR]
    scr = (F[o:o + 3], F[o + 3:o + 15].reshape((3, 4)), F[o + 15:o + 63].reshape((3, 4, 4)))
    return F[F_T:F_T + m], geo, GrT, scr


@njit
def state_update(F, I, w):
    """One update of the tracker whose flat state is (F, I) at the new wrench w (6,):
    :func:`predictor_null_space` where the state has a basis of ker G, else
    :func:`track_update` with the state's law and parameters, then w becomes the previous
    wrench (which only the paper's law reads). Returns ζΔt (NaN for the predictor)."""
    n, m, r, dk = I[I_N], I[I_M], I[I_R], I[I_DK]
    t, geo, GrT, scr = state_views(F, I)
    T = F[I[I_TMAP]:I[I_TMAP] + 6 * r].reshape((6, r))
    work = work_from(F[I[I_WORK]:], n, m)
    if dk >= 0:
        A = F[I[I_BASIS]:I[I_BASIS] + 6 * m].reshape((m, 6))
        predictor_null_space(t, w, F[F_GAIN], F[F_KAPPA], geo, GrT, T, A, dk, scr, work)
        return np.nan
    w_prev = F[I[I_W_PREV]:I[I_W_PREV] + 6]
    zeta_dt = track_update(I[I_LAW], t, w_prev, w, F[F_GAIN], F[F_ZETA_MAX], F[F_KAPPA], geo,
                           GrT, T, scr, work)
    for q in range(6):
        w_prev[q] = w[q]
    return zeta_dt


@njit
def state_gradient_norm(F, I):
    """:func:`reduced_gradient_norm` at the state's t, its gradient and Hessian blocks
    written where the Newton work lies (scratch that every update rewrites), so that no
    view of the work is built."""
    n, m = I[I_N], I[I_M]
    t, geo, GrT, scr = state_views(F, I)
    o = I[I_WORK]
    return reduced_gradient_norm(t, F[F_KAPPA], geo, GrT, scr, F[o:o + m],
                                 F[o + m:o + m + 16 * n].reshape((n, 4, 4)))


# -- the fixed-size state of two hard contacts (:func:`make_two_hard_state`) ----------
#: with two hard contacts ker G is the line a = (e, −e)/√2 and the least-norm particular
#: solution t_p(w) = P w is linear in w, so the predictor needs no reduction per update:
#: the float state is gain = λΔt, κ [N], t (6), P (6, 6) row-major, a (6), the normals
#: (2, 3), α, fmin, fmax (2 each), the weights (2, 3), then scratch: t_p (6), the gradient
#: (6) and the Hessian blocks (2, 3, 3)
(X_GAIN, X_KAPPA, X_T, X_P, X_A, X_NORMALS, X_ALPHA, X_FMIN, X_FMAX, X_WEIGHTS, X_TP, X_G,
 X_HB, X_SIZE) = (0, *np.cumsum((1, 1, 6, 36, 6, 6, 2, 2, 2, 6, 6, 6, 18)).tolist())


def make_two_hard_state(gain: float, kappa: float, geo, GrT, T, t):
    """The flat float state (:data:`X_SIZE`,) of the predictor on two hard contacts, from
    t (6,) [N], the grasp's ``geo`` and its reduced equilibrium (GrT (6, r) orthonormal,
    T (6, r): Gr t + Tᵀw = 0, :func:`gfobench.solvers.newton.kernels.prepare`): P = −GrT Tᵀ
    maps w to the least-norm particular solution, a is the basis of ker G of the row space
    (:func:`gfobench.solvers.newton.kernels.null_basis`). Returns None unless ker G is the
    one line of two distinct contacts (r = 5; coincident contacts: the general state)."""
    if GrT.shape != (6, 5):
        return None
    F = np.zeros(X_SIZE)
    F[X_P:X_A] = np.ravel(-(GrT @ T.T))
    A = np.zeros((6, 6))
    null_basis(GrT, A)
    F[X_GAIN], F[X_KAPPA] = gain, kappa
    parts = (t, A[:, 0], geo[GEO_NORMALS], geo[GEO_ALPHA], geo[GEO_FMIN], geo[GEO_FMAX],
             geo[GEO_WEIGHTS])
    for start, part in zip((X_T, X_A, X_NORMALS, X_ALPHA, X_FMIN, X_FMAX, X_WEIGHTS), parts,
                           strict=True):
        F[start:start + np.size(part)] = np.ravel(part)
    return F


@njit(inline=True)
def two_hard_derivatives(F):
    """The gradient (6,) and Hessian blocks (2, 3, 3) of V_κ̄ at the state's t (views of
    the fixed-size state F, :data:`X_SIZE`), by :func:`gfobench.problems.cost.hard_cost_at`
    as the general ``barrier_derivatives`` evaluates a hard contact."""
    g, Hb = F[X_G:X_HB], F[X_HB:X_SIZE].reshape((2, 3, 3))
    for i in range(2):
        o, c, w = X_T + 3 * i, X_NORMALS + 3 * i, X_WEIGHTS + 3 * i
        _, g[3 * i], g[3 * i + 1], g[3 * i + 2], H00, H10, H20, H11, H21, H22 = hard_cost_at(
            F[o], F[o + 1], F[o + 2], F[c], F[c + 1], F[c + 2], F[X_ALPHA + i],
            F[X_FMIN + i], F[X_FMAX + i], F[w], F[w + 1], F[w + 2], F[X_KAPPA])
        put_block(Hb, i, H00, H10, H20, H11, H21, H22)
    return g, Hb


@njit
def two_hard_update(F, w):
    """The ``PREDICTOR`` update of :func:`predictor_null_space` on the fixed-size state F
    of two hard contacts (:data:`X_SIZE`) at the new wrench w (6,), t overwritten: with g
    and H at t, t_c = t_p(w) + a (aᵀt) (the correction onto the new affine set, Δt_c =
    t_c − t) and t ← t_c + a Δy, Δy = −aᵀ(gain·g + H Δt_c) / (aᵀ H a); where aᵀ H a is
    not positive (NaN: t at a kink of σ) t is only corrected onto the set. Returns
    nothing (the predictor has no ζΔt; a returned float would cost its boxing)."""
    g, Hb = two_hard_derivatives(F)
    y = 0.0
    for a in range(6):
        v = 0.0
        for q in range(6):
            v += F[X_P + 6 * a + q] * w[q]
        F[X_TP + a] = v
        y += F[X_A + a] * F[X_T + a]
    gain = F[X_GAIN]
    num, den = 0.0, 0.0
    for i in range(2):
        o = 3 * i
        for p in range(3):
            v, Ha = gain * g[o + p], 0.0
            for b in range(3):
                v += Hb[i, p, b] * (F[X_TP + o + b] + F[X_A + o + b] * y - F[X_T + o + b])
                Ha += Hb[i, p, b] * F[X_A + o + b]
            num += F[X_A + o + p] * v
            den += F[X_A + o + p] * Ha
    if den > 0.0:
        y -= num / den
    for a in range(6):
        F[X_T + a] = F[X_TP + a] + F[X_A + a] * y


@njit
def two_hard_gradient_norm(F):
    """‖∂V_κ̄/∂y‖ = |aᵀ∇V_κ̄(t)| at the fixed-size state's t (:func:`reduced_gradient_norm`
    with ker G = span a)."""
    g, _ = two_hard_derivatives(F)
    v = 0.0
    for a in range(6):
        v += F[X_A + a] * g[a]
    return abs(v)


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

    Nothing is allocated: the residual, Tᵀ(w_new − w_prev) and Δt_p live in ``work``'s
    c and trial slots, which the KKT step does not use, and the paper's zero right-hand
    side is its zero slot.

    Returns ζΔt (NaN for the predictor).
    """
    g, Hb = work[W_GRAD], work[W_HESS]
    d = work[W_STEP]
    m, r = GrT.shape
    dwr, shift = work[W_C], work[W_TRIAL]
    if law != PREDICTOR:
        for k in range(r):
            v = 0.0
            for q in range(6):
                v += T[q, k] * (w_new[q] - w_prev[q])
            dwr[k] = v
        for a in range(m):
            v = 0.0
            for k in range(r):
                v -= GrT[a, k] * dwr[k]
            shift[a] = v
            t[a] += v
    # one call for both laws: each inlined call is compiled again (docs/newton.md)
    barrier_derivatives(t, kappa, geo, scr, g, Hb)
    if law == PREDICTOR:
        for a in range(m):
            g[a] *= gain
        c = work[W_C]
        residual_at(t, w_new, GrT, T, c)
        ok, lam2, _ = kkt_step(g, c, Hb, GrT, geo, work, work[W_BORDER], 0.0, 1.0)
        if ok:
            for a in range(m):
                t[a] += d[a]
        return np.nan
    dV = 0.0
    for a in range(m):
        dV += g[a] * shift[a]
    ok, lam2, _ = kkt_step(g, work[W_ZERO], Hb, GrT, geo, work, work[W_BORDER], 0.0, 1.0)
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
def reduced_gradient_norm(t, kappa, geo, GrT, scr, g, Hb):
    """‖∂V_κ/∂y‖ = ‖(I − GrᵀGr) ∇V_κ(t)‖ (y in any orthonormal basis of ker G); g (m,)
    and Hb (n, 4, 4) are scratch (the gradient and Hessian blocks at t)."""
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
