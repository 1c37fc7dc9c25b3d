"""``barrier:newton`` and ``barrier:newton-phase1`` against the independent oracle
(tests/oracle.py), on every built-in instance and random grasps, plus the paper's
procedure's own paths (Propositions 2 and 3, κ reductions), options, warm starts, the
pure-numpy path and the command line."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from functools import cache
from pathlib import Path

import model_helpers
import numpy as np
import oracle
import pytest
from hypothesis import assume, event, given, settings
from hypothesis import strategies as st

from gfobench.benchmarks.rows import ResultRow
from gfobench.problems import Contact, Grasp, instances
from gfobench.problems.check import check
from gfobench.problems.contacts import HARD
from gfobench.problems.cost import phi_at
from gfobench.problems.grasp import RECORD_FIELDS
from gfobench.problems.io import load
from gfobench.solvers import get
from gfobench.solvers.newton import kernels, layout_kernels, step_kernels
from gfobench.solvers.newton.solver import cost_in_y

SOLVERS = ("barrier:newton", "barrier:newton-phase1")
#: relative agreement with the oracle (the issue's targets)
V_TOL = 1e-9
FORCE_TOL = {"default": 1e-6, "high": 1e-9}
#: |s*| below this (relative to max fmax) is borderline: no verdict is required there
BORDER = 1e-6


@cache
def builtin(name: str) -> tuple[Grasp, oracle.Optimum | None]:
    grasp = instances.build(name)
    return grasp, oracle.barrier_optimum(grasp)


def force_error(t: np.ndarray, reference: np.ndarray) -> float:
    """max |t − t*| / max |t*|."""
    return float(np.max(np.abs(t - reference)) / np.max(np.abs(reference)))


def assert_matches(grasp: Grasp, result, optimum: oracle.Optimum, level: str) -> None:
    assert result.status == "optimal", result.info
    assert check(grasp, result.forces, tol=level).passed
    assert abs(result.objective - optimum.V) <= V_TOL * optimum.V
    assert abs(check(grasp, result.forces).barrier_cost - optimum.V) <= V_TOL * optimum.V
    assert force_error(result.forces, optimum.t) <= FORCE_TOL[level]


# -- built-in instances -------------------------------------------------------------------
@pytest.mark.parametrize("level", ["default", "high"])
@pytest.mark.parametrize("solver_id", SOLVERS)
@pytest.mark.parametrize("name", instances.builtin_names())
def test_builtin_instances_match_the_oracle(name, solver_id, level):
    grasp, optimum = builtin(name)
    assert optimum is not None, "every built-in instance is feasible"
    assert_matches(grasp, get(solver_id).solve(grasp, level), optimum, level)


@pytest.mark.parametrize("solver_id", SOLVERS)
def test_twodisk_rest_is_a_pure_squeeze_of_7_3807_newtons(solver_id):
    grasp = instances.build("twodisk-rest")
    t = get(solver_id).solve(grasp).forces
    p1, p2 = t[:3], t[3:]
    squeeze = 0.5 * (grasp.normals[0] @ p1 + grasp.normals[1] @ p2)
    assert round(squeeze, 4) == 7.3807
    assert np.allclose(p1, squeeze * grasp.normals[0], atol=1e-9)
    assert np.allclose(p2, squeeze * grasp.normals[1], atol=1e-9)


@pytest.mark.parametrize("kappa", [1e-4, 1e-2, 1.0])
def test_phi_is_twice_continuously_differentiable_at_minus_kappa(kappa):
    h = 1e-7 * kappa
    inner, outer = phi_at(-kappa - h, kappa), phi_at(-kappa + h, kappa)
    at = phi_at(-kappa, kappa)
    for k in range(3):
        scale = abs(at[k])
        assert abs(inner[k] - outer[k]) <= 1e-5 * scale
    assert at[0] == pytest.approx(0.5 / kappa**2, rel=1e-12)
    assert at[1] == pytest.approx(1.0 / kappa**3, rel=1e-12)
    assert at[2] == pytest.approx(3.0 / kappa**4, rel=1e-12)


@pytest.mark.parametrize("kappa", [1e-2, 2.0])
def test_the_cost_in_internal_force_coordinates(kappa):
    grasp = instances.build("fivefinger")
    y = get("barrier:newton").solve(grasp).forces @ cost_in_y(grasp, np.zeros(9))[4]
    y = y + np.linspace(-0.3, 0.3, len(y))
    V, gy, Hy, t, A = cost_in_y(grasp, y, kappa)
    assert np.allclose(grasp.G @ t + grasp.external_wrench, 0.0, atol=1e-12)
    h = 1e-6
    for k in range(len(y)):
        e = np.zeros(len(y))
        e[k] = h
        up, down = cost_in_y(grasp, y + e, kappa), cost_in_y(grasp, y - e, kappa)
        assert (up[0] - down[0]) / (2 * h) == pytest.approx(gy[k], rel=1e-6, abs=1e-9)
        assert np.allclose((up[1] - down[1]) / (2 * h), Hy[:, k], rtol=1e-5, atol=1e-7)


# -- random grasps --------------------------------------------------------------------------
MODEL_LISTS = st.lists(st.sampled_from(["hard", "soft", "frictionless"]), min_size=1,
                       max_size=5)


def verdicts(grasp: Grasp, level: str = "default") -> None:
    """Every claim of both solvers against the oracle's margin and optimum."""
    s_star = oracle.margin(grasp)
    scale = float(np.max(grasp.fmax))
    event("feasible" if s_star > BORDER * scale else
          "infeasible" if s_star < -BORDER * scale else "borderline")
    optimum = oracle.barrier_optimum(grasp) if s_star > BORDER * scale else None
    for solver_id in SOLVERS:
        result = get(solver_id).solve(grasp, level)
        report = check(grasp, result.forces, result.certificate)
        assert result.status != "optimal" or s_star > 0.0, "optimal on an infeasible grasp"
        assert result.status != "infeasible" or s_star <= 0.0, "infeasible on a feasible one"
        assert report.certificate_verified in (None, True), "a certificate the checker rejects"
        if optimum is not None and s_star > 1e-3 * scale:
            assert_matches(grasp, result, optimum, level)
        if s_star < -BORDER * scale:
            assert result.status == "infeasible" or solver_id == "barrier:newton"
        if solver_id == "barrier:newton-phase1" and s_star < -BORDER * scale:
            assert report.certificate_verified, "phase I must prove infeasibility"


