"""Property tests of the core model: σ derivatives, φ_κ's C² joint, equilibrium reduction,
the certificate check and the two-disk optimum."""

from __future__ import annotations

import pickle

import numpy as np
import pytest
import scipy.optimize as so
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from model_helpers import clarabel_margin, grasps, random_grasp

from gfobench.problems import instances, sigma
from gfobench.problems.check import Certificate, certificate_bound, check
from gfobench.problems.conic import certificate_from_duals
from gfobench.problems.contacts import CONSTRAINTS, friction_alpha
from gfobench.problems.cost import contact_cost_at, hard_cost_at, phi, soft_cost_at
from gfobench.problems.evaluate import barrier_cost
from gfobench.problems.grasp import (
    RECORD_FIELDS,
    Contact,
    Grasp,
    record_length,
    split_records,
)

# -- σ: gradients and Hessians against central differences ------------------------------


@st.composite
def contact_arrays(draw, model: str):
    """(X, args) for one model's σ kernel: k contacts with ‖p‖ in [0.5, 10] N."""
    k = draw(st.integers(1, 4))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    direction = rng.normal(size=(k, 3))
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    P = direction * rng.uniform(0.5, 10.0, (k, 1))
    N = rng.normal(size=(k, 3))
    N /= np.linalg.norm(N, axis=1, keepdims=True)
    fmin, fmax = rng.uniform(0.5, 2.0, k), rng.uniform(5.0, 30.0, k)
    alpha = friction_alpha(rng.uniform(0.2, 1.5, k))
    if model == "hard":
        return P, (N, alpha, fmin, fmax), np.ones((k, 3))
    if model == "soft":
        e = rng.uniform(0.001, 0.05, k)
        m = e * rng.uniform(-10.0, 10.0, k)
        steps = np.column_stack([np.ones((k, 3)), e])
        return np.column_stack([P, m]), (N, alpha, fmin, fmax, e), steps
    return rng.uniform(0.5, 30.0, (k, 1)), (fmin, fmax), np.ones((k, 1))


KERNELS = {
    "hard": sigma.sigma_hard,
    "soft": sigma.sigma_soft,
    "frictionless": sigma.sigma_frictionless,
}


def central_difference(f, X: np.ndarray, scale: np.ndarray, h: float = 1e-6) -> np.ndarray:
    """∂f/∂X by central differences, shape f(X).shape + (d,); the step of X[:, a] is
    h·scale[:, a] (contacts are independent, so all of them move at once)."""
    k, d = X.shape
    columns = []
    for a in range(d):
        step = np.zeros_like(X)
        step[:, a] = h * scale[:, a]
        diff = (f(X + step) - f(X - step)) / (2.0 * h * scale[:, a]).reshape(
            (k,) + (1,) * (f(X).ndim - 1)
        )
        columns.append(diff)
    return np.stack(columns, axis=-1)


@pytest.mark.parametrize("model", list(KERNELS))
@given(data=st.data())
def test_sigma_derivatives_match_central_differences(model, data):
    X, args, scale = data.draw(contact_arrays(model))
    kernel = KERNELS[model]
    S, D, H = kernel(X, *args)
    assert S.shape == (len(X), CONSTRAINTS[["hard", "soft", "frictionless"].index(model)])
    D_num = central_difference(lambda Y: kernel(Y, *args)[0], X, scale)
    H_num = central_difference(lambda Y: kernel(Y, *args)[1], X, scale)
    # compare in the coordinates the steps are scaled by (m/e for a soft torsion)
    assert np.allclose(D * scale[:, None, :], D_num * scale[:, None, :], rtol=1e-6, atol=1e-7)
    H_scaled = H * scale[:, None, :, None] * scale[:, None, None, :]
    H_num_scaled = H_num * scale[:, None, :, None] * scale[:, None, None, :]
    assert np.allclose(H_scaled, H_num_scaled, rtol=1e-5, atol=1e-6)
    assert np.allclose(H, np.swapaxes(H, -1, -2))


# -- φ_κ ---------------------------------------------------------------------------------


def one_sided_derivatives(f, x0: float, h: float, side: int) -> np.ndarray:
    """(f, f', f'') at x0 extrapolated from values of f on one side only (side = −1 left,
    +1 right): a degree-4 polynomial through x0 + side·h·(1…6), least squares."""
    u = side * np.arange(1.0, 7.0)
    coef = np.polynomial.polynomial.polyfit(u, f(x0 + h * u), 4)
    return np.array([coef[0], coef[1] / h, 2.0 * coef[2] / h**2])


