"""Scaling: solve time against the number of contacts, log-log, with fitted slopes."""

from __future__ import annotations

import numpy as np
import pandas as pd

from gfobench.report import Panel, Plot, Table, Trace

from .. import metrics
from .base import Body, RunTables, formulation_order, in_section


def scaling_points(results: pd.DataFrame) -> pd.DataFrame:
    """Per solver and number of contacts n: the median over the scaling instances of the
    median cold solve time [s], and how many instances were solved."""
    columns = ["solver", "n_contacts", "instances", "median_solve_time_s"]
    rows = in_section(results, "scaling") if len(results) else results
    if rows.empty:
        return pd.DataFrame(columns=columns)
    times = metrics.problem_times(rows)
    times = times[times["solved"] & times["time_s"].gt(0)]
    sizes = rows.drop_duplicates("instance").set_index("instance")["n_contacts"]
    times = times.assign(n_contacts=times["instance"].map(sizes).astype(int))
    g = times.groupby(["solver", "n_contacts"])
    out = pd.DataFrame({"instances": g.size(), "median_solve_time_s": g["time_s"].median()})
    return formulation_order(out.reset_index())[columns].reset_index(drop=True)


def body(run: RunTables) -> Body:
    """Scaling: solve time against the number of contacts, log-log, with fitted slopes."""
    results = run.results
    points = scaling_points(results)
    slopes = metrics.loglog_slopes(results) if len(points) else pd.DataFrame(
        columns=["solver", "slope", "intercept", "sizes", "n_min", "n_max"])
    slopes = formulation_order(slopes).reset_index(drop=True) if len(slopes) else slopes
    traces = []
    for solver, g in points.groupby("solver", sort=False):
        n = g["n_contacts"].to_numpy(float)
        traces.append(Trace(solver, n, 1000.0 * g["median_solve_time_s"].to_numpy(float),
                            style="lines+markers"))
        fit = slopes[slopes["solver"] == solver]
        if len(fit):
            a, b = float(fit["intercept"].iloc[0]), float(fit["slope"].iloc[0])
            ends = np.array([n.min(), n.max()])
            traces.append(Trace(solver, ends, 1000.0 * np.exp(a + b * np.log(ends)),
                                dash="dot", width=1.2))
    return Body(
        (
            Plot("scaling-loglog", "Solve time against the number of contacts",
                 (Panel("", "number of contacts n", "median cold solve time [ms]",
                        log_x=True, log_y=True),),
                 tuple(traces), "One line per solver; dotted: the least-squares fit "
                 "log t = a + b log n.", height=440),
            Table("scaling_slopes", "Fitted log-log slopes", slopes,
                  "b of log t = a + b log n over the solved scaling instances (t in s)."),
            Table("scaling", "Median solve time per size", points, "[s]", folded=True),
        ),
        empty="" if len(points) else "This run has no scaling instances "
        "(the scaling, smoke and default suites hold them).",
    )

