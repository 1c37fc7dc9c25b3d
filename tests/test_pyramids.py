"""The linearized-cone solvers: pyramid rows, ``pyramid-lp:*`` and ``pyramid-qp:*``."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from model_helpers import random_grasp

from gfobench.problems import Contact, Grasp, instances
from gfobench.problems.check import check
from gfobench.problems.evaluate import constraint_values
from gfobench.solvers import get, pyramid_qp
from gfobench.solvers.pyramid import FACETS, FRICTION, VARIANTS, pyramid_rows

LP_IDS = ("pyramid-lp:highs", "pyramid-lp:clarabel")
QP_BACKENDS = ("osqp", "proxqp", "piqp", "daqp", "quadprog", "clarabel", "highs")
QP_IDS = tuple(f"pyramid-qp:{b}" for b in QP_BACKENDS)
#: status-losing backends, classified by the HiGHS margin LP
CLASSIFIED = ("daqp", "quadprog", "highs")


def mixed_grasp() -> Grasp:
    """A ball of radius 4 cm held by the five fingers of ``fivefinger`` plus two
    frictionless contacts at its poles: the pyramids' frictionless rows at work."""
    base = instances.build("fivefinger")
    poles = [
        Contact(position=(0.0, 0.0, 0.04 * s), normal=(0.0, 0.0, -s), model="frictionless",
                mu=None, fmin=0.5, fmax=20.0, weights=(1.0, 1.0))
        for s in (1.0, -1.0)
    ]
    return Grasp.from_contacts(
        "fivefinger-poles", list(base.contacts) + poles,
        external_wrench=tuple(base.external_wrench),
    )


def pyramid_instances() -> list[Grasp]:
    """Every built-in instance whose contacts are hard or frictionless, and the mixed one."""
    grasps = [instances.build(name) for name in instances.builtin_names()]
    return [g for g in grasps if g.model_names <= {"hard", "frictionless"}] + [mixed_grasp()]


INSTANCES = pyramid_instances()


def overloaded(grasp: Grasp, factor: float = 20.0) -> Grasp:
    """``grasp`` under ``factor`` times a unit downward load: infeasible for every cone."""
    return grasp.with_wrench(np.array([0.0, 0.0, -factor * float(np.sum(grasp.fmax)), 0, 0, 0]),
                             name=grasp.name + "-overloaded")


# -- the rows ---------------------------------------------------------------------------


@st.composite
def contact_points(draw):
    """A one-contact hard grasp and forces p (k, 3) away from 0, inside and outside the
    friction cone."""
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    grasp = random_grasp(rng, ["hard"])
    n, mu = grasp.normals[0], float(grasp.mu[0])
    p = rng.normal(size=(64, 3)) * rng.uniform(0.5, 30.0, (64, 1))
    # half of them inside every inscribed pyramid (m ≥ 4): |p_t| < μ cos(π/4) pₙ
    tangent = p[:32] - np.outer(p[:32] @ n, n)
    tangent /= np.linalg.norm(tangent, axis=1, keepdims=True)
    pn = rng.uniform(0.5, 20.0, (32, 1))
    p[:32] = pn * (n + mu * np.cos(np.pi / 4) * rng.uniform(0, 0.999, (32, 1)) * tangent)
    return grasp, p


def row_values(grasp: Grasp, rows, p: np.ndarray) -> np.ndarray:
    """max over each σ_ij's rows of σ̃_r at forces p (k, 3) of a one-contact grasp: (k, 3)."""
    values = (rows.C @ p.T).T + rows.g
    out = np.full((p.shape[0], 3), -np.inf)
    for j in range(3):
        mine = rows.constraint == j
        out[:, j] = values[:, mine].max(axis=1)
    return out


@given(contact_points(), st.sampled_from(FACETS))
@settings(max_examples=40)
def test_outer_rows_are_below_sigma_everywhere(case, facets):
    grasp, p = case
    rows = pyramid_rows(grasp, "outer", facets)
    exact = np.array([constraint_values(grasp, x)[0] for x in p])
    assert np.all(row_values(grasp, rows, p) <= exact + 1e-9 * (1 + np.abs(exact)))


@given(contact_points(), st.sampled_from(FACETS))
@settings(max_examples=40)
def test_inner_rows_are_above_sigma_inside_the_inner_pyramid(case, facets):
    grasp, p = case
    rows = pyramid_rows(grasp, "inner", facets)
    linear = row_values(grasp, rows, p)
    inside = linear[:, FRICTION] <= 0.0
    exact = np.array([constraint_values(grasp, x)[0] for x in p[inside]])
    assert inside[:32].all()
    assert np.all(linear[inside] >= exact - 1e-9 * (1 + np.abs(exact)))