@settings(max_examples=300)
@given(models=MODEL_LISTS, seed=st.integers(0, 2**31), load=st.floats(0.0, 15.0))
def test_random_grasps_agree_with_the_oracle(models, seed, load):
    verdicts(oracle.loaded_grasp(seed, models, load))


@settings(max_examples=25)
@given(models=MODEL_LISTS, seed=st.integers(0, 2**31), load=st.floats(0.0, 10.0))
def test_random_grasps_at_the_high_settings(models, seed, load):
    verdicts(oracle.loaded_grasp(seed, models, load), "high")


# -- the procedure's paths ----------------------------------------------------------------------
TWODISK_REST = instances.build("twodisk-rest")
#: vertical load at which the two-disk hand's feasible set shrinks to a point:
#: each finger's friction cone meets its force ball (2 μ fmax / √(1 + μ²))
LIMIT_LOAD = 2 * 0.8 * 10.0 / np.sqrt(1 + 0.8**2)


def test_overloaded_twodisk_is_infeasible_by_proposition_3_with_a_verified_certificate():
    grasp = TWODISK_REST.with_wrench((0, 0, -20.0, 0, 0, 0), "overloaded")
    result = get("barrier:newton").solve(grasp)
    assert result.status == "infeasible"
    assert result.info["proposition"] == 3 and result.info["box_margin"] < 0
    assert check(grasp, None, result.certificate).certificate_verified


def test_a_large_margin_takes_the_procedure_past_proposition_2():
    optimum = builtin("twodisk-w1")[1]
    grasp = instances.build("twodisk-w1")
    result = get("barrier:newton", kappa_rel=2.0).solve(grasp)
    assert result.info["proposition"] == 2 and result.info["xi"] < 2.0
    assert_matches(grasp, result, optimum, "default")


@settings(max_examples=40)
@given(models=MODEL_LISTS, seed=st.integers(0, 2**31))
def test_the_free_components_of_t_are_coordinates_of_ker_g(models, seed):
    """Proposition 3's box lives on t's free components: the r pivot columns of Gr are
    invertible, so t ↦ t_N is one-to-one on ker G (A_N nonsingular for an orthonormal
    basis A of ker G, with σ_min(A_N) = 1/‖[−B⁻¹N; I]‖ bounded by complete pivoting)."""
    grasp = oracle.loaded_grasp(seed, models, 1.0)
    GrT = np.ascontiguousarray(grasp.equilibrium.Gr.T)
    m, r = GrT.shape
    free = kernels.kernel_coordinates(GrT)
    assert len(free) == m - r and np.all(np.diff(free) > 0)
    basic = np.setdiff1d(np.arange(m), free)
    assert np.linalg.svd(GrT[basic], compute_uv=False).min() > 1e-3
    A = np.linalg.qr(GrT, mode="complete")[0][:, r:]
    if m > r:
        assert np.linalg.svd(A[free], compute_uv=False).min() > 1e-3


@pytest.mark.parametrize("name", ["sphere-n16-s0-lr0.5", "sphere-n16-s0-lr0.99",
                                  "sphere-n16-s0-lr1.01", "fivefinger"])
def test_the_loose_phase_leaves_the_minimizer_of_v_kappa_unchanged(name):
    """The loose stages (K = LOOSE_KAPPA · min fmin, ÷LOOSE_REDUCTION while outside Ω^κ̄)
    only move the start: V_κ̄ minimized after them and straight from the start agree."""
    grasp = instances.build(name) if "-lr" in name else instances.build(name)
    geo, GrT, wr, _, _, _ = kernels.prepare(grasp.record, grasp.models)
    start, _ = kernels.start_point(geo, GrT, wr)
    fmin = float(np.min(grasp.fmin))
    kappa = 1e-2 * fmin
    loose = start.copy()
    work = kernels.make_work(grasp.n_contacts, grasp.size)
    dk = kernels.null_basis(GrT, work[kernels.W_BASIS])
    steps = kernels.loose_phase(loose, kappa, kernels.LOOSE_KAPPA * fmin, 200, geo, GrT, wr, dk,
                                kernels.make_scratch(), work)
    outside = kernels.max_sigma(start, geo, kernels.make_scratch()) >= -kappa
    assert (steps > 0) == outside
    direct = start.copy()
    status_a, V_a, _, _ = kernels.minimize_from(loose, kappa, 1e-14, 200, geo, GrT, wr)
    status_b, V_b, _, _ = kernels.minimize_from(direct, kappa, 1e-14, 200, geo, GrT, wr)
    assert status_a == status_b == kernels.CONVERGED
    assert abs(V_a - V_b) <= 1e-12 * abs(V_b)
    assert np.max(np.abs(loose - direct)) <= 1e-6 * np.max(np.abs(direct))


