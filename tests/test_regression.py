"""The CI check: ``gfobench check RUN --baseline B`` compares verdicts by outcome class."""

from __future__ import annotations

import shutil

import pandas as pd
import pytest
from test_runner import INSTANCES, STEADY, fakes, invoke

from gfobench.benchmarks import fragility, regression, store
from gfobench.benchmarks.store import RESULTS_COLUMNS, frame


def table(*rows: dict) -> pd.DataFrame:
    base = {"instance": "a", "instance_hash": "h", "solver": "margin:clarabel",
            "formulation": "margin", "settings": "default", "repeat": 0, "warm": False,
            "status": "optimal", "objective": 1.0, "check_passed": True,
            "certificate_verified": False, "label": "feasible", "solve_time_s": 1e-3}
    return frame([{**base, **row} for row in rows], RESULTS_COLUMNS)


def moves(run: pd.DataFrame, baseline: pd.DataFrame, fragile=None, strict=False):
    out = regression.compare(regression.verdict_table(run), regression.verdict_table(baseline),
                             fragile)
    rows = pd.concat([out.moved, out.rehashed]) if strict else out.moved
    return list(zip(rows["instance"], rows["field"], rows["kind"], strict=True))


@pytest.mark.parametrize(("status", "passed", "verified", "label", "outcome"), [
    ("optimal", True, False, "feasible", "optimal"),
    ("optimal", True, False, "infeasible", "wrong"),
    ("optimal", False, False, "feasible", "wrong"),
    ("infeasible", False, True, "infeasible", "infeasible-verified"),
    ("infeasible", False, False, "infeasible", "infeasible"),
    ("infeasible", False, False, "feasible", "wrong"),
    ("infeasible", False, False, None, "wrong"),
    ("failed", False, False, "feasible", "failed"),
    ("timeout", False, False, "feasible", "timeout"),
])
def test_outcome_classes(status, passed, verified, label, outcome):
    assert regression.outcome(status, passed, verified, label) == outcome


def test_identical_tables_and_timings_do_not_move():
    base = table({}, {"instance": "b"}, {"repeat": 1, "objective": 3.0},
                 {"warm": True, "status": "failed"})
    run = table({"solve_time_s": 9.0}, {"instance": "b"}, {"repeat": 1, "objective": 4.0},
                {"warm": True, "status": "optimal"})
    assert moves(run, base) == []


@pytest.mark.parametrize(("change", "base_change", "field", "kind"), [
    ({"status": "failed"}, {}, "outcome", "regression"),
    ({"check_passed": False}, {}, "outcome", "regression"),
    ({"label": "infeasible"}, {"label": "infeasible", "status": "infeasible",
                               "certificate_verified": True}, "outcome", "regression"),
    ({"status": "infeasible"}, {"status": "infeasible", "certificate_verified": True},
     "outcome", "regression"),
    ({"objective": 1.0 + 1e-4}, {}, "objective", "regression"),
    ({}, {"status": "failed"}, "outcome", "improvement"),
    ({"status": "infeasible", "certificate_verified": True},
     {"status": "infeasible", "label": "infeasible"}, "outcome", "improvement"),
])
def test_moves_by_class(change, base_change, field, kind):
    assert moves(table(change), table(base_change)) == [("a", field, kind)]


def test_objective_within_tolerance_does_not_move():
    assert moves(table({"objective": 1.0 + 5e-7}), table({})) == []


def test_agreement_decides_objectives_when_both_runs_have_references():
    run, base = regression.verdict_table(table({"objective": 1.5})), regression.verdict_table(
        table({}))
    run["agrees"], base["agrees"] = pd.array([True], dtype="boolean"), pd.array(
        [True], dtype="boolean")
    assert regression.compare(run, base).moved.empty  # both within tolerance of their refs
    run["agrees"] = pd.array([False], dtype="boolean")
    moved = regression.compare(run, base).moved
    assert moved[["field", "kind"]].values.tolist() == [["objective", "regression"]]


