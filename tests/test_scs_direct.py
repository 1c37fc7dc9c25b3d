"""``margin:scs-direct`` (SCS's own API), the second solver module added the one-module way:
its answers judged by the checker and set against ``margin:clarabel-direct``, its
certificates, the workspace reuse and the time limit. Through ``solve``, ``run``, the report
and ``check``: tests/test_solver_api.py."""

from __future__ import annotations

import pytest

from gfobench.problems import instances
from gfobench.problems.check import check
from gfobench.solvers import get

SOLVER = "margin:scs-direct"
#: SCS is a first-order method, measured and not held to agreement: its s* is compared
#: with Clarabel's at a tolerance of the accuracy level's order (1e-7 relative asked)
AGREEMENT = 1e-5


@pytest.mark.parametrize("name", instances.builtin_names())
def test_builtin_margins_match_clarabel_and_pass_the_checker(name):
    grasp = instances.build(name)
    result = get(SOLVER).solve(grasp)
    reference = get("margin:clarabel-direct").solve(grasp)
    assert result.status == reference.status
    assert result.objective == pytest.approx(reference.objective, rel=AGREEMENT,
                                             abs=AGREEMENT)
    if result.status == "optimal":
        assert check(grasp, result.forces).passed, name
    assert result.info["raw_status"] == "solved" and result.iterations > 0
    assert result.setup_time_s > 0 and result.solve_time_s > 0


def test_an_infeasible_member_gets_a_verified_certificate():
    grasp = instances.build("fivefinger-lr2")
    result = get(SOLVER).solve(grasp)
    assert result.status == "infeasible" and result.objective < 0
    assert check(grasp, None, result.certificate).certificate_verified


def test_a_new_wrench_reuses_the_workspace_and_gives_a_fresh_solve_s_answer():
    solver = get(SOLVER)
    first = solver.solve(instances.build("twodisk-rest"))
    again = solver.solve(instances.build("twodisk-w1"))
    fresh = get(SOLVER).solve(instances.build("twodisk-w1"))
    assert first.info["model_built"] and not again.info["model_built"]
    assert fresh.info["model_built"]
    assert again.objective == pytest.approx(fresh.objective, rel=AGREEMENT)


def test_the_time_limit_reaches_scs_and_its_stop_is_a_timeout():
    result = get(SOLVER).solve(instances.build("sphere-n128-s0"), time_limit=1e-9)
    assert result.status == "timeout", result.info["raw_status"]
    assert result.info["backend_options"]["time_limit_secs"] == 1e-9


def test_the_accuracy_level_and_the_time_limit_are_refused_as_options():
    with pytest.raises(ValueError, match="eps_abs.*accuracy level"):
        get(f"{SOLVER}[eps_abs=1e-3]")
    assert get(f"{SOLVER}[max_iters=50]").solve(instances.build("fivefinger")).iterations <= 50