@pytest.mark.parametrize("ratio", [1.01, 2.0])
def test_infeasible_scaling_members_are_proved_by_the_box_test(ratio):
    """Just past and far past the largest load (n = 16): Proposition 3's box, solved by
    phase I with the box's bounds, proves the margin negative at the first κ."""
    grasp = instances.build(f"sphere-n16-s0-lr{ratio:g}")
    assert oracle.margin(grasp) < 0.0
    result = get("barrier:newton").solve(grasp)
    assert result.status == "infeasible", result.info
    assert result.info["proposition"] == 3 and result.info["reductions"] == 0
    assert result.info["box_margin"] < 0.0
    assert check(grasp, None, result.certificate).certificate_verified in (None, True)


def test_the_limit_load_is_left_undecided_by_the_paper_and_then_phase_i_decides():
    """At the limit load Ω⁰ has no interior: the paper's procedure ends undetermined after
    max_reductions; by default phase I's verdict follows (borderline, or optimal within
    the checker's tolerance), the note saying so."""
    grasp = TWODISK_REST.with_wrench((0, 0, -LIMIT_LOAD, 0, 0, 0), "limit")
    paper = get("barrier:newton[fallback=false]").solve(grasp)
    assert paper.status == "failed" and paper.info["reason"] == "undetermined"
    assert paper.info["reductions"] == 4
    phase1 = get("barrier:newton-phase1").solve(grasp)
    assert phase1.status in ("failed", "optimal")
    result = get("barrier:newton").solve(grasp)
    assert result.status == phase1.status
    assert result.info["fallback"].endswith(": undetermined")
    assert result.iterations == paper.iterations + phase1.iterations


#: grasps whose force limits span 1e3 to 2e4 (fmax / min fmin), from an outside audit, on
#: which barrier:newton's Newton systems of V_κ failed (singular); the feasible ones but
#: the n22 are near the boundary (load ratio 0.999: s* 2e-6 … 8e-6 of max fmax)
WIDE = sorted((Path(__file__).parent / "data" / "wide").glob("*.json"))


@pytest.mark.parametrize("path", WIDE, ids=[p.stem for p in WIDE])
def test_grasps_with_wide_force_ranges_are_decided(path):
    """The verdict is the oracle's margin's sign, proved (checker-passing forces or a
    verified certificate). The infeasible ones are decided by phase I once the Newton
    system of V_κ at small κ fails (the violated pieces' curvature 3/κ⁴ beside the
    rest is beyond double precision): info["fallback"] and the message say so."""
    grasp = load(path)
    feasible = oracle.margin(grasp) > 0.0
    for time_limit in (None, 60.0):  # the fast path, and the general one under a limit
        result = get("barrier:newton").solve(grasp, time_limit=time_limit)
        report = check(grasp, result.forces, result.certificate)
        if feasible:
            assert result.status == "optimal" and report.passed, result.info
        else:
            assert result.status == "infeasible" and report.certificate_verified, result.info
        if "fallback" in result.info:
            assert result.info["message"].startswith("phase I's verdict after V_κ at κ = ")


def test_a_wide_force_range_reaches_the_rounding_floor_without_phase_i():
    """fmax / min fmin ≈ 2e4: the decrement falls 1.1e-7 V → −3e-9 V, noise above NEAR·V
    after a full step that already squared it below the stopping rule; that is the
    rounding floor, not a singular system, for V_κ (barrier:newton) and V_0 (phase1)."""
    grasp = load(Path(__file__).parent / "data" / "wide" / "feasible-frictionless-n22.json")
    for solver_id in ("barrier:newton[fallback=false]", "barrier:newton-phase1"):
        result = get(solver_id).solve(grasp)
        assert result.status == "optimal", (solver_id, result.info)
        assert check(grasp, result.forces).passed


@pytest.mark.parametrize("name", ["feasible-hard-n8", "feasible-frictionless-n10",
                                  "feasible-frictionless-n16", "feasible-frictionless-n40"])
def test_a_step_that_lost_its_descent_is_taken_again_in_least_squares_form(name):
    """Block curvatures spanning beyond double precision (fmax / min fmin 6e3 … 2e4 beside
    an active quadratic piece) made the Schur step's decrement negative mid-iteration
    (−1.2e-2 V): V_κ's minimization and phase I's of V_0 ended singular. Taken again by
    lsq_step, both reach the optimum, and the two procedures agree on V_0."""
    grasp = load(Path(__file__).parent / "data" / "wide" / f"{name}.json")
    newton = get("barrier:newton[fallback=false]").solve(grasp)
    phase1 = get("barrier:newton-phase1").solve(grasp)
    for result in (newton, phase1):
        assert result.status == "optimal", result.info
        assert check(grasp, result.forces).passed
    assert newton.objective == pytest.approx(phase1.objective, rel=1e-9)