def test_an_objective_that_agrees_with_a_reference_only_the_run_has_is_an_improvement():
    """The baseline's reference was uncertain (agrees NA) and the run's is certified: an
    objective 1e-4 away from the baseline's that agrees with the run's reference is an
    improvement; one that does not agree is still a regression."""
    run, base = (regression.verdict_table(table({"objective": 1.0 + 1e-4})),
                 regression.verdict_table(table({})))
    run["agrees"] = pd.array([True], dtype="boolean")
    moved = regression.compare(run, base).moved
    assert moved[["field", "kind"]].values.tolist() == [["objective", "improvement"]]
    run["agrees"] = pd.array([False], dtype="boolean")
    moved = regression.compare(run, base).moved
    assert moved[["field", "kind"]].values.tolist() == [["objective", "regression"]]


def fragile_row(outcomes: str, lo=float("nan"), hi=float("nan")) -> pd.DataFrame:
    return pd.DataFrame([{"instance": "a", "solver": "margin:clarabel", "settings": "default",
                          "variants": 16, "outcomes": outcomes, "objective_min": lo,
                          "objective_max": hi, "fragile": True, "reason": "relabeling"}],
                        columns=fragility.COLUMNS)


def test_a_fragile_verdict_moves_between_its_observed_outcomes_only():
    base = table({"status": "failed", "message": "AlmostPrimalInfeasible"})
    observed = fragile_row("failed;infeasible-verified")
    run = table({"status": "infeasible", "certificate_verified": True})
    assert moves(run, base, observed) == [("a", "outcome", "fragile")]
    assert moves(table({"status": "optimal"}), base, observed) == [
        ("a", "outcome", "improvement")]
    assert moves(table({"status": "optimal", "check_passed": False}), base, observed) == [
        ("a", "outcome", "regression")]
    out = regression.compare(regression.verdict_table(run), regression.verdict_table(base),
                             observed)
    assert out.failing().empty and len(out.failing(strict=True)) == 1


def test_a_fragile_objective_may_move_inside_its_observed_range():
    observed = fragile_row("optimal", 1.0, 1.0 + 1e-4)
    assert moves(table({"objective": 1.0 + 8e-5}), table({}), observed) == [
        ("a", "objective", "fragile")]
    assert moves(table({"objective": 1.0 + 3e-4}), table({}), observed) == [
        ("a", "objective", "regression")]


def test_instances_whose_content_changed_are_reported_apart():
    run = table({"instance_hash": "other", "status": "failed"})
    out = regression.compare(regression.verdict_table(run), regression.verdict_table(table({})))
    assert out.moved.empty and out.failing().empty
    assert out.rehashed["kind"].tolist() == ["regression"]
    assert len(out.failing(strict=True)) == 1


def test_missing_verdicts_fail_and_new_ones_do_not():
    out = regression.compare(regression.verdict_table(table({"instance": "c"})),
                             regression.verdict_table(table({})))
    assert out.moved[["instance", "field", "run"]].values.tolist() == [
        ["a", "verdict", "missing"]]
    assert out.new["instance"].tolist() == ["c"]


def test_definitional_fragility():
    assert fragility.definitional("AlmostSolved", 1e-3, 5.0) == ["raw status 'AlmostSolved'"]
    assert fragility.definitional("solved (inaccurate - reached max_iters)", 1e-3, 5.0)
    assert fragility.definitional("Solved", 2.0, 5.0) == ["used 40% of its time limit"]
    assert fragility.definitional("Solved", 1.0, 5.0) == []


@pytest.fixture(scope="module")
def steady_made(tmp_path_factory):
    """One run of the fake solver (made right), shared by the CLI tests below."""
    with pytest.MonkeyPatch.context() as monkeypatch:
        fakes.__wrapped__(monkeypatch)
        run = tmp_path_factory.mktemp("steady") / "run"
        result = invoke("run", "--suite", "smoke", "--solvers", STEADY, "--instances",
                        INSTANCES, "--out", str(run))
    assert result.exit_code == 0, result.output
    # the fake answers optimal with forces the checker rejects; make the verdicts right
    df = store.read_table(run, "results")
    feasible = df["label"] == "feasible"
    df["check_passed"] = feasible
    refs = store.read_table(run, "references").set_index("instance")["objective"]
    df["objective"] = df["instance"].map(refs).astype("Float64").where(feasible)
    df.loc[~feasible, ["status", "certificate_verified"]] = ["infeasible", True]
    df.to_parquet(run / "results.parquet", index=False)
    df.to_csv(run / "results.csv", index=False)
    return run


