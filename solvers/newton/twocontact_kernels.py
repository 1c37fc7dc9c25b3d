"""The fixed-size fast path of ``barrier:newton`` for two hard contacts (the two-disk hand
and every other two-finger grasp), chosen automatically by
:func:`gfobench.solvers.newton.solver.entry_for`.

With two hard contacts at c_1 ≠ c_2 (r_i = c_i − o), G t = (p_1 + p_2, r_1 × p_1 +
r_2 × p_2) has rank 5 and ker G is the squeeze along the line of the contacts,
a = (e, −e)/√2 with e = d/‖d‖, d = c_1 − c_2. So no SVD is needed:

* G t + w = 0 ⇔ p_2 = −w_f − p_1 and d × p_1 = b with b = r_2 × w_f − w_τ, solvable iff
  d·b = 0; a particular solution is p_1 = (b × d)/‖d‖².
* The scaled range residual of :func:`gfobench.problems.equilibrium.reduce_equilibrium` is
  |zᵀ D w| / ‖z‖ / (1 + ‖D w‖) with z = (r_1 × d, L d) the left null vector of the scaled
  G (D w: w's torque rows divided by the grasp's length L).
* The row space (the complement of a) is spanned by the other columns of the Householder
  reflection that maps a onto ±e_k, k the largest component of a: an orthonormal GrT
  (6, 5) and wr = −Gr t_p, which :func:`gfobench.solvers.newton.kernels.reduced_core`
  takes as it takes the SVD's.

Everything after the reduction (the start, Newton on V_κ̄, Proposition 2) is the general
path's :func:`~gfobench.solvers.newton.kernels.reduced_core`, so both give the same
answers to rounding (``tests/test_twocontact.py`` checks status and forces on random
two-contact grasps, infeasible and outside-range loads included). Contacts closer than
:data:`COINCIDENT` · L (rank 3) take the general path.
"""

import numpy as np

from gfobench.problems import equilibrium
from gfobench.problems._jit import njit

from . import kernels

#: contacts closer than this, relative to the grasp's length, take the general path
COINCIDENT = 1e-6
#: the floats of the Newton work of two hard contacts (m = 6), one allocation per solve
#: (:func:`gfobench.solvers.newton.kernels.work_from`) instead of one per array
WORK_SIZE = kernels.work_size(2, 6)


