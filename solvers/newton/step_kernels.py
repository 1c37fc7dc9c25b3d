"""The structured Newton step of the compiled kernels (the shared arguments of
:mod:`.layout_kernels`).

The Hessian of V in t is block diagonal (one d×d block per contact, d ≤ 4), so the
equality-constrained step ``[H Grᵀ; Gr 0][Δt; ν] = [−g; −c]`` is solved by eliminating
through the r×r (r ≤ 6) Schur complement ``S = Gr H⁻¹ Grᵀ``: one Cholesky factor per block,
one of S, O(m r²) per step (:func:`kkt_step`) — never a dense null-space Hessian of a large
ker G. A hard contact's block (the common case) goes through the same code with its
literal size 3, which the compiler unrolls. Where ker G is no larger than the row space
(dim ker G = m − r ≤ r, so m ≤ 12: the two-disk hand has m − r = 1) the barrier Newton
steps instead through the (m − r)×(m − r) reduced Hessian AᵀHA in an orthonormal basis A
of ker G (:func:`null_space_step`), which costs less, needs no block factors and lies in
ker G by construction. The phase-I step has one more variable, the margin s, that couples
every block: it is eliminated as a border of the Schur system (one extra row and column).
At the full rank r = 6 the passes over Gr and a hard block's share of S run with the
literal size in small loops of their own (the same sums in the same order).
"""

import numpy as np

from gfobench.problems._jit import njit
from gfobench.problems.contacts import HARD, SOFT

from .layout_kernels import (
    GEO_MODELS,
    GEO_OFFSETS,
    W_BLOCK,
    W_DELTA,
    W_DNU,
    W_INV,
    W_NU,
    W_REDUCED,
    W_RES_C,
    W_RES_T,
    W_RHS,
    W_SCHUR,
    W_STEP,
    W_Y,
    W_YB,
)

#: relative floor of a Cholesky pivot (modified Cholesky)
PIVOT_FLOOR = 1e-15
#: refinements of a Newton step against the residual of the full system, made while the
#: step's slope −gᵀΔt and quadratic form ΔtᵀHΔt (equal in exact arithmetic) differ by more
#: than CONSISTENCY relative
REFINEMENTS = 2
CONSISTENCY = 1e-8


# -- products with Gr: literal sizes for the full rank r = 6 --------------------------------
@njit(inline=True)
def gr_times(GrT, x, sign, base, out):
    """out (r,) ← base + Gr (sign · x): each sum from base[k] over a = 0 … m − 1 in order
    (x (m,), sign ±1). One pass over GrT's rows (m, r), the r sums side by side; at the
    full rank r = 6 (every grasp with more than two contacts in general position) they
    are six scalars the compiler keeps in registers, instead of a loop of r at run time
    over sums in memory — the same sums in the same order either way."""
    m, r = GrT.shape
    if r == 6:
        v0, v1, v2, v3, v4, v5 = base[0], base[1], base[2], base[3], base[4], base[5]
        for a in range(m):
            xa = sign * x[a]
            v0 += GrT[a, 0] * xa
            v1 += GrT[a, 1] * xa
            v2 += GrT[a, 2] * xa
            v3 += GrT[a, 3] * xa
            v4 += GrT[a, 4] * xa
            v5 += GrT[a, 5] * xa
        out[0], out[1], out[2], out[3], out[4], out[5] = v0, v1, v2, v3, v4, v5
        return
    for k in range(r):
        out[k] = base[k]
    for a in range(m):
        xa = sign * x[a]
        for k in range(r):
            out[k] += GrT[a, k] * xa


@njit(inline=True)
def grt_times(GrT, y, sign, base, out):
    """out (m,) ← base + Grᵀ (sign · y): each entry from base[a] over k = 0 … r − 1 in
    order (y (r,), sign ±1; out may be base). At r = 6 the six sign · y[k] are scalars and
    the sum over k is unrolled."""
    m, r = GrT.shape
    if r == 6:
        y0, y1, y2 = sign * y[0], sign * y[1], sign * y[2]
        y3, y4, y5 = sign * y[3], sign * y[4], sign * y[5]
        for a in range(m):
            out[a] = (base[a] + GrT[a, 0] * y0 + GrT[a, 1] * y1 + GrT[a, 2] * y2
                      + GrT[a, 3] * y3 + GrT[a, 4] * y4 + GrT[a, 5] * y5)
        return
    for a in range(m):
        v = base[a]
        for k in range(r):
            v += GrT[a, k] * (sign * y[k])
        out[a] = v


