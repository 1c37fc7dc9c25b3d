"""Built-in instances, random families and the load profiles."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from model_helpers import clarabel_margin

from gfobench.problems import families, instances
from gfobench.problems.analysis import closure_margin
from gfobench.problems.contacts import MODEL_CODES

TWODISK_JACOBIAN = [[-0.13, 0], [0, 0], [0, 0], [0, -0.13], [0, 0], [0, 0]]


# -- built-ins ---------------------------------------------------------------------------


def test_builtin_names_and_descriptions():
    assert instances.builtin_names() == [
        "twodisk-rest", "twodisk-w1", "twodisk-w2", "twodisk-soft", "nosecone", "fivefinger",
    ]
    for name in instances.builtin_names():
        line = instances.describe(name)
        assert line and "\n" not in line
        assert instances.build(name).name == name


@pytest.mark.parametrize(
    ("name", "model", "wrench"),
    [
        ("twodisk-rest", "hard", [0, 0, 0, 0, 0, 0]),
        ("twodisk-w1", "hard", [0, 0, -10.0, 0, 0, 0]),
        ("twodisk-w2", "hard", [-6.0, 0, 0, 0, 0, 0]),
        ("twodisk-soft", "soft", [0, 0, 0, 0, 0, 0]),
    ],
)
def test_twodisk_matches_the_paper(name, model, wrench):
    g = instances.build(name)
    assert g.positions.tolist() == [[0.0, 0.13, 0.045], [0.035, 0.13, 0.045]]
    assert g.normals.tolist() == [[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]]
    assert g.reference_point.tolist() == [0.0175, 0.13, 0.045]
    assert g.external_wrench.tolist() == wrench
    assert g.models.tolist() == [MODEL_CODES[model]] * 2
    assert g.mu.tolist() == [0.8, 0.8]
    assert g.fmin.tolist() == [1.0, 1.0] and g.fmax.tolist() == [10.0, 10.0]
    assert g.weights.tolist() == [[1.0] * 3] * 2
    J = g.hand.jacobian
    assert g.hand.joint_inertia is None and g.hand.object_inertia is None
    if model == "hard":
        assert g.G.shape == (6, 6)
        assert J.tolist() == TWODISK_JACOBIAN
    else:
        assert g.G.shape == (6, 8)
        assert g.torsion.tolist() == [0.005, 0.005]
        assert J.shape == (8, 2)
        assert J[[0, 1, 2, 4, 5, 6]].tolist() == TWODISK_JACOBIAN
        assert J[[3, 7]].tolist() == [[0.0, 0.0], [0.0, 0.0]]  # zero torsion rows


def test_revolute_jacobian_is_the_velocity_of_each_contact():
    """Rotating joint k by a small angle moves its contact by J's column, to first order."""
    g = instances.build("twodisk-rest")
    J = g.hand.jacobian
    angle = 1e-7
    for k, (origin, contact) in enumerate(zip(instances.TWODISK_JOINTS, g.positions,
                                              strict=True)):
        c, s = np.cos(angle), np.sin(angle)
        rotation = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])  # about z
        moved = origin + rotation @ (contact - np.asarray(origin))
        assert np.allclose((moved - contact) / angle, J[3 * k : 3 * k + 3, k], atol=1e-8)


def test_nosecone_matches_lobo_et_al():
    g = instances.build("nosecone")
    j = np.arange(5)
    x, y = 0.3 + np.cos(2 * np.pi * j / 5), np.sin(2 * np.pi * j / 5)
    assert np.allclose(g.positions, np.column_stack([x, y, x**2 + y**2]), rtol=0, atol=1e-15)
    normals = np.column_stack([-2 * x, -2 * y, np.ones(5)])
    assert np.allclose(g.normals, normals / np.linalg.norm(normals, axis=1, keepdims=True))
    assert np.allclose(np.linalg.norm(g.normals, axis=1), 1.0, atol=1e-15)
    assert g.mu.tolist() == [0.3] * 5
    assert g.fmin.tolist() == [0.01] * 5 and g.fmax.tolist() == [1.0] * 5
    assert g.external_wrench.tolist() == [0, 0, -1.0, 0, 0, 0]
    assert g.reference_point.tolist() == [0, 0, 0] and g.hand is None


def test_nosecone_is_feasible_by_a_hair():
    s, _, _ = clarabel_margin(instances.build("nosecone"))
    assert s == pytest.approx(0.0048, abs=5e-5)


