"""Compiled kernels of the batch solver: ``barrier:newton``'s whole procedure per grasp
— the fast path of :func:`gfobench.solvers.newton.kernels.barrier_core`, then, where
Proposition 2 fails at κ̄, the Proposition-3 box test (Δk grid, the box's margin solve
by phase I) and the κ reductions — over N grasps in one compiled loop, so that no grasp
returns to Python.

The procedure is the one :class:`gfobench.solvers.newton.solver.BarrierNewton` runs (its
module docstring states it) through the same kernels (:func:`.kernels.minimize_from`,
:func:`.kernels.kappa_sensitivity`, :func:`.phase1_kernels.phase1`), in the same order
with the same constants, its fallback to phase I included (:func:`phase1_verdict`), so
every verdict and force vector is the single solver's; only the certificate of an
``infeasible`` verdict is not formed (a batch reports statuses).
"""

import numpy as np

from gfobench.problems import equilibrium
from gfobench.problems._jit import njit

from . import kernels, phase1_kernels

#: Proposition 3 left the verdict open after every κ reduction (``failed``, reason
#: ``undetermined``)
UNDETERMINED = 12
#: a grasp's code before it is decided (by a lane kernel, else by :func:`finish`)
UNDECIDED = -1
#: the codes after which the procedure takes phase I's verdict (option ``fallback``; the
#: single solver's :data:`gfobench.solvers.newton.solver.FALLBACK_REASONS` are their reasons)
FALLBACK_CODES = (kernels.SINGULAR, kernels.LINE_SEARCH, kernels.ITERATION_LIMIT, UNDETERMINED)


@njit
def box_test(t, kappa, geo, GrT, wr, free, eps, m_factor, max_iter, safety, grid_steps,
             box_floor, threshold, gap_tol):
    """Proposition 3 at κ: the Δk grid ξ_j = κ m^(−j/grid_steps), then phase I restricted
    to the box |t_N − ŷ| < Δk around the V_κ minimizer t (m,).

    Parameters
    ----------
    t : (m,) the V_κ minimizer [N] (read);  free : (m − r,) :func:`.kernels.kernel_coordinates`;
    eps, max_iter : Newton's stopping rule and step limit;  m_factor : the reduction factor;
    safety : Δk's safety factor;  box_floor : the least half-width [N];  threshold : the
    margin below which infeasibility is claimed [N];  gap_tol : phase I's borderline gap [N].

    Returns
    -------
    (verdict, V, steps, t_xi): verdict OPTIMAL (a grid point satisfies Proposition 2; its
    forces t_xi (m,) and V_ξ), INFEASIBLE (phase I proved the box empty) or NOT_IN_OMEGA
    (open); steps the Newton steps spent.
    """
    y_hat = t[free]
    h = free.shape[0]
    slope = np.zeros(h)
    shift = np.zeros(h)
    t_xi = t.copy()
    steps = 0
    for j in range(grid_steps + 1):
        xi = kappa * m_factor ** (-j / grid_steps)
        if j:
            status, V, k, worst = kernels.minimize_from(t_xi, xi, eps, max_iter, geo, GrT, wr)
            steps += k
            if status != kernels.CONVERGED:
                break
            if worst < -xi:
                return kernels.OPTIMAL, V, steps, t_xi
        ok, dt = kernels.kappa_sensitivity(t_xi, xi, geo, GrT)
        if not ok:
            break
        for a in range(h):
            slope[a] = max(slope[a], abs(dt[free[a]]))
            shift[a] = max(shift[a], abs(t_xi[free[a]] - y_hat[a]))
    delta = np.empty(h)
    for a in range(h):
        delta[a] = max(safety * max(kappa * slope[a], shift[a]), box_floor)
    box = phase1_kernels.make_box(free, y_hat - delta, y_hat + delta, geo[kernels.GEO_OFFSETS])
    status, margin, _, k, _ = phase1_kernels.phase1(t.copy(), geo, GrT, wr, max_iter, gap_tol, box,
                                        threshold)
    steps += k
    if status == kernels.INFEASIBLE:
        return kernels.INFEASIBLE, np.nan, steps, t_xi
    return kernels.NOT_IN_OMEGA, np.nan, steps, t_xi


