"""``gfobench solvers`` and ``gfobench solve`` end to end (typer's CliRunner on the app,
and once through the installed console script)."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import cvxpy as cp
import pytest
from typer.testing import CliRunner

from gfobench.benchmarks.cli import app
from gfobench.benchmarks.cli.solve import SOLVE_KEYS, is_failure
from gfobench.problems import instances, io
from gfobench.solvers import available, ipopt
from gfobench.solvers.registry import REGISTRY

runner = CliRunner()
OWN_IDS = [
    "barrier:clarabel", "barrier:ecos", "barrier:scs", "margin:clarabel", "margin:ecos",
    "margin:scs", "barrier:clarabel-direct", "margin:clarabel-direct", "barrier:ipopt",
    "margin:ipopt",
]


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    """Every built-in, an infeasible load and a large sphere as grasp files."""
    folder = tmp_path_factory.mktemp("grasps")
    paths = {}
    grasps = [instances.build(name) for name in instances.builtin_names()]
    grasps.append(instances.twodisk("twodisk-heavy", (0.0, 0.0, -30.0, 0.0, 0.0, 0.0)))
    grasps.append(instances.build("sphere-n64-s0"))
    for grasp in grasps:
        paths[grasp.name] = folder / f"{grasp.name}.json"
        io.save(grasp, paths[grasp.name])
    return paths


def _lines(output: str) -> list[dict]:
    return [json.loads(line) for line in output.splitlines() if line.strip()]


def test_solvers_json_lists_every_registered_id():
    result = runner.invoke(app, ["solvers", "--json"])
    assert result.exit_code == 0, result.output
    rows = json.loads(result.output)
    assert [row["id"] for row in rows] == list(REGISTRY)
    by_id = {row["id"]: row for row in rows}
    for solver_id in OWN_IDS:
        row = by_id[solver_id]
        assert row["installed"] is True and row["version"]
        assert (row["formulation"], row["backend"]) == tuple(solver_id.split(":"))
        assert row["models"] == ["frictionless", "hard", "soft"]
    assert {row["id"] for row in rows if row["installed"]} == set(available())


def test_solvers_table_shows_every_id_and_version():
    result = runner.invoke(app, ["solvers"])
    assert result.exit_code == 0, result.output
    for solver_id in REGISTRY:
        assert solver_id in result.output
    assert "casadi" in result.output and "cvxpy" in result.output


def test_solve_json_prints_one_checked_object_per_instance(files):
    names = instances.builtin_names()
    result = runner.invoke(app, ["solve", *(str(files[n]) for n in names),
                                 "--solver", "barrier:clarabel-direct", "--json"])
    assert result.exit_code == 0, result.output
    records = _lines(result.output)
    assert [r["instance"] for r in records] == names
    for record in records:
        assert tuple(record) == SOLVE_KEYS
        assert record["solver"] == "barrier:clarabel-direct"
        assert record["status"] == "optimal" and record["check_passed"] is True
        assert record["barrier_cost"] == pytest.approx(record["objective"], rel=1e-5)
        assert record["min_margin"] > 0 and record["equilibrium_residual"] < 1e-6
        assert record["certificate_given"] is False and record["certificate_verified"] is False
        assert record["setup_time_s"] >= 0 and record["solve_time_s"] > 0
    soft = records[names.index("twodisk-soft")]
    assert [len(f) for f in soft["forces"]] == [4, 4]
    rest = records[names.index("twodisk-rest")]
    assert rest["forces"][0][0] == pytest.approx(7.3807, abs=1e-4)


def test_solve_shows_infeasibility_with_a_verified_certificate(files):
    result = runner.invoke(app, ["solve", str(files["twodisk-heavy"]),
                                 "--solver", "margin:clarabel", "--json"])
    assert result.exit_code == 0, result.output
    (record,) = _lines(result.output)
    assert record["status"] == "infeasible"
    assert record["forces"] is None and record["barrier_cost"] is None
    assert record["objective"] < 0 and record["certificate_verified"] is True


def test_solve_prints_a_readable_table(files):
    result = runner.invoke(app, ["solve", str(files["nosecone"]), str(files["twodisk-heavy"]),
                                 "--solver", "margin:ipopt", "--settings", "high"])
    assert result.exit_code == 0, result.output
    for text in ("nosecone", "twodisk-heavy", "optimal", "infeasible", "pass", "verified",
                 "forces"):
        assert text in result.output


def test_unknown_solver_is_one_line_listing_the_available_ids(files):
    result = runner.invoke(app, ["solve", str(files["nosecone"]), "--solver", "margin:gurobi"])
    assert result.exit_code == 2
    lines = result.output.strip().splitlines()
    assert len(lines) == 1 and "margin:gurobi" in lines[0]
    assert all(solver_id in lines[0] for solver_id in available())
    assert "Traceback" not in result.output


def test_an_instance_name_instead_of_a_file_gets_the_export_command(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    result = runner.invoke(app, ["solve", "twodisk-rest", "--solver", "barrier:newton"])
    assert result.exit_code == 2
    (line,) = result.output.strip().splitlines()
    assert line.startswith("twodisk-rest: (file): cannot read")
    assert line.endswith("gfobench instances export twodisk-rest -o twodisk-rest.json")
    result = runner.invoke(app, ["solve", "no-such-grasp", "--solver", "barrier:newton"])
    assert "instances export" not in result.output


def test_solver_patterns_expand_in_the_order_given_as_in_run(files):
    """--solver takes run's spec language: a pattern's matches in registry order, the
    specs in the order given, each solver once."""
    result = runner.invoke(app, ["solve", str(files["nosecone"]), "--solver",
                                 "margin:ipopt,margin:clarabel*,margin:ipopt", "--json"])
    assert result.exit_code == 0, result.output
    assert [r["solver"] for r in _lines(result.output)] == [
        "margin:ipopt", "margin:clarabel", "margin:clarabel-direct"]
    result = runner.invoke(app, ["solve", str(files["nosecone"]), "--solver", "margin:nope*"])
    assert result.exit_code == 2
    lines = result.output.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("--solver: 'margin:nope*': no such solver")


def test_bad_input_is_one_line_per_fault_before_solving(files, tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"schema": "gfobench.grasp/1", "contacts": [
        {"position": [0, 0, 0], "normal": [1, 0, 0], "mu": -1, "fmin": 1, "fmax": 2}]}))
    result = runner.invoke(app, ["solve", str(files["nosecone"]), str(bad),
                                 str(tmp_path / "missing.json"), "--solver", "margin:ipopt",
                                 "--settings", "medium", "--time-limit", "0"])
    assert result.exit_code == 2
    lines = result.output.strip().splitlines()
    assert any(line.startswith("--settings:") for line in lines)
    assert any(line.startswith("--time-limit:") for line in lines)
    assert any("bad.json" in line and "contacts[0].mu" in line for line in lines)
    assert any("missing.json" in line for line in lines)
    assert "nosecone" not in result.output and "Traceback" not in result.output


def test_missing_solver_option_is_refused_in_one_line(files):
    result = runner.invoke(app, ["solve", str(files["nosecone"])])
    assert result.exit_code == 2
    lines = result.output.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("--solver: required")


def test_unsupported_contact_model_is_bad_input(files, monkeypatch):
    monkeypatch.setattr(ipopt.IpoptMargin, "models", frozenset({"hard", "frictionless"}))
    result = runner.invoke(app, ["solve", str(files["twodisk-soft"]), str(files["nosecone"]),
                                 "--solver", "margin:ipopt"])
    assert result.exit_code == 2
    (line,) = result.output.strip().splitlines()
    assert "twodisk-soft.json" in line and "soft" in line and "margin:ipopt" in line


def test_a_backend_failure_exits_1(files, monkeypatch):
    def boom(*args, **kwargs):
        raise RuntimeError("backend exploded")

    monkeypatch.setattr(cp.Problem, "solve", boom)
    result = runner.invoke(app, ["solve", str(files["nosecone"]), "--solver", "barrier:scs",
                                 "--json"])
    assert result.exit_code == 1
    (record,) = _lines(result.output)
    assert record["status"] == "failed" and record["forces"] is None


def test_a_timeout_exits_1(files):
    result = runner.invoke(app, ["solve", str(files["sphere-n64-s0"]), str(files["nosecone"]),
                                 "--solver", "barrier:ipopt", "--time-limit", "1e-9", "--json"])
    assert result.exit_code == 1
    statuses = [r["status"] for r in _lines(result.output)]
    assert statuses[0] == "timeout"


def test_the_solver_is_warmed_up_before_anything_is_timed(files, monkeypatch):
    from gfobench.benchmarks import worker
    from gfobench.solvers.newton.solver import BarrierNewton

    calls = []
    # barrier:newton's own solve: it overrides Solver.solve with a lean path
    warm_up, solve = worker.warm_up, BarrierNewton.solve

    def spied_warm_up(solver, settings, time_limit):
        calls.append(("warm-up", solver.id, settings))
        warm_up(solver, settings, time_limit)

    def spied_solve(self, grasp, *args, **kwargs):
        calls.append(("solve", grasp.name))
        return solve(self, grasp, *args, **kwargs)

    monkeypatch.setattr(worker, "warm_up", spied_warm_up)
    monkeypatch.setattr(BarrierNewton, "solve", spied_solve)
    result = runner.invoke(app, ["solve", str(files["fivefinger"]), "--solver",
                                 "barrier:newton", "--settings", "low", "--json"])
    assert result.exit_code == 0, result.output
    assert calls[0] == ("warm-up", "barrier:newton", "low")
    assert [c[1] for c in calls[1:]] == ["twodisk-rest", "twodisk-soft", "twodisk-rest-lr2",
                                         "fivefinger"]


def test_the_console_script_solves_a_file(files):
    script = os.path.join(os.path.dirname(sys.executable), "gfobench")
    done = subprocess.run([script, "solve", str(files["fivefinger"]), "--solver",
                           "margin:clarabel-direct", "--json"],
                          capture_output=True, text=True, timeout=120, check=False)
    assert done.returncode == 0, done.stderr
    (record,) = _lines(done.stdout)
    assert record["status"] == "optimal" and record["objective"] > 0


@pytest.mark.parametrize(("status", "passed", "given", "verified", "failure"), [
    ("optimal", True, False, False, False),
    ("optimal", False, False, False, True),
    ("infeasible", False, True, True, False),
    ("infeasible", False, False, False, False),
    ("infeasible", False, True, False, True),
    ("failed", False, False, False, True),
    ("timeout", False, False, False, True),
])
def test_exit_code_1_counts_failures_and_rejected_claims(status, passed, given, verified,
                                                         failure):
    record = {"status": status, "check_passed": passed, "certificate_given": given,
              "certificate_verified": verified}
    assert is_failure(record) is failure


def test_backend_chatter_and_warnings_are_silenced(files, monkeypatch, capfd):
    """Whatever a backend prints while it solves (Python prints, warnings, and writes to
    the file descriptors as a C library makes them) never reaches the output."""
    import warnings

    from gfobench.solvers.base import Solver

    solve = Solver.solve

    def chatty(self, grasp, *args, **kwargs):
        print("CHATTER on stdout")
        print("CHATTER on stderr", file=sys.stderr)
        os.write(1, b"CHATTER on fd 1\n")
        os.write(2, b"CHATTER on fd 2\n")
        warnings.warn("CHATTER as a warning", RuntimeWarning, stacklevel=1)
        return solve(self, grasp, *args, **kwargs)

    monkeypatch.setattr(Solver, "solve", chatty)
    result = runner.invoke(app, ["solve", str(files["fivefinger"]), str(files["nosecone"]),
                                 "--solver", "barrier:newton", "--json"])
    assert result.exit_code == 0, result.output
    assert result.stderr == ""
    assert [r["instance"] for r in _lines(result.stdout)] == ["fivefinger", "nosecone"]
    leaked = capfd.readouterr()
    assert "CHATTER" not in leaked.out + leaked.err


@pytest.mark.parametrize("corner", ["high", "low"])
def test_grasps_at_the_corners_of_the_ranges_are_solved_without_overflow(corner, tmp_path):
    """Every number at the edge of its documented range: the file validates, and
    barrier:newton's answer is a judged status, never optimal with a NaN residual."""
    doc = io.to_dict(instances.build("twodisk-soft"))
    for c in doc["contacts"]:
        if corner == "high":
            c.update(position=[1e3 * x / abs(x) if x else x for x in c["position"]], mu=100.0,
                     fmin=1e-9, fmax=1e6, weights=[1e6, 1e-6, 1e6], torsion_coefficient=1e3)
        else:
            c.update(mu=1e-6, fmin=1e-9, fmax=2e-9, weights=[1e-6, 1e-6, 1e-6],
                     torsion_coefficient=1e-9)
    doc["external_wrench"] = [1e10, 0, -1e10, 0, 1e10, 0] if corner == "high" else [0] * 6
    path = tmp_path / f"{corner}.json"
    path.write_text(json.dumps(doc))
    result = runner.invoke(app, ["solve", str(path), "--solver", "barrier:newton", "--json"])
    assert result.exit_code in (0, 1) and result.stderr == "", result.output
    (record,) = _lines(result.stdout)
    assert record["status"] in ("optimal", "infeasible", "failed")
    if record["status"] == "optimal":
        assert record["equilibrium_residual"] is not None and record["checker_passed"]


