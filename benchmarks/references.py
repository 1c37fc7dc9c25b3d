"""Certified references: the optimum of every instance × formulation, by two methods.

Agreement (:func:`gfobench.benchmarks.metrics.agreement`) judges each answer against a
reference computed apart from the answers under test, in the run's ``reference`` units,
at the ``high`` settings by two independent methods (:data:`METHODS`) that must agree to
:data:`METHODS_TOL`, and certified by a bound proven from the grasp alone (by the
checker, :mod:`gfobench.problems.check`, or for the pyramids by
:mod:`gfobench.benchmarks.pyramid_bounds`):

- ``barrier``: ``barrier:newton`` and ``barrier:ipopt``; both answers are polished by a
  dense Newton method on ker G (:func:`polish`, numpy, no solver code),
  :func:`gfobench.problems.check.barrier_bound` proves V_0(t) − V* ≤ bound for each, and
  the one with the smaller bound is the reference; certified when bound ≤
  :data:`CERTIFY_TOL` · V_0(t).
- ``margin``: Clarabel's interior-point SOCP (with its duals) and ``margin:ipopt``; the
  duals give multipliers (u, λ) whose bound
  (:func:`gfobench.problems.check.margin_upper_bound`) is ≥ s*; the reference is the
  checker's margin of the better forces and it is certified when the gap between the
  two is ≤ :data:`CERTIFY_TOL` · max(s, 1e-6 N).
- ``pyramid-lp`` (HiGHS, Clarabel) and ``pyramid-qp`` (quadprog's dual active set,
  DAQP), both on the default ``inner`` rows with m = 8 (:data:`PYRAMID_FACETS`): the two
  answers must agree, and the better one is certified by a Lagrange duality gap that our
  code verifies (:func:`pyramid_bound`, :mod:`gfobench.benchmarks.pyramid_bounds`):
  multipliers (ν, μ ≥ 0) are fitted to the reference forces by bounded least squares on
  the active rows, whoever produced them, and give d(ν, μ) ≤ ½‖t*‖² (QP) or U ≥ s* (LP,
  with the rows' own bound on every contact force); certified when the relative gap
  |½‖t‖² − d| / ½‖t‖² or |U − s| / max(s, 1e-6 N) is ≤ :data:`CERTIFY_TOL`.

A reference's ``status``: ``certified``, ``agreed`` (pyramid references of older runs
only: no longer produced), ``infeasible`` (both
methods conclude so: nothing to judge objectives against) or ``uncertain`` (the methods
disagree, one failed, or the bound is not met; ``reason`` says which): an uncertain
reference is listed in the report and no answer is judged against it.
"""

from __future__ import annotations

import json

import numpy as np

from gfobench.problems import Grasp
from gfobench.problems.check import (
    SETTINGS_TOL,
    barrier_bound,
    check,
    dense_hessian,
    kernel_basis,
    margin_upper_bound,
)
from gfobench.problems.evaluate import barrier_cost

#: the settings the references are solved at
SETTINGS = "high"
#: formulation → its two methods
METHODS = {
    "barrier": ("barrier:newton", "barrier:ipopt"),
    "margin": ("margin:clarabel-direct", "margin:ipopt"),
    "pyramid-lp": ("pyramid-lp:highs", "pyramid-lp:clarabel"),
    "pyramid-qp": ("pyramid-qp:quadprog", "pyramid-qp:daqp"),
}
#: the two methods' objectives must agree to this (relative)
METHODS_TOL = 1e-8
#: a certified reference's proven gap, relative to its objective, is at most this
CERTIFY_TOL = 5e-10
#: Clarabel's tolerances (every one the accuracy levels set) tried for the margin reference's
#: duals, strictest first; the one whose multipliers prove the smallest gap is kept
CLARABEL_TOLS = (1e-12, 1e-11, 1e-10)
#: the pyramids' facets in the reference methods (their default ``inner`` rows, m = 8)
PYRAMID_FACETS = 8
#: the statuses a reference is judged against (``agreed``: pyramid references of runs made
#: before they were certified, still read from their run folders)
USABLE = ("certified", "agreed")
COLUMNS = ["instance", "formulation", "status", "objective", "bound", "method_gap",
           "methods", "equilibrium_residual", "reason", "forces"]


