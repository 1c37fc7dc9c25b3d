"""The named layout of the compiled kernels' state and what every kernel shares: the slots
of ``geo``, ``work`` and a grasp's record, the outcome codes, the line-search constants
shared by the Newton loops, and the workspaces.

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
"""

import numpy as np

from gfobench.problems import equilibrium
from gfobench.problems._jit import njit
from gfobench.problems.contacts import friction_alpha_kernel as friction_alpha
from gfobench.problems.grasp import RECORD_FIELDS

# -- named layouts of the kernels' state ------------------------------------------------
#: the slots of ``geo`` (:func:`contact_geometry`)
(GEO_MODELS, GEO_OFFSETS, GEO_NORMALS, GEO_ALPHA, GEO_FMIN, GEO_FMAX, GEO_E,
 GEO_WEIGHTS) = range(8)
#: the slots of ``work`` (:func:`make_work`): gradients at t and at the trial point (m,),
#: Hessian blocks at both (n, 4, 4), the step and the trial point (m,), the phase-I border
#: (m,), the Schur matrix (6, 6), the null-space step's reduced gradient, the Schur
#: step's right-hand side and multipliers and a (6,) block scratch, the (4, 6) block
#: scratch, the reciprocals of the block factors' diagonals (n, 4), a (4,) block scratch,
#: the refinement's residual and correction in t (m,) and in ν (6,), a zero right-hand
#: side (6,), the equality-residual scratch (6,) and the basis of ker G of the null-space
#: step ((m, 6) when m ≤ 12, else (m, 0))
(W_GRAD, W_GRAD_TRIAL, W_HESS, W_HESS_TRIAL, W_STEP, W_TRIAL, W_BORDER, W_SCHUR,
 W_REDUCED, W_RHS, W_NU, W_BLOCK, W_Y, W_INV, W_YB, W_RES_T, W_DELTA, W_RES_C, W_DNU,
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
STATUS_BORDERLINE = 10
#: a contact's force p_i is zero on the whole equilibrium set (σ has its kink there)
ZERO_FORCE = 11

#: Armijo's sufficient-decrease constant and the step halvings allowed
ARMIJO = 1e-4
HALVINGS = 60


# -- workspaces -----------------------------------------------------------------------
@njit
def make_scratch():
    """σ scratch of one contact, padded to serve every model: S (3,), D (3, 4),
    H (3, 4, 4)."""
    return np.zeros(3), np.zeros((3, 4)), np.zeros((3, 4, 4))


@njit
def make_work(n, m):
    """Work arrays of the Newton kernels for n contacts and len(t) = m: the views of
    :func:`work_from` on one zeroed buffer (one allocation instead of one per slot: 0.72
    against 1.21 µs at n = 4, 0.39 against 0.75 µs at n = 8).

    Returns (g, g2, Hb, Hb2, d, t2, b, Sr, v1, v2, v3, v4, Y, inv, y2, e1, e2, v5, v6,
    zero, c, A) — gradients (m,), Hessian blocks (n, 4, 4), step and trial point (m,), the
    phase-I border (m,), the Schur matrix (6, 6), four (6,) vectors, a (4, 6) block
    scratch, the reciprocals of the block factors' diagonals (n, 4), a (4,) block
    scratch, two (m,) and two (6,) refinement scratches, a (6,) zero right-hand
    side, a (6,) equality-residual scratch and the basis of ker G of the null-space step,
    (m, 6) when m ≤ 12 (:func:`null_basis`), else (m, 0) — so that a batch allocates none
    per grasp.
    """
    return work_from(np.zeros(work_size(n, m)), n, m)


#: every slot of :func:`work_from` starts at a multiple of this many floats (32 bytes)
WORK_ALIGN = 4


@njit(inline=True)
def _aligned(size):
    """size rounded up to a multiple of :data:`WORK_ALIGN`."""
    return (size + WORK_ALIGN - 1) // WORK_ALIGN * WORK_ALIGN


@njit(inline=True)
def _slot(buffer, start, size):
    """The view buffer[start : start + size] and the next aligned start."""
    return buffer[start:start + size], start + _aligned(size)


@njit
def work_size(n, m):
    """The floats :func:`work_from` needs for n contacts and len(t) = m: every slot of
    :func:`make_work` rounded up to :data:`WORK_ALIGN` — seven of m, two of 16 n, the
    (6, 6) Schur matrix, eight of 6, the (4, 6) block scratch, the (n, 4) reciprocals,
    the (4,) block scratch, the basis."""
    basis = 6 * m if m <= 12 else 0
    return (7 * _aligned(m) + 2 * _aligned(16 * n) + _aligned(36) + 8 * _aligned(6)
            + _aligned(24) + _aligned(4 * n) + _aligned(4) + _aligned(basis))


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
    inv, s = _slot(buffer, s, 4 * n)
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
            v1, v2, v3, v4, Y.reshape((4, 6)), inv.reshape((n, 4)), y2, e1, e2, v5, v6,
            zero, c, A.reshape((m, k)))


@njit
def contact_geometry(models, normals, mu, fmin, fmax, weights, torsion):
    """The ``geo`` tuple of a grasp (see the module docstring).

    Its arrays are fresh and writable (one int buffer of 2 n + 1, one float buffer of
    10 n), as the tracker's flat state's views are, whether the caller's record and models
    are a Grasp's read-only ones or a batch's writable ones: numba compiles a kernel once
    per argument types, read-only flags included, so every kernel that takes geo (the
    Newton step above all, the costliest to compile) is compiled once for all callers."""
    n = models.shape[0]
    ints = np.empty(2 * n + 1, dtype=np.int64)
    own_models, offsets = ints[:n], ints[n:]
    own_models[:] = models
    offsets[:] = equilibrium.contact_offsets(models)
    buffer = np.empty(10 * n)
    own_normals = buffer[:3 * n].reshape((n, 3))
    own_weights = buffer[3 * n:6 * n].reshape((n, 3))
    own_fmin, own_fmax = buffer[6 * n:7 * n], buffer[7 * n:8 * n]
    alpha, e = buffer[8 * n:9 * n], buffer[9 * n:]
    own_normals[:] = normals
    own_weights[:] = weights
    own_fmin[:] = fmin
    own_fmax[:] = fmax
    for i in range(n):
        alpha[i] = friction_alpha(mu[i])
        e[i] = torsion[i] / mu[i]
    return (own_models, offsets, own_normals, alpha, own_fmin, own_fmax, e, own_weights)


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