def test_without_the_fallback_the_procedure_without_a_verdict_is_a_failed_result():
    """s* = −3.8e-7 max fmax: no box of Proposition 3 proves it infeasible (its test asks
    for s* < −1e-6 max fmax), so the paper's procedure ends undetermined: without the
    fallback a failed result whose row's message is the reason (the backend gives no
    message); with it, phase I's gap proves the grasp infeasible, with a certificate the
    checker verifies, and the row's message says that phase I decided."""
    grasp = load(Path(__file__).parent / "data" / "wide" / "infeasible-hard-n5.json")
    assert oracle.margin(grasp) < -1e-7 * grasp.force_scale
    result = get("barrier:newton[fallback=false]").solve(grasp)
    assert result.status == "failed" and result.info["reason"] == "undetermined"
    assert "fallback" not in result.info
    row = ResultRow.from_result(grasp, result, check(grasp, None))
    assert row.message == "undetermined"
    decided = get("barrier:newton").solve(grasp)
    row = ResultRow.from_result(grasp, decided, check(grasp, None, decided.certificate))
    assert decided.status == "infeasible" and row.certificate_verified
    assert decided.info["fallback"].endswith(": undetermined")
    assert row.message == decided.info["fallback"]


@pytest.mark.parametrize("solver_id", SOLVERS)
def test_wrench_outside_range_is_infeasible_at_once(solver_id):
    grasp = TWODISK_REST.with_wrench((0, 0, 0, 0.1, 0, 0), "torque about the contact line")
    result = get(solver_id).solve(grasp)
    assert result.status == "infeasible" and result.iterations is None
    assert np.all(result.certificate.lam[np.isfinite(result.certificate.lam)] == 0)
    assert check(grasp, None, result.certificate).certificate_verified


@pytest.mark.parametrize("solver_id", SOLVERS)
def test_a_trivial_kernel_is_an_ordinary_case(solver_id):
    contact = Contact((0.0, 0.0, 0.0), (0.0, 0.0, 1.0), "hard", 0.5, 1.0, 10.0, (1, 1, 1))
    grasp = Grasp.from_contacts("one finger", [contact], (0, 0, 0), (0.5, 0, -5.0, 0, 0, 0))
    result = get(solver_id).solve(grasp)
    assert result.status == "optimal"
    assert np.allclose(result.forces, [-0.5, 0.0, 5.0], atol=1e-12)
    assert result.objective == pytest.approx(oracle.barrier_optimum(grasp).V, rel=V_TOL)


# -- the solvers' coordinates: a soft contact's torsion as m/e -----------------------------
def with_torsion(grasp: Grasp, torsion: float) -> Grasp:
    """``grasp`` with every soft contact's torsion coefficient μ_τ = ``torsion`` [m]."""
    fields = {name: getattr(grasp, name) for name, _, _ in RECORD_FIELDS}
    fields["torsion"] = np.where(np.isnan(grasp.torsion), np.nan, torsion)
    return Grasp(name=grasp.name, models=grasp.models, **fields)


@settings(max_examples=40)
@given(models=MODEL_LISTS, seed=st.integers(0, 2**31))
def test_the_torsion_coordinates_describe_the_same_equilibrium_set(models, seed):
    """t = D t̃ maps {G̃r t̃ + w̃r = 0} onto {G t + w = 0}, G̃r has orthonormal rows and T̃
    maps its multipliers: yᵀ(G̃r t̃ + w̃r) = (T̃ y)ᵀ(G D t̃ + w) for every t̃ and y."""
    grasp = oracle.loaded_grasp(seed, models, 1.0)
    geo, GrT, wr, T, _, _ = kernels.prepare(grasp.record, grasp.models)
    GrT_s, wr_s, T_s, D = kernels.torsion_coordinates(geo, GrT, wr, T)
    soft = grasp.models == 1
    assert np.all(geo[layout_kernels.GEO_E][soft] == 1.0)
    if not soft.any():
        assert GrT_s is GrT and wr_s is wr and T_s is T and D.size == 0
        return
    assert np.allclose(D[grasp.offsets[:-1][soft] + 3], grasp.torsion[soft] / grasp.mu[soft])
    assert np.allclose(GrT_s.T @ GrT_s, np.eye(GrT.shape[1]), atol=1e-12)
    rng = np.random.default_rng(seed)
    t_s, y = rng.normal(size=grasp.size), rng.normal(size=GrT.shape[1])
    left = y @ (GrT_s.T @ t_s + wr_s)
    right = (T_s @ y) @ (grasp.G @ (D * t_s) + grasp.external_wrench)
    assert left == pytest.approx(right, rel=1e-8, abs=1e-10 * (1 + abs(left)))
    if grasp.equilibrium.in_range:
        t_s -= GrT_s @ (GrT_s.T @ t_s + wr_s)
        assert check(grasp, D * t_s).equilibrium_residual < 1e-10


@pytest.mark.parametrize("solver_id", SOLVERS)
def test_a_soft_contact_of_the_least_torsion_coefficient_is_solved(solver_id):
    """twodisk-soft at μ_τ = 1e-9 m, the format's least: the torsion's curvature is
    1/e² ≈ 6e17 beside the forces' in t, and both solvers ended 'iteration limit' there
    before they ran in t̃ (the oracle's V_0 = 0.5526…)."""
    grasp = with_torsion(instances.build("twodisk-soft"), 1e-9)
    optimum = oracle.barrier_optimum(grasp)
    assert_matches(grasp, get(solver_id).solve(grasp), optimum, "default")


