"""The report of a stored run: its folder read (docs/runs.md), every section of
:data:`gfobench.benchmarks.sections.SECTIONS` computed in order, and the whole handed to
:mod:`gfobench.report` to render. A section without data in the run says so.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from gfobench.problems.fault_text import cannot_write
from gfobench.report import Report, write_report

from . import sections, store


class ReportInputError(ValueError):
    """A run folder that cannot be reported, or a report folder that cannot be written;
    one line per fault (file and rule)."""


def build_report(run: store.Run) -> Report:
    """The report of ``run``: every section of :data:`sections.SECTIONS`, in order."""
    tables = sections.RunTables.of(run)
    results, meta = tables.results, run.meta
    suite = meta.get("suite", "—")
    started = str(meta.get("started", "—"))
    return Report(
        f"gfobench report · {meta.get('run_id', run.path.name)}",
        f"{suite} suite · started {started} · {len(results)} solves of "
        f"{results['instance'].nunique()} instances by {results['solver'].nunique()} solvers",
        tuple(section.build(tables) for section in sections.SECTIONS),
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
        raise ReportInputError(cannot_write(out, "the report", error)) from None