@given(kappa=st.floats(1e-3, 10.0))
def test_phi_is_twice_continuously_differentiable_at_minus_kappa(kappa):
    def value(s):
        return phi(np.asarray(s, dtype=float), kappa)[0]

    left = one_sided_derivatives(value, -kappa, 1e-3 * kappa, -1)
    right = one_sided_derivatives(value, -kappa, 1e-3 * kappa, +1)
    exact = np.array([0.5 / kappa**2, 1.0 / kappa**3, 3.0 / kappa**4])
    assert np.allclose(left, exact, rtol=1e-6)
    assert np.allclose(right, exact, rtol=1e-6)


@given(kappa=st.floats(1e-3, 10.0), seed=st.integers(0, 2**32 - 1))
def test_phi_derivatives_and_bound(kappa, seed):
    S = np.random.default_rng(seed).uniform(-5.0 * kappa, 2.0 * kappa, 20)
    S = S[np.abs(S + kappa) > 1e-3 * kappa]
    f, f1, f2 = phi(S, kappa)
    h = 1e-6 * kappa
    assert np.allclose(f1, (phi(S + h, kappa)[0] - phi(S - h, kappa)[0]) / (2 * h), rtol=1e-6)
    assert np.allclose(f2, (phi(S + h, kappa)[1] - phi(S - h, kappa)[1]) / (2 * h), rtol=1e-6)
    f0 = phi(S, 0.0)[0]
    assert np.all(f <= f0) and np.all(np.isinf(f0[S >= 0]))


@settings(max_examples=200)
@given(seed=st.integers(0, 2**32 - 1), kappa=st.sampled_from([0.0, 1e-3, 0.05, 1.0]))
def test_the_hard_contacts_closed_form_cost_is_the_general_one(seed, kappa):
    """cost.hard_cost_at (the Newton kernels' and the batch lanes' hard contact) against
    contact_cost_at on σ and its derivatives from sigma.hard_at: the same value, gradient
    and Hessian to rounding, inside the cones and on their quadratic pieces (σ ≥ −κ);
    outside them at κ = 0 the same value, +∞ (the derivatives are not compared there)."""
    rng = np.random.default_rng(seed)
    n = rng.normal(size=3)
    n /= np.linalg.norm(n)
    p = rng.uniform(0.1, 12.0) * (n + rng.uniform(0.0, 1.5) * rng.normal(size=3))
    alpha = friction_alpha(rng.uniform(0.1, 1.5))
    fmin, fmax = rng.uniform(0.0, 2.0), rng.uniform(4.0, 15.0)
    w = rng.uniform(0.2, 3.0, 3)
    S, D, H = np.zeros(3), np.zeros((3, 4)), np.zeros((3, 4, 4))
    sigma.hard_at(*p, *n, alpha, fmin, fmax, S, D, H)
    g, Hb = np.zeros(3), np.zeros((1, 4, 4))
    V = contact_cost_at(S, D, H, w[None], 0, 3, 3, kappa, g, 0, Hb)
    V1, *rest = hard_cost_at(*p, *n, alpha, fmin, fmax, *w, kappa)
    H00, H10, H20, H11, H21, H22 = rest[3:]
    g1 = np.array(rest[:3])
    Hb1 = np.array([[H00, H10, H20], [H10, H11, H21], [H20, H21, H22]])
    if not np.isfinite(V):
        assert V1 == V
        return
    scale = 1.0 + np.max(np.abs(Hb[0, :3, :3]))
    assert V1 == pytest.approx(V, rel=1e-13, abs=0.0)
    np.testing.assert_allclose(g1, g, rtol=0, atol=1e-13 * (1.0 + np.max(np.abs(g))))
    np.testing.assert_allclose(Hb1, Hb[0, :3, :3], rtol=0, atol=1e-13 * scale)


