"""Equilibrium G t + w = 0: the grasp matrix G, its scaled form, the test w ∈ range(G),
a particular solution and the row-reduced system.

Conventions (docs/model.md): block i of G about the reference point o, with r_i = c_i − o, is
hard ``[[I], [S(r_i)]]``, soft ``[[I, 0], [S(r_i), n_i]]``, frictionless ``[[n_i],
[r_i × n_i]]``. Residuals and rank decisions use G with its torque rows divided by the
grasp's length L = max ‖c_i − o‖ (1 m when every contact sits at o).
"""

import numpy as np

from ._jit import njit
from .contacts import COMPONENTS, FRICTIONLESS, SOFT

#: relative singular-value threshold for the rank of the scaled G
RANK_TOL = 1e-9
#: relative threshold of the scaled range residual for w ∈ range(G)
RANGE_TOL = 1e-9
#: the one-sided Jacobi SVD rotates a column pair while |cos∠| exceeds this
JACOBI_TOL = 1e-15
#: the compiled reduction takes the pivoted QR of the scaled Gᵀ (no SVD) when its last
#: pivot |R₆₆| exceeds this times the first |R₁₁|: then σ_min/σ_max of the scaled G is
#: above 3/√(4⁶ + 35)/√6 · QR_RANK_TOL ≈ 1.9e-9 > RANK_TOL (σ_min ≥ 3|R₆₆|/√(4⁶ + 35)
#: for column pivoting, σ_max ≤ √6 |R₁₁|), so the rank is 6 as the SVD decides it
QR_RANK_TOL = 1e-7


@njit
def contact_offsets(models):
    """Start index of each contact's components in t, shape (n + 1,); the last is len(t)."""
    n = models.shape[0]
    offsets = np.zeros(n + 1, dtype=np.int64)
    for i in range(n):
        offsets[i + 1] = offsets[i] + COMPONENTS[models[i]]
    return offsets


@njit
def grasp_matrix(positions, normals, models, reference_point):
    """The grasp matrix G, shape (6, len(t)), about ``reference_point``.

    Parameters
    ----------
    positions, normals : (n, 3) contact points [m] and unit inward normals.
    models : (n,) int model codes (see :mod:`gfobench.problems.contacts`).
    reference_point : (3,) [m].
    """
    offsets = contact_offsets(models)
    G = np.zeros((6, offsets[-1]))
    for i in range(models.shape[0]):
        r = positions[i] - reference_point
        c = offsets[i]
        if models[i] == FRICTIONLESS:
            nrm = normals[i]
            G[:3, c] = nrm
            G[3, c] = r[1] * nrm[2] - r[2] * nrm[1]
            G[4, c] = r[2] * nrm[0] - r[0] * nrm[2]
            G[5, c] = r[0] * nrm[1] - r[1] * nrm[0]
            continue
        for a in range(3):
            G[a, c + a] = 1.0
        # S(r) x = r × x
        G[3, c + 1], G[3, c + 2] = -r[2], r[1]
        G[4, c + 0], G[4, c + 2] = r[2], -r[0]
        G[5, c + 0], G[5, c + 1] = -r[1], r[0]
        if models[i] == SOFT:
            G[3:, c + 3] = normals[i]
    return G


@njit
def grasp_length(positions, reference_point):
    """L = max_i ‖c_i − o‖ [m], or 1 m when every contact sits at o."""
    L2 = 0.0
    for i in range(positions.shape[0]):
        d2 = 0.0
        for a in range(3):
            d2 += (positions[i, a] - reference_point[a]) ** 2
        L2 = max(L2, d2)
    return np.sqrt(L2) if L2 > 0.0 else 1.0


@njit
def wrench_scale(L):
    """Row scaling (6,) of the scaled system: forces as they are, torques divided by L."""
    s = np.ones(6)
    s[3:] = 1.0 / L
    return s


