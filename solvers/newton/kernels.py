"""Compiled kernels of the barrier/Newton solvers and the batch solver: the Newton core
that phase I (:mod:`.phase1_kernels`) and the tracking laws (:mod:`.tracking_kernels`)
build on.

Everything here is written once in the numpy subset numba compiles (``@njit(cache=True)``
through :func:`gfobench.problems._jit.njit`); with ``NUMBA_DISABLE_JIT=1`` the same source
runs as plain numpy. σ comes from :mod:`gfobench.problems.sigma`, φ_κ and the per-contact
cost from :mod:`gfobench.problems.cost`, G and its reduction from
:mod:`gfobench.problems.equilibrium`: nothing of the model is rewritten here.

Shared arguments
----------------
geo : ``(models, offsets, normals, alpha, fmin, fmax, e, weights)`` — the contacts:
    model codes (n,), start of each contact in t (n + 1,), unit inward normals (n, 3),
    α (n,), force limits (n,) [N], e = μ_τ/μ (n,) [m] and weights ω (n, 3).
GrT : (m, r) the reduced equilibrium rows Gr, transposed (orthonormal columns; m = len(t)).
wr : (r,) so that G t + w = 0 ⇔ ``GrT.T @ t + wr = 0``.
T : (6, r) the multiplier map of :func:`equilibrium.reduce_equilibrium`; also
    wr(w) = Tᵀ w for any wrench w in range(G).
scr : σ scratch (:func:`make_scratch`);  work : Newton work arrays (:func:`make_work`;
    its border slot b stays zero outside phase I).

The Newton step
---------------
The Hessian of V in t is block diagonal (one d×d block per contact, d ≤ 4), so the
equality-constrained step ``[H Grᵀ; Gr 0][Δt; ν] = [−g; −c]`` is solved by eliminating
through the r×r (r ≤ 6) Schur complement ``S = Gr H⁻¹ Grᵀ``: one Cholesky factor per block,
one of S, O(m r²) per step (:func:`kkt_step`) — never a dense null-space Hessian of a large
ker G. Where ker G is no larger than the row space (dim ker G = m − r ≤ r, so m ≤ 12: the
two-disk hand has m − r = 1) the barrier Newton steps instead through the (m − r)×(m − r)
reduced Hessian AᵀHA in an orthonormal basis A of ker G (:func:`null_space_step`), which
costs less, needs no block factors and lies in ker G by construction. The phase-I step has
one more variable, the margin s, that couples every block: it is eliminated as a border
of the Schur system (one extra row and column).
"""

import numpy as np

from gfobench.problems import equilibrium as eq
from gfobench.problems._jit import njit
from gfobench.problems.contacts import COMPONENTS, FRICTIONLESS, HARD, SOFT
from gfobench.problems.contacts import friction_alpha_kernel as friction_alpha
from gfobench.problems.cost import (
    contact_cost_at,
    contact_cost_dkappa_at,
    contact_value_at,
    phi_at,
)
from gfobench.problems.grasp import RECORD_FIELDS
from gfobench.problems.sigma import (
    frictionless_at,
    frictionless_values_at,
    hard_at,
    hard_values_at,
    soft_at,
    soft_values_at,
)

# -- named layouts of the kernels' state ------------------------------------------------
#: the slots of ``geo`` (:func:`contact_geometry`)
(GEO_MODELS, GEO_OFFSETS, GEO_NORMALS, GEO_ALPHA, GEO_FMIN, GEO_FMAX, GEO_E,
 GEO_WEIGHTS) = range(8)
#: the slots of ``work`` (:func:`make_work`): gradients at t and at the trial point (m,),
#: Hessian blocks at both (n, 4, 4), the step and the trial point (m,), the phase-I border
#: (m,), the Schur matrix (6, 6), the null-space step's reduced gradient, the Schur
#: step's right-hand side and multipliers and a (6,) block scratch, the (4, 6) and two
#: (4,) block scratches, the refinement's residual and correction in t (m,) and in ν
#: (6,), a zero right-hand side (6,), the equality-residual scratch (6,) and the basis of
#: ker G of the null-space step ((m, 6) when m ≤ 12, else (m, 0))
(W_GRAD, W_GRAD_TRIAL, W_HESS, W_HESS_TRIAL, W_STEP, W_TRIAL, W_BORDER, W_SCHUR,
 W_REDUCED, W_RHS, W_NU, W_BLOCK, W_Y, W_Y1, W_YB, W_RES_T, W_DELTA, W_RES_C, W_DNU,
 W_ZERO, W_C, W_BASIS) = range(22)


def _record_slots() -> dict[str, tuple[int, int, int, int]]:
    """Per field of :data:`gfobench.problems.grasp.RECORD_FIELDS`, (a, b, c, d): its slice
    of the record of a grasp with n contacts is [a n + b, a n + b + c n + d) — the one
    definition of the record's layout, read here as constants the compiler folds."""
    slots, per_n, fixed = {}, 0, 0
    for name, trailing, per_contact in RECORD_FIELDS:
        size = int(np.prod(trailing))
        slots[name] = (per_n, fixed, size if per_contact else 0, 0 if per_contact else size)
        if per_contact:
            per_n += size
        else:
            fixed += size
    return slots


_SLOTS = _record_slots()
(REC_POSITIONS, REC_NORMALS, REC_MU, REC_FMIN, REC_FMAX, REC_WEIGHTS, REC_TORSION,
 REC_REFERENCE, REC_WRENCH) = (_SLOTS[name] for name, _, _ in RECORD_FIELDS)


