"""The public types name the same values the code checks against."""

from typing import get_args

import numpy as np
import pytest

from gfobench.problems import instances
from gfobench.problems.check import SETTINGS_TOL, check
from gfobench.solvers import SETTINGS, STATUSES, Result, get
from gfobench.solvers.base import Settings, Status


def test_the_settings_type_names_the_checkers_tolerances():
    assert SETTINGS == get_args(Settings) == tuple(SETTINGS_TOL) == ("low", "default", "high")
    grasp = instances.build("twodisk-rest")
    assert [check(grasp, None, tol=level).tol for level in SETTINGS] == [1e-4, 1e-7, 1e-9]


def test_the_status_type_is_the_set_a_result_accepts():
    assert STATUSES == get_args(Status) == ("optimal", "infeasible", "failed", "timeout")
    for status in STATUSES:
        assert Result("s", "i", status).status == status
    with pytest.raises(ValueError, match="status must be one of"):
        Result("s", "i", "solved")  # type: ignore[arg-type]


def test_a_solve_refuses_settings_outside_the_type():
    grasp = instances.build("twodisk-rest")
    with pytest.raises(ValueError, match="settings must be one of"):
        get("margin:clarabel").solve(grasp, settings="medium")  # type: ignore[arg-type]
    assert np.isfinite(get("margin:clarabel").solve(grasp, settings="low").objective)