def polish(grasp: Grasp, forces: np.ndarray, iterations: int = 30) -> np.ndarray:
    """Dense Newton on ker G from interior forces t: t + Z y minimizing V_0, with a
    backtracking line search that keeps V_0 finite and decreasing. Returns the best t."""
    t = np.asarray(forces, dtype=float).copy()
    V, g, blocks = barrier_cost(grasp, t, 0.0)
    if not np.isfinite(V):
        return t
    Z = kernel_basis(grasp)
    for _ in range(iterations):
        r = Z.T @ g
        Hr = Z.T @ dense_hessian(grasp, blocks) @ Z
        try:
            step = Z @ np.linalg.solve(Hr, -r)
        except np.linalg.LinAlgError:
            break
        if not -float(r @ (Z.T @ step)) > 0.0:
            break
        alpha, improved = 1.0, False
        while alpha > 1e-12:
            trial = t + alpha * step
            Vt, gt, bt = barrier_cost(grasp, trial, 0.0)
            if np.isfinite(Vt) and Vt <= V:
                improved = Vt < V or alpha == 1.0
                t, V, g, blocks = trial, Vt, gt, bt
                break
            alpha *= 0.5
        if not improved:
            break
    return t


def _margin_clarabel(grasp: Grasp, tol: float):
    """(forces, multipliers) of the margin SOCP by Clarabel with every tolerance the
    accuracy levels set at ``tol``, or (None, None) unless it reports ``Solved``."""
    from gfobench.problems.conic import certificate_from_duals, conic_constraints
    from gfobench.solvers.clarabel_api import clarabel_settings, maximize_last

    data = conic_constraints(grasp, margin="shared")
    solution = maximize_last(data.A, data.b, data.clarabel_cones(),
                             clarabel_settings(tol=tol)).solve()
    if str(solution.status) != "Solved":
        return None, None
    return (np.asarray(solution.x)[: data.n_t],
            certificate_from_duals(data, np.asarray(solution.z)))


def _margin_certified(grasp: Grasp, fallback: np.ndarray) -> tuple[np.ndarray, float, float]:
    """(forces, the checker's margin s at them, the proven upper bound on s*): the best
    proven gap over Clarabel solves at :data:`CLARABEL_TOLS` (``fallback`` forces and
    an infinite bound when none solves)."""
    from .metrics import relative_gap

    best = (fallback, float(check(grasp, fallback, tol=SETTINGS).min_margin), float("inf"))
    if not grasp.equilibrium.in_range:
        return best
    for tol in CLARABEL_TOLS:
        t, multipliers = _margin_clarabel(grasp, tol)
        if t is None or not check(grasp, t, tol=SETTINGS).passed:
            continue
        value = float(check(grasp, t, tol=SETTINGS).min_margin)
        upper = margin_upper_bound(grasp, multipliers)
        if relative_gap(upper, value, "margin") < relative_gap(best[2], best[1], "margin"):
            best = (t, value, upper)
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

    names = [m for m in METHODS[formulation] if installed(m)]
    results = {m: get(m).solve(grasp, SETTINGS, time_limit=time_limit) for m in names
               if get(m).supports(grasp)}
    described = "; ".join(f"{m}={r.status}" + (f" {r.objective:.17g}" if r.objective is not
                                               None and r.status == "optimal" else "")
                          for m, r in results.items())
    statuses = {r.status for r in results.values()}
    if len(results) < 2:
        return _row(grasp, formulation, "uncertain", methods=described,
                    reason="fewer than two methods could solve it")
    if statuses == {"infeasible"}:
        return _row(grasp, formulation, "infeasible", methods=described)
    passing = {m: r for m, r in results.items() if r.status == "optimal"
               and check(grasp, r.forces, tol=SETTINGS).passed}
    if len(passing) < 2:
        return _row(grasp, formulation, "uncertain", methods=described,
                    reason="the methods do not both give checker-passing optima")
    a, b = (float(r.objective) for r in passing.values())
    gap = relative_gap(a, b, formulation)
    best = (max if formulation in MAXIMIZE else min)(passing.values(),
                                                      key=lambda r: float(r.objective))
    if formulation == "barrier":  # both polished; the one with the smaller proven gap
        polished = [polish(grasp, r.forces) for r in passing.values()]
        bounds = [barrier_bound(grasp, p) for p in polished]
        k = int(np.argmin([b.bound / b.value for b in bounds]))
        t, value, proven = polished[k], bounds[k].value, bounds[k].bound / bounds[k].value
    elif formulation == "margin":
        t, value, upper = _margin_certified(grasp, best.forces)
        proven = relative_gap(upper, value, formulation)
    else:  # the pyramids: a Lagrange bound from multipliers fitted to the forces
        t, value = best.forces, float(best.objective)
        proven = relative_gap(pyramid_bound(grasp, formulation, t, value), value, formulation)
    status, reason = "certified", ""
    if gap > METHODS_TOL:
        status, reason = "uncertain", f"the methods differ by {gap:.2g} (> {METHODS_TOL:g})"
    elif proven is not None and not proven <= CERTIFY_TOL:
        status, reason = "uncertain", f"proven gap {proven:.2g} > {CERTIFY_TOL:g}"
    if not check(grasp, t, tol=SETTINGS_TOL[SETTINGS]).passed:
        status, reason = "uncertain", "the reference forces fail the checker"
    return _row(grasp, formulation, status, value, proven, gap, described, t, reason)
