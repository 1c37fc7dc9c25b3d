"""One run of a suite, for the command line and for notebooks: :func:`run_suite`
(``gfobench.benchmarks.run_suite``, docs/runs.md).

:func:`run_suite` checks the options (the ranges below), plans a suite's units
(:mod:`.plan`), skips those already in the run folder's journal, runs the rest under the
chosen executor (:mod:`.runner`) with a progress bar on stderr, writes the tables and
``run.json`` (:mod:`.store`) and returns the stored run. Everything it refuses is a
:class:`RunRefused` with one line per fault.
"""

from __future__ import annotations

import math
import os
import threading
import time
from collections.abc import Sequence
from datetime import UTC, datetime
from pathlib import Path
from typing import TYPE_CHECKING

import typer

from gfobench.problems.fault_text import cannot_write

if TYPE_CHECKING:
    from . import store as store_types

#: the default parent folder of run folders
RUNS = Path("results/runs")
#: the range of ``--repeats``
REPEATS_MAX = 1000
#: the largest ``--time-limit`` [s] (a day)
TIME_LIMIT_MAX_S = 86400.0
#: the most workers ``--force-jobs`` allows (without it: the CPU count)
FORCED_JOBS_MAX = 256


def _split(text: str | None) -> tuple[str, ...] | None:
    return None if text is None else tuple(p.strip() for p in text.split(",") if p.strip())


def _list_faults(**lists: str | None) -> list[str]:
    """Comma-separated options given with no name in them (``--solvers ,``)."""
    return [f"--{name}: {text!r}: an empty list; give at least one name or leave the "
            "option out" for name, text in lists.items()
            if text is not None and not _split(text)]


def _option_faults(repeats: int | None, time_limit: float | None) -> list[str]:
    """The range checks of ``--repeats`` and ``--time-limit`` (before anything is built)."""
    faults = []
    if repeats is not None and not 1 <= repeats <= REPEATS_MAX:
        faults.append(f"--repeats: must be from 1 to {REPEATS_MAX} (got {repeats})")
    if time_limit is not None and not (math.isfinite(time_limit)
                                       and 0 < time_limit <= TIME_LIMIT_MAX_S):
        faults.append(f"--time-limit: must be a finite number of seconds, > 0 and ≤ "
                      f"{TIME_LIMIT_MAX_S:g} (got {time_limit})")
    return faults


def _jobs_faults(workers: int, force: bool, option: str = "-j") -> list[str]:
    """The cap on parallel workers: the CPU count, or :data:`FORCED_JOBS_MAX` forced
    (``option``: the option that asked for them, ``-j`` or ``--dask local:N``)."""
    cpus = os.cpu_count() or 1
    if force and workers > FORCED_JOBS_MAX:
        return [f"{option}: at most {FORCED_JOBS_MAX} workers, even with --force-jobs (got "
                f"{workers})"]
    if not force and workers > cpus:
        return [f"{option}: {workers} workers on {cpus} CPUs; at most {cpus}, or add "
                "--force-jobs to run more"]
    return []


def _now() -> str:
    return datetime.now(UTC).isoformat(timespec="seconds")


def _resume_faults(meta: dict, options: dict, run_dir: Path) -> list[str]:
    """Why an existing run folder cannot be resumed with ``options`` (empty: it can)."""
    old = meta["options"]
    return [f"--out {run_dir}: {name}: the run was made with {old.get(name)!r}, not "
            f"{value!r}; resume with the same options or choose another --out"
            for name, value in options.items() if old.get(name) != value]


def _progress():
    from rich.console import Console
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    return Progress(TextColumn("[bold]units"), BarColumn(), MofNCompleteColumn(),
                    TextColumn("{task.fields[failures]} with failures"), TimeElapsedColumn(),
                    TextColumn("left"), TimeRemainingColumn(),
                    console=Console(stderr=True), transient=False)


def _has_failures(record: dict) -> bool:
    return record["error"] is not None or any(
        row["status"] in ("failed", "timeout") for row in record["rows"])


#: what a run shows while it compiles its kernels ahead
COMPILING = ("compiling the run's kernels (numba: minutes on a source's first run, then "
             "loaded from its cache)")


