"""Equilibrium G t + w = 0: the grasp matrix G, its scaled form, the test w ∈ range(G),
a particular solution and the row-reduced system.

Conventions (DESIGN.md): block i of G about the reference point o, with r_i = c_i − o, is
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
    d = positions - reference_point.reshape((1, 3))
    L = np.sqrt(np.max(np.sum(d * d, axis=1)))
    return L if L > 0.0 else 1.0


@njit
def wrench_scale(L):
    """Row scaling (6,) of the scaled system: forces as they are, torques divided by L."""
    s = np.ones(6)
    s[3:] = 1.0 / L
    return s


@njit
def reduce_equilibrium(G, w, scale):
    """Row-reduce G t + w = 0 in the scaled metric.

    Parameters
    ----------
    G : (6, m) grasp matrix; w : (6,) external wrench [N, N·m]; scale : (6,) row scaling.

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
    Gs = G * scale.reshape((6, 1))
    ws = w * scale
    U, s, Vt = np.linalg.svd(Gs, full_matrices=False)
    rank = 0
    for i in range(s.shape[0]):
        if s[i] > RANK_TOL * s[0]:
            rank += 1
    Ur = np.ascontiguousarray(U[:, :rank])
    coef = Ur.T @ ws
    outside = ws - Ur @ coef
    residual = np.sqrt(np.sum(outside * outside)) / (1.0 + np.sqrt(np.sum(ws * ws)))
    Gr = Vt[:rank].copy()
    wr = coef / s[:rank]
    t_p = -(Gr.T @ wr)
    multiplier_map = scale.reshape((6, 1)) * Ur / s[:rank].reshape((1, rank))
    return rank, Gr, wr, t_p, residual, outside * scale, multiplier_map