#: a soft contact with μ_τ = 1e-7 m and three hard ones on a 4 cm sphere: margin s* =
#: 87.6 N, which phase I had certified as s* ≤ −1.05e4 N from a negative decrement
SOFT_AND_HARD = Grasp.from_contacts("soft-and-hard", [
    Contact((0.009587538405273164, -0.024659260072585558, 0.03),
            (-0.2396884601318291, 0.6164815018146389, -0.75), "soft", 0.5, 1.0, 1000.0,
            (1.0, 1.0, 1.0), 1e-7),
    Contact((-0.034732249361855996, 0.017136827427089704, 0.01),
            (0.8683062340463998, -0.4284206856772426, -0.25), "hard", 0.5, 1.0, 1000.0,
            (1.0, 1.0, 1.0)),
    Contact((0.037186240346521994, 0.010825134128069713, -0.01),
            (-0.9296560086630499, -0.27062835320174283, 0.25), "hard", 0.5, 1.0, 1000.0,
            (1.0, 1.0, 1.0)),
    Contact((-0.013736176373005768, -0.022612329792608236, -0.03),
            (0.3434044093251442, 0.5653082448152059, 0.75), "hard", 0.5, 1.0, 1000.0,
            (1.0, 1.0, 1.0)),
], external_wrench=(0.0, 0.0, -2.0, 0.0, 0.0, 0.0))


def test_phase1_finds_the_margin_of_a_soft_contact_of_small_torsion():
    grasp = SOFT_AND_HARD
    result = get("barrier:newton-phase1").solve(grasp)
    assert_matches(grasp, result, oracle.barrier_optimum(grasp), "default")


def test_phase1_claims_no_margin_bound_that_the_margin_contradicts():
    """Two 10 mN jaws overloaded 1.1×, a frictionless contact of fmin = 1e-9 N on top:
    phase I started 1e-9 N inside the worst row (τ₀ = 2e9), and its broken first
    centring claimed s* ≤ −6.6e-4 N where s* = −1.56e-4 N. Its claim s + γ must bound
    the margin from above, and the certificate must hold."""
    jaws = [Contact((x, 0.0, 0.0), (-np.sign(x), 0.0, 0.0), "hard", 0.5, 1e-3, 1e-2,
                    (1.0, 1.0, 1.0)) for x in (-0.02, 0.02)]
    top = Contact((0.0, 0.0, 0.02), (0.0, 0.0, -1.0), "frictionless", None, 1e-9, 1e-2,
                  (1.0, 1.0))
    grasp = Grasp.from_contacts("jaws", [*jaws, top],
                                external_wrench=(0, 0, -0.00983869799878271, 0, 0, 0))
    s_star = oracle.margin(grasp)
    assert -2e-4 < s_star < -1e-4
    result = get("barrier:newton-phase1").solve(grasp)
    assert result.status == "infeasible"
    assert check(grasp, None, result.certificate).certificate_verified
    assert result.info["phase1_margin"] + result.info["phase1_gap"] >= s_star - 1e-12


def test_options_and_warm_start_are_recorded():
    rest = get("barrier:newton").solve(TWODISK_REST)
    grasp = instances.build("twodisk-w1")
    solver = get("barrier:newton", m=4.0, max_reductions=2)
    cold, warm = solver.solve(grasp), solver.solve(grasp, warm_start=rest)
    assert cold.info["options"] == {"kappa_rel": 1e-2, "m": 4.0, "max_reductions": 2,
                                    "max_iterations": 200, "safety": 10.0,
                                    "fallback": True}
    assert cold.info["settings"] == "default"
    assert (cold.info["warm_start"], warm.info["warm_start"]) == (False, True)
    # two answers of the stopping rule from different starts (the warm one through the
    # general path, the cold one through the two-contact kernel): each within
    # eps·sqrt(2V/∂²V) of t* (V − V* ≲ eps² V after the last full step), here ≈ 9e-12
    assert force_error(warm.forces, cold.forces) <= 2e-11
    bad = solver.solve(grasp, warm_start=np.ones(5))
    assert bad.status == "failed" and "warm_start" in bad.info["message"]


@pytest.mark.parametrize("options", [{"m": 1.0}, {"kappa_rel": 0.0}, {"max_reductions": -1},
                                     {"max_iterations": 0}, {"safety": 0.5}])
def test_bad_options_are_refused(options):
    with pytest.raises(ValueError):
        get("barrier:newton", **options)


# -- the compiled reduction (pivoted QR at full rank, else the Jacobi SVD) -----------------
def _reductions_agree(G, w, scale):
    from gfobench.problems import equilibrium

    lapack = equilibrium.reduce_equilibrium(G, w, scale)
    jacobi = equilibrium.reduce_equilibrium(G, w, scale, True)
    rank, Gr, wr, t_p, residual, u, T = jacobi
    assert rank == lapack[0]
    assert np.allclose(Gr @ Gr.T, np.eye(rank), atol=1e-14)
    # the same row space and equations (another orthonormal basis of it)
    assert np.allclose(Gr.T @ Gr, lapack[1].T @ lapack[1], atol=1e-13)
    assert np.allclose(Gr.T @ wr, lapack[1].T @ lapack[2], atol=1e-12 * (1 + np.abs(w).max()))
    assert np.allclose(t_p, lapack[3], atol=1e-12 * (1 + np.abs(w).max()))
    assert residual == pytest.approx(lapack[4], abs=1e-14)
    assert np.allclose(u, lapack[5], atol=1e-12 * (1 + np.abs(w).max()))
    assert np.allclose(T @ Gr, lapack[6] @ lapack[1], atol=1e-12)


