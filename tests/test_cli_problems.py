"""The problem commands of the command line: ``validate`` on every kind of bad input (one
table, one real ``gfobench validate`` process), ``instances``, ``instances export`` and
``analyze``."""

from __future__ import annotations

import copy
import json
import shutil
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest
from typer.testing import CliRunner

from gfobench.benchmarks.cli import app
from gfobench.problems import instances, load


def _gfobench() -> str:
    beside = Path(sys.executable).parent / "gfobench"
    found = str(beside) if beside.exists() else shutil.which("gfobench")
    assert found, "the gfobench console script is not installed"
    return found


def _run(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run(
        [_gfobench(), *args], cwd=cwd, capture_output=True, text=True, timeout=120
    )


def _valid() -> dict:
    """A valid document with every model, a hand with both inertias (len(t) = 8, q = 2)."""
    return {
        "schema": "gfobench.grasp/1",
        "name": "table",
        "reference_point": [0, 0, 0],
        "external_wrench": [0, 0, -1, 0, 0, 0],
        "contacts": [
            {
                "position": [-1, 0, 0],
                "normal": [1, 0, 0],
                "model": "hard",
                "mu": 0.5,
                "fmin": 1,
                "fmax": 10,
                "weights": [1, 1, 1],
            },
            {
                "position": [1, 0, 0],
                "normal": [-1, 0, 0],
                "model": "soft",
                "mu": 0.5,
                "torsion_coefficient": 0.5,
                "fmin": 1,
                "fmax": 10,
                "weights": [1, 1, 1],
            },
            {
                "position": [0, 0, -1],
                "normal": [0, 0, 1],
                "model": "frictionless",
                "fmin": 1,
                "fmax": 10,
                "weights": [1, 1],
            },
        ],
        "hand": {
            "jacobian": [[float(r == k) for k in range(2)] for r in range(8)],
            "joint_inertia": [[2, 0], [0, 2]],
            "object_inertia": [[float(r == k) for k in range(6)] for r in range(6)],
        },
        "units": {"length": "cm", "force": "N"},
    }


def _edit(change: Callable[[dict], None]) -> str:
    """The JSON text of the valid document after ``change`` (NaN/Infinity as tokens)."""
    document = copy.deepcopy(_valid())
    change(document)
    return json.dumps(document)


def _set(path: str, value) -> Callable[[dict], None]:
    """A change setting the field at ``path`` (``contacts.1.mu``) to ``value``."""

    def change(document: dict) -> None:
        *parents, last = [int(p) if p.isdigit() else p for p in path.split(".")]
        for key in parents:
            document = document[key]
        document[last] = value

    return change


def _delete(path: str) -> Callable[[dict], None]:
    def change(document: dict) -> None:
        *parents, last = [int(p) if p.isdigit() else p for p in path.split(".")]
        for key in parents:
            document = document[key]
        del document[last]

    return change


def _both(*changes: Callable[[dict], None]) -> Callable[[dict], None]:
    def change(document: dict) -> None:
        for one in changes:
            one(document)

    return change


C0, C1, C2 = "contacts[0]", "contacts[1]", "contacts[2]"
ROW = [1.0, 0.0]

#: case → (file text, or None for a file that does not exist; expected [(field, rule)])
CASES: dict[str, tuple[str | bytes | None, list[tuple[str, str]]]] = {
    # the file
    "missing_file": (None, [("(file)", "cannot read (No such file or directory)")]),
    "not_json": ('{"schema": "gfobench.grasp/1",', [("(file)", "not valid JSON")]),
    "text": ("contacts: []", [("(file)", "not valid JSON: Expecting value (line 1")]),
    "not_utf8": (b'{"name": "\xff"}', [("(file)", "not UTF-8")]),
    "not_object": ("[1, 2, 3]", [("(top level)", "must be a JSON object (got a list)")]),
    # schema and required fields
    "no_schema": (_edit(_delete("schema")), [("schema", "required field is missing")]),
    "wrong_schema": (
        _edit(_set("schema", "gfobench.grasp/2")),
        [("schema", 'must be "gfobench.grasp/1" (got "gfobench.grasp/2")')],
    ),
    "no_name": (_edit(_delete("name")), [("name", "required field is missing")]),
    "no_wrench": (_edit(_delete("external_wrench")), [("external_wrench", "missing")]),
    "no_units": (_edit(_delete("units")), [("units", "required field is missing")]),
    "no_length_unit": (_edit(_delete("units.length")), [("units.length", "missing")]),
    "no_position": (_edit(_delete("contacts.0.position")), [(f"{C0}.position", "missing")]),
    "no_normal": (_edit(_delete("contacts.1.normal")), [(f"{C1}.normal", "missing")]),
    "no_fmin": (_edit(_delete("contacts.2.fmin")), [(f"{C2}.fmin", "missing")]),
    "no_fmax": (_edit(_delete("contacts.0.fmax")), [(f"{C0}.fmax", "missing")]),
    "no_jacobian": (_edit(_delete("hand.jacobian")), [("hand.jacobian", "missing")]),
    # shapes
    "short_reference": (
        _edit(_set("reference_point", [0, 0])),
        [("reference_point", "must be a list of 3 numbers (got 2 entries)")],
    ),
    "long_wrench": (
        _edit(_set("external_wrench", [0] * 7)),
        [("external_wrench", "must be a list of 6 numbers (got 7 entries)")],
    ),
    "position_number": (
        _edit(_set("contacts.0.position", 3)),
        [(f"{C0}.position", "must be a list of 3 numbers (got a number)")],
    ),
    "normal_four": (_edit(_set("contacts.1.normal", [1, 0, 0, 0])), [(f"{C1}.normal", "3")]),
    "contacts_object": (_edit(_set("contacts", {})), [("contacts", "must be a list")]),
    "contact_list": (_edit(_set("contacts.1", [1])), [(C1, "must be an object (got a list)")]),
    "jacobian_rows": (
        _edit(lambda d: d["hand"]["jacobian"].pop()),
        [("hand.jacobian", "len(t) = 8 × q matrix, a list of rows (got 7 rows)")],
    ),
    "jacobian_ragged": (
        _edit(_set("hand.jacobian.3", [1.0, 0.0, 0.0])),
        [("hand.jacobian[3]", "must be a list of 2 numbers (got 3 entries)")],
    ),
    "jacobian_flat": (
        _edit(_set("hand.jacobian", [0.0] * 8)),
        [("hand.jacobian", "a list of rows (row 0 is a number 0.0)")],
    ),
    "jacobian_empty_rows": (
        _edit(_set("hand.jacobian", [[]] * 8)),
        [("hand.jacobian", "at least one column")],
    ),
    "jacobian_for_soft": (
        _edit(_set("contacts.1.model", "hard")),
        [("hand.jacobian", "len(t) = 7"), (f"{C1}.torsion_coefficient", "only allowed on a soft")],
    ),
    "joint_inertia_shape": (
        _edit(_set("hand.joint_inertia", [[1, 0, 0], [0, 1, 0], [0, 0, 1]])),
        [("hand.joint_inertia", "q × q = 2 × 2 matrix, a list of rows (got 3 rows)")],
    ),
    "object_inertia_shape": (
        _edit(_set("hand.object_inertia", [[1.0] * 5] * 5)),
        [("hand.object_inertia", "6 × 6 matrix")],
    ),
    "joint_inertia_asymmetric": (
        _edit(_set("hand.joint_inertia", [[2, 1], [0, 2]])),
        [("hand.joint_inertia", "must be symmetric")],
    ),
    "joint_inertia_indefinite": (
        _edit(_set("hand.joint_inertia", [[1, 0], [0, -1]])),
        [("hand.joint_inertia", "must be positive definite")],
    ),
    # NaN and infinity, JSON tokens included
    "nan_position": (
        _edit(_set("contacts.0.position.1", float("nan"))),
        [(f"{C0}.position[1]", "must be finite (got NaN)")],
    ),
    "inf_wrench": (
        _edit(_set("external_wrench.4", float("inf"))),
        [("external_wrench[4]", "must be finite (got Infinity)")],
    ),
    "minus_inf_jacobian": (
        _edit(_set("hand.jacobian.5.1", float("-inf"))),
        [("hand.jacobian[5][1]", "must be finite (got -Infinity)")],
    ),
    "nan_inertia": (
        _edit(_set("hand.object_inertia.2.2", float("nan"))),
        [("hand.object_inertia[2][2]", "must be finite")],
    ),
    "huge_literal": (
        _edit(_set("contacts.2.fmax", 1.0)).replace('"fmax": 1.0', '"fmax": 1e400'),
        [(f"{C2}.fmax", "must be finite")],
    ),
    "nan_mu": (_edit(_set("contacts.0.mu", float("nan"))), [(f"{C0}.mu", "must be finite")]),
    # normals
    "zero_normal": (_edit(_set("contacts.0.normal", [0, 0, 0])), [(f"{C0}.normal", "zero")]),
    "long_normal": (
        _edit(_set("contacts.2.normal", [0, 0, 1.001])),
        [(f"{C2}.normal", "must be a unit vector within 1e-06 (got norm 1.001)")],
    ),
    "short_normal": (_edit(_set("contacts.1.normal", [-0.5, 0, 0])), [(f"{C1}.normal", "unit")]),
    # friction
    "negative_mu": (_edit(_set("contacts.0.mu", -0.5)), [(f"{C0}.mu", "must be > 0 (got -0.5)")]),
    "zero_mu": (_edit(_set("contacts.1.mu", 0)), [(f"{C1}.mu", "must be > 0 (got 0)")]),
    "mu_frictionless": (
        _edit(_set("contacts.2.mu", 0.5)),
        [(f"{C2}.mu", "not allowed on a frictionless contact")],
    ),
    "no_mu_hard": (_edit(_delete("contacts.0.mu")), [(f"{C0}.mu", "missing (on a hard")]),
    "no_mu_soft": (_edit(_delete("contacts.1.mu")), [(f"{C1}.mu", "missing (on a soft")]),
    # force limits
    "zero_fmin": (_edit(_set("contacts.0.fmin", 0)), [(f"{C0}.fmin", "must be > 0 (got 0)")]),
    "negative_fmin": (_edit(_set("contacts.2.fmin", -1)), [(f"{C2}.fmin", "must be > 0")]),
    "fmin_equals_fmax": (
        _edit(_set("contacts.1.fmin", 10)),
        [(f"{C1}.fmax", "must be > fmin (got fmax 10, fmin 10)")],
    ),
    "fmin_above_fmax": (
        _edit(_set("contacts.0.fmax", 0.5)),
        [(f"{C0}.fmax", "must be > fmin (got fmax 0.5, fmin 1)")],
    ),
    # weights
    "zero_weight": (
        _edit(_set("contacts.0.weights.2", 0)),
        [(f"{C0}.weights[2]", "must be > 0 (got 0)")],
    ),
    "negative_weight": (
        _edit(_set("contacts.2.weights.0", -1)),
        [(f"{C2}.weights[0]", "must be > 0")],
    ),
    "two_weights_hard": (
        _edit(_set("contacts.0.weights", [1, 1])),
        [(f"{C0}.weights", "must have 3 entries on a hard contact (got 2)")],
    ),
    "four_weights_soft": (
        _edit(_set("contacts.1.weights", [1, 1, 1, 1])),
        [(f"{C1}.weights", "must have 3 entries on a soft contact (got 4)")],
    ),
    "three_weights_frictionless": (
        _edit(_set("contacts.2.weights", [1, 1, 1])),
        [(f"{C2}.weights", "must have 2 entries on a frictionless contact (got 3)")],
    ),
    # models and units
    "unknown_model": (
        _edit(_set("contacts.0.model", "rigid")),
        [(f"{C0}.model", 'must be one of hard, soft, frictionless (got "rigid")')],
    ),
    "unknown_length_unit": (
        _edit(_set("units.length", "in")),
        [("units.length", 'must be one of m, cm, mm (got "in")')],
    ),
    "unknown_force_unit": (
        _edit(_set("units.force", "kN")),
        [("units.force", 'must be "N" (got "kN")')],
    ),
    # soft contacts and torsion
    "soft_no_torsion": (
        _edit(_delete("contacts.1.torsion_coefficient")),
        [(f"{C1}.torsion_coefficient", "required field is missing (on a soft contact)")],
    ),
    "zero_torsion": (
        _edit(_set("contacts.1.torsion_coefficient", 0)),
        [(f"{C1}.torsion_coefficient", "must be > 0 (got 0)")],
    ),
    "torsion_on_hard": (
        _edit(_set("contacts.0.torsion_coefficient", 0.5)),
        [(f"{C0}.torsion_coefficient", "only allowed on a soft contact (model is hard)")],
    ),
    "torsion_on_frictionless": (
        _edit(_set("contacts.2.torsion_coefficient", 0.5)),
        [(f"{C2}.torsion_coefficient", "(model is frictionless)")],
    ),
    # no contacts
    "no_contacts": (_edit(_set("contacts", [])), [("contacts", "at least one contact (got 0)")]),
    # unknown keys, duplicates, wrong types
    "typo_in_contact": (
        _edit(_set("contacts.0.frition", 0.5)),
        [(f"{C0}.frition", "unknown key (allowed: position, normal, fmin, fmax, model, mu,")],
    ),
    "unknown_top_key": (_edit(_set("note", "hello")), [("note", "unknown key")]),
    "unknown_hand_key": (_edit(_set("hand.inertia", 1)), [("hand.inertia", "unknown key")]),
    "duplicate_key": (
        _edit(lambda d: None).replace('"name": "table"', '"name": "a", "name": "b"'),
        [("name", "duplicate key")],
    ),
    "boolean_fmax": (
        _edit(_set("contacts.0.fmax", True)),
        [(f"{C0}.fmax", "must be a number (got a boolean true)")],
    ),
    "string_position": (
        _edit(_set("contacts.1.position.0", "1")),
        [(f"{C1}.position[0]", 'must be a number (got a string "1")')],
    ),
    "null_mu": (_edit(_set("contacts.0.mu", None)), [(f"{C0}.mu", "must be a number (got null)")]),
    "string_weight": (_edit(_set("contacts.2.weights.1", "1")), [(f"{C2}.weights[1]", "number")]),
    "empty_name": (_edit(_set("name", "")), [("name", "must be a non-empty string")]),
    "model_number": (_edit(_set("contacts.0.model", 1)), [(f"{C0}.model", "must be one of")]),
    # several faults in one file: one line each
    "two_faults": (
        _edit(_both(_set("contacts.0.mu", -0.5), _set("contacts.2.fmin", 0))),
        [(f"{C0}.mu", "must be > 0"), (f"{C2}.fmin", "must be > 0")],
    ),
    "many_faults": (
        _edit(
            _both(
                _delete("schema"),
                _set("units.length", "inch"),
                _set("external_wrench.0", float("nan")),
                _set("contacts.1.normal", [0, 0, 0]),
                _set("contacts.2.mu", 1),
                _set("hand.joint_inertia", [[1]]),
            )
        ),
        [
            ("schema", "missing"),
            ("units.length", "must be one of"),
            ("external_wrench[0]", "must be finite"),
            (f"{C1}.normal", "zero"),
            (f"{C2}.mu", "not allowed"),
            ("hand.joint_inertia", "2 × 2"),
        ],
    ),
}


def _write_cases(folder: Path) -> list[str]:
    """Write every case as ``<case>.json`` in ``folder``; the file names, in table order."""
    (folder / "directory.json").mkdir()
    names = []
    for case, (text, _) in CASES.items():
        name = f"{case}.json"
        if isinstance(text, bytes):
            (folder / name).write_bytes(text)
        elif text is not None:
            (folder / name).write_text(text, encoding="utf-8")
        names.append(name)
    return names


def test_validate_refuses_every_bad_input_with_one_line_per_fault(tmp_path):
    names = _write_cases(tmp_path)
    (tmp_path / "valid.json").write_text(json.dumps(_valid()))
    result = _run("validate", "valid.json", *names, "directory.json", cwd=tmp_path)

    assert result.returncode == 2
    assert "Traceback" not in result.stdout + result.stderr
    assert result.stdout.splitlines() == ["valid.json: ok"]
    lines = result.stderr.splitlines()
    by_file: dict[str, list[str]] = {}
    for line in lines:
        file, _, rest = line.partition(": ")
        by_file.setdefault(file, []).append(rest)
    assert set(by_file) == {*names, "directory.json"}, "every line names a bad file"
    assert by_file["directory.json"] == ["(file): cannot read: a directory, not a regular file"]
    for name, (_, expected) in zip(names, CASES.values(), strict=True):
        found = by_file[name]
        assert len(found) == len(expected), (name, found)
        for field, rule in expected:
            assert any(line.startswith(f"{field}: ") and rule in line for line in found), (
                name,
                field,
                rule,
                found,
            )


def test_valid_files_pass_and_an_exported_instance_reloads_equal(tmp_path):
    (tmp_path / "valid.json").write_text(json.dumps(_valid()))
    export = _run("instances", "export", "twodisk-soft", "-o", "soft.json", cwd=tmp_path)
    assert export.returncode == 0, export.stderr
    assert export.stdout.strip() == "wrote soft.json (twodisk-soft, 2 contacts)"
    result = _run("validate", "valid.json", "soft.json", cwd=tmp_path)
    assert (result.returncode, result.stderr) == (0, "")
    assert result.stdout.splitlines() == ["valid.json: ok", "soft.json: ok"]
    assert load(tmp_path / "soft.json") == instances.build("twodisk-soft")


# -- in-process: instances, export and analyze --------------------------------------------
runner = CliRunner()


def _one_line_refusal(args: list[str], start: str) -> None:
    result = runner.invoke(app, args)
    assert result.exit_code == 2, result.output
    assert result.exception is None or isinstance(result.exception, SystemExit)
    assert result.stdout == ""
    lines = result.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith(start), lines


def test_instances_lists_builtins_and_families():
    result = runner.invoke(app, ["instances"])
    assert result.exit_code == 0, result.output
    rows = {line.split()[0]: line.split() for line in result.stdout.splitlines() if line.strip()}
    for name in instances.builtin_names():
        grasp = instances.build(name)
        assert rows[name][1] == str(grasp.n_contacts)
        assert rows[name][2] == ", ".join(sorted(grasp.model_names))
    assert rows["twodisk-soft"][2] == "soft"
    for family, description in instances.families().items():
        assert rows[family][1] == instances.family_members(family, 1)[0]
        assert " ".join(description.split()) in result.stdout


def test_instances_family_lists_example_members():
    result = runner.invoke(app, ["instances", "--family", "sphere"])
    assert result.exit_code == 0, result.output
    members = instances.family_members("sphere", 5)
    for member in members:
        line = next(line for line in result.stdout.splitlines() if line.split()[:1] == [member])
        assert line.split()[1] == str(instances.build(member).n_contacts)
    _one_line_refusal(["instances", "--family", "torus"], "torus: unknown family")


def test_instances_family_takes_every_family_run_family_takes():
    from gfobench.benchmarks.plan import run_families

    for family in run_families():
        result = runner.invoke(app, ["instances", "--family", family])
        assert result.exit_code == 0, (family, result.output)
        assert result.stdout.startswith(f"Family {family}: ")
    builtin = runner.invoke(app, ["instances", "--family", "builtin"]).stdout
    listed = {line.split()[0] for line in builtin.splitlines()[3:]}
    assert listed == {*instances.builtin_names(), *instances.published_names()}
    assert len(runner.invoke(app, ["instances", "--family", "user"]).stdout.splitlines()) == 1


@pytest.mark.parametrize("name", instances.builtin_names() + ["cylinder-n8-s2"])
def test_export_writes_any_instance_and_it_reloads_equal(name, tmp_path):
    path = tmp_path / f"{name}.json"
    result = runner.invoke(app, ["instances", "export", name, "-o", str(path)])
    assert result.exit_code == 0, result.output
    assert load(path) == instances.build(name)


def test_export_refuses_unknown_names_and_unwritable_paths(tmp_path):
    _one_line_refusal(
        ["instances", "export", "teapot", "-o", str(tmp_path / "t.json")],
        "teapot: unknown instance 'teapot'",
    )
    _one_line_refusal(
        ["instances", "export", "sphere-n1-s0", "-o", str(tmp_path / "s.json")],
        "sphere-n1-s0: unknown instance",
    )
    unwritable = str(tmp_path / "no" / "such" / "dir.json")
    _one_line_refusal(
        ["instances", "export", "nosecone", "-o", unwritable], f"{unwritable}: (file): cannot write"
    )
    _one_line_refusal(
        ["instances", "export", "nosecone", "-o", str(tmp_path)],
        f"{tmp_path}: (file): cannot write",
    )


def test_analyze_refuses_bad_files_and_unknown_names(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text(_edit(_set("contacts.0.mu", -0.5)))
    _one_line_refusal(["analyze", str(bad)], f"{bad}: contacts[0].mu: must be > 0")
    _one_line_refusal(["analyze", str(tmp_path / "absent.json")], f"{tmp_path}/absent.json: ")
    _one_line_refusal(["analyze", "teapot"], "teapot: unknown instance")


def test_analyze_prints_lines_or_json_for_a_name_and_a_file(tmp_path):
    from gfobench.problems.analysis import analyze

    expected = analyze(instances.build("twodisk-rest"))
    by_name = runner.invoke(app, ["analyze", "twodisk-rest"])
    assert by_name.exit_code == 0, by_name.output
    assert by_name.stdout.splitlines() == expected.lines()
    path = tmp_path / "rest.json"
    export = runner.invoke(app, ["instances", "export", "twodisk-rest", "-o", str(path)])
    assert export.exit_code == 0, export.output
    as_json = runner.invoke(app, ["analyze", str(path), "--json"])
    assert as_json.exit_code == 0, as_json.output
    assert json.loads(as_json.stdout) == json.loads(json.dumps(expected.to_dict()))


def test_every_command_explains_itself():
    for command in (["instances"], ["instances", "export"], ["validate"], ["analyze"]):
        result = runner.invoke(app, [*command, "--help"])
        assert result.exit_code == 0
        assert "Usage" in result.stdout
    assert "FILE: FIELD: RULE" in runner.invoke(app, ["validate", "--help"]).stdout


# -- hostile files: each judged on its own, one line per fault ---------------------------
def test_one_bad_file_never_suppresses_the_report_for_the_others(tmp_path):
    """A 4301-digit integer, deep nesting, a device, a FIFO and a 1 GB sparse file amid
    valid files, through the real console script: every file answered, one line each."""
    import os

    good = [tmp_path / f"good{k}.json" for k in range(3)]
    for path in good:
        path.write_text(_edit(lambda d: d))
    huge = tmp_path / "huge.json"
    huge.write_text(_edit(_set("contacts.0.mu", 0.25)).replace("0.25", "9" * 4301, 1))
    deep = tmp_path / "deep.json"
    deep.write_text("[" * 100_000 + "]" * 100_000)
    fifo = tmp_path / "fifo.json"
    os.mkfifo(fifo)
    sparse = tmp_path / "sparse.json"
    with open(sparse, "wb") as handle:
        handle.truncate(2**30)
    names = [good[0], huge, good[1], deep, "/dev/zero", fifo, sparse, good[2]]
    result = _run("validate", *map(str, names), cwd=tmp_path)
    assert result.returncode == 2
    assert result.stdout.splitlines() == [f"{p}: ok" for p in good]
    assert result.stderr.splitlines() == [
        f"{huge}: contacts[0].mu: must be finite (got a 4301-digit integer)",
        f"{deep}: (file): not valid JSON: nested too deeply",
        "/dev/zero: (file): cannot read: a device, not a regular file",
        f"{fifo}: (file): cannot read: a FIFO, not a regular file",
        f"{sparse}: (file): cannot read: larger than 16777216 bytes (1073741824 bytes)",
    ]


def test_a_control_character_in_a_file_name_stays_on_its_line(tmp_path):
    path = tmp_path / "new\nline\x1b.json"
    path.write_text(_edit(lambda d: d))
    result = runner.invoke(app, ["validate", str(path)])
    assert result.exit_code == 0
    assert result.stdout == f"{tmp_path}/new\\nline\\x1b.json: ok\n"
    bad = tmp_path / "bad\tname.json"
    bad.write_text("{}")
    result = runner.invoke(app, ["validate", str(bad)])
    assert result.exit_code == 2
    assert all(line.startswith(f"{tmp_path}/bad\\tname.json: ")
               for line in result.stderr.splitlines())


@pytest.mark.parametrize(
    ("path", "value", "rule"),
    [
        ("contacts.0.mu", 1e308, "contacts[0].mu: must be in [1e-06, 100]"),
        ("contacts.0.position.0", 1e308,
         "contacts[0].position[0]: must be in [-100000, 100000] cm (-1000 to 1000 m)"),
        ("hand.jacobian.0.0", 1e300, "hand.jacobian[0][0]: must be in [-1e+06, 1e+06]"),
        ("hand.object_inertia.0.0", 1e-31,
         "hand.object_inertia: must have every eigenvalue ≥ 1e-12 (got 1e-31)"),
    ],
)
def test_analyze_refuses_what_it_could_not_analyze(tmp_path, path, value, rule):
    """The files that crashed analyze (ZeroDivisionError, a singular matrix, an SVD that
    did not converge) are refused by range, in one line."""
    bad = tmp_path / "bad.json"
    bad.write_text(_edit(_set(path, value)))
    _one_line_refusal(["analyze", str(bad)], f"{bad}: {rule}")


def test_analyze_judges_each_source_on_its_own(tmp_path):
    from gfobench.problems.analysis import analyze

    bad = tmp_path / "bad.json"
    bad.write_text(_edit(_set("contacts.0.mu", -0.5)))
    result = runner.invoke(app, ["analyze", "twodisk-rest", str(bad), "teapot", "nosecone",
                                 "--json"])
    assert result.exit_code == 2
    expected = [analyze(instances.build(n)).to_dict() for n in ("twodisk-rest", "nosecone")]
    assert [json.loads(line) for line in result.stdout.splitlines()] == json.loads(
        json.dumps(expected))
    assert [line.split(":")[0] for line in result.stderr.splitlines()] == [str(bad), "teapot"]
    text = runner.invoke(app, ["analyze", "twodisk-rest", "nosecone"])
    assert text.exit_code == 0
    blocks = ["\n".join(analyze(instances.build(n)).lines()) for n in ("twodisk-rest", "nosecone")]
    assert text.stdout == "\n\n".join(blocks) + "\n"


def test_analyze_of_a_hand_too_large_for_the_dense_tests_is_one_line_and_exit_1(tmp_path):
    from gfobench.problems.analysis import MAX_HAND_SIZE

    doc = json.loads(_edit(lambda d: d))
    n = MAX_HAND_SIZE // 3 + 1
    doc["contacts"] = [doc["contacts"][0]] * n
    doc["hand"] = {"jacobian": [[1.0, 0.0]] * (3 * n)}
    path = tmp_path / "large.json"
    path.write_text(json.dumps(doc))
    result = runner.invoke(app, ["analyze", str(path)])
    assert result.exit_code == 1 and result.stdout == ""
    assert result.stderr == (f"{path}: (analysis): the hand tests are dense and limited to "
                             f"len(t) ≤ {MAX_HAND_SIZE} (this grasp has len(t) = {3 * n})\n")
