"""The soft-finger, frictionless and mixed variants of the random families: names, the
draws they share with the hard member, which members are feasible, their load-ratio
members, and the command line's listing and export."""

from __future__ import annotations

import json

import numpy as np
from hypothesis import given
from hypothesis import strategies as st
from typer.testing import CliRunner

from gfobench.benchmarks import suites
from gfobench.benchmarks.cli import app
from gfobench.problems import families, instances, load, load_ratio
from gfobench.problems.contacts import FRICTIONLESS, HARD, SOFT
from gfobench.solvers import get

VARIANTS = {"soft": {SOFT}, "frictionless": {FRICTIONLESS}, "mixed": {HARD, SOFT, FRICTIONLESS}}


@given(shape=st.sampled_from(list(families.FAMILY_IDS)), variant=st.sampled_from(list(VARIANTS)),
       n=st.integers(3, 24), seed=st.integers(0, 50))
def test_a_variant_is_its_hard_member_with_other_models(shape, variant, n, seed):
    family = f"{shape}-{variant}"
    name = families.member_name(family, n, seed)
    assert families.parse_member_name(name) == (family, n, seed)
    assert families.split_family(family) == (shape, variant)
    grasp, hard = instances.build(name), instances.build(families.member_name(shape, n, seed))
    assert grasp.name == name
    assert np.array_equal(grasp.positions, hard.positions)
    assert np.array_equal(grasp.normals, hard.normals)
    assert np.array_equal(grasp.fmin, hard.fmin) and np.array_equal(grasp.fmax, hard.fmax)
    assert set(grasp.models.tolist()) == VARIANTS[variant]
    soft, frictionless = grasp.models == SOFT, grasp.models == FRICTIONLESS
    torsion = grasp.torsion[soft]
    assert np.all((torsion >= families.TORSION_RANGE[0]) & (torsion <= families.TORSION_RANGE[1]))
    assert np.isnan(grasp.torsion[~soft]).all()
    assert np.isnan(grasp.mu[frictionless]).all()
    assert np.array_equal(grasp.mu[~frictionless], hard.mu[~frictionless])
    # the load is the hard member's where it lies in range(G): w ∈ range(G) always
    assert grasp.equilibrium.in_range
    if grasp.equilibrium.rank == 6:
        assert np.array_equal(grasp.external_wrench, hard.external_wrench)
    assert instances.build(name).content_hash == grasp.content_hash  # rebuilt from the name
    assert grasp.content_hash != hard.content_hash


def test_hard_members_keep_their_names_and_content():
    """The hard families are unchanged by the variants (their names have no model)."""
    assert families.parse_member_name("box-n8-s2") == ("box", 8, 2)
    assert families.member("box-n8-s2").grasp.models.tolist() == [HARD] * 8
    for bad in ("box-hard-n8-s1", "box-soft-frictionless-n8-s1", "cube-soft-n8-s1"):
        assert not families.is_member_name(bad)


def _margin(name: str) -> float:
    result = get("margin:clarabel").solve(instances.build(name))
    assert result.status in ("optimal", "infeasible")
    return result.objective if result.status == "optimal" else -np.inf


def test_frictionless_grasps_need_many_contacts():
    """Four frictionless contacts on a box cannot even hold w = 0 with fmin > 0 (ker G is
    empty); twelve can, and hold the member's load. Frictionless contacts on a sphere push
    through its centre (rank G = 3): the load is the hard member's force, no torque."""
    assert load_ratio.rest_margin(instances.build("box-frictionless-n4-s1")) < 0
    assert load_ratio.rest_margin(instances.build("box-frictionless-n12-s1")) > 0
    assert _margin("box-frictionless-n12-s1") > 0
    sphere = instances.build("sphere-frictionless-n8-s2")
    assert sphere.equilibrium.rank == 3
    assert np.allclose(sphere.external_wrench[3:], 0.0, atol=1e-15)
    assert _margin("sphere-frictionless-n8-s2") > 0


def test_load_ratio_members_of_every_model_have_the_labels_their_margins_give():
    """The default suite's bases: below ratio 1 feasible, above infeasible, as an
    independent margin solve of each member says."""
    for base in suites.MODEL_BASES:
        for ratio in (0.9, 1.1):
            member = load_ratio.member(load_ratio.member_name(base, ratio))
            s = _margin(member.grasp.name)
            assert member.label == ("feasible" if s > 0 else "infeasible"), (base, ratio, s)


def test_the_default_suite_holds_every_contact_model_in_agreement_and_feasibility():
    default = suites.SUITES["default"]
    for section in ("agreement", "feasibility"):
        names = [n for s in default.sections if s.name == section
                 for n in suites.instance_names(s)]
        models = set().union(*(instances.build(n).model_names for n in names))
        assert models == {"hard", "soft", "frictionless"}, section
        assert any("-soft" in n for n in names) and any("-mixed" in n for n in names)


def test_instances_lists_and_exports_the_variants(tmp_path):
    runner = CliRunner()
    listed = runner.invoke(app, ["instances"])
    assert listed.exit_code == 0
    for family in ("box-soft", "sphere-frictionless", "cylinder-mixed"):
        assert family in listed.output
    members = runner.invoke(app, ["instances", "--family", "box-soft"])
    assert members.exit_code == 0 and "box-soft-n4-s0" in members.output
    for name in ("box-soft-n4-s1", "cylinder-mixed-n6-s1-lr0.9"):
        out = tmp_path / f"{name}.json"
        exported = runner.invoke(app, ["instances", "export", name, "-o", str(out)])
        assert exported.exit_code == 0, exported.output
        assert load(out).content_hash == instances.build(name).content_hash
        assert json.loads(out.read_text())["name"] == name
