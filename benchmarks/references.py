"""Certified references: the optimum of every instance × formulation, by two methods.

Agreement (:func:`gfobench.benchmarks.metrics.agreement`) judges each answer against a
reference computed apart from the answers under test, in the run's ``reference`` units,
at the ``high`` settings by two independent methods (:data:`METHODS`; a third where one
reaches no conclusion) and certified by a bound proven from the grasp alone (by the
checker, :mod:`gfobench.problems.check`, or for the pyramids by
:mod:`gfobench.benchmarks.pyramid_bounds`). The proven gap decides: the methods' own gap
is recorded (``method_gap``; agreement is :data:`METHODS_TOL`), and where they differ, or
only one gives a checker-passing optimum, a reference its bound proves is certified with
a ``reason`` that says so — the bound holds whoever produced the forces, so the method
that differs is the one off:

- ``barrier``: ``barrier:newton`` and ``barrier:ipopt``; both answers are polished by a
  dense Newton method on ker G (:func:`polish`, numpy, no solver code),
  :func:`gfobench.problems.check.barrier_bound` proves V_0(t) − V* ≤ bound for each, and
  the one with the smaller bound is the reference; certified when bound ≤
  :data:`CERTIFY_TOL` · V_0(t).
- ``margin``: Clarabel's interior-point SOCP (with its duals) and ``margin:ipopt``; the
  duals give multipliers (u, λ) whose bound
  (:func:`gfobench.problems.check.margin_upper_bound`) is ≥ s*; the reference is the
  greatest checker's margin among the methods' forces and Clarabel's, certified when
  its gap to the least bound is ≤ :data:`CERTIFY_TOL` · max(s, floor), the floor
  :func:`~gfobench.benchmarks.store.frames.margin_floor` of the grasp's force scale.
- ``pyramid-lp`` (HiGHS, Clarabel) and ``pyramid-qp`` (quadprog's dual active set,
  DAQP), both on the default ``inner`` rows with m = 8 (:data:`PYRAMID_FACETS`): the two
  answers must agree, and the better one is certified by a Lagrange duality gap that our
  code verifies (:func:`pyramid_bound`, :mod:`gfobench.benchmarks.pyramid_bounds`):
  multipliers (ν, μ ≥ 0) are fitted to the reference forces by bounded least squares on
  the active rows, whoever produced them, and give d(ν, μ) ≤ ½‖t*‖² (QP) or U ≥ s* (LP,
  with the rows' own bound on every contact force); certified when the relative gap
  |½‖t‖² − d| / ½‖t‖² or |U − s| / max(s, floor) is ≤ :data:`CERTIFY_TOL`.
- the exact-cone objectives (:data:`CONIC_OBJECTIVES`): the first method is Clarabel on
  the formulation's own conic problem (:func:`_conic_certified`, :data:`POLISHED`), the
  second the first of :data:`METHODS` to reach a conclusion (its forces judged at
  ``default``); conic weak duality (:mod:`gfobench.benchmarks.conic_bounds`) proves
  d ≤ f* from Clarabel's duals; certified when |f(t) − d| / |f(t)| ≤ :data:`CERTIFY_TOL`.
- ``lmi-margin``: the ``margin`` reference (the same s*); the margin's bound is the
  smaller of the checker's and the conic one.
- ``lmi-logdet``: ``lmi-logdet:clarabel`` and ``barrier:newton`` (an interior start), both
  polished by :func:`polish` on the log-det cost (:func:`log_det_terms`) and certified by
  :func:`gfobench.problems.check.convexity_bound` over |f(t)|.

A reference's ``status``: ``certified``, ``agreed`` (pyramid references of older runs
only: no longer produced), ``infeasible`` (two
methods conclude so: nothing to judge objectives against) or ``uncertain`` (no method
gave a checker-passing optimum, or the bound is not met; ``reason`` says which): an
uncertain reference is listed in the report and no answer is judged against it.
"""

from __future__ import annotations

import itertools
import json

import numpy as np
import scipy.sparse as sp

from gfobench.problems import Grasp
from gfobench.problems.check import (
    SETTINGS_TOL,
    barrier_bound,
    check,
    convexity_bound,
    dense_hessian,
    kernel_basis,
    margin_upper_bound,
)
from gfobench.problems.evaluate import barrier_cost
from gfobench.solvers.base import Result

