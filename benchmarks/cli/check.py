"""The ``check`` and ``baseline`` commands (``docs/runs.md``, "CI"): a run's verdicts and
optima against a baseline's by outcome class (:mod:`gfobench.benchmarks.regression`), and
a baseline made from a run with the fragility of every verdict
(:mod:`gfobench.benchmarks.fragility`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from gfobench.problems.fault_text import cannot_write

from .common import help_text, refuse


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
    Exit 0 otherwise, 2 when a folder or file cannot be read (a baseline without
    fragility.csv too: make one with `gfobench baseline`).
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
    fragile_count = int(fragile["fragile"].sum())
    if len(failing):
        count = len(failing.drop_duplicates(regression.KEY))
        what = "moved" if strict else "regressed"
        typer.echo(f"FAIL: {count} verdicts {what} against {baseline}"
                   f"{' (strict: every move fails)' if strict else ''}")
        raise typer.Exit(1)
    typer.echo(f"ok: {run_dir} holds every verdict of {baseline} ({total} verdicts, "
               f"{fragile_count} fragile; {summary})")


def _user_grasps(run) -> dict:
    """The run's user instances, read back from their files (name → grasp,
    :func:`gfobench.benchmarks.datasets.run_instances`); refuses a file that is gone or
    changed, and a user instance of the results that ``run.json`` records no file of."""
    from ..datasets import USER_FAMILY, run_instances

    recorded = run.meta.get("user_files") or []
    users, faults = run_instances(recorded)
    names = set(run.results.loc[run.results["family"] == USER_FAMILY, "instance"])
    faults += [f"{run.path / 'run.json'}: user_files: no file of user instance {name!r}"
               for name in sorted(names - {entry["name"] for entry in recorded})]
    if faults:
        refuse(faults)
    return users


def _write_baseline(run_dir: Path, out: Path, table) -> None:
    """Copy the run's results, references and run.json into ``out`` and write the
    fragility ``table`` there (OSError when ``out`` cannot be written)."""
    import shutil

    for name in ("results.csv", "references.csv", "run.json"):
        if (run_dir / name).exists():
            shutil.copy(run_dir / name, out / name)
    table.to_csv(out / "fragility.csv", index=False)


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
    from .. import fragility, store

    if variants < fragility.VARIANTS:
        refuse([f"--variants: {variants} is below the least {fragility.VARIANTS}"])
    try:
        run_data = store.load_run(run_dir)
    except store.StoreError as error:
        refuse([str(error)])
    if out.resolve() == Path(run_dir).resolve():
        refuse([f"--out: {out} is the run folder itself"])
    users = _user_grasps(run_data)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        refuse([cannot_write(out, "the baseline", error)])

    def progress(done: int, total: int) -> None:
        if done == total or done % 25 == 0:
            typer.echo(f"fragility: {done} of {total} verdicts", err=True)

    table = fragility.fragility(run_data.results, variants, seed, progress, users)
    try:
        _write_baseline(Path(run_dir), out, table)
    except OSError as error:
        refuse([cannot_write(out, "the baseline", error)])
    fragile = table[table["fragile"]]
    typer.echo(f"baseline {out}: {len(table)} verdicts, {len(fragile)} fragile "
               f"({variants} relabelings each)")
    for row in fragile.itertuples(index=False):
        typer.echo(f"  {row.instance}  {row.solver}  {row.settings}: {row.outcomes} "
                   f"({row.reason})")


def register(app: typer.Typer) -> None:
    """Add ``check`` and ``baseline`` to the command line."""
    app.command("check", help=help_text(check.__doc__))(check)
    app.command("baseline", help=help_text(baseline.__doc__))(baseline)
