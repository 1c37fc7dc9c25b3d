"""The CI check: ``gfobench check RUN --baseline B`` compares verdicts and optima only."""

from __future__ import annotations

import shutil

import pandas as pd
import pytest
from test_runner import INSTANCES, STEADY, fakes, invoke  # noqa: F401  (fixture)

from gfobench.benchmarks import regression, store
from gfobench.benchmarks.store import RESULTS_COLUMNS, frame


def table(*rows: dict) -> pd.DataFrame:
    base = {"instance": "a", "solver": "margin:clarabel", "settings": "default", "repeat": 0,
            "warm": False, "status": "optimal", "objective": 1.0, "check_passed": True,
            "certificate_verified": False, "label": "feasible", "solve_time_s": 1e-3}
    return frame([{**base, **row} for row in rows], RESULTS_COLUMNS)


def moved(run: pd.DataFrame, baseline: pd.DataFrame) -> list[tuple[str, str]]:
    out, _ = regression.compare(run, baseline, rtol=1e-5, atol=1e-8)
    return list(zip(out["instance"], out["field"], strict=True))


def test_identical_tables_agree():
    assert moved(table({}, {"instance": "b"}), table({}, {"instance": "b"})) == []


def test_timings_warm_and_repeated_solves_are_ignored():
    base = table({}, {"repeat": 1, "objective": 3.0}, {"warm": True, "status": "failed"})
    run = table({"solve_time_s": 9.0}, {"repeat": 1, "objective": 4.0},
                {"warm": True, "status": "optimal"})
    assert moved(run, base) == []


@pytest.mark.parametrize(("change", "field"), [
    ({"status": "infeasible"}, "status"),
    ({"check_passed": False}, "check_passed"),
    ({"certificate_verified": True}, "certificate_verified"),
    ({"label": "borderline"}, "label"),
    ({"objective": 1.0 + 2e-5}, "objective"),
    ({"objective": None}, "objective"),
])
def test_a_moved_verdict_is_reported(change, field):
    assert moved(table({**{"objective": 1.0}, **change}), table({})) == [("a", field)]


def test_objective_within_tolerance_agrees():
    assert moved(table({"objective": 1.0 + 5e-6}), table({})) == []
    assert moved(table({"objective": 1e-9}), table({"objective": 0.0})) == []


def test_missing_verdicts_move_and_new_ones_do_not():
    out, new = regression.compare(table({"instance": "c"}), table({}), rtol=1e-5, atol=1e-8)
    assert list(zip(out["instance"], out["field"], out["run"], strict=True)) == [
        ("a", "verdict", "missing")]
    assert new["instance"].tolist() == ["c"]


def test_table_lines_are_aligned():
    out, _ = regression.compare(table({"status": "failed", "objective": None}), table({}),
                                rtol=1e-5, atol=1e-8)
    lines = regression.table_lines(out)
    assert lines[0].split() == regression.MOVED_COLUMNS
    assert set(lines[1]) <= {"-", " "}
    assert len(lines) == 4 and "optimal" in lines[2] and "failed" in lines[2]


def test_check_command_passes_unaltered_and_fails_altered(fakes, tmp_path):  # noqa: F811
    run, baseline = tmp_path / "run", tmp_path / "baseline"
    result = invoke("run", "--suite", "smoke", "--solvers", STEADY, "--instances", INSTANCES,
                    "--out", str(run))
    assert result.exit_code == 0, result.output
    baseline.mkdir()
    for name in ("results.csv", "run.json"):
        shutil.copy(run / name, baseline / name)
    ok = invoke("check", str(run), "--baseline", str(baseline))
    assert ok.exit_code == 0, ok.output
    assert ok.output.startswith("ok:")

    altered = tmp_path / "altered"
    shutil.copytree(run, altered)
    df = store.read_table(altered, "results")
    df.loc[df["instance"] == "fivefinger-lr2", "status"] = "infeasible"
    df.to_parquet(altered / "results.parquet", index=False)
    bad = invoke("check", str(altered), "--baseline", str(baseline))
    assert bad.exit_code == 1
    lines = bad.output.splitlines()
    assert lines[0].startswith("1 verdicts moved")
    assert lines[1].split() == regression.MOVED_COLUMNS
    assert lines[3].split() == ["fivefinger-lr2", STEADY, "default", "status", "optimal",
                                "infeasible"]


def test_check_command_refuses_a_missing_folder(tmp_path):
    result = invoke("check", str(tmp_path / "none"), "--baseline", str(tmp_path))
    assert result.exit_code == 2
    assert result.output.strip() == f"{tmp_path / 'none'}: no such run folder"
