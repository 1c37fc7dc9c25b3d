"""The problem commands of the command line: ``instances`` (and ``instances export``),
``validate`` and ``analyze``.

Bad input (a faulty file, an unknown instance or family name, an unwritable output path)
prints one line per fault on stderr and exits with code 2, never a traceback. The problem
modules are imported inside the commands, so ``gfobench --help`` stays fast.
"""

from __future__ import annotations

import json
import os
from typing import Annotated

import typer

from .common import echo_faults, help_text, quiet, refuse

#: family members listed by ``instances --family F``
EXAMPLE_MEMBERS = 5


def _key_error_text(error: KeyError) -> str:
    return str(error.args[0]) if error.args else str(error)


def _lookup(name: str) -> tuple[object, list[str]]:
    """The built-in instance, family or load-ratio member ``name``, or None and the fault."""
    from gfobench.problems import instances as catalogue
    from gfobench.problems import load_ratio

    try:
        return catalogue.build(name), []
    except KeyError as error:
        return None, [f"{name}: {_key_error_text(error)}"]
    except load_ratio.LoadRatioError as error:
        return None, [f"{name}: {error}"]


def _build(name: str):
    """The built-in instance, family or load-ratio member ``name``; refuses an unknown one."""
    grasp, faults = _lookup(name)
    if faults:
        refuse(faults)
    return grasp


def _grasp_from(source: str) -> tuple[object, list[str]]:
    """The grasp of a file, or of a built-in name when no such file exists; or None and
    the faults."""
    from gfobench.problems import io

    if os.path.exists(source) or source.endswith(".json") or os.sep in source:
        try:
            return io.load(source), []
        except io.GraspFileError as error:
            return None, error.faults
    return _lookup(source)


def _table(rows: list[tuple[str, ...]], indent: str = "  ") -> list[str]:
    """Rows as left-aligned columns."""
    widths = [max(len(row[k]) for row in rows) for k in range(len(rows[0]))]
    return [
        indent + "  ".join(cell.ljust(w) for cell, w in zip(row, widths, strict=True)).rstrip()
        for row in rows
    ]


def _summary(name: str, description: str) -> tuple[str, str, str, str]:
    grasp = _build(name)
    models = ", ".join(sorted(grasp.model_names))
    return (name, str(grasp.n_contacts), models, " ".join(description.split()))


def _family_members(family: str) -> tuple[str, str, list[str]]:
    """The description of a family ``run --family`` takes, the heading of its members and
    the members listed: every built-in and published instance of ``builtin``, none of
    ``user``, a few examples of a random family; refuses any other family."""
    from gfobench.benchmarks.plan import BUILTIN_FAMILY, USER_FAMILY, run_families
    from gfobench.problems import instances as catalogue

    if family == BUILTIN_FAMILY:
        return ("the built-in instances and those of published figures (a load-ratio "
                "member, NAME-lr<ratio>, has its base's family)", "Members:",
                [*catalogue.builtin_names(), *catalogue.published_names()])
    if family == USER_FAMILY:
        return ("your grasp files (gfobench run --dataset DIR, or files in --instances); "
                "none is built in", "", [])
    if family not in run_families():
        refuse([f"{family}: unknown family (known: {', '.join(run_families())})"])
    return (catalogue.families()[family], "Example members:",
            catalogue.family_members(family, EXAMPLE_MEMBERS))


def _print_family(family: str) -> None:
    """``instances --family F``: F's description and its members' rows."""
    from gfobench.problems import instances as catalogue

    description, heading, members = _family_members(family)
    typer.echo(f"Family {family}: {' '.join(description.split())}")
    if members:
        typer.echo(heading)
        rows = [_summary(m, catalogue.describe(m)) for m in members]
        typer.echo("\n".join(_table([("NAME", "CONTACTS", "MODELS", "DESCRIPTION"), *rows])))


def instances(
    ctx: typer.Context,
    family: Annotated[
        str | None,
        typer.Option("--family", help="Describe a family run --family takes and list its "
                                       "members (a random family's: a few examples)."),
    ] = None,
) -> None:
    """List the built-in instances and the random families, or export one as a file.

    Without options: one line per built-in instance (name, number of contacts, contact
    models, description), the same for the instances of published figures
    (nosecone-vanderbei, the two-jaw grips), then each random family with its description
    (parameter ranges) and an example member name; a member's name gives its parameters
    and rebuilds it. With --family F (any family run --family takes): F's description and
    its members in the same columns as the built-ins (a random family's: a few examples;
    builtin: every built-in; user: none). Write any of them as a file with
    `gfobench instances export NAME -o F.json`.
    """
    if ctx.invoked_subcommand is not None:
        return
    from gfobench.problems import instances as catalogue

    if family is not None:
        _print_family(family)
        return
    families = catalogue.families()
    header = ("NAME", "CONTACTS", "MODELS", "DESCRIPTION")
    typer.echo("Built-in instances:")
    rows = [_summary(n, catalogue.describe(n)) for n in catalogue.builtin_names()]
    typer.echo("\n".join(_table([header, *rows])))
    typer.echo("\nInstances of published figures (the report's published values):")
    rows = [_summary(n, catalogue.describe(n)) for n in catalogue.published_names()]
    typer.echo("\n".join(_table([header, *rows])))
    typer.echo("\nRandom families (a member's name gives its parameters):")
    family_rows = [
        (f, catalogue.family_members(f, 1)[0], " ".join(text.split()))
        for f, text in families.items()
    ]
    typer.echo("\n".join(_table([("FAMILY", "EXAMPLE", "DESCRIPTION"), *family_rows])))
    typer.echo("\nList members: gfobench instances --family F")
    typer.echo("Write one:    gfobench instances export NAME -o NAME.json")


