"""The ``run`` and ``check`` commands (``docs/runs.md``), and :func:`run_suite`.

:func:`run_suite` (``gfobench.benchmarks.run_suite``) plans a suite's units (:mod:`.plan`),
skips those already in the run folder's journal, runs the rest under the chosen executor
(:mod:`.runner`) with a progress bar, writes the tables and ``run.json`` (:mod:`.store`)
and returns the stored run; ``run`` calls it and prints a summary per solver
(:mod:`.metrics`). ``check`` compares a run's verdicts and optima with a baseline
(:mod:`.regression`).
"""

from __future__ import annotations

import math
import os
import sys
import threading
import time
from collections.abc import Callable, Sequence
from datetime import UTC, datetime
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from .common import help_text, refuse

if TYPE_CHECKING:
    from .. import store as store_types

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


def _jobs_faults(workers: int, force: bool) -> list[str]:
    """The cap on parallel workers: the CPU count, or :data:`FORCED_JOBS_MAX` forced."""
    cpus = os.cpu_count() or 1
    if force and workers > FORCED_JOBS_MAX:
        return [f"-j: at most {FORCED_JOBS_MAX} workers, even with --force-jobs (got {workers})"]
    if not force and workers > cpus:
        return [f"-j: {workers} workers on {cpus} CPUs; at most {cpus}, or add --force-jobs "
                "to run more"]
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


def _duration(seconds: float) -> str:
    """``1.23 s``, ``4.56 ms`` or ``78.9 µs``."""
    for unit, scale in (("s", 1.0), ("ms", 1e-3)):
        if seconds >= scale:
            return f"{seconds / scale:.3g} {unit}"
    return f"{seconds / 1e-6:.3g} µs"


def _has_failures(record: dict) -> bool:
    return record["error"] is not None or any(
        row["status"] in ("failed", "timeout") for row in record["rows"])


def _execute(pending, executor, journal, run_dir: Path, total: int,
             finished: list[dict]) -> None:
    """Run the pending units, journaling each record, under a progress bar."""
    from .. import runner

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


def _print_summary(results, forces, references, run_dir: Path) -> None:
    import pandas as pd
    from rich.console import Console
    from rich.table import Table

    from .. import metrics

    console = Console(width=None if sys.stdout.isatty() else 120)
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

    from .. import runner, store
    from ..plan import PlanError
    from ..suites import SUITES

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
    if executor.kind != "dask" or (dask or "").startswith("local:"):
        faults += _jobs_faults(executor.workers, force_jobs)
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
    from .. import datasets, runner, store
    from ..environment import environment
    from ..plan import PlanError, Request
    from ..plan import plan as make_plan
    from ..suites import SUITES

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
        raise RunRefused([f"{run_dir}: cannot write the run ({error.strerror or error})"]) \
            from None
    return store.Run(run_dir, tables["results"], tables["forces"], tables["truth"],
                     tables["tracking"], meta, tables["references"])


