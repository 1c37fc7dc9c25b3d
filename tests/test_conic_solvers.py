"""The exact-cone solvers (CVXPY: Clarabel, ECOS, SCS; Clarabel's own API), the accuracy
table, and the agreement of every interior-point solver on the built-in instances.

Agreement (docs/model.md, "Ground truth"): ``barrier:clarabel``, ``barrier:clarabel-direct``,
``barrier:ipopt`` and ``barrier:newton`` (when it is installed) on V_0 within 1e-6 relative at
``default``;
``margin:clarabel``, ``margin:clarabel-direct`` and ``margin:ipopt`` on s* within 1e-6.
ECOS and SCS are run and their gaps printed, not required to agree.
"""

from __future__ import annotations

from functools import cache
from pathlib import Path
from types import SimpleNamespace

import cvxpy as cp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from model_helpers import grasps

from gfobench.problems import Grasp, instances
from gfobench.problems.check import SETTINGS_TOL, CheckReport, check
from gfobench.solvers import (
    STATUSES,
    Result,
    backend_settings,
    clarabel_direct,
    common,
    cvxpy_socp,
    get,
)
from gfobench.solvers.registry import installed

BUILTINS = instances.builtin_names()
CVXPY_IDS = [f"{f}:{b}" for f in ("barrier", "margin") for b in ("clarabel", "ecos", "scs")]
DIRECT_IDS = ["barrier:clarabel-direct", "margin:clarabel-direct"]
OWN_IDS = CVXPY_IDS + DIRECT_IDS + ["barrier:ipopt", "margin:ipopt"]
EXACT_BARRIER = ["barrier:clarabel", "barrier:clarabel-direct", "barrier:ipopt"] + (
    ["barrier:newton"] if installed("barrier:newton") else []
)
EXACT_MARGIN = ["margin:clarabel", "margin:clarabel-direct", "margin:ipopt"]
FIRST_ORDER = ["barrier:ecos", "barrier:scs", "margin:ecos", "margin:scs"]

#: infeasible two-disk loads: a weight of 30 N (beyond friction with fmax = 10 N) and a
#: 1 N·m torque about z (tangential forces beyond friction); and a torque about the
#: contact line, outside range(G) (rank G = 5)
INFEASIBLE = {
    "twodisk-heavy": (0.0, 0.0, -30.0, 0.0, 0.0, 0.0),
    "twodisk-twist": (0.0, 0.0, 0.0, 0.0, 0.0, 1.0),
}
OUTSIDE_RANGE = (0.0, 0.0, 0.0, 0.1, 0.0, 0.0)


@cache
def grasp(name: str) -> Grasp:
    """A built-in instance, or one of the infeasible two-disk loads."""
    if name in INFEASIBLE:
        return instances.twodisk(name, INFEASIBLE[name])
    if name == "twodisk-outside":
        return instances.twodisk(name, OUTSIDE_RANGE)
    return instances.build(name)


@cache
def solver(solver_id: str):
    """One solver instance per id for the whole module (its model cache is shared)."""
    return get(solver_id)


@cache
def solved(solver_id: str, name: str, level: str = "default") -> tuple[Result, CheckReport]:
    """The result of ``solver_id`` on instance ``name`` and the checker's report."""
    g = grasp(name)
    result = solver(solver_id).solve(g, level)
    return result, check(g, result.forces, result.certificate, tol=level)


# -- settings --------------------------------------------------------------------------
def test_settings_map_the_three_tolerances_onto_every_backend():
    """Each backend is asked for the level's backend tolerance (a tenth of the judged
    objective tolerance); absolute duality-gap tolerances are that times ABS_GAP_FACTOR."""
    absolute = {("clarabel", "tol_gap_abs"), ("ecos", "abstol"),
                ("proxqp", "eps_duality_gap_abs"), ("piqp", "eps_duality_gap_abs")}
    for backend, table in backend_settings.TOLERANCES.items():
        for level in SETTINGS_TOL:
            tol = backend_settings.BACKEND_TOL[level]
            options = backend_settings.tolerances(backend, level)
            assert set(options) == set(table)
            for name, value in options.items():
                if (backend, name) in absolute:
                    assert value == pytest.approx(tol * backend_settings.ABS_GAP_FACTOR)
                elif name != "bound_relax_factor":
                    assert value == tol, (backend, level, name)
    assert backend_settings.tolerances("ipopt", "high")["bound_relax_factor"] == 0.0
    assert backend_settings.tolerances("ipopt", "default")["bound_relax_factor"] == 1e-8
    assert backend_settings.tolerances("quadprog", "high") == {}


