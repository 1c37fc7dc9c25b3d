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


def refs(*rows: dict) -> pd.DataFrame:
    """A references table: certified barrier V = 1 and margin s = 0.5 on f1 by default."""
    from gfobench.benchmarks.store import REFERENCES_COLUMNS

    base = {"instance": "f1", "status": "certified", "bound": 1e-12, "method_gap": 0.0}
    return frame([{**base, **row} for row in rows], REFERENCES_COLUMNS)


def agreement_case() -> tuple[pd.DataFrame, pd.DataFrame, pd.DataFrame]:
    df = results(
        {"solver": "barrier:newton", "objective": 1.0},
        {"solver": "barrier:ecos", "objective": 1.0 + 2e-6},
        {"solver": "barrier:scs", "objective": 1.0 - 1e-5, "equilibrium_residual": 1e-7},
        {"solver": "barrier:clarabel-direct", "objective": 0.999, "check_passed": False},
        {"solver": "margin:clarabel", "objective": 0.5},
        {"solver": "margin:scs", "objective": 0.5 + 1e-5},
        {"solver": "margin:clarabel", "instance": "x", "objective": 2.0},
        {"solver": "margin:clarabel", "instance": "u", "objective": 2.0},
        {"solver": "pyramid-qp:osqp", "objective": 40.0},
        {"solver": "pyramid-qp:quadprog", "objective": 40.0 * (1 + 1e-4)},
        {"solver": "margin:ipopt", "status": "failed", "objective": None},
    )
    f = forces(("f1", "barrier:newton", [1.0, 2.0, 3.0]),
               ("f1", "barrier:ecos", [1.0, 2.0, 3.00001]),
               ("f1", "margin:clarabel", [9.0, 9.0, 9.0]),
               ("f1", "pyramid-qp:osqp", [2.0, 0.0, 0.0]),
               ("f1", "pyramid-qp:quadprog", [2.0, 0.0, 0.5]))
    r = refs({"formulation": "barrier", "objective": 1.0, "forces": "[[1.0, 2.0, 3.0]]"},
             {"formulation": "margin", "objective": 0.5},
             {"formulation": "margin", "instance": "u", "objective": 2.0,
              "status": "uncertain", "reason": "proven gap 3e-09 > 5e-10"},
             {"formulation": "pyramid-qp", "objective": 40.0, "status": "agreed",
              "forces": "[[2.0, 0.0, 0.0]]"})
    return df, f, r


def test_agreement_against_the_certified_reference():
    out = metrics.agreement(*agreement_case()).set_index(["instance", "solver"])
    newton, ecos = out.loc[("f1", "barrier:newton")], out.loc[("f1", "barrier:ecos")]
    assert newton["reference_status"] == "certified" and newton["objective_gap"] == 0.0
    assert newton["forces_gap"] == 0.0 and newton["verdict"] == "pass"
    assert ecos["objective_gap"] == pytest.approx(2e-6) and ecos["verdict"] == "off"
    assert ecos["forces_gap"] == pytest.approx(1e-5 / 3)
    assert bool(newton["required"]) and not bool(ecos["required"])
    assert bool(newton["agrees"]) and not bool(ecos["agrees"])
    # margin maximizes s*: more than the reference is infeasible-side
    assert out.loc[("f1", "margin:clarabel"), "verdict"] == "pass"
    assert out.loc[("f1", "margin:scs"), "verdict"] == "infeasible-side"
    assert pd.isna(out.loc[("f1", "margin:clarabel"), "forces_gap"])  # s*: forces not unique
    assert out.loc[("x", "margin:clarabel"), "verdict"] == "no reference"
    uncertain = out.loc[("u", "margin:clarabel")]
    assert uncertain["verdict"] == "uncertain" and pd.isna(uncertain["agrees"])
    assert out.loc[("f1", "margin:ipopt"), "verdict"] == "no answer"
    quadprog = out.loc[("f1", "pyramid-qp:quadprog")]
    assert quadprog["objective_gap"] == pytest.approx(1e-4)
    assert quadprog["forces_gap"] == pytest.approx(0.25)


def test_an_answer_below_the_optimum_is_infeasible_side_and_not_adopted():
    """1e-5 below the certified V* with a 1e-7 equilibrium residual (inside the checker's
    tolerance): reported infeasible-side; the reference stays V* and newton passes."""
    out = metrics.agreement(*agreement_case()).set_index(["instance", "solver"])
    scs = out.loc[("f1", "barrier:scs")]
    assert scs["verdict"] == "infeasible-side" and not bool(scs["agrees"])
    assert scs["reference"] == 1.0
    assert out.loc[("f1", "barrier:newton"), "verdict"] == "pass"


