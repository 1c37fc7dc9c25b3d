"""The paper (Bicchi, Prattichizzo, Antognetti, §7): the two-disk optimum, Figs. 4–6
reproduced from the tracking data, tracking errors, time per update and the claims
table."""

from __future__ import annotations

import numpy as np
import pandas as pd

from gfobench.report import Highlight, Highlights, Panel, Paragraph, Plot, Table, Trace

from .. import paper
from .base import Body, RunTables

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


def body(run: RunTables) -> Body:
    """The paper: the two-disk optimum, Figs. 4–6 from the tracking data, tracking errors,
    time per update and the claims table."""
    results, forces, tracking = run.results, run.forces, run.tracking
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
    return Body(
        tuple(blocks),
        empty="" if has_data else "This run has neither two-disk solves nor tracking data "
        "(the paper's instances are in the smoke, default and tracking suites).",
    )