def run(
    suite: Annotated[str | None, typer.Option(
        help="Suite: smoke, default, agreement, feasibility, scaling, perf, tracking, "
             "objectives, models, dataset; default: dataset with --dataset, else "
             "default.")] = None,
    solvers: Annotated[str | None, typer.Option(
        help="Comma-separated solver specs: ids, patterns (barrier:*) or ids with options "
             "and grids, ID[name=value,name=[v1,v2]] (docs/solvers.md); default: every "
             "installed solver.")] = None,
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


def resolve_baseline(path: Path) -> Path:
    """``path`` as given when it exists, else (relative) under the repository's root."""
    import gfobench

    if path.exists() or path.is_absolute():
        return path
    in_repo = Path(gfobench.__file__).resolve().parent / path
    return in_repo if in_repo.exists() else path


def check(
    run_dir: Annotated[Path, typer.Argument(metavar="RUN", help="A run folder.")],
    baseline: Annotated[Path, typer.Option(
        help="The baseline folder (results.csv, fragility.csv); a relative path that does "
             "not exist here is taken from the repository's root.")] = Path(
        "results/baseline"),
    strict: Annotated[bool, typer.Option(
        "--strict", help="Fail on every move: improvements, fragile verdicts and instances "
                         "whose content changed too.")] = False,
) -> None:
    """Compare a run's verdicts with a baseline's by outcome class (never timings).

    Exit 1 with a table when a verdict regressed: a correct claim became wrong, an
    answer became failed or timeout, an objective left its tolerance around the
    reference, a certificate no longer verifies, or a verdict is missing. Improvements
    and the moves of fragile verdicts between their observed outcomes are listed and do
    not fail (unless --strict); instances whose content hash differs are listed apart.
    Exit 0 otherwise, 2 when a folder cannot be read.
    """
    from .. import fragility, metrics, regression, store

    baseline = resolve_baseline(baseline)
    try:
        current, base = store.load_run(run_dir), store.load_run(baseline)
        fragile = fragility.read(baseline / "fragility.csv")
    except (store.StoreError, ValueError) as error:
        refuse([str(error)])
    for note in (*current.notes, *base.notes):
        typer.echo(f"note: {note}", err=True)
    sides = [regression.verdict_table(r.results, metrics.agreement(
        r.results, r.forces, r.references) if len(r.references) else None)
        for r in (current, base)]
    comparison = regression.compare(*sides, fragility=fragile)
    if len(comparison.new):
        typer.echo(f"{len(comparison.new)} verdicts are new (not in the baseline): "
                   + ", ".join(" ".join(r) for r in
                               comparison.new.astype(str).itertuples(index=False)))
    if len(comparison.rehashed):
        names = sorted(set(comparison.rehashed["instance"]))
        typer.echo(f"{len(names)} instances differ in content from the baseline's "
                   f"({', '.join(names)}); their moves, not judged:")
        for line in regression.table_lines(comparison.rehashed):
            typer.echo("  " + line)
    listed = comparison.moved
    failing = comparison.failing(strict)
    counts = listed["kind"].value_counts().to_dict()
    summary = ", ".join(f"{counts.get(k, 0)} {k}" for k in ("regression", "fragile",
                                                             "improvement"))
    if len(listed):
        typer.echo(f"moves against {baseline} ({summary}):")
        for line in regression.table_lines(listed):
            typer.echo("  " + line)
    total = len(sides[1])
    fragile_count = 0 if fragile is None else int(fragile["fragile"].sum())
    if len(failing):
        count = len(failing.drop_duplicates(regression.KEY))
        typer.echo(f"FAIL: {count} verdicts regressed against {baseline}"
                   f"{' (strict)' if strict else ''}")
        raise typer.Exit(1)
    typer.echo(f"ok: {run_dir} holds every verdict of {baseline} ({total} verdicts, "
               f"{fragile_count} fragile; {summary})")


def baseline(
    run_dir: Annotated[Path, typer.Argument(metavar="RUN", help="A finished run folder.")],
    out: Annotated[Path, typer.Option("-o", "--out", help="The baseline folder to write.")],
    variants: Annotated[int, typer.Option(
        help="Relabelings tried per verdict (at least 16).")] = 16,
    seed: Annotated[int, typer.Option(help="Seed of the relabelings.")] = 0,
) -> None:
    """Make a baseline for `gfobench check` from a run: its results and references, and
    the fragility of every verdict (fragility.csv).

    Every verdict is solved again on VARIANTS relabelings of its instance that change only
    rounding (contacts permuted, the frame rotated, ±1 ulp on each component of w); a
    verdict whose outcome or objective moves under them, whose raw status is an
    "almost"/"inaccurate" one, or that used more than a third of its time limit is
    fragile, and `check` lets it move between the outcomes observed.
    """
    import shutil

    from .. import fragility, store

    if variants < fragility.VARIANTS:
        refuse([f"--variants: {variants} is below the least {fragility.VARIANTS}"])
    try:
        run_data = store.load_run(run_dir)
    except store.StoreError as error:
        refuse([str(error)])
    if out.resolve() == Path(run_dir).resolve():
        refuse([f"--out: {out} is the run folder itself"])
    out.mkdir(parents=True, exist_ok=True)

    def progress(done: int, total: int) -> None:
        if done == total or done % 25 == 0:
            typer.echo(f"fragility: {done} of {total} verdicts", err=True)

    table = fragility.fragility(run_data.results, variants, seed, progress)
    for name in ("results.csv", "references.csv", "run.json"):
        if (Path(run_dir) / name).exists():
            shutil.copy(Path(run_dir) / name, out / name)
    table.to_csv(out / "fragility.csv", index=False)
    fragile = table[table["fragile"]]
    typer.echo(f"baseline {out}: {len(table)} verdicts, {len(fragile)} fragile "
               f"({variants} relabelings each)")
    for row in fragile.itertuples(index=False):
        typer.echo(f"  {row.instance}  {row.solver}  {row.settings}: {row.outcomes} "
                   f"({row.reason})")


def register(app: typer.Typer) -> None:
    """Add ``run``, ``check`` and ``baseline`` to the command line."""
    app.command("run", help=help_text(run.__doc__))(run)
    app.command("check", help=help_text(check.__doc__))(check)
    app.command("baseline", help=help_text(baseline.__doc__))(baseline)
