"""Certified references: the checker's bounds, the two methods, and the solvers at high."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gfobench.benchmarks import pyramid_bounds, references
from gfobench.benchmarks.metrics import OBJECTIVE_TOL, relative_gap
from gfobench.problems import load
from gfobench.problems.check import (
    BarrierBound,
    barrier_bound,
    check,
    kernel_basis,
    margin_upper_bound,
)
from gfobench.problems.evaluate import barrier_cost
from gfobench.problems.instances import build
from gfobench.solvers import get

GRIPS = sorted((Path(__file__).parent / "data" / "grips").glob("*.json"))
BUILT_INS = ("twodisk-rest", "twodisk-w1", "twodisk-w2", "twodisk-soft", "nosecone",
             "fivefinger")
#: the solvers that reach high on every built-in and two-contact grip
HIGH_SOLVERS = {"barrier": ("barrier:newton", "barrier:ipopt"),
                "margin": ("margin:clarabel", "margin:clarabel-direct", "margin:ipopt")}


def _grasp(name: str):
    return load(name) if name.endswith(".json") else build(name)


@pytest.fixture(scope="module")
def fivefinger_reference():
    grasp = build("fivefinger")
    row = references.reference(grasp, "barrier")
    t = grasp.t_from_contact_forces(__import__("json").loads(row["forces"]))
    return grasp, row, t


def test_the_barrier_reference_is_certified(fivefinger_reference):
    grasp, row, t = fivefinger_reference
    assert row["status"] == "certified", row
    assert row["bound"] <= references.CERTIFY_TOL and row["method_gap"] <= references.METHODS_TOL
    assert check(grasp, t, tol="high").passed


@settings(max_examples=20)
@given(st.integers(0, 2**32 - 1), st.floats(1e-6, 1e-2))
def test_the_barrier_bound_holds_at_perturbed_forces(fivefinger_reference, seed, size):
    """V_0(t) − V_0(t*) ≤ bound(t) for t = t* + a step in ker G (V* ≤ V_0(t*))."""
    grasp, row, t_star = fivefinger_reference
    Z = kernel_basis(grasp)
    step = Z @ np.random.default_rng(seed).standard_normal(Z.shape[1])
    t = t_star + size * step / np.linalg.norm(step)
    V = barrier_cost(grasp, t, 0.0)[0]
    if not np.isfinite(V):
        return
    certificate = barrier_bound(grasp, t)
    assert V - row["objective"] <= certificate.bound * (1 + 1e-9) + 1e-12 * V
    assert certificate.decrement <= certificate.bound + 1e-12 * V  # the estimate is smaller


@pytest.mark.parametrize("name", ["twodisk-rest", "fivefinger"])
def test_the_margin_bound_is_above_every_answer(name):
    grasp = build(name)
    row = references.reference(grasp, "margin")
    assert row["status"] == "certified", row
    t, multipliers, conic = references._margin_clarabel(grasp, 1e-10)
    upper = margin_upper_bound(grasp, multipliers)
    for solver in ("margin:clarabel", "margin:ipopt", "margin:ecos"):
        result = get(solver).solve(grasp, "high")
        assert check(grasp, result.forces, tol="high").min_margin <= min(upper, conic)
    assert relative_gap(upper, row["objective"], "margin", grasp.force_scale) <= \
        references.CERTIFY_TOL * 10


def test_the_margin_reference_takes_the_best_forces_and_the_least_bound():
    """Any forces' margin bounds s* below and any multipliers' bound above, whoever
    produced them: on box-n6-s1 Clarabel is Solved only at 1e-10, its forces 5e-9 below
    its own bound (uncertain when each solve's forces were paired with its bound only);
    Ipopt's forces close the gap."""
    grasp = build("box-n6-s1")
    row = references.reference(grasp, "margin")
    assert row["status"] == "certified", row
    assert row["bound"] <= references.CERTIFY_TOL
    for solver in references.METHODS["margin"]:
        result = get(solver).solve(grasp, "high")
        if result.forces is not None:
            assert check(grasp, result.forces, tol="high").min_margin <= row["objective"]


def test_a_reference_whose_certificate_fails_is_uncertain(monkeypatch):
    grasp = build("twodisk-rest")
    monkeypatch.setattr(references, "barrier_bound", lambda g, t: BarrierBound(1.0, 1.0, 0.0, 1e-3))
    row = references.reference(grasp, "barrier")
    assert row["status"] == "uncertain" and "proven gap" in row["reason"]


def test_the_proven_gap_decides_and_the_methods_gap_is_noted(monkeypatch):
    """Methods that disagree leave a reference its bound proves certified (the gap shows
    one of them off: on a user's grasp with fmax / fmin = 5e6 Ipopt's V_0 was 117 % above
    Newton's); without the proof it is uncertain, and the reason names both."""
    monkeypatch.setattr(references, "METHODS_TOL", -1.0)
    row = references.reference(build("twodisk-rest"), "margin")
    assert row["status"] == "certified" and row["bound"] <= references.CERTIFY_TOL
    assert "differ" in row["reason"] and "certified by its proven gap" in row["reason"]
    monkeypatch.setattr(references, "CERTIFY_TOL", -1.0)
    row = references.reference(build("twodisk-rest"), "margin")
    assert row["status"] == "uncertain"
    assert "proven gap" in row["reason"] and "differ" in row["reason"]


def test_a_method_without_a_conclusion_is_replaced_by_the_third(monkeypatch):
    """Clarabel ends AlmostSolved at high on soft-contact grasps (made so here by an
    iteration limit): the third method is solved, and the two that conclude make the
    reference; one checker-passing optimum alone is certified only by its proven gap."""
    grasp = build("twodisk-rest")
    monkeypatch.setitem(references.METHODS, "margin",
                        ("margin:clarabel-direct[max_iter=1]", *references.METHODS["margin"][1:]))
    row = references.reference(grasp, "margin")
    assert row["status"] == "certified", row
    assert row["methods"].startswith("margin:ipopt=optimal") and "margin:ecos=optimal" in \
        row["methods"]
    monkeypatch.setitem(references.METHODS, "margin", ("margin:ipopt",))
    row = references.reference(grasp, "margin")
    assert row["status"] == "certified" and "one method" in row["reason"]
    assert row["bound"] <= references.CERTIFY_TOL


def test_an_infeasible_instance_has_an_infeasible_reference():
    row = references.reference(build("fivefinger-lr2"), "barrier")
    assert row["status"] == "infeasible" and row["objective"] is None


@pytest.mark.parametrize("name", [*BUILT_INS, *map(str, GRIPS)])
def test_the_required_solvers_reach_high(name):
    """At high, Newton, Ipopt and the Clarabel SOCP are optimal within 1e-9 of the
    certified reference on the built-ins and on two-contact friction grips (μ 0.1–0.5)."""
    grasp = _grasp(name)
    for formulation, solvers in HIGH_SOLVERS.items():
        row = references.reference(grasp, formulation)
        if row["status"] != "certified":
            continue
        for solver in solvers:
            result = get(solver).solve(grasp, "high")
            assert result.status == "optimal", (solver, result.status)
            gap = relative_gap(result.objective, row["objective"], formulation,
                               grasp.force_scale)
            assert gap <= OBJECTIVE_TOL["high"], (solver, gap)


# --- the pyramid references: Lagrange bounds from multipliers our code fits and verifies

PYRAMID_INSTANCES = ("twodisk-rest", "fivefinger", "nosecone", "sphere-n8-s1", "box-n8-s2")


def _pyramid_case(name: str):
    """(grasp, rows, radius, QP reference forces and cost, LP reference forces and margin)."""
    from gfobench.solvers.pyramid import pyramid_rows

    grasp = build(name)
    rows = pyramid_rows(grasp, "inner", references.PYRAMID_FACETS)
    qp, lp = references.reference(grasp, "pyramid-qp"), references.reference(grasp, "pyramid-lp")
    t_qp = grasp.t_from_contact_forces(__import__("json").loads(qp["forces"]))
    t_lp = grasp.t_from_contact_forces(__import__("json").loads(lp["forces"]))
    radius = pyramid_bounds.force_radius(grasp, "inner", references.PYRAMID_FACETS)
    return grasp, rows, radius, (t_qp, qp["objective"]), (t_lp, lp["objective"])


@pytest.fixture(scope="module")
def pyramid_cases():
    return {name: _pyramid_case(name) for name in ("twodisk-rest", "fivefinger", "nosecone")}


def test_the_reference_methods_solve_the_rows_that_are_bounded():
    for method in (*references.METHODS["pyramid-lp"], *references.METHODS["pyramid-qp"]):
        solver = get(method)
        assert getattr(solver, "variant", "inner") == "inner", method
        assert solver.facets == references.PYRAMID_FACETS, method


@pytest.mark.parametrize("formulation", ["pyramid-qp", "pyramid-lp"])
@pytest.mark.parametrize("name", PYRAMID_INSTANCES)
def test_the_pyramid_references_are_certified(name, formulation):
    row = references.reference(build(name), formulation)
    assert row["status"] == "certified", row
    assert 0.0 <= row["bound"] <= references.CERTIFY_TOL
    assert row["method_gap"] <= references.METHODS_TOL


def test_a_pyramid_reference_whose_bound_fails_is_uncertain(monkeypatch):
    monkeypatch.setattr(references, "pyramid_bound", lambda g, f, t, v: 0.5 * v)
    row = references.reference(build("twodisk-rest"), "pyramid-qp")
    assert row["status"] == "uncertain" and "proven gap" in row["reason"]


@pytest.mark.parametrize("theta", [0.05, 0.3])
@pytest.mark.parametrize("name", ["twodisk-rest", "fivefinger", "nosecone"])
def test_a_worse_point_has_a_clearly_positive_proven_gap(pyramid_cases, name, theta):
    """Convex combinations of the QP and LP optima are feasible for both problems and not
    optimal for either: the bound they yield is still a bound, and their gap is > 0."""
    grasp, rows, radius, (t_qp, p_star), (t_lp, s_star) = pyramid_cases[name]
    t = (1 - theta) * t_qp + theta * t_lp  # QP-feasible, ½‖t‖² > p* (unique optimum)
    cost = 0.5 * float(t @ t)
    d = pyramid_bounds.qp_certificate(grasp, rows.C, rows.g, t)
    assert d <= p_star * (1 + 1e-12)
    assert (cost - d) / cost >= (cost - p_star) / cost * (1 - 1e-6) > 1e-6
    t = (1 - theta) * t_lp + theta * t_qp  # its margin s < s*
    s = float(-np.max(rows.C @ t + rows.g))
    U = pyramid_bounds.lp_certificate(grasp, rows.C, rows.g, t, s, radius)
    assert U >= s_star * (1 - 1e-12)
    assert (U - s) / max(abs(s), 1e-6) >= (s_star - s) / max(abs(s), 1e-6) > 1e-6


@settings(max_examples=40, deadline=None)
@given(st.sampled_from(["twodisk-rest", "fivefinger", "nosecone"]), st.integers(0, 2**32 - 1),
       st.floats(1e-8, 10.0), st.booleans())
def test_the_pyramid_dual_bounds_never_cross_the_optimum(pyramid_cases, name, seed, size,
                                                         near):
    """For any ν and μ ≥ 0, d(ν, μ) ≤ ½‖t*‖² and U(ν, μ) ≥ s*: random multipliers, either
    around the fitted optimal ones (``near``) or anywhere, of any size."""
    grasp, rows, radius, (t_qp, p_star), (t_lp, s_star) = pyramid_cases[name]
    rng = np.random.default_rng(seed)
    rank, n_rows = grasp.equilibrium.wr.size, rows.n_rows
    sparse = rng.random(n_rows) < 0.3
    for fit, compare in (
        (pyramid_bounds.qp_multipliers(grasp, rows.C, rows.g, t_qp, 1e-8), "qp"),
        (pyramid_bounds.lp_multipliers(grasp, rows.C, rows.g, t_lp, s_star, 1e-8), "lp"),
    ):
        nu = rng.standard_normal(rank) * size + (fit[0] if near else 0.0)
        mu = np.abs(rng.standard_normal(n_rows)) * size * sparse + (fit[1] if near else 0.0)
        if compare == "qp":
            bound = pyramid_bounds.qp_dual_bound(grasp, rows.C, rows.g, nu, mu)
            assert bound <= p_star * (1 + 1e-12)
        else:
            if rng.random() < 0.5 and mu.sum() > 0:
                mu = mu / mu.sum()  # a dual-feasible Σμ = 1
            U = pyramid_bounds.lp_dual_bound(grasp, rows.C, rows.g, nu, mu, radius)
            assert U >= s_star * (1 - 1e-12)
