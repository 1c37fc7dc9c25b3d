"""Metrics on small hand-made tables with known answers."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from gfobench.benchmarks import metrics
from gfobench.benchmarks.store import FORCES_COLUMNS, RESULTS_COLUMNS, frame

LIMIT = 5.0


def results(*rows: dict) -> pd.DataFrame:
    """A results table: each row's given fields over harmless defaults."""
    out = []
    for row in rows:
        solver = row.get("solver", "margin:clarabel")
        base = {"instance": "f1", "solver": solver, "formulation": solver.split(":")[0],
                "backend": solver.split(":")[1], "settings": "default", "repeat": 0,
                "warm": False, "status": "optimal", "objective": 1.0, "check_passed": True,
                "certificate_given": False, "certificate_verified": False,
                "label": "feasible", "setup_time_s": 1e-3, "solve_time_s": 1e-3,
                "time_limit_s": LIMIT, "n_contacts": 4, "sections": "agreement"}
        out.append({**base, **row})
    return frame(out, RESULTS_COLUMNS)


def forces(*items: tuple[str, str, list[float]]) -> pd.DataFrame:
    rows = [{"unit": "u", "instance": instance, "solver": solver, "settings": "default",
             "repeat": 0, "contact": k // 3, "component": k % 3, "value": v}
            for instance, solver, values in items for k, v in enumerate(values)]
    return frame(rows, FORCES_COLUMNS)


@pytest.mark.parametrize(("status", "label", "passed", "verified", "claim", "success"), [
    ("optimal", "feasible", True, False, True, True),
    ("optimal", "feasible", False, False, False, False),
    ("optimal", "infeasible", True, False, True, False),
    ("infeasible", "infeasible", False, False, True, True),
    ("infeasible", "infeasible", False, True, True, True),
    ("infeasible", "feasible", False, False, False, False),
    ("infeasible", None, False, True, True, None),
    ("infeasible", None, False, False, False, None),
    ("failed", "feasible", False, False, None, False),
    ("timeout", "borderline", False, False, None, None),
    ("optimal", "borderline", True, False, True, None),
])
def test_scored(status, label, passed, verified, claim, success):
    df = metrics.scored(results({"status": status, "label": label, "check_passed": passed,
                                 "certificate_verified": verified}))
    got_claim, got_success = df["claim_correct"].iloc[0], df["success"].iloc[0]
    assert (None if pd.isna(got_claim) else bool(got_claim)) == claim
    assert (None if pd.isna(got_success) else bool(got_success)) == success


def test_rates_count_first_cold_solves_only():
    df = results(
        {"instance": "f1"},
        {"instance": "f1", "repeat": 1, "status": "failed"},
        {"instance": "f1", "warm": True, "status": "failed"},
        {"instance": "f2", "check_passed": False},
        {"instance": "i1", "label": "infeasible", "status": "infeasible"},
        {"instance": "b1", "label": "borderline", "status": "timeout"},
        {"instance": "f1", "solver": "margin:scs", "status": "failed"},
    )
    out = metrics.rates(df).set_index("solver")
    a = out.loc["margin:clarabel"]
    assert (a["verdicts"], a["scored"], a["claims"], a["borderline"], a["timeout"]) == (4, 3, 3,
                                                                                      1, 1)
    assert a["success_rate"] == pytest.approx(2 / 3)
    assert a["correct_rate"] == pytest.approx(2 / 3)
    b = out.loc["margin:scs"]
    assert (b["verdicts"], b["failed"], b["success_rate"]) == (1, 1, 0.0)
    assert pd.isna(b["correct_rate"])


def agreement_case() -> tuple[pd.DataFrame, pd.DataFrame]:
    df = results(
        {"solver": "barrier:newton", "objective": 1.0},
        {"solver": "barrier:ecos", "objective": 1.0 + 2e-6},
        {"solver": "barrier:clarabel-direct", "objective": 0.999, "check_passed": False},
        {"solver": "margin:clarabel", "objective": 0.5},
        {"solver": "margin:scs", "objective": 0.5 + 1e-7},
        {"solver": "margin:clarabel", "instance": "x", "objective": 2.0, "check_passed": False},
        {"solver": "pyramid-qp:osqp", "objective": 40.0},
        {"solver": "pyramid-qp:quadprog", "objective": 40.0 * (1 + 1e-4)},
    )
    f = forces(("f1", "barrier:newton", [1.0, 2.0, 3.0]),
               ("f1", "barrier:ecos", [1.0, 2.0, 3.00001]),
               ("f1", "margin:clarabel", [9.0, 9.0, 9.0]),
               ("f1", "margin:scs", [0.0, 0.0, 0.0]),
               ("f1", "pyramid-qp:osqp", [2.0, 0.0, 0.0]),
               ("f1", "pyramid-qp:quadprog", [2.0, 0.0, 0.5]))
    return df, f


def test_agreement_against_the_best_checker_passing_result():
    out = metrics.agreement(*agreement_case()).set_index(["instance", "solver"])
    newton, ecos = out.loc[("f1", "barrier:newton")], out.loc[("f1", "barrier:ecos")]
    assert newton["reference_solver"] == "barrier:newton" and newton["objective_gap"] == 0.0
    assert newton["forces_gap"] == 0.0
    assert ecos["objective_gap"] == pytest.approx(2e-6)
    assert ecos["forces_gap"] == pytest.approx(1e-5 / 3)
    direct = out.loc[("f1", "barrier:clarabel-direct")]
    assert direct["objective_gap"] == pytest.approx(1e-3) and pd.isna(direct["forces_gap"])
    assert bool(newton["required"]) and not bool(ecos["required"])
    assert bool(newton["agrees"]) and not bool(ecos["agrees"]) and not bool(direct["agrees"])
    # margin maximizes s*: scs's larger value is the reference; |Δ| / max(|ref|, 1)
    clarabel = out.loc[("f1", "margin:clarabel")]
    assert clarabel["reference_solver"] == "margin:scs"
    assert clarabel["objective_gap"] == pytest.approx(1e-7)
    assert pd.isna(clarabel["forces_gap"])  # s* only: forces are not unique
    lone = out.loc[("x", "margin:clarabel")]
    assert pd.isna(lone["reference"]) and pd.isna(lone["objective_gap"]) and pd.isna(lone["agrees"])
    quadprog = out.loc[("f1", "pyramid-qp:quadprog")]
    assert quadprog["reference_solver"] == "pyramid-qp:osqp"
    assert quadprog["objective_gap"] == pytest.approx(1e-4)
    assert quadprog["forces_gap"] == pytest.approx(0.25)


@pytest.mark.parametrize(("force_error", "agrees"), [(3e-5, True), (9e-4, True), (2e-3, False)])
def test_forces_agree_to_the_square_root_of_the_objective_tolerance(force_error, agrees):
    df = results({"solver": "barrier:newton", "objective": 1.0},
                 {"solver": "barrier:clarabel", "objective": 1.0 + 1e-9})
    f = forces(("f1", "barrier:newton", [1.0, 2.0, 3.0]),
               ("f1", "barrier:clarabel", [1.0, 2.0, 3.0 + 3.0 * force_error]))
    out = metrics.agreement(df, f).set_index("solver").loc["barrier:clarabel"]
    assert out["forces_gap"] == pytest.approx(force_error)
    assert bool(out["agrees"]) is agrees


def test_worst_gap():
    worst = metrics.worst_gap(metrics.agreement(*agreement_case())).set_index("solver")
    assert worst.loc["barrier:newton", "worst_gap"] == 0.0
    assert worst.loc["barrier:ecos", "worst_gap"] == pytest.approx(1e-5 / 3)
    assert worst.loc["pyramid-qp:quadprog", "worst_gap"] == pytest.approx(0.25)
    assert worst.loc["margin:clarabel", "worst_gap"] == pytest.approx(1e-7)


def test_confusion_separates_verified_from_claimed_and_borderline():
    df = results(
        {"instance": "f1"},
        {"instance": "f2", "status": "infeasible"},
        {"instance": "i1", "label": "infeasible", "status": "infeasible",
         "certificate_given": True, "certificate_verified": True},
        {"instance": "i2", "label": "infeasible", "status": "infeasible"},
        {"instance": "i3", "label": "infeasible", "status": "timeout"},
        {"instance": "b1", "label": "borderline", "status": "optimal"},
        {"instance": "u1", "label": None, "status": "optimal"},
        {"instance": "f1", "repeat": 1, "status": "failed"},
    )
    out = metrics.confusion(df)
    assert len(out) == 3 * len(metrics.VERDICTS)
    counts = out.set_index(["label", "verdict"])["count"]
    assert counts[("feasible", "optimal")] == 1
    assert counts[("feasible", "infeasible-claimed")] == 1
    assert counts[("infeasible", "infeasible-verified")] == 1
    assert counts[("infeasible", "infeasible-claimed")] == 1
    assert counts[("infeasible", "timeout")] == 1
    assert counts[("borderline", "optimal")] == 1
    assert counts.sum() == 6
    assert counts[("feasible", "failed")] == 0


def test_wrong_lists_misses():
    df = results({"instance": "f1"}, {"instance": "f2", "status": "infeasible"},
                 {"instance": "i1", "label": "infeasible", "check_passed": False},
                 {"instance": "b1", "label": "borderline", "status": "infeasible"})
    assert metrics.wrong(df)["instance"].tolist() == ["f2", "i1"]


def timing_case() -> pd.DataFrame:
    a, b = "margin:clarabel", "margin:scs"
    return results(
        {"solver": a, "instance": "p1", "solve_time_s": 1e-3},
        {"solver": a, "instance": "p1", "repeat": 1, "solve_time_s": 5e-3},
        {"solver": a, "instance": "p1", "repeat": 2, "solve_time_s": 0.5e-3},
        {"solver": a, "instance": "p1", "warm": True, "solve_time_s": 1e-4},
        {"solver": a, "instance": "p2", "solve_time_s": 3e-3},
        {"solver": b, "instance": "p1", "solve_time_s": 2e-3},
        {"solver": b, "instance": "p2", "status": "failed", "solve_time_s": 0.1},
    )


def test_time_medians_cold_and_warm_apart():
    out = metrics.time_medians(timing_case()).set_index(["solver", "instance", "warm"])
    assert out.loc[("margin:clarabel", "p1", False), "solve_time_s"] == pytest.approx(1e-3)
    assert out.loc[("margin:clarabel", "p1", False), "solves"] == 3
    assert out.loc[("margin:clarabel", "p1", True), "solve_time_s"] == pytest.approx(1e-4)
    assert ("margin:scs", "p2", False) not in out.index  # failed solves are not timed


def test_shifted_geomean_scores_failures_at_the_time_limit():
    out = metrics.shifted_geomean(timing_case()).set_index("solver")
    s = metrics.TIME_SHIFT_S
    a = math.sqrt((1e-3 + s) * (3e-3 + s)) - s
    b = math.sqrt((2e-3 + s) * (LIMIT + s)) - s
    assert out.loc["margin:clarabel", "shifted_geomean_s"] == pytest.approx(a)
    assert out.loc["margin:scs", "shifted_geomean_s"] == pytest.approx(b)
    assert out.loc["margin:clarabel", "normalized"] == 1.0
    assert out.loc["margin:scs", "normalized"] == pytest.approx(b / a)
    assert out.loc["margin:scs", "solved"] == 1
    warm = metrics.shifted_geomean(timing_case(), warm=True).set_index("solver")
    assert warm.loc["margin:clarabel", "shifted_geomean_s"] == pytest.approx(1e-4)
    assert warm.loc["margin:clarabel", "problems"] == 1  # p2 has no warm solve


def test_performance_profile():
    out = metrics.performance_profile(timing_case())
    a = out[out["solver"] == "margin:clarabel"]
    assert a["tau"].tolist() == [1.0] and a["fraction"].tolist() == [1.0]
    b = out[out["solver"] == "margin:scs"]
    assert b["tau"].tolist() == [1.0, 2.0]
    assert b["fraction"].tolist() == [0.0, 0.5]


def test_loglog_slopes():
    rows = [{"solver": "barrier:newton", "instance": f"s{n}", "n_contacts": n,
             "sections": "scaling;perf", "solve_time_s": 1e-4 * n ** 1.5, "repeat": r}
            for n in (4, 16, 64) for r in range(2)]
    rows += [{"solver": "margin:scs", "instance": "s4", "n_contacts": 4,
              "sections": "scaling", "solve_time_s": 1e-3},
             {"solver": "margin:scs", "instance": "a8", "n_contacts": 8,
              "sections": "agreement", "solve_time_s": 1e-3}]
    out = metrics.loglog_slopes(results(*rows)).set_index("solver")
    assert list(out.index) == ["barrier:newton"]
    row = out.loc["barrier:newton"]
    assert row["slope"] == pytest.approx(1.5)
    assert row["intercept"] == pytest.approx(np.log(1e-4))
    assert (row["sizes"], row["n_min"], row["n_max"]) == (3, 4, 64)


def test_summary():
    df, f = agreement_case()
    out = metrics.summary(df, f).set_index("solver")
    assert list(out.columns) == ["verdicts", "success_rate", "correct_rate",
                                 "median_solve_time_s", "worst_gap"]
    assert out.loc["barrier:clarabel-direct", "success_rate"] == 0.0
    assert out.loc["barrier:newton", "success_rate"] == 1.0
    assert out.loc["barrier:newton", "median_solve_time_s"] == pytest.approx(1e-3)
    assert out.loc["barrier:ecos", "worst_gap"] == pytest.approx(1e-5 / 3)