@njit
def _one_sided_jacobi(X, V):
    """Hestenes' one-sided Jacobi: rotate the q columns of X (p×q, in place) until they are
    mutually orthogonal, accumulating the rotations in V (q×q, in place, from I), so that
    X_in = X_out Vᵀ. Singular values come out to high relative accuracy (no Gram matrix
    is formed)."""
    p, q = X.shape
    for _ in range(60):
        rotated = False
        for i in range(q - 1):
            for j in range(i + 1, q):
                alpha = 0.0
                beta = 0.0
                gamma = 0.0
                for k in range(p):
                    alpha += X[k, i] * X[k, i]
                    beta += X[k, j] * X[k, j]
                    gamma += X[k, i] * X[k, j]
                if not abs(gamma) > JACOBI_TOL * np.sqrt(alpha * beta):
                    continue
                rotated = True
                zeta = (beta - alpha) / (2.0 * gamma)
                if zeta >= 0.0:
                    tan = 1.0 / (zeta + np.sqrt(1.0 + zeta * zeta))
                else:
                    tan = -1.0 / (-zeta + np.sqrt(1.0 + zeta * zeta))
                cos = 1.0 / np.sqrt(1.0 + tan * tan)
                sin = cos * tan
                for k in range(p):
                    xi = X[k, i]
                    xj = X[k, j]
                    X[k, i] = cos * xi - sin * xj
                    X[k, j] = sin * xi + cos * xj
                for k in range(q):
                    vi = V[k, i]
                    vj = V[k, j]
                    V[k, i] = cos * vi - sin * vj
                    V[k, j] = sin * vi + cos * vj
        if not rotated:
            return


@njit
def _thin_svd(Gs):
    """The thin SVD Gs = U diag(s) Vt of a 6×m matrix (k = min(6, m) values, descending),
    by one-sided Jacobi on the taller of Gsᵀ and Gs. Columns of U and rows of Vt whose
    singular value is zero are left unnormalized (zero); callers keep only those above
    the rank threshold."""
    m = Gs.shape[1]
    tall = m >= 6
    X = np.ascontiguousarray(Gs.T) if tall else Gs.copy()
    q = X.shape[1]
    W = np.eye(q)
    _one_sided_jacobi(X, W)
    p = X.shape[0]
    norms = np.empty(q)
    for k in range(q):
        v = 0.0
        for a in range(p):
            v += X[a, k] * X[a, k]
        norms[k] = np.sqrt(v)
    # descending, ties in column order (explicit loops: the same order on both paths)
    order = np.arange(q)
    for c in range(1, q):
        k = order[c]
        b = c
        while b > 0 and norms[order[b - 1]] < norms[k]:
            order[b] = order[b - 1]
            b -= 1
        order[b] = k
    s = np.empty(q)
    left = np.zeros((p, q))
    right = np.empty((q, q))
    for c in range(q):
        k = order[c]
        s[c] = norms[k]
        if s[c] > 0.0:
            for a in range(p):
                left[a, c] = X[a, k] / s[c]
        for a in range(q):
            right[a, c] = W[a, k]
    if tall:
        return right, s, left.T.copy()
    return left, s, right.T.copy()


@njit(inline=True)
def _column_sums(X, k, Y, squares):
    """Over rows k … m − 1, the six sums Σ_a X[a, k] Y[a, c] (or, with ``squares``,
    Σ_a Y[a, c]²), c = 0 … 5, in one pass: six independent chains of additions, each in
    the order a lone sum takes (the same rounding), kept in registers — not one chain of
    m dependent additions after another (1.4–1.7× faster :func:`_full_rank_rows`)."""
    s0 = s1 = s2 = s3 = s4 = s5 = 0.0
    for a in range(k, Y.shape[0]):
        if squares:
            x0, x1, x2, x3, x4, x5 = Y[a, 0], Y[a, 1], Y[a, 2], Y[a, 3], Y[a, 4], Y[a, 5]
        else:
            x0 = x1 = x2 = x3 = x4 = x5 = X[a, k]
        s0 += x0 * Y[a, 0]
        s1 += x1 * Y[a, 1]
        s2 += x2 * Y[a, 2]
        s3 += x3 * Y[a, 3]
        s4 += x4 * Y[a, 4]
        s5 += x5 * Y[a, 5]
    return s0, s1, s2, s3, s4, s5


