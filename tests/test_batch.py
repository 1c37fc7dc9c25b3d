"""Batch solving: every answer is the single solve's answer."""

from __future__ import annotations

import numpy as np
import oracle
import pytest

from gfobench.problems import instances
from gfobench.problems.check import check
from gfobench.solvers import get
from gfobench.solvers.newton.batch import FIELDS, solve_arrays, solve_batch


def mixed_grasps() -> list:
    """Built-ins, random loaded grasps of several model sequences (feasible and not), an
    overload (Proposition 3), a torque outside range(G) and a limit load (undetermined)."""
    rng = np.random.default_rng(7)
    grasps = [instances.build(name) for name in instances.builtin_names()]
    for k in range(40):
        models = ["hard", "soft", "frictionless"][: 1 + k % 3] * (1 + k % 2)
        grasps.append(oracle.loaded_grasp(k, models, float(rng.uniform(0.0, 12.0))))
    rest = instances.build("twodisk-rest")
    grasps += [rest.with_wrench((0, 0, -20.0, 0, 0, 0), "overloaded"),
               rest.with_wrench((0, 0, 0, 0.1, 0, 0), "torque-x"),
               rest.with_wrench((0, 0, -2 * 8.0 / np.sqrt(1.64), 0, 0, 0), "limit")]
    return grasps


def test_batch_and_single_solves_agree():
    grasps = mixed_grasps()
    batch = solve_batch(grasps)
    solver = get("barrier:newton")
    statuses = set()
    for k, grasp in enumerate(grasps):
        single = solver.solve(grasp)
        statuses.add(single.status)
        assert batch.status[k] == single.status, grasp.name
        assert batch.iterations[k] == (single.iterations or 0)
        if single.forces is None:
            assert batch.forces[k] is None and np.isnan(batch.objective[k])
            continue
        scale = np.max(np.abs(single.forces))
        assert np.max(np.abs(batch.forces[k] - single.forces)) <= 1e-12 * scale
        assert batch.objective[k] == pytest.approx(single.objective, rel=1e-12)
        assert check(grasp, batch.forces[k]).passed
    assert statuses == {"optimal", "infeasible", "failed"}


def test_struct_of_arrays_input():
    base = instances.build("twodisk-rest")
    loads = np.linspace(0.0, 11.0, 12)
    wrenches = np.zeros((len(loads), 6))
    wrenches[:, 2] = -loads
    arrays = {name: np.repeat(getattr(base, name)[None], len(loads), axis=0)
              for name, _ in FIELDS}
    arrays["external_wrench"] = wrenches
    result = solve_arrays(base.models, **arrays)
    assert list(result.status) == ["optimal"] * len(loads)
    for k, w in enumerate(wrenches):
        single = get("barrier:newton").solve(base.with_wrench(w))
        assert np.allclose(result.forces[k], single.forces, rtol=0, atol=1e-12)
    assert arrays["external_wrench"].flags.writeable, "the caller's arrays stay writable"


def test_an_empty_batch():
    result = solve_batch([])
    assert result.status.shape == (0,) and result.forces == []


def test_options_reach_the_batch():
    grasp = instances.build("twodisk-w1")
    loose, tight = (solve_batch([grasp], settings=p) for p in ("low", "high"))
    assert loose.iterations[0] <= tight.iterations[0]
    wide = solve_batch([grasp], kappa_rel=2.0)
    assert wide.status[0] == "optimal"
    assert np.allclose(wide.forces[0], tight.forces[0], atol=1e-9)
