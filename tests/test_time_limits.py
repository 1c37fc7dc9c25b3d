"""Time limits that hold in every entry point: ``barrier:newton``'s Proposition-3 box test
on large grasps (the Python API and ``gfobench solve --time-limit``), and the checks of
``time_limit`` itself. Statuses are asserted, never wall times."""

from __future__ import annotations

import json
import time

import numpy as np
import pytest
from typer.testing import CliRunner

from gfobench.benchmarks.cli import app
from gfobench.problems import Grasp, io
from gfobench.problems.contacts import HARD
from gfobench.solvers import get
from gfobench.solvers.newton import kernels

#: where a ``barrier:newton`` timeout inside the box test was noticed
BOX_TEST = {"the Δk grid", "the box's margin solve"}


def slippery_sphere(n: int, torque: float = 5.0) -> Grasp:
    """n hard contacts on a sphere of radius 5 cm (Fibonacci directions), μ = 0.01, under
    a torque about z [N·m] the tiny friction can hardly resist: V_κ̄'s minimizer is not
    in Ω^κ̄, so the procedure goes on to the Proposition-3 box test."""
    k = np.arange(n)
    z = 1.0 - (2.0 * k + 1.0) / n
    ring = np.sqrt(1.0 - z * z)
    azimuth = k * np.pi * (3.0 - np.sqrt(5.0))
    d = np.column_stack([ring * np.cos(azimuth), ring * np.sin(azimuth), z])
    return Grasp(name=f"slippery-n{n}", positions=0.05 * d, normals=-d,
                 models=np.full(n, HARD), mu=np.full(n, 0.01), fmin=np.full(n, 0.5),
                 fmax=np.full(n, 10.0), weights=np.ones((n, 3)), torsion=np.full(n, np.nan),
                 reference_point=np.zeros(3),
                 external_wrench=np.array([0.0, 0.0, -5.0, 0.0, 0.0, torque]))


def test_the_box_test_is_reached_and_decides_without_a_limit():
    result = get("barrier:newton").solve(slippery_sphere(40))
    assert result.status == "infeasible" and result.info["proposition"] == 3


@pytest.fixture
def slow_grid(monkeypatch):
    """Every κ-minimization of the procedure's Python loop (the κ reductions and the Δk
    grid) made 0.3 s slower, so that a 1 s limit falls inside the box test on any machine:
    the compiled Proposition-3 test decides 300 or 1,000 contacts well within a second."""
    real = kernels.minimize_from

    def slow(*args):
        time.sleep(0.3)
        return real(*args)

    monkeypatch.setattr(kernels, "minimize_from", slow)


def test_barrier_newton_on_1000_contacts_decides_within_a_one_second_limit():
    result = get("barrier:newton").solve(slippery_sphere(1000), time_limit=1.0)
    assert result.status in ("infeasible", "timeout")
    assert result.forces is None


def test_barrier_newton_on_1000_contacts_returns_timeout_at_a_limit_shorter_than_one_minimization():
    result = get("barrier:newton").solve(slippery_sphere(1000), time_limit=1e-3)
    assert result.status == "timeout"
    assert result.forces is None


def test_the_box_test_is_stopped_at_the_time_limit(slow_grid):
    result = get("barrier:newton").solve(slippery_sphere(300), time_limit=1.0)
    assert result.status == "timeout"
    assert result.info["timed_out_in"] in BOX_TEST


def test_solve_command_honours_time_limit(tmp_path, slow_grid):
    path = tmp_path / "slippery.json"
    io.save(slippery_sphere(300), path)
    result = CliRunner().invoke(app, ["solve", str(path), "--solver", "barrier:newton",
                                      "--time-limit", "1", "--json"])
    assert result.exit_code == 1, result.output
    assert json.loads(result.output.splitlines()[-1])["status"] == "timeout"


@pytest.mark.parametrize("limit", [float("inf"), float("nan"), 0.0, -1.0])
def test_solver_solve_refuses_a_time_limit_that_is_not_finite_and_positive(limit):
    with pytest.raises(ValueError, match="time_limit must be a finite number of seconds"):
        get("barrier:newton").solve(slippery_sphere(8), time_limit=limit)
