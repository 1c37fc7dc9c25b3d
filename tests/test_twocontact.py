"""The two-hard-contact fast path (closed-form reduction) against the general path it
replaces: same codes, same forces, on random two-finger grasps under loads inside
range(G) (feasible and infeasible) and outside it; chosen automatically by the solver."""

from __future__ import annotations

import numpy as np
from hypothesis import event, example, given, settings
from hypothesis import strategies as st

from gfobench.problems import Contact, Grasp, equilibrium, instances
from gfobench.problems.check import check
from gfobench.solvers import get
from gfobench.solvers.newton import kernels, lane_kernels, solver, twocontact_kernels

NO_WARM = np.empty(0)


def fast_path(kernel, args):
    """(code, t, V) of a fast-path kernel on args (record, models, κ_rel, eps, max_iter,
    warm), t its forces (6,)."""
    t = np.empty(6)
    code, V, _, _ = kernel(*args, t)
    return code, t, V


def two_finger(seed: int, load: float, outside: bool) -> Grasp:
    """Two hard contacts on a sphere, nearly antipodal, random μ, limits and weights,
    under −G t₀ for a random t₀ of size ``load`` [N] (in range(G)) or, with
    ``outside``, a random 6-vector wrench (outside range(G) almost surely)."""
    rng = np.random.default_rng(seed)
    radius = rng.uniform(0.02, 0.1)
    d = rng.normal(size=3)
    d /= np.linalg.norm(d)
    e = -d + rng.normal(scale=0.2, size=3)
    e /= np.linalg.norm(e)
    contacts = [Contact(position=tuple(radius * u), normal=tuple(-u), model="hard",
                        mu=float(rng.uniform(0.3, 1.2)), fmin=float(rng.uniform(0.5, 2.0)),
                        fmax=float(rng.uniform(10.0, 30.0)),
                        weights=tuple(rng.uniform(0.5, 2.0, 3)))
                for u in (d, e)]
    reference = tuple(rng.uniform(-0.02, 0.02, 3))
    grasp = Grasp.from_contacts("two-finger", contacts, reference)
    if outside:
        wrench = load * rng.normal(size=6)
    else:
        t0 = rng.normal(size=6)
        wrench = -grasp.G @ (load * t0 / np.linalg.norm(t0))
    return grasp.with_wrench(wrench)


@settings(max_examples=200, deadline=None)
@given(seed=st.integers(0, 2**31), load=st.floats(0.0, 40.0), outside=st.booleans(),
       profile=st.sampled_from(["default", "high"]))
def test_the_closed_form_path_gives_the_general_answers(seed, load, outside, profile):
    grasp = two_finger(seed, load, outside)
    eps = solver.SETTINGS_EPS[profile]
    args = (grasp.record, grasp.models, 1e-2, eps, 200, NO_WARM)
    general = fast_path(kernels.barrier_solve, args)
    special = fast_path(twocontact_kernels.two_hard_solve, args)
    event({kernels.OPTIMAL: "optimal", kernels.OUTSIDE_RANGE: "outside range",
           kernels.NOT_IN_OMEGA: "not in Ω (the procedure goes on)"}.get(general[0], "failed"))
    assert special[0] == general[0]
    if general[0] == kernels.OUTSIDE_RANGE:
        return
    scale = 1.0 + np.max(np.abs(general[1]))
    assert np.max(np.abs(special[1] - general[1])) <= 1e-10 * scale
    assert abs(special[2] - general[2]) <= 1e-10 * abs(general[2])


@settings(max_examples=100, deadline=None)
@given(seed=st.integers(0, 2**31), load=st.floats(0.0, 40.0))
@example(seed=1, load=1e-10)
def test_the_closed_form_reduction_is_the_svd_reduction(seed, load):
    """The same range residual as the SVD's, (e, −e) spanning ker G, and for a wrench in
    range(G) (a wrench outside it that passes the residual test, such as a tiny one, has
    no exact particular solution) (a_1, a_2) a solution of G t + w = 0."""
    outside = seed % 2 == 1
    grasp = two_finger(seed, load, outside)
    ok, residual = twocontact_kernels.two_hard_residual(grasp.record)
    assert ok
    rank, _, _, _, residual_svd, _, _ = equilibrium.reduce_equilibrium(
        grasp.G, grasp.external_wrench, grasp.scale)
    assert rank == 5
    assert abs(residual - residual_svd) <= 1e-12 * (1.0 + residual_svd)
    X = np.empty(lane_kernels.ROWS)  # one grasp's lane: stride 1
    twocontact_kernels.setup_from_record(grasp.record, X, 1e-2)
    t_p = np.empty(6)
    twocontact_kernels.forces_at(0.0, X, t_p)
    e = X[lane_kernels.E:lane_kernels.E + 3]
    assert abs(np.linalg.norm(e) - 1.0) <= 1e-15
    assert np.allclose(grasp.G @ np.concatenate([e, -e]), 0.0, atol=1e-15)
    if not outside:
        scale = 1.0 + np.max(np.abs(grasp.external_wrench))
        assert np.allclose(grasp.G @ t_p + grasp.external_wrench, 0.0, atol=1e-12 * scale)


def test_the_solver_picks_the_closed_form_for_two_hard_contacts_only():
    twodisk = instances.build("twodisk-rest")
    assert solver.fast_kernel(twodisk) is twocontact_kernels.two_hard_solve
    assert solver.fast_kernel(instances.build("twodisk-soft")) is kernels.barrier_solve
    result = get("barrier:newton").solve(twodisk)
    assert result.status == "optimal" and check(twodisk, result.forces).passed


def test_coincident_contacts_take_the_general_path():
    grasp = two_finger(3, 1.0, outside=False)
    positions = np.array([grasp.positions[0], grasp.positions[0]])
    same = Grasp(name="coincident", positions=positions, normals=grasp.normals,
                 models=grasp.models, mu=grasp.mu, fmin=grasp.fmin, fmax=grasp.fmax,
                 weights=grasp.weights, torsion=grasp.torsion)
    args = (same.record, same.models, 1e-2, 1e-10, 200, NO_WARM)
    assert not twocontact_kernels.two_hard_residual(same.record)[0]
    general = fast_path(kernels.barrier_solve, args)
    special = fast_path(twocontact_kernels.two_hard_solve, args)
    assert special[0] == general[0]
    assert np.array_equal(special[1], general[1])


def test_every_grasp_has_the_argument_types_the_bound_entry_takes():
    """The pre-bound entry converts its arguments by its signature without a check, so
    every way of making a Grasp must give the same types (read-only C-contiguous
    float64 record, int64 models)."""
    import pickle

    from numba import typeof

    base = instances.build("twodisk-rest")
    made = [base, base.with_wrench(np.ones(6)), *base.with_wrenches(np.ones((3, 6))),
            pickle.loads(pickle.dumps(base)), two_finger(1, 2.0, outside=False)]
    for grasp in made:
        assert typeof(grasp.record) == typeof(base.record)
        assert typeof(grasp.models) == typeof(base.models)
        assert not grasp.record.flags.writeable and grasp.record.flags.c_contiguous