@njit(inline=True)
def _reflect(X, k, beta_k, Y, first, f):
    """Y[:, c] ← H_k Y[:, c] for c = first … 5, the k-th Householder reflector of
    :func:`_full_rank_rows` (H_k = I − β_k v vᵀ, v = X[k:, k], zero above k); Y (m, 6)
    is updated in place, f (6,) is scratch for the coefficients β_k vᵀ Y[:, c]."""
    f[0], f[1], f[2], f[3], f[4], f[5] = _column_sums(X, k, Y, False)
    for c in range(first, 6):
        f[c] *= beta_k
    for a in range(k, X.shape[0]):
        x = X[a, k]
        for c in range(first, 6):
            Y[a, c] -= f[c] * x


@njit
def _full_rank_rows(Gs, ws, scale):
    """The reduction of a scaled G of full rank 6 by a Householder QR with column pivoting
    of Gsᵀ (m×6, m ≥ 6): Gsᵀ P = Q R, so Gs = P Rᵀ Qᵀ, Gr = Qᵀ (orthonormal rows),
    wr = R⁻ᵀ Pᵀ ws and T = D P R⁻¹ (D = diag(scale)); ≈ 8 m · 36 flops, no iteration.

    Returns (ok, Gr (6, m), wr (6,), T (6, 6)); ok is False (and the rest unset) when
    |R₆₆| ≤ QR_RANK_TOL · |R₁₁| (the rank is then decided by the SVD)."""
    m = Gs.shape[1]
    X = np.ascontiguousarray(Gs.T)
    piv = np.arange(6)
    beta = np.empty(6)
    diag = np.empty(6)
    dots = np.empty(6)
    for k in range(6):
        # the columns' squared norms below row k (those left of k unused)
        dots[0], dots[1], dots[2], dots[3], dots[4], dots[5] = _column_sums(X, k, X, True)
        best, kbest = -1.0, k
        for j in range(k, 6):
            if dots[j] > best:
                best, kbest = dots[j], j
        if kbest != k:
            for a in range(m):
                X[a, k], X[a, kbest] = X[a, kbest], X[a, k]
            piv[k], piv[kbest] = piv[kbest], piv[k]
        norm = np.sqrt(best)
        alpha = -norm if X[k, k] >= 0.0 else norm
        diag[k] = alpha
        if abs(alpha) <= QR_RANK_TOL * abs(diag[0]):
            return False, X, ws, X
        # the reflector v = x − α e_k in X[k:, k], β = 2 / vᵀv
        X[k, k] -= alpha
        beta[k] = 1.0 / (norm * (norm + abs(X[k, k] + alpha)))
        _reflect(X, k, beta[k], X, k + 1, dots)
    # R⁻¹ (upper triangular), R's strict upper part in X[:6, :6], its diagonal in diag
    Ri = np.zeros((6, 6))
    for j in range(6):
        Ri[j, j] = 1.0 / diag[j]
        for i in range(j - 1, -1, -1):
            v = 0.0
            for k in range(i + 1, j + 1):
                v += X[i, k] * Ri[k, j]
            Ri[i, j] = -v / diag[i]
    # wr = R⁻ᵀ Pᵀ ws, T = D P R⁻¹
    wr = np.zeros(6)
    T = np.empty((6, 6))
    for k in range(6):
        v = 0.0
        for j in range(k + 1):
            v += Ri[j, k] * ws[piv[j]]
        wr[k] = v
        for j in range(6):
            T[piv[j], k] = scale[piv[j]] * Ri[j, k]
    # Gr = Qᵀ: Q the first 6 columns of H₁ ⋯ H₆, accumulated backwards
    Q = np.zeros((m, 6))
    for k in range(6):
        Q[k, k] = 1.0
    for k in range(5, -1, -1):
        _reflect(X, k, beta[k], Q, k, dots)
    return True, np.ascontiguousarray(Q.T), wr, T