# -- the structured Newton step ---------------------------------------------------------
@njit(inline=True)
def _block_cholesky(Hb, inv, i, d):
    """In-place lower Cholesky factor of the block Hb[i, :d, :d], a pivot that rounding
    drives below PIVOT_FLOOR · max diag raised to that floor (a block holding an active
    quadratic piece has curvatures 3/κ⁴ beside O(1) ones), and the reciprocals of its
    diagonal into inv[i, :d]: one division per pivot, after which the factor's entries
    and solves multiply (the solves' divisions were chains of dependent ones, each
    several times a multiplication's cost); False when it is not finite."""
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
        q = 1.0 / s
        Hb[i, j, j] = s
        inv[i, j] = q
        for a in range(j + 1, d):
            v = Hb[i, a, j]
            for k in range(j):
                v -= Hb[i, a, k] * Hb[i, j, k]
            Hb[i, a, j] = v * q
    return True


@njit(inline=True)
def _block_forward(Hb, inv, i, d, x, o):
    """x[o : o + d] ← L_i⁻¹ x[o : o + d] (L_i the factor in Hb[i], its diagonal's
    reciprocals in inv[i])."""
    for a in range(d):
        v = x[o + a]
        for k in range(a):
            v -= Hb[i, a, k] * x[o + k]
        x[o + a] = v * inv[i, a]


@njit(inline=True)
def _block_backward(Hb, inv, i, d, x, o):
    """x[o : o + d] ← L_i⁻ᵀ x[o : o + d]."""
    for a in range(d - 1, -1, -1):
        v = x[o + a]
        for k in range(a + 1, d):
            v -= Hb[i, k, a] * x[o + k]
        x[o + a] = v * inv[i, a]


@njit(inline=True)
def _block_solve(Hb, inv, i, d, x, o):
    """x[o : o + d] ← H_i⁻¹ x[o : o + d] = L_i⁻ᵀ L_i⁻¹ x[o : o + d]."""
    _block_forward(Hb, inv, i, d, x, o)
    _block_backward(Hb, inv, i, d, x, o)


@njit(inline=True)
def _block_forward_columns(Hb, inv, i, d, Y, r):
    """Y[:d, k] ← L_i⁻¹ Y[:d, k] for every column k < r."""
    for a in range(d):
        for k in range(r):
            v = Y[a, k]
            for q in range(a):
                v -= Hb[i, a, q] * Y[q, k]
            Y[a, k] = v * inv[i, a]


@njit(inline=True)
def _schur_cholesky(S, r):
    """In-place lower Cholesky factor of the r×r Schur complement, pivot floor as for the
    blocks; False when it is not finite. At r = 6 (a full-rank G, four hard or three soft
    contacts' ker G) with the literal size, which the compiler unrolls: the same
    operations."""
    if r == 6:
        return _cholesky(S, 6)
    return _cholesky(S, r)


@njit(inline=True)
def _cholesky(S, r):
    """:func:`_schur_cholesky` for a given r (a literal where the caller knows it)."""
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


@njit(inline=True)
def _finite_factor(S, r):
    """Whether :func:`_schur_solve` of a zero right-hand side gives zeros with the factor
    in S (r × r): no pivot zero or NaN and no entry below the diagonal infinite or NaN
    (else it gives NaN)."""
    for a in range(r):
        if S[a, a] == 0.0 or S[a, a] != S[a, a]:
            return False
        for k in range(a):
            if not np.isfinite(S[a, k]):
                return False
    return True


@njit(inline=True)
def _schur_solve(S, r, x):
    """x ← S⁻¹ x with S's factor; at r = 6 with the literal size, as
    :func:`_schur_cholesky`."""
    if r == 6:
        _substitute(S, 6, x)
    else:
        _substitute(S, r, x)


@njit(inline=True)
def _substitute(S, r, x):
    """:func:`_schur_solve` for a given r: the forward and back substitutions."""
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


@njit(inline=True)
def _block_schur(Hb, inv, i, d, o, GrT, r, bordered, b, Sr, grb, Y, yb):
    """Contact i's share of the Schur system, its block's factor L_i in Hb[i]
    (:func:`_block_cholesky`): Y = L_i⁻¹ Gr_iᵀ (Gr_i its d rows, r = GrT.shape[1]) and
    Yᵀ Y added to the lower triangle of Sr; when ``bordered``, also yb = L_i⁻¹ b_i and
    Yᵀ yb added to grb. Returns ‖yb‖² (0 without a border)."""
    for a in range(d):
        for k in range(r):
            Y[a, k] = GrT[o + a, k]
    _block_forward_columns(Hb, inv, i, d, Y, r)
    for k in range(r):
        for k2 in range(k + 1):
            w = 0.0
            for a in range(d):
                w += Y[a, k] * Y[a, k2]
            Sr[k, k2] += w
    bb = 0.0
    if bordered:
        for a in range(d):
            yb[a] = b[o + a]
        _block_forward(Hb, inv, i, d, yb, 0)
        for k in range(r):
            v = 0.0
            for a in range(d):
                v += Y[a, k] * yb[a]
            grb[k] += v
        for a in range(d):
            bb += yb[a] * yb[a]
    return bb


