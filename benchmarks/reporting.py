"""The report of a stored run: its folder read (docs/runs.md), its tables and series
computed with :mod:`gfobench.benchmarks.metrics` and :mod:`gfobench.benchmarks.paper`,
and handed to :mod:`gfobench.report` to render.

Sections, in order and under stable titles: the run, the summary per solver, agreement,
feasibility, timing, scaling, the paper and the user's grasp files. A section without data
in the run says so.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import pandas as pd

from gfobench.report import (
    Highlight,
    Highlights,
    Panel,
    Paragraph,
    Plot,
    Report,
    ReportSection,
    Table,
    Trace,
    write_report,
)
from gfobench.solvers.formulations import FORMULATIONS

from . import metrics, paper, published, store
from .report_dataset import dataset_section

#: the gaps drawn on log axes are clipped from below at this value (a gap of 0 included)
GAP_FLOOR = 1e-16
#: the paper's procedure and its phase-I variant, set side by side
PAPER_PROCEDURE = ("barrier:newton", "barrier:newton-phase1")
COLD_COLOR, WARM_COLOR = "#2f6fbd", "#e07a1f"


class ReportInputError(ValueError):
    """A run folder that cannot be reported, or a report folder that cannot be written;
    one line per fault (file and rule)."""


def plain(frame: pd.DataFrame) -> pd.DataFrame:
    """``frame`` with numpy dtypes: nullable booleans as bool (missing: False), nullable
    numbers as float (missing: NaN), text as str (missing: empty)."""
    out = {}
    for column in frame.columns:
        values = frame[column]
        dtype = str(values.dtype)
        if dtype == "boolean":
            out[column] = values.fillna(False).astype(bool)
        elif dtype == "Int64" and not values.isna().any():
            out[column] = values.astype("int64")
        elif dtype in ("Float64", "Int64"):
            out[column] = values.astype("float64")
        elif dtype in ("string", "str", "object"):
            out[column] = values.astype("string").fillna("").astype(object)
        else:
            out[column] = values
    return pd.DataFrame(out, index=frame.index)


def in_section(results: pd.DataFrame, section: str) -> pd.DataFrame:
    """The rows whose ``sections`` list holds ``section``."""
    mask = results["sections"].str.split(";").map(lambda names: section in names)
    return results[mask.astype(bool)]


# -- the run --------------------------------------------------------------------------


def _flatten(prefix: str, value, rows: list[tuple[str, str]]) -> None:
    if isinstance(value, dict):
        for key in value:
            _flatten(f"{prefix}.{key}" if prefix else str(key), value[key], rows)
    elif isinstance(value, list):
        rows.append((prefix, ", ".join(
            "/".join(map(str, v)) if isinstance(v, list) else str(v) for v in value
        )))
    else:
        rows.append((prefix, "" if value is None else str(value)))


def _run_facts(info: dict, results: pd.DataFrame) -> list[Highlight]:
    env = info.get("environment", {}) or {}
    executor = info.get("executor", {}) or {}
    parallel = int(results["parallel"].max()) if len(results) else 1
    workers = executor.get("workers") or parallel
    timings = (f"timings taken {parallel} units at a time" if parallel > 1
               else "timings taken one unit at a time")
    settings = sorted(results["settings"].unique()) if len(results) else []
    return [
        Highlight("suite", str(info.get("suite", "—")), str(info.get("run_id", ""))),
        Highlight("date", str(info.get("started", "—"))[:10],
                  f"started {info.get('started', '—')}"),
        Highlight("commit", str(env.get("git_commit") or "unknown")[:8],
                  ("with local changes; " if env.get("git_dirty") else "")
                  + f"Python {env.get('python', '—')}"),
        Highlight("machine", f"{env.get('cores', '—')} cores", str(env.get("cpu", "—"))),
        Highlight("parallelism", f"{workers} × {executor.get('kind', '—')}", timings),
        Highlight("solves", f"{len(results)}",
                  f"{results['instance'].nunique()} instances × "
                  f"{results['solver'].nunique()} solvers; settings "
                  + (", ".join(settings) or "—")),
    ]


def run_section(meta: dict, results: pd.DataFrame) -> ReportSection:
    """The run (``meta`` is its run.json): date, commit, machine, package versions,
    settings, parallelism."""
    rows: list[tuple[str, str]] = []
    info = {k: v for k, v in meta.items() if k not in ("solvers", "unsupported")}
    env = dict(info.pop("environment", {}) or {})
    packages = env.pop("packages", {}) or {}
    _flatten("", info, rows)
    _flatten("environment", env, rows)
    facts = pd.DataFrame(rows, columns=["field", "value"])
    versions = pd.DataFrame(
        sorted((str(k), "" if v is None else str(v)) for k, v in packages.items()),
        columns=["package", "version"],
    )
    solvers = pd.DataFrame(
        sorted((str(k), "" if v is None else str(v))
               for k, v in (meta.get("solvers") or {}).items()),
        columns=["solver", "backend_version"],
    )
    unsupported = pd.DataFrame(
        [list(map(str, pair))[:2] for pair in meta.get("unsupported") or []],
        columns=["instance", "solver"],
    )
    return ReportSection(
        "run",
        "The run",
        (
            Highlights(tuple(_run_facts(meta, results))),
            Table("run", "Provenance", facts, "run.json, flattened.", folded=True),
            Table("packages", "Package versions", versions, folded=True),
            Table("solvers", "Solvers and backend versions", solvers, folded=True),
            Table("unsupported", "Not run: contact models a solver does not support",
                  unsupported, "Listed, never counted as failures.",
                  empty="Every solver supports every instance of this run.", folded=True),
        ),
    )


# -- the paper ------------------------------------------------------------------------

#: how a tracking law is named in the report
LAW_NAMES = {"paper": "paper's law (ζ clamped)", "predictor": "corrected predictor"}
#: colours of the tracked series: (law, finest sample time?) → colour
LAW_COLORS = {
    ("paper", False): "#e07a1f", ("paper", True): "#f0b27a",
    ("predictor", False): "#2f6fbd", ("predictor", True): "#7fb0e6",
}
EXACT_COLOR = "#22303c"
CLAIM_COLOR = "#c03a5b"
FIGURE_NUMBERS = {"rest": 4, "w1": 5, "w2": 6}
LOAD_PROFILE_TITLES = {"rest": "at rest", "w1": "under w1 = (0, 0, −10 N)",
                  "w2": "under w2 = (−6 N, 0, 0)"}
#: tracking panels: (column of the tracked value, its exact column, contact or None, title)
TRACKING_PANELS = (
    ("squeeze", "exact_squeeze", None, "squeeze (n₁·p₁ + n₂·p₂)/2 [N]"),
    ("normal_force", "exact_normal_force", 0, "normal force n₁·p₁, contact 1 [N]"),
    ("normal_force", "exact_normal_force", 1, "normal force n₂·p₂, contact 2 [N]"),
    ("grad_norm", None, None, "‖∂V/∂y‖ after each update"),
    ("force_norm", "exact_force_norm", 0, "‖p₁‖, contact 1 [N]"),
    ("force_norm", "exact_force_norm", 1, "‖p₂‖, contact 2 [N]"),
)


def _series(frame: pd.DataFrame, column: str, contact: int | None) -> pd.DataFrame:
    rows = frame if contact is None else frame[frame["contact"] == contact]
    rows = rows.drop_duplicates("time") if contact is None else rows
    return rows.sort_values("time")[["time", column]]


def tracking_plot(tracking: pd.DataFrame, profile: str) -> Plot:
    """Fig. 4, 5 or 6 of the paper from the tracking data of ``profile``: every tracked
    series against the exact optimum, and the paper's number over the window it describes.
    """
    data = tracking[tracking["profile"] == profile]
    claim = next(c for c in paper.CLAIMS if c.profile == profile)
    start, end = paper.plateau(profile)
    traces = []
    finest = data["dt"].min() if len(data) else np.nan
    dts = sorted(data["dt"].unique(), reverse=True)
    exact_rows = data[(data["dt"] == finest)]
    exact_rows = exact_rows[exact_rows["law"] == exact_rows["law"].min()] if len(data) else data
    for index, (column, exact, contact, _) in enumerate(TRACKING_PANELS):
        if exact is not None and len(exact_rows):
            s = _series(exact_rows, exact, contact)
            traces.append(Trace("exact optimum", s["time"].to_numpy(), s[exact].to_numpy(),
                                panel=index, color=EXACT_COLOR, width=3.5, dash="solid"))
        for law in sorted(data["law"].unique()):
            for dt in dts:
                rows = data[(data["law"] == law) & (data["dt"] == dt)]
                s = _series(rows, column, contact)
                name = f"{LAW_NAMES.get(law, law)}, Δt {1000 * dt:g} ms"
                color = LAW_COLORS.get((law, bool(dt == finest and len(dts) > 1)), "")
                traces.append(Trace(name, s["time"].to_numpy(), s[column].to_numpy(),
                                    panel=index, color=color, width=1.8))
        if exact is not None and len(data):
            traces.append(Trace(f"the paper's ≈{claim.value:g} N", np.array([start, end]),
                                np.array([claim.value, claim.value]), panel=index,
                                color=CLAIM_COLOR, dash="dot", width=2.5))
    panels = tuple(
        Panel(title, "time [s]", "" if column != "grad_norm" else "‖∂V/∂y‖",
              log_y=column == "grad_norm")
        for column, _, _, title in TRACKING_PANELS
    )
    number = FIGURE_NUMBERS[profile]
    return Plot(
        f"paper-fig{number}-{profile}",
        f"Fig. {number} reproduced: two-disk hand {LOAD_PROFILE_TITLES[profile]}, 25 s",
        panels,
        tuple(traces) if len(data) else (),
        caption=(
            "Tracked by the paper's law and by the corrected predictor at each sample time, "
            "against the exact optimum at every sample; the dotted segment is the paper's "
            "number over the time it describes. Lines are thinned for display (min and max "
            "per bucket); the tables use every sample."
        ),
        columns=3,
        height=260,
        empty=f"This run has no tracking data for the {profile} profile "
        "(the tracking suite records it).",
    )


def _paper_highlights(claims: pd.DataFrame, plateaus: pd.DataFrame,
                      static: pd.DataFrame, updates: pd.DataFrame) -> Highlights:
    items = []
    for claim in paper.CLAIMS:
        row = claims[claims["claim"] == claim.quote].iloc[0]
        values = plateaus[plateaus["profile"] == claim.profile]
        if values.empty:
            values = static[static["instance"] == claim.instance]
        value = f"{values.iloc[0]['squeeze_N']:.4g} N" if len(values) else "—"
        note = f"paper ≈{claim.value:g} N; matching: {row['matches']}"
        if row["closest"]:
            note += f"; closest: {row['closest']}"
        items.append(Highlight(
            f"squeeze {LOAD_PROFILE_TITLES[claim.profile].split(' = ')[0]}", value, note,
        ))
    if len(updates):
        fastest = updates.sort_values("median_us").iloc[0]
        items.append(Highlight(
            "time per update", f"{fastest['median_us']:.3g} µs",
            f"median ({LAW_NAMES.get(fastest['law'], fastest['law'])}); the paper: 50 ms",
        ))
    return Highlights(tuple(items))


def paper_section(results: pd.DataFrame, forces: pd.DataFrame,
                  tracking: pd.DataFrame) -> ReportSection:
    """The paper: the two-disk optimum, Figs. 4–6 from the tracking data, tracking errors,
    time per update and the claims table."""
    static = paper.twodisk_optimum(results, forces)
    plateaus = paper.exact_plateaus(tracking)
    errors = paper.tracking_errors(tracking)
    updates = paper.update_times(tracking)
    claims = paper.claims_table(static, plateaus, updates, errors, results)
    blocks = [
        Paragraph(
            "Bicchi, Prattichizzo and Antognetti, \"Optimization of internal forces in "
            "force-closure grasps\", §7: a two-disk hand holds a ball with two hard "
            "fingers (μ 0.8, fmin 1 N, fmax 10 N, unit weights). The paper reports one "
            "number per experiment without naming the quantity plotted; we compare it "
            "with the squeeze and with each contact's normal force and ‖p‖, and call a "
            f"quantity matching within ±{100 * paper.MATCH_RTOL:g} %. The model is never "
            "tuned to match."
        ),
        _paper_highlights(claims, plateaus, static, updates),
        Table("paper_twodisk", "Two-disk optimum of each barrier solver (static solves)",
              static, "First cold solve at default that passed the checker; forces [N].",
              empty="This run solved no two-disk instance with a barrier solver."),
        Table("paper_plateaus", "Exact optimum on each disturbance's plateau (tracking)",
              plateaus, "Median over the samples where the disturbance is fully on [N].",
              empty="This run has no tracking data."),
        *(tracking_plot(tracking, claim.profile) for claim in paper.CLAIMS),
        Table("paper_tracking_errors", "Tracking errors against the exact optimum", errors,
              "Per profile, sample time and law: absolute errors [N] over all samples.",
              empty="This run has no tracking data."),
        Table("paper_update_times", "Time per tracking update", updates,
              "Wall time of one update [µs]; the paper: one optimization each 50 ms on an "
              "Intel Pentium.", empty="This run has no tracking data."),
        Table("paper_claims", "What the paper claims against what this run measured",
              claims, f"Matching: within ±{100 * paper.MATCH_RTOL:g} % of the paper's "
              "number. The rows 'erratum 1' to 'erratum 8' state the paper's errata and "
              "what gfobench does about each (docs/errata.md in the gfobench sources)."),
    ]
    has_data = len(static) or len(tracking)
    return ReportSection(
        "paper",
        "The paper: the two-disk hand (§7)",
        tuple(blocks),
        empty="" if has_data else "This run has neither two-disk solves nor tracking data "
        "(the paper's instances are in the smoke, default and tracking suites).",
    )


# -- summary per solver ---------------------------------------------------------------


def _solver_order(frame: pd.DataFrame) -> pd.DataFrame:
    """Rows by formulation (in :data:`FORMULATIONS` order), then solver id."""
    formulation = frame["solver"].str.split(":").str[0]
    rank = formulation.map({f: k for k, f in enumerate(FORMULATIONS)}).fillna(len(FORMULATIONS))
    return frame.assign(_rank=rank).sort_values(["_rank", "solver"]).drop(columns="_rank")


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


def summary_section(results: pd.DataFrame, forces: pd.DataFrame,
                    references: pd.DataFrame | None = None) -> ReportSection:
    """Summary per solver, sortable, with its rates drawn."""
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
    return ReportSection(
        "summary",
        "Summary per solver",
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


# -- agreement ------------------------------------------------------------------------


def agreement_section(results: pd.DataFrame, forces: pd.DataFrame,
                      references: pd.DataFrame | None = None) -> ReportSection:
    """Agreement per formulation against the certified references."""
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
    return ReportSection(
        "agreement",
        "Agreement per formulation",
        (
            Paragraph(
                "Each first cold solve against the certified reference of its instance and "
                "formulation (solved apart at high by two methods and certified by the "
                "checker; docs/report.md). Gaps are relative, |x − x_ref| / |x_ref| (margins "
                f"relative to at least {metrics.MARGIN_FLOOR:g} N); tolerance per settings: "
                f"{tolerances}; forces (barrier, pyramid-qp) on its square root. An "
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


# -- feasibility ----------------------------------------------------------------------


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
    wide = _solver_order(wide.assign(_t=wide["truth"].map(order)).sort_values(["solver", "_t"]))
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


def feasibility_section(results: pd.DataFrame) -> ReportSection:
    """Feasibility: confusion per solver, verified against claimed infeasibility, the
    instances each got wrong, the paper's procedure beside its phase-I variant."""
    confusion = confusion_table(results)
    wrong = metrics.wrong(results) if len(results) else pd.DataFrame()
    procedure = paper_procedure_table(results)
    traces, panels = _verdict_traces(confusion)
    infeasible = results["label"].eq("infeasible").any() if len(results) else False
    return ReportSection(
        "feasibility",
        "Feasibility",
        (
            Paragraph(
                "Ground truth: load-ratio members by construction (r < 1 feasible, r > 1 "
                "infeasible), other instances by margin:clarabel at default (|s*| ≤ 1e-6 "
                "borderline, scored apart). Infeasibility with a certificate the checker "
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


# -- timing ---------------------------------------------------------------------------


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
    return _solver_order(out[columns]).reset_index(drop=True)


def _performance_profile_traces(results: pd.DataFrame) -> list[Trace]:
    traces = []
    for index, column in enumerate(("solve_time_s", "setup_time_s")):
        profile = metrics.performance_profile(results, column=column)
        for solver, g in _solver_order(profile).groupby("solver", sort=False):
            tau = g["tau"].to_numpy(float)
            fraction = g["fraction"].to_numpy(float)
            tau = np.append(tau, max(tau.max() * 2.0, 10.0))
            fraction = np.append(fraction, fraction[-1])
            traces.append(Trace(solver, tau, fraction, panel=index, style="step"))
    return traces


def _distribution_traces(results: pd.DataFrame) -> list[Trace]:
    cold = _solver_order(results[~results["warm"] & results["status"].isin(
        ["optimal", "infeasible"])])
    traces = []
    for index, column in enumerate(("solve_time_s", "setup_time_s")):
        for solver, g in cold.groupby("solver", sort=False):
            values = g[column].to_numpy(float)
            traces.append(Trace(solver, (), 1000.0 * values[values > 0], panel=index,
                                style="box"))
    return traces


def timing_section(results: pd.DataFrame) -> ReportSection:
    """Timing: performance profiles, distributions of solve and setup time, cold against
    warm."""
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
    return ReportSection(
        "timing",
        "Timing",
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


# -- scaling --------------------------------------------------------------------------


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
    return _solver_order(out.reset_index())[columns].reset_index(drop=True)


def scaling_section(results: pd.DataFrame) -> ReportSection:
    """Scaling: solve time against the number of contacts, log-log, with fitted slopes."""
    points = scaling_points(results)
    slopes = metrics.loglog_slopes(results) if len(points) else pd.DataFrame(
        columns=["solver", "slope", "intercept", "sizes", "n_min", "n_max"])
    slopes = _solver_order(slopes).reset_index(drop=True) if len(slopes) else slopes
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
    return ReportSection(
        "scaling",
        "Scaling",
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


# -- published values -------------------------------------------------------------------


def logdet_against_v0(results: pd.DataFrame) -> pd.DataFrame:
    """Per instance solved by both ``lmi-logdet`` and ``barrier``: V_0 at the log-det
    optimum against the least V_0 of the barrier solvers (first cold solves at default
    that passed the checker)."""
    columns = ["instance", "barrier_V0", "lmi_logdet_V0", "V0_ratio"]
    first = metrics.verdicts(results) if len(results) else results
    if not len(first):
        return pd.DataFrame(columns=columns)
    ok = first[(first["settings"] == "default") & (first["status"] == "optimal")
               & first["check_passed"].fillna(False).astype(bool)]
    barrier = ok[ok["formulation"] == "barrier"].groupby("instance")["barrier_cost"].min()
    logdet = ok[ok["formulation"] == "lmi-logdet"].groupby("instance")["barrier_cost"].min()
    both = pd.concat([barrier.rename("barrier_V0"), logdet.rename("lmi_logdet_V0")],
                     axis=1, join="inner").reset_index()
    both["V0_ratio"] = both["lmi_logdet_V0"] / both["barrier_V0"]
    return both[columns]


def published_section(results: pd.DataFrame) -> ReportSection:
    """Each published figure beside this run's answers on the same data, and the log-det
    barrier's optimum judged by the paper's cost."""
    table = published.published_table(results)
    logdet = logdet_against_v0(results)
    answered = table["solver"].notna().any()
    return ReportSection(
        "published",
        "Published values and other grasp-force problems",
        (
            Paragraph(
                "Figures published for grasp-force problems, each beside every solver's "
                "answer of the same formulation on the same data (first cold solve; "
                f"matching: within {published.MATCH_RTOL:g} relative), matching or not. "
                "The nose-cone instance is the built-in nose cone with Vanderbei's "
                "minimum normal force 1e-5 N; the two-jaw grips hold 1 kg under S times "
                "its weight, so the vendors' rule m·g·S/μ is the least total normal force. "
                "The paper's own two-disk figures are in the paper section."
            ),
            Table("published_values", "Published figures against this run", table,
                  "Sources in the table; relative_gap = |objective − published| / "
                  "|published|.", empty="This run has none of the figures' instances."),
            Paragraph(
                "lmi-logdet minimizes −Σ log det of the cones' arrow matrices, a log-det "
                "barrier of the kind used in the LMI line of work (Buss, Hashimoto & "
                "Moore; Han, Trinkle & Li), not the paper's V_0 = Σ ω/(2σ²): it is a "
                "different cost with a different optimum, not another answer to the "
                "paper's question. Below, V_0 at its optimum against the barrier "
                "solvers' V_0*."
            ),
            Table("logdet_v0", "The log-det optimum judged by the paper's cost V_0", logdet,
                  "V0_ratio = V_0(t_logdet) / V_0* (≥ 1; 1 only if the two optima met).",
                  empty="This run has no instance solved by both lmi-logdet and a barrier "
                  "solver."),
        ),
        empty="" if answered or len(logdet) else "This run solved none of the published "
        "figures' instances (the objectives section of the default and objectives suites "
        "holds them).",
    )


# -- the whole report -----------------------------------------------------------------


def build_report(run: store.Run) -> Report:
    """The report of ``run``: every section, in order."""
    results, forces, tracking = plain(run.results), plain(run.forces), plain(run.tracking)
    meta = run.meta
    suite = meta.get("suite", "—")
    started = str(meta.get("started", "—"))
    return Report(
        f"gfobench report · {meta.get('run_id', run.path.name)}",
        f"{suite} suite · started {started} · {len(results)} solves of "
        f"{results['instance'].nunique()} instances by {results['solver'].nunique()} solvers",
        (
            run_section(meta, results),
            summary_section(results, forces, plain(run.references)),
            agreement_section(results, forces, plain(run.references)),
            feasibility_section(results),
            timing_section(results),
            scaling_section(results),
            paper_section(results, forces, tracking),
            published_section(results),
            dataset_section(meta, results),
        ),
    )


def write_run_report(run: Path | str, out: Path | str | None = None,
                     on_note: Callable[[str], None] | None = None) -> Path:
    """Read the run folder ``run``, write its report into ``out`` (default ``run/report``)
    and return the path of ``index.html``. ``on_note`` gets each note of reading the run
    (a broken table file whose other form was read instead).

    Raises
    ------
    ReportInputError : the run folder is missing or unreadable, or ``out`` cannot be
        written.
    """
    run = Path(run)
    out = run / "report" if out is None else Path(out)
    try:
        stored = store.load_run(run)
    except store.StoreError as error:
        raise ReportInputError(str(error)) from None
    for note in stored.notes if on_note is not None else ():
        on_note(note)
    report = build_report(stored)
    try:
        return write_report(report, out)
    except OSError as error:
        raise ReportInputError(f"{out}: cannot write the report ({error.strerror or error})"
                               ) from None
