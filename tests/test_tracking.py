"""Tracking along the two-disk experiment's load profiles (paper §5): the paper's
law needs its clamp where the optimal cost moves, the corrected predictor keeps ∂V/∂y near
zero there and follows the moving optimum."""

from __future__ import annotations

import pickle

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from test_twocontact import two_finger

from gfobench.problems import instances
from gfobench.solvers.newton.batch import solve_batch
from gfobench.solvers.newton.tracking import LAWS, Tracking, track

TWODISK_REST = instances.build("twodisk-rest")


@pytest.fixture(scope="module")
def w1_fine() -> dict[str, Tracking]:
    """Both laws, and y frozen (the paper's law with ζ clamped to 0: t only carried along
    with the wrench), along w1 at 1 ms."""
    times, wrenches = instances.load_profile("w1", 0.001)
    runs = {law: track(TWODISK_REST, times, wrenches, law=law) for law in LAWS}
    runs["frozen"] = track(TWODISK_REST, times, wrenches, law="paper", zeta_max=0.0)
    return runs


def test_the_contract(w1_fine):
    times, wrenches = instances.load_profile("w1", 0.001)
    for law in LAWS:
        run = w1_fine[law]
        assert run.times.shape == (len(times),) and run.forces.shape == (len(times), 6)
        assert run.update_time_s.shape == run.grad_norm.shape == (len(times),)
        assert np.all(run.update_time_s > 0)
    assert w1_fine["predictor"].zeta is None and w1_fine["paper"].zeta.shape == (len(times),)


def test_the_paper_law_needs_its_clamp_on_w1(w1_fine):
    zeta = w1_fine["paper"].zeta
    times = w1_fine["paper"].times
    assert np.all((zeta >= 0.0) & (zeta <= 2.0 / 0.001))
    top = np.isclose(zeta, 2.0 / 0.001)
    bottom = zeta == 0.0
    assert top.any() and bottom.any()
    # at the onset the cost rises (ζ → +∞), at the release it falls (ζ → −∞)
    assert np.all((times[top] >= 15.0) & (times[top] <= 15.3))
    assert np.all((times[bottom] >= 19.0) & (times[bottom] <= 19.3))


def test_the_predictor_keeps_the_gradient_near_zero(w1_fine):
    frozen = w1_fine["frozen"].grad_norm.max()
    assert w1_fine["predictor"].grad_norm.max() <= 1e-3 * frozen
    assert w1_fine["predictor"].grad_norm.max() <= 1e-2 * w1_fine["paper"].grad_norm.max()
    clamped = w1_fine["paper"].zeta * 0.001 != 1.0
    assert np.max(w1_fine["predictor"].grad_norm[clamped]) <= 1e-3 * frozen


def test_the_predictor_follows_the_moving_optimum(w1_fine):
    times, wrenches = instances.load_profile("w1", 0.001)
    samples = np.arange(14900, 19400, 50)
    optima = solve_batch([TWODISK_REST.with_wrench(wrenches[k]) for k in samples])
    assert set(optima.status) == {"optimal"}
    exact = np.array(optima.forces)
    predictor = np.max(np.abs(w1_fine["predictor"].forces[samples] - exact))
    paper = np.max(np.abs(w1_fine["paper"].forces[samples] - exact))
    assert predictor <= 1e-4 and predictor <= 1e-2 * paper


def test_the_paper_sample_time():
    times, wrenches = instances.load_profile("w2", 0.05)
    run = track(TWODISK_REST, times, wrenches)
    settled = np.flatnonzero((times > 5.0) & (times < 8.0))
    exact = solve_batch([TWODISK_REST.with_wrench(wrenches[settled[0]])]).forces[0]
    assert np.allclose(run.forces[settled], exact, atol=1e-9)


def test_bad_input_is_refused():
    times, wrenches = instances.load_profile("rest", 0.05)
    with pytest.raises(ValueError, match="law"):
        track(TWODISK_REST, times, wrenches, law="pid")
    with pytest.raises(ValueError, match="outside range"):
        track(TWODISK_REST, times, np.tile([0, 0, 0, 0.1, 0, 0], (len(times), 1)))
    with pytest.raises(ValueError, match="increase"):
        track(TWODISK_REST, times[::-1], wrenches)
    with pytest.raises(ValueError, match="gain"):
        track(TWODISK_REST, times, wrenches, gain=0.0)


def test_a_given_start_is_carried_onto_the_equilibrium_set():
    times, wrenches = instances.load_profile("rest", 0.05)
    start = np.array([6.0, 0.1, 0.0, -6.0, 0.0, 0.2])
    run = track(TWODISK_REST, times[:3], wrenches[:3], start=start)
    assert np.allclose(TWODISK_REST.G @ run.forces[0], 0.0, atol=1e-12)
    rest = solve_batch([TWODISK_REST]).forces[0]
    assert np.allclose(run.forces[-1], rest, atol=1e-6)