#: the settings the references are solved at
SETTINGS = "high"
#: the objectives certified by conic duality (:mod:`.conic_bounds`): the four on exact
#: cones and ``pyramid-normal`` (an LP on inner pyramids, inside the exact cones)
CONIC_OBJECTIVES = ("minmax-normal", "minmax-force", "total-normal", "min-norm",
                    "pyramid-normal")
#: the name of their first method: the certified Clarabel solve itself (:func:`_conic_certified`)
POLISHED = "clarabel-certified"
#: formulation → its two methods (a third is solved when one of the first two reaches no
#: conclusion: Clarabel ends ``AlmostSolved`` at ``high`` on soft-contact grasps, whose
#: margin references were all uncertain without it)
METHODS = {
    "barrier": ("barrier:newton", "barrier:ipopt", "barrier:clarabel-direct"),
    "margin": ("margin:clarabel-direct", "margin:ipopt", "margin:ecos"),
    "pyramid-lp": ("pyramid-lp:highs", "pyramid-lp:clarabel"),
    "pyramid-qp": ("pyramid-qp:quadprog", "pyramid-qp:daqp"),
    **{f: (f"{f}:clarabel", f"{f}:ecos", f"{f}:clarabel-direct") for f in CONIC_OBJECTIVES
       if f != "pyramid-normal"},
    "pyramid-normal": ("pyramid-normal:highs",),
    "lmi-margin": ("margin:clarabel-direct", "margin:ipopt"),
    "lmi-logdet": ("lmi-logdet:clarabel", "barrier:newton"),
}
#: the two methods' objectives agree to this (relative); a certified reference whose
#: methods differ by more says so in its reason
METHODS_TOL = 1e-8
#: a certified reference's proven gap, relative to its objective, is at most this
CERTIFY_TOL = 5e-10
#: Clarabel's tolerances (every one the accuracy levels set) tried for the margin reference's
#: duals, strictest first; the one whose multipliers prove the smallest gap is kept
CLARABEL_TOLS = (1e-12, 1e-11, 1e-10)
#: the same for the exact-cone objectives' references, which reach ``Solved`` at fewer of
#: the strictest tolerances
OBJECTIVE_TOLS = (1e-12, 3e-12, 1e-11, 3e-11, 1e-10)
#: the pyramids' facets in the reference methods (their default ``inner`` rows, m = 8)
PYRAMID_FACETS = 8
#: the statuses a reference is judged against (``agreed``: pyramid references of runs made
#: before they were certified, still read from their run folders)
USABLE = ("certified", "agreed")
COLUMNS = ["instance", "formulation", "status", "objective", "bound", "method_gap",
           "methods", "equilibrium_residual", "reason", "forces"]


