"""The limits of the grasp-file readers: bounded reads (regular files only, never more than
the size limit read), the documented ranges of every number, and fault lines that stay one
line whatever the file holds or is called."""

from __future__ import annotations

import copy
import json
import os

import numpy as np
import pytest

from gfobench.problems import io
from gfobench.problems.instances import build
from gfobench.problems.io import from_dict, to_dict, validate

#: the documented size limit [bytes] (16 MiB)
LIMIT = 16 * 2**20


@pytest.fixture
def reads(monkeypatch) -> list[int]:
    """The sizes of every ``os.read`` made while the test runs [bytes]."""
    sizes: list[int] = []
    real_read = os.read

    def spy(fd, n):
        data = real_read(fd, n)
        sizes.append(len(data))
        return data

    monkeypatch.setattr(os, "read", spy)
    return sizes


@pytest.fixture
def opened(monkeypatch) -> list[str]:
    """The paths given to ``os.open`` while the test runs."""
    paths: list[str] = []
    real_open = os.open

    def spy(path, *args, **kwargs):
        paths.append(os.fspath(path))
        return real_open(path, *args, **kwargs)

    monkeypatch.setattr(os, "open", spy)
    return paths


# -- bounded reads ------------------------------------------------------------------------
def test_a_device_is_refused_without_being_opened(reads, opened):
    assert validate("/dev/zero") == ["/dev/zero: (file): cannot read: a device, not a regular file"]
    assert opened == [] and reads == []


def test_a_fifo_is_refused_without_being_opened(tmp_path, reads, opened):
    fifo = tmp_path / "grasp.json"
    os.mkfifo(fifo)
    assert validate(fifo) == [f"{fifo}: (file): cannot read: a FIFO, not a regular file"]
    assert opened == [] and reads == []


def test_a_directory_is_refused(tmp_path, opened):
    assert validate(tmp_path) == [
        f"{tmp_path}: (file): cannot read: a directory, not a regular file"
    ]
    assert opened == []


def test_a_sparse_gigabyte_file_is_refused_having_read_nothing(tmp_path, reads, opened):
    big = tmp_path / "big.json"
    with open(big, "wb") as handle:
        handle.truncate(2**30)
    assert validate(big) == [
        f"{big}: (file): cannot read: larger than {LIMIT} bytes (1073741824 bytes)"
    ]
    assert opened == [] and reads == []


def test_a_file_longer_than_its_reported_size_is_cut_off_at_the_limit(reads):
    """/proc files report size 0: the read itself stops at limit + 1 bytes."""
    data, problem = io.read_bounded("/proc/self/maps", limit=64)
    assert data is None and problem.startswith("cannot read: larger than")
    assert sum(reads) <= 65


def test_a_file_at_the_limit_is_read_in_full(tmp_path, reads):
    path = tmp_path / "exact.bin"
    path.write_bytes(b"x" * 1000)
    data, problem = io.read_bounded(path, limit=1000)
    assert problem is None and data == b"x" * 1000
    assert sum(reads) == 1000


def test_a_grasp_of_ten_thousand_contacts_with_a_hand_fits_and_validates(tmp_path):
    doc = to_dict(build("twodisk-rest"))
    contact = doc["contacts"][0]
    doc["contacts"] = [contact] * 10_000
    doc["hand"] = {"jacobian": [[0.125, -0.5]] * (3 * 10_000)}
    path = tmp_path / "large.json"
    path.write_text(json.dumps(doc, indent=2))
    assert path.stat().st_size < LIMIT
    assert validate(path) == []


# -- ranges -------------------------------------------------------------------------------
def _doc(unit: str = "m") -> dict:
    doc = to_dict(build("twodisk-soft"))
    if unit == "mm":
        doc["units"]["length"] = "mm"
        for c in doc["contacts"]:
            c["position"] = [1000 * x for x in c["position"]]
            c["torsion_coefficient"] = 1000 * c["torsion_coefficient"]
        doc["reference_point"] = [1000 * x for x in doc["reference_point"]]
    return doc


