"""Timing: solvers ranked within each formulation, performance profiles (Dolan–Moré),
distributions of solve and setup time, cold against warm."""

from __future__ import annotations

import numpy as np
import pandas as pd

from gfobench.report import Panel, Paragraph, Plot, Table, Trace

from .. import metrics
from .base import Body, RunTables, formulation_order

#: the bars of cold and of warm solve times
COLD_COLOR, WARM_COLOR = "#2f6fbd", "#e07a1f"


def timing_table(results: pd.DataFrame) -> pd.DataFrame:
    """Solvers ranked by cold solve time within each formulation, feasible and infeasible
    instances apart (:func:`metrics.ranking`; times in ms), with the shifted geometric
    mean of cold setup time over the same problems."""
    columns = ["formulation", "group", "rank", "solver", "problems", "solved",
               "sgm_solve_cold_ms", "normalized", "shift_ms", "sgm_setup_cold_ms"]
    if results.empty:
        return pd.DataFrame(columns=columns)
    solve = metrics.ranking(results)
    setup = metrics.ranking(results, column="setup_time_s")[
        ["formulation", "group", "solver", "shifted_geomean_s"]].rename(
        columns={"shifted_geomean_s": "_setup"})
    out = solve.merge(setup, on=["formulation", "group", "solver"], how="left")
    out["sgm_solve_cold_ms"] = 1000.0 * out["shifted_geomean_s"]
    out["shift_ms"] = 1000.0 * out["shift_s"]
    out["sgm_setup_cold_ms"] = 1000.0 * out["_setup"]
    return out[columns].reset_index(drop=True)


def cold_warm_table(results: pd.DataFrame) -> pd.DataFrame:
    """Per solver with warm solves: median cold and warm solve time [ms] over the problems
    solved both ways (medians of per-problem medians) and the speed-up."""
    columns = ["solver", "problems", "median_cold_ms", "median_warm_ms", "speedup"]
    medians = metrics.time_medians(results)
    if medians.empty or not medians["warm"].astype(bool).any():
        return pd.DataFrame(columns=columns)
    wide = medians.pivot_table(index=["solver", "instance", "settings"], columns="warm",
                               values="solve_time_s").dropna()
    if wide.empty:
        return pd.DataFrame(columns=columns)
    g = wide.groupby("solver")
    out = pd.DataFrame({
        "problems": g.size(),
        "median_cold_ms": 1000.0 * g[False].median(),
        "median_warm_ms": 1000.0 * g[True].median(),
    }).reset_index()
    out["speedup"] = out["median_cold_ms"] / out["median_warm_ms"]
    return formulation_order(out[columns]).reset_index(drop=True)


def _performance_profile_traces(results: pd.DataFrame) -> list[Trace]:
    traces = []
    for index, column in enumerate(("solve_time_s", "setup_time_s")):
        profile = metrics.performance_profile(results, column=column)
        for solver, g in formulation_order(profile).groupby("solver", sort=False):
            tau = g["tau"].to_numpy(float)
            fraction = g["fraction"].to_numpy(float)
            tau = np.append(tau, max(tau.max() * 2.0, 10.0))
            fraction = np.append(fraction, fraction[-1])
            traces.append(Trace(solver, tau, fraction, panel=index, style="step"))
    return traces


def _distribution_traces(results: pd.DataFrame) -> list[Trace]:
    cold = formulation_order(results[~results["warm"] & results["status"].isin(
        ["optimal", "infeasible"])])
    traces = []
    for index, column in enumerate(("solve_time_s", "setup_time_s")):
        for solver, g in cold.groupby("solver", sort=False):
            values = g[column].to_numpy(float)
            traces.append(Trace(solver, (), 1000.0 * values[values > 0], panel=index,
                                style="box"))
    return traces


def body(run: RunTables) -> Body:
    """Timing: performance profiles, distributions of solve and setup time, cold against
    warm."""
    results = run.results
    table = timing_table(results)
    cold_warm = cold_warm_table(results)
    bars = (
        Trace("cold", tuple(cold_warm["solver"]), cold_warm["median_cold_ms"].to_numpy(float),
              style="bar", color=COLD_COLOR),
        Trace("warm", tuple(cold_warm["solver"]), cold_warm["median_warm_ms"].to_numpy(float),
              style="bar", color=WARM_COLOR),
    )
    parallel = int(results["parallel"].max()) if "parallel" in results and len(results) else 1
    note = (f" Timings were taken with {parallel} units running at the same time."
            if parallel > 1 else " Timings were taken one unit at a time.")
    return Body(
        (
            Paragraph(
                "Setup (building the model) and solve (the solve alone; the backend's own "
                "figure where it reports one) apart, cold and warm apart. Per problem the "
                "median over repeats; a problem a solver did not solve counts at the time "
                "limit in shifted geometric means and as never solved in the performance profiles."
                + note
            ),
            Table("timing", "Solvers ranked within each formulation", table,
                  "[ms]; feasible and infeasible instances apart (an infeasible grasp costs "
                  "a phase I or a certificate, not an optimum). Shifted geometric means, "
                  "the shift scaled to the group's solve times: the median over its "
                  "problems of the fastest solver's time. normalized: the group's fastest "
                  "is 1. The summary's order is the feasible rank."),
            Plot("timing-profiles", "Performance profiles (Dolan–Moré)",
                 (Panel("solve time, cold", "τ (time over the fastest solver's)",
                        "fraction of problems", log_x=True),
                  Panel("setup time, cold", "τ (time over the fastest solver's)",
                        "fraction of problems", log_x=True)),
                 tuple(_performance_profile_traces(results)) if len(results) else (),
                 "The fraction of problems each solver solves within τ times the best time.",
                 columns=2),
            Plot("timing-distributions", "Distributions of solve and setup time",
                 (Panel("solve time, cold [ms]", "", "ms", log_y=True),
                  Panel("setup time, cold [ms]", "", "ms", log_y=True)),
                 tuple(_distribution_traces(results)) if len(results) else (),
                 "Every cold solve that answered (optimal or infeasible).", columns=2),
            Plot("timing-cold-warm", "Cold against warm solves",
                 (Panel("", "", "median solve time [ms]", log_y=True),),
                 bars if len(cold_warm) else (),
                 "Median over problems solved both ways of the per-problem medians.",
                 empty="This run has no warm solves (the perf section records them)."),
            Table("timing_cold_warm", "Cold against warm solve time", cold_warm,
                  "[ms]; speedup: cold over warm.",
                  empty="This run has no warm solves (the perf section records them)."),
        ),
        empty="" if len(results) else "This run holds no solves.",
    )