def _compile_ahead(pending, executor) -> None:
    """Compile the kernels of the pending units ahead (:func:`runner.compile_ahead`) under
    a spinner on stderr; where stderr is not a terminal (a CI log, ``2>file``), which
    shows no spinner, :data:`COMPILING` is one plain line instead."""
    from rich.console import Console

    from . import runner

    console = Console(stderr=True, markup=False, emoji=False)  # error texts hold brackets

    def announce() -> None:
        if not console.is_terminal:
            typer.echo(COMPILING, err=True)

    with console.status(COMPILING):
        started = time.monotonic()
        try:
            warmed = runner.compile_ahead(pending, executor, announce)
        except Exception as error:  # the workers' own warm-ups still run and report it
            console.print(f"compiling ahead failed ({type(error).__name__}: {error}); "
                          "each worker compiles in its warm-up")
        else:
            if warmed:
                console.print(f"kernels of {', '.join(warmed)} ready in "
                              f"{time.monotonic() - started:.1f} s")


def _execute(pending, executor, journal, run_dir: Path, total: int,
             finished: list[dict]) -> None:
    """Run the pending units, journaling each record, under a progress bar."""
    from . import runner

    _compile_ahead(pending, executor)
    lock, failures = threading.Lock(), [sum(map(_has_failures, finished))]
    with _progress() as progress:
        task = progress.add_task("units", total=total, completed=len(finished),
                                 failures=failures[0])

        def on_record(record: dict) -> None:
            journal.append(record)
            with lock:
                failures[0] += _has_failures(record)
                progress.update(task, advance=1, failures=failures[0])

        runner.execute(pending, executor, on_record, log=run_dir / "workers.log")



class RunRefused(ValueError):
    """Options or files a run cannot start with: one line per fault in ``faults``."""

    def __init__(self, faults: list[str]):
        super().__init__("\n".join(faults))
        self.faults = faults


def _items(value: str | Sequence[str] | None) -> tuple[str, ...] | None:
    return _split(value) if isinstance(value, str) or value is None else tuple(value)


def run_suite(
    suite: str | None = None, *, solvers: str | Sequence[str] | None = None,
    instances: str | Sequence[str] | None = None, dataset: str | Path | None = None,
    family: str | None = None, settings: str | Sequence[str] | None = None,
    repeats: int | None = None, time_limit: float | None = None,
    out: str | Path | None = None, jobs: int = 1, dask: str | None = None,
    force_jobs: bool = False, repair: bool = False,
) -> store_types.Run:
    """Run a suite (or resume it in ``out``) and return the stored run: what ``gfobench
    run`` does, for notebooks and scripts (docs/runs.md).

    Parameters are the command's options (lists or comma-separated text); ``suite``
    None means ``dataset`` with ``dataset``, else ``default``. The progress bar and notes
    go to stderr. The run folder is locked while the run lasts.

    Returns
    -------
    gfobench.benchmarks.store.Run : ``path``, the tables ``results``, ``forces``,
        ``truth``, ``tracking`` (pandas frames, exactly what was written to the CSV and
        Parquet files) and ``meta`` (``run.json``).

    Raises
    ------
    RunRefused : bad options or files, a damaged or busy run folder (``faults``: one line
        each), nothing run.
    KeyboardInterrupt : after the finished units were stored (the same call resumes).
    """
    from gfobench.solvers.options import OptionError, split_specs

    from . import runner, store
    from .plan import PlanError
    from .suites import SUITES

    suite = suite or ("dataset" if dataset is not None else "default")
    faults = [] if suite in SUITES else [
        f"--suite: {suite!r}: must be one of {', '.join(SUITES)}"]
    faults += _list_faults(**{name: value for name, value in (
        ("solvers", solvers), ("instances", instances), ("settings", settings))
        if isinstance(value, str)})
    faults += _option_faults(repeats, time_limit)
    try:
        specs = tuple(split_specs(solvers, "--solvers")) if isinstance(solvers, str) \
            else _items(solvers)
    except OptionError as error:
        faults.append(str(error))
    if faults:
        raise RunRefused(faults)
    try:
        executor = runner.parse_executor(jobs, dask)
    except PlanError as error:
        raise RunRefused(error.faults) from None
    if executor.kind != "dask":
        faults += _jobs_faults(executor.workers, force_jobs)
    elif (dask or "").startswith("local:"):
        faults += _jobs_faults(executor.workers, force_jobs, f"--dask {dask}")
    if faults:
        raise RunRefused(faults)
    run_dir = Path(out) if out is not None else (
        RUNS / f"{suite}-{datetime.now().strftime('%Y%m%d-%H%M%S')}")
    try:
        lock = store.open_run_dir(run_dir)
    except store.StoreError as error:
        raise RunRefused([str(error)]) from None
    try:
        return _run_locked(suite, specs, _items(instances), dataset, family,
                           _items(settings), repeats, time_limit, run_dir, executor, repair)
    finally:
        lock.release()