@pytest.fixture
def steady_run(steady_made, tmp_path):
    run, baseline = tmp_path / "run", tmp_path / "baseline"
    shutil.copytree(steady_made, run)
    baseline.mkdir()
    for name in ("results.csv", "references.csv", "run.json"):
        shutil.copy(run / name, baseline / name)
    pd.DataFrame(columns=fragility.COLUMNS).to_csv(baseline / "fragility.csv", index=False)
    return run, baseline


def altered(run, tmp_path, change) -> str:
    out = tmp_path / "altered"
    shutil.rmtree(out, ignore_errors=True)
    shutil.copytree(run, out)
    df = store.read_table(out, "results")
    change(df)
    df.to_parquet(out / "results.parquet", index=False)
    return str(out)


def set_rows(instance: str, **values):
    def change(df):
        for name, value in values.items():
            df.loc[df["instance"] == instance, name] = value
    return change


@pytest.mark.parametrize(("change", "row"), [
    # optimal on an infeasible instance
    (set_rows("fivefinger-lr2", status="optimal", check_passed=True, objective=1.0),
     ["fivefinger-lr2", STEADY, "default", "outcome", "infeasible-verified", "wrong",
      "regression"]),
    # the objective drifts by 1e-4 (relative)
    (lambda df: df.__setitem__("objective", df["objective"].where(
        df["instance"] != "fivefinger-lr0.5", df["objective"] * (1 + 1e-4))), None),
    # failed on a robust instance
    (set_rows("fivefinger-lr0.9", status="failed", check_passed=False, objective=None),
     ["fivefinger-lr0.9", STEADY, "default", "outcome", "optimal", "failed", "regression"]),
    # a certificate that no longer verifies
    (set_rows("fivefinger-lr2", certificate_verified=False),
     ["fivefinger-lr2", STEADY, "default", "outcome", "infeasible-verified", "infeasible",
      "regression"]),
])
def test_check_fails_with_a_table_on_each_real_regression(steady_run, tmp_path, change, row):
    run, baseline = steady_run
    ok = invoke("check", str(run), "--baseline", str(baseline))
    assert ok.exit_code == 0, ok.output
    assert ok.output.startswith("ok:")
    bad = invoke("check", altered(run, tmp_path, change), "--baseline", str(baseline))
    assert bad.exit_code == 1, bad.output
    lines = bad.output.splitlines()
    assert lines[0].startswith("moves against") and "1 regression" in lines[0]
    assert lines[1].split() == regression.MOVED_COLUMNS
    if row is not None:
        assert lines[3].split() == row
    else:
        assert lines[3].split()[:4] == ["fivefinger-lr0.5", STEADY, "default", "objective"]
    assert lines[-1].startswith("FAIL: 1 verdicts regressed")


def test_improvements_pass_unless_strict(steady_run, tmp_path):
    run, baseline = steady_run
    base = store.read_table(baseline, "results")
    base.loc[base["instance"] == "fivefinger-lr0.9", ["status", "check_passed"]] = [
        "failed", False]
    base.to_csv(baseline / "results.csv", index=False)
    ok = invoke("check", str(run), "--baseline", str(baseline))
    assert ok.exit_code == 0 and "1 improvement" in ok.output, ok.output
    strict = invoke("check", str(run), "--baseline", str(baseline), "--strict")
    assert strict.exit_code == 1, strict.output
    assert strict.output.splitlines()[-1].startswith("FAIL: 1 verdicts moved against")


def test_check_command_refuses_a_missing_folder(tmp_path):
    result = invoke("check", str(tmp_path / "none"), "--baseline", str(tmp_path))
    assert result.exit_code == 2
    assert result.output.strip() == f"{tmp_path / 'none'}: no such run folder"


def test_the_baseline_resolves_relative_to_the_repository(steady_run, tmp_path, monkeypatch):
    from gfobench.benchmarks.cli.check import resolve_baseline

    monkeypatch.chdir(tmp_path)
    found = resolve_baseline(__import__("pathlib").Path("results/baseline"))
    assert found.is_absolute() and (found / "results.csv").exists()
