"""The run: suite, date, commit, machine, parallelism, solves and settings;
``run.json`` in full, package and backend versions, the pairs not run."""

from __future__ import annotations

import pandas as pd

from gfobench.report import Highlight, Highlights, Table

from .base import Body, RunTables


def _flatten(prefix: str, value, rows: list[tuple[str, str]]) -> None:
    if isinstance(value, dict):
        for key in value:
            _flatten(f"{prefix}.{key}" if prefix else str(key), value[key], rows)
    elif isinstance(value, list):
        rows.append((prefix, ", ".join(
            "/".join(map(str, v)) if isinstance(v, list) else str(v) for v in value
        )))
    else:
        rows.append((prefix, "" if value is None else str(value)))


def _run_facts(info: dict, results: pd.DataFrame) -> list[Highlight]:
    env = info.get("environment", {}) or {}
    executor = info.get("executor", {}) or {}
    parallel = int(results["parallel"].max()) if len(results) else 1
    workers = executor.get("workers") or parallel
    timings = (f"timings taken {parallel} units at a time" if parallel > 1
               else "timings taken one unit at a time")
    settings = sorted(results["settings"].unique()) if len(results) else []
    return [
        Highlight("suite", str(info.get("suite", "—")), str(info.get("run_id", ""))),
        Highlight("date", str(info.get("started", "—"))[:10],
                  f"started {info.get('started', '—')}"),
        Highlight("commit", str(env.get("git_commit") or "unknown")[:8],
                  ("with local changes; " if env.get("git_dirty") else "")
                  + f"Python {env.get('python', '—')}"),
        Highlight("machine", f"{env.get('cores', '—')} cores", str(env.get("cpu", "—"))),
        Highlight("parallelism", f"{workers} × {executor.get('kind', '—')}", timings),
        Highlight("solves", f"{len(results)}",
                  f"{results['instance'].nunique()} instances × "
                  f"{results['solver'].nunique()} solvers; settings "
                  + (", ".join(settings) or "—")),
    ]


def body(run: RunTables) -> Body:
    """The run, from its run.json and results: date, commit, machine, package versions,
    accuracy settings, parallelism."""
    meta, results = run.meta, run.results
    rows: list[tuple[str, str]] = []
    info = {k: v for k, v in meta.items() if k not in ("solvers", "unsupported")}
    env = dict(info.pop("environment", {}) or {})
    packages = env.pop("packages", {}) or {}
    _flatten("", info, rows)
    _flatten("environment", env, rows)
    facts = pd.DataFrame(rows, columns=["field", "value"])
    versions = pd.DataFrame(
        sorted((str(k), "" if v is None else str(v)) for k, v in packages.items()),
        columns=["package", "version"],
    )
    solvers = pd.DataFrame(
        sorted((str(k), "" if v is None else str(v))
               for k, v in (meta.get("solvers") or {}).items()),
        columns=["solver", "backend_version"],
    )
    unsupported = pd.DataFrame(
        [list(map(str, pair))[:2] for pair in meta.get("unsupported") or []],
        columns=["instance", "solver"],
    )
    return Body(
        (
            Highlights(tuple(_run_facts(meta, results))),
            Table("run", "Provenance", facts, "run.json, flattened.", folded=True),
            Table("packages", "Package versions", versions, folded=True),
            Table("solvers", "Solvers and backend versions", solvers, folded=True),
            Table("unsupported", "Not run: contact models a solver does not support",
                  unsupported, "Listed, never counted as failures.",
                  empty="Every solver supports every instance of this run.", folded=True),
        ),
    )

