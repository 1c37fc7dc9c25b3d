"""The results store: the journal's durability and repair, tables from records, reading."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st

from gfobench.benchmarks import store


def solve_row(instance: str, solver: str = "margin:clarabel", **extra) -> dict:
    row = {"run_id": "r", "unit": f"solve|{instance}|{solver}|default", "instance": instance,
           "instance_hash": "h", "family": "builtin", "base": instance, "n_contacts": 2,
           "models": "hard", "sections": "agreement", "label": None, "label_source": None,
           "ratio": None, "solver": solver, "formulation": solver.split(":")[0],
           "backend": solver.split(":")[1], "settings": "default", "repeat": 0,
           "warm": False, "status": "optimal", "objective": 1.5, "iterations": 7.0,
           "setup_time_s": 0.01, "solve_time_s": 0.002, "time_limit_s": 5.0,
           "barrier_cost": None, "min_margin": 1.5, "equilibrium_residual": 1e-12,
           "check_passed": True, "certificate_given": False, "certificate_verified": False,
           "message": "", "worker": "0:1", "parallel": 1}
    row.update(extra)
    return row


def record(kind: str, rows: list[dict], forces=None, series=None) -> dict:
    return {"unit": rows[0]["unit"] if rows else "tracking|w1|0.05|paper", "kind": kind,
            "rows": rows, "forces": forces, "series": series, "error": None}


def test_journal_appends_and_reads_back(tmp_path):
    journal = store.Journal(tmp_path / "journal.jsonl")
    first = record("solve", [solve_row("a")])
    journal.append(first)
    journal.append(record("solve", [solve_row("b")]))
    assert [r["unit"] for r in store.Journal(journal.path).records()] == [
        "solve|a|margin:clarabel|default", "solve|b|margin:clarabel|default"]
    assert journal.records()[0] == first
    assert journal.keys() == {"solve|a|margin:clarabel|default",
                              "solve|b|margin:clarabel|default"}


@pytest.mark.parametrize("tail", [b'{"unit": "solve|c', b'{"unit": "x"}garbage\n'])
def test_journal_drops_a_torn_last_line(tmp_path, tail):
    path = tmp_path / "journal.jsonl"
    store.Journal(path).append(record("solve", [solve_row("a")]))
    good = path.read_bytes()
    with open(path, "ab") as handle:
        handle.write(tail)
    journal = store.Journal(path)
    assert journal.dropped == len(tail)
    assert path.read_bytes() == good
    assert journal.keys() == {"solve|a|margin:clarabel|default"}


def test_journal_refuses_a_damaged_middle_line(tmp_path):
    path = tmp_path / "journal.jsonl"
    line = json.dumps(record("solve", [solve_row("a")]))
    path.write_text(line + "\nnot json\n" + line + "\n")
    with pytest.raises(store.StoreError, match=r"journal.jsonl: line 2: not JSON"):
        store.Journal(path).records()


def test_journal_refuses_nan(tmp_path):
    journal = store.Journal(tmp_path / "journal.jsonl")
    with pytest.raises(ValueError):
        journal.append({"unit": "u", "x": float("nan")})
    assert journal.records() == []


def test_finite_or_none():
    assert store.finite_or_none(2) == 2.0
    assert store.finite_or_none(float("inf")) is None
    assert store.finite_or_none(float("nan")) is None
    assert store.finite_or_none(None) is None


@pytest.mark.parametrize(("status", "objective", "passed", "verified", "label"), [
    ("optimal", 0.5, True, False, "feasible"),
    ("optimal", 0.5, False, False, ""),
    ("infeasible", -0.5, False, True, "infeasible"),
    ("infeasible", -0.5, False, False, ""),
    ("optimal", 5e-7, True, False, "borderline"),
    ("infeasible", -1e-6, False, True, "borderline"),
    ("infeasible", None, False, True, "infeasible"),
    ("timeout", None, False, False, ""),
])
def test_truth_label(status, objective, passed, verified, label):
    row = {"status": status, "objective": objective, "check_passed": passed,
           "certificate_verified": verified}
    assert store.truth_label(row) == label


@given(st.floats(-6.0, 6.0), st.floats(-3e-7, 3e-7))
def test_the_truth_label_is_the_same_in_any_force_unit(log_k, relative):
    """A margin s* is borderline when |s*| ≤ 1e-7 times its grasp's largest fmax
    (``force_scale``): the same grasp in other force units (every force times k) gets the
    same label."""
    assume(abs(abs(relative) - store.MARGIN_FLOOR) > 1e-12)  # not at the floor's rounding
    k = 10.0 ** log_k
    row = {"status": "optimal", "check_passed": True, "certificate_verified": False}
    label = store.truth_label({**row, "objective": relative * 10.0, "force_scale": 10.0})
    scaled = store.truth_label({**row, "objective": relative * 10.0 * k,
                                "force_scale": 10.0 * k})
    assert scaled == label
    assert label == ("borderline" if abs(relative) <= store.MARGIN_FLOOR else "feasible")


def test_tables_fill_labels_from_truth_and_expand_forces():
    truth = solve_row("a", unit="truth|a", objective=-0.25, status="infeasible",
                      certificate_given=True, certificate_verified=True)
    member = solve_row("b-lr0.5", label="feasible", label_source="construction", ratio=0.5)
    records = [
        record("truth", [truth]),
        record("solve", [solve_row("a", solver="barrier:newton"),
                         solve_row("a", solver="barrier:newton", repeat=1)],
               forces=[[1.0, 2.0, 3.0], [-1.0, -2.0, -3.0]]),
        record("solve", [member]),
    ]
    tables = store.tables(records)
    results = tables["results"]
    assert list(results.columns) == list(store.RESULTS_COLUMNS)
    assert list(results["label"]) == ["infeasible", "infeasible", "feasible"]
    assert list(results["label_source"]) == ["margin:clarabel", "margin:clarabel",
                                             "construction"]
    assert results["truth_objective"].iloc[0] == -0.25
    assert pd.isna(results["truth_objective"].iloc[2])
    assert tables["truth"]["label"].tolist() == ["infeasible"]
    forces = tables["forces"]
    assert len(forces) == 6
    assert forces["value"].tolist() == [1.0, 2.0, 3.0, -1.0, -2.0, -3.0]
    assert forces["contact"].tolist() == [0, 0, 0, 1, 1, 1]
    assert forces["component"].tolist() == [0, 1, 2, 0, 1, 2]
    assert set(forces["solver"]) == {"barrier:newton"}
    assert tables["tracking"].empty
    assert list(tables["tracking"].columns) == list(store.TRACKING_COLUMNS)


def test_tables_take_tracking_series_and_skip_failed_units():
    series = {"instance": "twodisk-rest", "profile": "w1", "dt": 0.05, "law": "paper",
              "contacts": 2,
              "samples": {name: [1.0, 2.0] for name in ("time", "grad_norm", "squeeze")}
              | {"zeta": [None, 0.5]},
              "per_contact": {"normal_force": [7.0, 7.5, 8.0, 8.5]}}
    records = [record("tracking", [], series=series),
               {**record("tracking", [], series=None), "error": "killed"}]
    tracking = store.tables(records)["tracking"]
    assert len(tracking) == 4
    assert tracking["contact"].tolist() == [0, 1, 0, 1]
    assert tracking["time"].tolist() == [1.0, 1.0, 2.0, 2.0]
    assert tracking["normal_force"].tolist() == [7.0, 7.5, 8.0, 8.5]
    assert tracking["zeta"].isna().tolist() == [True, True, False, False]
    assert set(tracking["law"]) == {"paper"} and set(tracking["dt"]) == {0.05}
    assert tracking["force_norm"].isna().all()


def test_json_safe_turns_numpy_and_non_finite_values_into_json():
    value = {"a": np.float64(1.5), "b": np.int64(3), "c": np.bool_(True), "d": float("nan"),
             "e": np.array([1.0, np.inf]), "f": (None, "x"), 7: {"g": object}}
    safe = store.json_safe(value)
    assert json.loads(json.dumps(safe, allow_nan=False)) == {
        "a": 1.5, "b": 3, "c": True, "d": None, "e": [1.0, None], "f": [None, "x"],
        "7": {"g": "<class 'object'>"}}


def test_tables_read_the_long_form_series_of_older_journals():
    series = {name: [1.0, 2.0] for name in store.TRACKING_COLUMNS}
    series.update(unit=["u", "u"], instance=["twodisk-rest"] * 2, profile=["w1"] * 2,
                  law=["paper"] * 2, contact=[0, 1], zeta=[None, 0.5])
    tracking = store.tables([record("tracking", [], series=series)])["tracking"]
    assert tracking["contact"].tolist() == [0, 1]
    assert pd.isna(tracking["zeta"].iloc[0]) and tracking["zeta"].iloc[1] == 0.5


def test_write_tables_round_trip_through_csv_and_parquet(tmp_path):
    journal = store.Journal(tmp_path / store.JOURNAL)
    journal.append(record("solve", [solve_row("a", barrier_cost=None, message="x, \"y\"")],
                          forces=[[1.0, 0.0, 0.0]]))
    journal.append(record("solve", [solve_row("b", status="timeout", objective=None,
                                              check_passed=False)]))
    written = store.write_tables(tmp_path)
    for name in store.TABLES:
        assert (tmp_path / f"{name}.csv").exists() and (tmp_path / f"{name}.parquet").exists()
    from_parquet = store.read_table(tmp_path, "results")
    (tmp_path / "results.parquet").unlink()
    from_csv = store.read_table(tmp_path, "results")
    for df in (from_parquet, from_csv):
        pd.testing.assert_frame_equal(df, written["results"])
    assert from_csv["message"].iloc[0] == 'x, "y"'
    assert from_csv["status"].tolist() == ["optimal", "timeout"]
    assert bool(from_csv["check_passed"].iloc[0]) and not bool(from_csv["check_passed"].iloc[1])


def test_read_table_faults(tmp_path):
    with pytest.raises(store.StoreError, match="results.csv: missing"):
        store.read_table(tmp_path, "results", required=True)
    assert store.read_table(tmp_path, "forces").empty
    pd.DataFrame({"unit": ["x"]}).to_csv(tmp_path / "results.csv", index=False)
    with pytest.raises(store.StoreError, match="missing columns run_id"):
        store.read_table(tmp_path, "results")
    with pytest.raises(store.StoreError, match="no such run folder"):
        store.load_run(tmp_path / "nope")


def minimal_run_json(**extra) -> dict:
    return {"schema": store.RUN_SCHEMA, "run_id": "x", "suite": "smoke",
            "options": {"suite": "smoke"}, **extra}


def test_run_json_is_written_atomically_and_read_back(tmp_path):
    assert store.read_run_json(tmp_path) == {}
    data = minimal_run_json(value=np.float64(1.0).item())
    store.write_run_json(tmp_path, data)
    assert store.read_run_json(tmp_path) == data
    assert not list(tmp_path.glob("*.tmp"))
    (tmp_path / "run.json").write_text("{")
    with pytest.raises(store.StoreError, match="run.json: unreadable"):
        store.read_run_json(tmp_path)


def test_run_json_refuses_non_finite_numbers(tmp_path):
    with pytest.raises(ValueError):
        store.write_run_json(tmp_path, minimal_run_json(time_limit_s=float("inf")))
    assert not (tmp_path / "run.json").exists()


def test_tables_and_run_json_are_never_written_through_a_symlink(tmp_path):
    run = tmp_path / "run"
    run.mkdir()
    store.Journal(run / store.JOURNAL).append(record("solve", [solve_row("a")]))
    victim = tmp_path / "victim.txt"
    victim.write_text("precious")
    for name in ("results.csv", "results.parquet", "run.json.tmp"):
        (run / name).symlink_to(victim)
    store.write_tables(run)
    store.write_run_json(run, minimal_run_json())
    assert victim.read_text() == "precious"
    assert not (run / "results.csv").is_symlink()
    assert store.read_table(run, "results")["instance"].tolist() == ["a"]
    assert store.read_run_json(run)["run_id"] == "x"
