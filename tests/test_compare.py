"""``run_suite`` and ``open_run`` (the notebook API) and ``gfobench compare``: two runs of
the same small suite, the second with a test solver slowed down and failing on purpose
(``fake_solvers.Drifting``); the comparison shows the slowdown and the moved verdicts."""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import pytest
from typer.testing import CliRunner

from gfobench.benchmarks import RunRefused, open_run, run_suite, store
from gfobench.benchmarks.cli import app
from gfobench.benchmarks.compare import compare_runs

TESTS = Path(__file__).resolve().parent
DRIFT = "margin:test-drift"
SOLVERS = ("margin:clarabel", DRIFT)
#: one feasible and one infeasible member (labels by construction: no truth units)
INSTANCES = ("fivefinger-lr0.5", "fivefinger-lr2")


@pytest.fixture(scope="module")
def two_runs(tmp_path_factory):
    """Runs A and B of the same request; in B the drifting solver sleeps and fails."""
    import fake_solvers

    root = tmp_path_factory.mktemp("compare")
    patch = pytest.MonkeyPatch()
    fake_solvers.register(patch, "Drifting")
    try:
        a = run_suite("smoke", solvers=SOLVERS, instances=INSTANCES, out=root / "a")
        patch.setenv(fake_solvers.DRIFT_ENV, "slow,fail")
        b = run_suite("smoke", solvers=",".join(SOLVERS), instances=",".join(INSTANCES),
                      out=root / "b")
    finally:
        patch.undo()
    return a, b


def _csv(path: Path, name: str) -> pd.DataFrame:
    columns = store.TABLES[name]
    df = pd.read_csv(path / f"{name}.csv", keep_default_na=False, na_values=[""],
                     dtype={c: t for c, t in columns.items() if t == "string"})
    return df.astype(columns)


def test_run_suite_returns_the_stored_tables(two_runs):
    for run in two_runs:
        assert set(run.results["instance"]) == set(INSTANCES)
        assert set(run.results["solver"]) == set(SOLVERS)
        for name in ("results", "forces", "truth", "tracking"):
            pd.testing.assert_frame_equal(getattr(run, name), _csv(run.path, name))
            pd.testing.assert_frame_equal(getattr(open_run(run.path), name),
                                          getattr(run, name))
        assert run.meta == open_run(run.path).meta and run.meta["finished"]


@pytest.mark.parametrize(("options", "fault"), [
    ({"solvers": "nope:nothing"}, "--solvers: 'nope:nothing'"),
    ({"repeats": 0}, "--repeats: must be from 1 to 1000"),
    ({"solvers": "nope:nothing", "repeats": 0}, "--repeats: must be from 1 to 1000"),
])
def test_run_suite_refuses_bad_options_without_running(tmp_path, options, fault):
    with pytest.raises(RunRefused) as error:
        run_suite("smoke", out=tmp_path / "x", **options)
    assert len(error.value.faults) == 1 and error.value.faults[0].startswith(fault)
    assert not (tmp_path / "x").exists()


def test_compare_shows_the_slowdown_and_the_moved_verdicts(two_runs, tmp_path):
    a, b = two_runs
    c = compare_runs(a, b)
    ratios = c.ratios.set_index("solver")
    assert ratios.loc[DRIFT, "solves"] == 2
    # B sleeps 0.2 s per solve, A's solve is a few microseconds of numpy
    assert ratios.loc[DRIFT, "median_ratio"] > 100
    assert ratios.loc[DRIFT, "median_b_s"] >= 0.2
    moved = c.verdicts.set_index(["instance", "solver", "field"])
    assert moved.loc[("fivefinger-lr0.5", DRIFT, "status"), ["a", "b"]].tolist() == [
        "optimal", "failed"]
    assert moved.loc[("fivefinger-lr2", DRIFT, "status"), ["a", "b"]].tolist() == [
        "optimal", "failed"]
    assert set(c.verdicts["solver"]) == {DRIFT}  # Clarabel's verdicts did not move
    assert c.objectives["solver"].tolist() == [DRIFT, DRIFT]  # no objective when failed
    assert c.only_a.empty and c.only_b.empty and c.changed.empty
    env = c.environment.set_index("field")
    assert env.loc["package.clarabel", "a"] == env.loc["package.clarabel", "b"]
    assert env.loc["started", "differs"]

    out = CliRunner().invoke(app, ["compare", str(a.path), str(b.path),
                                   "--html", str(tmp_path / "html")])
    assert out.exit_code == 0, out.output
    text = out.output
    assert f"verdicts that moved: {len(c.verdicts)}" in text
    assert len(c.verdicts) == 2  # the two statuses (the fake forces never pass the checker)
    line = next(row for row in text.splitlines() if row.strip().startswith(DRIFT))
    assert "2" in line.split() and "×" in line
    assert "environments:" in text and "started" in text
    html = (tmp_path / "html" / "index.html").read_text()
    assert DRIFT in html and "Verdicts that moved" in html
    assert (tmp_path / "html" / "compare_verdicts.csv").exists()


def test_compare_refuses_a_missing_run(tmp_path):
    out = CliRunner().invoke(app, ["compare", str(tmp_path / "a"), str(tmp_path / "b")])
    assert out.exit_code == 2 and "no such run folder" in out.output


def test_compare_refuses_an_unwritable_html_folder_before_printing(two_runs, tmp_path):
    a, b = two_runs
    (tmp_path / "file").write_text("")
    out = CliRunner().invoke(app, ["compare", str(a.path), str(b.path),
                                   "--html", str(tmp_path / "file" / "html")])
    assert out.exit_code == 2
    assert out.output.strip().splitlines() == [
        f"{tmp_path / 'file' / 'html'}: cannot write the report (Not a directory)"]
