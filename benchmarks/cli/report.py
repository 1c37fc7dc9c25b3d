"""The ``report`` command: ``gfobench report RUN [-o DIR]``.

Writes ``index.html`` (self-contained, offline) and one CSV per table into DIR (default
``RUN/report``) and prints the path of ``index.html``. A missing or unreadable run folder
prints one line per fault on stderr and exits with code 2, never a traceback; a broken
Parquet (or CSV) file of a table whose other form is intact is read from that form, with
a note on stderr naming the broken file. The report modules are imported inside the
command, so ``gfobench --help`` stays fast.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from .common import literal


def report(
    run: Annotated[Path, typer.Argument(help="The run folder, e.g. results/runs/<id>.")],
    out: Annotated[
        Path | None,
        typer.Option("--out", "-o", help=literal("Folder of the report [default: RUN/report].")),
    ] = None,
) -> None:
    """HTML + CSV report of a stored run; prints the path of index.html."""
    from gfobench.benchmarks import reporting

    try:
        index = reporting.write_run_report(
            run, out, on_note=lambda note: typer.echo(f"note: {note}", err=True))
    except reporting.ReportInputError as error:
        for line in str(error).splitlines():
            typer.echo(" ".join(line.split()), err=True)
        raise typer.Exit(2) from None
    typer.echo(str(index))


def register(app: typer.Typer) -> None:
    """Add the ``report`` command to ``app``."""
    app.command("report")(report)