@njit(inline=True)
def _hard_schur6(Hb, inv, GrT, offsets, n, Sr):
    """Every contact's share of S = Gr H⁻¹ Grᵀ (r = 6, hard contacts only, no border):
    :func:`_block_schur`'s sums with d = 3 and r = 6 written out, the 21 entries of S's
    lower triangle carried in scalars across the contacts instead of in the (6, 6) array
    (the same products, summed in the same order: the same S to the bit). Hb holds the
    blocks' factors L_i, inv their diagonals' reciprocals; Sr (6, 6) ← S, its upper
    triangle zero."""
    s00 = s10 = s11 = s20 = s21 = s22 = s30 = s31 = s32 = s33 = s40 = 0.0
    s41 = s42 = s43 = s44 = s50 = s51 = s52 = s53 = s54 = s55 = 0.0
    for i in range(n):
        o = offsets[i]
        inv0, inv1, inv2 = inv[i, 0], inv[i, 1], inv[i, 2]
        l10, l20, l21 = Hb[i, 1, 0], Hb[i, 2, 0], Hb[i, 2, 1]
        # the columns of Y = L_i⁻¹ Gr_iᵀ, as _block_forward_columns forms them
        a0 = GrT[o, 0] * inv0
        b0 = (GrT[o + 1, 0] - l10 * a0) * inv1
        c0 = (GrT[o + 2, 0] - l20 * a0 - l21 * b0) * inv2
        a1 = GrT[o, 1] * inv0
        b1 = (GrT[o + 1, 1] - l10 * a1) * inv1
        c1 = (GrT[o + 2, 1] - l20 * a1 - l21 * b1) * inv2
        a2 = GrT[o, 2] * inv0
        b2 = (GrT[o + 1, 2] - l10 * a2) * inv1
        c2 = (GrT[o + 2, 2] - l20 * a2 - l21 * b2) * inv2
        a3 = GrT[o, 3] * inv0
        b3 = (GrT[o + 1, 3] - l10 * a3) * inv1
        c3 = (GrT[o + 2, 3] - l20 * a3 - l21 * b3) * inv2
        a4 = GrT[o, 4] * inv0
        b4 = (GrT[o + 1, 4] - l10 * a4) * inv1
        c4 = (GrT[o + 2, 4] - l20 * a4 - l21 * b4) * inv2
        a5 = GrT[o, 5] * inv0
        b5 = (GrT[o + 1, 5] - l10 * a5) * inv1
        c5 = (GrT[o + 2, 5] - l20 * a5 - l21 * b5) * inv2
        s00 += a0 * a0 + b0 * b0 + c0 * c0
        s10 += a1 * a0 + b1 * b0 + c1 * c0
        s11 += a1 * a1 + b1 * b1 + c1 * c1
        s20 += a2 * a0 + b2 * b0 + c2 * c0
        s21 += a2 * a1 + b2 * b1 + c2 * c1
        s22 += a2 * a2 + b2 * b2 + c2 * c2
        s30 += a3 * a0 + b3 * b0 + c3 * c0
        s31 += a3 * a1 + b3 * b1 + c3 * c1
        s32 += a3 * a2 + b3 * b2 + c3 * c2
        s33 += a3 * a3 + b3 * b3 + c3 * c3
        s40 += a4 * a0 + b4 * b0 + c4 * c0
        s41 += a4 * a1 + b4 * b1 + c4 * c1
        s42 += a4 * a2 + b4 * b2 + c4 * c2
        s43 += a4 * a3 + b4 * b3 + c4 * c3
        s44 += a4 * a4 + b4 * b4 + c4 * c4
        s50 += a5 * a0 + b5 * b0 + c5 * c0
        s51 += a5 * a1 + b5 * b1 + c5 * c1
        s52 += a5 * a2 + b5 * b2 + c5 * c2
        s53 += a5 * a3 + b5 * b3 + c5 * c3
        s54 += a5 * a4 + b5 * b4 + c5 * c4
        s55 += a5 * a5 + b5 * b5 + c5 * c5
    Sr[:, :] = 0.0
    Sr[0, 0] = s00
    Sr[1, 0], Sr[1, 1] = s10, s11
    Sr[2, 0], Sr[2, 1], Sr[2, 2] = s20, s21, s22
    Sr[3, 0], Sr[3, 1], Sr[3, 2], Sr[3, 3] = s30, s31, s32, s33
    Sr[4, 0], Sr[4, 1], Sr[4, 2], Sr[4, 3], Sr[4, 4] = s40, s41, s42, s43, s44
    Sr[5, 0], Sr[5, 1], Sr[5, 2], Sr[5, 3], Sr[5, 4], Sr[5, 5] = s50, s51, s52, s53, s54, s55