# -- outcome codes --------------------------------------------------------------------
#: the V_κ minimizer satisfies Proposition 2 (all σ < −κ): it is argmin V_0
OPTIMAL = 0
#: w ∉ range(G): no equilibrium exists
OUTSIDE_RANGE = 1
#: the V_κ minimizer is not in Ω^κ: the procedure goes on (Proposition 3, κ ← κ/m)
NOT_IN_OMEGA = 2
#: Newton converged (the decrement rule held)
CONVERGED = 3
#: the start point is not admissible (V not finite there)
BAD_START = 4
#: a Cholesky factor failed (a Hessian block or the Schur complement not positive)
SINGULAR = 5
#: the line search found no decrease
LINE_SEARCH = 6
#: the iteration limit was reached
ITERATION_LIMIT = 7
#: phase I: a point with margin s > 0 (at least half the largest margin) was found
FEASIBLE = 8
#: phase I: the centred duality gap proves s* < 0
INFEASIBLE = 9
#: phase I: the gap closed below its tolerance with s* ≈ 0 (|s*| ≤ the tolerance)
BORDERLINE = 10
#: a contact's force p_i is zero on the whole equilibrium set (σ has its kink there)
ZERO_FORCE = 11

#: the stopping rule of the loose V_K minimization that precedes V_κ̄ from a start outside
#: Ω^κ̄ (K = min fmin)
LOOSE = 1e-1
#: relative floor of a Cholesky pivot (modified Cholesky)
PIVOT_FLOOR = 1e-15
#: refinements of a Newton step against the residual of the full system, made while the
#: step's slope −gᵀΔt and quadratic form ΔtᵀHΔt (equal in exact arithmetic) differ by more
#: than CONSISTENCY relative
REFINEMENTS = 2
CONSISTENCY = 1e-8
#: Armijo's sufficient-decrease constant and the step halvings allowed
ARMIJO = 1e-4
HALVINGS = 60
#: below λ² ≤ NEAR·V the full Newton step is taken without a line search (quadratic region)
NEAR = 1e-10
#: above λ² > EXPAND·V the line search also tries steps longer than Newton's (doubling)
EXPAND = 0.1
EXPANSIONS = 12
#: a full step may raise V by this much (relative) — the rounding of V itself
ROUNDING = 1e-12
#: the multiples β = 2^(k/2), k = 0 … 3, of the nominal squeeze tried for the start
#: (:func:`squeeze_start`)
SQUEEZES = (1.0, 2.0 ** 0.5, 2.0, 2.0 ** 1.5)


# -- workspaces -----------------------------------------------------------------------
@njit
def make_scratch():
    """σ scratch of one contact, padded to serve every model: S (3,), D (3, 4),
    H (3, 4, 4)."""
    return np.zeros(3), np.zeros((3, 4)), np.zeros((3, 4, 4))


@njit
def make_work(n, m):
    """Work arrays of the Newton kernels for n contacts and len(t) = m.

    Returns (g, g2, Hb, Hb2, d, t2, b, Sr, v1, v2, v3, v4, Y, y1, y2, e1, e2, v5, v6,
    zero, c, A) — gradients (m,), Hessian blocks (n, 4, 4), step and trial point (m,), the
    phase-I border (m,), the Schur matrix (6, 6), four (6,) vectors, a (4, 6) and two (4,)
    block scratches, two (m,) and two (6,) refinement scratches, a (6,) zero right-hand
    side, a (6,) equality-residual scratch and the basis of ker G of the null-space step,
    (m, 6) when m ≤ 12 (:func:`null_basis`), else (m, 0) — so that a batch allocates none
    per grasp.
    """
    return (
        np.zeros(m), np.zeros(m), np.zeros((n, 4, 4)), np.zeros((n, 4, 4)), np.zeros(m),
        np.zeros(m), np.zeros(m), np.zeros((6, 6)), np.zeros(6), np.zeros(6), np.zeros(6),
        np.zeros(6), np.zeros((4, 6)), np.zeros(4), np.zeros(4), np.zeros(m), np.zeros(m),
        np.zeros(6), np.zeros(6), np.zeros(6), np.zeros(6),
        np.zeros((m, 6 if m <= 12 else 0)),
    )


#: every slot of :func:`work_from` starts at a multiple of this many floats (32 bytes)
WORK_ALIGN = 4


@njit(inline=True)
def _slot(buffer, start, size):
    """The view buffer[start : start + size] and the next aligned start."""
    return buffer[start:start + size], start + (size + WORK_ALIGN - 1) // WORK_ALIGN * WORK_ALIGN


