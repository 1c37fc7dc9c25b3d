"""Published values: each figure published for a grasp-force problem beside this run's
answers on the same data, and the log-det barrier's optimum judged by the paper's cost."""

from __future__ import annotations

import pandas as pd

from gfobench.report import Paragraph, Table

from .. import metrics, published
from .base import Body, RunTables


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


def body(run: RunTables) -> Body:
    """Each published figure beside this run's answers on the same data, and the log-det
    barrier's optimum judged by the paper's cost."""
    results = run.results
    table = published.published_table(results)
    logdet = logdet_against_v0(results)
    answered = table["solver"].notna().any()
    return Body(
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