def _run_locked(suite: str, specs, instances, dataset, family, settings, repeats,
                time_limit, run_dir: Path, executor, repair: bool) -> store_types.Run:
    """:func:`run_suite` once its options passed and ``run_dir`` is locked."""
    from . import datasets, runner, store
    from .environment import environment
    from .plan import PlanError, Request
    from .plan import plan as make_plan
    from .suites import SUITES

    request = Request(suite, specs, instances, family, settings, repeats, time_limit,
                      None if dataset is None else str(dataset))
    try:
        meta = store.read_run_json(run_dir)
    except store.StoreError as error:
        raise RunRefused([str(error)]) from None
    faults = _resume_faults(meta, request.options(), run_dir) if meta else []
    if faults:
        raise RunRefused(faults)
    run_id = meta.get("run_id", run_dir.name)
    try:
        plan = make_plan(SUITES[suite], request, run_id)
    except PlanError as error:
        raise RunRefused(error.faults) from None
    if meta:
        changed = datasets.resume_faults(meta.get("user_files"), plan.user_files)
        if changed:
            raise RunRefused(changed)
    try:
        journal = store.Journal(run_dir / store.JOURNAL, repair=repair)
        finished = journal.checked_records()
    except store.StoreError as error:
        raise RunRefused([str(error)]) from None
    done = {record["unit"] for record in finished}
    pending = [u for u in plan.units if u.key not in done]
    for note in plan.notes:
        typer.echo(f"note: {note}", err=True)
    if journal.dropped:
        typer.echo(f"note: dropped a torn last journal line ({journal.dropped} bytes)", err=True)
    if journal.moved:
        typer.echo(f"note: moved {journal.moved} damaged journal lines to "
                   f"{run_dir / store.DAMAGED}", err=True)
    if done:
        typer.echo(f"resuming {run_dir}: {len(plan.units) - len(pending)} of "
                   f"{len(plan.units)} units already done", err=True)
    if executor.workers > 1:
        typer.echo(f"note: timings are taken with {executor.workers} units in parallel on "
                   f"{os.cpu_count()} cores; they are not comparable with serial (-j 1) "
                   "timings", err=True)
    meta = {"schema": store.RUN_SCHEMA, "results_schema": store.RESULTS_SCHEMA,
            "run_id": run_id, "suite": suite, "options": request.options(),
            "solvers": plan.solvers, "unsupported": [list(p) for p in plan.unsupported],
            "user_files": plan.user_files,
            "units": len(plan.units), "time_limit_s": plan.time_limit,
            "settings": sorted({u.settings for u in plan.units if u.kind == "solve"}),
            "repeats": sorted({u.repeats for u in plan.units if u.kind == "solve"}),
            "executor": {**executor.describe(), "parallel": executor.workers},
            "parallel_timings": executor.workers > 1,
            "started": meta.get("started", _now()), "finished": None,
            "environment": environment()}
    start = time.monotonic()
    try:
        store.write_run_json(run_dir, meta)
        _execute(pending, executor, journal, run_dir, len(plan.units), finished)
        tables = store.write_tables(run_dir)
        meta = {**meta, "finished": _now(), "wall_time_s": round(time.monotonic() - start, 3)}
        store.write_run_json(run_dir, meta)
    except KeyboardInterrupt:
        typer.echo(f"interrupted: the finished units are in {run_dir}; the same command "
                   "resumes", err=True)
        raise
    except (runner.WorkerStartError, store.StoreError) as error:
        raise RunRefused([str(error)]) from None
    except OSError as error:
        raise RunRefused([cannot_write(run_dir, "the run", error)]) from None
    return store.Run(run_dir, tables["results"], tables["forces"], tables["truth"],
                     tables["tracking"], meta, tables["references"])