@njit
def two_hard_reduction(positions, reference_point, wrench, GrT, wr, t_p):
    """The reduced equilibrium of two hard contacts in closed form (module docstring).

    Parameters
    ----------
    positions : (2, 3) contact points [m];  reference_point : (3,) o [m];
    wrench : (6,) w [N, N·m];  GrT : (6, 5) out, orthonormal basis of the row space of G;
    wr : (5,) out, −Gr t_p;  t_p : (6,) out, a particular solution of G t + w = 0 [N]
    (its part along ker G removed).

    Returns
    -------
    (ok, residual): ok False when the contacts coincide (‖d‖ < COINCIDENT · L; the outputs
    are then not set); residual the scaled range residual (as
    :func:`gfobench.problems.equilibrium.reduce_equilibrium`'s).
    """
    L = equilibrium.grasp_length(positions, reference_point)
    r1 = positions[0] - reference_point
    r2 = positions[1] - reference_point
    d = positions[0] - positions[1]
    dd = d[0] * d[0] + d[1] * d[1] + d[2] * d[2]
    if not np.sqrt(dd) >= COINCIDENT * L:
        return False, np.nan
    f0, f1, f2 = wrench[0], wrench[1], wrench[2]
    # b = r2 × w_f − w_τ
    b0 = r2[1] * f2 - r2[2] * f1 - wrench[3]
    b1 = r2[2] * f0 - r2[0] * f2 - wrench[4]
    b2 = r2[0] * f1 - r2[1] * f0 - wrench[5]
    # z = (r1 × d, L d), zᵀ D w = (r1 × d)·w_f + d·w_τ
    z0 = r1[1] * d[2] - r1[2] * d[1]
    z1 = r1[2] * d[0] - r1[0] * d[2]
    z2 = r1[0] * d[1] - r1[1] * d[0]
    zw = z0 * f0 + z1 * f1 + z2 * f2 + d[0] * wrench[3] + d[1] * wrench[4] + d[2] * wrench[5]
    znorm = np.sqrt(z0 * z0 + z1 * z1 + z2 * z2 + L * L * dd)
    ws = 0.0
    for q in range(6):
        v = wrench[q] / L if q >= 3 else wrench[q]
        ws += v * v
    residual = abs(zw) / znorm / (1.0 + np.sqrt(ws))
    # p1 = (b × d)/‖d‖², p2 = −w_f − p1; then the part along a removed
    t_p[0] = (b1 * d[2] - b2 * d[1]) / dd
    t_p[1] = (b2 * d[0] - b0 * d[2]) / dd
    t_p[2] = (b0 * d[1] - b1 * d[0]) / dd
    for q in range(3):
        t_p[3 + q] = -wrench[q] - t_p[q]
    h = 1.0 / np.sqrt(2.0 * dd)
    a = np.empty(6)
    for q in range(3):
        a[q] = d[q] * h
        a[3 + q] = -d[q] * h
    along = 0.0
    for q in range(6):
        along += a[q] * t_p[q]
    for q in range(6):
        t_p[q] -= along * a[q]
    # Householder v = a + sign(a_k) e_k: Q = I − 2vvᵀ/(vᵀv) maps a onto −sign(a_k) e_k, so
    # its other columns are orthonormal and orthogonal to a
    k = 0
    for q in range(6):
        if abs(a[q]) > abs(a[k]):
            k = q
    sign = 1.0 if a[k] >= 0.0 else -1.0
    a[k] += sign
    vv = 0.0
    for q in range(6):
        vv += a[q] * a[q]
    col = 0
    for j in range(6):
        if j == k:
            continue
        for q in range(6):
            GrT[q, col] = (1.0 if q == j else 0.0) - 2.0 * a[q] * a[j] / vv
        col += 1
    for c in range(5):
        v = 0.0
        for q in range(6):
            v += GrT[q, c] * t_p[q]
        wr[c] = -v
    return True, residual


@njit
def two_hard_solve(record, models, kappa_rel, eps, max_iter, warm):
    """:func:`gfobench.solvers.newton.kernels.barrier_solve` for a grasp of two hard
    contacts (same arguments and returns: (code, t, V, steps, κ̄, u)), with the reduction
    in closed form (:func:`two_hard_reduction`); coincident contacts go to
    ``barrier_solve`` itself. ``u`` stays zero for a wrench outside range(G) (the caller
    builds that certificate)."""
    positions, normals, mu, fmin, fmax, weights, torsion, reference_point, wrench = \
        kernels.grasp_fields(record, 2)
    GrT = np.empty((6, 5))
    wr = np.empty(5)
    t = np.empty(6)
    u = np.zeros(6)
    ok, residual = two_hard_reduction(positions, reference_point, wrench, GrT, wr, t)
    if not ok:
        return kernels.barrier_solve(record, models, kappa_rel, eps, max_iter, warm)
    kappa = kappa_rel * np.min(fmin)
    if residual > equilibrium.RANGE_TOL:
        return kernels.OUTSIDE_RANGE, t, np.nan, 0, kappa, u
    geo = kernels.contact_geometry(models, normals, mu, fmin, fmax, weights, torsion)
    work = kernels.work_from(np.zeros(WORK_SIZE), 2, 6)
    code, V, steps, kappa = kernels.reduced_core(geo, GrT, wr, kappa, eps, max_iter, warm, t,
                                           kernels.make_scratch(), work)
    return code, t, V, steps, kappa, u