@njit(inline=True)
def _kkt_factor(Hb, inv, GrT, r, bordered, models, offsets, b, hss, Sr, grb, z2, Y, yb):
    """Factor the step's system: every block H_i = L_i L_iᵀ (in place in Hb, the
    reciprocals of its diagonal in inv), the Schur complement S = Gr H⁻¹ Grᵀ = L_S L_Sᵀ
    (in Sr), Gr H⁻¹ b (grb) and S⁻¹ Gr H⁻¹ b (z2; zero without a border, not solved for).

    Returns (ok, coef): coef = h_ss − bᵀH⁻¹b + (Gr H⁻¹ b)ᵀ S⁻¹ (Gr H⁻¹ b), the border's
    Schur complement; ok False when a factor fails. Without a border (``bordered`` False:
    b = 0) the border's terms are skipped; they would be exact zeros, so the factors are
    the same to the bit.

    The blocks are factored in one pass and their shares of S added in a second: a
    factor is a chain of square roots and divisions, and a pass of only those chains lets
    the processor overlap the chains of consecutive contacts."""
    n = models.shape[0]
    ok = True
    hard = True
    for i in range(n):
        # hard and soft blocks with their literal sizes, which the compiler unrolls
        if models[i] == HARD:
            ok = _block_cholesky(Hb, inv, i, 3) and ok
        elif models[i] == SOFT:
            ok = _block_cholesky(Hb, inv, i, 4) and ok
            hard = False
        else:
            ok = _block_cholesky(Hb, inv, i, 1) and ok
            hard = False
    for a in range(r):
        grb[a] = 0.0
        for k in range(r):
            Sr[a, k] = 0.0
    bb = 0.0
    if hard and r == 6 and not bordered:
        # every Newton step on V of a grasp of hard contacts at full rank
        _hard_schur6(Hb, inv, GrT, offsets, n, Sr)
    else:
        for i in range(n):
            if models[i] == HARD:
                bb += _block_schur(Hb, inv, i, 3, offsets[i], GrT, r, bordered, b, Sr, grb, Y,
                                   yb)
            elif models[i] == SOFT:
                bb += _block_schur(Hb, inv, i, 4, offsets[i], GrT, r, bordered, b, Sr, grb, Y,
                                   yb)
            else:
                bb += _block_schur(Hb, inv, i, 1, offsets[i], GrT, r, bordered, b, Sr, grb, Y,
                                   yb)
    ok = _schur_cholesky(Sr, r) and ok
    coef = hss - bb
    if not bordered:
        # Gr H⁻¹ b = 0, so z2 = S⁻¹ 0 = 0 without the solve, and the step fails where
        # that solve would have given NaN (and so a NaN coef)
        for k in range(r):
            z2[k] = 0.0
        return ok and _finite_factor(Sr, r) and coef > 0.0, coef
    for k in range(r):
        z2[k] = grb[k]
    _schur_solve(Sr, r, z2)
    for k in range(r):
        coef += grb[k] * z2[k]
    return ok and coef > 0.0, coef


@njit(inline=True)
def _blocks_solve(Hb, inv, models, offsets, x):
    """x ← H⁻¹ x block by block (Hb holding the factors; every block with its literal
    size)."""
    for i in range(models.shape[0]):
        if models[i] == HARD:
            _block_solve(Hb, inv, i, 3, x, offsets[i])
        elif models[i] == SOFT:
            _block_solve(Hb, inv, i, 4, x, offsets[i])
        else:
            _block_solve(Hb, inv, i, 1, x, offsets[i])


