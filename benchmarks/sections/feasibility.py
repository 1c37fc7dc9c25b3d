"""Feasibility: confusion per solver, verified against claimed infeasibility, the
instances each got wrong, the paper's procedure beside its phase-I variant."""

from __future__ import annotations

import numpy as np
import pandas as pd

from gfobench.report import Panel, Paragraph, Plot, Table, Trace

from .. import metrics
from ..store import MARGIN_FLOOR
from .base import Body, RunTables, formulation_order

#: the paper's procedure and its phase-I variant, set side by side
PAPER_PROCEDURE = ("barrier:newton", "barrier:newton-phase1")


def confusion_table(results: pd.DataFrame) -> pd.DataFrame:
    """Per solver and ground truth, the count of each verdict (wide form; truth classes
    with no instance left out)."""
    columns = ["solver", "truth", *metrics.VERDICTS, "total"]
    counts = metrics.confusion(results)
    if counts.empty:
        return pd.DataFrame(columns=columns)
    wide = counts.pivot_table(index=["solver", "label"], columns="verdict", values="count",
                              aggfunc="sum", fill_value=0)
    wide = wide.reindex(columns=list(metrics.VERDICTS), fill_value=0).reset_index()
    wide = wide.rename(columns={"label": "truth"})
    wide["total"] = wide[list(metrics.VERDICTS)].sum(axis=1)
    wide = wide[wide["total"] > 0]
    order = {"feasible": 0, "infeasible": 1, "borderline": 2}
    wide = formulation_order(wide.assign(_t=wide["truth"].map(order)).sort_values(["solver", "_t"]))
    return wide[columns].reset_index(drop=True)


def paper_procedure_table(results: pd.DataFrame) -> pd.DataFrame:
    """The paper's procedure beside its phase-I variant on every labelled instance both ran:
    verdict, certificate verified, cold solve time [ms]."""
    a, b = (s.split(":")[1] for s in PAPER_PROCEDURE)
    columns = ["instance", "ratio", "label", f"{a}_status", f"{a}_certificate_verified",
               f"{a}_solve_ms", f"{b}_status", f"{b}_certificate_verified", f"{b}_solve_ms"]
    v = metrics.verdicts(results)
    v = v[v["label"].isin(["feasible", "infeasible", "borderline"])]
    sides = []
    for solver in PAPER_PROCEDURE:
        side = v[v["solver"] == solver].set_index(["instance", "settings"])
        name = solver.split(":")[1]
        sides.append(pd.DataFrame({
            f"{name}_status": side["status"],
            f"{name}_certificate_verified": side["certificate_verified"],
            f"{name}_solve_ms": 1000.0 * side["solve_time_s"].astype(float),
            "ratio": side["ratio"] if "ratio" in side else np.nan,
            "label": side["label"],
        }))
    if any(side.empty for side in sides):
        return pd.DataFrame(columns=columns)
    both = sides[0].drop(columns=["ratio", "label"]).join(sides[1], how="inner")
    both = both.reset_index().sort_values(["label", "ratio", "instance"])
    return both[columns].reset_index(drop=True)


def _verdict_traces(confusion: pd.DataFrame) -> tuple[list[Trace], list[Panel]]:
    colors = {"optimal": "#2a9d8f", "infeasible-verified": "#2f6fbd",
              "infeasible-claimed": "#9fc3ea", "failed": "#c03a5b", "timeout": "#8c6d31"}
    truths = [t for t in ("feasible", "infeasible", "borderline")
              if t in set(confusion["truth"])]
    traces = []
    for index, truth in enumerate(truths):
        rows = confusion[confusion["truth"] == truth]
        for verdict in metrics.VERDICTS:
            traces.append(Trace(verdict, tuple(rows["solver"]),
                                rows[verdict].to_numpy(float), panel=index, style="bar",
                                color=colors[verdict]))
    panels = [Panel(f"truth: {t}", "", "verdicts") for t in truths]
    return traces, panels


def body(run: RunTables) -> Body:
    """Feasibility: confusion per solver, verified against claimed infeasibility, the
    instances each got wrong, the paper's procedure beside its phase-I variant."""
    results = run.results
    confusion = confusion_table(results)
    wrong = metrics.wrong(results) if len(results) else pd.DataFrame()
    procedure = paper_procedure_table(results)
    traces, panels = _verdict_traces(confusion)
    infeasible = results["label"].eq("infeasible").any() if len(results) else False
    return Body(
        (
            Paragraph(
                "Ground truth: load-ratio members by construction (r < 1 feasible, r > 1 "
                "infeasible), other instances by margin:clarabel at default (|s*| ≤ "
                f"{MARGIN_FLOOR:g}·F borderline, F the grasp's largest fmax, scored apart). "
                "Infeasibility with a certificate the checker "
                "verified is counted apart from infeasibility merely claimed."
                + ("" if infeasible else " This run has no infeasible instance.")
            ),
            Plot("feasibility-verdicts", "Verdicts per solver by ground truth",
                 tuple(panels), tuple(traces), "Stacked counts of first cold solves.",
                 columns=max(1, len(panels)), height=340, stacked=True),
            Table("feasibility_confusion", "Confusion per solver", confusion,
                  "Ground truth × verdict; infeasible-verified: with a verified certificate."),
            Table("feasibility_wrong", "Instances each solver got wrong", wrong,
                  "Verdicts that miss the ground truth (optimal forces that fail the "
                  "checker included).", empty="No solver got an instance wrong."),
            Table("feasibility_paper_procedure",
                  "The paper's procedure (barrier:newton) beside barrier:newton-phase1",
                  procedure, "Verdict, certificate and cold solve time on every labelled "
                  "instance both ran.",
                  empty="This run did not run both barrier:newton and barrier:newton-phase1 "
                  "on labelled instances."),
        ),
        empty="" if len(confusion) else "This run has no instance with a known ground truth.",
    )