def test_the_docs_print_the_accuracy_table():
    text = (Path(__file__).parents[1] / "docs" / "solvers.md").read_text()
    for backend, table in backend_settings.TOLERANCES.items():
        for name, values in table.items():
            row = f"| {backend} | `{name}` | " + " | ".join(f"{v:g}" for v in values) + " |"
            assert row in text, row
    for backend, names in backend_settings.TIME_LIMIT_OPTIONS.items():
        assert f"| {backend} | " + ", ".join(f"`{n}`" for n in names) + " |" in text


def test_settings_refuse_unknown_names_and_map_time_limits():
    with pytest.raises(KeyError):
        backend_settings.tolerances("gurobi", "default")
    with pytest.raises(ValueError):
        backend_settings.tolerances("clarabel", "medium")
    assert backend_settings.time_limit_options("clarabel", 2) == {"time_limit": 2.0}
    assert backend_settings.time_limit_options("ipopt", 3.0) == {"max_cpu_time": 3.0,
                                                         "max_wall_time": 3.0}
    assert backend_settings.time_limit_options("ecos", 1.0) == {}
    assert backend_settings.time_limit_options("clarabel", None) == {}
    assert not backend_settings.has_time_limit("ecos") and backend_settings.has_time_limit("scs")


# -- every solver on every built-in ---------------------------------------------------
@pytest.mark.parametrize("solver_id", OWN_IDS)
def test_every_solver_runs_on_every_builtin_and_optimal_passes_the_checker(solver_id):
    for name in BUILTINS:
        result, report = solved(solver_id, name)
        assert result.status in STATUSES
        assert result.solver == solver_id and result.instance == name
        if result.status == "optimal":
            assert report.passed, (solver_id, name, report.equilibrium_residual,
                                   np.nanmax(report.sigma))
        if solver_id not in FIRST_ORDER:
            assert result.status == "optimal", (solver_id, name, result.info)
            assert result.setup_time_s >= 0 and result.solve_time_s > 0
            assert result.iterations > 0


@pytest.mark.parametrize("name", BUILTINS)
def test_barrier_solvers_agree_on_V0(name):
    values = {sid: solved(sid, name)[1].barrier_cost for sid in EXACT_BARRIER}
    low, high = min(values.values()), max(values.values())
    assert np.isfinite(high)
    assert high - low <= 1e-6 * low, values
    for sid in set(EXACT_BARRIER) - {"barrier:newton"}:
        result = solved(sid, name)[0]
        assert result.objective == pytest.approx(values[sid], rel=1e-12), sid
        assert result.info["backend_objective"] == pytest.approx(values[sid], rel=1e-5), sid


@pytest.mark.parametrize("name", BUILTINS)
def test_margin_solvers_agree_on_s_star(name):
    values = {sid: solved(sid, name)[0].objective for sid in EXACT_MARGIN}
    assert max(values.values()) - min(values.values()) <= 1e-6, values
    for sid in EXACT_MARGIN:
        assert solved(sid, name)[1].min_margin == pytest.approx(values[sid], abs=1e-6)


def test_nosecone_is_feasible_by_a_hair():
    s_star = solved("margin:clarabel-direct", "nosecone")[0].objective
    assert 0.0047 < s_star < 0.0049


def test_twodisk_rest_barrier_optimum_is_the_7_3807_newton_squeeze():
    result, _ = solved("barrier:clarabel-direct", "twodisk-rest")
    p1, p2 = np.asarray(result.forces).reshape(2, 3)
    assert p1 @ np.array([1.0, 0, 0]) == pytest.approx(7.3807, abs=1e-4)
    assert p2 @ np.array([-1.0, 0, 0]) == pytest.approx(7.3807, abs=1e-4)


@pytest.mark.parametrize("solver_id", FIRST_ORDER)
def test_ecos_and_scs_run_and_their_gaps_are_printed(solver_id):
    formulation = solver_id.split(":")[0]
    reference = EXACT_BARRIER[1] if formulation == "barrier" else EXACT_MARGIN[1]
    for name in BUILTINS:
        result, report = solved(solver_id, name)
        ref_result, ref_report = solved(reference, name)
        if result.status != "optimal":
            print(f"{solver_id} on {name}: {result.status} ({result.info['raw_status']})")
            continue
        if formulation == "barrier":
            gap = report.barrier_cost / ref_report.barrier_cost - 1.0
            print(f"{solver_id} on {name}: V_0 relative gap {gap:+.2e}")
        else:
            gap = result.objective - ref_result.objective
            print(f"{solver_id} on {name}: s* gap {gap:+.2e}")
        assert np.isfinite(gap)