def test_jacobi_reduction_matches_lapack():
    rng = np.random.default_rng(3)
    for m in (1, 2, 4, 6, 7, 12, 24):
        for deficient in (False, True):
            G = rng.standard_normal((6, m))
            if deficient and m > 2:
                G[:, -1] = 0.3 * G[:, 0] + G[:, 1]
                G[5] = 2.0 * G[4] - G[3]
            _reductions_agree(G, rng.standard_normal(6), np.array([1, 1, 1, 2, 2, 2.0]))
    for name in instances.builtin_names():
        g = instances.build(name)
        _reductions_agree(g.G, g.external_wrench, g.scale)


@given(grasp=model_helpers.grasps(max_contacts=6))
def test_the_kernels_read_a_grasp_record_in_its_layout(grasp):
    """kernels.grasp_fields (the kernels' reading of Grasp.record) gives every float field of
    the grasp, in RECORD_FIELDS order."""
    fields = kernels.grasp_fields(grasp.record, grasp.n_contacts)
    assert len(fields) == len(RECORD_FIELDS)
    for (name, _, _), value in zip(RECORD_FIELDS, fields, strict=True):
        assert np.array_equal(value, getattr(grasp, name), equal_nan=True), name


# -- the pure-numpy path ----------------------------------------------------------------------
NUMPY_CASES = """
import json, sys
import numpy as np
sys.path.insert(0, {tests!r})
import oracle
from gfobench.problems import instances
from gfobench.solvers import get
grasps = [instances.build(n) for n in ("twodisk-rest", "twodisk-soft", "nosecone")]
grasps.append(oracle.loaded_grasp(3, ["soft", "frictionless", "hard"], 4.0))
grasps.append(instances.build("twodisk-rest").with_wrench((0, 0, -20.0, 0, 0, 0)))
out = []
for solver_id in ("barrier:newton", "barrier:newton-phase1"):
    for g in grasps:
        r = get(solver_id).solve(g)
        out.append([r.status, None if r.forces is None else r.forces.tolist(), r.iterations,
                    r.info.get("proposition")])
print(json.dumps(out))
"""


def test_numba_and_numpy_paths_agree():
    script = NUMPY_CASES.format(tests=os.path.dirname(__file__))
    runs = {}
    for jit in ("0", "1"):
        env = dict(os.environ, NUMBA_DISABLE_JIT=jit)
        done = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True,
                              text=True, check=True)
        runs[jit] = json.loads(done.stdout.strip().splitlines()[-1])
    # a Proposition-3 verdict's count includes the Δk grid, whose dŷ/dξ solves a system
    # with curvatures 3/ξ⁴ that amplifies the paths' rounding differences (loaded-3: the
    # same t_ξ bitwise, dŷ/dξ 1e-8 relative apart), so only its verdict is compared
    for compiled, plain in zip(runs["0"], runs["1"], strict=True):
        assert compiled[0] == plain[0] and compiled[3] == plain[3]
        if compiled[3] != 3:
            assert compiled[2] == plain[2]
        if compiled[1] is not None:
            assert force_error(np.array(plain[1]), np.array(compiled[1])) <= 1e-12


# -- the command line -------------------------------------------------------------------------
def test_solve_command_reports_the_oracle_optimum(tmp_path):
    cli = pytest.importorskip("gfobench.benchmarks.cli")
    from typer.testing import CliRunner

    from gfobench.problems import save

    grasp, optimum = builtin("twodisk-rest")
    path = tmp_path / "twodisk-rest.json"
    save(grasp, path)
    run = CliRunner().invoke(cli.app, ["solve", str(path), "--solver", "barrier:newton",
                                       "--settings", "high", "--json"])
    assert run.exit_code == 0, run.output
    record = json.loads(run.output.strip().splitlines()[-1])
    assert record["status"] == "optimal" and record["solver"] == "barrier:newton"
    assert record["barrier_cost"] == pytest.approx(optimum.V, rel=V_TOL)
    assert np.allclose(np.ravel(record["forces"]), optimum.t, atol=1e-9)
    info = record["info"]
    assert info["settings"] == "high" and info["warm_start"] is False
    assert info["options"] == {"kappa_rel": 0.01, "m": 10.0, "max_reductions": 4,
                               "max_iterations": 200, "safety": 10.0,
                               "fallback": True}
    assert info["kappa"] == pytest.approx(0.01 * float(np.min(grasp.fmin)))
    assert info["proposition"] == 2 and info["reductions"] == 0