def barrier_terms(grasp: Grasp, t: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """(V_0, ∇V_0 (len(t),), ∇²V_0 (len(t), len(t))) at forces t (+∞ outside)."""
    V, g, blocks = barrier_cost(grasp, t, 0.0)
    return float(V), g, dense_hessian(grasp, blocks) if np.isfinite(V) else None


def log_det_terms(grasp: Grasp, t: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """(cost, gradient, Hessian) of ``lmi-logdet``'s −Σ log det M_k at forces t."""
    from gfobench.problems.conic import conic_constraints
    from gfobench.solvers.objectives import log_det_terms as terms

    return terms(conic_constraints(grasp, margin=None), t)


def polish(grasp: Grasp, forces: np.ndarray, iterations: int = 30,
           terms=barrier_terms) -> np.ndarray:
    """Dense Newton on ker G from interior forces t: t + Z y minimizing the convex cost of
    ``terms`` (:func:`barrier_terms`: V_0; :func:`log_det_terms`), with a backtracking
    line search that keeps the cost finite and decreasing. Returns the best t."""
    t = np.asarray(forces, dtype=float).copy()
    V, g, H = terms(grasp, t)
    if not np.isfinite(V):
        return t
    Z = kernel_basis(grasp)
    for _ in range(iterations):
        r = Z.T @ g
        Hr = Z.T @ H @ Z
        try:
            step = Z @ np.linalg.solve(Hr, -r)
        except np.linalg.LinAlgError:
            break
        if not -float(r @ (Z.T @ step)) > 0.0:
            break
        alpha, improved = 1.0, False
        while alpha > 1e-12:
            trial = t + alpha * step
            Vt, gt, Ht = terms(grasp, trial)
            if np.isfinite(Vt) and Vt <= V:
                improved = Vt < V or alpha == 1.0
                t, V, g, H = trial, Vt, gt, Ht
                break
            alpha *= 0.5
        if not improved:
            break
    return t


def _clarabel(P: sp.spmatrix, q: np.ndarray, data, tol: float,
              accept: tuple[str, ...] = ("Solved",), row_scale: float = 1.0):
    """(x, z) of Clarabel's ``min ½xᵀPx + qᵀx`` on conic ``data`` with every tolerance
    the accuracy levels set at ``tol``, or None unless its status is one of ``accept``; with
    ``row_scale`` F Clarabel solves the rows (b − A x)/F ∈ K (the same set) and z is
    returned for the rows as given (divided by F)."""
    import clarabel

    from gfobench.solvers.clarabel_api import clarabel_settings

    solution = clarabel.DefaultSolver(sp.csc_matrix(P), q, sp.csc_matrix(data.A / row_scale),
                                      data.b / row_scale, data.clarabel_cones(),
                                      clarabel_settings(tol=tol)).solve()
    if str(solution.status) not in accept:
        return None
    return np.asarray(solution.x), np.asarray(solution.z) / row_scale


def _margin_clarabel(grasp: Grasp, tol: float, row_scale: float = 1.0):
    """(forces, multipliers, the conic bound on s*) of the margin SOCP by Clarabel with
    every tolerance the accuracy levels set at ``tol`` (rows divided by ``row_scale``), or
    (None, None, ∞) unless it reports ``Solved`` or ``AlmostSolved`` (the bounds hold for
    any multipliers, and forces count only where the checker passes them). The bound is
    max(0, −d) of :func:`gfobench.benchmarks.conic_bounds.dual_lower_bound`."""
    from gfobench.problems.conic import certificate_from_duals, conic_constraints
    from gfobench.solvers.clarabel_api import margin_objective

    from .conic_bounds import dual_lower_bound

    data = conic_constraints(grasp, margin="shared")
    P, q = margin_objective(data.n_var)
    solved = _clarabel(P, q, data, tol, ("Solved", "AlmostSolved"), row_scale)
    if solved is None:
        return None, None, float("inf")
    upper = max(0.0, -dual_lower_bound(grasp, data, P, q, *solved))
    return solved[0][: data.n_t], certificate_from_duals(data, solved[1]), upper


def _margin_certified(grasp: Grasp, answers: list[np.ndarray]
                      ) -> tuple[np.ndarray, float, float]:
    """(forces, the checker's margin s at them, the proven upper bound on s*): the forces
    of greatest margin among ``answers`` (the methods' checker-passing forces) and
    Clarabel's solves at :data:`CLARABEL_TOLS` (on the rows as built and divided by max
    fmax), and the least bound of those solves' multipliers, each the smaller of the
    checker's (:func:`gfobench.problems.check.margin_upper_bound`) and the conic one
    (infinite when none solves). Any forces' margin is a lower bound on s* and any
    multipliers' bound an upper one, whoever produced them, so the best of each is
    taken: on ``box-n6-s1`` Clarabel reaches ``Solved`` only at 1e-10, whose forces are
    5e-9 below its own bound and Ipopt's 6e-11."""
    candidates = [(t, float(check(grasp, t, tol=SETTINGS).min_margin)) for t in answers]
    upper = float("inf")
    if grasp.equilibrium.in_range:
        for tol, scale in itertools.product(CLARABEL_TOLS, (1.0, grasp.force_scale)):
            t, multipliers, conic = _margin_clarabel(grasp, tol, scale)
            if t is None:
                continue
            upper = min(upper, margin_upper_bound(grasp, multipliers), conic)
            report = check(grasp, t, tol=SETTINGS)
            if report.passed:
                candidates.append((t, float(report.min_margin)))
    t, value = max(candidates, key=lambda candidate: candidate[1])
    return t, value, upper


def _conic_problem(grasp: Grasp, formulation: str):
    """(P, q, data) of an exact-cone objective (``clarabel_objectives.objective_problem``)
    or of ``pyramid-normal``: min cᵀt s.t. Gr t + wr = 0, C t + g ≤ 0 on the inner
    :data:`PYRAMID_FACETS`-facet rows, as conic data (a zero and a non-negative cone)."""
    from gfobench.problems.conic import ConicData, normal_force_weights
    from gfobench.solvers.clarabel_objectives import objective_problem
    from gfobench.solvers.pyramid import pyramid_rows

    if formulation != "pyramid-normal":
        return objective_problem(grasp, formulation)
    rows = pyramid_rows(grasp, "inner", PYRAMID_FACETS)
    eq = grasp.equilibrium
    n, rank = grasp.n_contacts, eq.Gr.shape[0]
    cones = [("zero", rank)] if rank else []
    data = ConicData(sp.vstack([sp.csr_matrix(eq.Gr), rows.C], format="csc"),
                     np.r_[-np.asarray(eq.wr), -rows.g], [*cones, ("nonneg", len(rows.g))],
                     grasp.size, np.full((n, 3), -1), np.full((n, 3), -1),
                     np.full((n, 3), np.nan), rank, np.zeros((6, rank)))
    return sp.csc_matrix((grasp.size, grasp.size)), normal_force_weights(grasp), data


def _conic_certified(grasp: Grasp, formulation: str):
    """The certified solve of :data:`CONIC_OBJECTIVES`: (forces, the formulation's
    objective at them, the proven lower bound on its optimum,
    :func:`gfobench.benchmarks.conic_bounds.dual_lower_bound`), the best proven gap over
    Clarabel solves of :func:`_conic_problem` at :data:`OBJECTIVE_TOLS`, each on the rows
    as built and divided by max fmax (the twojaw grips' 1000 N limits against forces of
    25–100 N), ``Solved`` or ``AlmostSolved`` whose forces pass the checker at
    :data:`SETTINGS`; ``"infeasible"`` when Clarabel finds the problem primal infeasible,
    None when neither."""
    from gfobench.solvers.objectives import objective_value

    from .conic_bounds import dual_lower_bound
    from .metrics import relative_gap

    if not grasp.equilibrium.in_range:
        return None
    best = None
    P, q, data = _conic_problem(grasp, formulation)
    for tol, scale in itertools.product(OBJECTIVE_TOLS, (1.0, grasp.force_scale)):
        # the bound holds for any (x, z): "almost" solves count too
        solved = _clarabel(P, q, data, tol, ("Solved", "AlmostSolved"), scale)
        if solved is None or not check(grasp, solved[0][: data.n_t], tol=SETTINGS).passed:
            continue
        t = solved[0][: data.n_t]
        value = objective_value(formulation, grasp, t)
        lower = dual_lower_bound(grasp, data, P, q, solved[0], solved[1])
        if best is None or relative_gap(lower, value, formulation, grasp.force_scale) < \
                relative_gap(best[2], best[1], formulation, grasp.force_scale):
            best = (t, value, lower)
    if best is None and _clarabel(P, q, data, OBJECTIVE_TOLS[-1],
                                  ("PrimalInfeasible",)) is not None:
        return "infeasible"
    return best


def pyramid_bound(grasp: Grasp, formulation: str, forces: np.ndarray,
                  objective: float) -> float:
    """The proven bound on the optimum of a pyramid reference, from our arithmetic alone.

    ``pyramid-qp``: a lower bound d ≤ ½‖t*‖² [N²]; ``pyramid-lp``: an upper bound U ≥ s*
    [N] (:mod:`gfobench.benchmarks.pyramid_bounds`), both on the rows the reference methods
    solve (``inner``, :data:`PYRAMID_FACETS` facets) with multipliers fitted to ``forces``
    (len(t),) and, for the LP, its margin ``objective`` [N].
    """
    from gfobench.solvers.pyramid import pyramid_rows

    from . import pyramid_bounds

    rows = pyramid_rows(grasp, "inner", PYRAMID_FACETS)
    t = np.asarray(forces, dtype=float)
    if formulation == "pyramid-qp":
        return pyramid_bounds.qp_certificate(grasp, rows.C, rows.g, t)
    radius = pyramid_bounds.force_radius(grasp, "inner", PYRAMID_FACETS)
    return pyramid_bounds.lp_certificate(grasp, rows.C, rows.g, t, objective, radius)


def _row(grasp, formulation, status, objective=None, bound=None, method_gap=None,
         methods="", forces=None, reason="") -> dict:
    residual = None
    if forces is not None:
        residual = float(check(grasp, forces, tol=SETTINGS).equilibrium_residual)
    return {"instance": grasp.name, "formulation": formulation, "status": status,
            "objective": objective, "bound": bound, "method_gap": method_gap,
            "methods": methods, "equilibrium_residual": residual, "reason": reason,
            "forces": None if forces is None else json.dumps(grasp.contact_forces(forces))}


def reference(grasp: Grasp, formulation: str, time_limit: float | None = None) -> dict:
    """The reference row (:data:`COLUMNS`) of ``grasp`` × ``formulation``."""
    from gfobench.solvers import get
    from gfobench.solvers.registry import installed

    from .metrics import MAXIMIZE, relative_gap

    if formulation == "lmi-margin":  # the same s* as the margin problem's
        return {**reference(grasp, "margin", time_limit), "formulation": formulation}
    results, certified = {}, None
    if formulation in CONIC_OBJECTIVES and any(  # the certified solve is the first method
            installed(m) and get(m).supports(grasp) for m in METHODS[formulation]):
        certified = _conic_certified(grasp, formulation)
        if certified == "infeasible":
            results[POLISHED], certified = Result(POLISHED, grasp.name, "infeasible"), None
        elif certified is not None:
            results[POLISHED] = Result(POLISHED, grasp.name, "optimal", certified[0],
                                       certified[1])
    for m in METHODS[formulation]:  # in order, until two reach a conclusion
        if installed(m) and get(m).supports(grasp) and sum(
                r.status in ("optimal", "infeasible") for r in results.values()) < 2:
            results[m] = get(m).solve(grasp, SETTINGS, time_limit=time_limit)
    results = {m: r for m, r in results.items() if r.status in ("optimal", "infeasible")} \
        if len(results) > 2 else results
    described = "; ".join(f"{m}={r.status}" + (f" {r.objective:.17g}" if r.objective is not
                                               None and r.status == "optimal" else "")
                          for m, r in results.items())
    statuses = {r.status for r in results.values()}
    if len(results) >= 2 and statuses == {"infeasible"}:
        return _row(grasp, formulation, "infeasible", methods=described)
    judged = "default" if formulation in CONIC_OBJECTIVES else SETTINGS
    passing = {m: r for m, r in results.items() if r.status == "optimal"
               and check(grasp, r.forces, tol=judged).passed}
    if not passing:
        return _row(grasp, formulation, "uncertain", methods=described,
                    reason="fewer than two methods reached a conclusion" if len(results) < 2
                    else "no method gives a checker-passing optimum")
    objectives = [float(r.objective) for r in passing.values()]
    force_scale = grasp.force_scale
    gap = relative_gap(*objectives, formulation, force_scale) if len(objectives) == 2 \
        else None
    best = (max if formulation in MAXIMIZE else min)(passing.values(),
                                                      key=lambda r: float(r.objective))
    if formulation == "barrier":  # both polished; the one with the smaller proven gap
        polished = [polish(grasp, r.forces) for r in passing.values()]
        bounds = [barrier_bound(grasp, p) for p in polished]
        k = int(np.argmin([b.bound / b.value for b in bounds]))
        t, value, proven = polished[k], bounds[k].value, bounds[k].bound / bounds[k].value
    elif formulation == "margin":
        t, value, upper = _margin_certified(grasp, [r.forces for r in passing.values()])
        proven = relative_gap(upper, value, formulation, force_scale)
    elif certified is not None:
        t, value, lower = certified
        proven = relative_gap(lower, value, formulation, force_scale)
    elif formulation == "lmi-logdet":  # both starts polished on the log-det cost
        polished = [polish(grasp, r.forces, terms=log_det_terms) for r in passing.values()]
        bounds = [convexity_bound(grasp, p, *log_det_terms(grasp, p)) for p in polished]
        if len(bounds) == 2:
            gap = relative_gap(bounds[0].value, bounds[1].value, formulation, force_scale)
        k = int(np.argmin([b.bound for b in bounds]))
        t, value = polished[k], bounds[k].value
        proven = bounds[k].bound / abs(value)
    else:  # the pyramids: a Lagrange bound from multipliers fitted to the forces
        t, value = best.forces, float(best.objective)
        proven = relative_gap(pyramid_bound(grasp, formulation, t, value), value, formulation,
                              force_scale)
    # the proven gap decides; the methods' gap only says whether one of them is off
    differ = gap is not None and gap > METHODS_TOL
    status, reason = "certified", ""
    if not proven <= CERTIFY_TOL:
        status, reason = "uncertain", f"proven gap {proven:.2g} > {CERTIFY_TOL:g}" + (
            f"; the methods differ by {gap:.2g} (> {METHODS_TOL:g})" if differ else "")
    elif gap is None:
        reason = "one method's checker-passing optimum, certified by its proven gap"
    elif differ:
        reason = f"the methods differ by {gap:.2g}; certified by its proven gap"
    if not check(grasp, t, tol=SETTINGS_TOL[SETTINGS]).passed:
        status, reason = "uncertain", "the reference forces fail the checker"
    return _row(grasp, formulation, status, value, proven, gap, described, t, reason)
