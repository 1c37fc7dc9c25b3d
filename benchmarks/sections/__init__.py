"""The report's sections: one module per section and :data:`SECTIONS`, the one list of
them, in the order the report shows them.

Each module computes its section from the run's tables (:class:`base.RunTables`) with
:mod:`gfobench.benchmarks.metrics` and the other computing modules, and returns a
:class:`base.Body` (its blocks, and the sentence shown when the run has no data for it);
:mod:`gfobench.report` renders it. Adding a section is one module with a
``body(run) -> Body`` function and one entry here (CONTRIBUTING.md, "Add a report
section").
"""

from __future__ import annotations

from . import (
    agreement,
    dataset,
    feasibility,
    paper,
    published,
    run,
    scaling,
    summary,
    timing,
)
from .base import Body, RunTables, SectionEntry

__all__ = ["SECTIONS", "SECTION_KEYS", "Body", "SectionEntry", "RunTables"]

#: every section of the report, in order: key (HTML id), title (stable), compute function
SECTIONS: tuple[SectionEntry, ...] = (
    SectionEntry("run", "The run", run.body),
    SectionEntry("summary", "Summary per solver", summary.body),
    SectionEntry("agreement", "Agreement per formulation", agreement.body),
    SectionEntry("feasibility", "Feasibility", feasibility.body),
    SectionEntry("timing", "Timing", timing.body),
    SectionEntry("scaling", "Scaling", scaling.body),
    SectionEntry("paper", "The paper: the two-disk hand (§7)", paper.body),
    SectionEntry("published", "Published values and other grasp-force problems",
                  published.body),
    SectionEntry("dataset", "Your grasp files", dataset.body),
)
#: the keys of :data:`SECTIONS`, in order
SECTION_KEYS = tuple(section.key for section in SECTIONS)
