"""Compiled struct-of-arrays kernel of the batch solver for n ≥ 3 hard contacts: blocks
of :data:`BLOCK` grasps with the same n, every lane through the same fixed schedule of
Newton steps, the loops over the lanes innermost. A lane array "(rows, BLOCK)" is flat,
row-major: entry (row, l) at row · BLOCK + l (rows a constant apart, so that LLVM can
vectorize a lane loop that reads and writes several rows), indexed by the unsigned
:func:`_lane`. LLVM vectorizes every lane loop but the 6×6 factorization's (the
derivatives and inverse blocks, the Schur complement and its solve, the line search's
values, the residual, the direction): 4 lanes per AVX2 instruction.

Per lane, the procedure of a single ``barrier:newton`` solve on the equilibrium set
{G t + w = 0}, G = [Σ p_i; Σ (c_i − r) × p_i]:

1. the start: of the projected squeezes P(β t_nom), β ∈ :data:`kernels.SQUEEZES`
   (t_nom pushes every contact along n at (fmin + fmax)/2, P the projection onto the
   equilibrium set through a Cholesky factor of G Gᵀ), the one with the least max σ;
2. the loose phase: :data:`LOOSE_STEPS` Newton steps on V_K at each K = LOOSE_KAPPA ·
   min fmin, ÷ LOOSE_REDUCTION, … (the stages of :func:`.kernels.loose_phase`, K ≥ κ̄);
3. :data:`NEWTON_STEPS` Newton steps on V_κ̄, then a last one, which must be below
   :data:`STEP_TOL` · max fmax; then Proposition 2 (every σ < −κ̄) → ``optimal``.

A Newton step is the equality-constrained one, [H Gᵀ; G 0][Δt; ν] = [−g; −(G t + w)],
through the 6×6 Schur complement S = Σ_i G_i H_i⁻¹ G_iᵀ (one 3×3 Cholesky factor per
contact, one 6×6 per lane), and its length is the best of :data:`ALPHAS` by V_K (a
select per trial, no branch; where none lowers V_K, t stays). V_K is finite everywhere, so every
trial point can be evaluated. The minimizer of V_κ̄ is the single solver's (the path to
it differs), so the forces agree to its stopping rule.

A lane with a rank-deficient G (a pivot of G Gᵀ or of S below :data:`PIVOT_REL` of the
largest), a start at p_i = 0, no convergence within the schedule or Proposition 2 failing
(every infeasible or undetermined grasp among them) is left UNDECIDED
(:data:`.batch_kernels.UNDECIDED`) for the general compiled loop
(:func:`.batch_kernels.finish`), so every status is the single solver's. σ is
:func:`gfobench.problems.sigma.hard_rows`, φ_κ :func:`gfobench.problems.cost.phi_at`.
"""

import numpy as np

from gfobench.problems._jit import njit
from gfobench.problems.cost import hard_cost_at, phi_inline
from gfobench.problems.sigma import hard_rows

from . import batch_kernels, kernels
from .lane_kernels import alpha_inline

#: lanes per block
BLOCK = 32
#: Newton steps per loose stage (K = 3, 0.3, 0.03 · min fmin, each at least κ̄)
LOOSE_STEPS = 2
#: the loose stages' K relative to min fmin
LOOSE_STAGES = (kernels.LOOSE_KAPPA, kernels.LOOSE_KAPPA / kernels.LOOSE_REDUCTION,
                kernels.LOOSE_KAPPA / kernels.LOOSE_REDUCTION ** 2)
#: Newton steps on V_κ̄ before the last one
NEWTON_STEPS = 7
#: the trial step lengths; the one with the least V_K is taken
ALPHAS = (2.0, 1.0, 0.5)
#: the last Newton step must be below this · max fmax (it then leaves an error of the
#: order of its square); a step that moved t more than this counts as an iteration
STEP_TOL = 1e-7
#: a Cholesky pivot below this · the largest diagonal entry marks a rank-deficient lane
PIVOT_REL = 1e-12
#: the packed lower triangle of a symmetric 6×6 matrix: entry (a, b), a ≥ b, is row
#: a (a + 1) / 2 + b
PACKED = 21


@njit(inline=True)
def _lane(row, l):
    """The index of entry (row, l) of a lane array, unsigned: numba wraps a signed index
    that may be negative (a select on every computed index), which hides a store's
    stride from LLVM's dependence analysis and keeps the loop scalar ("unsafe indirect
    dependence"); an unsigned index is used as it is."""
    return np.uint64(row * BLOCK + l)


