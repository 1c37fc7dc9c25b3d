"""Agreement per formulation: every first cold solve against the certified reference of
its instance and formulation."""

from __future__ import annotations

import numpy as np
import pandas as pd

from gfobench.report import Panel, Paragraph, Plot, Table, Trace
from gfobench.solvers.formulations import FORMULATIONS

from .. import metrics
from ..store import MARGIN_FLOOR
from .base import Body, RunTables

#: the gaps drawn on log axes are clipped from below at this value (a gap of 0 included)
GAP_FLOOR = 1e-16


def body(run: RunTables) -> Body:
    """Agreement per formulation against the certified references."""
    results, forces, references = run.results, run.forces, run.references
    table = metrics.agreement(results, forces, references)
    worst = metrics.agreement_summary(table)
    if len(worst):
        worst = metrics.solver_order(worst).reset_index(drop=True)
    present = [f for f in FORMULATIONS if f in set(table["formulation"])]
    traces = []
    for index, formulation in enumerate(present):
        rows = table[(table["formulation"] == formulation)].dropna(subset=["objective_gap"])
        for solver, g in rows.groupby("solver", sort=True):
            traces.append(Trace(
                solver, tuple(g["solver"]),
                np.maximum(g["objective_gap"].to_numpy(float), GAP_FLOOR),
                panel=index, style="markers",
                hover=tuple(f"{i} · {s} · gap {v:.3g} · {d}" for i, s, v, d in
                            zip(g["instance"], g["settings"], g["objective_gap"],
                                g["verdict"], strict=True)),
            ))
    panels = tuple(Panel(f, "", "relative objective gap", log_y=True) for f in present)
    refs = references if references is not None else pd.DataFrame(
        columns=["instance", "formulation", "status", "reason"])
    unusable = refs[~refs["status"].isin(["certified", "agreed"])]
    unusable = unusable[["instance", "formulation", "status", "reason"]].reset_index(drop=True)
    tolerances = ", ".join(f"{p} {t:g}" for p, t in metrics.OBJECTIVE_TOL.items())
    return Body(
        (
            Paragraph(
                "Each first cold solve against the certified reference of its instance and "
                "formulation (solved apart at high by two methods and certified by the "
                "checker; docs/report.md). Gaps are relative, |x − x_ref| / |x_ref| (margins "
                f"relative to at least {MARGIN_FLOOR:g}·F, F the grasp's largest fmax); "
                f"tolerance per settings: {tolerances}; forces (barrier, pyramid-qp), "
                "max |f − f_ref| / ‖f_ref‖∞, on its square root. An "
                "objective better than the reference by more than the tolerance is "
                "infeasible-side: it bent a constraint. Required solvers must pass; the "
                "others are measured and reported."
            ),
            Table("agreement_worst", "Agreement per solver and settings", worst,
                  "Counts of each verdict; result: pass / FAIL for required solvers."),
            Table("references_uncertain", "References not judged against", unusable,
                  "Uncertain references (the methods disagree or the certificate is not "
                  "met) and infeasible ones: no answer is judged against them.",
                  folded=True),
            Plot("agreement-gaps", "Gap to the reference, every instance", panels,
                 tuple(traces), f"One marker per instance; gaps below {GAP_FLOOR:g} drawn "
                 "at it. Hover for the instance.", columns=2, height=300),
            Table("agreement", "Every gap", table, "One row per formulation × instance × "
                  "settings × solver.", folded=True),
        ),
        empty="" if len(table) else "This run holds no solves to compare.",
    )