@settings(max_examples=200)
@given(seed=st.integers(0, 2**32 - 1), kappa=st.sampled_from([0.0, 1e-3, 0.05, 1.0]))
def test_the_soft_contacts_closed_form_cost_is_the_general_one(seed, kappa):
    """cost.soft_cost_at (the Newton kernels' soft contact) against contact_cost_at on σ and
    its derivatives from sigma.soft_at, in x = (p, m): the same value, gradient and 4×4
    Hessian to rounding, inside the cones and on their quadratic pieces; outside them at
    κ = 0 the same value, +∞ (the derivatives are not compared there)."""
    rng = np.random.default_rng(seed)
    n = rng.normal(size=3)
    n /= np.linalg.norm(n)
    p = rng.uniform(0.1, 12.0) * (n + rng.uniform(0.0, 1.5) * rng.normal(size=3))
    mu = rng.uniform(0.1, 1.5)
    alpha, e = friction_alpha(mu), rng.uniform(1e-3, 1e-2) / mu
    m = rng.uniform(-1.0, 1.0) * e * np.linalg.norm(p)
    fmin, fmax = rng.uniform(0.0, 2.0), rng.uniform(4.0, 15.0)
    w = rng.uniform(0.2, 3.0, 3)
    S, D, H = np.zeros(3), np.zeros((3, 4)), np.zeros((3, 4, 4))
    sigma.soft_at(*p, m, *n, alpha, fmin, fmax, e, S, D, H)
    g, Hb = np.zeros(4), np.zeros((1, 4, 4))
    V = contact_cost_at(S, D, H, w[None], 0, 3, 4, kappa, g, 0, Hb)
    V1, *rest = soft_cost_at(*p, m, *n, alpha, fmin, fmax, e, *w, kappa)
    H00, H10, H20, H30, H11, H21, H31, H22, H32, H33 = rest[4:]
    g1 = np.array(rest[:4])
    Hb1 = np.array([[H00, H10, H20, H30], [H10, H11, H21, H31], [H20, H21, H22, H32],
                    [H30, H31, H32, H33]])
    if not np.isfinite(V):
        assert V1 == V
        return
    scale = 1.0 + np.max(np.abs(Hb[0]))
    assert V1 == V
    np.testing.assert_allclose(g1, g, rtol=0, atol=1e-13 * (1.0 + np.max(np.abs(g))))
    np.testing.assert_allclose(Hb1, Hb[0], rtol=0, atol=1e-13 * scale)


# -- equilibrium -------------------------------------------------------------------------


@given(grasp=grasps(), seed=st.integers(0, 2**32 - 1))
def test_particular_solution_balances_every_wrench_in_range(grasp, seed):
    w = -grasp.G @ np.random.default_rng(seed).normal(size=grasp.size)
    g = grasp.with_wrench(w)
    eq = g.equilibrium
    assert eq.in_range
    D = g.scale
    assert np.linalg.norm(D * (g.G @ eq.t_p + w)) <= 1e-9 * (1.0 + np.linalg.norm(D * w))
    assert np.allclose(eq.Gr @ eq.t_p + eq.wr, 0.0, atol=1e-12 * (1 + np.linalg.norm(D * w)))


@given(grasp=grasps(max_contacts=3), seed=st.integers(0, 2**32 - 1))
def test_wrench_outside_range_is_refused_with_a_certificate(grasp, seed):
    rank = grasp.equilibrium.rank
    assume(rank < 6)
    rng = np.random.default_rng(seed)
    U, _, _ = np.linalg.svd(grasp.G_scaled)
    outside = U[:, rank:] @ rng.normal(size=6 - rank)
    w = (outside / np.linalg.norm(outside) + grasp.G_scaled @ rng.normal(size=grasp.size))
    w = w / grasp.scale
    g = grasp.with_wrench(w)
    assert not g.equilibrium.in_range
    u = g.equilibrium.u_out
    assert np.allclose(g.G.T @ u, 0.0, atol=1e-12)
    lam = np.where(np.isnan(g.weights), np.nan, 0.0)
    assert certificate_bound(g, Certificate(u=u, lam=lam)) > 0


@given(grasp=grasps(max_contacts=6))
def test_kernel_basis_is_orthonormal_and_annihilated_by_G(grasp):
    eq = grasp.equilibrium
    A = eq.A
    assert eq.rank == np.linalg.matrix_rank(grasp.G_scaled)
    assert A.shape == (grasp.size, grasp.size - eq.rank)
    assert np.allclose(grasp.G_scaled @ A, 0.0, atol=1e-10)
    assert np.allclose(A.T @ A, np.eye(A.shape[1]), atol=1e-12)