def _with(doc: dict, path: str, value) -> dict:
    doc = copy.deepcopy(doc)
    *head, last = [int(k) if k.isdigit() else k for k in path.split(".")]
    node = doc
    for key in head:
        node = node[key]
    node[last] = value
    return doc


#: (field path, a value in range, a value out of range, the rule's text)
RANGE_CASES = [
    ("contacts.0.position.0", 999.0, 1e308, "must be in [-1000, 1000] m"),
    ("reference_point.2", -1000.0, -1000.5, "must be in [-1000, 1000] m"),
    ("contacts.0.fmin", 1e-5, 1e-10, "must be in [1e-09, 1e+06] N"),
    ("contacts.0.fmax", 500.0, 2e6, "must be in [1e-09, 1e+06] N"),
    ("contacts.0.mu", 3.0, 1e308, "must be in [1e-06, 100]"),
    ("contacts.1.mu", 1e-6, 1e-7, "must be in [1e-06, 100]"),
    ("contacts.0.torsion_coefficient", 0.5, 2e3, "must be in [1e-09, 1000] m"),
    ("contacts.0.weights.2", 1e6, 1e7, "must be in [1e-06, 1e+06]"),
    ("external_wrench.2", -1e10, -2e10, "must be in [-1e+10, 1e+10] N"),
    ("external_wrench.4", 1e10, 1e11, "must be in [-1e+10, 1e+10] N·m"),
]


@pytest.mark.parametrize(("path", "inside", "outside", "rule"), RANGE_CASES)
def test_every_number_is_refused_outside_its_documented_range(path, inside, outside, rule):
    assert validate(_with(_doc(), path, inside)) == []
    faults = validate(_with(_doc(), path, outside))
    assert len(faults) == 1 and rule in faults[0], faults


def test_lengths_are_ranged_after_unit_conversion():
    mm = _doc("mm")
    assert validate(_with(mm, "contacts.0.position.1", 1e6)) == []
    [fault] = validate(_with(mm, "contacts.0.position.1", 1.5e6))
    assert "contacts[0].position[1]: must be in [-1e+06, 1e+06] mm (-1000 to 1000 m)" in fault
    [fault] = validate(_with(mm, "external_wrench.3", 2e13))
    assert "must be in [-1e+13, 1e+13] N·mm (-1e+10 to 1e+10 N·m)" in fault


def _hand_doc() -> dict:
    return to_dict(build("twodisk-rest"))


def test_jacobian_entries_joints_and_inertias_are_ranged():
    [fault] = validate(_with(_hand_doc(), "hand.jacobian.0.0", 1e300))
    assert fault == "<dict>: hand.jacobian[0][0]: must be in [-1e+06, 1e+06] (got 1e+300)"
    wide = _with(_hand_doc(), "hand.jacobian", [[0.0] * 1001] * 6)
    [fault] = validate(wide)
    assert "hand.jacobian: must have at most 1000 columns, one per joint (got 1001)" in fault
    singular = [[1e-31 if i == j == 0 else float(i == j) for j in range(6)] for i in range(6)]
    [fault] = validate(_with(_hand_doc(), "hand.object_inertia", singular))
    assert fault == "<dict>: hand.object_inertia: must have every eigenvalue ≥ 1e-12 (got 1e-31)"
    skewed = [[1e6 if i == j == 0 else (1e-7 if i == j else 0.0) for j in range(6)]
              for i in range(6)]
    [fault] = validate(_with(_hand_doc(), "hand.object_inertia", skewed))
    assert "must have a condition number ≤ 1e+12 (got 1e+13)" in fault
    fine = [[10.0 if i == j == 0 else (1e-9 if i == j else 0.0) for j in range(6)]
            for i in range(6)]
    assert validate(_with(_hand_doc(), "hand.object_inertia", fine)) == []