@njit
def procedure(t, kappa, steps, geo, GrT, wr, eps, m_factor, max_reductions, max_iter,
              safety, grid_steps, box_floor, threshold, gap_tol):
    """The rest of §6's procedure once Proposition 2 failed at κ̄ (t (m,) the V_κ̄
    minimizer, overwritten by the forces): the box test, then κ ← κ/m and Newton from t,
    at most ``max_reductions`` times (arguments as in :func:`box_test`).

    Returns
    -------
    (code, V, steps): code OPTIMAL (t the forces, V = V_0 there), INFEASIBLE,
    UNDETERMINED, or the failing Newton status of a reduction.
    """
    free = kernels.kernel_coordinates(GrT)
    for reduction in range(max_reductions + 1):
        if reduction:
            status, V, k, worst = kernels.minimize_from(t, kappa, eps, max_iter, geo, GrT, wr)
            steps += k
            if status != kernels.CONVERGED:
                return status, np.nan, steps
            if worst < -kappa:
                return kernels.OPTIMAL, V, steps
        verdict, V, k, t_xi = box_test(t, kappa, geo, GrT, wr, free, eps, m_factor,
                                       max_iter, safety, grid_steps, box_floor, threshold,
                                       gap_tol)
        steps += k
        if verdict == kernels.OPTIMAL:
            t[:] = t_xi
            return kernels.OPTIMAL, V, steps
        if verdict == kernels.INFEASIBLE:
            return kernels.INFEASIBLE, np.nan, steps
        kappa /= m_factor
    return UNDETERMINED, np.nan, steps


@njit
def phase1_verdict(record, models, eps, max_iter, gap_tol, t):
    """``barrier:newton-phase1``'s procedure from its own start, as the single solver's
    fallback runs it (``BarrierNewton._phase1``): phase I's margin problem, then argmin V_0
    from its interior point (t (m,) out, the forces; gap_tol [N] phase I's borderline
    gap). Returns (code, V, steps): OPTIMAL, INFEASIBLE (a zero contact force on the whole
    equilibrium set too, as the single solver's), or phase I's or Newton's failure."""
    geo, GrT, wr, _, _, _, D = kernels.solver_problem(record, models)
    start, zero = kernels.start_point(geo, GrT, wr)
    if zero >= 0:
        return kernels.INFEASIBLE, np.nan, 0
    no_box = (np.empty(0, dtype=np.int64), np.empty(0, dtype=np.int64), np.empty(0),
              np.empty(0))
    status, _, _, steps, _ = phase1_kernels.phase1(start, geo, GrT, wr, max_iter, gap_tol,
                                                   no_box, 0.0)
    if status != kernels.FEASIBLE:
        return status, np.nan, steps
    status, V, k, worst = kernels.minimize_from(start, 0.0, eps, max_iter, geo, GrT, wr)
    steps += k
    if status != kernels.CONVERGED or not worst < 0.0:
        return (status if status != kernels.CONVERGED else kernels.NOT_IN_OMEGA), np.nan, steps
    kernels.rescale(start, D, False)
    t[:] = start
    return kernels.OPTIMAL, V, steps


@njit
def solve_one(record, models, kappa_rel, eps, m_factor, max_reductions, max_iter, safety,
              grid_steps, box_floor, threshold_rel, gap_rel, fallback, t, u, scr, work):
    """One grasp of :func:`solve_all` (its record (13 n + 9,); t (m,) out, the forces or
    NaN; u (6,), scr, work the shared scratch; ``fallback``: phase I's verdict where the
    procedure ends with a code of :data:`FALLBACK_CODES`). Returns (code, V, steps)."""
    n = models.shape[0]
    positions, normals, mu, fmin, fmax, weights, torsion, reference_point, wrench = \
        kernels.grasp_fields(record, n)
    code, V, s, kappa = kernels.barrier_core(
        positions, normals, models, mu, fmin, fmax, weights, torsion, reference_point,
        wrench, kappa_rel, eps, max_iter, np.empty(0), t, u, scr, work,
    )
    if code == kernels.NOT_IN_OMEGA:
        geo, GrT, wr, _, _, _, D = kernels.solver_problem(record, models)
        scale = np.max(fmax)
        kernels.rescale(t, D, True)
        code, V, s = procedure(t, kappa, s, geo, GrT, wr, eps, m_factor, max_reductions,
                               max_iter, safety, grid_steps, box_floor * scale,
                               threshold_rel * scale, gap_rel * scale)
        kernels.rescale(t, D, False)
    if fallback:
        for failure in FALLBACK_CODES:
            if code == failure:
                code, V, k = phase1_verdict(record, models, eps, max_iter,
                                            gap_rel * np.max(fmax), t)
                s += k
                break
    if code != kernels.OPTIMAL:
        t[:] = np.nan
        V = np.nan
    return code, V, s


