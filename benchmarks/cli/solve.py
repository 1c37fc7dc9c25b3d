"""The solver commands of the command line: ``solvers`` and ``solve``.

``gfobench solvers`` lists every registered id with its formulation, backend, backend
version, supported contact models and whether it is installed; ``gfobench solvers
--options ID`` lists the options ``ID`` takes (type, default, allowed values, help).
``gfobench solve F.json... --solver SPEC[,SPEC...]`` solves each file with each solver
(a spec is an id, or an id with options, ``pyramid-lp:highs[facets=16]``; grids expand
as in ``run``), judges every result with the checker and prints one table, or with
``--json`` one JSON object per instance and solver (JSON Lines), or with ``--csv`` one
CSV row each.

Exit codes of ``solve``: 0 when every instance is solved (``optimal`` and passing the
checker) or shown infeasible (``infeasible``, with no certificate or an accepted one); 1
when any result is a solver failure (``failed``, ``timeout``, an ``optimal`` the checker
rejects, a certificate it rejects); 2 for bad input — unknown solver id (one line listing
the available ids), an unknown or ill-typed option (one line listing the valid ones),
unknown settings, non-positive time limit, ``--json`` with ``--csv``, a faulty file, or a
file with contact models a solver does not support — one line per fault on stderr, before
anything is solved. Whatever a backend prints (and any Python warning) while it solves is
silenced, at the level of the file descriptors, so only gfobench's own lines are printed.
"""

from __future__ import annotations

import csv
import json
import math
import sys
from pathlib import Path
from typing import Annotated

import typer

from ..rows import ResultRow
from .common import help_text, literal, plain_console, quiet, refuse

#: the keys of one ``solve --json`` line, in order: the instance and solver, the forces,
#: the measured columns of a run's results row (:class:`ResultRow`, less repeat and warm),
#: the file and the result's ``info``
SOLVE_KEYS = (
    "instance", "solver", "status", "forces", "objective", "iterations", "setup_time_s",
    "solve_time_s", "barrier_cost", "min_margin", "equilibrium_residual", "check_passed",
    "certificate_given", "certificate_verified", "message", "file", "info",
)
#: the columns of ``solve --csv``: the JSON keys but the forces and ``info``
CSV_KEYS = tuple(k for k in SOLVE_KEYS if k not in ("forces", "info"))
#: console width when the output is a pipe or a file
PIPE_WIDTH = 160


def solver_rows() -> list[dict]:
    """One row per registered id: id, formulation, backend, version, models, installed,
    and the facts its class declares (package, accuracy row, whether it must agree).

    An id whose module is missing or does not import is listed as not installed, with
    version, models and facts null."""
    from gfobench.solvers.registry import REGISTRY, facts, solver_class

    rows = []
    for solver_id in REGISTRY:
        formulation, backend = solver_id.split(":", 1)
        try:
            cls = solver_class(solver_id)
        except ImportError:
            cls = None
        fact = None if cls is None else facts(solver_id)
        version = None if cls is None else cls.backend_version(**REGISTRY[solver_id][2])
        rows.append({
            "id": solver_id,
            "formulation": formulation,
            "backend": backend,
            "version": version,
            "models": None if cls is None else sorted(cls.models),
            "installed": version is not None,
            "package": None if fact is None else fact.package,
            "accuracy": None if fact is None else fact.accuracy,
            "must_agree": None if fact is None else fact.must_agree,
        })
    return rows


def option_rows(solver_id: str) -> list[dict]:
    """The options ``solver_id`` takes: name, type, default (null: the backend's own),
    allowed values, help, and whether it is the backend's own setting."""
    from gfobench.solvers.registry import REGISTRY, solver_class

    cls = solver_class(solver_id)
    backend = REGISTRY[solver_id][2].get("backend", getattr(cls, "backend", None))
    return [{"name": o.name, "type": o.type.__name__, "default": o.default,
             "allowed": o.rule(), "help": o.help, "backend": o.backend}
            for o in cls.declared_options(backend).values()]