@pytest.mark.parametrize(
    ("models", "layout", "rank"),
    [
        (["hard"], "general", 3),  # ker G = {0}
        (["frictionless"] * 6, "general", 6),  # square, ker G = {0}
        (["hard", "hard"], "general", 5),  # no torque about the contacts' line
        (["hard"] * 4, "coincident", 3),  # no torque at all
        (["soft", "hard", "frictionless"], "collinear", 6),
    ],
)
def test_kernel_basis_in_degenerate_cases(models, layout, rank):
    grasp = random_grasp(np.random.default_rng(7), models, layout)
    eq = grasp.equilibrium
    assert eq.rank == rank
    assert eq.A.shape == (grasp.size, grasp.size - rank)
    assert np.allclose(grasp.G_scaled @ eq.A, 0.0, atol=1e-10)
    assert np.allclose(eq.A.T @ eq.A, np.eye(grasp.size - rank), atol=1e-12)


# -- infeasibility certificates ----------------------------------------------------------


@settings(max_examples=25)
@given(grasp=grasps(min_contacts=2, max_contacts=4, layouts=("general",)),
       seed=st.integers(0, 2**32 - 1))
def test_certificate_of_an_overloaded_grasp(grasp, seed):
    rng = np.random.default_rng(seed)
    w = -grasp.G @ rng.normal(size=grasp.size)
    force = np.linalg.norm(w[:3])
    assume(force > 1e-3 * np.linalg.norm(w))
    w *= 3.0 * grasp.fmax.sum() / force  # the contacts cannot balance this force
    g = grasp.with_wrench(w)
    s, data, z = clarabel_margin(g)
    assert s < 0
    certificate = certificate_from_duals(data, z)
    assert certificate_bound(g, certificate) > 0
    assert check(g, None, certificate).certificate_verified
    flipped = Certificate(u=-certificate.u, lam=certificate.lam)
    assert not check(g, None, flipped).certificate_verified


def test_certificate_of_the_overloaded_two_disk_hands():
    for name in ("twodisk-rest", "twodisk-soft"):
        grasp = instances.build(name).with_wrench([0, 0, -30.0, 0, 0, 0])  # > 2 × 10 N
        s, data, z = clarabel_margin(grasp)
        assert s < 0
        certificate = certificate_from_duals(data, z)
        assert check(grasp, None, certificate).certificate_verified
        # the same multipliers prove nothing about the feasible grasp at rest
        assert not check(instances.build(name), None, certificate).certificate_verified
        flipped = Certificate(-certificate.u, certificate.lam)
        assert not check(grasp, None, flipped).certificate_verified


# -- the two-disk optimum (erratum 8 of docs/errata.md) -----------------------------------


@pytest.mark.parametrize("tangential, passes", [(0.004, False), (0.001, True)])
def test_the_checker_judges_each_contacts_rows_against_its_own_fmax(tangential, passes):
    """Two 10 mN jaws carry a load through friction beside a frictionless contact of
    fmax = 10⁶ N: jaws pushing 5 mN with `tangential` N each along z. At 4 mN they slip by
    α‖p‖ − n·p = 7.2e-4 N, far beyond tol · 10 mN, though within tol · max fmax = 0.1 N."""
    jaws = [Contact((x, 0.0, 0.0), (-np.sign(x), 0.0, 0.0), "hard", 0.5, 1e-3, 1e-2,
                    (1.0, 1.0, 1.0)) for x in (-0.02, 0.02)]
    top = Contact((0.0, 0.0, 0.02), (0.0, 0.0, -1.0), "frictionless", None, 1e-9, 1e6,
                  (1.0, 1.0))
    grasp = Grasp.from_contacts("jaws", [*jaws, top],
                                external_wrench=(0, 0, 1e-3 - 2 * tangential, 0, 0, 0))
    t = np.array([5e-3, 0.0, tangential, -5e-3, 0.0, tangential, 1e-3])
    report = check(grasp, t)
    assert report.equilibrium_residual < 1e-15
    assert report.passed is passes
    if not passes:
        assert report.min_margin == pytest.approx(
            5e-3 - friction_alpha(0.5) * np.hypot(5e-3, tangential))


