"""The result objects as plain data (``Result.to_dict``, ``BatchResult.to_frame``,
``Tracking.to_frame``, each inverted exactly), ``Grasp.with_wrenches`` (equal to
``with_wrench`` row by row, sharing the geometry), and ``track``'s per-sample flags and its
refusal of unevenly spaced times."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from gfobench.problems import instances
from gfobench.problems.instances import load_profile
from gfobench.solvers import get
from gfobench.solvers.base import Result
from gfobench.solvers.newton.batch import BatchResult, solve_batch
from gfobench.solvers.newton.tracking import Tracking, track

TWODISK_REST = instances.build("twodisk-rest")
MIXED = instances.build("cylinder-mixed-n6-s1")
loads = arrays(float, (6,), elements=st.floats(-5, 5, allow_nan=False, width=32))


@settings(max_examples=25)
@given(st.lists(loads, min_size=1, max_size=6), st.sampled_from([TWODISK_REST, MIXED]))
def test_with_wrenches_is_with_wrench_row_by_row(rows, grasp):
    W = np.array(rows)
    made = grasp.with_wrenches(W)
    for w, g in zip(W, made, strict=True):
        one = grasp.with_wrench(w)
        assert g == one and g.content_hash == one.content_hash and hash(g) == hash(one)
        assert np.array_equal(g.record, one.record, equal_nan=True)
        assert not g.record.flags.writeable
        assert g.equilibrium.rank == one.equilibrium.rank
        assert np.array_equal(g.equilibrium.wr, one.equilibrium.wr)
        assert np.shares_memory(g.positions, grasp.positions)  # geometry shared
        assert g.G is grasp.G
    named = grasp.with_wrenches(W, names=[f"load-{k}" for k in range(len(W))])
    assert [g.name for g in named] == [f"load-{k}" for k in range(len(W))]


def test_with_wrenches_refuses_bad_shapes():
    with pytest.raises(ValueError, match=r"\(N, 6\)"):
        TWODISK_REST.with_wrenches(np.zeros((3, 5)))
    with pytest.raises(ValueError, match="2 names for 3 wrenches"):
        TWODISK_REST.with_wrenches(np.zeros((3, 6)), names=["a", "b"])


def test_a_batch_of_loads_solves_as_single_grasps():
    W = np.zeros((4, 6))
    W[:, 2] = [0.0, -2.0, -5.0, -40.0]  # the last one is too heavy for 2 × 10 N
    batch = solve_batch(TWODISK_REST.with_wrenches(W))
    assert batch.status.tolist() == ["optimal", "optimal", "optimal", "infeasible"]
    for g, t in zip(TWODISK_REST.with_wrenches(W[:3]), batch.forces[:3], strict=True):
        assert np.allclose(get("barrier:newton").solve(g).forces, t, atol=1e-9)


def test_result_to_dict_round_trips_with_labelled_forces():
    grasp = instances.build("twodisk-rest-lr2")
    for name, g in (("margin:clarabel", grasp), ("barrier:newton", MIXED)):
        result = get(name).solve(g)
        data = result.to_dict(g)
        json.dumps(data)  # plain values
        back = Result.from_dict(json.loads(json.dumps(data)))
        assert back.status == result.status and back.objective == result.objective
        if result.forces is None:
            assert back.forces is None
        else:
            assert np.array_equal(back.forces, result.forces)
            assert len(data["components"]) == len(result.forces)
        if result.certificate is not None:
            assert np.array_equal(back.certificate.u, result.certificate.u)
    labels = MIXED.component_labels()
    assert ["p0.x", "N"] in map(list, labels) or ["lambda0", "N"] in map(list, labels)
    units = {unit for _, unit in labels}
    assert units == {"N", "N·m"}  # a mixed grasp has a soft contact's torsion


def test_batch_to_frame_round_trips():
    W = np.zeros((3, 6))
    W[:, 2] = [-1.0, -3.0, -40.0]
    batch = solve_batch(TWODISK_REST.with_wrenches(W))
    frame = batch.to_frame(TWODISK_REST)
    assert list(frame.columns[:3]) == ["status", "objective", "iterations"]
    assert list(frame.columns[3:6]) == ["p0.x [N]", "p0.y [N]", "p0.z [N]"]
    assert frame["p0.x [N]"].isna().tolist() == [False, False, True]
    back = BatchResult.from_frame(frame)
    assert back.status.tolist() == batch.status.tolist()
    np.testing.assert_array_equal(back.objective, batch.objective)
    np.testing.assert_array_equal(back.iterations, batch.iterations)
    np.testing.assert_array_equal(back.forces, batch.forces)  # NaN rows included
    assert list(batch.to_frame().columns[3:5]) == ["t0", "t1"]


def test_track_flags_every_infeasible_sample_and_round_trips():
    times, wrenches = load_profile("w1", 0.05)
    heavy = wrenches * 2.5  # −25 N while the disturbance is on: beyond 2 × 10 N
    tracked = track(TWODISK_REST, times, heavy, law="paper")
    exact = solve_batch(TWODISK_REST.with_wrenches(heavy)).status
    assert np.array_equal(tracked.infeasible, exact == "infeasible")
    assert tracked.infeasible.sum() > 0
    assert np.all(tracked.margin[tracked.infeasible] < 0)
    assert set(tracked.status[~tracked.infeasible]) <= {"feasible", "lagging"}
    calm = track(TWODISK_REST, times, wrenches)
    assert set(calm.status) == {"feasible"} and np.all(calm.margin > 0)
    frame = tracked.to_frame(TWODISK_REST)
    assert {"time_s", "margin_N", "status", "p1.z [N]"} <= set(frame.columns)
    back = Tracking.from_frame(frame)
    for name in ("times", "forces", "update_time_s", "grad_norm", "zeta", "margin"):
        np.testing.assert_array_equal(getattr(back, name), getattr(tracked, name))
    assert back.status.tolist() == tracked.status.tolist()
    assert Tracking.from_frame(calm.to_frame()).zeta is None


def test_track_refuses_unevenly_spaced_times():
    times, wrenches = load_profile("rest", 0.05)
    uneven = np.delete(np.arange(len(times)), 7)
    with pytest.raises(ValueError, match="evenly spaced"):
        track(TWODISK_REST, times[uneven], wrenches[uneven])