def solvers(
    json_output: Annotated[bool, typer.Option("--json", help="Print a JSON array.")] = False,
    options: Annotated[str | None, typer.Option(
        "--options", metavar="ID", help="List the options of solver ID instead (a spec "
                                        "with options: those of its id).")] = None,
) -> None:
    """List every solver id: formulation, backend, backend version, supported contact
    models and whether it is installed; with --options ID, the options ID takes."""
    from rich.table import Table

    from gfobench.solvers import UnknownSolver
    from gfobench.solvers.registry import base_id

    if options is not None:
        solver_id = base_id(options)  # a spec with options: those of its id
        try:
            rows = option_rows(solver_id)
        except UnknownSolver as error:
            refuse([f"--options: {error}"])
        if json_output:
            typer.echo(json.dumps(rows, indent=2))
            return
        from gfobench.solvers.options import format_value

        table = Table("option", "type", "default", "allowed", "help", "backend's own",
                      title=solver_id)
        for row in rows:
            table.add_row(row["name"], row["type"],
                          "backend's" if row["default"] is None else format_value(row["default"]),
                          row["allowed"], row["help"], "yes" if row["backend"] else "no")
        _console().print(table if rows else f"{solver_id} takes no options")
        return
    rows = solver_rows()
    if json_output:
        typer.echo(json.dumps(rows, indent=2))
        return
    table = Table("id", "formulation", "backend", "version", "models", "installed")
    for row in rows:
        table.add_row(
            row["id"], row["formulation"], row["backend"], row["version"] or "—",
            ", ".join(row["models"]) if row["models"] else "—",
            "yes" if row["installed"] else "no",
        )
    _console().print(table)


def solve_record(grasp, result, report, file: str) -> dict:
    """The ``solve --json`` object of one instance and solver (keys :data:`SOLVE_KEYS`).

    The measured fields are those of a run's results row (:class:`ResultRow`): the
    checker's ``barrier_cost``, ``min_margin`` and ``equilibrium_residual`` at the forces
    (null without forces, ``barrier_cost`` null where V_0 is infinite), ``check_passed``
    (false without forces), ``certificate_verified`` (false without a certificate).
    ``info`` is the result's: the accuracy level (``settings``), the solver's ``options`` and
    what the solver reports (``barrier:newton``: κ, reductions, the Proposition that
    decided, the warm start; a backend: its raw status and options)."""
    from ..store import json_safe

    row = ResultRow.from_result(grasp, result, report).to_dict()
    record = {"instance": grasp.name, "solver": result.solver,
              "forces": None if result.forces is None else grasp.contact_forces(result.forces),
              "file": file, "info": json_safe(result.info), **row}
    return {key: record[key] for key in SOLVE_KEYS}


def is_failure(record: dict) -> bool:
    """Whether a ``solve`` record counts as a solver failure (exit code 1)."""
    if record["status"] in ("failed", "timeout"):
        return True
    if record["status"] == "optimal" and not record["check_passed"]:
        return True
    return record["certificate_given"] and not record["certificate_verified"]


def _console():
    """The console of the tables (:func:`plain_console`); wide when the output is not a
    terminal, so tables are not cut."""
    return plain_console(pipe_width=PIPE_WIDTH)


def _number(value, digits: int = 6) -> str:
    return "—" if value is None else f"{value:.{digits}g}"


def _name_column(header: str, names: list[str]):
    """A column of names shown whole (two solver specs may differ only at their end)."""
    from rich.table import Column

    return Column(header, no_wrap=True, min_width=max(map(len, [header, *names])))


def _print_table(records: list[dict]) -> None:
    from rich.table import Table

    console = _console()
    several = len({r["solver"] for r in records}) > 1
    names = [_name_column("solver", [r["solver"] for r in records])] if several else []
    table = Table(*names, _name_column("instance", [r["instance"] for r in records]),
                  "status", "objective", "V₀", "min margin [N]", "residual", "checker",
                  "certificate", "iters", "setup [s]", "solve [s]",
                  title=None if several else records[0]["solver"])
    for r in records:
        checker = "—" if r["forces"] is None else "pass" if r["check_passed"] else "FAIL"
        certificate = ("—" if not r["certificate_given"] else
                       "verified" if r["certificate_verified"] else "REJECTED")
        table.add_row(
            *([r["solver"]] if several else []),
            r["instance"], r["status"], _number(r["objective"], 10), _number(r["barrier_cost"]),
            _number(r["min_margin"]), _number(r["equilibrium_residual"], 2), checker,
            certificate, _number(r["iterations"]), f"{r['setup_time_s']:.2e}",
            f"{r['solve_time_s']:.2e}",
        )
    console.print(table)
    for r in records:
        if r["forces"] is None:
            continue
        title = f"{r['instance']}: forces" + (f" ({r['solver']})" if several else "")
        forces = Table("contact", "force [N]", "torsion [N·m]", title=title)
        for i, f in enumerate(r["forces"]):
            torsion = f"{f[3]:.6g}" if len(f) == 4 else "—"
            forces.add_row(str(i), "(" + ", ".join(f"{v:.6g}" for v in f[:3]) + ")", torsion)
        console.print(forces)


def _known_instance(name: str) -> bool:
    """Whether ``name`` names a built-in instance or a family member."""
    from gfobench.problems import instances

    try:
        instances.build(name)
    except (KeyError, ValueError):
        return False
    return True