@njit(inline=True)
def _get(A, row, l):
    """Rows row … row + 2 of lane l of a lane array A (a contact's 3-vector)."""
    return A[_lane(row, l)], A[_lane(row + 1, l)], A[_lane(row + 2, l)]


@njit(inline=True)
def _put(A, row, l, x0, x1, x2):
    """Rows row … row + 2 of lane l of A ← (x0, x1, x2)."""
    A[_lane(row, l)] = x0
    A[_lane(row + 1, l)] = x1
    A[_lane(row + 2, l)] = x2


@njit(inline=True)
def _cross(a, b):
    """a × b (3-tuples)."""
    return a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]


@njit(inline=True)
def _times(M, i, l, x0, x1, x2):
    """M_i x for contact i's symmetric block M_i (rows 6 i … 6 i + 5 of M, packed as in
    :func:`_block`) at lane l."""
    m00, m10, m20 = _get(M, 6 * i, l)
    m11, m21, m22 = _get(M, 6 * i + 3, l)
    return (m00 * x0 + m10 * x1 + m20 * x2, m10 * x0 + m11 * x1 + m21 * x2,
            m20 * x0 + m21 * x1 + m22 * x2)


@njit(inline=True)
def _value(p0, p1, p2, n0, n1, n2, alpha, fmin, fmax, w0, w1, w2, K):
    """Σ_j ω_j φ_K(σ_j) of one hard contact at p and its largest σ [N⁻², N]. Scalars
    only: an inlined helper that takes arrays leaves reference counting in the lane loop,
    which then does not vectorize."""
    r = np.sqrt(p0 * p0 + p1 * p1 + p2 * p2)
    s0, s1, s2 = hard_rows(r, p0 * n0 + p1 * n1 + p2 * n2, alpha, fmin, fmax)
    f0, _, _ = phi_inline(s0, K)
    f1, _, _ = phi_inline(s1, K)
    f2, _, _ = phi_inline(s2, K)
    top = s0 if s0 > s1 else s1
    return w0 * f0 + w1 * f1 + w2 * f2, (top if top > s2 else s2)


@njit(inline=True)
def _block(T, NR, WT, AL, F0, F1, K, i, l):
    """Contact i's share of V_K at lane l's t: its value, gradient g (3) and the inverse M
    (6: 00, 10, 20, 11, 21, 22) of its Hessian block (:func:`.cost.hard_cost_at`), by a
    3×3 Cholesky factor; and the smallest pivot² relative to the block's largest diagonal
    entry."""
    p0, p1, p2 = _get(T, 3 * i, l)
    n0, n1, n2 = _get(NR, 3 * i, l)
    w0, w1, w2 = _get(WT, 3 * i, l)
    v, g0, g1, g2, H00, H10, H20, H11, H21, H22 = hard_cost_at(
        p0, p1, p2, n0, n1, n2, AL[_lane(i, l)], F0[_lane(i, l)], F1[_lane(i, l)], w0, w1, w2,
        K[l])
    l00 = np.sqrt(H00)
    l10 = H10 / l00
    l20 = H20 / l00
    q11 = H11 - l10 * l10
    l11 = np.sqrt(q11)
    l21 = (H21 - l20 * l10) / l11
    q22 = H22 - l20 * l20 - l21 * l21
    l22 = np.sqrt(q22)
    i00, i11, i22 = 1.0 / l00, 1.0 / l11, 1.0 / l22
    i10 = -l10 * i00 * i11
    i21 = -l21 * i11 * i22
    i20 = -(l20 * i00 + l21 * i10) * i22
    big = H00 if H00 > H11 else H11
    big = big if big > H22 else H22
    pivot = (q11 if q11 < q22 else q22) / big
    return (v, g0, g1, g2,
            i00 * i00 + i10 * i10 + i20 * i20, i11 * i10 + i21 * i20, i22 * i20,
            i11 * i11 + i21 * i21, i22 * i21, i22 * i22, pivot)


