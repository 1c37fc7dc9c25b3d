"""HTML and CSV rendering of the tables and series it is given (a pure view).

It imports none of gfobench's other subpackages: :mod:`gfobench.benchmarks.reporting`
computes a :class:`Report` from a run (one module of :mod:`gfobench.benchmarks.sections`
per section) and :func:`write_report` renders it.
"""

from __future__ import annotations

from pathlib import Path

from .content import (
    Highlight,
    Highlights,
    Panel,
    Paragraph,
    Plot,
    Report,
    ReportSection,
    Table,
    Trace,
)
from .csv import write_csvs
from .html import write_html

__all__ = [
    "Highlight",
    "Highlights",
    "Panel",
    "Paragraph",
    "Plot",
    "Report",
    "ReportSection",
    "Table",
    "Trace",
    "write_report",
]


def write_report(report: Report, out: Path) -> Path:
    """Write ``index.html`` and one CSV per table of ``report`` into the folder ``out``.

    Returns
    -------
    The path of ``index.html``.
    """
    out = Path(out)
    write_csvs(report, out)
    return write_html(report, out)