# -- names and help texts are printed as they are, never read as rich markup ------------

def test_names_with_brackets_print_as_they_are(tmp_path):
    """Instance names that look like rich markup and a grid whose specs differ only in
    their brackets: each table row and title shows them whole."""
    paths = []
    for k, name in enumerate(("grip[/b]", "grip[bold]x")):
        paths.append(tmp_path / f"grip{k}.json")
        paths[-1].write_text(json.dumps({**io.to_dict(instances.build("fivefinger")),
                                         "name": name}))
    result = runner.invoke(app, ["solve", *map(str, paths), "--solver",
                                 "pyramid-lp:highs[facets=[4,16]]"])
    assert result.exit_code == 0, result.output
    rows = [line.split("│")[1:3] for line in result.output.splitlines()
            if line.startswith("│ pyramid-lp")]
    assert [[cell.strip() for cell in row] for row in rows] == [
        [f"pyramid-lp:highs[facets={m}]", name] for m in (4, 16)
        for name in ("grip[/b]", "grip[bold]x")]
    assert "grip[/b]: forces (pyramid-lp:highs[facets=16])" in result.output
    alone = runner.invoke(app, ["solve", str(paths[0]), "--solver",
                                "pyramid-lp:highs[facets=4]"])
    assert alone.exit_code == 0, alone.output
    assert alone.output.split()[0] == "pyramid-lp:highs[facets=4]"  # the table's title


@pytest.mark.parametrize(("command", "text"), [
    ("report", "Folder of the report [default: RUN/report]."),
    ("run", "ID[name=value,name=[v1,v2]]"),
    ("solve", "(pyramid-lp:highs[facets=16]; grids as in run)"),
])
def test_help_texts_show_their_brackets(command, text):
    result = runner.invoke(app, [command, "--help"], env={"COLUMNS": "400"})
    assert result.exit_code == 0, result.output
    assert text in result.output


def test_no_help_text_holds_what_rich_would_read_as_markup():
    """Every help text of every command, as typer hands it to rich, shows every '['."""
    import typer.main
    from rich.markup import render

    def texts(command):
        yield command.help or ""
        for param in command.params:
            yield getattr(param, "help", None) or ""
        for sub in getattr(command, "commands", {}).values():
            yield from texts(sub)

    for text in texts(typer.main.get_command(app)):
        assert render(text).plain.count("[") == text.count("["), text