@njit(inline=True)
def _kkt_solve(g, c, gs, Hb, inv, GrT, r, bordered, models, offsets, b, coef, Sr, grb, z2,
               d_out, nu):
    """Solve the factored system for the right-hand side (−g, −g_s, −c): Δt into d_out,
    ν into nu; returns Δs (r = GrT.shape[1]; 0 without a border, whose terms are then
    skipped)."""
    m = GrT.shape[0]
    # h = H⁻¹ g (in d_out), then ν = S⁻¹(c − Gr h) and bᵀh
    for a in range(m):
        d_out[a] = g[a]
    _blocks_solve(Hb, inv, models, offsets, d_out)
    bh = 0.0
    if bordered:
        for a in range(m):
            bh += b[a] * d_out[a]
    gr_times(GrT, d_out, -1.0, c, nu)
    _schur_solve(Sr, r, nu)
    ds = 0.0
    if bordered:
        rhs = -gs + bh
        for k in range(r):
            rhs += grb[k] * nu[k]
        ds = rhs / coef
        for k in range(r):
            nu[k] -= z2[k] * ds
    # Δt = −H⁻¹ (g + b Δs + Grᵀ ν)
    base = g
    if bordered:
        for a in range(m):
            d_out[a] = g[a] + b[a] * ds
        base = d_out
    grt_times(GrT, nu, 1.0, base, d_out)
    for a in range(m):
        d_out[a] = -d_out[a]
    _blocks_solve(Hb, inv, models, offsets, d_out)
    return ds


@njit(inline=True)
def _block_times(Hb, i, d, x, o, out):
    """out[o : o + d] ← H_i x[o : o + d] = L_i L_iᵀ x[o : o + d] (L_i the factor in Hb[i])."""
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


@njit(inline=True)
def _block_form(Hb, i, d, x, o):
    """x_iᵀ H_i x_i = ‖L_iᵀ x_i‖² (x_i = x[o : o + d], L_i the factor in Hb[i])."""
    v = 0.0
    for a in range(d):
        u = 0.0
        for k in range(a, d):
            u += Hb[i, k, a] * x[o + k]
        v += u * u
    return v


@njit(inline=True)
def _hessian_form(Hb, models, offsets, x):
    """xᵀ H x = Σ_i ‖L_iᵀ x_i‖² (Hb holding the factors; every block with its literal
    size): half the products of H x."""
    v = 0.0
    for i in range(models.shape[0]):
        if models[i] == HARD:
            v += _block_form(Hb, i, 3, x, offsets[i])
        elif models[i] == SOFT:
            v += _block_form(Hb, i, 4, x, offsets[i])
        else:
            v += _block_form(Hb, i, 1, x, offsets[i])
    return v


@njit(inline=True)
def _hessian_times(Hb, models, offsets, x, out):
    """out ← H x with H = L Lᵀ block by block (Hb holding the factors; every block with
    its literal size)."""
    for i in range(models.shape[0]):
        if models[i] == HARD:
            _block_times(Hb, i, 3, x, offsets[i], out)
        elif models[i] == SOFT:
            _block_times(Hb, i, 4, x, offsets[i], out)
        else:
            _block_times(Hb, i, 1, x, offsets[i], out)