@njit
def reduce_equilibrium(G, w, scale, jacobi=False):
    """Row-reduce G t + w = 0 in the scaled metric.

    Parameters
    ----------
    G : (6, m) grasp matrix; w : (6,) external wrench [N, N·m]; scale : (6,) row scaling.
    jacobi : no LAPACK call (what the compiled solvers use): a G of full rank 6 by the
        pivoted QR of :func:`_full_rank_rows` (residual and u_out exactly zero: range(G)
        is all of R⁶), any other by the compiled one-sided Jacobi SVD (:func:`_thin_svd`).
        Both give LAPACK's rank, row space, t_p, residual and u_out (to rounding) and
        another orthonormal basis Gr of the same row space (wr and T follow Gr).

    Returns
    -------
    rank : int, the rank of the scaled G.
    Gr : (rank, m) orthonormal rows spanning the row space of G.
    wr : (rank,) so that, when w ∈ range(G), G t + w = 0  ⇔  Gr t + wr = 0.
    t_p : (m,) the least-norm particular solution −Grᵀ wr.
    residual : the scaled range residual ‖(I − U Uᵀ) D w‖ / (1 + ‖D w‖).
    u_out : (6,) a wrench multiplier with Gᵀ u = 0 and uᵀ w = ‖(I − U Uᵀ) D w‖² (zero
        when w ∈ range(G)); it is the infeasibility certificate of an unbalanceable wrench.
    multiplier_map : (6, rank) T with yᵀ(Gr t + wr) = (T y)ᵀ(G t + w): maps multipliers of
        the reduced rows to wrench multipliers u.
    """
    m = G.shape[1]
    Gs = np.empty((6, m))
    ws = np.empty(6)
    for a in range(6):
        ws[a] = w[a] * scale[a]
        for b in range(m):
            Gs[a, b] = G[a, b] * scale[a]
    if jacobi and m >= 6:
        ok, Gr, wr, T = _full_rank_rows(Gs, ws, scale)
        if ok:
            t_p = np.zeros(m)
            for k in range(6):
                for b in range(m):
                    t_p[b] -= Gr[k, b] * wr[k]
            return 6, Gr, wr, t_p, 0.0, np.zeros(6), T
    if jacobi:
        U, s, Vt = _thin_svd(Gs)
    else:
        U, s, Vt = np.linalg.svd(Gs, full_matrices=False)
    rank = 0
    for i in range(s.shape[0]):
        if s[i] > RANK_TOL * s[0]:
            rank += 1
    # explicit loops, not small matrix products (each a BLAS call from compiled code)
    wr = np.zeros(rank)
    outside = ws.copy()
    for k in range(rank):
        v = 0.0
        for a in range(6):
            v += U[a, k] * ws[a]
        for a in range(6):
            outside[a] -= U[a, k] * v
        wr[k] = v / s[k]
    norm_out = 0.0
    norm_w = 0.0
    for a in range(6):
        norm_out += outside[a] * outside[a]
        norm_w += ws[a] * ws[a]
    residual = np.sqrt(norm_out) / (1.0 + np.sqrt(norm_w))
    Gr = Vt[:rank].copy()
    t_p = np.zeros(m)
    multiplier_map = np.empty((6, rank))
    for k in range(rank):
        for b in range(m):
            t_p[b] -= Gr[k, b] * wr[k]
        for a in range(6):
            multiplier_map[a, k] = scale[a] * U[a, k] / s[k]
    for a in range(6):
        outside[a] *= scale[a]
    return rank, Gr, wr, t_p, residual, outside, multiplier_map