# -- infeasibility ---------------------------------------------------------------------
@pytest.mark.parametrize("name", sorted(INFEASIBLE))
def test_margin_solvers_prove_infeasibility_with_accepted_certificates(name):
    values = {}
    for sid in EXACT_MARGIN + ["margin:ecos", "margin:scs"]:
        result, report = solved(sid, name)
        assert result.status == "infeasible", (sid, result.info)
        assert result.forces is None and result.objective < 0
        assert report.certificate_verified, (sid, report.certificate_bound)
        assert np.nansum(result.certificate.lam) == pytest.approx(1.0)
        # the certificate's bound is the dual objective: −s*
        assert report.certificate_bound == pytest.approx(-result.objective, rel=1e-5)
        values[sid] = result.objective
    exact = [values[sid] for sid in EXACT_MARGIN]
    assert max(exact) - min(exact) <= 1e-6, values


@pytest.mark.parametrize("name", sorted(INFEASIBLE))
def test_barrier_solvers_report_infeasible_and_any_certificate_is_accepted(name):
    for sid in ["barrier:clarabel", "barrier:clarabel-direct", "barrier:ecos", "barrier:scs"]:
        result, report = solved(sid, name)
        if sid in ("barrier:ecos", "barrier:scs"):
            # measured, not required (docs/model.md): never a wrong claim of feasibility
            assert result.status in ("infeasible", "failed"), (sid, result.info)
        else:
            assert result.status == "infeasible", (sid, result.info)
        if result.status == "infeasible":
            assert result.forces is None and result.objective is None
        if result.certificate is not None:
            assert report.certificate_verified, (sid, report.certificate_bound)


@pytest.mark.parametrize("solver_id", OWN_IDS)
def test_wrench_outside_range_gives_a_lambda_zero_certificate(solver_id):
    result, report = solved(solver_id, "twodisk-outside")
    assert result.status == "infeasible"
    assert result.objective is None and result.forces is None
    assert np.nansum(np.abs(result.certificate.lam)) == 0.0
    assert report.certificate_verified


#: family members of 3 to 6 contacts (feasible or not) and random mixed-model grasps at
#: w = 0 (mostly infeasible)
SMALL_GRASPS = st.one_of(
    st.builds(lambda family, n, seed: instances.build(f"{family}-n{n}-s{seed}"),
              st.sampled_from(["sphere", "box", "cylinder"]), st.integers(3, 6),
              st.integers(0, 99)),
    grasps(min_contacts=2, max_contacts=5, layouts=("general",)),
)


@settings(max_examples=16)
@given(SMALL_GRASPS)
def test_margin_sign_decides_the_barrier_and_certificates_hold(g):
    margin = get("margin:clarabel-direct").solve(g)
    modelled = get("margin:clarabel").solve(g)
    barrier = get("barrier:clarabel-direct").solve(g)
    for result in (margin, modelled):
        assert result.status in ("optimal", "infeasible"), result.info
    assert modelled.objective == pytest.approx(margin.objective, abs=1e-6)
    if margin.status == "infeasible":
        assert check(g, None, margin.certificate).certificate_verified or abs(
            margin.objective) <= 1e-6
    if margin.objective > 1e-6:
        assert barrier.status == "optimal" and check(g, barrier.forces).passed
    elif margin.objective < -1e-6:
        assert barrier.status == "infeasible"


# -- models, caching, statuses ---------------------------------------------------------
@pytest.mark.parametrize("solver_id", ["barrier:clarabel", "margin:scs",
                                       "barrier:clarabel-direct", "margin:clarabel-direct"])
def test_a_new_wrench_reuses_the_model_and_matches_a_fresh_solve(solver_id):
    first = get(solver_id)
    first.solve(grasp("twodisk-rest"))
    reused = first.solve(grasp("twodisk-w1"))
    fresh = get(solver_id).solve(grasp("twodisk-w1"))
    assert reused.info["model_built"] is False and fresh.info["model_built"] is True
    assert reused.status == fresh.status == "optimal"
    assert reused.objective == pytest.approx(fresh.objective, rel=1e-6)


def test_cvxpy_models_are_dpp_with_the_wrench_as_parameter():
    for sid in ("barrier:clarabel", "margin:clarabel"):
        s = get(sid)
        s.solve(grasp("nosecone"))
        (model,) = s._models.values()
        assert model.problem.is_dcp(dpp=True)
        assert [p.id for p in model.problem.parameters()] == [model.rhs.id]