@njit
def kkt_step(g, c, Hb, GrT, geo, work, b, gs, hss):
    """The equality-constrained Newton step, by block elimination.

    Solves ``H Δt + b Δs + Grᵀν = −g``, ``bᵀΔt + h_ss Δs = −g_s``, ``Gr Δt = −c`` for Δt
    (written into ``work``'s d), ν (``work``'s v3) and Δs, with H the block-diagonal
    Hessian ``Hb`` (overwritten by its Cholesky factors), b (m,) the border and g_s, h_ss
    its scalars. Without a border — (b, g_s, h_ss) = (0, 0, 1), Newton on V: every caller
    but phase I — the border's terms, exact zeros, are skipped (a run-time test), which
    gives the bordered body's results to the bit (a test pins it with the border
    (0, 0, 2), which has the same Δt and ν). The Schur complement of a V_κ whose quadratic
    pieces are active is badly conditioned (block curvatures 3/κ⁴ beside O(1)), so while
    the step's slope −gᵀΔt and its quadratic form ΔtᵀHΔt (equal in exact arithmetic)
    disagree, the solution is refined against the residual of the full system (same
    factors, at most REFINEMENTS times), and Δt is finally projected exactly onto
    {Gr Δt = −c}. (A literal r = 6 in the whole body, unrolled by the compiler, was
    1.37–1.54× faster per step but doubled the kernels' cold compile: docs/newton.md. The
    literal r = 6 is kept in two small loops instead: the passes over Gr, :func:`gr_times`
    and :func:`grt_times`, and the hard blocks' shares of S, :func:`_hard_schur6` — the
    same sums in the same order.)

    It is the costliest kernel to compile (28 s of CPU from an empty cache, docs/newton.md),
    and numba compiles it once per argument types: every caller passes geo with the same types
    (:func:`.layout_kernels.contact_geometry`) and no literal constant, so it is compiled
    once.

    Returns
    -------
    (ok, λ², Δs): ok False when a factor fails; λ² = −(gᵀΔt + g_s Δs), the squared Newton
    decrement when c = 0 (the step's directional derivative, which the line search uses).
    """
    bordered = gs != 0.0 or hss != 1.0
    for a in range(b.shape[0]):
        if b[a] != 0.0:
            bordered = True
            break
    r = GrT.shape[1]
    models, offsets = geo[GEO_MODELS], geo[GEO_OFFSETS]
    d_out, Sr, grb, nu = work[W_STEP], work[W_SCHUR], work[W_RHS], work[W_NU]
    z2, Y, yb, inv = work[W_BLOCK], work[W_Y], work[W_YB], work[W_INV]
    res_t, delta, res_c, dnu = work[W_RES_T], work[W_DELTA], work[W_RES_C], work[W_DNU]
    m = GrT.shape[0]
    ok, coef = _kkt_factor(Hb, inv, GrT, r, bordered, models, offsets, b, hss, Sr, grb, z2, Y,
                           yb)
    ds = 0.0
    res_s = 0.0
    for it in range(REFINEMENTS + 1):
        # the solve (it = 0), then each refinement against the residual of the full system
        # (same factors): one call of the inlined solve, which is compiled once per call
        rhs_t, rhs_c, rhs_s, out_t, out_nu = ((g, c, gs, d_out, nu) if it == 0
                                              else (res_t, res_c, res_s, delta, dnu))
        dds = _kkt_solve(rhs_t, rhs_c, rhs_s, Hb, inv, GrT, r, bordered, models, offsets, b,
                         coef, Sr, grb, z2, out_t, out_nu)
        if it:
            for a in range(m):
                d_out[a] += delta[a]
            for k in range(r):
                nu[k] += dnu[k]
        ds = dds if it == 0 else ds + dds
        # the step's two decrement estimates, −(gᵀΔt + g_s Δs) and its quadratic form: they
        # agree in exact arithmetic; refine only when they do not (ill-conditioning). The
        # form is Σ‖L_iᵀ Δt_i‖², and H Δt is formed only for a refinement's residual
        slope = -gs * ds
        form = hss * ds * ds + _hessian_form(Hb, models, offsets, d_out)
        for a in range(m):
            slope -= g[a] * d_out[a]
            if bordered:
                form += 2.0 * b[a] * ds * d_out[a]
        if it == REFINEMENTS or abs(slope - form) <= CONSISTENCY * (abs(slope) + abs(form)):
            break
        # the residual of [H Grᵀ b; Gr 0 0; bᵀ 0 h_ss] [Δt; ν; Δs] + [g; c; g_s]
        _hessian_times(Hb, models, offsets, d_out, delta)
        res_s = gs + hss * ds
        for a in range(m):
            res_t[a] = g[a] + delta[a] + b[a] * ds if bordered else g[a] + delta[a]
            if bordered:
                res_s += b[a] * d_out[a]
        grt_times(GrT, nu, 1.0, res_t, res_t)
        gr_times(GrT, d_out, 1.0, c, res_c)
    # exact projection onto {Gr Δt = −c} (Gr has orthonormal rows): its rounding would
    # otherwise meet the large multipliers ν of an active quadratic piece
    gr_times(GrT, d_out, 1.0, c, res_c)
    grt_times(GrT, res_c, -1.0, d_out, d_out)
    lam2 = -gs * ds
    for a in range(m):
        lam2 -= g[a] * d_out[a]
    return ok, lam2, ds


@njit
def null_basis(GrT, A):
    """A[:, :m − r] ← an orthonormal basis of ker G (the complement in R^m of GrT's
    orthonormal columns) when m − r ≤ r, and return m − r; else return −1 (A untouched).

    The pivoted Cholesky factor of the projector P = I − Grᵀ Gr onto ker G: column k is
    column j of P − Σ_{q<k} A_q A_qᵀ (the unit vector e_j with its parts along Gr's rows
    and the columns so far removed, the coefficients being entries of GrT and A), for the
    j with the largest part left, normalized. P = A Aᵀ makes A's columns orthonormal; the
    part left is at least 1/m, so rounding leaves them orthonormal and in ker G to
    ≈ 1e-15 (O(m r dk); one sum over the m rows per column, its norm: 0.68 µs at
    m = 12 against 2.47 µs for the two-pass Gram–Schmidt it replaces, docs/newton.md)."""
    m, r = GrT.shape
    dk = m - r
    if dk > r or dk > A.shape[1]:
        return -1
    left = np.empty(m)
    for a in range(m):
        v = 1.0
        for q in range(r):
            v -= GrT[a, q] * GrT[a, q]
        left[a] = v
    for k in range(dk):
        j = 0
        for a in range(1, m):
            if left[a] > left[j]:
                j = a
        norm = 0.0
        for a in range(m):
            v = 1.0 if a == j else 0.0
            for q in range(r):
                v -= GrT[a, q] * GrT[j, q]
            for q in range(k):
                v -= A[a, q] * A[j, q]
            A[a, k] = v
            norm += v * v
        norm = np.sqrt(norm)
        for a in range(m):
            A[a, k] /= norm
            left[a] -= A[a, k] * A[a, k]
        left[j] = -1.0
    return dk