@pytest.mark.parametrize(("objective", "settings", "verdict"), [
    (1e-3 * (1 + 5e-7), "default", "pass"), (1e-3 * (1 + 2e-6), "default", "off"),
    (1e5 * (1 + 5e-7), "default", "pass"), (1e5 * (1 + 2e-6), "default", "off"),
    (1e-3 * (1 + 5e-10), "high", "pass"), (1e-3 * (1 + 2e-9), "high", "off"),
    (1e-3 * (1 + 5e-4), "low", "pass")])
def test_the_tolerance_is_relative_whatever_the_scale(objective, settings, verdict):
    scale = 1e-3 if objective < 1 else 1e5
    df = results({"solver": "barrier:newton", "objective": objective, "settings": settings})
    r = refs({"formulation": "barrier", "objective": scale})
    out = metrics.agreement(df, forces(), r)
    assert out["verdict"].tolist() == [verdict]
    assert out["tolerance"].tolist() == [metrics.OBJECTIVE_TOL[settings]]


def scaled_case(k: float) -> pd.DataFrame:
    """Margins near zero and pyramid-QP forces of one grasp whose forces are all k times
    those of a grasp with fmax 10 N, judged against k times its references."""
    F = 10.0 * k
    df = results(
        {"solver": "margin:clarabel", "objective": (2e-7 - 5e-13) * k, "force_scale": F},
        {"solver": "margin:scs", "objective": (2e-7 - 2e-12) * k, "force_scale": F},
        {"solver": "margin:ecos", "objective": (2e-7 + 5e-12) * k, "force_scale": F},
        {"solver": "pyramid-qp:osqp", "objective": 40.0 * k**2, "force_scale": F},
        {"solver": "pyramid-qp:quadprog", "objective": 40.0 * k**2, "force_scale": F})
    f = forces(("f1", "pyramid-qp:osqp", [2.0 * k, 0.0, 1.5e-3 * k]),
               ("f1", "pyramid-qp:quadprog", [2.0 * k, 0.0, 3e-3 * k]))
    r = refs({"formulation": "margin", "objective": 2e-7 * k},
             {"formulation": "pyramid-qp", "objective": 40.0 * k**2,
              "forces": f"[[{2.0 * k!r}, 0.0, 0.0]]"})
    return metrics.agreement(df, f, r).set_index("solver")


@pytest.mark.parametrize("k", [1e-4, 1e3])
def test_the_same_grasp_in_other_force_units_is_judged_the_same(k):
    """A margin's floor (1e-7 of the grasp's largest fmax) and the forces' gap are relative
    to the grasp's force scale: every force times k moves no verdict and no gap (with
    the floor and the forces' denominator in absolute newtons, at k = 1e-4 every margin
    passed and at k = 1e3 the forces' gap was 1000 times smaller)."""
    base, out = scaled_case(1.0), scaled_case(k)
    assert base["verdict"].to_dict() == {
        "margin:clarabel": "pass", "margin:scs": "off", "margin:ecos": "infeasible-side",
        "pyramid-qp:osqp": "pass", "pyramid-qp:quadprog": "off"}
    assert out["verdict"].to_dict() == base["verdict"].to_dict()
    for column in ("objective_gap", "forces_gap"):
        assert out[column].to_numpy(float) == pytest.approx(base[column].to_numpy(float),
                                                            rel=1e-6, nan_ok=True)


def test_a_row_without_a_force_scale_is_judged_as_runs_before_it_were():
    """Results of schema 1 carry no force scale: the floor is the absolute 1e-6 N they
    were judged by."""
    df = results({"solver": "margin:scs", "objective": 2e-7 - 2e-12})
    out = metrics.agreement(df, forces(), refs({"formulation": "margin", "objective": 2e-7}))
    assert out["objective_gap"].tolist() == [pytest.approx(2e-12 / 1e-6)]


@pytest.mark.parametrize(("force_error", "agrees"), [(3e-5, True), (9e-4, True), (2e-3, False)])
def test_forces_agree_to_the_square_root_of_the_objective_tolerance(force_error, agrees):
    df = results({"solver": "barrier:clarabel", "objective": 1.0 + 1e-9})
    f = forces(("f1", "barrier:clarabel", [1.0, 2.0, 3.0 + 3.0 * force_error]))
    r = refs({"formulation": "barrier", "objective": 1.0, "forces": "[[1.0, 2.0, 3.0]]"})
    out = metrics.agreement(df, f, r).set_index("solver").loc["barrier:clarabel"]
    assert out["forces_gap"] == pytest.approx(force_error)
    assert bool(out["agrees"]) is agrees


def test_agreement_summary_passes_required_solvers_and_measures_the_rest():
    out = metrics.agreement_summary(metrics.agreement(*agreement_case())).set_index("solver")
    assert out.loc["barrier:newton", "result"] == "pass"
    assert out.loc["barrier:ecos", "result"] == "measured"
    assert out.loc["margin:clarabel", "result"] == "pass"
    assert out.loc["margin:clarabel", "uncertain"] == 1
    assert out.loc["margin:clarabel", "no reference"] == 1
    df = results({"solver": "barrier:newton", "objective": 1.0 + 1e-4})
    bad = metrics.agreement_summary(metrics.agreement(
        df, forces(), refs({"formulation": "barrier", "objective": 1.0})))
    assert bad["result"].tolist() == ["FAIL"]