# -- the two Newton steps ---------------------------------------------------------------------
@settings(max_examples=100)
@given(grasp=model_helpers.grasps(max_contacts=4), kappa_rel=st.sampled_from([1e-2, 1.0]))
def test_the_null_space_step_is_the_schur_step(grasp, kappa_rel):
    """Where dim ker G ≤ rank G, minimize steps through the reduced Hessian in a basis A of
    ker G: A is orthonormal and in ker G, its step solves the reduced Newton system to
    rounding, and step and decrement are the Schur step's where H is well conditioned
    (an active quadratic piece of V_κ̄ at the start, curvature 3/κ̄⁴, leaves the Schur
    step refined only to about 1e-5)."""
    geo, GrT, wr, _, _, _ = kernels.prepare(grasp.record, grasp.models)
    m, r = GrT.shape
    work = kernels.make_work(grasp.n_contacts, m)
    A = work[kernels.W_BASIS]
    dk = kernels.null_basis(GrT, A)
    assume(dk >= 0)
    event(f"dim ker G = {dk}")
    assert dk == m - r
    assert np.allclose(A[:, :dk].T @ A[:, :dk], np.eye(dk), rtol=0, atol=1e-14)
    assert np.allclose(GrT.T @ A[:, :dk], 0.0, rtol=0, atol=1e-14)
    t, zero_force = kernels.start_point(geo, GrT, wr)
    assume(zero_force < 0)
    g, Hb = work[kernels.W_GRAD], work[kernels.W_HESS]
    kernels.barrier_derivatives(t, kappa_rel * grasp.fmin.min(), geo, kernels.make_scratch(), g, Hb)
    ok, lam2 = kernels.null_space_step(g, Hb, A, dk, geo, work)
    step = work[kernels.W_STEP].copy()
    assert ok
    if dk == 0:  # no internal forces: t is the only equilibrium, the step is zero
        assert lam2 == 0.0 and not step.any()
        return
    basis = A[:, :dk]
    H = np.zeros((m, m))
    for i, (start, stop) in enumerate(zip(grasp.offsets[:-1], grasp.offsets[1:], strict=True)):
        H[start:stop, start:stop] = Hb[i, :stop - start, :stop - start]
    reduced = basis.T @ H @ basis
    dy = basis.T @ step
    assert np.allclose(basis @ dy, step, rtol=0, atol=1e-14 * np.abs(step).max())
    scale = np.abs(reduced).max() * np.abs(dy).max() + np.abs(basis.T @ g).max()
    assert np.abs(reduced @ dy + basis.T @ g).max() <= 1e-12 * scale
    assert lam2 == pytest.approx(-g @ step, rel=1e-14)
    ok, lam2_schur, _ = kernels.kkt_step(g, np.zeros(r), Hb.copy(), GrT, geo, work, np.zeros(m),
                                         0.0, 1.0)
    assert ok
    if kappa_rel == 1.0:  # no stiff quadratic piece: the Schur step is accurate too
        assert np.allclose(step, work[kernels.W_STEP], rtol=0,
                           atol=1e-8 * np.abs(work[kernels.W_STEP]).max())
        assert lam2 == pytest.approx(lam2_schur, rel=1e-8, abs=1e-300)


@settings(max_examples=60)
@given(grasp=model_helpers.grasps(max_contacts=8), kappa_rel=st.sampled_from([1e-2, 1.0]))
def test_the_least_squares_step_is_the_newton_step(grasp, kappa_rel):
    """lsq_step solves the step's system — Δt in {Gr Δt = 0} with H Δt + g in the row
    space of Gr — to rounding, its decrement −gᵀΔt is positive, it is the same from its own
    block factors and from kkt_step's, and it is kkt_step's where H is well conditioned."""
    geo, GrT, wr, _, _, _ = kernels.prepare(grasp.record, grasp.models)
    m, r = GrT.shape
    assume(m > r)
    work = kernels.make_work(grasp.n_contacts, m)
    t, zero_force = kernels.start_point(geo, GrT, wr)
    assume(zero_force < 0)
    g, Hb = work[kernels.W_GRAD], work[kernels.W_HESS]
    kernels.barrier_derivatives(t, kappa_rel * grasp.fmin.min(), geo, kernels.make_scratch(), g, Hb)
    H = np.zeros((m, m))
    for i, (start, stop) in enumerate(zip(grasp.offsets[:-1], grasp.offsets[1:], strict=True)):
        H[start:stop, start:stop] = Hb[i, :stop - start, :stop - start]
    lam2 = step_kernels.lsq_step(g, Hb.copy(), GrT, geo, work, True)
    step = work[kernels.W_STEP].copy()
    assert lam2 > 0.0 and lam2 == pytest.approx(-g @ step, rel=1e-14)
    assert np.abs(GrT.T @ step).max() <= 1e-12 * np.abs(step).max()
    residual = H @ step + g
    residual -= GrT @ (GrT.T @ residual)  # its part in ker Gr
    assert np.abs(residual).max() <= 1e-9 * (np.abs(H @ step).max() + np.abs(g).max())
    factors = Hb.copy()
    ok, lam2_schur, _ = kernels.kkt_step(g, np.zeros(r), factors, GrT, geo, work, np.zeros(m),
                                         0.0, 1.0)
    assert ok
    schur = work[kernels.W_STEP].copy()
    assert step_kernels.lsq_step(g, factors, GrT, geo, work, False) == lam2
    assert np.array_equal(work[kernels.W_STEP], step)
    if kappa_rel == 1.0:  # no stiff quadratic piece: the Schur step is accurate too
        assert np.allclose(step, schur, rtol=0, atol=1e-8 * np.abs(schur).max())
        assert lam2 == pytest.approx(lam2_schur, rel=1e-8)


#: grasps of 3 … 8 hard contacts: at full rank (r = 6) their borderless step takes
#: step_kernels._hard_schur6
HARD_GRASPS = st.builds(
    lambda n, layout, seed: model_helpers.random_grasp(np.random.default_rng(seed),
                                                       ["hard"] * n, layout),
    st.integers(3, 8), st.sampled_from(model_helpers.LAYOUTS), st.integers(0, 2**32 - 1))


@settings(max_examples=80)
@given(grasp=st.one_of(model_helpers.grasps(max_contacts=6), HARD_GRASPS),
       kappa_rel=st.sampled_from([1e-2, 1.0]), c_scale=st.sampled_from([0.0, 1e-3]))