def test_barrier_slacks_are_scaled_by_min_fmin():
    s = get("barrier:clarabel")
    s.solve(grasp("nosecone"))
    (model,) = s._models.values()
    f = float(np.min(grasp("nosecone").fmin))
    assert np.all(model.column_scale[model.data.n_t :] == f)
    assert np.all(model.column_scale[: model.data.n_t] == 1.0)


def test_a_backend_that_raises_gives_failed(monkeypatch):
    def boom(*args, **kwargs):
        raise RuntimeError("backend exploded")

    monkeypatch.setattr(cp.Problem, "solve", boom)
    monkeypatch.setattr(clarabel_direct.clarabel, "DefaultSolver", boom)
    for sid in ("barrier:clarabel", "margin:ecos", "barrier:clarabel-direct",
                "margin:clarabel-direct"):
        result = get(sid).solve(grasp("twodisk-rest"))
        assert result.status == "failed"
        assert "backend exploded" in result.info["message"]


def test_the_relaxations_of_tol_feas_go_a_power_of_ten_at_a_time_to_the_level():
    assert clarabel_direct.relaxations(1e-10, 1e-7) == [1e-9, 1e-8, 1e-7]
    assert clarabel_direct.relaxations(1e-10, 1e-9) == [1e-9]
    assert clarabel_direct.relaxations(3e-10, 5e-8) == [1e-9, 1e-8, 5e-8]
    assert clarabel_direct.relaxations(1e-7, 1e-7) == []
    assert clarabel_direct.relaxations(1e-6, 1e-7) == []


@pytest.mark.parametrize("status", clarabel_direct.RELAXED)
def test_a_barrier_short_of_the_strict_tol_feas_is_solved_again_one_relaxation_at_a_time(
        monkeypatch, status):
    """Clarabel ending ``status`` below tol_feas 1e-8 (made so here): the same model is
    solved at 1e-9, then 1e-8, whose answer is the result's; the iterations and solve
    times add up, the kept model is left at the strict 1e-10, and with a time limit each
    try gets what is left of it."""
    real = clarabel_direct.clarabel.DefaultSolver
    asked, limits = [], []

    class ShortBelow1e8:
        def __init__(self, *args):
            self.settings = args[-1]
            self.solver = real(*args)

        def update(self, settings):
            self.settings = settings
            self.solver.update(settings=settings)

        def solve(self):
            asked.append(self.settings.tol_feas)
            limits.append(self.settings.time_limit)
            solution = self.solver.solve()
            short = self.settings.tol_feas < 1e-8
            return SimpleNamespace(status=status if short else str(solution.status),
                                   iterations=5, solve_time=1e-3, x=solution.x, z=solution.z,
                                   obj_val=solution.obj_val)

    monkeypatch.setattr(clarabel_direct.clarabel, "DefaultSolver", ShortBelow1e8)
    s = get("barrier:clarabel-direct")
    result = s.solve(grasp("nosecone"))
    assert asked == [1e-10, 1e-9, 1e-8]
    assert result.status == "optimal" and check(grasp("nosecone"), result.forces).passed
    assert result.info["backend_options"]["tol_feas"] == 1e-8
    assert result.iterations == 15 and result.solve_time_s == pytest.approx(3e-3)
    (model,) = s._models.values()
    assert model.settings.tol_feas == 1e-10
    # with a time limit, each try gets what is left of it
    asked.clear()
    limits.clear()
    assert s.solve(grasp("nosecone"), time_limit=60.0).status == "optimal"
    assert limits[0] == 60.0 and 0.0 <= limits[2] < limits[1] < 60.0


@pytest.mark.parametrize("name", ["cylinder-soft-n12-s8378-lr0.99", "cylinder-mixed-n6-s1-lr0.9"])
def test_soft_grasps_short_of_the_strict_tol_feas_get_forces_the_checker_accepts(name):
    """Grasps on which Clarabel ends short of the strict tol_feas (docs/solvers.md):
    cylinder-soft-n12-s8378-lr0.99 AlmostSolved, answered at the level's own 1e-7 with an
    equilibrium residual of 6.5e-5 and V_0 1.2e-4 below the optimum, where 1e-9 passes;
    cylinder-mixed-n6-s1-lr0.9 (the default suite's) InsufficientProgress, failed, where
    the looser ones end Solved."""
    g = instances.build(name)
    result = get("barrier:clarabel-direct").solve(g)
    assert result.status == "optimal", result.info
    assert check(g, result.forces).passed
    assert result.objective == pytest.approx(get("barrier:ipopt").solve(g).objective, rel=1e-5)


