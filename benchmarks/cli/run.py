"""The ``run`` command (``docs/runs.md``): :func:`gfobench.benchmarks.suite_run.run_suite`
with its refusals as one line each and exit 2, then a summary per solver
(:mod:`gfobench.benchmarks.metrics`).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Annotated

import typer

from ..suite_run import FORCED_JOBS_MAX, REPEATS_MAX, RunRefused, run_suite
from .common import help_text, literal, plain_console, refuse


def _duration(seconds: float) -> str:
    """``1.23 s``, ``4.56 ms`` or ``78.9 µs``."""
    for unit, scale in (("s", 1.0), ("ms", 1e-3)):
        if seconds >= scale:
            return f"{seconds / scale:.3g} {unit}"
    return f"{seconds / 1e-6:.3g} µs"



def _print_summary(results, forces, references, run_dir: Path) -> None:
    import pandas as pd
    from rich.table import Table

    from .. import metrics

    console = plain_console(pipe_width=120)
    if results.empty:
        console.print("no solves in this run")
    else:
        table = Table(title="summary per solver (verdicts: first cold solve of each unit; "
                            "ranked by time within each formulation, as in the report)")
        table.add_column("solver", no_wrap=True, min_width=max(map(len, results["solver"])))
        for name in ("verdicts", "success", "correct", "sgm feasible", "#", "sgm infeasible",
                     "#", "agreement", "worst gap"):
            table.add_column(name, justify="right")

        def cell(value, text: Callable[[float], str]) -> str:
            return "—" if pd.isna(value) else text(value)

        for row in metrics.summary(results, forces, references).itertuples(index=False):
            table.add_row(row.solver, str(row.verdicts), cell(row.success_rate, "{:.0%}".format),
                          cell(row.correct_rate, "{:.0%}".format),
                          cell(row.sgm_feasible_s, _duration),
                          cell(row.rank_feasible, "{:.0f}".format),
                          cell(row.sgm_infeasible_s, _duration),
                          cell(row.rank_infeasible, "{:.0f}".format),
                          cell(row.agreement, str), cell(row.worst_gap, "{:.1e}".format))
        console.print(table)
        usable = references["status"].isin(["certified", "agreed"]) if len(references) else []
        if len(references):
            console.print(f"references: {int(usable.sum())} of {len(references)} certified "
                          "or agreed; the others are not judged against")
    console.print(f"run: {run_dir}")



def run(
    suite: Annotated[str | None, typer.Option(
        help="Suite: smoke, default, agreement, feasibility, scaling, perf, tracking, "
             "objectives, models, dataset; default: dataset with --dataset, else "
             "default.")] = None,
    solvers: Annotated[str | None, typer.Option(
        help=literal("Comma-separated solver specs: ids, patterns (barrier:*) or ids with "
                     "options and grids, ID[name=value,name=[v1,v2]] (docs/solvers.md); "
                     "default: each section's formulations' installed solvers (the "
                     "objectives sections the literature's, every other barrier, margin, "
                     "pyramid-lp and pyramid-qp; docs/runs.md)."))] = None,
    instances: Annotated[str | None, typer.Option(
        help="Comma-separated instance names (built-ins, sphere-n16-s3, "
             "sphere-n8-s1-lr0.9) and grasp files, folders or globs (data/*.json); names "
             "outside the suite join its agreement section. Tracking units run only "
             "without --instances and --family.")] = None,
    dataset: Annotated[Path | None, typer.Option(
        help="A folder of grasp files (*.json): its own suite section, 'dataset'. Every "
             "file is validated before anything runs.")] = None,
    family: Annotated[str | None, typer.Option(
        help="Keep only instances of this family: builtin, user, sphere, box, cylinder "
             "(and their contact-model variants, e.g. box-soft).")] = None,
    settings: Annotated[str | None, typer.Option(
        help="Comma-separated accuracy settings: low, default, high.")] = None,
    repeats: Annotated[int | None, typer.Option(
        help=f"Cold solves per unit, 1 to {REPEATS_MAX} (and as many warm ones where the "
             "suite has them).")] = None,
    time_limit: Annotated[float | None, typer.Option(
        "--time-limit", help="Seconds per solve (finite, > 0, at most a day); a worker "
                             "past it is killed.")] = None,
    out: Annotated[Path | None, typer.Option(
        help="The run's folder (default results/runs/<suite>-<time>); the same command "
             "with the same --out resumes it.")] = None,
    jobs: Annotated[int, typer.Option(
        "-j", "--jobs", help="Parallel workers (at most the CPU count).")] = 1,
    force_jobs: Annotated[bool, typer.Option(
        "--force-jobs", help=f"Allow more workers than CPUs (up to {FORCED_JOBS_MAX}).")
    ] = False,
    dask: Annotated[str | None, typer.Option(
        help="A dask.distributed scheduler ADDRESS, or local:N for a local cluster of N "
             "workers on 127.0.0.1.")] = None,
    repair: Annotated[bool, typer.Option(
        "--repair", help="Move damaged journal lines to journal.damaged, then resume.")
    ] = False,
) -> None:
    """Run a benchmark suite and store every result (see docs/runs.md).

    Each unit (instance × solver × settings with its repeats, a ground-truth solve or a
    tracking run) runs in a long-lived worker process that is killed and replaced when a
    solve passes the time limit or crashes; such solves become timeout or failed rows.
    Prints a progress bar, a summary per solver and the run's folder. A damaged run
    folder, a bad option or file, or a folder in use by another run: one line and exit 2.
    """
    try:
        data = run_suite(suite, solvers=solvers, instances=instances, dataset=dataset,
                         family=family, settings=settings, repeats=repeats,
                         time_limit=time_limit, out=out, jobs=jobs, dask=dask,
                         force_jobs=force_jobs, repair=repair)
    except RunRefused as error:
        refuse(error.faults)
    except KeyboardInterrupt:
        raise typer.Exit(130) from None
    _print_summary(data.results, data.forces, data.references, data.path)



def register(app: typer.Typer) -> None:
    """Add the ``run`` command to ``app``."""
    app.command("run", help=help_text(run.__doc__))(run)