def _solvers(specs: str | None, faults: list[str]) -> list:
    """The solver instances ``--solver`` names — ids, patterns (``barrier:*``), options
    and grids, as ``run --solvers`` takes them — in the order given, each pattern's
    matches in registry order (faults appended for the bad ones)."""
    from gfobench.solvers import available, get
    from gfobench.solvers.options import OptionError, split_specs

    from ..plan import resolve_solvers

    if specs is None:
        faults.append(f"--solver: required; available: {', '.join(available())}")
        return []
    try:
        parts = split_specs(specs, "--solver")
    except OptionError as error:
        faults.append(str(error))
        return []
    names: list[str] = []
    for part in parts:
        found, part_faults = resolve_solvers([part], "--solver")
        faults.extend(part_faults)
        names.extend(name for name in found if name not in names)
    return [get(name) for name in names]


def solve(
    files: Annotated[list[Path], typer.Argument(help="Grasp files (gfobench.grasp/1).")],
    solver: Annotated[str | None, typer.Option(
        "--solver", help=literal("Comma-separated solver specs: ids, patterns (barrier:*) or "
                                 "ids with options (pyramid-lp:highs[facets=16]; grids "
                                 "as in run)."))] = None,
    settings: Annotated[
        str, typer.Option("--settings", help="Accuracy settings: low, default or high.")
    ] = "default",
    time_limit: Annotated[
        float | None, typer.Option("--time-limit", help="Time limit per solve, in seconds.")
    ] = None,
    json_output: Annotated[
        bool, typer.Option("--json", help="Print one JSON object per instance and solver.")
    ] = False,
    csv_output: Annotated[
        bool, typer.Option("--csv", help="Print CSV: a header, one row per instance and "
                                         "solver.")
    ] = False,
) -> None:
    """Solve grasp files with one or several solvers and judge every result with the
    checker.

    Prints one table, or with --json one JSON object per instance and solver (JSON
    Lines), or with --csv one CSV row each. Every solver is first warmed up, untimed, on
    small built-in instances, so the times shown leave out imports and JIT compilation.
    Exit 0 when every instance is solved or shown infeasible, 1 on a solver failure, 2 on
    bad input."""
    from gfobench.problems import io
    from gfobench.problems.check import check
    from gfobench.solvers import SETTINGS

    faults, grasps = [], []
    chosen = _solvers(solver, faults)
    if settings not in SETTINGS:
        faults.append(f"--settings: must be one of {', '.join(SETTINGS)} (got {settings!r})")
    if time_limit is not None and not (math.isfinite(time_limit) and time_limit > 0):
        faults.append(f"--time-limit: must be a positive number of seconds (got {time_limit})")
    if json_output and csv_output:
        faults.append("--json, --csv: choose one output format")
    for path in files:
        try:
            grasp = io.load(path)
        except io.GraspFileError as error:
            faults.extend(error.faults)
            if not path.exists() and _known_instance(str(path)):
                faults[-1] += (f"; {path} is a built-in instance's name: write it first with "
                               f"gfobench instances export {path} -o {path}.json")
            continue
        for instance in chosen:
            if not instance.supports(grasp):
                unsupported = sorted(grasp.model_names - instance.models)
                faults.append(f"{path}: contacts: solver {instance.id} does not support "
                              f"contact model {', '.join(unsupported)} (it supports "
                              f"{', '.join(sorted(instance.models))})")
        grasps.append((path, grasp))
    if faults:
        refuse(faults)
    from ..worker import warm_up

    writer = None
    if csv_output:
        writer = csv.DictWriter(sys.stdout, fieldnames=CSV_KEYS, extrasaction="ignore",
                                lineterminator="\n")
        writer.writeheader()
    records = []
    for instance in chosen:
        if instance.compiled and sys.stderr.isatty():
            # on a terminal only: stderr off a terminal holds the faults alone
            typer.echo(f"warming up {instance.id} (its numba kernels compile on a source's "
                       "first run: minutes; then loaded from the cache)", err=True)
        with quiet():
            warm_up(instance, settings, time_limit)
        for path, grasp in grasps:
            with quiet():
                result = instance.solve(grasp, settings, time_limit=time_limit)
                report = check(grasp, result.forces, result.certificate, tol=settings)
            records.append(solve_record(grasp, result, report, str(path)))
            if json_output:
                typer.echo(json.dumps(records[-1], allow_nan=False))
            elif writer is not None:
                writer.writerow(records[-1])
                sys.stdout.flush()
    if not (json_output or csv_output):
        _print_table(records)
    if any(is_failure(r) for r in records):
        raise typer.Exit(1)


def register(app: typer.Typer) -> None:
    """Add ``solvers`` and ``solve`` to ``app``."""
    app.command("solvers", help=help_text(solvers.__doc__))(solvers)
    app.command("solve", help=help_text(solve.__doc__))(solve)