@pytest.mark.parametrize("solver_id", ["margin:clarabel-direct", "margin:clarabel"])
def test_a_margin_far_below_the_forces_meets_the_default_tolerance_relative_to_itself(
        solver_id):
    """nosecone's s* = 4.8e-3 N beside forces near 0.5 N: at the level's own tol_feas 1e-7
    Clarabel's margin came out 1.3e-6 of s* low; with the strict one it lies within
    default's 1e-6 of margin:ipopt's at high."""
    g = grasp("nosecone")
    reference = get("margin:ipopt").solve(g, settings="high").objective
    result = get(solver_id).solve(g)
    assert result.info["backend_options"]["tol_feas"] == 1e-10
    assert abs(result.objective - reference) <= 1e-6 * reference, (result.objective, reference)


def test_margin_clarabel_short_of_the_strict_tol_feas_is_solved_again_through_cvxpy(
        monkeypatch):
    """Through CVXPY the same ladder as barrier:clarabel-direct's: Clarabel ending
    AlmostSolved below tol_feas 1e-8 (made so here) is asked again at 1e-9, then 1e-8,
    whose answer is the result's, with the iterations of all three. ECOS is not asked."""
    assert "tol_feas" not in get("margin:ecos").solve(grasp("nosecone")).info["backend_options"]
    asked = []
    real_call, real_raw = cvxpy_socp.CvxpyMargin._call, cvxpy_socp.CvxpyMargin._raw_status

    def call(self, problem, warm, options):
        asked.append(options["tol_feas"])
        return real_call(self, problem, warm, options)

    def raw(self, problem, error):
        return "AlmostSolved" if asked[-1] < 1e-8 else real_raw(self, problem, error)

    monkeypatch.setattr(cvxpy_socp.CvxpyMargin, "_call", call)
    monkeypatch.setattr(cvxpy_socp.CvxpyMargin, "_raw_status", raw)
    g = grasp("nosecone")
    result = get("margin:clarabel").solve(g)
    assert asked == [1e-10, 1e-9, 1e-8]
    assert result.status == "optimal" and check(g, result.forces).passed
    assert result.info["backend_options"]["tol_feas"] == 1e-8
    alone = get("margin:clarabel-direct").solve(g).iterations
    assert result.iterations > alone


def test_a_solver_error_inside_cvxpy_gives_failed_with_the_raw_status(monkeypatch):
    def solver_error(*args, **kwargs):
        raise cp.error.SolverError("Solver 'ECOS' failed.")

    monkeypatch.setattr(cp.Problem, "solve", solver_error)
    result = get("barrier:ecos").solve(grasp("nosecone"))
    assert result.status == "failed"
    assert "ECOS" in result.info["raw_status"]


@pytest.mark.parametrize("solver_id", ["margin:clarabel", "barrier:clarabel",
                                       "margin:scs", "barrier:ecos",
                                       "margin:clarabel-direct", "barrier:clarabel-direct"])
def test_a_tiny_time_limit_gives_timeout_and_is_not_sticky(solver_id):
    g = instances.build("sphere-n64-s0")
    s = get(solver_id)
    limited = s.solve(g, time_limit=1e-9)
    assert limited.status == "timeout", limited.info
    assert limited.forces is None
    assert s.solve(g).status == "optimal"


def test_unknown_cvxpy_backend_is_refused():
    with pytest.raises(ValueError, match="backend"):
        cvxpy_socp.CvxpyMargin(backend="mosek")


def test_model_cache_keeps_the_most_recently_used():
    cache = common.ModelCache(size=2)
    cache.put("a", 1)
    cache.put("b", 2)
    assert cache.get("a") == 1
    cache.put("c", 3)
    assert cache.get("b") is None and cache.get("a") == 1 and cache.get("c") == 3
    assert len(cache) == 2


def test_a_solver_keeps_a_bounded_number_of_models():
    s = get("margin:clarabel-direct")
    names = [f"box-n{n}-s0" for n in range(3, 4 + common.MODEL_CACHE_SIZE)]
    for name in names:
        s.solve(instances.build(name))
    assert len(s._models) == common.MODEL_CACHE_SIZE
    assert s.solve(instances.build(names[-1])).info["model_built"] is False
    assert s.solve(instances.build(names[0])).info["model_built"] is True
