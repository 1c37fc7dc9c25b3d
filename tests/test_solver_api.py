"""The solver API: facts declared on the classes and checked at registration, typed
options refused in one line, backend options that reach the backend, the spec grammar and
its grids through ``run``, a plug-in solver registered through the ``gfobench.solvers``
entry-point group and run through ``solve``, ``run``, ``report`` and ``check``, answers
that do not depend on what a solver object solved before, the one result record, and the
generated tables of ``docs/solvers.md``."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import textwrap
from dataclasses import fields
from importlib import metadata
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from typer.testing import CliRunner

from gfobench.benchmarks import fragility, solver_docs, store
from gfobench.benchmarks.cli import app
from gfobench.benchmarks.rows import ResultRow
from gfobench.problems import instances
from gfobench.solvers import available, get, registry
from gfobench.solvers.base import Backend, Solver
from gfobench.solvers.clarabel_direct import ClarabelMargin
from gfobench.solvers.options import Option, OptionError, expand, spec_text

GFOBENCH = Path(sys.executable).parent / "gfobench"
#: a plug-in: a new module on an installed backend (Clarabel), found through its
#: distribution's entry point, as a package outside the repository would be
PLUGIN = '''
"""margin:clarabel-raw: Clarabel's margin problem with its data equilibration off."""
from gfobench.solvers.backends import CLARABEL
from gfobench.solvers.clarabel_direct import ClarabelMargin


class ClarabelMarginRaw(ClarabelMargin):
    """margin:clarabel-direct without Clarabel's equilibration."""

    backend = "clarabel-raw"
    backends = {"clarabel-raw": CLARABEL}

    def native_options(self):
        return {"equilibrate_enable": False, **super().native_options()}
