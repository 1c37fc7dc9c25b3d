"""The stored tables of a run folder: written as CSV and Parquet from the journal, read
back (a broken form replaced by the other) as a :class:`Run`."""

from __future__ import annotations

import csv
import io
import os
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from .files import JOURNAL, StoreError, fresh_tmp, read_regular, read_run_json
from .frames import ADDED_COLUMNS, TABLES, frame
from .journal import Journal, checked_tables, parse_records


def write_tables(run_dir: Path) -> dict[str, pd.DataFrame]:
    """Write ``<table>.csv`` and ``<table>.parquet`` of every table from the journal, each
    to a temporary file renamed over the old one (never written through a symlink)."""
    run_dir = Path(run_dir)
    journal = Journal(run_dir / JOURNAL)
    out = checked_tables(journal.path, journal.records())
    for name, df in out.items():
        for path, write in ((run_dir / f"{name}.csv", df.to_csv),
                            (run_dir / f"{name}.parquet", df.to_parquet)):
            tmp = fresh_tmp(path)
            write(tmp, index=False)
            os.replace(tmp, path)
    return out


@dataclass(frozen=True)
class Run:
    """A stored run: its tables (each may be empty), ``run.json`` and the notes of reading
    it (a broken file another form of the same table stood in for)."""

    path: Path
    results: pd.DataFrame
    forces: pd.DataFrame
    truth: pd.DataFrame
    tracking: pd.DataFrame
    meta: dict
    references: pd.DataFrame
    notes: tuple[str, ...] = ()


def _csv_fault(path: Path, width: int) -> str | None:
    """Why ``path`` is not a whole CSV table of ``width`` columns (None: it is one): no
    final newline, or a record with another number of fields than the header."""
    with open(path, newline="", encoding="utf-8") as handle:
        text = handle.read()
    if text and not text.endswith("\n"):
        return "truncated (no final newline)"
    for number, fields in enumerate(csv.reader(io.StringIO(text)), 1):
        if len(fields) != width:
            return f"truncated or damaged (record {number} has {len(fields)} of {width} fields)"
    return None


def _read_form(path: Path, columns: dict[str, str]) -> pd.DataFrame:
    """One file of a table (Parquet or CSV), typed; a StoreError naming it when broken."""
    if not path.is_file():
        raise StoreError(f"{path}: not a regular file")
    try:
        if path.suffix == ".parquet":
            df = pd.read_parquet(path)
        else:
            header = pd.read_csv(path, nrows=0).columns
            fault = _csv_fault(path, len(header))
            if fault is not None:
                raise StoreError(f"{path}: {fault}")
            df = pd.read_csv(path, dtype={c: t for c, t in columns.items() if t == "string"},
                             keep_default_na=False, na_values=[""])
        for name in ADDED_COLUMNS & set(columns) - set(df.columns):
            df[name] = None
        missing = [c for c in columns if c not in df]
        if missing:
            raise StoreError(f"{path}: missing columns {', '.join(missing)}")
        return df[list(columns)].astype(columns)
    except StoreError:
        raise
    except Exception as error:  # pyarrow's and pandas' faults of a broken file, any kind
        raise StoreError(f"{path}: unreadable ({type(error).__name__}: {error})") from None


def read_table(run_dir: Path, name: str, required: bool = False,
               notes: list[str] | None = None) -> pd.DataFrame:
    """Table ``name`` of a run folder from Parquet, else (missing or broken) from CSV;
    empty when neither exists (a StoreError when ``required``, or when every file there
    is broken). A broken file another one stood in for is named in ``notes``."""
    columns = TABLES[name]
    forms = [Path(run_dir) / f"{name}.{kind}" for kind in ("parquet", "csv")]
    present = [path for path in forms if path.exists()]
    if not present:
        if required:
            raise StoreError(f"{forms[1]}: missing (not a run folder?)")
        return frame([], columns)
    broken: list[str] = []
    for path in present:
        try:
            df = _read_form(path, columns)
        except StoreError as error:
            broken.append(str(error))
            continue
        if notes is not None:
            notes.extend(f"{fault}; read {path.name} instead" for fault in broken)
        return df
    raise StoreError("; ".join(broken))


def _journal_rows(run_dir: Path) -> dict[str, int] | None:
    """Rows per table (``results``, ``truth``, ``references``) the journal holds; None
    without a readable journal."""
    path = Path(run_dir) / JOURNAL
    if not path.is_file():
        return None
    try:
        records = parse_records(path, read_regular(path))
    except StoreError:
        return None
    counts = {"results": 0, "truth": 0, "references": 0}
    for record in records:
        table = {"solve": "results", "truth": "truth", "reference": "references"}.get(
            record["kind"])
        if table is not None:
            counts[table] += len(record["rows"])
    return counts


def load_run(run_dir: Path) -> Run:
    """Read a run folder (``results`` is required). A table whose Parquet file is broken
    is read from its CSV (and the other way round), and the broken file is named in
    ``notes``; a table with fewer rows than the journal of a finished run is refused."""
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise StoreError(f"{run_dir}: no such run folder")
    meta = read_run_json(run_dir)
    notes: list[str] = []
    tables = {name: read_table(run_dir, name, required=name == "results", notes=notes)
              for name in TABLES}
    expected = _journal_rows(run_dir) if meta.get("finished") else None
    for name, rows in (expected or {}).items():
        if len(tables[name]) != rows:
            raise StoreError(f"{run_dir / name}.*: {len(tables[name])} rows, the journal "
                             f"holds {rows} (truncated?); rerun the same `gfobench run` "
                             "command to rewrite the tables")
    return Run(run_dir, tables["results"], tables["forces"], tables["truth"],
               tables["tracking"], meta, tables["references"], tuple(notes))
