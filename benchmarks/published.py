"""Published values against this run: each figure someone published for a grasp-force
problem, beside the answer of every solver of the same formulation on the same data.

A :class:`Figure` names the instance that carries the published data (``nosecone-
vanderbei``, the two-jaw grips ``twojaw-mu<μ>-sf<S>``, in :mod:`gfobench.problems.
instances`), the formulation whose optimum the figure is (and any that answer the same
question on linearized cones, ``pyramid-normal`` for the total grip force), the figure
and its source. The
table shows every first cold solve of that formulation on that instance — matching or
not, whatever its status — with its relative gap and whether the checker passed its forces.
The paper's own two-disk figures are compared in the paper section
(:mod:`gfobench.benchmarks.paper`).

Pure functions of the run's ``results`` DataFrame (docs/runs.md).
"""

from __future__ import annotations

from dataclasses import dataclass

import pandas as pd

from gfobench.problems import instances

from . import metrics

#: relative gap within which an answer "matches" a published figure
MATCH_RTOL = 1e-6
#: the columns of :func:`published_table`
COLUMNS = ["figure", "source", "instance", "formulation", "published", "solver", "status",
           "objective", "relative_gap", "checker_passed", "matches"]

VANDERBEI = ("Vanderbei, AMPL model grasp, PrincetonLib \"Grasping Force Optimization\" "
             "(best known objective), after Lobo, Vandenberghe, Boyd & Lebret, "
             "\"Applications of second-order cone programming\" (1998)")
VENDOR = ("gripper vendors' sizing rule for a friction grip with two flat jaws, total grip "
          "force F = m (g + a) S / μ (a = 0 here), e.g. \"How to select a gripper based on "
          "grip force\", Assembly Magazine")


@dataclass(frozen=True)
class Figure:
    """One published figure.

    Attributes
    ----------
    figure : what it is;  source : who published it, where.
    instance : the instance holding its data;  formulation : whose optimum it is.
    value : the figure [N].
    also : formulations answering the same question on linearized cones (shown too).
    """

    figure: str
    source: str
    instance: str
    formulation: str
    value: float
    also: tuple[str, ...] = ()


def _vendor_figures() -> tuple[Figure, ...]:
    out = []
    for mu, safety in instances.TWOJAW:
        total = instances.TWOJAW_MASS * instances.GRAVITY * safety / mu
        name = instances.twojaw_name(mu, safety)
        out.append(Figure(f"total grip force, m = 1 kg, μ {mu:g}, S {safety:g} [N]",
                          VENDOR, name, "total-normal", total, ("pyramid-normal",)))
        out.append(Figure(f"grip force per jaw (F/2), μ {mu:g}, S {safety:g} [N]",
                          VENDOR, name, "minmax-normal", total / 2.0))
    return tuple(out)


#: every figure the report compares
FIGURES: tuple[Figure, ...] = (
    Figure("nose cone: least largest normal force, fmin 1e-5, fmax 1", VANDERBEI,
           "nosecone-vanderbei", "minmax-normal", 0.49109288),
    *_vendor_figures(),
)


def published_table(results: pd.DataFrame) -> pd.DataFrame:
    """One row per figure × solver of its formulation that solved its instance (first
    cold solve at each accuracy level; :data:`COLUMNS`); a figure no solver of the run answered
    has one row with the solver columns empty."""
    rows = []
    first = metrics.verdicts(results) if len(results) else results
    for fig in FIGURES:
        head = {"figure": fig.figure, "source": fig.source, "instance": fig.instance,
                "formulation": fig.formulation, "published": fig.value}
        wanted = (fig.formulation, *fig.also)
        mine = first[(first["instance"] == fig.instance)
                     & first["formulation"].isin(wanted)] if len(first) else first
        if not len(mine):
            rows.append({**head, "solver": None, "status": "not in this run",
                         "objective": None, "relative_gap": None, "checker_passed": None,
                         "matches": None})
            continue
        for row in mine.sort_values(["solver", "settings"]).itertuples():
            value = row.objective if pd.notna(row.objective) else None
            gap = None if value is None else abs(value - fig.value) / abs(fig.value)
            rows.append({**head, "formulation": row.formulation, "solver": row.solver,
                         "status": row.status,
                         "objective": value, "relative_gap": gap,
                         "checker_passed": bool(row.check_passed)
                         if pd.notna(row.check_passed) else None,
                         "matches": None if gap is None else bool(gap <= MATCH_RTOL)})
    return pd.DataFrame(rows, columns=COLUMNS)