def test_the_borderless_schur_step_is_the_bordered_one(grasp, kappa_rel, c_scale):
    """kkt_step without a border skips the border's (zero) terms, and for hard contacts at
    r = 6 sums S's shares in scalars (step_kernels._hard_schur6): the same ok, λ², Δt and
    ν to the bit as the general body with the border's terms (kkt_step with the border
    (b, g_s, h_ss) = (0, 0, 2), whose Δt and ν are the borderless ones), on mixed and
    all-hard grasps, with and without an equality residual c."""
    geo, GrT, wr, _, _, _ = kernels.prepare(grasp.record, grasp.models)
    m, r = GrT.shape
    t, zero_force = kernels.start_point(geo, GrT, wr)
    assume(zero_force < 0)
    event(f"r = {r}, all hard: {bool((grasp.models == HARD).all())}")
    work = kernels.make_work(grasp.n_contacts, m)
    general = kernels.make_work(grasp.n_contacts, m)
    g, Hb = work[kernels.W_GRAD], work[kernels.W_HESS]
    kernels.barrier_derivatives(t, kappa_rel * grasp.fmin.min(), geo, kernels.make_scratch(),
                                g, Hb)
    c = c_scale * np.arange(1.0, r + 1.0)
    expected = kernels.kkt_step(g, c, Hb.copy(), GrT, geo, general, np.zeros(m), 0.0, 2.0)
    got = kernels.kkt_step(g, c, Hb.copy(), GrT, geo, work, np.zeros(m), 0.0, 1.0)
    assert got[0] == expected[0]
    assert np.array_equal(got[1:], expected[1:], equal_nan=True)
    for slot in (layout_kernels.W_STEP, layout_kernels.W_NU):
        assert np.array_equal(work[slot], general[slot], equal_nan=True)


@settings(max_examples=80)
@given(r=st.integers(1, 6), seed=st.integers(0, 2**32 - 1),
       bad=st.sampled_from([None, np.inf, -np.inf, np.nan, 0.0]), where=st.integers(0, 20))
def test_the_borderless_factor_check_is_the_solve_of_zeros(r, seed, bad, where):
    """Without a border the Schur step skips z2 = S⁻¹ 0 (step_kernels._kkt_factor) and
    fails where that solve would have given NaN: _finite_factor is False exactly there,
    for factors with an infinite, NaN or zero entry anywhere in their lower triangle."""
    from gfobench.solvers.newton import step_kernels

    rng = np.random.default_rng(seed)
    L = np.tril(rng.normal(size=(6, 6)))
    L[np.diag_indices(6)] = np.abs(np.diag(L)) + 0.1
    if bad is not None:
        rows, cols = np.tril_indices(r)
        L[rows[where % rows.size], cols[where % rows.size]] = bad
    x = np.zeros(6)
    step_kernels._schur_solve(L, r, x)
    assert step_kernels._finite_factor(L, r) == (not np.isnan(x[:r]).any())


def test_large_grasps_keep_the_schur_step():
    """dim ker G > rank G (m > 12): no null-space basis is formed."""
    grasp = instances.build("sphere-n8-s0-lr0.5")
    work = kernels.make_work(grasp.n_contacts, grasp.size)
    GrT = np.ascontiguousarray(grasp.equilibrium.Gr.T)
    assert kernels.null_basis(GrT, work[kernels.W_BASIS]) == -1


# -- the speed script (its figures are judged by people, never here) --------------------------
def test_the_speed_script_runs_and_reports_every_figure(tmp_path):
    """A tiny run of ``python -m gfobench.benchmarks.speed``: every instance solved, the
    batch's forces all optimal and passing the checker, solve_batch and solve_arrays
    agreeing bitwise — no timing is asserted."""
    out = tmp_path / "speed.json"
    run = subprocess.run([sys.executable, "-m", "gfobench.benchmarks.speed", "--repeats", "1",
                          "--batch", "50", "--batch-repeats", "2", "--infeasible-repeats", "1",
                          "--json", str(out)],
                         capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stderr
    assert "solves/s from Grasps" in run.stdout
    figures = json.loads(out.read_text())
    assert [row["instance"] for row in figures["single"]][:3] == [
        "twodisk-rest", "twodisk-w1", "twodisk-w2"]
    assert all(row["ratio"] > 0 and row["ratio_cold"] > 0 and row["iterations"] > 0
               and row["ratio_built"] > 0 and row["ratio_evicted"] > 0
               for row in figures["single"])
    assert figures["tracking"]["tracker"] > 0 and figures["tracking"]["osqp"] > 0
    assert [row["n"] for row in figures["step"]] == [4, 8, 16, 32, 64, 128, 256]
    assert all(row["step_s"] > 0 for row in figures["step"])
    assert {row["n"] for row in figures["infeasible"]} == {16, 32, 64, 128, 256}
    assert all(row["verdicts"]["barrier:newton"] == ["infeasible"]
               for row in figures["infeasible"])
    batch = figures["batch"]
    assert batch["count"] == batch["optimal"] == batch["checker_passed"] == 50
    assert batch["agree"] and batch["repeats"] == 2


def test_the_speed_script_runs_only_the_sections_asked_for(tmp_path):
    """``--only tracking`` measures and prints the tracking rows alone; an unknown section
    is one line of usage error, exit code 2."""
    out = tmp_path / "speed.json"
    run = subprocess.run([sys.executable, "-m", "gfobench.benchmarks.speed", "--only",
                          "tracking", "--json", str(out)],
                         capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stderr
    assert set(json.loads(out.read_text())) == {"tracking"}
    assert "solves/s" not in run.stdout
    bad = subprocess.run([sys.executable, "-m", "gfobench.benchmarks.speed", "--only", "nope"],
                         capture_output=True, text=True, timeout=600)
    assert bad.returncode == 2 and "unknown section nope" in bad.stderr
    assert "Traceback" not in bad.stderr