def work_size(n, m):
    """The floats :func:`work_from` needs for n contacts and len(t) = m: every slot of
    :func:`make_work` rounded up to :data:`WORK_ALIGN`."""
    basis = 6 * m if m <= 12 else 0
    sizes = [m, m, 16 * n, 16 * n, m, m, m, 36, 6, 6, 6, 6, 24, 4, 4, m, m, 6, 6, 6, 6, basis]
    return sum((k + WORK_ALIGN - 1) // WORK_ALIGN * WORK_ALIGN for k in sizes)


@njit
def work_from(buffer, n, m):
    """:func:`make_work`'s arrays as views of one preallocated flat ``buffer`` (at least
    :func:`work_size` floats; each view starts on a 32-byte boundary when the buffer
    does): the same slots and shapes (``tests/test_tracking.py`` keeps them equal), for
    a caller that keeps its whole state in one array (:class:`gfobench.solvers.newton.
    tracking.Tracker`)."""
    s = 0
    g, s = _slot(buffer, s, m)
    g2, s = _slot(buffer, s, m)
    Hb, s = _slot(buffer, s, 16 * n)
    Hb2, s = _slot(buffer, s, 16 * n)
    d, s = _slot(buffer, s, m)
    t2, s = _slot(buffer, s, m)
    b, s = _slot(buffer, s, m)
    Sr, s = _slot(buffer, s, 36)
    v1, s = _slot(buffer, s, 6)
    v2, s = _slot(buffer, s, 6)
    v3, s = _slot(buffer, s, 6)
    v4, s = _slot(buffer, s, 6)
    Y, s = _slot(buffer, s, 24)
    y1, s = _slot(buffer, s, 4)
    y2, s = _slot(buffer, s, 4)
    e1, s = _slot(buffer, s, m)
    e2, s = _slot(buffer, s, m)
    v5, s = _slot(buffer, s, 6)
    v6, s = _slot(buffer, s, 6)
    zero, s = _slot(buffer, s, 6)
    c, s = _slot(buffer, s, 6)
    k = 6 if m <= 12 else 0
    A, s = _slot(buffer, s, m * k)
    return (g, g2, Hb.reshape((n, 4, 4)), Hb2.reshape((n, 4, 4)), d, t2, b, Sr.reshape((6, 6)),
            v1, v2, v3, v4, Y.reshape((4, 6)), y1, y2, e1, e2, v5, v6, zero, c,
            A.reshape((m, k)))


@njit
def contact_geometry(models, normals, mu, fmin, fmax, weights, torsion):
    """The ``geo`` tuple of a grasp (see the module docstring)."""
    offsets = eq.contact_offsets(models)
    alpha = friction_alpha(mu)
    e = torsion / mu
    return (models, offsets, normals, alpha, fmin, fmax, e, weights)


# -- σ and V at a point ---------------------------------------------------------------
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
def barrier_derivatives(t, kappa, geo, scr, g, Hb):
    """V_κ(t), with its gradient written into g (m,) and its Hessian blocks into Hb."""
    models, offsets, weights = geo[GEO_MODELS], geo[GEO_OFFSETS], geo[GEO_WEIGHTS]
    S, D, H = scr
    V = 0.0
    for i in range(models.shape[0]):
        J = contact_sigma(i, t, geo, S, D, H)
        if models[i] == HARD:
            # the same kernel with the hard contact's fixed sizes (J = d = 3), which the
            # compiler unrolls
            V += contact_cost_at(S, D, H, weights, i, 3, 3, kappa, g, offsets[i], Hb)
        else:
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


# -- the structured Newton step ---------------------------------------------------------
@njit
def _block_cholesky(Hb, i, d):
    """In-place lower Cholesky factor of the block Hb[i, :d, :d], a pivot that rounding
    drives below PIVOT_FLOOR · max diag raised to that floor (a block holding an active
    quadratic piece has curvatures 3/κ⁴ beside O(1) ones); False when it is not finite."""
    top = 0.0
    for j in range(d):
        top = max(top, abs(Hb[i, j, j]))
    if not top < np.inf:
        return False
    for j in range(d):
        s = Hb[i, j, j]
        for k in range(j):
            s -= Hb[i, j, k] * Hb[i, j, k]
        if not s > PIVOT_FLOOR * top:
            if not s == s:
                return False
            s = PIVOT_FLOOR * top
        s = np.sqrt(s)
        Hb[i, j, j] = s
        for a in range(j + 1, d):
            v = Hb[i, a, j]
            for k in range(j):
                v -= Hb[i, a, k] * Hb[i, j, k]
            Hb[i, a, j] = v / s
    return True


@njit
def _block_forward(Hb, i, d, x, o):
    """x[o : o + d] ← L_i⁻¹ x[o : o + d] (L_i the factor in Hb[i])."""
    for a in range(d):
        v = x[o + a]
        for k in range(a):
            v -= Hb[i, a, k] * x[o + k]
        x[o + a] = v / Hb[i, a, a]


@njit
def _block_solve(Hb, i, d, x, o):
    """x[o : o + d] ← H_i⁻¹ x[o : o + d] = L_i⁻ᵀ L_i⁻¹ x[o : o + d]."""
    _block_forward(Hb, i, d, x, o)
    for a in range(d - 1, -1, -1):
        v = x[o + a]
        for k in range(a + 1, d):
            v -= Hb[i, k, a] * x[o + k]
        x[o + a] = v / Hb[i, a, a]


@njit
def _block_forward_columns(Hb, i, d, Y, r):
    """Y[:d, k] ← L_i⁻¹ Y[:d, k] for every column k < r."""
    for a in range(d):
        inv = 1.0 / Hb[i, a, a]
        for k in range(r):
            v = Y[a, k]
            for q in range(a):
                v -= Hb[i, a, q] * Y[q, k]
            Y[a, k] = v * inv


@njit
def _schur_cholesky(S, r):
    """In-place lower Cholesky factor of the r×r Schur complement, pivot floor as for the
    blocks; False when it is not finite."""
    top = 0.0
    for j in range(r):
        top = max(top, abs(S[j, j]))
    if not top < np.inf:
        return False
    for j in range(r):
        s = S[j, j]
        for k in range(j):
            s -= S[j, k] * S[j, k]
        if not s > PIVOT_FLOOR * top:
            if not s == s:
                return False
            s = PIVOT_FLOOR * top
        s = np.sqrt(s)
        S[j, j] = s
        for a in range(j + 1, r):
            v = S[a, j]
            for k in range(j):
                v -= S[a, k] * S[j, k]
            S[a, j] = v / s
    return True


@njit
def _schur_solve(S, r, x):
    """x ← S⁻¹ x with S's factor."""
    for a in range(r):
        v = x[a]
        for k in range(a):
            v -= S[a, k] * x[k]
        x[a] = v / S[a, a]
    for a in range(r - 1, -1, -1):
        v = x[a]
        for k in range(a + 1, r):
            v -= S[k, a] * x[k]
        x[a] = v / S[a, a]


@njit
def _kkt_factor(Hb, GrT, models, offsets, b, hss, Sr, grb, z2, Y, yb):
    """Factor the step's system: every block H_i = L_i L_iᵀ (in place in Hb), the Schur
    complement S = Gr H⁻¹ Grᵀ = L_S L_Sᵀ (in Sr), Gr H⁻¹ b (grb) and S⁻¹ Gr H⁻¹ b (z2).

    Returns (ok, coef): coef = h_ss − bᵀH⁻¹b + (Gr H⁻¹ b)ᵀ S⁻¹ (Gr H⁻¹ b), the border's
    Schur complement; ok False when a factor fails. (Without a border, b = 0 and h_ss = 1:
    the same arithmetic, and no branch — branches around array code defeat numba's
    reference-count pruning.)"""
    m, r = GrT.shape
    for a in range(r):
        grb[a] = 0.0
        for k in range(r):
            Sr[a, k] = 0.0
    bb = 0.0
    ok = True
    for i in range(models.shape[0]):
        d = COMPONENTS[models[i]]
        o = offsets[i]
        ok = _block_cholesky(Hb, i, d) and ok
        for a in range(d):
            for k in range(r):
                Y[a, k] = GrT[o + a, k]
            yb[a] = b[o + a]
        _block_forward_columns(Hb, i, d, Y, r)
        _block_forward(Hb, i, d, yb, 0)
        for k in range(r):
            v = 0.0
            for a in range(d):
                v += Y[a, k] * yb[a]
            grb[k] += v
            for k2 in range(k + 1):
                w = 0.0
                for a in range(d):
                    w += Y[a, k] * Y[a, k2]
                Sr[k, k2] += w
        for a in range(d):
            bb += yb[a] * yb[a]
    ok = _schur_cholesky(Sr, r) and ok
    for k in range(r):
        z2[k] = grb[k]
    _schur_solve(Sr, r, z2)
    coef = hss - bb
    for k in range(r):
        coef += grb[k] * z2[k]
    return ok and coef > 0.0, coef


@njit
def _kkt_solve(g, c, gs, Hb, GrT, models, offsets, b, coef, Sr, grb, z2, d_out, nu):
    """Solve the factored system for the right-hand side (−g, −g_s, −c): Δt into d_out,
    ν into nu; returns Δs."""
    m, r = GrT.shape
    n = models.shape[0]
    # h = H⁻¹ g (in d_out), then ν = S⁻¹(c − Gr h) and bᵀh
    for a in range(m):
        d_out[a] = g[a]
    for i in range(n):
        _block_solve(Hb, i, COMPONENTS[models[i]], d_out, offsets[i])
    bh = 0.0
    for k in range(r):
        nu[k] = c[k]
    for a in range(m):
        h = d_out[a]
        bh += b[a] * h
        for k in range(r):
            nu[k] -= GrT[a, k] * h
    _schur_solve(Sr, r, nu)
    rhs = -gs + bh
    for k in range(r):
        rhs += grb[k] * nu[k]
    ds = rhs / coef
    for k in range(r):
        nu[k] -= z2[k] * ds
    # Δt = −H⁻¹ (g + b Δs + Grᵀ ν)
    for a in range(m):
        v = g[a] + b[a] * ds
        for k in range(r):
            v += GrT[a, k] * nu[k]
        d_out[a] = -v
    for i in range(n):
        _block_solve(Hb, i, COMPONENTS[models[i]], d_out, offsets[i])
    return ds


@njit
def _hessian_times(Hb, models, offsets, x, out):
    """out ← H x with H = L Lᵀ block by block (Hb holding the factors)."""
    for i in range(models.shape[0]):
        d = COMPONENTS[models[i]]
        o = offsets[i]
        for a in range(d):
            v = 0.0
            for k in range(a, d):
                v += Hb[i, k, a] * x[o + k]
            out[o + a] = v
        for a in range(d - 1, -1, -1):
            v = 0.0
            for k in range(a + 1):
                v += Hb[i, a, k] * out[o + k]
            out[o + a] = v


@njit
def kkt_step(g, c, Hb, GrT, geo, work, b, gs, hss):
    """The equality-constrained Newton step, by block elimination.

    Solves ``H Δt + b Δs + Grᵀν = −g``, ``bᵀΔt + h_ss Δs = −g_s``, ``Gr Δt = −c`` for Δt
    (written into ``work``'s d), ν (``work``'s v3) and Δs, with H the block-diagonal
    Hessian ``Hb`` (overwritten by its Cholesky factors), b (m,) the border and g_s, h_ss
    its scalars; without a border pass b = 0, g_s = 0, h_ss = 1 (then Δs = 0). The Schur
    complement of a V_κ whose quadratic pieces are active is badly conditioned (block
    curvatures 3/κ⁴ beside O(1)), so while the step's slope −gᵀΔt and its quadratic form
    ΔtᵀHΔt (equal in exact arithmetic) disagree, the solution is refined against the
    residual of the full system (same factors, at most REFINEMENTS times), and Δt is
    finally projected exactly onto {Gr Δt = −c}.

    Returns
    -------
    (ok, λ², Δs): ok False when a factor fails; λ² = −(gᵀΔt + g_s Δs), the squared Newton
    decrement when c = 0 (the step's directional derivative, which the line search uses).
    """
    models, offsets = geo[GEO_MODELS], geo[GEO_OFFSETS]
    d_out, Sr, grb, nu = work[W_STEP], work[W_SCHUR], work[W_RHS], work[W_NU]
    z2, Y, yb = work[W_BLOCK], work[W_Y], work[W_YB]
    res_t, delta, res_c, dnu = work[W_RES_T], work[W_DELTA], work[W_RES_C], work[W_DNU]
    m, r = GrT.shape
    ok, coef = _kkt_factor(Hb, GrT, models, offsets, b, hss, Sr, grb, z2, Y, yb)
    ds = _kkt_solve(g, c, gs, Hb, GrT, models, offsets, b, coef, Sr, grb, z2, d_out, nu)
    for it in range(REFINEMENTS + 1):
        # the step's two decrement estimates, −(gᵀΔt + g_s Δs) and its quadratic form: they
        # agree in exact arithmetic; refine only when they do not (ill-conditioning)
        _hessian_times(Hb, models, offsets, d_out, delta)
        slope = -gs * ds
        form = hss * ds * ds
        for a in range(m):
            slope -= g[a] * d_out[a]
            form += d_out[a] * (delta[a] + 2.0 * b[a] * ds)
        if it == REFINEMENTS or abs(slope - form) <= CONSISTENCY * (abs(slope) + abs(form)):
            break
        # the residual of [H Grᵀ b; Gr 0 0; bᵀ 0 h_ss] [Δt; ν; Δs] + [g; c; g_s]
        res_s = gs + hss * ds
        for a in range(m):
            v = g[a] + delta[a] + b[a] * ds
            res_s += b[a] * d_out[a]
            for k in range(r):
                v += GrT[a, k] * nu[k]
            res_t[a] = v
        for k in range(r):
            v = c[k]
            for a in range(m):
                v += GrT[a, k] * d_out[a]
            res_c[k] = v
        dds = _kkt_solve(res_t, res_c, res_s, Hb, GrT, models, offsets, b, coef, Sr, grb, z2,
                         delta, dnu)
        for a in range(m):
            d_out[a] += delta[a]
        for k in range(r):
            nu[k] += dnu[k]
        ds += dds
    # exact projection onto {Gr Δt = −c} (Gr has orthonormal rows): its rounding would
    # otherwise meet the large multipliers ν of an active quadratic piece
    for k in range(r):
        v = c[k]
        for a in range(m):
            v += GrT[a, k] * d_out[a]
        res_c[k] = v
    lam2 = -gs * ds
    for a in range(m):
        for k in range(r):
            d_out[a] -= GrT[a, k] * res_c[k]
        lam2 -= g[a] * d_out[a]
    return ok, lam2, ds


@njit
def _remove_components(A, k, B, count):
    """A[:, k] ← A[:, k] minus its components along the orthonormal columns B[:, :count]
    (classical Gram–Schmidt; B may be A itself)."""
    m = A.shape[0]
    for q in range(count):
        v = 0.0
        for a in range(m):
            v += B[a, q] * A[a, k]
        for a in range(m):
            A[a, k] -= v * B[a, q]


@njit
def null_basis(GrT, A):
    """A[:, :m − r] ← an orthonormal basis of ker G (the complement in R^m of GrT's
    orthonormal columns) when m − r ≤ r, and return m − r; else return −1 (A untouched).

    Greedy Gram–Schmidt of the unit vectors e_j: each column comes from the e_j with the
    largest part left outside the columns so far (its squared norm is at least 1/m, so
    two passes of orthogonalization keep it orthonormal to rounding)."""
    m, r = GrT.shape
    dk = m - r
    if dk > r or dk > A.shape[1]:
        return -1
    for k in range(dk):
        best = -1.0
        j = 0
        for a in range(m):
            left = 1.0
            for q in range(r):
                left -= GrT[a, q] * GrT[a, q]
            for q in range(k):
                left -= A[a, q] * A[a, q]
            if left > best:
                best = left
                j = a
        for a in range(m):
            A[a, k] = 0.0
        A[j, k] = 1.0
        for _ in range(2):
            _remove_components(A, k, GrT, r)
            _remove_components(A, k, A, k)
        norm = 0.0
        for a in range(m):
            norm += A[a, k] * A[a, k]
        norm = np.sqrt(norm)
        for a in range(m):
            A[a, k] /= norm
    return dk


@njit(inline=True)
def null_space_step(g, Hb, A, dk, geo, work):
    """The Newton step Δt = −A (Aᵀ H A)⁻¹ Aᵀ g on {G t + w = 0} through the dk×dk reduced
    Hessian in the basis A (m, dk) of ker G (:func:`null_basis`, dk ≤ r ≤ 6): O(m dk²),
    no larger than the Schur complement's O(m r²) and without its ill-conditioning (the
    step lies in ker G by construction), so no refinement is needed. Δt goes into
    ``work``'s d; Hb is read, not overwritten.

    Returns (ok, λ²): ok False when the reduced Hessian's factor fails; λ² = −gᵀΔt."""
    models, offsets = geo[GEO_MODELS], geo[GEO_OFFSETS]
    d_out, R, y, Y = work[W_STEP], work[W_SCHUR], work[W_REDUCED], work[W_Y]
    m = g.shape[0]
    for k in range(dk):
        y[k] = 0.0
        for q in range(dk):
            R[k, q] = 0.0
    for i in range(models.shape[0]):
        di = COMPONENTS[models[i]]
        o = offsets[i]
        for a in range(di):
            for k in range(dk):
                v = 0.0
                for b in range(di):
                    v += Hb[i, a, b] * A[o + b, k]
                Y[a, k] = v
        for k in range(dk):
            v = 0.0
            for a in range(di):
                v -= A[o + a, k] * g[o + a]
            y[k] += v
            for q in range(k + 1):
                v = 0.0
                for a in range(di):
                    v += A[o + a, k] * Y[a, q]
                R[k, q] += v
    ok = _schur_cholesky(R, dk)
    _schur_solve(R, dk, y)
    lam2 = 0.0
    for a in range(m):
        v = 0.0
        for k in range(dk):
            v += A[a, k] * y[k]
        d_out[a] = v
        lam2 -= g[a] * v
    return ok, lam2


@njit(inline=True)
def equality_residual(t, GrT, wr, out):
    """out (r,) ← Gr t + wr."""
    m, r = GrT.shape
    for k in range(r):
        v = wr[k]
        for a in range(m):
            v += GrT[a, k] * t[a]
        out[k] = v


@njit(inline=True)
def project(t, GrT, wr, c):
    """t ← t − Grᵀ(Gr t + wr): the nearest point of the affine set {G t + w = 0}
    (c (r,) is scratch)."""
    m, r = GrT.shape
    equality_residual(t, GrT, wr, c)
    for a in range(m):
        v = 0.0
        for k in range(r):
            v += GrT[a, k] * c[k]
        t[a] -= v


@njit(inline=True)
def trial_point(t, d, alpha, GrT, wr, t2, c):
    """t2 ← the projection of t + α d onto the affine set (c (r,) is scratch): every trial
    point of a line search, so the rounding of long steps does not accumulate in the
    equilibrium residual."""
    for a in range(t.shape[0]):
        t2[a] = t[a] + alpha * d[a]
    project(t2, GrT, wr, c)


@njit
def lift_zero_forces(t, geo, GrT):
    """Move t within the affine set off p_i = 0, where ‖p‖ has its kink: for each hard or
    soft contact with ‖p_i‖ ≤ 1e-12 fmin_i, add the part in ker G of its nominal push
    along n_i. Returns −1, or the first contact whose push has no part in ker G (then
    p_i = 0 on the whole equilibrium set)."""
    models, offsets, normals, alpha, fmin, fmax, e, weights = geo
    m, r = GrT.shape
    for i in range(models.shape[0]):
        o = offsets[i]
        if models[i] == FRICTIONLESS:
            continue
        if np.sqrt(t[o] ** 2 + t[o + 1] ** 2 + t[o + 2] ** 2) > 1e-12 * fmin[i]:
            continue
        # the rare case: its arrays are allocated here, not on every solve
        push = np.zeros(m)
        coef = np.zeros(r)
        f = 0.5 * (fmin[i] + fmax[i])
        for a in range(3):
            push[o + a] = f * normals[i, a]
        for k in range(r):
            coef[k] = 0.0
            for a in range(3):
                coef[k] += GrT[o + a, k] * push[o + a]
        for a in range(m):
            for k in range(r):
                push[a] -= GrT[a, k] * coef[k]
        if np.sqrt(push[o] ** 2 + push[o + 1] ** 2 + push[o + 2] ** 2) <= 1e-12 * f:
            return i
        for a in range(m):
            t[a] += push[a]
    return -1


@njit
def nominal_squeeze(geo, t):
    """t (m,) ← t_nom: every contact pushing along its normal at (fmin + fmax)/2 [N]."""
    models, offsets, normals, alpha, fmin, fmax, e, weights = geo
    t[:] = 0.0
    for i in range(models.shape[0]):
        f = 0.5 * (fmin[i] + fmax[i])
        o = offsets[i]
        if models[i] == FRICTIONLESS:
            t[o] = f
        else:
            for a in range(3):
                t[o + a] = f * normals[i, a]


@njit
def squeeze_start(geo, GrT, wr, t, q, t0, scr):
    """t (m,) ← the projected multiple of the nominal squeeze with the least max σ.

    P(β t_nom) = β q + t0, with q = t_nom − Grᵀ Gr t_nom the part of t_nom in ker G and
    t0 = −Grᵀ wr, is evaluated for β ∈ SQUEEZES (O(m r) once, O(m) per β) and the
    first β of least max σ is kept: a squeeze against a load deeper inside the cones and
    limits than t_nom's projection saves Newton steps. q, t0 (m,) are scratch.
    """
    m, r = GrT.shape
    nominal_squeeze(geo, q)
    t0[:] = 0.0
    for k in range(r):
        v = 0.0
        for a in range(m):
            v += GrT[a, k] * q[a]
        for a in range(m):
            q[a] -= GrT[a, k] * v
            t0[a] -= GrT[a, k] * wr[k]
    best = np.inf
    best_beta = SQUEEZES[0]
    for beta in SQUEEZES:
        for a in range(m):
            t[a] = beta * q[a] + t0[a]
        worst = max_sigma(t, geo, scr)
        if worst < best:
            best = worst
            best_beta = beta
    for a in range(m):
        t[a] = best_beta * q[a] + t0[a]


# -- damped Newton on V_κ -----------------------------------------------------------------
@njit
def minimize(t, kappa, eps, max_iter, geo, GrT, wr, scr, work):
    """Damped Newton with Armijo backtracking on V_κ over {Gr t + wr = 0}.

    ``t`` (m,) is a point of the affine set (V_κ finite there); it is overwritten by the
    minimizer. Every trial point is projected back onto the affine set, so the rounding
    of long early steps does not accumulate in the equilibrium residual. The rule: stop
    once λ² ≤ 2·eps·V (λ² the squared Newton decrement, so λ²/2 ≈ V − V*), after one
    last full step. Far out (λ² > EXPAND·V) the line search also tries longer steps.
    Below λ² ≤ NEAR·V full steps are taken without a line search; a decrement that stops
    shrinking there, a full step that makes V worse beyond rounding there, or a negative
    decrement (no descent direction left) is the rounding floor. A step is accepted only
    when it lowers V. The step is :func:`null_space_step` when dim ker G ≤ rank G (small
    grasps such as the two-disk hand, m ≤ 12), else the Schur-complement :func:`kkt_step`.

    Returns
    -------
    (status, V, steps): status CONVERGED, BAD_START, SINGULAR, LINE_SEARCH or
    ITERATION_LIMIT; V = V_κ(t).
    """
    g, g2, Hb, Hb2 = work[W_GRAD], work[W_GRAD_TRIAL], work[W_HESS], work[W_HESS_TRIAL]
    d, t2, nob = work[W_STEP], work[W_TRIAL], work[W_BORDER]
    zero, c, A = work[W_ZERO], work[W_C], work[W_BASIS]
    nob[:] = 0.0
    zero[:] = 0.0
    dk = null_basis(GrT, A)
    V = barrier_derivatives(t, kappa, geo, scr, g, Hb)
    if not np.isfinite(V):
        return BAD_START, V, 0
    lam2_prev = np.inf
    for step in range(max_iter):
        if dk >= 0:
            ok, lam2 = null_space_step(g, Hb, A, dk, geo, work)
        else:
            ok, lam2, _ = kkt_step(g, zero, Hb, GrT, geo, work, nob, 0.0, 1.0)
        if not ok:
            return SINGULAR, V, step
        if lam2 < 0.0:
            # no descent left: the rounding floor when λ² is noise beside V
            return (CONVERGED if -lam2 <= NEAR * V else SINGULAR), V, step
        final = lam2 <= 2.0 * eps * V
        if final or lam2 <= NEAR * V:
            trial_point(t, d, 1.0, GrT, wr, t2, c)
            V2 = barrier_derivatives(t2, kappa, geo, scr, g2, Hb2)
            if np.isfinite(V2) and V2 <= V + ROUNDING * abs(V):
                t[:] = t2
                V = V2
                g, g2 = g2, g
                Hb, Hb2 = Hb2, Hb
                if final or lam2 >= lam2_prev:
                    return CONVERGED, V, step + 1
                lam2_prev = lam2
                continue
            # the full step is worse beyond rounding although λ² ≤ NEAR·V: the precision of
            # the Newton direction is exhausted (the rounding floor)
            return CONVERGED, V, step
        alpha = 1.0
        if lam2 > EXPAND * V:
            alpha = _expanded_step(t, d, V, lam2, kappa, geo, GrT, wr, scr, t2, c)
            if alpha == 0.0:
                alpha = 0.5
        accepted = False
        for _ in range(HALVINGS):
            trial_point(t, d, alpha, GrT, wr, t2, c)
            V2 = barrier_derivatives(t2, kappa, geo, scr, g2, Hb2)
            if V2 <= V - ARMIJO * alpha * lam2 and V2 < V:
                accepted = True
                break
            alpha *= 0.5
        if not accepted:
            return LINE_SEARCH, V, step
        t[:] = t2
        V = V2
        g, g2 = g2, g
        Hb, Hb2 = Hb2, Hb
        lam2_prev = lam2
    return ITERATION_LIMIT, V, max_iter


@njit
def _expanded_step(t, d, V, lam2, kappa, geo, GrT, wr, scr, t2, c):
    """Far from the minimizer (λ² > EXPAND·V) a barrier term dominates and a Newton
    step only widens its margin by a third; try α = 1, 2, 4, … (up to 2^EXPANSIONS) and
    keep the best that satisfies Armijo. Returns that α, or 0 when α = 1 fails."""
    best = V
    best_alpha = 0.0
    alpha = 1.0
    for _ in range(EXPANSIONS + 1):
        trial_point(t, d, alpha, GrT, wr, t2, c)
        V2 = barrier_value(t2, kappa, geo, scr)
        if not (V2 <= V - ARMIJO * alpha * lam2 and V2 < best):
            break
        best = V2
        best_alpha = alpha
        alpha *= 2.0
    return best_alpha


# -- the whole fast path of barrier:newton ---------------------------------------------
@njit
def barrier_core(positions, normals, models, mu, fmin, fmax, weights, torsion,
                 reference_point, wrench, kappa_rel, eps, max_iter, warm, t_out, u_out,
                 scr, work):
    """G, its reduction, the test w ∈ range(G), the start, Newton on V_κ̄ and the
    Proposition 2 test — one grasp, no Python in between. The start is the warm start
    projected onto the equilibrium set, or else the best projected multiple of the nominal
    squeeze (:func:`squeeze_start`), lifted off p_i = 0; when
    it lies outside Ω^κ̄, a loose minimization of V_K (K = min fmin) comes first (its
    steps are counted).

    Parameters
    ----------
    positions … wrench : the grasp's arrays (see :class:`gfobench.problems.Grasp`).
    kappa_rel : κ̄ = kappa_rel · min fmin;  eps : the stopping rule λ² ≤ 2·eps·V;
    max_iter : Newton steps allowed;  warm : (m,) a start t, or (0,) for t_nom.
    t_out : (m,) out, the forces;  u_out : (6,) out, the certificate multiplier of a
    wrench outside range(G).

    Returns
    -------
    (code, V, steps, κ̄): code OPTIMAL, OUTSIDE_RANGE, NOT_IN_OMEGA or a Newton failure;
    V = V_κ̄(t_out) (= V_0 when OPTIMAL).
    """
    G = eq.grasp_matrix(positions, normals, models, reference_point)
    scale = eq.wrench_scale(eq.grasp_length(positions, reference_point))
    rank, Gr, wr, t_p, residual, u, T = eq.reduce_equilibrium(G, wrench, scale, True)
    kappa = kappa_rel * np.min(fmin)
    if residual > eq.RANGE_TOL:
        u_out[:] = u
        return OUTSIDE_RANGE, np.nan, 0, kappa
    geo = contact_geometry(models, normals, mu, fmin, fmax, weights, torsion)
    GrT = np.ascontiguousarray(Gr.T)
    return reduced_core(geo, GrT, wr, kappa, eps, max_iter, warm, t_out, scr, work)


@njit
def reduced_core(geo, GrT, wr, kappa, eps, max_iter, warm, t_out, scr, work):
    """:func:`barrier_core` after the reduction (GrT, wr of any orthonormal basis of the
    row space of G, w ∈ range(G)): the start, Newton on V_κ at κ = κ̄ and the
    Proposition 2 test. Returns (code, V, steps, κ̄) as :func:`barrier_core`; t_out (m,)
    holds the forces."""
    fmin = geo[GEO_FMIN]
    t = t_out
    c = work[W_C]
    if warm.shape[0] == t.shape[0]:
        t[:] = warm
        project(t, GrT, wr, c)
        if not np.isfinite(barrier_value(t, kappa, geo, scr)):
            squeeze_start(geo, GrT, wr, t, work[W_STEP], work[W_TRIAL], scr)
    else:
        squeeze_start(geo, GrT, wr, t, work[W_STEP], work[W_TRIAL], scr)
    if lift_zero_forces(t, geo, GrT) >= 0:
        return ZERO_FORCE, np.nan, 0, kappa
    early = 0
    if max_sigma(t, geo, scr) >= -kappa:
        # a start outside Ω^κ̄ meets the stiff quadratic pieces (curvature 3/κ̄⁴); a loose
        # minimization of V_K with the mild K = min fmin first brings it near the centre
        _, _, early = minimize(t, np.min(fmin), LOOSE, max_iter, geo, GrT, wr, scr, work)
    status, V, steps = minimize(t, kappa, eps, max_iter, geo, GrT, wr, scr, work)
    steps += early
    if status != CONVERGED:
        return status, V, steps, kappa
    if max_sigma(t, geo, scr) < -kappa:
        return OPTIMAL, V, steps, kappa
    return NOT_IN_OMEGA, V, steps, kappa


@njit(inline=True)
def _field(record, n, slot):
    """The slice of ``record`` that ``slot`` (a, b, c, d) names for n contacts: [a n + b,
    a n + b + c n + d) (:func:`_record_slots`)."""
    start = slot[0] * n + slot[1]
    return record[start:start + slot[2] * n + slot[3]]


@njit(inline=True)
def grasp_fields(record, n):
    """The float fields of a grasp with n contacts as views into its record (the layout of
    :func:`gfobench.problems.grasp.record_layout`): positions, normals (n, 3), mu, fmin,
    fmax (n,), weights (n, 3), torsion (n,), reference_point (3,), wrench (6,)."""
    positions = _field(record, n, REC_POSITIONS).reshape((n, 3))
    normals = _field(record, n, REC_NORMALS).reshape((n, 3))
    mu = _field(record, n, REC_MU)
    fmin = _field(record, n, REC_FMIN)
    fmax = _field(record, n, REC_FMAX)
    weights = _field(record, n, REC_WEIGHTS).reshape((n, 3))
    torsion = _field(record, n, REC_TORSION)
    reference_point = _field(record, n, REC_REFERENCE)
    wrench = _field(record, n, REC_WRENCH)
    return positions, normals, mu, fmin, fmax, weights, torsion, reference_point, wrench


@njit
def barrier_solve(record, models, kappa_rel, eps, max_iter, warm):
    """:func:`barrier_core` on a grasp's record (one argument for its ten float fields,
    because numba's dispatch costs per argument) with its own workspace.
    Returns (code, t, V, steps, κ̄, u)."""
    n = models.shape[0]
    positions, normals, mu, fmin, fmax, weights, torsion, reference_point, wrench = \
        grasp_fields(record, n)
    m = eq.contact_offsets(models)[-1]
    t = np.empty(m)
    u = np.zeros(6)
    code, V, steps, kappa = barrier_core(
        positions, normals, models, mu, fmin, fmax, weights, torsion, reference_point,
        wrench, kappa_rel, eps, max_iter, warm, t, u, make_scratch(), make_work(n, m),
    )
    return code, t, V, steps, kappa, u


@njit
def barrier_batch(positions, normals, models, mu, fmin, fmax, weights, torsion,
                  reference_point, wrench, kappa_rel, eps, max_iter):
    """:func:`barrier_core` over N grasps with the same contact models, one workspace.

    Parameters
    ----------
    positions, normals : (N, n, 3);  models : (n,);  mu, fmin, fmax, torsion : (N, n);
    weights : (N, n, 3);  reference_point : (N, 3);  wrench : (N, 6).

    Returns
    -------
    codes (N,), forces (N, m), V (N,), steps (N,).
    """
    N, n = mu.shape
    m = eq.contact_offsets(models)[-1]
    codes = np.empty(N, dtype=np.int64)
    forces = np.empty((N, m))
    values = np.empty(N)
    steps = np.empty(N, dtype=np.int64)
    u = np.zeros(6)
    scr = make_scratch()
    work = make_work(n, m)
    none = np.empty(0)
    for k in range(N):
        code, V, s, kappa = barrier_core(
            positions[k], normals[k], models, mu[k], fmin[k], fmax[k], weights[k],
            torsion[k], reference_point[k], wrench[k], kappa_rel, eps, max_iter, none,
            forces[k], u, scr, work,
        )
        codes[k] = code
        values[k] = V
        steps[k] = s
    return codes, forces, values, steps


# -- pieces for the Python-side procedure (Proposition 3, phase I, tracking) ------------
@njit
def prepare(record, models):
    """The reduced problem of a grasp given by its record and contact models: (geo, GrT,
    wr, T, residual, u_out)."""
    positions, normals, mu, fmin, fmax, weights, torsion, reference_point, wrench = \
        grasp_fields(record, models.shape[0])
    G = eq.grasp_matrix(positions, normals, models, reference_point)
    scale = eq.wrench_scale(eq.grasp_length(positions, reference_point))
    rank, Gr, wr, t_p, residual, u, T = eq.reduce_equilibrium(G, wrench, scale, True)
    geo = contact_geometry(models, normals, mu, fmin, fmax, weights, torsion)
    return geo, np.ascontiguousarray(Gr.T), wr, T, residual, u


@njit
def start_point(geo, GrT, wr):
    """The projected nominal squeeze of :func:`squeeze_start`, lifted off p_i = 0
    (:func:`lift_zero_forces`). Returns (t, the contact forced to p_i = 0 or −1)."""
    m = geo[GEO_OFFSETS][-1]
    t = np.empty(m)
    squeeze_start(geo, GrT, wr, t, np.empty(m), np.empty(m), make_scratch())
    return t, lift_zero_forces(t, geo, GrT)


@njit
def minimize_from(t, kappa, eps, max_iter, geo, GrT, wr):
    """:func:`minimize` with its own workspace; t is overwritten. Returns (status, V,
    steps, max σ)."""
    scr = make_scratch()
    work = make_work(geo[GEO_MODELS].shape[0], t.shape[0])
    status, V, steps = minimize(t, kappa, eps, max_iter, geo, GrT, wr, scr, work)
    return status, V, steps, max_sigma(t, geo, scr)


@njit
def kappa_sensitivity(t, kappa, geo, GrT):
    """dt̂/dκ at the minimizer t of V_κ: the implicit-function derivative
    −[H Grᵀ; Gr 0]⁻¹ [∂²V/∂t∂κ; 0] (in ker G). Returns (ok, dt/dκ (m,))."""
    scr = make_scratch()
    m = t.shape[0]
    work = make_work(geo[GEO_MODELS].shape[0], m)
    barrier_derivatives(t, kappa, geo, scr, work[W_GRAD], work[W_HESS])
    dg = np.zeros(m)
    kappa_gradient(t, kappa, geo, scr, dg)
    ok, _, _ = kkt_step(dg, np.zeros(GrT.shape[1]), work[W_HESS], GrT, geo, work, np.zeros(m), 0.0,
                        1.0)
    return ok, work[W_STEP].copy()


@njit
def sigmas(t, geo):
    """Every σ_ij(t), (n, 3), NaN past a model's constraint count."""
    return sigma_matrix(t, geo, make_scratch())


@njit
def penalty_duals(t, kappa, geo):
    """The multipliers a V_κ minimizer holds: λ_ij = ω_ij φ'_κ(σ_ij(t)) ((n, 3), NaN past a
    model's count), with ∇V_κ(t) (m,) (= Σ λ_ij ∇σ_ij)."""
    scr = make_scratch()
    n = geo[GEO_MODELS].shape[0]
    weights = geo[GEO_WEIGHTS]
    lam = np.full((n, 3), np.nan)
    g = np.zeros(t.shape[0])
    Hb = np.zeros((n, 4, 4))
    barrier_derivatives(t, kappa, geo, scr, g, Hb)
    for i in range(n):
        J = contact_values(i, t, geo, scr[0])
        for j in range(J):
            lam[i, j] = weights[i, j] * phi_at(scr[0][j], kappa)[1]
    return lam, g
