"""Fragility: relabelings that change only rounding, and a check that survives them."""

from __future__ import annotations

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