@njit
def solve_all(records, models, kappa_rel, eps, m_factor, max_reductions, max_iter, safety,
              grid_steps, box_floor, threshold_rel, gap_rel, fallback):
    """``barrier:newton`` on N grasps with the same contact models, every one through
    :func:`finish`: the fast path with one workspace, then :func:`procedure` where
    Proposition 2 fails at κ̄.

    Parameters
    ----------
    records : (N, 13 n + 9) the grasps' records (the layout of
        :func:`gfobench.problems.grasp.record_layout`, SI units);  models : (n,);
    kappa_rel … safety : BarrierNewton's options;  grid_steps, box_floor, threshold_rel,
    gap_rel : the box test's constants, the last three relative to each grasp's max fmax;
    fallback : BarrierNewton's option (phase I's verdict after a code of
    :data:`FALLBACK_CODES`).

    Returns
    -------
    codes (N,) (OPTIMAL, OUTSIDE_RANGE, INFEASIBLE, UNDETERMINED or a Newton failure),
    forces (N, m) [N, N·m] (NaN rows where not OPTIMAL), V (N,) (V_0 where OPTIMAL, else
    NaN), steps (N,) Newton steps.
    """
    N = records.shape[0]
    m = equilibrium.contact_offsets(models)[-1]
    codes = np.full(N, UNDECIDED)
    forces = np.empty((N, m))
    values = np.empty(N)
    steps = np.empty(N, dtype=np.int64)
    finish(records, models, kappa_rel, eps, m_factor, max_reductions, max_iter, safety,
           grid_steps, box_floor, threshold_rel, gap_rel, fallback, codes, forces, values,
           steps)
    return codes, forces, values, steps


@njit
def finish(records, models, kappa_rel, eps, m_factor, max_reductions, max_iter, safety,
           grid_steps, box_floor, threshold_rel, gap_rel, fallback, codes, forces, values,
           steps):
    """The grasps not yet decided (codes[k] == :data:`UNDECIDED`) through :func:`solve_one`,
    their rows of codes, forces, values and steps overwritten (arguments as in
    :func:`solve_all`)."""
    u = np.zeros(6)
    scr = kernels.make_scratch()
    work = kernels.make_work(models.shape[0], forces.shape[1])
    for k in range(records.shape[0]):
        if codes[k] == UNDECIDED:
            codes[k], values[k], steps[k] = solve_one(
                records[k], models, kappa_rel, eps, m_factor, max_reductions, max_iter,
                safety, grid_steps, box_floor, threshold_rel, gap_rel, fallback, forces[k],
                u, scr, work)


@njit
def pack_records(positions, normals, mu, fmin, fmax, weights, torsion, reference_point,
                 wrench, rows):
    """The records (len(rows), 13 n + 9) of the grasps ``rows`` (int indices) of a struct
    of arrays (the fields of :func:`.kernels.grasp_fields` with a leading N), written
    through the record's own field views (one pass; ``np.concatenate`` along rows costs
    ≈ 0.4 µs a grasp)."""
    n = mu.shape[1]
    records = np.empty((rows.shape[0], 13 * n + 9))
    for j in range(rows.shape[0]):
        k = rows[j]
        P, Nn, M, F0, F1, Wt, Tq, R, Wr = kernels.grasp_fields(records[j], n)
        P[:, :] = positions[k]
        Nn[:, :] = normals[k]
        M[:] = mu[k]
        F0[:] = fmin[k]
        F1[:] = fmax[k]
        Wt[:, :] = weights[k]
        Tq[:] = torsion[k]
        R[:] = reference_point[k]
        Wr[:] = wrench[k]
    return records