@njit
def _derivatives(T, NR, WT, AL, F0, F1, K, n, size, M, GR, V, ok):
    """Per lane at t (T): the inverse Hessian blocks into M (6 n rows), the gradient into
    GR (3 n), V_K into V, and ok[l] cleared where a block's relative pivot is below
    PIVOT_REL or not a number (p_i = 0). Each output has an array of its own: a lane
    loop that reads and writes rows of one array a run-time distance apart is not
    vectorized."""
    for l in range(size):
        V[l] = 0.0
    for i in range(n):
        for l in range(size):
            v, g0, g1, g2, m0, m1, m2, m3, m4, m5, pivot = _block(T, NR, WT, AL, F0, F1, K,
                                                                  i, l)
            V[l] += v
            _put(GR, 3 * i, l, g0, g1, g2)
            _put(M, 6 * i, l, m0, m1, m2)
            _put(M, 6 * i + 3, l, m3, m4, m5)
            ok[l] = ok[l] & (pivot > PIVOT_REL)


@njit
def _schur(C, M, n, size, S):
    """S (PACKED, BLOCK) ← Σ_i G_i M_i G_iᵀ, G_i = [I; [c_i]×] (c_i rows 3 i … 3 i + 2 of
    C, the contact's position relative to the reference point [m]; M_i symmetric, packed
    as in :func:`_block`)."""
    for a in range(PACKED * BLOCK):
        S[a] = 0.0
    for i in range(n):
        for l in range(size):
            c = _get(C, 3 * i, l)
            m00, m10, m20 = _get(M, 6 * i, l)
            m11, m21, m22 = _get(M, 6 * i + 3, l)
            # P = [c]× M, column by column;  S_ττ = [c]× Pᵀ, column j = c × P[j, :]
            p00, p10, p20 = _cross(c, (m00, m10, m20))
            p01, p11, p21 = _cross(c, (m10, m11, m21))
            p02, p12, p22 = _cross(c, (m20, m21, m22))
            q00, q10, q20 = _cross(c, (p00, p01, p02))
            _, q11, q21 = _cross(c, (p10, p11, p12))
            _, _, q22 = _cross(c, (p20, p21, p22))
            S[_lane(0, l)] += m00
            S[_lane(1, l)] += m10
            S[_lane(2, l)] += m11
            S[_lane(3, l)] += m20
            S[_lane(4, l)] += m21
            S[_lane(5, l)] += m22
            S[_lane(6, l)] += p00
            S[_lane(7, l)] += p01
            S[_lane(8, l)] += p02
            S[_lane(9, l)] += q00
            S[_lane(10, l)] += p10
            S[_lane(11, l)] += p11
            S[_lane(12, l)] += p12
            S[_lane(13, l)] += q10
            S[_lane(14, l)] += q11
            S[_lane(15, l)] += p20
            S[_lane(16, l)] += p21
            S[_lane(17, l)] += p22
            S[_lane(18, l)] += q20
            S[_lane(19, l)] += q21
            S[_lane(20, l)] += q22