def test_fivefinger_matches_its_documented_geometry():
    g = instances.build("fivefinger")
    theta = np.radians([0, 0, 0, 0, 180])
    phi = np.radians([30, 10, -10, -30, 0])
    d = np.column_stack([np.cos(theta) * np.cos(phi), np.sin(theta) * np.cos(phi), np.sin(phi)])
    assert np.allclose(g.positions, 0.04 * d, atol=1e-16)
    assert np.allclose(g.normals, -d)
    assert g.mu.tolist() == [0.8] * 5
    assert g.fmin.tolist() == [1.0] * 5 and g.fmax.tolist() == [30.0] * 5
    assert g.external_wrench.tolist() == [0, 0, -2.943, 0, 0, 0]
    assert g.external_wrench[2] == pytest.approx(-0.3 * 9.81)


def test_unknown_names_are_refused_with_the_naming_schemes():
    for name in ("twodisk", "sphere-n1-s0", "sphere-n257-s0", "sphere-n08-s1", "cube-n8-s1",
                 "sphere-n8-s-1", "sphere-n8"):
        with pytest.raises(KeyError) as error:
            instances.build(name)
        message = str(error.value)
        assert message.startswith(f"unknown instance '{name}'")
        assert "twodisk-rest" in message and "sphere-n<N>-s<SEED>" in message
        with pytest.raises(KeyError):
            instances.describe(name)
    assert "2…256, got 257" in str(pytest.raises(KeyError, instances.build, "box-n257-s0").value)


# -- families ----------------------------------------------------------------------------


def test_families_and_their_descriptions():
    described = instances.families()
    shapes = ["sphere", "box", "cylinder"]
    assert list(described) == shapes + [f"{s}-{v}" for s in shapes
                                        for v in ("soft", "frictionless", "mixed")]
    for family, line in described.items():
        for fragment in ("2…256", "3–8 cm", "fmin 0.5–1.0 N", "fmax 10–30 N",
                         "0.1–1.0 kg", "20%", "0.02 N·m", f"{family}-n<N>-s<SEED>"):
            assert fragment in line
        assert ("μ 0.3–1.0" in line) == ("frictionless" not in family)  # μ unused there
        assert ("μ_τ 2–8 mm" in line) == family.endswith(("-soft", "-mixed"))
    members = instances.family_members("box", 6)
    assert members == ["box-n4-s0", "box-n8-s0", "box-n16-s0", "box-n32-s0", "box-n4-s1",
                       "box-n8-s1"]
    assert all(instances.build(m).n_contacts == int(m.split("-")[1][1:]) for m in members)
    with pytest.raises(KeyError):
        instances.family_members("cube", 2)


@given(family=st.sampled_from(list(families.FAMILY_IDS)), n=st.integers(2, 256),
       seed=st.integers(0, 10**12))
def test_member_names_round_trip(family, n, seed):
    name = families.member_name(family, n, seed)
    assert name == f"{family}-n{n}-s{seed}"
    assert families.parse_member_name(name) == (family, n, seed)
    assert families.is_member_name(name)
    assert not families.is_member_name(name.replace("-n", "-n0"))


def test_same_name_same_grasp_across_processes():
    names = ["sphere-n16-s3", "box-n7-s0", "cylinder-n256-s12"]
    here = {name: instances.build(name).content_hash for name in names}
    assert len(set(here.values())) == 3
    assert all(instances.build(name) == instances.build(name) for name in names)
    code = (
        "import json, sys; from gfobench.problems import instances; "
        "print(json.dumps({n: instances.build(n).content_hash for n in sys.argv[1:]}))"
    )
    out = subprocess.run([sys.executable, "-c", code, *names], capture_output=True, text=True,
                         check=True)
    assert json.loads(out.stdout) == here


def test_different_members_differ():
    hashes = {instances.build(f"{f}-n8-s{s}").content_hash for f in families.FAMILY_IDS
              for s in range(4)}
    assert len(hashes) == 12


@pytest.mark.parametrize("family", list(families.FAMILY_IDS))
def test_every_size_builds_within_the_ranges(family):
    for n in range(2, 257):
        g = instances.build(f"{family}-n{n}-s{n % 5}")
        assert g.n_contacts == n and g.G.shape == (6, 3 * n)
        assert set(g.models.tolist()) == {MODEL_CODES["hard"]}
        assert np.allclose(np.linalg.norm(g.normals, axis=1), 1.0, atol=1e-12)
        assert np.all(np.sum(g.normals * g.positions, axis=1) < 0)  # inward
        assert g.reference_point.tolist() == [0, 0, 0]
        assert np.all((0.3 <= g.mu) & (g.mu <= 1.0))
        assert np.all((0.5 <= g.fmin) & (g.fmin <= 1.0))
        assert np.all((10.0 <= g.fmax) & (g.fmax <= 30.0))
        assert np.all(g.weights == 1.0)
        force, torque = g.external_wrench[:3], g.external_wrench[3:]
        weight = -force[2]
        assert 0.1 * 9.81 * 0.8 <= weight <= 1.0 * 9.81 * 1.2
        assert np.linalg.norm(force + [0, 0, weight]) <= 0.2 * weight / 0.8
        assert np.linalg.norm(torque) <= 0.02