def test_twodisk_rest_optimum_is_the_pure_squeeze():
    grasp = instances.build("twodisk-rest")
    alpha = float(friction_alpha(0.8))

    def squeeze_cost(f):  # one finger's three terms, twice; written from eq. (12) directly
        return 2 * (0.5 / (f - 10.0) ** 2 + 0.5 / (1.0 - f) ** 2 + 0.5 / ((alpha - 1.0) * f) ** 2)

    independent = so.minimize_scalar(squeeze_cost, bounds=(1.0, 10.0), method="bounded",
                                     options={"xatol": 1e-10})
    assert round(independent.x, 4) == 7.3807
    (direction,) = grasp.equilibrium.A.T  # ker G is the squeeze alone
    assert abs(direction @ np.array([1, 0, 0, -1, 0, 0]) / np.sqrt(2)) == pytest.approx(1.0)
    squeeze = np.array([1.0, 0, 0, -1.0, 0, 0])
    ours = so.minimize_scalar(lambda f: barrier_cost(grasp, f * squeeze)[0], bounds=(1.0, 10.0),
                              method="bounded", options={"xatol": 1e-10})
    assert ours.x == pytest.approx(independent.x, abs=1e-7)
    V, g, _ = barrier_cost(grasp, independent.x * squeeze)
    assert V == pytest.approx(squeeze_cost(independent.x), rel=1e-12)
    assert abs(g @ direction) < 1e-8 * V  # stationary along ker G


# -- the grasp's record ------------------------------------------------------------------
def test_a_grasp_copies_the_arrays_it_is_built_from():
    """Grasp(...) keeps no reference to its arguments: changing them afterwards changes
    nothing; every array is read-only, models int64; a field of the wrong shape is a
    ValueError."""
    base = instances.build("fivefinger")
    given = {name: np.array(getattr(base, name)) for name, _, _ in RECORD_FIELDS}
    models = np.array(base.models)
    grasp = Grasp(name="copy", models=models, **given)
    assert grasp == Grasp(name="copy", models=base.models, **{
        name: getattr(base, name) for name, _, _ in RECORD_FIELDS})
    for array in (models, *given.values()):
        array[...] = 0
    assert np.array_equal(grasp.record, base.record, equal_nan=True)
    assert np.array_equal(grasp.models, base.models)
    assert grasp.models.dtype == np.int64 and not grasp.models.flags.writeable
    assert grasp.structure == tuple(base.models.tolist())
    with pytest.raises(ValueError):
        Grasp(name="bad", models=base.models, **given | {"fmin": given["fmin"][:-1]})
    with pytest.raises(ValueError):
        Grasp(name="bad", models=np.stack([base.models, base.models]), **given)


def test_a_grasps_float_fields_are_made_when_first_read():
    """Grasp(...) makes no view of its record (a solve from the record reads none); a
    field read is its view, made once and kept, also after unpickling; a name that is no
    field is the usual AttributeError; with_wrenches' grasps share the base's geometry
    arrays themselves."""
    base = instances.build("fivefinger")
    fields = [name for name, _, _ in RECORD_FIELDS]

    def fresh():
        return Grasp(name="lazy", models=base.models,
                     **{name: getattr(base, name) for name in fields})

    grasp = fresh()
    assert not set(vars(grasp)) & set(fields)
    assert grasp.normals is grasp.normals and np.shares_memory(grasp.normals, grasp.record)
    assert np.array_equal(grasp.weights, base.weights, equal_nan=True)
    with pytest.raises(AttributeError, match="no attribute 'nothing'"):
        _ = grasp.nothing
    copy = pickle.loads(pickle.dumps(fresh()))
    assert np.shares_memory(copy.positions, copy.record) and copy == grasp
    first, second = fresh().with_wrenches(np.ones((2, 6)))
    assert first.positions is second.positions and first.mu is second.mu
    assert np.array_equal(second.external_wrench, np.ones(6))
    assert np.shares_memory(second.external_wrench, second.record)


@settings(max_examples=50)
@given(grasp=grasps())
def test_a_grasp_record_holds_every_float_field(grasp):
    """Grasp.record is one read-only block whose views are the float fields, in
    RECORD_FIELDS order; stacked records split back into them; copies rebuild it."""
    assert not grasp.record.flags.writeable
    assert grasp.record.size == 13 * grasp.n_contacts + 9 == record_length(grasp.n_contacts)
    stacked = split_records(np.stack([np.zeros_like(grasp.record), grasp.record]),
                            grasp.n_contacts)
    for name, _, _ in RECORD_FIELDS:
        value = getattr(grasp, name)
        assert not value.flags.writeable and value.flags.c_contiguous
        assert np.shares_memory(value, grasp.record)
        assert np.array_equal(stacked[name][1], value, equal_nan=True)
    copy = pickle.loads(pickle.dumps(grasp))
    assert copy == grasp and not copy.record.flags.writeable
    moved = grasp.with_wrench(np.ones(6))
    assert np.array_equal(moved.record[-6:], np.ones(6))
    assert np.array_equal(moved.record[:-6], grasp.record[:-6], equal_nan=True)
