"""The file format gfobench.grasp/1: round trips, unit conversion, the documented examples
and the faults of the Python API (the command line's table of bad inputs is in
test_cli_problems.py)."""

from __future__ import annotations

import copy
import json
import re
import tempfile
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from model_helpers import grasps as shared_grasps

from gfobench.problems import Grasp, Hand, instances, load, save
from gfobench.problems.io import GraspFileError, from_dict, to_dict, validate

DOCS = Path(__file__).resolve().parent.parent / "docs" / "format.md"


def _floats(low: float, high: float):
    return st.floats(low, high, allow_nan=False, allow_infinity=False)


def _matrix(draw, rows: int, cols: int) -> np.ndarray:
    entries = draw(st.lists(_floats(-1, 1), min_size=rows * cols, max_size=rows * cols))
    return np.array(entries).reshape(rows, cols)


def _spd(draw, size: int) -> np.ndarray:
    B = _matrix(draw, size, size)
    return B @ B.T + np.eye(size)


@st.composite
def grasps(draw, with_hand: bool | None = None) -> Grasp:
    """The shared random grasps (all three models) with a name, an external wrench and,
    at random or as asked, a hand with or without its inertias."""
    grasp = draw(shared_grasps(max_contacts=4))
    hand = None
    if with_hand if with_hand is not None else draw(st.booleans()):
        q = draw(st.integers(1, 3))
        hand = Hand(
            jacobian=_matrix(draw, grasp.size, q),
            joint_inertia=_spd(draw, q) if draw(st.booleans()) else None,
            object_inertia=_spd(draw, 6) if draw(st.booleans()) else None,
        )
    return replace(
        grasp,
        name=draw(st.from_regex(r"[a-z][a-z0-9-]{0,12}", fullmatch=True)),
        external_wrench=draw(st.lists(_floats(-100, 100), min_size=6, max_size=6)),
        hand=hand,
    )


# -- round trip ---------------------------------------------------------------------------
@settings(max_examples=40)
@given(grasps())
def test_save_load_round_trip_is_exact(grasp):
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "g.json"
        save(grasp, path)
        loaded = load(path)
        text = path.read_text()
    assert loaded == grasp
    assert (loaded.hand is None) == (grasp.hand is None)
    assert json.loads(text)["units"] == {"length": "m", "force": "N"}
    assert from_dict(to_dict(grasp)) == grasp


@pytest.mark.parametrize("with_hand", [False, True])
@settings(max_examples=15)
@given(data=st.data())
def test_round_trip_with_and_without_hand(with_hand, data):
    grasp = data.draw(grasps(with_hand=with_hand))
    assert ("hand" in to_dict(grasp)) == with_hand
    assert load(to_dict(grasp)) == grasp


def _in_unit(data: dict, per_metre: float, unit: str) -> dict:
    """The document with every length multiplied by ``per_metre`` (written in ``unit``)."""
    out = copy.deepcopy(data)
    out["units"]["length"] = unit
    out["reference_point"] = [x * per_metre for x in out["reference_point"]]
    w = out["external_wrench"]
    out["external_wrench"] = w[:3] + [x * per_metre for x in w[3:]]
    for c in out["contacts"]:
        c["position"] = [x * per_metre for x in c["position"]]
        if "torsion_coefficient" in c:
            c["torsion_coefficient"] *= per_metre
    return out


@settings(max_examples=30)
@given(grasps(), st.sampled_from([("cm", 100.0), ("mm", 1000.0)]))
def test_cm_and_mm_files_equal_their_si_equivalent(grasp, unit):
    name, per_metre = unit
    loaded = from_dict(_in_unit(to_dict(grasp), per_metre, name))
    close = {"rtol": 1e-14, "atol": 1e-300}
    np.testing.assert_allclose(loaded.positions, grasp.positions, **close)
    np.testing.assert_allclose(loaded.reference_point, grasp.reference_point, **close)
    np.testing.assert_allclose(loaded.external_wrench, grasp.external_wrench, **close)
    np.testing.assert_allclose(loaded.torsion, grasp.torsion, **close)
    for exact in ("normals", "models", "mu", "fmin", "fmax", "weights"):
        np.testing.assert_array_equal(getattr(loaded, exact), getattr(grasp, exact))
    np.testing.assert_array_equal(loaded.external_wrench[:3], grasp.external_wrench[:3])
    if grasp.hand is not None:
        assert to_dict(loaded)["hand"] == to_dict(grasp)["hand"]