@njit(inline=True)
def _reduced_share(Hb, i, d, o, A, dk, g, Y, R, y):
    """Contact i's share of the reduced system (d its block's size, o its offset in t):
    Y = H_i A_i (A_i rows o … o + d − 1 of A), A_iᵀ Y added to the lower triangle of R
    (dk × dk) and −A_iᵀ g_i to y (dk,)."""
    for a in range(d):
        for k in range(dk):
            v = 0.0
            for b in range(d):
                v += Hb[i, a, b] * A[o + b, k]
            Y[a, k] = v
    for k in range(dk):
        v = 0.0
        for a in range(d):
            v -= A[o + a, k] * g[o + a]
        y[k] += v
        for q in range(k + 1):
            v = 0.0
            for a in range(d):
                v += A[o + a, k] * Y[a, q]
            R[k, q] += v


@njit(inline=True)
def _null_space_solve(g, Hb, A, dk, models, offsets, d_out, R, y, Y):
    """:func:`null_space_step`'s work for a dk (a literal where the caller knows it):
    the reduced system's shares, its factor and solve, Δt = A y into d_out. Returns
    (ok, λ²)."""
    for k in range(dk):
        y[k] = 0.0
        for q in range(dk):
            R[k, q] = 0.0
    for i in range(models.shape[0]):
        # hard and soft blocks with their literal sizes, which the compiler unrolls
        if models[i] == HARD:
            _reduced_share(Hb, i, 3, offsets[i], A, dk, g, Y, R, y)
        elif models[i] == SOFT:
            _reduced_share(Hb, i, 4, offsets[i], A, dk, g, Y, R, y)
        else:
            _reduced_share(Hb, i, 1, offsets[i], A, dk, g, Y, R, y)
    ok = _schur_cholesky(R, dk)
    _schur_solve(R, dk, y)
    lam2 = 0.0
    for a in range(g.shape[0]):
        v = 0.0
        for k in range(dk):
            v += A[a, k] * y[k]
        d_out[a] = v
        lam2 -= g[a] * v
    return ok, lam2


@njit(inline=True)
def null_space_step(g, Hb, A, dk, geo, work):
    """The Newton step Δt = −A (Aᵀ H A)⁻¹ Aᵀ g on {G t + w = 0} through the dk×dk reduced
    Hessian in the basis A (m, dk) of ker G (:func:`null_basis`, dk ≤ r ≤ 6): O(m dk²),
    no larger than the Schur complement's O(m r²) and without its ill-conditioning (the
    step lies in ker G by construction), so no refinement is needed. Δt goes into
    ``work``'s d; Hb is read, not overwritten. dk = 6 (four hard contacts, three soft
    ones) runs with the literal size, which the compiler unrolls: the same sums in the
    same order.

    Returns (ok, λ²): ok False when the reduced Hessian's factor fails; λ² = −gᵀΔt."""
    models, offsets = geo[GEO_MODELS], geo[GEO_OFFSETS]
    d_out, R, y, Y = work[W_STEP], work[W_SCHUR], work[W_REDUCED], work[W_Y]
    if dk == 6:
        return _null_space_solve(g, Hb, A, 6, models, offsets, d_out, R, y, Y)
    return _null_space_solve(g, Hb, A, dk, models, offsets, d_out, R, y, Y)


@njit(inline=True)
def _reflect(A, k, beta, x):
    """x[k:] ← (I − v vᵀ/β) x[k:], the Householder reflection whose v is A[k:, k]."""
    v = 0.0
    for a in range(k, A.shape[0]):
        v += A[a, k] * x[a]
    v /= beta
    for a in range(k, A.shape[0]):
        x[a] -= v * A[a, k]


