"""Certified references of the literature's formulations: the conic duality bound, the
log-det convexity bound, and the references themselves on published figures' data."""

from __future__ import annotations

import functools
import json

import numpy as np
import pytest
import scipy.sparse as sp
from hypothesis import given, settings
from hypothesis import strategies as st

from gfobench.benchmarks import conic_bounds, references
from gfobench.problems.check import check, convexity_bound, kernel_basis
from gfobench.problems.conic import conic_constraints
from gfobench.problems.instances import build
from gfobench.solvers import get
from gfobench.solvers.objectives import log_det_cost, log_det_terms, objective_value

#: g [m/s²] of the built-in two-jaw grips (m = 1 kg)
G = 9.81


@functools.cache
def _interior(name: str):
    """(grasp, the margin optimum: interior forces, σ ≤ −s* < 0)."""
    grasp = build(name)
    return grasp, get("margin:clarabel-direct").solve(grasp).forces


def _forces(grasp, row) -> np.ndarray:
    return grasp.t_from_contact_forces(json.loads(row["forces"]))


@pytest.fixture(scope="module")
def fivefinger_duals():
    """(grasp, formulation → (P, q, data, x, z)) from Clarabel at 1e-10."""
    grasp = build("fivefinger")
    out = {}
    for formulation in references.CONIC_OBJECTIVES:
        P, q, data = references._conic_problem(grasp, formulation)
        x, z = references._clarabel(P, q, data, 1e-10)
        out[formulation] = (P, q, data, x, z)
    return grasp, out


@pytest.mark.parametrize("formulation", references.CONIC_OBJECTIVES)
def test_the_dual_bound_is_tight_at_clarabels_duals(fivefinger_duals, formulation):
    grasp, solved = fivefinger_duals
    P, q, data, x, z = solved[formulation]
    value = objective_value(formulation, grasp, x[: data.n_t])
    lower = conic_bounds.dual_lower_bound(grasp, data, P, q, x, z)
    assert lower <= value * (1 + 1e-9)
    assert value - lower <= 1e-8 * abs(value)


@settings(max_examples=25, deadline=None)
@given(st.sampled_from(references.CONIC_OBJECTIVES), st.integers(0, 2**32 - 1),
       st.floats(1e-8, 1.0))
def test_the_dual_bound_holds_for_any_duals(fivefinger_duals, formulation, seed, size):
    """Any z (moved into K*) and any x give d ≤ f*: perturbed duals only loosen it."""
    grasp, solved = fivefinger_duals
    P, q, data, x, z = solved[formulation]
    optimum = objective_value(formulation, grasp, x[: data.n_t])
    rng = np.random.default_rng(seed)
    z2 = z + size * np.max(np.abs(z)) * rng.standard_normal(z.shape)
    x2 = x + size * np.max(np.abs(x)) * rng.standard_normal(x.shape)
    lower = conic_bounds.dual_lower_bound(grasp, data, P, q, x2, z2)
    assert lower <= optimum + 1e-9 * abs(optimum)


def test_dual_cone_point_lands_in_the_dual_cone():
    data = conic_constraints(build("twodisk-soft"), margin=None)
    z = conic_bounds.dual_cone_point(data, np.random.default_rng(3).standard_normal(len(data.b)))
    row = 0
    for kind, dim in data.cones:
        block = z[row : row + dim]
        row += dim
        if kind == "nonneg":
            assert np.all(block >= 0)
        elif kind == "soc":
            assert block[0] >= np.linalg.norm(block[1:])


def test_the_dual_bound_refuses_other_variables():
    grasp = build("fivefinger")
    data = conic_constraints(grasp, margin="each")
    with pytest.raises(ValueError, match="forces, the bound variable τ and one shared"):
        conic_bounds.dual_lower_bound(grasp, data, sp.csc_matrix((data.n_var, data.n_var)),
                            np.zeros(data.n_var), np.zeros(data.n_var), np.zeros(len(data.b)))


@pytest.mark.parametrize("name", ["twodisk-soft", "fivefinger", "nosecone-vanderbei"])
def test_the_conic_margin_bound_is_above_every_answer(name):
    """max(0, −d) bounds s* from above: no solver's checker-passing margin exceeds it."""
    grasp = build(name)
    t, _, upper = references._margin_clarabel(grasp, 1e-10)
    assert check(grasp, t, tol="high").min_margin <= upper
    for solver in ("margin:clarabel", "margin:ipopt", "margin:ecos"):
        result = get(solver).solve(grasp, "high")
        assert check(grasp, result.forces, tol="high").min_margin <= upper
    assert upper - check(grasp, t, tol="high").min_margin <= 1e-8 * upper


@pytest.mark.parametrize(("mu", "safety"), [(0.2, 1.0), (0.2, 2.0), (0.1, 1.0), (0.1, 2.0)])
def test_total_normal_reference_is_the_vendors_rule(mu, safety):
    """Two flat jaws holding m = 1 kg: total grip force m·g·S/μ, derived by hand."""
    name = f"twojaw-mu{mu:g}-sf{safety:g}"
    row = references.reference(build(name), "total-normal")
    assert row["status"] == "certified", row
    expected = 1.0 * G * safety / mu
    assert abs(row["objective"] - expected) <= 1e-8 * expected
    assert row["bound"] <= references.CERTIFY_TOL