# -- the documented examples --------------------------------------------------------------
def _doc_examples() -> list[dict]:
    text = DOCS.read_text(encoding="utf-8")
    return [json.loads(block) for block in re.findall(r"```json\n(.*?)```", text, re.S)]


def test_every_json_example_of_the_format_reference_validates():
    examples = _doc_examples()
    assert len(examples) == 3
    for example in examples:
        assert validate(example) == []


def test_design_example_loads_twodisk_rest_in_si():
    grasp = load(_doc_examples()[0])
    assert grasp.name == "twodisk-rest"
    np.testing.assert_array_equal(grasp.positions, [[0, 0.13, 0.045], [0.035, 0.13, 0.045]])
    np.testing.assert_array_equal(grasp.normals, [[1, 0, 0], [-1, 0, 0]])
    np.testing.assert_array_equal(grasp.reference_point, [0.0175, 0.13, 0.045])
    np.testing.assert_array_equal(grasp.external_wrench, np.zeros(6))
    assert [c.model for c in grasp.contacts] == ["hard", "hard"]
    np.testing.assert_array_equal(grasp.mu, [0.8, 0.8])
    np.testing.assert_array_equal(grasp.fmin, [1.0, 1.0])
    np.testing.assert_array_equal(grasp.fmax, [10.0, 10.0])
    np.testing.assert_array_equal(grasp.weights, np.ones((2, 3)))
    assert grasp.G.shape == (6, 6)
    np.testing.assert_array_equal(
        grasp.hand.jacobian, [[-0.13, 0], [0, 0], [0, 0], [0, -0.13], [0, 0], [0, 0]]
    )
    assert grasp.hand.joint_inertia is None and grasp.hand.object_inertia is None
    assert grasp == instances.build("twodisk-rest")


def test_centimetre_example_equals_the_si_one_exactly():
    si, cm, _ = (load(example) for example in _doc_examples())
    assert cm == si


def test_millimetre_example_converts_positions_and_torsion():
    grasp = load(_doc_examples()[2])
    np.testing.assert_array_equal(grasp.positions, [[-0.02, 0, 0], [0.02, 0, 0]])
    assert grasp.contacts[0].torsion_coefficient == 0.005
    assert grasp.contacts[1].mu is None and grasp.contacts[1].weights == (1.0, 1.0)
    assert grasp.size == 5


def test_torque_part_of_the_wrench_is_converted_and_force_part_is_not():
    data = _doc_examples()[1]
    data["external_wrench"] = [1.0, 2.0, 3.0, 40.0, 50.0, 60.0]
    np.testing.assert_array_equal(load(data).external_wrench, [1, 2, 3, 0.4, 0.5, 0.6])


@pytest.mark.parametrize("name", instances.builtin_names() + ["sphere-n16-s3", "box-n5-s0"])
def test_instances_saved_and_reloaded_are_equal(name, tmp_path):
    grasp = instances.build(name)
    save(grasp, tmp_path / "g.json")
    assert load(tmp_path / "g.json") == grasp