def test_high_requires_the_solvers_that_reach_it():
    assert metrics.is_required("barrier:clarabel", "default")
    assert not metrics.is_required("barrier:clarabel", "high")
    assert metrics.is_required("margin:clarabel-direct", "high")
    assert not metrics.is_required("margin:scs", "default")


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


def test_ranking_within_formulation_and_feasibility_with_a_scaled_shift():
    rows = [{"solver": "barrier:newton", "instance": "p1", "solve_time_s": 60e-6},
            {"solver": "barrier:newton", "instance": "p2", "solve_time_s": 70e-6},
            {"solver": "barrier:newton-phase1", "instance": "p1", "solve_time_s": 120e-6},
            {"solver": "barrier:newton-phase1", "instance": "p2", "solve_time_s": 140e-6},
            {"solver": "barrier:newton", "instance": "q", "label": "infeasible",
             "status": "infeasible", "solve_time_s": 2e-3},
            {"solver": "barrier:newton-phase1", "instance": "q", "label": "infeasible",
             "status": "infeasible", "solve_time_s": 1e-3},
            {"solver": "pyramid-qp:quadprog", "instance": "p1", "solve_time_s": 10e-6},
            {"solver": "margin:scs", "instance": "p1", "solve_time_s": 1e-3},
            {"solver": "margin:scs", "instance": "p2", "status": "failed",
             "solve_time_s": 0.1}]
    out = metrics.ranking(results(*rows)).set_index(["formulation", "group", "solver"])
    feasible = out.loc[("barrier", "feasible")]
    assert feasible.loc["barrier:newton", "rank"] == 1  # quadprog is ranked apart
    assert feasible.loc["barrier:newton-phase1", "rank"] == 2
    shift = float(np.median([60e-6, 70e-6]))  # the fastest solver's times
    assert feasible.loc["barrier:newton", "shift_s"] == pytest.approx(shift)
    a = math.sqrt((60e-6 + shift) * (70e-6 + shift)) - shift
    assert feasible.loc["barrier:newton", "shifted_geomean_s"] == pytest.approx(a)
    infeasible = out.loc[("barrier", "infeasible")]
    assert infeasible.loc["barrier:newton-phase1", "rank"] == 1
    assert out.loc[("pyramid-qp", "feasible", "pyramid-qp:quadprog"), "rank"] == 1
    scs = out.loc[("margin", "feasible", "margin:scs")]
    b = math.sqrt((1e-3 + 1e-3) * (LIMIT + 1e-3)) - 1e-3  # failed at the time limit
    assert scs["shifted_geomean_s"] == pytest.approx(b) and scs["solved"] == 1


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


def test_summary_orders_by_formulation_then_rank():
    df, f, r = agreement_case()
    df = pd.concat([df, results({"solver": "barrier:ipopt", "objective": 1.0,
                                 "solve_time_s": 1e-4})], ignore_index=True)
    out = metrics.summary(df, f, r)
    assert list(out.columns) == ["solver", "verdicts", "success_rate", "correct_rate",
                                 "sgm_feasible_s", "rank_feasible", "sgm_infeasible_s",
                                 "rank_infeasible", "agreement", "worst_gap"]
    barrier = out[out["solver"].str.startswith("barrier:")]["solver"].tolist()
    assert barrier[0] == "barrier:ipopt"  # the fastest barrier solver first
    assert out["solver"].str.split(":").str[0].tolist()[: len(barrier)] == ["barrier"] * len(
        barrier)
    s = out.set_index("solver")
    assert s.loc["barrier:clarabel-direct", "success_rate"] == 0.0
    assert s.loc["barrier:newton", "agreement"] == "pass"
    assert s.loc["barrier:ecos", "agreement"] == "measured"
    assert s.loc["barrier:ecos", "worst_gap"] == pytest.approx(2e-6)


def test_the_literatures_exact_cone_clarabel_solvers_must_agree():
    for formulation in ("minmax-normal", "minmax-force", "total-normal", "min-norm"):
        assert metrics.is_required(f"{formulation}:clarabel", "default")
        assert metrics.is_required(f"{formulation}:clarabel-direct", "default")
        assert not metrics.is_required(f"{formulation}:ecos", "default")
        assert not metrics.is_required(f"{formulation}:scs", "default")
    assert metrics.is_required("lmi-logdet:clarabel", "default")
    assert not metrics.is_required("lmi-margin:clarabel", "default")
    assert not metrics.is_required("pyramid-normal:highs", "default")