@njit
def lsq_step(g, Hb, GrT, geo, work, factor):
    """The Newton step on {Gr Δt = 0} in its least-squares form, for a V whose block
    curvatures span more than double precision resolves in the Schur complement
    S = Gr H⁻¹ Grᵀ or the reduced Hessian (fmax / fmin ≳ 1e3 beside an active quadratic
    piece: 3/κ⁴ against 3/fmax⁴), where :func:`kkt_step` and :func:`null_space_step` can
    return a direction that is no descent one (λ² < 0).

    With H = L Lᵀ (block Cholesky factors) and Δt = L⁻ᵀ z, the step is the z nearest to
    −L⁻¹g with (L⁻¹Grᵀ)ᵀ z = 0: z = −(I − QQᵀ) L⁻¹g, where Q R = M = L⁻¹Grᵀ (m × r) is a
    Householder QR of M's rows sorted by decreasing size (row-wise stable for such graded
    rows, where S = MᵀM squares their range). Its decrement −gᵀΔt = ‖z‖² is a sum of
    squares, so the direction is a descent one up to rounding of its own size; ν is not
    formed. ``factor``: factor H's blocks first (into Hb and work's inv), else Hb holds
    :func:`kkt_step`'s factors. O(m r²), with its own arrays: it is a rescue, not the
    common step. Δt goes into work's d.

    Returns λ² = −gᵀΔt, NaN when a block's factor fails."""
    m, r = GrT.shape
    models, offsets = geo[GEO_MODELS], geo[GEO_OFFSETS]
    inv, d_out = work[W_INV], work[W_STEP]
    M = np.empty((m, r))
    y = np.empty(m)
    for i in range(models.shape[0]):
        size = 3 if models[i] == HARD else (4 if models[i] == SOFT else 1)
        o = offsets[i]
        if factor and not _block_cholesky(Hb, inv, i, size):
            return np.nan
        for a in range(size):
            y[o + a] = g[o + a]
            for k in range(r):
                M[o + a, k] = GrT[o + a, k]
        _block_forward(Hb, inv, i, size, y, o)
        for k in range(r):
            for a in range(size):
                v = M[o + a, k]
                for q in range(a):
                    v -= Hb[i, a, q] * M[o + q, k]
                M[o + a, k] = v * inv[i, a]
    size_of = np.empty(m)
    for a in range(m):
        top = 0.0
        for k in range(r):
            top = max(top, abs(M[a, k]))
        size_of[a] = -top
    order = np.argsort(size_of)
    A = M[order]
    x = y[order]
    # Householder reflections H_k = I − v vᵀ / β on rows k … m − 1, v kept in A's column k
    beta = np.zeros(r)
    for k in range(r):
        norm = 0.0
        for a in range(k, m):
            norm += A[a, k] * A[a, k]
        norm = np.sqrt(norm)
        if norm == 0.0:
            continue
        alpha = -norm if A[k, k] >= 0.0 else norm
        A[k, k] -= alpha
        beta[k] = -alpha * A[k, k]
        for q in range(k + 1, r):
            _reflect(A, k, beta[k], A[:, q])
        _reflect(A, k, beta[k], x)
    # Qᵀ(L⁻¹g) is x: drop its first r entries (range(M)) and apply Q back
    for k in range(r):
        x[k] = 0.0
    for k in range(r - 1, -1, -1):
        if beta[k] != 0.0:
            _reflect(A, k, beta[k], x)
    for a in range(m):
        d_out[order[a]] = -x[a]
    lam2 = 0.0
    for i in range(models.shape[0]):
        size = 3 if models[i] == HARD else (4 if models[i] == SOFT else 1)
        _block_backward(Hb, inv, i, size, d_out, offsets[i])
    for a in range(m):
        lam2 -= g[a] * d_out[a]
    return lam2


@njit(inline=True)
def equality_residual(t, GrT, wr, out):
    """out (r,) ← Gr t + wr."""
    gr_times(GrT, t, 1.0, wr, out)


@njit(inline=True)
def project(t, GrT, wr, c):
    """t ← t − Grᵀ(Gr t + wr): the nearest point of the affine set {G t + w = 0}
    (c (r,) is scratch)."""
    equality_residual(t, GrT, wr, c)
    grt_times(GrT, c, -1.0, t, t)


@njit(inline=True)
def trial_point(t, d, alpha, GrT, wr, t2, c):
    """t2 ← the projection of t + α d onto the affine set (c (r,) is scratch): every trial
    point of a line search, so the rounding of long steps does not accumulate in the
    equilibrium residual."""
    for a in range(t.shape[0]):
        t2[a] = t[a] + alpha * d[a]
    project(t2, GrT, wr, c)