'''
PLUGIN_ID = "margin:clarabel-raw"
#: the second solver module in the repository added the same way (one module, one registry
#: line): SCS's own API on the margin problem
IN_REPO_ID = "margin:scs-direct"
GRID = "pyramid-lp:highs[facets=[4,8,16]]"
#: a feasible and an infeasible load-ratio member (labels by construction: no truth unit)
INSTANCES = "fivefinger-lr0.5,fivefinger-lr2"


def cli(*args: str):
    return CliRunner().invoke(app, list(args))


# -- options ---------------------------------------------------------------------------


def test_unknown_and_ill_typed_options_are_refused_in_one_line_listing_the_valid_ones():
    with pytest.raises(OptionError) as unknown:
        get("barrier:newton", foo="bar")
    assert "unknown option 'foo'" in str(unknown.value)
    assert all(name in str(unknown.value) for name in ("kappa_rel", "max_iterations"))
    with pytest.raises(OptionError, match="facets: must be one of 4, 8, 16"):
        get("pyramid-lp:highs[facets=eight]")
    with pytest.raises(OptionError, match="max_iterations: must be an integer"):
        get("barrier:newton", max_iterations=2.5)
    with pytest.raises(OptionError, match="accuracy level"):
        get("pyramid-qp:osqp", eps_abs=1e-3)
    with pytest.raises(OptionError, match="time limit"):
        get("barrier:clarabel-direct", time_limit=1.0)
    assert "\n" not in str(unknown.value)


def test_a_backend_option_reaches_the_backend():
    grasp = instances.build("nosecone")
    free = get("barrier:clarabel-direct").solve(grasp)
    capped = get("barrier:clarabel-direct", max_iter=3).solve(grasp)
    assert free.status == "optimal" and free.iterations > 3
    assert capped.iterations == 3 and capped.status == "failed"
    assert capped.info["raw_status"] == "MaxIterations"
    assert capped.solver == "barrier:clarabel-direct[max_iter=3]"
    through_cvxpy = get("margin:clarabel[max_iter=2]").solve(grasp)
    assert through_cvxpy.iterations == 2 and through_cvxpy.status == "failed"
    unpolished = get("pyramid-qp:osqp", polish=False).solve(grasp)
    assert unpolished.status == "optimal" and unpolished.info["options"]["polish"] is False


@given(facets=st.sampled_from([4, 8, 16]), variant=st.sampled_from(["inner", "outer"]),
       limit=st.integers(1, 10**6))
def test_a_canonical_spec_names_the_same_solver(facets, variant, limit):
    options = {"simplex_iteration_limit": limit, "facets": facets, "variant": variant}
    solver = get("pyramid-lp:highs", **options)
    assert solver.id == f"pyramid-lp:highs[variant={variant},facets={facets}," \
                        f"simplex_iteration_limit={limit}]"
    again = get(solver.id)
    assert again.id == solver.id and again.options == solver.options


def test_grids_expand_to_every_combination_in_order():
    assert expand("a:b[x=[1,2],y=[u,v]],c:d") == [
        ("a:b", {"x": "1", "y": "u"}), ("a:b", {"x": "1", "y": "v"}),
        ("a:b", {"x": "2", "y": "u"}), ("a:b", {"x": "2", "y": "v"}), ("c:d", {})]
    for bad in ("a:b[x=1", "a:b]x=1[", "a:b[x]", "a:b[x=1,x=2]", "a:b[x=[1,]]"):
        with pytest.raises(OptionError):
            expand(bad)
    declared = {"x": Option("x", int, 1, "x"), "y": Option("y", bool, None, "y")}
    assert spec_text("a:b", declared, {"y": False, "x": 3}) == "a:b[x=3,y=false]"


def test_the_command_line_refuses_a_bad_option_with_one_line_and_exit_2(tmp_path):
    path = tmp_path / "nosecone.json"
    from gfobench.problems import io

    io.save(instances.build("nosecone"), path)
    for spec, text in (("barrier:newton[foo=bar]", "unknown option 'foo'"),
                       ("pyramid-lp:highs[facets=x]", "facets: must be one of")):
        for args in (["solve", str(path), "--solver", spec],
                     ["run", "--suite", "smoke", "--solvers", spec,
                      "--out", str(tmp_path / "never")]):
            result = cli(*args)
            assert result.exit_code == 2, result.output
            lines = result.output.strip().splitlines()
            assert len(lines) == 1 and text in lines[0] and "Traceback" not in result.output
    assert not (tmp_path / "never").exists()


def test_solvers_options_prints_the_declared_options():
    result = cli("solvers", "--options", "pyramid-qp:osqp", "--json")
    assert result.exit_code == 0, result.output
    rows = {row["name"]: row for row in json.loads(result.output)}
    assert rows["facets"] == {"name": "facets", "type": "int", "default": 8,
                              "allowed": "one of 4, 8, 16", "backend": False,
                              "help": rows["facets"]["help"]}
    assert rows["polish"]["backend"] is True and rows["polish"]["default"] is True
    assert cli("solvers", "--options", "margin:gurobi").exit_code == 2


@pytest.mark.parametrize("spec", ["pyramid-lp:highs[facets=4]", " pyramid-lp:highs ",
                                  "pyramid-lp:highs[facets=[4,8]]"])
def test_solvers_options_of_a_spec_are_those_of_its_id(spec):
    expected = json.loads(cli("solvers", "--options", "pyramid-lp:highs", "--json").output)
    result = cli("solvers", "--options", spec, "--json")
    assert result.exit_code == 0, result.output
    assert json.loads(result.output) == expected
    table = cli("solvers", "--options", spec)
    assert table.exit_code == 0, table.output
    assert table.output.split()[0] == "pyramid-lp:highs"  # the table's title


# -- facts and registration ------------------------------------------------------------


def test_every_registered_class_passes_the_registration_check():
    for solver_id in registry.importable():
        registry.check_class(solver_id, registry.solver_class(solver_id),
                             registry.REGISTRY[solver_id][2])


def test_a_backend_without_an_accuracy_row_is_refused_at_registration():
    class Orphan(ClarabelMargin):
        backend = "orphan"
        backends = {"orphan": Backend("clarabel", "no-such-row", True)}

    with pytest.raises(registry.RegistrationError, match="no-such-row.*TOLERANCES"):
        registry.register(Orphan)

    class Unknown(Solver):
        formulation = "minimum-norm"
        backend = "x"
        backends = {"x": Backend(None, None, False)}

    with pytest.raises(registry.RegistrationError, match="formulation 'minimum-norm'"):
        registry.register(Unknown)
    assert "margin:orphan" not in registry.REGISTRY


def test_an_entry_point_registers_a_solver_and_a_faulty_one_fails_alone(monkeypatch):
    def entry_points(name: str, value="gfobench.solvers.clarabel_direct:ClarabelMargin"):
        return lambda group: [metadata.EntryPoint(name, value, group)]

    monkeypatch.setattr(registry, "REGISTRY", dict(registry.REGISTRY))
    monkeypatch.setattr(registry, "EXTRA", {})
    monkeypatch.setattr(registry, "BROKEN", {})
    monkeypatch.setattr(metadata, "entry_points", entry_points("margin:clarabel-direct"))
    registry.register_entry_points()
    assert registry.EXTRA == {"margin:clarabel-direct": ClarabelMargin}
    monkeypatch.setattr(metadata, "entry_points", entry_points("margin:other"))
    registry.register_entry_points()
    monkeypatch.setattr(metadata, "entry_points", entry_points("margin:gone", "no_such:X"))
    registry.register_entry_points()
    assert set(registry.BROKEN) == {"margin:other", "margin:gone"}
    with pytest.raises(registry.UnknownSolver, match="names a class whose id is"):
        get("margin:other")
    with pytest.raises(registry.UnknownSolver, match="ModuleNotFoundError"):
        get("margin:gone")
    assert "margin:other" not in registry.REGISTRY and get("margin:clarabel").id


def test_run_records_the_packages_the_classes_declare():
    from gfobench.benchmarks.environment import packages

    assert {"clarabel", "highspy", "casadi", "osqp", "numba", "cvxpy"} <= set(packages())


# -- a solver object's history ----------------------------------------------------------
#: the solvers documented to start from their previous solution (SCS's own warm start:
#: solvers/scs_direct.py)
STARTS_FROM_THE_LAST = {"margin:scs-direct"}


def test_an_answer_does_not_depend_on_what_the_solver_object_solved_before():
    """Every installed solver but those of STARTS_FROM_THE_LAST gives a fresh solver
    object's answer, to the bit, after solving the same grasp under another load first:
    a model cache changes the data, never the answer. The Clarabel-direct ids once kept
    Clarabel's own data update, whose answer depends on the b it was set up with (forces
    apart by up to 7.1e-5 N)."""
    first, then = instances.build("sphere-n8-s1-lr0.3"), instances.build("sphere-n8-s1-lr0.99")
    moved = []
    for solver_id in sorted(set(available()) - STARTS_FROM_THE_LAST):
        fresh = get(solver_id).solve(then)
        reused = get(solver_id)
        reused.solve(first)
        again = reused.solve(then)
        same_forces = (fresh.forces is None and again.forces is None) or (
            fresh.forces is not None and again.forces is not None
            and np.array_equal(fresh.forces, again.forces))
        if fresh.status != again.status or not same_forces:
            moved.append(solver_id)
    assert moved == []


# -- one result record -----------------------------------------------------------------
def test_the_result_record_is_the_stored_columns():
    names = [f.name for f in fields(ResultRow)]
    assert set(names) <= set(store.RESULTS_COLUMNS)
    row = ResultRow.not_run(1, True, "timeout", "killed").to_dict()
    assert row["check_passed"] is False and row["certificate_verified"] is False
    assert list(row) == names


def test_the_docs_tables_are_the_classes():
    text = solver_docs.DOC.read_text(encoding="utf-8")
    assert solver_docs.render(text) == text, \
        "docs/solvers.md is out of date: python -m gfobench.benchmarks.solver_docs"


# -- through the command line: a grid and a plug-in ------------------------------------


@pytest.fixture(scope="module")
def plugin_run(tmp_path_factory):
    """A run of the plug-in, a grid and a built-in on two members, in real processes."""
    root = tmp_path_factory.mktemp("plugin")
    (root / "gfo_raw.py").write_text(textwrap.dedent(PLUGIN))
    dist = root / "gfo_raw-0.1.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: gfo-raw\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text(
        f"[gfobench.solvers]\n{PLUGIN_ID} = gfo_raw:ClarabelMarginRaw\n")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        p for p in (str(root), os.environ.get("PYTHONPATH")) if p)}
    out = root / "run"
    done = subprocess.run(
        [str(GFOBENCH), "run", "--suite", "smoke", "--instances", INSTANCES, "--solvers",
         f"{PLUGIN_ID},{IN_REPO_ID},margin:clarabel-direct,{GRID}", "--out", str(out)],
        env=env, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    return root, env, out


def test_a_grid_gives_one_solver_column_per_combination_with_its_options(plugin_run):
    _, _, out = plugin_run
    df = store.load_run(out).results
    columns = {f"pyramid-lp:highs[facets={m}]": m for m in (4, 8, 16)}
    grid = df[df["backend"] == "highs"]
    assert set(grid["solver"]) == set(columns)
    for row in grid.itertuples():
        assert json.loads(row.options) == {"facets": columns[row.solver]}
        assert row.formulation == "pyramid-lp"
    assert set(grid.groupby("solver")["instance"].nunique()) == {2}
    assert set(df.loc[df["solver"] == "margin:clarabel-direct", "options"]) == {"{}"}
    assert set(df["solver"]) == {*columns, PLUGIN_ID, IN_REPO_ID, "margin:clarabel-direct"}


def test_a_plugin_solver_runs_through_solve_run_report_and_check(plugin_run, tmp_path):
    root, env, out = plugin_run
    from gfobench.problems import io

    io.save(instances.build("twodisk-rest"), tmp_path / "twodisk.json")
    solved = subprocess.run([str(GFOBENCH), "solve", str(tmp_path / "twodisk.json"),
                             "--solver", f"{PLUGIN_ID},{IN_REPO_ID}", "--json"],
                            env=env, capture_output=True, text=True, timeout=300)
    assert solved.returncode == 0, solved.stderr
    plugin, in_repo = [json.loads(line) for line in solved.stdout.splitlines()]
    assert plugin["solver"] == PLUGIN_ID and plugin["check_passed"] is True
    assert plugin["info"]["backend_options"]["equilibrate_enable"] is False
    assert in_repo["solver"] == IN_REPO_ID and in_repo["check_passed"] is True
    assert in_repo["objective"] == pytest.approx(plugin["objective"], rel=1e-5)

    df = store.load_run(out).results.set_index(["solver", "instance"])
    assert df.loc[(PLUGIN_ID, "fivefinger-lr0.5"), "status"] == "optimal"
    assert df.loc[(PLUGIN_ID, "fivefinger-lr2"), "status"] == "infeasible"
    assert df.loc[(PLUGIN_ID, "fivefinger-lr0.5"), "objective"] == pytest.approx(
        df.loc[("margin:clarabel-direct", "fivefinger-lr0.5"), "objective"], abs=1e-6)
    assert df.loc[(IN_REPO_ID, "fivefinger-lr0.5"), "status"] == "optimal"
    assert df.loc[(IN_REPO_ID, "fivefinger-lr2"), "status"] == "infeasible"
    assert bool(df.loc[(IN_REPO_ID, "fivefinger-lr2"), "certificate_verified"])

    report = subprocess.run([str(GFOBENCH), "report", str(out)], env=env,
                            capture_output=True, text=True, timeout=300)
    assert report.returncode == 0, report.stderr
    page = (out / "report" / "index.html").read_text(encoding="utf-8")
    assert PLUGIN_ID in page and IN_REPO_ID in page and "pyramid-lp:highs[facets=16]" in page

    baseline = tmp_path / "baseline"
    baseline.mkdir()
    for name in ("results.csv", "run.json"):
        shutil.copy(out / name, baseline / name)
    (baseline / "fragility.csv").write_text(",".join(fragility.COLUMNS) + "\n")
    check = subprocess.run([str(GFOBENCH), "check", str(out), "--baseline", str(baseline)],
                           env=env, capture_output=True, text=True, timeout=300)
    assert check.returncode == 0 and check.stdout.startswith("ok:"), check.stdout
