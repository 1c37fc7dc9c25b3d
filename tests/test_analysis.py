"""Grasp analysis: the two-disk cases of the issue, Proposition 1 on random grasps,
hyperstatic grasps and force closure."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st
from model_helpers import grasps, random_grasp

from gfobench.problems import Hand, instances
from gfobench.problems.analysis import analyze, intersection_dim


def test_twodisk_rest():
    a = analyze(instances.build("twodisk-rest"))
    assert (a.G_shape, a.rank, a.kernel_dim) == ((6, 6), 5, 1)
    assert a.jacobian_shape == (6, 2) and a.unit_inertias
    assert a.hyperstatic is False and a.hyperstatic_dim == 0
    assert a.reachable_dim == 1 and a.proposition_1 == "holds"
    assert a.force_closure is False
    assert a.interior_internal_force  # the squeeze: only rank 5 spoils closure
    text = "\n".join(a.lines())
    for fragment in ("6×6, rank 5", "dim ker G = 1", "hyperstatic: no",
                     "1 of 1 directions of ker G", "Proposition 1 holds",
                     "force closure: no (rank G = 5 < 6"):
        assert fragment in text


def test_twodisk_soft():
    a = analyze(instances.build("twodisk-soft"))
    assert (a.G_shape, a.rank, a.kernel_dim) == ((6, 8), 6, 2)
    assert a.jacobian_shape == (8, 2)
    assert a.hyperstatic is True and a.hyperstatic_dim == 1  # the twin torsions m₁ = m₂
    assert a.reachable_dim is None and a.proposition_1 == "not applicable (hyperstatic)"
    assert a.force_closure is True
    text = "\n".join(a.lines())
    for fragment in ("6×8, rank 6", "dim ker G = 2", "hyperstatic: yes",
                     "Proposition 1 does not apply", "singular", "force closure: yes"):
        assert fragment in text


def test_grasps_without_a_hand():
    five = analyze(instances.build("fivefinger"))
    assert five.hyperstatic is None and five.reachable_dim is None
    assert five.proposition_1 == "no hand"
    assert any("hand: none given" in line for line in five.lines())
    assert (five.rank, five.kernel_dim, five.force_closure) == (6, 9, True)
    cone = analyze(instances.build("nosecone"))  # every cone leans up: no internal squeeze
    assert cone.rank == 6 and cone.interior_internal_force is False
    assert cone.force_closure is False


def test_to_dict_is_json():
    data = json.loads(json.dumps(analyze(instances.build("twodisk-soft")).to_dict()))
    assert data["G_shape"] == [6, 8] and data["rank"] == 6 and data["kernel_dim"] == 2
    assert data["hyperstatic"] is True and data["force_closure"] is True
    assert data["proposition_1"] == "not applicable (hyperstatic)"
    assert data["closure_status"] == "Solved" and data["closure_margin"] > 0


def test_frictionless_and_two_hard_contacts_are_never_force_closure():
    rng = np.random.default_rng(3)
    six = analyze(random_grasp(rng, ["frictionless"] * 6))
    assert six.rank == 6 and six.kernel_dim == 0 and six.force_closure is False
    for _ in range(5):
        assert analyze(random_grasp(rng, ["hard", "hard"])).force_closure is False


def with_random_hand(grasp, q: int, seed: int, jacobian=None):
    """``grasp`` with a random Jacobian (len(t), q) and random SPD inertias."""
    rng = np.random.default_rng(seed)
    J = rng.normal(size=(grasp.size, q)) * 0.1 if jacobian is None else jacobian
    B, C = rng.normal(size=(q, q)), rng.normal(size=(6, 6))
    return replace(grasp, hand=Hand(J, B @ B.T + 0.5 * np.eye(q), C @ C.T + 0.5 * np.eye(6)))


@given(grasp=grasps(max_contacts=4, layouts=("general", "collinear")),
       extra=st.integers(-3, 2), seed=st.integers(0, 2**32 - 1))
def test_proposition_1_on_random_grasps(grasp, extra, seed):
    """Generic J (len(t), q): dim(ker Jᵀ ∩ ker G) = max(0, k − rank J); when that is 0,
    every internal force is reachable (Proposition 1)."""
    k = grasp.size - grasp.equilibrium.rank
    q = max(1, k + extra)
    a = analyze(with_random_hand(grasp, q, seed))
    assert a.kernel_dim == k and not a.unit_inertias
    assert a.hyperstatic_dim == max(0, k - min(q, grasp.size))
    if a.hyperstatic:
        assert a.reachable_dim is None
    else:
        assert a.reachable_dim == k and a.proposition_1 == "holds"


@given(grasp=grasps(min_contacts=2, max_contacts=4, layouts=("general",)),
       seed=st.integers(0, 2**32 - 1))
def test_a_jacobian_blind_to_an_internal_force_is_hyperstatic(grasp, seed):
    A = grasp.equilibrium.A
    k = A.shape[1]
    assume(k > 0)
    rng = np.random.default_rng(seed)
    a = A @ rng.normal(size=k)
    a /= np.linalg.norm(a)
    J = (np.eye(grasp.size) - np.outer(a, a)) @ rng.normal(size=(grasp.size, k + 1))
    result = analyze(with_random_hand(grasp, k + 1, seed, jacobian=J))
    assert result.hyperstatic_dim == 1 and result.reachable_dim is None
    assert any("Proposition 1 does not apply" in line for line in result.lines())


def test_intersection_dim():
    e = np.eye(4)
    assert intersection_dim(e[:, :2], e[:, 1:3]) == 1
    assert intersection_dim(e[:, :2], e[:, 2:]) == 0
    assert intersection_dim(e[:, :3], e[:, 1:]) == 2
    assert intersection_dim(e[:, :0], e) == 0
    tilted = np.array([[1.0], [1e-3], [0], [0]]) / np.hypot(1, 1e-3)
    assert intersection_dim(e[:, :1], tilted) == 0


def test_a_jacobian_of_the_wrong_size_is_refused():
    grasp = instances.build("twodisk-rest")
    with pytest.raises(ValueError, match="rows"):
        analyze(replace(grasp, hand=Hand(np.zeros((5, 2)))))