def test_rows_are_exact_on_the_axis_and_build_every_model():
    grasp = mixed_grasp()
    for variant in VARIANTS:
        rows = pyramid_rows(grasp, variant, 8)
        assert set(rows.contact) == set(range(grasp.n_contacts))
        assert rows.C.shape[1] == grasp.size
        # frictionless contacts have no friction rows
        assert not np.any((rows.constraint == FRICTION) & np.isin(rows.contact, [5, 6]))
    single = Grasp.from_contacts("one", [grasp.contacts[0]])
    p = 7.0 * np.asarray(single.normals[0])[None, :]
    for variant in VARIANTS:
        linear = row_values(single, pyramid_rows(single, variant, 4), p)
        assert linear == pytest.approx(constraint_values(single, p[0]), abs=1e-12)


def test_rows_refuse_soft_contacts_and_bad_options():
    with pytest.raises(ValueError, match="hard and frictionless"):
        pyramid_rows(instances.build("twodisk-soft"))
    with pytest.raises(ValueError, match="facets"):
        pyramid_rows(instances.build("twodisk-rest"), facets=6)
    with pytest.raises(ValueError, match="variant"):
        get("pyramid-lp:highs", variant="middle")
    with pytest.raises(ValueError, match="facets"):
        get("pyramid-qp:osqp", facets=3)


# -- pyramid-lp -------------------------------------------------------------------------


@pytest.mark.parametrize("grasp", INSTANCES, ids=lambda g: g.name)
def test_lp_sandwiches_the_exact_margin_and_refines_with_facets(grasp):
    exact = get("margin:clarabel-direct").solve(grasp).objective
    for solver_id in LP_IDS:
        inner = [get(solver_id, facets=m).solve(grasp).objective for m in FACETS]
        outer = [get(solver_id, variant="outer", facets=m).solve(grasp).objective
                 for m in FACETS]
        tol = 1e-6 * max(1.0, abs(exact))
        assert np.all(np.diff(inner) >= -tol) and np.all(np.diff(outer) <= tol)
        assert outer[-1] >= exact - tol
        if inner[0] > 0:  # an inner optimum is exactly feasible with at least its margin
            assert inner[-1] <= exact + tol


@pytest.mark.parametrize("variant", VARIANTS)
@pytest.mark.parametrize("grasp", INSTANCES + [overloaded(g) for g in INSTANCES],
                         ids=lambda g: g.name)
def test_lp_backends_agree_and_the_checker_accepts(grasp, variant):
    results = [get(solver_id, variant=variant).solve(grasp) for solver_id in LP_IDS]
    assert {r.status for r in results} <= {"optimal", "infeasible"}
    assert len({r.status for r in results}) == 1
    s = [r.objective for r in results]
    assert s[0] == pytest.approx(s[1], rel=1e-6, abs=1e-7)
    for r in results:
        report = check(grasp, r.forces, r.certificate)
        if r.status == "optimal" and variant == "inner":
            assert report.passed and report.min_margin >= r.objective * (1 - 1e-6)
        if r.status == "infeasible" and variant == "outer":
            assert report.certificate_verified
            assert report.certificate_bound == pytest.approx(-r.objective, rel=1e-5)
        if r.status == "infeasible" and variant == "inner":
            assert r.certificate is None


def test_lp_wrench_outside_range_has_a_verified_certificate():
    # the two-disk grasp cannot resist a torque about the line through its contacts
    grasp = instances.build("twodisk-rest").with_wrench(np.array([0, 0, 0, 0.1, 0, 0.0]))
    for solver_id in LP_IDS + QP_IDS:
        r = get(solver_id).solve(grasp)
        assert r.status == "infeasible" and r.objective is None
        assert check(grasp, None, r.certificate).certificate_verified


def test_lp_warm_start_reuses_the_highs_basis():
    grasp = instances.build("sphere-n32-s1")
    solver = get("pyramid-lp:highs")
    cold = solver.solve(grasp)
    moved = grasp.with_wrench(0.5 * grasp.external_wrench)
    warm = solver.solve(moved, warm_start=cold)
    fresh = get("pyramid-lp:highs").solve(moved)
    assert warm.info["warm"] and not cold.info["warm"]
    assert warm.objective == pytest.approx(fresh.objective, rel=1e-9)
    again = solver.solve(moved, warm_start=warm)
    assert again.iterations == 0 and again.objective == pytest.approx(fresh.objective)


# -- pyramid-qp -------------------------------------------------------------------------


@pytest.mark.parametrize("grasp", INSTANCES, ids=lambda g: g.name)
def test_qp_backends_agree_and_pass_the_checker(grasp):
    objectives = []
    for solver_id in QP_IDS:
        r = get(solver_id).solve(grasp, settings="default")
        assert r.status == "optimal", (solver_id, r.info)
        assert check(grasp, r.forces, tol="default").passed, solver_id
        assert r.objective == pytest.approx(0.5 * float(r.forces @ r.forces))
        objectives.append(r.objective)
    assert max(objectives) - min(objectives) <= 1e-5 * max(objectives)