def export(
    name: Annotated[str, typer.Argument(help="A built-in instance or family member name.")],
    output: Annotated[str, typer.Option("-o", "--output", help="The file to write (JSON).")],
) -> None:
    """Write a built-in instance or family member as a gfobench.grasp/1 file.

    NAME is a built-in name or a family member such as sphere-n16-s3. The file is in SI
    units; the path written is printed. An unknown name or an unwritable path is refused
    with one line on stderr and exit code 2."""
    from gfobench.problems import io

    grasp = _build(name)
    try:
        io.save(grasp, output)
    except OSError as error:
        refuse([f"{output}: (file): cannot write ({error.strerror or error})"])
    typer.echo(io.printable(f"wrote {output} ({grasp.name}, {grasp.n_contacts} contacts)"))


def validate(
    files: Annotated[list[str], typer.Argument(help="gfobench.grasp/1 files to check.")],
) -> None:
    """Check grasp files against the gfobench.grasp/1 format.

    Prints `FILE: ok` on stdout for each valid file and, for each fault, one line
    `FILE: FIELD: RULE` on stderr (e.g. `bad.json: contacts[1].mu: must be > 0 (got -0.5)`);
    every fault of every file is listed. Exit code 0 when all files are valid, else 2.
    """
    from gfobench.problems import io

    faults = []
    for path in files:
        found = io.validate(path)
        if found:
            faults.extend(found)
        else:
            typer.echo(f"{io.printable(path)}: ok")
    if faults:
        refuse(faults)


def analyze(
    sources: Annotated[
        list[str], typer.Argument(help="Grasp files, or built-in instance names.")
    ],
    as_json: Annotated[
        bool, typer.Option("--json", help="Print one JSON object per line, one per grasp.")
    ] = False,
    direction: Annotated[
        str | None, typer.Option(
            "--direction", metavar="DX,DY,DZ[,MX,MY,MZ]",
            help="Also size the grasp: the largest load along this wrench direction "
                 "and the least largest normal and contact forces (docs/solvers.md, "
                 "\"Sizing a grasp\").")
    ] = None,
) -> None:
    """Analyze grasps: rank of G, hyperstatic, Proposition 1, force closure.

    Each SOURCE is a grasp file, or a built-in or family member name. Printed, as in the
    paper's §§2–3: the rank of G and dim ker G; when the grasp has a hand Jacobian J,
    whether it is hyperstatic (ker Jᵀ ∩ ker G ≠ {0}) and the dimension of the internal
    forces reachable by joint torques against dim ker G (Proposition 1: equal for a
    non-hyperstatic grasp); force closure (rank G = 6 and an internal force strictly inside
    every friction cone, force limits ignored).

    With --direction DX,DY,DZ[,MX,MY,MZ] (force [N], optional torque [N·m]) also: the
    largest load the grasp holds along that direction (its own wrench replaced by the
    load), and under its own wrench the least largest normal force, the least largest
    contact force and the least total normal force (JSON: the key "sizing").

    Human-readable lines (a blank line between grasps), or with --json one JSON object per
    line, one per grasp. Each source is judged on its own: a faulty file or an unknown name
    gives one line per fault on stderr (exit code 2 at the end), an analysis that cannot be
    computed one line `SOURCE: (analysis): REASON` (exit code 1); the others are analyzed.
    A malformed direction is refused with one line and exit code 2 before any grasp.
    """
    from gfobench.benchmarks import sizing
    from gfobench.problems.analysis import AnalysisError
    from gfobench.problems.analysis import analyze as run_analysis

    wanted = None
    if direction is not None:
        try:
            wanted = sizing.parse_direction(direction)
        except sizing.DirectionError as error:
            refuse([str(error)])
    bad_input = failed = False
    for k, source in enumerate(sources):
        grasp, faults = _grasp_from(source)
        if faults:
            echo_faults(faults)
            bad_input = True
            continue
        try:
            with quiet():
                result = run_analysis(grasp)
                sized = None if wanted is None else sizing.size(grasp, wanted)
        except AnalysisError as error:
            echo_faults([f"{source}: (analysis): {error}"])
            failed = True
            continue
        if as_json:
            out = result.to_dict()
            if sized is not None:
                out["sizing"] = sized.to_dict()
            typer.echo(json.dumps(out, allow_nan=False))
        else:
            lines = result.lines() + ([] if sized is None else sized.lines())
            typer.echo(("\n" if k else "") + "\n".join(lines))
    if bad_input:
        raise typer.Exit(2)
    if failed:
        raise typer.Exit(1)


def register(app: typer.Typer) -> None:
    """Add ``instances`` (with ``export``), ``validate`` and ``analyze`` to ``app``."""
    instances_app = typer.Typer(invoke_without_command=True)
    instances_app.callback(help=help_text(instances.__doc__))(instances)
    instances_app.command("export", help=help_text(export.__doc__))(export)
    app.add_typer(instances_app, name="instances")
    app.command("validate", help=help_text(validate.__doc__))(validate)
    app.command("analyze", help=help_text(analyze.__doc__))(analyze)