def test_too_many_contacts_are_refused_before_they_are_read():
    doc = _doc()
    doc["contacts"] = [doc["contacts"][0]] * (10_000 + 1)
    assert validate(doc) == ["<dict>: contacts: must have at most 10000 contacts (got 10001)"]


# -- one line per fault -------------------------------------------------------------------
def _text_with(path: str, raw: str) -> str:
    """The seed document's JSON text with the value at ``path`` replaced by raw text."""
    return json.dumps(_with(_doc(), path, "@@")).replace('"@@"', raw)


def test_a_huge_integer_is_one_fault_not_a_traceback(tmp_path):
    path = tmp_path / "huge.json"
    path.write_text(_text_with("contacts.0.mu", "9" * 4301))
    assert validate(path) == [
        f"{path}: contacts[0].mu: must be finite (got a 4301-digit integer)"
    ]


def test_deep_nesting_is_one_fault_not_a_traceback(tmp_path):
    inner = tmp_path / "inner.json"
    inner.write_text(_text_with("contacts.0.mu", "[" * 900 + "]" * 900))
    assert validate(inner) == [f"{inner}: contacts[0].mu: must be a number (got a list [[[...]]])"]
    whole = tmp_path / "whole.json"
    whole.write_text("[" * 100_000 + "]" * 100_000)
    assert validate(whole) == [f"{whole}: (file): not valid JSON: nested too deeply"]


def test_an_empty_or_strange_key_is_shown_escaped_and_truncated():
    doc = _with(_doc(), "contacts.0.", 1)
    [fault] = validate(doc)
    assert fault.startswith("<dict>: contacts[0]: key '': unknown key (allowed: position,")
    doc = _with(_doc(), "contacts.0.a\nb\x1b[31m" + "x" * 100, 1)
    [fault] = validate(doc)
    assert fault.startswith(r"<dict>: contacts[0]: key 'a\nb\x1b[31mxxxxxxxxxxxxxxxxxxxxxxxx...: "
                            "unknown key")
    assert fault.isprintable()


def test_a_huge_normal_gives_one_fault_and_no_warning(recwarn):
    [fault] = validate(_with(_doc(), "contacts.0.normal", [1e200, 0, 0]))
    assert fault == ("<dict>: contacts[0].normal: must be a unit vector within 1e-06 "
                     "(got norm 1e+200)")
    assert len(recwarn) == 0


def test_a_name_with_control_characters_is_refused():
    [fault] = validate(_with(_doc(), "name", "two\nlines"))
    assert fault == ('<dict>: name: must be at most 200 printable characters, no control '
                     'characters (got "two\\nlines")')


def test_a_file_name_with_a_newline_stays_on_one_line(tmp_path):
    path = tmp_path / "new\nline.json"
    path.write_text("{}")
    faults = validate(path)
    assert faults and all("\n" not in f and f.startswith(f"{tmp_path}/new\\nline.json: ")
                          for f in faults)


def test_faults_past_the_listing_limit_are_counted_in_one_line():
    doc = _hand_doc()
    doc["hand"]["jacobian"] = [[True] * 50] * 6
    faults = validate(doc)
    assert len(faults) == 100 + 1
    assert faults[-1] == "<dict>: (file): 200 more faults not listed"


def test_every_value_in_range_gives_a_grasp_without_overflow():
    """The corners of the ranges load to finite arrays (what the solvers get)."""
    doc = _with(_doc(), "external_wrench", [1e10, -1e10, 1e10, -1e10, 1e10, -1e10])
    for c in doc["contacts"]:
        c.update(position=[1e3, -1e3, 1e3], mu=100.0, fmin=1e-9, fmax=1e6,
                 weights=[1e6, 1e-6, 1e6], torsion_coefficient=1e3)
    grasp = from_dict(doc)
    for name in ("positions", "fmin", "fmax", "weights", "external_wrench", "G"):
        assert np.isfinite(getattr(grasp, name)).all(), name
    assert np.abs(grasp.G).max() <= 2e3
