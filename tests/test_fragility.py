"""Fragility: relabelings that change only rounding, and a check that survives them."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from test_runner import invoke

from gfobench.benchmarks import fragility, store
from gfobench.benchmarks.worker import solve_row
from gfobench.problems.instances import build
from gfobench.solvers import get

BASELINE = Path(__file__).resolve().parents[1] / "results" / "baseline"


@settings(max_examples=12)
@given(st.sampled_from(fragility.KINDS), st.integers(0, 2**32 - 1))
def test_a_relabeling_keeps_the_optimum(kind, seed):
    grasp = build("fivefinger-lr0.5")
    variant = fragility.relabel(grasp, kind, np.random.default_rng(seed))
    assert variant.n_contacts == grasp.n_contacts
    a, b = (get("barrier:newton").solve(g, "default") for g in (grasp, variant))
    assert a.status == b.status == "optimal"
    assert abs(a.objective - b.objective) <= 1e-9 * a.objective
    if kind == "ulp":
        assert np.all(np.abs(variant.external_wrench - grasp.external_wrench)
                      <= np.spacing(np.abs(grasp.external_wrench)))


def test_variants_cycle_the_kinds_and_are_seeded():
    grasp = build("fivefinger")
    a, b = fragility.variants(grasp, 16, 3), fragility.variants(grasp, 16, 3)
    assert len(a) == 16 and all(x == y for x, y in zip(a, b, strict=True))
    assert not np.array_equal(a[0].positions, grasp.positions)  # permuted
    assert not np.array_equal(a[1].normals, grasp.normals)  # rotated


def _raw(row: dict) -> tuple:
    return (row["status"], row["message"], row["certificate_verified"])


def test_check_passes_on_rows_made_under_a_different_rounding(tmp_path):
    """A baseline made from a run under a relabeling that changes a raw outcome, and the
    ordinary run checked against it (and the other way round): both pass."""
    name, solver = "fivefinger-lr2", "barrier:clarabel"
    ordinary = tmp_path / "ordinary"
    result = invoke("run", "--suite", "smoke", "--solvers", solver, "--instances", name,
                    "--out", str(ordinary))
    assert result.exit_code == 0, result.output
    df = store.read_table(ordinary, "results")
    row = df.iloc[0].to_dict()
    grasp = build(name)
    for variant in fragility.variants(grasp, 30, 7):
        seen = solve_row(variant, get(solver).solve(variant, "default", time_limit=5.0),
                         "default", 0, False)
        if _raw(seen) != _raw(row):
            break
    else:
        pytest.fail("no relabeling changed the raw outcome")
    relabeled = tmp_path / "relabeled"
    shutil.copytree(ordinary, relabeled)
    for column in ("status", "message", "certificate_verified", "certificate_given",
                   "check_passed"):
        df.loc[0, column] = seen[column]
    df.to_parquet(relabeled / "results.parquet", index=False)
    df.to_csv(relabeled / "results.csv", index=False)
    runs = [store.read_table(p, "results").iloc[0] for p in (ordinary, relabeled)]
    assert _raw(runs[0]) != _raw(runs[1])  # the two runs differ
    for made, checked in ((relabeled, ordinary), (ordinary, relabeled)):
        out = tmp_path / f"baseline-{made.name}"
        made_baseline = invoke("baseline", str(made), "-o", str(out))
        assert made_baseline.exit_code == 0, made_baseline.output
        table = pd.read_csv(out / "fragility.csv")
        assert bool(table.loc[table["solver"] == solver, "fragile"].iloc[0])
        ok = invoke("check", str(checked), "--baseline", str(out))
        assert ok.exit_code == 0, ok.output
        strict = invoke("check", str(checked), "--baseline", str(out), "--strict")
        assert strict.exit_code == 1, strict.output


def test_the_committed_baseline_marks_the_edge_case_fragile():
    table = pd.read_csv(BASELINE / "fragility.csv")
    row = table[(table["instance"] == "fivefinger-lr2") & (table["solver"] == "barrier:clarabel")]
    assert len(row) == 1 and bool(row["fragile"].iloc[0])
    assert (table["variants"] >= fragility.VARIANTS).all()
    results = store.read_table(BASELINE, "results")
    assert len(table) == len(results[(results["repeat"] == 0) & ~results["warm"]])


def test_baseline_refuses_too_few_variants(tmp_path):
    result = invoke("baseline", str(tmp_path), "-o", str(tmp_path / "b"), "--variants", "4")
    assert result.exit_code == 2
    assert "--variants: 4 is below the least 16" in result.output



# -- a baseline of the users' own grasp files -------------------------------------------

GRID = "pyramid-lp:highs[facets=[4,8]]"
USER_NAME = "grip[/b]"


@pytest.fixture(scope="module")
def user_run(tmp_path_factory) -> tuple[Path, str]:
    """A run of a user grasp file (named like rich markup) and a built-in under a grid of
    pyramid solvers, made from the folder that holds the file (paths relative to it): the
    folder and what the run printed."""
    from gfobench.problems import io

    root = tmp_path_factory.mktemp("user")
    (root / "grips").mkdir()
    document = {**io.to_dict(build("fivefinger")), "name": USER_NAME}
    (root / "grips" / "grip.json").write_text(json.dumps(document))
    with pytest.MonkeyPatch.context() as patch:
        patch.chdir(root)
        result = invoke("run", "--suite", "smoke", "--solvers", GRID, "--instances",
                        "grips/grip.json,fivefinger-lr0.5", "--out", "run")
    assert result.exit_code == 0, result.output
    return root, result.output


def test_the_run_summary_shows_every_grid_combination_by_its_spec(user_run):
    _, output = user_run
    rows = [line.split()[1] for line in output.splitlines() if "pyramid-lp:highs" in line]
    # the summary orders its rows by time, which two such close solvers may swap
    assert sorted(rows) == ["pyramid-lp:highs[facets=4]", "pyramid-lp:highs[facets=8]"]


def test_a_baseline_of_a_run_with_user_files_reads_them_back(user_run, monkeypatch):
    root, _ = user_run
    monkeypatch.chdir(root)
    made = invoke("baseline", "run", "-o", "baseline")
    assert made.exit_code == 0, made.output
    table = pd.read_csv(root / "baseline" / "fragility.csv")
    assert set(table["instance"]) == {USER_NAME, "fivefinger-lr0.5"}
    assert set(table["solver"]) == {"pyramid-lp:highs[facets=4]", "pyramid-lp:highs[facets=8]"}
    ok = invoke("check", "run", "--baseline", "baseline")
    assert ok.exit_code == 0 and ok.output.startswith("ok:"), ok.output


def refused_in_one_line(result, fragment: str) -> None:
    assert result.exit_code == 2, result.output
    assert "Traceback" not in result.output
    lines = result.output.strip().splitlines()
    assert len(lines) == 1 and fragment in lines[0], result.output


def test_a_baseline_refuses_a_user_file_gone_or_changed(user_run, tmp_path, monkeypatch):
    root, _ = user_run
    monkeypatch.chdir(tmp_path)  # the run's grips/grip.json is not here
    refused_in_one_line(invoke("baseline", str(root / "run"), "-o", "gone"),
                        "grips/grip.json: (file): cannot read")
    refused_in_one_line(invoke("baseline", str(root / "run"), "-o", "gone"),
                        "relative to the folder it ran in: run the command from there")
    assert not (tmp_path / "gone").exists()
    (tmp_path / "grips").mkdir()
    document = json.loads((root / "grips" / "grip.json").read_text())
    document["contacts"][0]["mu"] = 0.5
    (tmp_path / "grips" / "grip.json").write_text(json.dumps(document))
    refused_in_one_line(invoke("baseline", str(root / "run"), "-o", "changed"),
                        "grips/grip.json: changed since the run")
    assert not (tmp_path / "changed").exists()


def test_a_baseline_folder_that_cannot_be_made_is_one_line(user_run, monkeypatch):
    root, _ = user_run
    monkeypatch.chdir(root)
    refused_in_one_line(invoke("baseline", "run", "-o", "/dev/null/x"),
                        "/dev/null/x: cannot write the baseline (Not a directory)")


def test_check_refuses_a_baseline_without_fragility(user_run, tmp_path):
    root, _ = user_run
    baseline = tmp_path / "baseline"
    baseline.mkdir()
    for name in ("results.csv", "run.json"):
        shutil.copy(root / "run" / name, baseline / name)
    refused_in_one_line(invoke("check", str(root / "run"), "--baseline", str(baseline)),
                        f"{baseline / 'fragility.csv'}: missing")
