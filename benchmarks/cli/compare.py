"""The ``compare`` command: ``gfobench compare RUN_A RUN_B [--html DIR]`` (docs/runs.md).

Prints, for run B against run A: per solver the median ratio of solve times B / A with its
spread, the verdicts and the objectives that moved, the solves only one run has, the
instances whose content changed, and the provenance fields that differ (machine, Python,
packages, backend versions). ``--html DIR`` writes the same tables as a self-contained
HTML report (and one CSV per table). Exit 0 whatever moved (it is a comparison, not a
check; ``gfobench check`` is the gate), 2 when a run folder cannot be read.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated

import typer

from gfobench.problems.fault_text import cannot_write

from .common import help_text, refuse

#: the rows of each table the terminal shows (the HTML page shows them all)
LISTED = 20


def _ratio_lines(ratios) -> list[str]:
    from ..regression import table_lines

    shown = ratios.assign(**{
        "median A": ratios["median_a_s"].map(lambda s: f"{1e3 * s:.3g} ms"),
        "median B": ratios["median_b_s"].map(lambda s: f"{1e3 * s:.3g} ms"),
        "B / A": ratios["median_ratio"].map(lambda r: f"{r:.3g}×"),
        "quartiles": [f"{lo:.3g}–{hi:.3g}" for lo, hi in
                      zip(ratios["q25_ratio"], ratios["q75_ratio"], strict=True)],
        "range": [f"{lo:.3g}–{hi:.3g}" for lo, hi in
                  zip(ratios["min_ratio"], ratios["max_ratio"], strict=True)],
    })[["solver", "solves", "median A", "median B", "B / A", "quartiles", "range"]]
    return table_lines(shown)


def _html(comparison, out: Path) -> Path:
    from gfobench.report import Paragraph, Report, ReportSection, Table, write_report

    c = comparison
    differs = c.environment[c.environment["differs"]]
    sections = (
        ReportSection("times", "Solve times, B / A", (
            Paragraph(f"A: {c.a}. B: {c.b}. Every solve both runs made (same instance and "
                      "content, solver, settings, repeat, cold or warm); ratios above 1: B "
                      "is slower."),
            Table("compare_times", "Time ratio per solver", c.ratios,
                  "Median solve times [s] and the ratios' median, quartiles and range."),
        )),
        ReportSection("verdicts", "Verdicts that moved", (
            Table("compare_verdicts", "Verdicts that moved", c.verdicts,
                  "status, checker verdict, certificate or ground truth, A → B.",
                  empty="No verdict moved."),
            Table("compare_objectives", "Objectives that moved", c.objectives,
                  f"Beyond atol {c.atol:g} + rtol {c.rtol:g}·|A|.",
                  empty="No objective moved beyond tolerance."),
            Table("compare_only_a", "Solves only A has", c.only_a, empty="None."),
            Table("compare_only_b", "Solves only B has", c.only_b, empty="None."),
            Table("compare_changed", "Instances whose content changed", c.changed,
                  "Not compared.", empty="None."),
        )),
        ReportSection("environments", "The two environments", (
            Table("compare_environment_differs", "What differs", differs,
                  empty="The two runs' provenance is the same."),
            Table("compare_environment", "Everything, side by side", c.environment,
                  folded=True),
        )),
    )
    title = f"gfobench compare · {Path(c.a).name} → {Path(c.b).name}"
    return write_report(Report(title, f"A: {c.a} · B: {c.b}", sections), out)


def compare(
    run_a: Annotated[Path, typer.Argument(metavar="RUN_A", help="The first run folder.")],
    run_b: Annotated[Path, typer.Argument(metavar="RUN_B", help="The second run folder.")],
    rtol: Annotated[float, typer.Option(help="Relative tolerance of objectives.")] = 1e-5,
    atol: Annotated[float, typer.Option(help="Absolute tolerance of objectives.")] = 1e-8,
    html: Annotated[Path | None, typer.Option(
        help="Also write an HTML report (and its tables as CSV) into this folder.")] = None,
) -> None:
    """Put two runs side by side: time ratios, moved verdicts and objectives, environments.

    For every solver, the median ratio B / A of the solve times of the solves both runs
    made, with quartiles and range; the verdicts (status, checker verdict, certificate,
    ground truth) and the objectives (beyond atol + rtol·|A|) that moved; the solves only
    one run has; and the machine, Python, package and backend versions that differ. Exit
    0, or 2 when a run folder cannot be read.
    """
    from .. import store
    from ..compare import compare_runs
    from ..regression import table_lines

    faults = [f"--{name}: must be a finite number ≥ 0 (got {value})"
              for name, value in (("rtol", rtol), ("atol", atol))
              if not (math.isfinite(value) and value >= 0)]
    if faults:
        refuse(faults)
    try:
        a, b = store.load_run(run_a), store.load_run(run_b)
    except store.StoreError as error:
        refuse([str(error)])
    if html is not None:  # refused before anything is printed, as a bad run folder is
        try:
            html.mkdir(parents=True, exist_ok=True)
        except OSError as error:
            refuse([cannot_write(html, "the report", error)])
    c = compare_runs(a, b, rtol, atol)
    echo = typer.echo
    echo(f"A: {run_a}  ({a.meta.get('suite', '—')}, started {a.meta.get('started', '—')})")
    echo(f"B: {run_b}  ({b.meta.get('suite', '—')}, started {b.meta.get('started', '—')})")
    echo("")
    if c.ratios.empty:
        echo("solve times: no solve is in both runs")
    else:
        echo("solve times, B / A (every solve both runs made):")
        for line in _ratio_lines(c.ratios):
            echo("  " + line)
    for title, table in ((f"verdicts that moved: {len(c.verdicts)}", c.verdicts),
                         (f"objectives that moved beyond atol {atol:g} + rtol {rtol:g}·|A|: "
                          f"{len(c.objectives)}", c.objectives),
                         (f"solves only A has: {len(c.only_a)}", c.only_a),
                         (f"solves only B has: {len(c.only_b)}", c.only_b),
                         (f"instances whose content changed (not compared): {len(c.changed)}",
                          c.changed)):
        echo("")
        echo(title)
        if len(table):
            for line in table_lines(table.head(LISTED)):
                echo("  " + line)
            if len(table) > LISTED:
                echo(f"  … {len(table) - LISTED} more (--html DIR lists every row)")
    differs = c.environment[c.environment["differs"]]
    echo("")
    echo(f"environments: {len(differs)} of {len(c.environment)} fields differ")
    if len(differs):
        for line in table_lines(differs[["field", "a", "b"]]):
            echo("  " + line)
    if html is not None:
        try:
            echo(f"\nreport: {_html(c, html)}")
        except OSError as error:
            refuse([cannot_write(html, "the report", error)])


def register(app: typer.Typer) -> None:
    """Add ``compare`` to the command line."""
    app.command("compare", help=help_text(compare.__doc__))(compare)
