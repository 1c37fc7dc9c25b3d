"""``barrier:ipopt`` and ``margin:ipopt``, tested one by one.

The CasADi σ against :mod:`gfobench.problems.sigma`, the start point, the accuracy settings,
warm starts, caching, certificates and statuses. (Their agreement with the other
interior-point solvers is in test_conic_solvers.py.)"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from model_helpers import grasps

from gfobench.problems import instances
from gfobench.problems.check import check
from gfobench.problems.evaluate import constraint_values
from gfobench.solvers import get, ipopt


def _interior_point(g, rng):
    """Forces with p ≠ 0 (away from the kink of ‖p‖) and random torsions."""
    t = rng.normal(size=g.size) * 3.0
    for i in range(g.n_contacts):
        c = int(g.offsets[i])
        if g.models[i] != 2:
            t[c : c + 3] += 2.0 * g.normals[i]
    return t


@settings(max_examples=25)
@given(grasps(min_contacts=1, max_contacts=6), st.integers(0, 2**32 - 1))
def test_casadi_sigma_matches_the_sigma_module(g, seed):
    t = _interior_point(g, np.random.default_rng(seed))
    sym = ca.SX.sym("t", g.size)
    expression, index = ipopt.sigma_casadi(g, sym)
    values = np.asarray(ca.Function("sigma", [sym], [expression])(t)).ravel()
    expected = constraint_values(g, t)
    np.testing.assert_allclose(values, expected[index[:, 0], index[:, 1]], rtol=1e-12,
                               atol=1e-12)
    assert np.all(np.isnan(np.delete(expected.ravel(), index[:, 0] * 3 + index[:, 1])))


@pytest.mark.parametrize("name", instances.builtin_names())
def test_squeeze_start_balances_the_wrench_with_nonzero_forces(name):
    g = instances.build(name)
    t = ipopt.squeeze_start(g)
    eq = g.equilibrium
    assert np.linalg.norm(eq.Gr @ t + eq.wr) <= 1e-12
    for i, x in enumerate(g.components(t)):
        if g.models[i] != 2:
            assert np.linalg.norm(x[:3]) > 0.1


def test_high_settings_set_exact_bounds_and_passes_the_checker_at_1e_10():
    g = instances.build("nosecone")
    for sid in ("barrier:ipopt", "margin:ipopt"):
        result = get(sid).solve(g, "high")
        assert result.status == "optimal", result.info
        assert result.info["backend_options"]["bound_relax_factor"] == 0.0
        assert check(g, result.forces, tol="high").passed


def test_warm_start_reaches_the_same_optimum_in_no_more_iterations():
    g = instances.build("nosecone")
    solver = get("barrier:ipopt")
    cold = solver.solve(g)
    warm = solver.solve(g, warm_start=cold)
    assert warm.status == cold.status == "optimal"
    assert warm.info["model_built"] is False
    assert check(g, warm.forces).barrier_cost == pytest.approx(
        check(g, cold.forces).barrier_cost, rel=1e-9)
    assert warm.iterations <= cold.iterations


def scaled_forces(grasp, factor: float):
    """``grasp`` with its force limits and wrench ``factor`` times larger (the same grasp
    in another force unit: forces, margins ×factor, V ÷factor²)."""
    fields = {name: getattr(grasp, name) for name in ("positions", "normals", "mu",
                                                      "weights", "torsion", "reference_point")}
    return type(grasp)(name=grasp.name, models=grasp.models, fmin=grasp.fmin * factor,
                       fmax=grasp.fmax * factor, external_wrench=grasp.external_wrench * factor,
                       **fields)


@pytest.mark.parametrize("factor", [1e4, 1e-8])
def test_the_nlps_are_posed_in_the_grasps_force_unit(factor):
    """Ipopt's tolerances are absolute: in newtons, twodisk-w1 at 10⁴ times its forces
    (V_0 ≈ 1e-8) ended 'Solve_Succeeded' percents above the optimum, and at 1e-8 times
    (10 nN limits) the margin was declared negative. Posed in F = min fmin, both answer
    as for the grasp in its own unit."""
    base = instances.build("twodisk-w1")
    grasp = scaled_forces(base, factor)
    barrier, margin = get("barrier:ipopt").solve(grasp), get("margin:ipopt").solve(grasp)
    assert barrier.status == margin.status == "optimal"
    reference = get("barrier:newton").solve(base).objective
    assert barrier.objective * factor**2 == pytest.approx(reference, rel=1e-6)
    assert check(grasp, barrier.forces).passed and check(grasp, margin.forces).passed
    s_star = get("margin:clarabel-direct").solve(base).objective
    assert margin.objective / factor == pytest.approx(s_star, rel=1e-6)


def test_a_new_wrench_reuses_the_nlpsol():
    solver = get("margin:ipopt")
    first = solver.solve(instances.build("twodisk-rest"))
    second = solver.solve(instances.build("twodisk-w2"))
    assert first.info["model_built"] and not second.info["model_built"]
    assert second.objective == pytest.approx(
        get("margin:clarabel-direct").solve(instances.build("twodisk-w2")).objective, abs=1e-6)


def test_margin_multipliers_are_an_accepted_certificate():
    g = instances.twodisk("heavy", (0.0, 0.0, -30.0, 0.0, 0.0, 0.0))
    result = get("margin:ipopt").solve(g)
    assert result.status == "infeasible" and result.objective < 0
    report = check(g, None, result.certificate)
    assert report.certificate_verified
    assert report.certificate_bound == pytest.approx(-result.objective, rel=1e-5)


@pytest.mark.parametrize("wrench", [(0.0, 0.0, -30.0, 0.0, 0.0, 0.0),
                                    (0.0, 0.0, 0.0, 0.0, 0.0, 1.0)])
def test_barrier_detects_an_infeasible_load(wrench):
    result = get("barrier:ipopt").solve(instances.twodisk("infeasible", wrench))
    assert result.status == "infeasible", result.info
    assert result.info["raw_status"] == "Infeasible_Problem_Detected"
    assert result.forces is None and result.objective is None


@pytest.mark.parametrize("solver_id", ["barrier:ipopt", "margin:ipopt"])
def test_a_tiny_time_limit_gives_timeout(solver_id):
    g = instances.build("sphere-n64-s0")
    result = get(solver_id).solve(g, time_limit=1e-9)
    assert result.status == "timeout", result.info
    assert result.info["raw_status"].startswith("Maximum_")


def test_a_backend_that_raises_gives_failed(monkeypatch):
    def boom(*args, **kwargs):
        raise RuntimeError("nlpsol exploded")

    monkeypatch.setattr(ipopt.ca, "nlpsol", boom)
    result = get("barrier:ipopt").solve(instances.build("fivefinger"))
    assert result.status == "failed"
    assert "nlpsol exploded" in result.info["message"]