def test_minmax_normal_reference_is_vanderbeis_optimum():
    """PrincetonLib ``grasp`` (Vanderbei's AMPL model of the nose cone): 0.49109288."""
    grasp = build("nosecone-vanderbei")
    row = references.reference(grasp, "minmax-normal")
    assert row["status"] == "certified", row
    assert abs(row["objective"] - 0.49109288) <= 1e-8
    assert check(grasp, _forces(grasp, row), tol="high").passed


@pytest.mark.parametrize("name", ["twodisk-soft", "fivefinger", "sphere-n8-s1"])
def test_the_literatures_references_are_certified(name):
    grasp = build(name)
    soft = name == "twodisk-soft"  # pyramids take hard and frictionless contacts only
    for formulation in (*references.CONIC_OBJECTIVES[: 4 if soft else 5], "lmi-logdet"):
        row = references.reference(grasp, formulation)
        assert row["status"] == "certified", row
        assert row["bound"] <= references.CERTIFY_TOL
        assert row["method_gap"] <= references.METHODS_TOL


def test_lmi_margin_is_referenced_by_the_margin_problem():
    grasp = build("fivefinger")
    lmi, margin = references.reference(grasp, "lmi-margin"), references.reference(grasp, "margin")
    assert lmi["formulation"] == "lmi-margin" and margin["formulation"] == "margin"
    assert {k: v for k, v in lmi.items() if k != "formulation"} == \
        {k: v for k, v in margin.items() if k != "formulation"}


@pytest.mark.parametrize("formulation", [*references.CONIC_OBJECTIVES, "lmi-logdet"])
def test_an_infeasible_load_has_an_infeasible_reference(formulation):
    assert references.reference(build("fivefinger-lr2"), formulation)["status"] == "infeasible"


@pytest.fixture(scope="module")
def logdet_reference():
    grasp = build("twodisk-soft")
    row = references.reference(grasp, "lmi-logdet")
    return grasp, row, _forces(grasp, row)


@settings(max_examples=20, deadline=None)
@given(st.integers(0, 2**32 - 1), st.floats(1e-6, 1e-2))
def test_the_log_det_bound_holds_at_perturbed_forces(logdet_reference, seed, size):
    """f(t) − f(t*) ≤ bound(t) for t = t* + a step in ker G (f* ≤ f(t*))."""
    grasp, row, t_star = logdet_reference
    Z = kernel_basis(grasp)
    t = t_star + size * Z @ np.random.default_rng(seed).standard_normal(Z.shape[1])
    value, gradient, hessian = references.log_det_terms(grasp, t)
    if not np.isfinite(value):
        return
    bound = convexity_bound(grasp, t, value, gradient, hessian)
    assert value - row["objective"] <= bound.bound * (1 + 1e-9) + 1e-12 * abs(value)


@settings(max_examples=25, deadline=None)
@given(st.sampled_from(["twodisk-soft", "fivefinger", "twodisk-w1"]),
       st.integers(0, 2**32 - 1))
def test_log_det_derivatives_match_finite_differences(name, seed):
    grasp, t = _interior(name)
    data = conic_constraints(grasp, margin=None)
    direction = np.random.default_rng(seed).standard_normal(len(t))
    h = 1e-6
    value, gradient, hessian = log_det_terms(data, t)
    assert value == log_det_cost(data, t)
    plus, minus = log_det_terms(data, t + h * direction), log_det_terms(data, t - h * direction)
    slope = (plus[0] - minus[0]) / (2 * h)
    assert abs(slope - gradient @ direction) <= 1e-5 * max(1.0, abs(slope))
    curvature = (plus[1] - minus[1]) / (2 * h)
    assert np.linalg.norm(curvature - hessian @ direction) <= \
        1e-4 * max(1.0, np.linalg.norm(hessian @ direction))


def test_a_run_judges_the_literatures_formulations_against_certified_references(tmp_path):
    """Through the real CLI: the run's reference units certify, the required Clarabel ids
    pass, and the summary counts the references."""
    from typer.testing import CliRunner

    from gfobench.benchmarks import metrics, store
    from gfobench.benchmarks.cli import app

    solvers = "minmax-normal:clarabel,total-normal:clarabel-direct,lmi-margin:clarabel"
    out = tmp_path / "run"
    result = CliRunner().invoke(app, ["run", "--suite", "objectives", "--solvers", solvers,
                                      "--instances", "twojaw-mu0.2-sf2", "--repeats", "1",
                                      "-j", "1", "--out", str(out)])
    assert result.exit_code == 0, result.output
    assert "references: 3 of 3 certified" in result.output
    references = store.read_table(out, "references")
    assert set(references["status"]) == {"certified"}
    table = metrics.agreement(store.read_table(out, "results"),
                              store.read_table(out, "forces"), references)
    summary = metrics.agreement_summary(table).set_index("solver")["result"]
    assert summary.to_dict() == {"lmi-margin:clarabel": "measured",
                                 "minmax-normal:clarabel": "pass",
                                 "total-normal:clarabel-direct": "pass"}