@njit
def _cholesky(S, size, ok):
    """S (PACKED, BLOCK) ← its lower Cholesky factor, per lane; ok[l] cleared where a
    pivot falls below PIVOT_REL of the largest diagonal entry."""
    for l in range(size):
        big = 0.0
        for a in range(6):
            d = S[_lane(a * (a + 1) // 2 + a, l)]
            big = d if d > big else big
        for a in range(6):
            ra = a * (a + 1) // 2
            for b in range(a + 1):
                rb = b * (b + 1) // 2
                s = S[_lane(ra + b, l)]
                for k in range(b):
                    s -= S[_lane(ra + k, l)] * S[_lane(rb + k, l)]
                if b < a:
                    S[_lane(ra + b, l)] = s / S[_lane(rb + b, l)]
                else:
                    ok[l] = ok[l] and s > PIVOT_REL * big
                    S[_lane(ra + a, l)] = np.sqrt(s if s > 0.0 else 1.0)


@njit
def _solve(S, R, size):
    """R (6, BLOCK) ← (L Lᵀ)⁻¹ R, L the factor of :func:`_cholesky` in S."""
    for l in range(size):
        for a in range(6):
            ra = a * (a + 1) // 2
            s = R[_lane(a, l)]
            for k in range(a):
                s -= S[_lane(ra + k, l)] * R[_lane(k, l)]
            R[_lane(a, l)] = s / S[_lane(ra + a, l)]
        for a in range(5, -1, -1):
            s = R[_lane(a, l)]
            for k in range(a + 1, 6):
                s -= S[_lane(k * (k + 1) // 2 + a, l)] * R[_lane(k, l)]
            R[_lane(a, l)] = s / S[_lane(a * (a + 1) // 2 + a, l)]


@njit
def _residual(T, C, WR, n, size, R):
    """R (6, BLOCK) ← G t + w per lane."""
    for a in range(6 * BLOCK):
        R[a] = WR[a]
    for i in range(n):
        for l in range(size):
            p = _get(T, 3 * i, l)
            m0, m1, m2 = _cross(_get(C, 3 * i, l), p)
            f0, f1, f2 = _get(R, 0, l)
            _put(R, 0, l, f0 + p[0], f1 + p[1], f2 + p[2])
            t0, t1, t2 = _get(R, 3, l)
            _put(R, 3, l, t0 + m0, t1 + m1, t2 + m2)


@njit
def _rhs(C, M, GR, n, size, R):
    """R ← R − Σ_i G_i M_i g_i (the Schur system's right side; R holds G t + w, the
    gradient g_i is in rows 3 i … 3 i + 2 of GR)."""
    for i in range(n):
        for l in range(size):
            g0, g1, g2 = _get(GR, 3 * i, l)
            h = _times(M, i, l, g0, g1, g2)
            m0, m1, m2 = _cross(_get(C, 3 * i, l), h)
            f0, f1, f2 = _get(R, 0, l)
            _put(R, 0, l, f0 - h[0], f1 - h[1], f2 - h[2])
            t0, t1, t2 = _get(R, 3, l)
            _put(R, 3, l, t0 - m0, t1 - m1, t2 - m2)


@njit
def _direction(C, M, GR, NU, n, size, D):
    """D (3 n, BLOCK) ← Δt_i = −M_i (g_i + G_iᵀ ν), G_iᵀ ν = ν_f + ν_τ × c_i."""
    for i in range(n):
        for l in range(size):
            x0, x1, x2 = _cross(_get(NU, 3, l), _get(C, 3 * i, l))
            g0, g1, g2 = _get(GR, 3 * i, l)
            v0, v1, v2 = _get(NU, 0, l)
            h0, h1, h2 = _times(M, i, l, g0 + v0 + x0, g1 + v1 + x1, g2 + v2 + x2)
            _put(D, 3 * i, l, -h0, -h1, -h2)


@njit
def _values(T, D, alpha, NR, WT, AL, F0, F1, K, n, size, V, top):
    """Per lane at t + α Δt: V_K into V and max σ into top."""
    for l in range(size):
        V[l] = 0.0
        top[l] = -np.inf
    for i in range(n):
        for l in range(size):
            x, y, z = _lane(3 * i, l), _lane(3 * i + 1, l), _lane(3 * i + 2, l)
            v, s = _value(T[x] + alpha * D[x], T[y] + alpha * D[y], T[z] + alpha * D[z],
                          NR[x], NR[y], NR[z], AL[_lane(i, l)], F0[_lane(i, l)],
                          F1[_lane(i, l)], WT[x], WT[y], WT[z], K[l])
            V[l] += v
            top[l] = s if s > top[l] else top[l]


@njit
def _move(T, D, alpha, n, size):
    """t ← t + α Δt per lane (α (BLOCK,))."""
    for c in range(3 * n):
        for l in range(size):
            T[_lane(c, l)] += alpha[l] * D[_lane(c, l)]


@njit
def _length(D, alpha, n, size, out):
    """out[l] ← max_c |α_l Δt_c| [N]."""
    for l in range(size):
        out[l] = 0.0
    for c in range(3 * n):
        for l in range(size):
            x = abs(alpha[l] * D[_lane(c, l)])
            out[l] = x if x > out[l] else out[l]


@njit
def _project(T, C, WR, LG, n, size, R):
    """t ← t − Gᵀ (G Gᵀ)⁻¹ (G t + w) per lane (LG G Gᵀ's factor): onto the equilibrium
    set."""
    _residual(T, C, WR, n, size, R)
    _solve(LG, R, size)
    for i in range(n):
        for l in range(size):
            x0, x1, x2 = _cross(_get(R, 3, l), _get(C, 3 * i, l))
            t0, t1, t2 = _get(T, 3 * i, l)
            v0, v1, v2 = _get(R, 0, l)
            _put(T, 3 * i, l, t0 - v0 - x0, t1 - v1 - x1, t2 - v2 - x2)


@njit
def _direction_at(T, C, NR, WT, AL, F0, F1, WR, K, n, size, M, GR, D, S, R, V, ok):
    """The Newton direction Δt (D) of V_K at t per lane, with V_K there (V)."""
    _derivatives(T, NR, WT, AL, F0, F1, K, n, size, M, GR, V, ok)
    _residual(T, C, WR, n, size, R)
    _schur(C, M, n, size, S)
    _rhs(C, M, GR, n, size, R)
    _cholesky(S, size, ok)
    _solve(S, R, size)
    _direction(C, M, GR, R, n, size, D)


@njit
def _newton_step(T, C, NR, WT, AL, F0, F1, WR, K, n, size, M, GR, D, S, R, V, VT, top, alpha,
                 ok):
    """One Newton step on V_K of every lane: the direction, then of ALPHAS the length
    with the least V_K (into alpha; 0 where none lowers V_K), t moved by it."""
    _direction_at(T, C, NR, WT, AL, F0, F1, WR, K, n, size, M, GR, D, S, R, V, ok)
    for l in range(size):
        alpha[l] = 0.0
    for a in ALPHAS:
        _values(T, D, a, NR, WT, AL, F0, F1, K, n, size, VT, top)
        for l in range(size):
            better = VT[l] < V[l]
            V[l] = VT[l] if better else V[l]
            alpha[l] = a if better else alpha[l]
    _move(T, D, alpha, n, size)


@njit
def _setup(records, b0, size, n, kappa_rel, C, NR, WT, AL, F0, F1, WR, KB, LO, SC):
    """The lanes' data of grasps b0 … b0 + size − 1 from their records: positions
    relative to the reference point, normals, weights, α, fmin, fmax, the wrench, κ̄,
    min fmin (LO) and max fmax (SC)."""
    for l in range(size):
        P, Nn, mu, fmin, fmax, Wt, _, ref, w = kernels.grasp_fields(records[b0 + l], n)
        low = np.inf
        high = 0.0
        for i in range(n):
            for c in range(3):
                C[_lane(3 * i + c, l)] = P[i, c] - ref[c]
                NR[_lane(3 * i + c, l)] = Nn[i, c]
                WT[_lane(3 * i + c, l)] = Wt[i, c]
            AL[_lane(i, l)] = alpha_inline(mu[i])
            F0[_lane(i, l)] = fmin[i]
            F1[_lane(i, l)] = fmax[i]
            low = min(low, fmin[i])
            high = max(high, fmax[i])
        for a in range(6):
            WR[_lane(a, l)] = w[a]
        KB[l] = kappa_rel * low
        LO[l] = low
        SC[l] = high


@njit
def hard_lanes(records, n, kappa_rel, codes, forces, values, steps):
    """The lane kernel (module docstring) over N grasps with n ≥ 3 hard contacts.

    Parameters
    ----------
    records : (N, 13 n + 9) the grasps' records (SI units);  n : contacts per grasp;
    kappa_rel : κ̄ / min fmin.
    codes (N,), forces (N, 3 n), values (N,), steps (N,) : out; a decided lane gets
    OPTIMAL, its forces [N], V_0 and the Newton steps that moved t; every other lane
    UNDECIDED.
    """
    N = records.shape[0]
    m = 3 * n
    C, NR, WT, T = np.empty(m * BLOCK), np.empty(m * BLOCK), np.empty(m * BLOCK), \
        np.empty(m * BLOCK)
    T0, D = np.empty(m * BLOCK), np.empty(m * BLOCK)
    AL, F0, F1 = np.empty(n * BLOCK), np.empty(n * BLOCK), np.empty(n * BLOCK)
    M, GR = np.empty(6 * n * BLOCK), np.empty(m * BLOCK)
    S, LG = np.empty(PACKED * BLOCK), np.empty(PACKED * BLOCK)
    WR, R = np.empty(6 * BLOCK), np.empty(6 * BLOCK)
    KB, K, LO, SC, V, VT = (np.empty(BLOCK), np.empty(BLOCK), np.empty(BLOCK),
                            np.empty(BLOCK), np.empty(BLOCK), np.empty(BLOCK))
    top, alpha, beta, length, moved = (np.empty(BLOCK), np.empty(BLOCK), np.empty(BLOCK),
                                       np.empty(BLOCK), np.empty(BLOCK))
    ones, minus = np.ones(BLOCK), np.full(BLOCK, -1.0)
    ok = np.empty(BLOCK, dtype=np.bool_)
    for b0 in range(0, N, BLOCK):
        size = min(BLOCK, N - b0)
        _setup(records, b0, size, n, kappa_rel, C, NR, WT, AL, F0, F1, WR, KB, LO, SC)
        # G Gᵀ (every M_i = I) and its factor; the start: P(0), P(t_nom) − P(0) in D
        for i in range(n):
            for l in range(size):
                _put(M, 6 * i, l, 1.0, 0.0, 0.0)
                _put(M, 6 * i + 3, l, 1.0, 0.0, 1.0)
        for l in range(size):
            ok[l] = True
            moved[l] = 0.0
            top[l] = np.inf
        _schur(C, M, n, size, LG)
        _cholesky(LG, size, ok)
        for i in range(n):
            for l in range(size):
                squeeze = 0.5 * (F0[_lane(i, l)] + F1[_lane(i, l)])
                n0, n1, n2 = _get(NR, 3 * i, l)
                _put(T0, 3 * i, l, 0.0, 0.0, 0.0)
                _put(D, 3 * i, l, squeeze * n0, squeeze * n1, squeeze * n2)
        _project(T0, C, WR, LG, n, size, R)
        _project(D, C, WR, LG, n, size, R)
        _move(D, T0, minus, n, size)
        for b in kernels.SQUEEZES:
            _values(T0, D, b, NR, WT, AL, F0, F1, KB, n, size, VT, V)
            for l in range(size):
                lower = V[l] < top[l]
                top[l] = V[l] if lower else top[l]
                beta[l] = b if lower else beta[l]
        for c in range(m):
            for l in range(size):
                T[_lane(c, l)] = T0[_lane(c, l)] + beta[l] * D[_lane(c, l)]
        # the loose stages, V_κ̄, the last step
        for stage in range(len(LOOSE_STAGES) + 1):
            loose = LOOSE_STAGES[stage] if stage < len(LOOSE_STAGES) else 0.0
            for l in range(size):
                K[l] = max(loose * LO[l], KB[l])
            for _ in range(NEWTON_STEPS if stage == len(LOOSE_STAGES) else LOOSE_STEPS):
                _newton_step(T, C, NR, WT, AL, F0, F1, WR, K, n, size, M, GR, D, S, R, V, VT, top,
                             alpha, ok)
                _length(D, alpha, n, size, length)
                for l in range(size):
                    moved[l] += 1.0 if length[l] > STEP_TOL * SC[l] else 0.0
        _direction_at(T, C, NR, WT, AL, F0, F1, WR, KB, n, size, M, GR, D, S, R, V, ok)
        _move(T, D, ones, n, size)
        _length(D, ones, n, size, length)
        _values(T, D, 0.0, NR, WT, AL, F0, F1, KB, n, size, V, top)
        for l in range(size):
            k = b0 + l
            if ok[l] and length[l] <= STEP_TOL * SC[l] and top[l] < -KB[l]:
                codes[k] = kernels.OPTIMAL
                values[k] = V[l]
                steps[k] = int(moved[l]) + 1
                for c in range(m):
                    forces[k, c] = T[_lane(c, l)]
            else:
                codes[k] = batch_kernels.UNDECIDED


@njit
def solve_hard(records, models, kappa_rel, eps, m_factor, max_reductions, max_iter, safety,
               grid_steps, box_floor, threshold_rel, gap_rel, fallback):
    """:func:`.batch_kernels.solve_all` for n ≥ 3 hard contacts: :func:`hard_lanes`, then
    the general loop on the lanes it left (same arguments and returns)."""
    N = records.shape[0]
    n = models.shape[0]
    codes = np.empty(N, dtype=np.int64)
    forces = np.empty((N, 3 * n))
    values = np.empty(N)
    steps = np.empty(N, dtype=np.int64)
    hard_lanes(records, n, kappa_rel, codes, forces, values, steps)
    batch_kernels.finish(records, models, kappa_rel, eps, m_factor, max_reductions, max_iter,
                         safety, grid_steps, box_floor, threshold_rel, gap_rel, fallback,
                         codes, forces, values, steps)
    return codes, forces, values, steps