@pytest.mark.parametrize("family", list(families.FAMILY_IDS))
def test_contacts_lie_on_the_surface_with_its_normals(family):
    for seed in range(5):
        m = families.member(f"{family}-n64-s{seed}")
        g, size = m.grasp, m.size
        assert (m.family, m.n, m.seed) == (family, 64, seed) and 0.1 <= m.mass <= 1.0
        assert np.all((0.03 <= size) & (size <= 0.08))
        c, nrm = g.positions, g.normals
        if family == "sphere":
            assert np.allclose(np.linalg.norm(c, axis=1), size[0])
            assert np.allclose(nrm, -c / size[0])
        elif family == "box":
            face = np.argmax(np.abs(nrm), axis=1)
            rows = np.arange(len(c))
            assert np.allclose(np.abs(c[rows, face]), size[face])
            assert np.all(np.abs(c) <= size + 1e-12)
            assert np.allclose(np.abs(nrm).sum(axis=1), 1.0)
        else:
            radial = np.linalg.norm(c[:, :2], axis=1)
            side = np.abs(nrm[:, 2]) < 0.5
            assert np.allclose(radial[side], size[0])
            assert np.allclose(np.abs(c[~side, 2]), size[1])
            assert np.all(radial <= size[0] + 1e-12) and np.all(np.abs(c[:, 2]) <= size[1] + 1e-12)


def test_contacts_are_spread_not_clustered():
    """No two contacts are closer than 0.3 mean spacings (in angle, on the sphere)."""
    for n in (4, 16, 64, 256):
        for seed in range(3):
            d = instances.build(f"sphere-n{n}-s{seed}").normals
            cosines = d @ d.T - 2 * np.eye(n)
            assert np.arccos(np.clip(cosines.max(), -1, 1)) > 0.3 * np.sqrt(4 * np.pi / n)


def test_members_are_mostly_force_closure():
    """Measured over seeds 0–4: every member with n ≥ 6 is force closure."""
    for family in families.FAMILY_IDS:
        for n in (6, 16, 64):
            for seed in range(5):
                g = instances.build(families.member_name(family, n, seed))
                status, margin = closure_margin(g)
                assert g.equilibrium.rank == 6 and status == "Solved" and margin > 1e-6


# -- load profiles ----------------------------------------------------------------


def test_load_profile_names():
    assert instances.load_profile_names() == ["rest", "w1", "w2"]


@pytest.mark.parametrize("dt", [0.05, 0.001])
@pytest.mark.parametrize(
    ("name", "peak", "onset", "release"),
    [("w1", [0, 0, -10.0, 0, 0, 0], 15.0, 19.0), ("w2", [-6.0, 0, 0, 0, 0, 0], 3.0, 9.0)],
)
def test_profiles_switch_on_and_off_at_their_times(name, peak, onset, release, dt):
    times, wrenches = instances.load_profile(name, dt)
    assert len(times) == round(25 / dt) + 1 and times[0] == 0 and times[-1] == pytest.approx(25)
    assert np.allclose(np.diff(times), dt)
    assert wrenches.shape == (len(times), 6)
    level = wrenches @ np.asarray(peak) / (np.asarray(peak) @ peak)
    assert np.allclose(wrenches, level[:, None] * np.asarray(peak)[None, :])
    eps = 1e-9
    off = (times <= onset + eps) | (times >= release + 0.2 - eps)
    on = (times >= onset + 0.2 - eps) & (times <= release + eps)
    assert np.all(level[off] == 0) and np.allclose(level[on], 1.0)
    rising = (times > onset) & (times < onset + 0.2)
    falling = (times > release) & (times < release + 0.2)
    assert rising.sum() == falling.sum() == round(0.2 / dt) - 1
    assert np.allclose(level[rising], (times[rising] - onset) / 0.2)
    assert np.allclose(level[falling], 1 - (times[falling] - release) / 0.2)
    assert not np.any(np.signbit(wrenches[wrenches == 0]))


def test_rest_profile_and_bad_arguments():
    times, wrenches = instances.load_profile("rest", 0.05)
    assert len(times) == 501 and not wrenches.any()
    with pytest.raises(KeyError):
        instances.load_profile("w3", 0.05)
    with pytest.raises(ValueError):
        instances.load_profile("w1", 0.0)