# -- faults through the Python API ----------------------------------------------------------
def _leaf_paths(data: dict) -> list[tuple[str, list, object]]:
    """(field, container, key) of every number of a document."""
    leaves = [(f"reference_point[{k}]", data["reference_point"], k) for k in range(3)]
    leaves += [(f"external_wrench[{k}]", data["external_wrench"], k) for k in range(6)]
    for i, c in enumerate(data["contacts"]):
        at = f"contacts[{i}]"
        leaves += [(f"{at}.position[{k}]", c["position"], k) for k in range(3)]
        leaves += [(f"{at}.normal[{k}]", c["normal"], k) for k in range(3)]
        leaves += [(f"{at}.weights[{k}]", c["weights"], k) for k in range(len(c["weights"]))]
        leaves += [(f"{at}.{key}", c, key) for key in ("mu", "torsion_coefficient") if key in c]
        leaves += [(f"{at}.{key}", c, key) for key in ("fmin", "fmax")]
    for key, matrix in data.get("hand", {}).items():
        leaves += [
            (f"hand.{key}[{r}][{k}]", row, k)
            for r, row in enumerate(matrix)
            for k in range(len(row))
        ]
    return leaves


@settings(max_examples=40)
@given(grasps(), st.data())
def test_one_bad_number_gives_exactly_one_fault_naming_its_field(grasp, data):
    document = to_dict(grasp)
    field, container, key = data.draw(st.sampled_from(_leaf_paths(document)))
    container[key] = data.draw(st.sampled_from([np.nan, np.inf, -np.inf, "1", True, None]))
    with pytest.raises(GraspFileError) as raised:
        from_dict(document, source="g.json")
    assert len(raised.value.faults) == 1
    assert raised.value.faults[0].startswith(f"g.json: {field}: ")
    assert str(raised.value) == raised.value.faults[0]


def test_error_collects_every_fault_and_joins_them():
    document = to_dict(instances.build("twodisk-rest"))
    document["contacts"][0]["mu"] = -0.5
    document["contacts"][1]["fmin"] = 20.0
    document["frition"] = 0.5
    faults = validate(document)
    assert faults == [
        "<dict>: frition: unknown key (allowed: schema, name, external_wrench, contacts, "
        "units, reference_point, hand)",
        "<dict>: contacts[0].mu: must be > 0 (got -0.5)",
        "<dict>: contacts[1].fmax: must be > fmin (got fmax 10.0, fmin 20.0)",
    ]
    with pytest.raises(GraspFileError) as raised:
        load(document)
    assert str(raised.value) == "\n".join(faults)


def test_normal_is_checked_within_tolerance_and_never_normalized():
    document = to_dict(instances.build("twodisk-rest"))
    document["contacts"][0]["normal"] = [1 + 5e-7, 0, 0]
    assert load(document).normals[0, 0] == 1 + 5e-7
    document["contacts"][0]["normal"] = [1 + 2e-6, 0, 0]
    assert validate(document) == [
        "<dict>: contacts[0].normal: must be a unit vector within 1e-06 (got norm 1.000002)"
    ]


def test_defaults_of_the_format():
    document = {
        "schema": "gfobench.grasp/1",
        "name": "defaults",
        "external_wrench": [0, 0, -1, 0, 0, 0],
        "contacts": [
            {"position": [0, 0, 0], "normal": [0, 0, 1], "mu": 0.5, "fmin": 1, "fmax": 2},
            {
                "position": [0, 0, 1],
                "normal": [0, 0, -1],
                "model": "frictionless",
                "fmin": 1,
                "fmax": 2,
            },
        ],
        "units": {"length": "mm", "force": "N"},
    }
    grasp = load(document)
    assert [c.model for c in grasp.contacts] == ["hard", "frictionless"]
    assert [c.weights for c in grasp.contacts] == [(1.0, 1.0, 1.0), (1.0, 1.0)]
    np.testing.assert_array_equal(grasp.reference_point, np.zeros(3))
    np.testing.assert_array_equal(grasp.positions[1], [0, 0, 0.001])
    assert grasp.hand is None


def test_save_refuses_a_grasp_that_would_not_load(tmp_path):
    grasp = instances.build("twodisk-rest")
    broken = Grasp.from_contacts("broken", [replace(c, fmax=np.inf) for c in grasp.contacts])
    with pytest.raises(GraspFileError, match=r"contacts\[0\]\.fmax: must be finite"):
        save(broken, tmp_path / "broken.json")
    assert not (tmp_path / "broken.json").exists()
