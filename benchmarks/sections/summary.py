"""Summary per solver: verdicts, success and correct rates, timing ranks, agreement;
sortable, with its rates drawn."""

from __future__ import annotations

import pandas as pd

from gfobench.report import Highlight, Highlights, Panel, Plot, Table, Trace

from .. import metrics
from .base import Body, RunTables


def summary_table(results: pd.DataFrame, forces: pd.DataFrame,
                  references: pd.DataFrame | None = None) -> pd.DataFrame:
    """:func:`metrics.summary` (the table ``gfobench run`` prints, in the same order) with
    borderline, failed and timed-out verdicts and the times in ms."""
    columns = ["solver", "verdicts", "success_rate", "correct_rate", "borderline", "failed",
               "timeout", "sgm_feasible_ms", "rank_feasible", "sgm_infeasible_ms",
               "rank_infeasible", "agreement", "worst_gap"]
    if results.empty:
        return pd.DataFrame(columns=columns)
    out = metrics.summary(results, forces, references).merge(
        metrics.rates(results)[["solver", "borderline", "failed", "timeout"]], on="solver",
        how="left")
    for group in metrics.TIMING_GROUPS:
        out[f"sgm_{group}_ms"] = 1000.0 * out[f"sgm_{group}_s"]
    return out[columns].reset_index(drop=True)


def _agreement_headline(references: pd.DataFrame | None, results: pd.DataFrame,
                        forces: pd.DataFrame) -> Highlight:
    """How many required solvers pass agreement."""
    table = metrics.agreement_summary(metrics.agreement(results, forces, references))
    required = table[table["required"]]
    if required.empty:
        return Highlight("required solvers agreeing", "—", "no required solver compared")
    passing = required.groupby("solver")["result"].apply(lambda r: bool((r == "pass").all()))
    failing = sorted(passing.index[~passing])
    detail = ("every one within its tolerance of the certified reference" if not failing
              else "failing: " + ", ".join(failing))
    return Highlight("required solvers agreeing", f"{int(passing.sum())} of {len(passing)}",
                     detail)


def body(run: RunTables) -> Body:
    """Summary per solver, sortable, with its rates drawn."""
    results, forces, references = run.results, run.forces, run.references
    table = summary_table(results, forces, references)
    traces = (
        Trace("success rate", tuple(table["solver"]), table["success_rate"].to_numpy(float),
              style="bar", color="#2a9d8f"),
        Trace("correct rate", tuple(table["solver"]), table["correct_rate"].to_numpy(float),
              style="bar", color="#7b5ea7"),
    )
    cards = []
    if len(table):
        scored = table["success_rate"].notna()
        cards = [
            Highlight("solvers", str(len(table)), f"{int(table['verdicts'].sum())} verdicts"),
            Highlight("all verdicts right", str(int((table.loc[scored, "success_rate"] == 1)
                                                    .sum())),
                      f"of {int(scored.sum())} solvers scored on labelled instances"),
            _agreement_headline(references, results, forces),
        ]
    return Body(
        (
            Highlights(tuple(cards)),
            Table(
                "summary", "Summary per solver", table,
                "Click a header to sort. Rates over first cold solves; success: the verdict "
                "matches the ground truth and optimal forces pass the checker; correct: the "
                "claim survives the checker. Shifted geometric means of cold solve time on "
                "feasible and on infeasible instances, each ranked among the solvers of its "
                "formulation (shift: the median of the fastest solver's times in the group; "
                "unsolved problems at the time limit); rows in the order `gfobench run` "
                "prints. agreement: pass, FAIL or measured against the certified reference.",
                percent=("success_rate", "correct_rate"),
            ),
            Plot("summary-rates", "Success and correct rate per solver",
                 (Panel("", "", "rate"),), traces if len(table) else (), height=340),
        ),
        empty="" if len(results) else "This run holds no solves.",
    )

