"""Load-ratio families: names, construction, λ_max, and the labels every solver must match."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from gfobench.problems import instances, load_ratio
from gfobench.problems.families import FAMILY_IDS
from gfobench.solvers import get

RATIOS = (0.5, 0.9, 1.1, 2.0)
#: the exact-cone interior-point solvers of the feasibility question (the margin problem,
#: always feasible, decides it by the sign of s*) whose labels must all be right
EXACT_IDS = ("margin:clarabel", "margin:clarabel-direct", "margin:ipopt")


def exact_margin(grasp) -> float:
    return get("margin:clarabel-direct").solve(grasp, settings="high").objective


@st.composite
def family_bases(draw) -> str:
    """A random family member with few contacts that can base a load-ratio family."""
    name = f"{draw(st.sampled_from(sorted(FAMILY_IDS)))}-n{draw(st.integers(2, 8))}-s" \
           f"{draw(st.integers(0, 500))}"
    try:
        load_ratio.member(load_ratio.member_name(name, 0.5))
    except load_ratio.LoadRatioError:
        assume(False)
    return name


# -- names ------------------------------------------------------------------------------


def test_names_round_trip_and_are_canonical():
    for base, ratio, text in [("sphere-n8-s1", 0.9, "sphere-n8-s1-lr0.9"),
                              ("fivefinger", 2.0, "fivefinger-lr2"),
                              ("twodisk-rest", 1.01, "twodisk-rest-lr1.01"),
                              ("box-n4-s0", 0.0, "box-n4-s0-lr0")]:
        assert load_ratio.member_name(base, ratio) == text
        assert load_ratio.parse_member_name(text) == (base, ratio)
        assert load_ratio.is_member_name(text)
    assert not load_ratio.is_member_name("sphere-n8-s1")
    assert not load_ratio.is_member_name("fivefinger-lr")
    with pytest.raises(load_ratio.LoadRatioError, match="write the ratio as '0.9'"):
        load_ratio.member("fivefinger-lr0.90")
    with pytest.raises(load_ratio.LoadRatioError, match="feasibility boundary"):
        load_ratio.member("fivefinger-lr1")
    with pytest.raises(load_ratio.LoadRatioError, match="feasibility boundary"):
        load_ratio.member_name("fivefinger", 1.00001)


def test_the_one_resolver_builds_every_kind_of_instance_name():
    """instances.build: built-ins, published instances and family members as build_base
    makes them, load-ratio members as load_ratio.member makes them."""
    for name in ("twodisk-w1", "twojaw-mu0.2-sf2", "sphere-n16-s3", "box-soft-n4-s1"):
        assert instances.build(name) == instances.build_base(name)
        assert instances.build(name).name == name
    grasp = instances.build("sphere-n8-s1-lr0.9")
    assert grasp.name == "sphere-n8-s1-lr0.9"
    assert grasp == load_ratio.member("sphere-n8-s1-lr0.9").grasp
    assert grasp != instances.build_base("sphere-n8-s1")  # the member carries its load
    with pytest.raises(KeyError, match="unknown instance 'nosuch'"):
        instances.build("nosuch-lr0.5")
    with pytest.raises(KeyError, match="unknown instance 'fivefinger-lr0.5'"):
        instances.build("fivefinger-lr0.5-lr0.9")  # a member does not base a family
    with pytest.raises(load_ratio.LoadRatioError, match="canonical"):
        instances.build("fivefinger-lr0.90")


def test_unsuitable_bases_are_refused_with_the_reason():
    # nosecone's cones all open upwards: it cannot even hold itself at rest
    with pytest.raises(load_ratio.LoadRatioError,
                       match=r"nosecone: w = 0 is not strictly feasible"):
        load_ratio.member("nosecone-lr0.5")
    with pytest.raises(load_ratio.LoadRatioError, match="no part in range"):
        # the two-disk grasp cannot produce a torque about the line through its contacts
        load_ratio.project_direction(instances.build("twodisk-rest"),
                                     np.array([0, 0, 0, 1.0, 0, 0]))


# -- construction -----------------------------------------------------------------------


def test_member_is_the_base_under_the_scaled_direction():
    m = load_ratio.member("fivefinger-lr0.9")
    base = instances.build("fivefinger")
    assert m.base == "fivefinger" and m.ratio == 0.9 and m.label == "feasible"
    assert np.array_equal(m.grasp.positions, base.positions)
    assert m.grasp.external_wrench == pytest.approx(0.9 * m.lambda_max * m.direction)
    assert np.linalg.norm(base.scale * m.direction) == pytest.approx(1.0)
    assert m.grasp.equilibrium.in_range
    assert load_ratio.member("fivefinger-lr1.1").label == "infeasible"


def test_members_are_rebuilt_identically_from_the_name_alone():
    first = load_ratio.member("cylinder-n6-s2-lr0.5").grasp.content_hash
    load_ratio._base.cache_clear()
    again = load_ratio.member("cylinder-n6-s2-lr0.5")
    assert again.grasp.content_hash == first
    # another base draws another direction
    other = load_ratio.member("cylinder-n6-s3-lr0.5")
    assert not np.allclose(other.direction, again.direction)


def test_a_given_direction_is_projected_onto_the_range_of_G():
    grasp = instances.build("twodisk-rest")  # rank 5: no torque about x
    d = load_ratio.project_direction(grasp, np.array([0.3, 0, -1.0, 2.0, 0, 0]))
    assert d[3] == pytest.approx(0.0, abs=1e-12)
    assert grasp.with_wrench(d).equilibrium.in_range
    assert load_ratio.max_load(grasp, d) > 0


@pytest.mark.parametrize("base", ["twodisk-rest", "fivefinger", "sphere-n8-s1", "box-n4-s0"])
def test_lambda_max_is_the_feasibility_boundary(base):
    m = load_ratio.member(f"{base}-lr0.5")
    at = m.grasp.with_wrench(m.lambda_max * m.direction)
    assert abs(exact_margin(at)) <= 1e-6
    assert exact_margin(load_ratio.member(f"{base}-lr0.99").grasp) > 0
    assert exact_margin(load_ratio.member(f"{base}-lr1.01").grasp) < 0


def test_family_keeps_the_order_of_its_ratios():
    members = load_ratio.family("twodisk-rest", (2.0, 0.5))
    assert [m.grasp.name for m in members] == ["twodisk-rest-lr2", "twodisk-rest-lr0.5"]
    assert [m.label for m in load_ratio.family("twodisk-rest")] == [
        "feasible", "feasible", "infeasible", "infeasible"]


# -- labels against the solvers ---------------------------------------------------------


@given(family_bases(), st.sampled_from((4, 8, 16)))
@settings(max_examples=25)
def test_pyramids_never_contradict_the_labels_on_their_safe_side(base, facets):
    for ratio in RATIOS:
        m = load_ratio.member(load_ratio.member_name(base, ratio))
        inner = get("pyramid-lp:highs", facets=facets).solve(m.grasp)
        outer = get("pyramid-lp:clarabel", variant="outer", facets=facets).solve(m.grasp)
        qp = get("pyramid-qp:daqp", facets=facets).solve(m.grasp)
        assert {inner.status, outer.status, qp.status} <= {"optimal", "infeasible"}
        if ratio > 1:  # an inscribed pyramid never claims an infeasible load feasible
            assert inner.status == "infeasible" and qp.status == "infeasible"
        else:  # a circumscribed one never claims a feasible load infeasible
            assert outer.status == "optimal"


@given(family_bases())
@settings(max_examples=15)
def test_exact_cone_interior_point_solvers_get_every_label(base):
    for ratio in RATIOS:
        m = load_ratio.member(load_ratio.member_name(base, ratio))
        for solver_id in EXACT_IDS:
            r = get(solver_id).solve(m.grasp)
            assert r.status == ("optimal" if m.label == "feasible" else "infeasible"), (
                solver_id, m.grasp.name, r.info.get("raw_status"))


@settings(max_examples=50)
@given(st.floats(-1e6, 1e6, allow_nan=False), st.integers(3, 15))
def test_round_significant_keeps_the_digits_asked(x, digits):
    y = float(load_ratio.round_significant(x, digits))
    assert abs(y - x) <= 0.5 * 10.0 ** (1 - digits) * abs(x) * (1 + 1e-12)
    assert float(load_ratio.round_significant(y, digits)) == y  # idempotent


def test_members_are_built_from_rounded_numbers():
    """λ_max has LAMBDA_DIGITS significant digits and each direction component
    DIRECTION_DIGITS, so the member wrench does not carry the solve's last bits."""
    m = load_ratio.member("fivefinger-lr0.9")
    digits = load_ratio.LAMBDA_DIGITS, load_ratio.DIRECTION_DIGITS
    assert float(load_ratio.round_significant(m.lambda_max, digits[0])) == m.lambda_max
    assert np.array_equal(load_ratio.round_significant(m.direction, digits[1]), m.direction)
    assert np.array_equal(m.grasp.external_wrench, 0.9 * m.lambda_max * m.direction)
