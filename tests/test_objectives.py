"""The literature's formulations (``gfobench.solvers.objectives``): published optima,
independent checks of each optimum, the LMI margin against the SOCP margin, the log-det
barrier against V_0, statuses and certificates, and their registration."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from gfobench.benchmarks.cli import app
from gfobench.problems import Grasp, instances
from gfobench.problems.check import check
from gfobench.problems.conic import conic_constraints
from gfobench.problems.evaluate import barrier_cost
from gfobench.solvers import get
from gfobench.solvers.objectives import OBJECTIVES, log_det_cost, normal_forces
from gfobench.solvers.registry import REGISTRY

#: Vanderbei's AMPL model ``grasp`` (PrincetonLib), best known objective
VANDERBEI_OPTIMUM = 0.49109288
NEW_IDS = [i for i in REGISTRY if i.split(":")[0] in OBJECTIVES]


def _with_contacts(grasp: Grasp, name: str, **changes) -> Grasp:
    contacts = [replace(c, **changes) for c in grasp.contacts]
    return Grasp.from_contacts(name, contacts, grasp.reference_point, grasp.external_wrench)


@pytest.mark.parametrize("solver", ["minmax-normal:clarabel", "minmax-normal:ecos",
                                    "minmax-normal:clarabel-direct"])
def test_minmax_normal_matches_vanderbei(solver):
    grasp = instances.build("nosecone-vanderbei")
    result = get(solver).solve(grasp)
    assert result.status == "optimal"
    assert abs(result.objective - VANDERBEI_OPTIMUM) <= 1e-6 * VANDERBEI_OPTIMUM
    # the built-in's own fmin 0.01 N is another problem with another optimum
    own = get(solver).solve(instances.build("nosecone"))
    assert own.objective == pytest.approx(0.4950, abs=1e-4)


def test_vanderbei_optimum_is_max_normal_force_of_checked_forces():
    grasp = instances.build("nosecone-vanderbei")
    result = get("minmax-normal:clarabel-direct").solve(grasp)
    assert check(grasp, result.forces).passed
    assert np.max(normal_forces(grasp, result.forces)) == pytest.approx(result.objective)
    assert np.max(np.linalg.norm(result.forces.reshape(5, 3), axis=1)) < 0.52  # fmax free


def _bisect_fmax(grasp: Grasp, lo: float, hi: float, rtol: float = 1e-9) -> float:
    """The least fmax (same on every contact) whose margin problem has s* ≥ 0."""
    margin = get("margin:clarabel")
    while hi - lo > rtol * hi:
        mid = 0.5 * (lo + hi)
        s = margin.solve(_with_contacts(grasp, "bisect", fmax=mid)).objective
        lo, hi = (lo, mid) if s >= 0 else (mid, hi)
    return 0.5 * (lo + hi)


@pytest.mark.parametrize("name", ["nosecone-vanderbei", "fivefinger"])
def test_minmax_force_agrees_with_bisection_of_fmax(name):
    grasp = instances.build(name)
    least = _bisect_fmax(grasp, float(np.max(grasp.fmin)), float(np.min(grasp.fmax)))
    for solver in ("minmax-force:clarabel", "minmax-force:clarabel-direct"):
        assert get(solver).solve(grasp).objective == pytest.approx(least, rel=1e-6)


@pytest.mark.parametrize(("mu", "safety"), instances.TWOJAW)
def test_total_normal_is_the_vendors_rule(mu, safety):
    grasp = instances.build(instances.twojaw_name(mu, safety))
    rule = instances.TWOJAW_MASS * instances.GRAVITY * safety / mu
    for solver in ("total-normal:clarabel", "total-normal:clarabel-direct"):
        result = get(solver).solve(grasp)
        assert result.status == "optimal" and check(grasp, result.forces).passed
        assert result.objective == pytest.approx(rule, rel=1e-6)


def _soft(grasp: Grasp) -> Grasp:
    return _with_contacts(grasp, f"{grasp.name}-soft", model="soft", torsion_coefficient=0.01)


def _margin_instances() -> list[Grasp]:
    names = [*instances.builtin_names(), "twojaw-mu0.2-sf2", "sphere-n4-s1", "box-n4-s1",
             "box-n8-s2", "cylinder-n8-s3"]
    grasps = [instances.build(name) for name in names]
    return grasps + [_soft(instances.build(n)) for n in ("fivefinger", "sphere-n4-s1")]


@pytest.mark.parametrize("grasp", _margin_instances(), ids=lambda g: g.name)
def test_lmi_margin_measures_the_socp_margin(grasp):
    socp = get("margin:clarabel").solve(grasp)
    lmi = get("lmi-margin:clarabel").solve(grasp)
    assert lmi.status == socp.status
    # the suite's agreement gap: |x − x_ref| / max(|x_ref|, 1)
    assert abs(lmi.objective - socp.objective) <= 1e-6 * max(abs(socp.objective), 1.0)
    if lmi.status == "optimal":
        assert check(grasp, lmi.forces).passed


def test_lmi_logdet_is_another_cost_than_v0():
    grasp = instances.build("twodisk-w1")
    logdet = get("lmi-logdet:clarabel").solve(grasp)
    barrier = get("barrier:clarabel-direct").solve(grasp)
    assert logdet.status == barrier.status == "optimal"
    assert check(grasp, logdet.forces).passed
    data = conic_constraints(grasp, margin=None)
    # each optimum is strictly worse in the other's cost: two costs, two optima
    assert log_det_cost(data, barrier.forces) > logdet.objective + 1e-3
    assert barrier_cost(grasp, logdet.forces, 0.0)[0] > barrier.objective * (1 + 1e-3)


@pytest.mark.parametrize("solver", [i for i in NEW_IDS if not i.endswith(":scs")
                                    and i.split(":")[0] != "pyramid-normal"])
def test_infeasible_load_is_certified(solver):
    grasp = instances.build("fivefinger-lr2")
    result = get(solver).solve(grasp)
    assert result.status == "infeasible"
    assert check(grasp, None, result.certificate).certificate_verified


def test_a_failed_log_det_solve_is_decided_by_the_margin_problem():
    """Clarabel ends the log-det cost of an infeasible load AlmostPrimalInfeasible; the
    margin problem decides it (and on a feasible load nothing changes)."""
    result = get("lmi-logdet:clarabel").solve(instances.build("fivefinger-lr2"))
    assert result.info["raw_status"] == "AlmostPrimalInfeasible"
    assert result.status == "infeasible" and result.info["decided_by_margin"]
    assert result.solve_time_s >= result.info["certificate_time_s"]
    feasible = get("lmi-logdet:clarabel").solve(instances.build("twodisk-w1"))
    assert feasible.status == "optimal" and "decided_by_margin" not in feasible.info


def test_bound_rows_hold_tau_above_every_contact():
    grasp = instances.build("fivefinger")
    t = get("barrier:clarabel-direct").solve(grasp).forces
    for bound, values in (("normal", normal_forces(grasp, t)),
                          ("force", np.linalg.norm(t.reshape(5, 3), axis=1))):
        data = conic_constraints(grasp, margin=None, bound=bound)
        for tau, ok in ((values.max(), True), (values.max() * (1 - 1e-6), False)):
            z = data.b - data.A @ np.r_[t, tau]
            row, inside = data.eq_rows, True
            for kind, dim in data.cones[1:]:
                block = z[row : row + dim]
                inside &= bool(np.all(block >= -1e-12) if kind == "nonneg"
                               else block[0] >= np.linalg.norm(block[1:]) - 1e-12)
                row += dim
            assert inside is ok


def test_every_new_id_is_listed():
    out = CliRunner().invoke(app, ["solvers", "--json"])
    assert out.exit_code == 0
    listed = {row["id"] for row in json.loads(out.stdout)}
    assert set(NEW_IDS) <= listed
    assert len(NEW_IDS) == 4 * 4 + 2 * 2 + 1


@pytest.mark.parametrize("name", ["fivefinger", "twojaw-mu0.1-sf2", "sphere-n8-s1"])
def test_pyramid_normal_bounds_total_normal_from_above(name):
    grasp = instances.build(name)
    exact = get("total-normal:clarabel-direct").solve(grasp).objective
    lp = get("pyramid-normal:highs").solve(grasp)
    assert lp.status == "optimal" and check(grasp, lp.forces).passed  # inner: exact-feasible
    # the inscribed 8-facet pyramid holds the cone of friction μ cos(π/8)
    assert exact * (1 - 1e-6) <= lp.objective <= exact / np.cos(np.pi / 8) * (1 + 1e-6)
    infeasible = get("pyramid-normal:highs").solve(instances.build("fivefinger-lr2"))
    assert infeasible.status == "infeasible" and infeasible.certificate is None


def test_only_the_objectives_section_runs_the_new_formulations():
    from gfobench.benchmarks import plan as planning
    from gfobench.benchmarks import suites

    default = suites.SUITES["default"]
    section = next(s for s in default.sections if s.name == "objectives")
    assert set(suites.instance_names(section)) <= set(suites.OBJECTIVE_INSTANCES)
    suite = suites.Suite("t", "test", (
        suites.SuiteSection("agreement", ("twodisk-soft",)), section))
    units = [u for u in planning.plan(suite, planning.Request("t"), "r").units
             if u.kind == "solve"]
    by_section: dict[str, set[str]] = {}
    for unit in units:
        for name in unit.meta["sections"].split(";"):
            by_section.setdefault(name, set()).add(unit.meta["formulation"])
    twodisk = {u.meta["formulation"] for u in units if u.meta["instance"] == "twodisk-soft"}
    assert set(OBJECTIVES) <= by_section["objectives"]
    # the soft instance is in both sections (the pyramids take no soft contact)
    assert twodisk == set(OBJECTIVES) - {"pyramid-normal"} | {"barrier", "margin"}
    others = {u.meta["formulation"] for u in units if u.meta["instance"] != "twodisk-soft"}
    assert others == set(OBJECTIVES)


def test_published_table_sets_each_figure_beside_the_runs_answers():
    import pandas as pd

    from gfobench.benchmarks import published

    rows = pd.DataFrame([
        {"instance": "nosecone-vanderbei", "solver": "minmax-normal:clarabel",
         "formulation": "minmax-normal", "settings": "default", "status": "optimal",
         "objective": 0.491092816, "check_passed": True, "repeat": 0, "warm": False},
        {"instance": "nosecone-vanderbei", "solver": "minmax-normal:scs",
         "formulation": "minmax-normal", "settings": "default", "status": "optimal",
         "objective": 0.4911, "check_passed": True, "repeat": 0, "warm": False},
    ])
    table = published.published_table(rows)
    nose = table[table["instance"] == "nosecone-vanderbei"].set_index("solver")
    assert nose.loc["minmax-normal:clarabel", "matches"]
    assert not nose.loc["minmax-normal:scs", "matches"]  # shown, matching or not
    assert "Vanderbei" in nose.iloc[0]["source"]
    vendor = table[table["formulation"] == "total-normal"]
    assert len(vendor) == 4 and set(vendor["status"]) == {"not in this run"}
    assert sorted(vendor["published"]) == pytest.approx(
        sorted(9.81 * s / mu for mu, s in instances.TWOJAW))


def test_analyze_direction_sizes_a_two_jaw_grip():
    runner = CliRunner()
    out = runner.invoke(app, ["analyze", "twojaw-mu0.2-sf1", "--direction", "0,0,-2",
                              "--json"])
    assert out.exit_code == 0
    sizing = json.loads(out.stdout)["sizing"]
    assert sizing["direction"] == [0.0, 0.0, -1.0, 0.0, 0.0, 0.0]
    # each jaw at ‖p‖ = fmax = 1000 N carries μ n = μ fmax / √(1 + μ²) upwards
    assert sizing["max_load"] == pytest.approx(2 * 0.2 * 1000 / np.sqrt(1.04), rel=1e-6)
    assert sizing["total_normal_force"] == pytest.approx(9.81 / 0.2, rel=1e-6)
    assert sizing["max_normal_force"] == pytest.approx(9.81 / 0.4, rel=1e-6)
    text = runner.invoke(app, ["analyze", "twojaw-mu0.2-sf1", "--direction", "1,0,0"])
    assert "largest load along" in text.stdout and text.exit_code == 0
    for bad in ("0,0", "0,0,x", "0,0,0"):
        refused = runner.invoke(app, ["analyze", "twodisk-rest", "--direction", bad])
        assert refused.exit_code == 2 and "--direction" in refused.output
        assert "Traceback" not in refused.output


@settings(max_examples=60)
@given(st.integers(2, 5), st.floats(0.1, 10.0),
       st.lists(st.floats(-10.0, 10.0), min_size=4, max_size=4))
def test_arrow_matrix_is_the_cone_and_its_log_det(dim, h, tail):
    from gfobench.solvers.cvxpy_lmi import arrow_map

    v = np.asarray(tail[: dim - 1])
    M = (arrow_map(dim) @ np.r_[h, v]).reshape(dim, dim, order="F")
    assert np.allclose(M, M.T)
    expected = np.eye(dim) * h
    expected[0, 1:] = expected[1:, 0] = v
    assert np.allclose(M, expected)
    gap = h * h - float(v @ v)
    if abs(gap) > 1e-6 * h * h:  # away from the cone's boundary, where the sign is exact
        assert (np.linalg.eigvalsh(M).min() > 0) == (gap > 0)
    if gap > 1e-6 * h * h:
        sign, logdet = np.linalg.slogdet(M)
        assert sign == 1.0
        assert logdet == pytest.approx((dim - 2) * np.log(h) + np.log(gap), abs=1e-9)


def test_every_contact_model_in_one_grasp():
    """Hard, soft and frictionless contacts together: CVXPY and Clarabel's own API agree
    on each exact-cone optimum, and the LMI margin is the SOCP margin."""
    contacts = list(instances.build("fivefinger").contacts)
    contacts[0] = replace(contacts[0], model="frictionless", mu=None)
    contacts[1] = replace(contacts[1], model="soft", torsion_coefficient=0.01)
    base = instances.build("fivefinger")
    grasp = Grasp.from_contacts("mixed", contacts, base.reference_point, base.external_wrench)
    for formulation in ("minmax-normal", "minmax-force", "total-normal", "min-norm"):
        direct = get(f"{formulation}:clarabel-direct").solve(grasp)
        cvxpy = get(f"{formulation}:clarabel").solve(grasp)
        assert direct.status == cvxpy.status == "optimal"
        assert check(grasp, direct.forces).passed and check(grasp, cvxpy.forces).passed
        assert cvxpy.objective == pytest.approx(direct.objective, rel=1e-6)
    margin = get("margin:clarabel").solve(grasp).objective
    assert get("lmi-margin:clarabel").solve(grasp).objective == pytest.approx(margin, abs=1e-6)