def test_qp_optimum_is_unique_and_matches_the_kkt_point():
    # the least-norm forces on the inner pyramids: every backend lands on the same t
    grasp = instances.build("fivefinger")
    forces = np.array([get(solver_id).solve(grasp).forces for solver_id in QP_IDS])
    assert np.max(np.abs(forces - forces[4])) <= 1e-3  # quadprog: exact active set


def qp_statuses(grasp: Grasp, facets: int = 8) -> dict[str, str]:
    return {b: get(f"pyramid-qp:{b}", facets=facets).solve(grasp).status for b in QP_BACKENDS}


def test_qp_infeasible_pyramids_are_infeasible_for_every_backend():
    # exactly infeasible: every backend says so, whether by its own status or classified
    for grasp in (overloaded(instances.build("fivefinger")), overloaded(mixed_grasp())):
        assert set(qp_statuses(grasp).values()) == {"infeasible"}


def test_qp_infeasible_pyramids_of_a_feasible_grasp():
    # fivefinger lifted at 99 % of its largest load: exactly feasible, but the inscribed
    # 4-facet pyramids lose too much of each cone: "infeasible" about the pyramids only
    from gfobench.problems.load_ratio import member

    grasp = member("fivefinger-lr0.99").grasp
    assert get("margin:clarabel-direct").solve(grasp).status == "optimal"
    assert get("pyramid-lp:highs", facets=4).solve(grasp).status == "infeasible"
    assert set(qp_statuses(grasp, facets=4).values()) == {"infeasible"}


@pytest.mark.parametrize("backend", CLASSIFIED)
def test_qp_not_found_on_feasible_pyramids_is_failed(backend, monkeypatch):
    import qpsolvers

    real = qpsolvers.solve_problem

    def lose(problem, solver, **kwargs):
        solution = real(problem, solver=solver, **kwargs)
        solution.found = False
        return solution

    monkeypatch.setattr(qpsolvers, "solve_problem", lose)
    r = get(f"pyramid-qp:{backend}").solve(instances.build("fivefinger"))
    assert r.status == "failed"
    assert r.info["classifier_margin"] > 0


def test_qp_backend_exception_is_a_failed_result(monkeypatch):
    import qpsolvers

    def broken(problem, solver, **kwargs):
        raise RuntimeError("backend exploded")

    monkeypatch.setattr(qpsolvers, "solve_problem", broken)
    r = get("pyramid-qp:osqp").solve(instances.build("fivefinger"))
    assert r.status == "failed" and "backend exploded" in r.info["message"]


@pytest.mark.parametrize("solver_id", ["pyramid-lp:highs", "pyramid-lp:clarabel",
                                       "pyramid-qp:osqp", "pyramid-qp:daqp",
                                       "pyramid-qp:highs"])
def test_time_limit_gives_timeout(solver_id):
    # nothing solves a 128-contact grasp in a nanosecond: the backend's own limit or the
    # clock afterwards makes it a timeout
    r = get(solver_id).solve(instances.build("sphere-n128-s0"), time_limit=1e-9)
    assert r.status == "timeout", r.info


def test_qp_warm_start_reaches_the_backends_that_take_it():
    grasp = instances.build("sphere-n16-s2")
    for backend in QP_BACKENDS:
        solver = get(f"pyramid-qp:{backend}")
        cold = solver.solve(grasp)
        warm = solver.solve(grasp, warm_start=cold)
        assert warm.info["warm"] == (backend in pyramid_qp.WARM)
        assert warm.objective == pytest.approx(cold.objective, rel=1e-5)


def test_registry_lists_every_pyramid_solver_with_its_models():
    for solver_id in LP_IDS + QP_IDS:
        solver = get(solver_id)
        assert solver.id == solver_id
        assert type(solver).backend_version(backend=solver.backend) is not None
        assert solver.models == frozenset({"hard", "frictionless"})
        assert not solver.supports(instances.build("twodisk-soft"))


# -- through the command line -----------------------------------------------------------


def test_solve_command_prints_clean_json_lines_with_highs(tmp_path):
    # a fresh process: HiGHS prints its banner on stdout at its first construction
    import json
    import subprocess
    import sys
    from pathlib import Path

    from gfobench.problems import io

    files = []
    for grasp in (instances.build("fivefinger"), overloaded(instances.build("fivefinger"))):
        path = tmp_path / f"{grasp.name}.json"
        io.save(grasp, path)
        files.append(str(path))
    gfobench = Path(sys.executable).parent / "gfobench"
    out = subprocess.run([str(gfobench), "solve", *files, "--solver", "pyramid-qp:highs",
                          "--json"], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    records = [json.loads(line) for line in out.stdout.splitlines()]
    assert [r["status"] for r in records] == ["optimal", "infeasible"]
    assert records[0]["solver"] == "pyramid-qp:highs" and len(records[0]["forces"]) == 5
