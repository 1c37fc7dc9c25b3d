"""Your grasp files: the users' instances (``--dataset``, files in ``--instances``).

One row per user instance: its file, name, content hash, contacts and models, the ground
truth of the margin solve and each solver's verdict (first cold solve; ``not run`` where
the solver does not support the grasp's contact models). User instances also take part in
every other section like the built-ins.
"""

from __future__ import annotations

import pandas as pd

from gfobench.report import Paragraph, Table

from .. import metrics
from ..datasets import USER_FAMILY
from ..store import MARGIN_FLOOR
from .base import Body, RunTables

#: what a cell says for a solver that does not support the instance's contact models
NOT_RUN = "not run"


def _verdict(row) -> str:
    if row["status"] == "infeasible":
        return "infeasible (verified)" if row["certificate_verified"] else "infeasible"
    if row["status"] == "optimal" and not row["check_passed"]:
        return "optimal (fails check)"
    return str(row["status"])


def dataset_table(meta: dict, results: pd.DataFrame) -> pd.DataFrame:
    """One row per user instance: file, instance, hash, contacts, models, label, s* [N]
    and a column per solver (its verdict)."""
    base = ["file", "instance", "instance_hash", "n_contacts", "models", "label",
            "truth_objective"]
    users = results[results["family"] == USER_FAMILY] if len(results) else results
    if users.empty:
        return pd.DataFrame(columns=base)
    files = {entry["name"]: entry["file"] for entry in meta.get("user_files") or []}
    first = metrics.verdicts(users)
    rows = first.drop_duplicates("instance")[base[1:]].set_index("instance")
    rows.insert(0, "file", [files.get(name, "") for name in rows.index])
    solvers = sorted(users["solver"].unique())
    cells = first.assign(verdict=first.apply(_verdict, axis=1)).pivot_table(
        index="instance", columns="solver", values="verdict", aggfunc="first")
    unsupported = {(i, s) for i, s, *_ in meta.get("unsupported") or []}
    for solver in solvers:
        column = cells[solver].dropna() if solver in cells else pd.Series(dtype=object)
        rows[solver] = [column.get(name, NOT_RUN if (name, solver) in unsupported else "")
                        for name in rows.index]
    return rows.reset_index()[["file", *base[1:], *solvers]].sort_values("file")


def body(run: RunTables) -> Body:
    """Users' grasp files: every one with its label and each solver's verdict."""
    table = dataset_table(run.meta, run.results)
    return Body(
        (
            Paragraph(
                "Each user instance is identified by its name and the hash of its content; "
                "its ground truth is the margin solve's (with F its largest fmax: s* > "
                f"{MARGIN_FLOOR:g}·F feasible, < −{MARGIN_FLOOR:g}·F infeasible, else "
                "borderline). A solver that does not support a grasp's contact models "
                f"shows '{NOT_RUN}'."
            ),
            Table("dataset", "Every user instance", table,
                  "truth_objective: s* [N]; solver columns: the first cold solve's verdict."),
        ),
        empty="" if len(table) else "This run has no user grasp files (--dataset, or files "
        "in --instances).",
    )