def test_the_tracker_is_the_schur_predictor_step_by_step():
    """Tracker.update (flat state, the null-space step on the two-disk hand) against the
    compiled Schur-step update with separately allocated arrays, sample by sample along
    w1 (one step each from the same t), and on a grasp whose ker G is larger than its
    row space (m > 12: the tracker keeps the Schur step)."""
    from gfobench.solvers.newton import kernels, tracking_kernels
    from gfobench.solvers.newton.tracking import Tracker

    times, wrenches = instances.load_profile("w1", 0.01)
    five = instances.build("fivefinger")
    for grasp, loads in ((TWODISK_REST, wrenches), (five, [five.external_wrench] * 3)):
        tracker = Tracker(grasp, loads[0])
        geo, GrT, _, T, _, _ = kernels.prepare(grasp.with_wrench(loads[0]).record, grasp.models)
        scr, work = kernels.make_scratch(), kernels.make_work(grasp.n_contacts, grasp.size)
        previous = loads[0]
        for w in loads:
            t = tracker.t.copy()
            tracking_kernels.track_update(tracking_kernels.PREDICTOR, t, previous, w, 1.0, 2.0,
                            1e-2 * float(np.min(grasp.fmin)), geo, GrT, T, scr, work)
            assert np.max(np.abs(tracker.update(w) - t)) <= 1e-9 * (1 + np.max(np.abs(t)))
            previous = w


def test_the_tracker_reads_any_float64_row_and_refuses_the_rest():
    from gfobench.solvers.newton.tracking import Tracker

    five = instances.build("fivefinger")
    for grasp in (TWODISK_REST, five):  # the fixed-size state and the general one
        w = grasp.external_wrench
        tracker, same = Tracker(grasp, w), Tracker(grasp, w)
        for bad in ([0.0] * 6, np.zeros(6, dtype=np.float32), np.zeros(6, dtype=np.int64),
                    np.zeros(6, dtype=">f8"), np.zeros(5), np.zeros((6, 1)), np.float64(0.0)):
            with pytest.raises(ValueError, match="float64 array of shape"):
                tracker.update(bad)
        unpickled = pickle.loads(pickle.dumps(w.copy()))
        assert np.array_equal(tracker.update(unpickled), same.update(w.copy()))
        load = -grasp.G @ (1.1 * tracker.t)  # in range(G), away from the first wrench
        column = np.stack([load, w], axis=1)[:, 0]  # strided
        assert column.strides != (8,)
        assert np.array_equal(tracker.update(column), same.update(column.copy()))


def test_the_work_slots_are_disjoint_views_of_one_buffer():
    """make_work's slots (work_from on one buffer of work_size floats, the layout the
    tracker's flat state shares) have the shapes make_work's docstring gives, start on
    aligned offsets and share no float: each filled with its own number reads back whole."""
    from gfobench.solvers.newton import kernels

    for n, m in ((1, 1), (2, 6), (3, 10), (4, 12), (5, 15), (8, 24)):
        shapes = [(m,), (m,), (n, 4, 4), (n, 4, 4), (m,), (m,), (m,), (6, 6), (6,), (6,),
                  (6,), (6,), (4, 6), (n, 4), (4,), (m,), (m,), (6,), (6,), (6,), (6,),
                  (m, 6 if m <= 12 else 0)]
        assert [a.shape for a in kernels.make_work(n, m)] == shapes
        buffer = np.zeros(kernels.work_size(n, m))
        work = kernels.work_from(buffer, n, m)
        assert [a.shape for a in work] == shapes
        for k, slot in enumerate(work):
            slot[...] = k + 1
            assert np.shares_memory(slot, buffer) or slot.size == 0
            offset = (slot.__array_interface__["data"][0]
                      - buffer.__array_interface__["data"][0]) // 8
            assert offset % kernels.WORK_ALIGN == 0
        assert all(np.all(slot == k + 1) for k, slot in enumerate(work))


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**31), start=st.floats(0.5, 10.0), end=st.floats(0.0, 60.0),
       gain=st.sampled_from([1.0, 0.5]))
def test_the_two_hard_tracker_is_the_general_one(seed, start, end, gain):
    """The fixed-size predictor on two hard contacts (chosen by the grasp's structure)
    against the general flat state, sample by sample along a load ramp from −G t_a to
    −G t_b (‖t_a‖ = start, ‖t_b‖ = end [N]: up to 60 N, past fmax, so the loads become
    infeasible): the same forces, and gradient norms to the rounding of the gradient."""
    from gfobench.solvers.newton import kernels, tracking_kernels
    from gfobench.solvers.newton.tracking import Tracker

    grasp = two_finger(seed, 1.0, False)
    rng = np.random.default_rng(seed + 1)
    t_a, t_b = (size * u / np.linalg.norm(u) for size, u in ((start, rng.normal(size=6)),
                                                              (end, rng.normal(size=6))))
    ramp = np.linspace(0.0, 1.0, 30)[:, None]
    wrenches = -((1.0 - ramp) * t_a + ramp * t_b) @ grasp.G.T
    tracker = Tracker(grasp, wrenches[0], gain=gain)
    assert tracker._I is None
    geo, GrT, _, T, _, _ = kernels.prepare(grasp.with_wrench(wrenches[0]).record, grasp.models)
    F, I = tracking_kernels.make_state(tracking_kernels.PREDICTOR, gain, 2.0,
                                       1e-2 * float(np.min(grasp.fmin)), geo, GrT, T,
                                       tracker.t.copy())
    general = F[tracking_kernels.F_T:tracking_kernels.F_T + 6]
    for w in wrenches:
        tracker.update(w)
        tracking_kernels.state_update(F, I, w)
        scale = 1.0 + np.max(np.abs(general))
        assert np.max(np.abs(tracker.t - general)) <= 1e-10 * scale
        reference = tracking_kernels.state_gradient_norm(F, I)
        gradient = F[I[tracking_kernels.I_WORK]:I[tracking_kernels.I_WORK] + 6]
        assert abs(tracker.grad_norm() - reference) <= 1e-10 * (1.0 + np.linalg.norm(gradient))
