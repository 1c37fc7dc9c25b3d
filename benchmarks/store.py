"""The results store of a run folder (``docs/runs.md`` is its contract).

``journal.jsonl`` is the source of truth: one JSON object per finished unit, appended,
flushed and fsynced. ``results``, ``forces``, ``truth`` and ``tracking`` tables (CSV and
Parquet) are written from it by :func:`write_tables`; ``run.json`` holds provenance.
"""

from __future__ import annotations

import contextlib
import csv
import errno
import io
import json
import math
import os
import stat
import threading
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

JOURNAL = "journal.jsonl"
RUN_JSON = "run.json"
RUN_SCHEMA = "gfobench.run/1"
#: version of the table columns below; bumped on any change
RESULTS_SCHEMA = 1

#: results (and truth) columns → pandas dtype
RESULTS_COLUMNS: dict[str, str] = {
    "run_id": "string", "unit": "string", "instance": "string", "instance_hash": "string",
    "family": "string", "base": "string", "n_contacts": "Int64", "models": "string",
    "sections": "string", "label": "string", "label_source": "string",
    "truth_objective": "Float64", "ratio": "Float64", "solver": "string",
    "formulation": "string", "backend": "string", "options": "string", "settings": "string",
    "repeat": "Int64",
    "warm": "boolean", "status": "string", "objective": "Float64", "iterations": "Float64",
    "setup_time_s": "Float64", "solve_time_s": "Float64", "time_limit_s": "Float64",
    "barrier_cost": "Float64", "min_margin": "Float64", "equilibrium_residual": "Float64",
    "check_passed": "boolean", "certificate_given": "boolean",
    "certificate_verified": "boolean", "message": "string", "worker": "string",
    "parallel": "Int64",
}
FORCES_COLUMNS: dict[str, str] = {
    "unit": "string", "instance": "string", "solver": "string", "settings": "string",
    "repeat": "Int64", "contact": "Int64", "component": "Int64", "value": "Float64",
}
TRACKING_COLUMNS: dict[str, str] = {
    "unit": "string", "instance": "string", "profile": "string", "dt": "Float64",
    "law": "string", "time": "Float64",
    **{f"wrench_{k}": "Float64" for k in range(6)},
    "contact": "Int64", "normal_force": "Float64", "force_norm": "Float64",
    "squeeze": "Float64", "exact_normal_force": "Float64", "exact_force_norm": "Float64",
    "exact_squeeze": "Float64", "grad_norm": "Float64", "update_time_s": "Float64",
    "zeta": "Float64",
}
#: columns a table written before they existed lacks; read as missing values
ADDED_COLUMNS = frozenset({"options"})
#: the certified references (gfobench.benchmarks.references): one row per instance ×
#: formulation; ``forces`` is the reference's contact forces as JSON, ``bound`` its proven
#: relative gap
REFERENCES_COLUMNS: dict[str, str] = {
    "run_id": "string", "unit": "string", "instance": "string", "instance_hash": "string",
    "formulation": "string", "status": "string", "objective": "Float64", "bound": "Float64",
    "method_gap": "Float64", "methods": "string", "equilibrium_residual": "Float64",
    "reason": "string", "forces": "string",
}
TABLES = {"results": RESULTS_COLUMNS, "forces": FORCES_COLUMNS, "truth": RESULTS_COLUMNS,
          "tracking": TRACKING_COLUMNS, "references": REFERENCES_COLUMNS}
#: |s*| at or below which the truth solve calls an instance borderline [N]
BORDERLINE_MARGIN = 1e-6


class StoreError(ValueError):
    """A run folder that cannot be read; the message is one line naming file and fault."""


def finite_or_none(value):
    """``value`` as a float, or None when it is None, NaN or infinite (JSON-safe)."""
    if value is None:
        return None
    value = float(value)
    return value if math.isfinite(value) else None


def finite_floats(values) -> list:
    """``values`` flattened (C order) to a list of floats, None for NaN and ±inf."""
    return [finite_or_none(v) for v in np.asarray(values, dtype=float).ravel().tolist()]


def json_safe(value):
    """``value`` made JSON-safe: dicts and sequences element by element, numpy scalars as
    Python numbers, NaN and ±inf as None (JSON has neither), anything else as its str."""
    if isinstance(value, dict):
        return {str(k): json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple | np.ndarray):
        return [json_safe(v) for v in value]
    if value is None or isinstance(value, bool | str):
        return value
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, int | np.integer):
        return int(value)
    if isinstance(value, float | np.floating):
        return finite_or_none(value)
    return str(value)


def series_frame(unit: str, series: dict) -> pd.DataFrame:
    """The long-form ``tracking`` rows (one per sample and contact) of a tracking unit's
    journal ``series`` (``docs/runs.md``). Older journals hold the long-form columns
    themselves (no ``samples`` key); they are read as they are."""
    if "samples" not in series:
        return pd.DataFrame(series)
    n = int(series["contacts"])
    samples = len(series["samples"]["time"])
    columns = {name: np.repeat(np.array(v, dtype=float), n)
               for name, v in series["samples"].items()}
    columns |= {name: np.array(v, dtype=float) for name, v in series["per_contact"].items()}
    columns["contact"] = np.tile(np.arange(n), samples)
    constants = {name: series[name] for name in ("instance", "profile", "dt", "law")}
    return pd.DataFrame(columns).assign(unit=unit, **constants)


#: the file the damaged journal lines go to under ``run --repair``
DAMAGED = "journal.damaged"
#: the kinds of journal records
KINDS = ("solve", "truth", "tracking", "reference")
#: the largest ``run.json`` read [bytes] (a real one is a few kB)
RUN_JSON_MAX_BYTES = 1 << 20
#: the lock file of a run folder (holds the pid of the ``gfobench run`` using it)
LOCK = "run.lock"
#: what a run folder may hold before it has a ``run.json`` (a run that stopped at once)
PRE_RUN_FILES = frozenset({LOCK, RUN_JSON + ".tmp"})
#: what a refusal of a damaged journal line suggests
REPAIR_HINT = ("rerun the same `gfobench run` command with --repair to move the damaged "
               "lines to " + DAMAGED + " and resume")


#: the string columns every row of a journal record must hold, by the record's kind
ROW_KEYS = {"reference": ("instance", "formulation", "status")}
#: those of every other kind
UNIT_ROW_KEYS = ("instance", "solver", "settings", "status")


def record_fault(line: bytes) -> str | None:
    """Why one journal line is not a unit record (None: it is one).

    A record is a JSON object (UTF-8) with a string ``unit``, a ``kind`` of :data:`KINDS`
    and ``rows`` a list of objects."""
    try:
        record = json.loads(line.decode("utf-8"))
    except UnicodeDecodeError:
        return "not UTF-8"
    except ValueError as error:
        return f"not JSON ({error})"
    if not isinstance(record, dict):
        return f"not a JSON object (a {type(record).__name__})"
    if not isinstance(record.get("unit"), str):
        return "unit: missing or not a string"
    if record.get("kind") not in KINDS:
        return f"kind: must be one of {', '.join(KINDS)}"
    rows = record.get("rows")
    if not isinstance(rows, list) or not all(isinstance(row, dict) for row in rows):
        return "rows: must be a list of objects"
    keys = ROW_KEYS.get(record["kind"], UNIT_ROW_KEYS)
    for number, row in enumerate(rows, 1):
        missing = [key for key in keys if not isinstance(row.get(key), str)]
        if missing:
            return f"rows: row {number}: {missing[0]}: missing or not a string"
    if record["kind"] == "tracking" and not isinstance(record.get("series"), dict | None):
        return "series: must be an object or null"
    return None


def _open_regular(path: Path, flags: int) -> int:
    """``os.open`` of a regular file that is not a symbolic link (a StoreError else; a FIFO
    is opened without blocking, then refused)."""
    try:
        fd = os.open(path, flags | os.O_NOFOLLOW | os.O_NONBLOCK | os.O_CLOEXEC, 0o644)
    except OSError as error:
        if error.errno == errno.ELOOP:
            raise StoreError(f"{path}: a symbolic link; a run folder's files are never "
                             "followed") from None
        raise StoreError(f"{path}: cannot open ({error.strerror})") from None
    if not stat.S_ISREG(os.fstat(fd).st_mode):
        os.close(fd)
        raise StoreError(f"{path}: not a regular file")
    return fd


def checked_tables(path: Path, records: list[dict]) -> dict[str, pd.DataFrame]:
    """:func:`tables` of the journal ``path``'s records; a StoreError naming the first
    line whose record does not make table rows (a value of the wrong type…)."""
    try:
        return tables(records)
    except (KeyError, TypeError, ValueError) as error:
        for number, record in enumerate(records, 1):
            fault = table_fault(record)
            if fault is not None:
                raise StoreError(f"{path}: line {number}: does not make table rows "
                                 f"({fault}); {REPAIR_HINT}") from None
        raise StoreError(f"{path}: its records do not make tables together "
                         f"({type(error).__name__}: {error})") from None


def table_fault(record: dict) -> str | None:
    """Why a well-formed record does not make table rows (a value of the wrong type…);
    None when it does."""
    try:
        tables([record])
    except (KeyError, TypeError, ValueError) as error:
        return f"{type(error).__name__}: {error}"
    return None


def _read_regular(path: Path) -> bytes:
    """The bytes of a regular file, not through a symbolic link (a StoreError else)."""
    fd = _open_regular(path, os.O_RDONLY)
    with os.fdopen(fd, "rb") as handle:
        return handle.read()


def parse_records(path: Path, data: bytes, hint: str = "") -> list[dict]:
    """The records of journal bytes ``data``; a damaged line is a StoreError naming its
    number (and ``hint``, the way out)."""
    out = []
    for number, line in enumerate(data.splitlines(), 1):
        fault = record_fault(line)
        if fault is not None:
            raise StoreError(f"{path}: line {number}: {fault}" + (f"; {hint}" if hint else ""))
        out.append(json.loads(line))
    return out


class Journal:
    """The append-only journal of a run: one JSON object per finished unit.

    Opening drops a torn last line (an interrupted write: no final newline, or not JSON)
    by truncating it away; with ``repair`` it also moves every other damaged line to
    :data:`DAMAGED` (appended) and rewrites the journal without them. The journal is never
    reached through a symbolic link. :meth:`append` is thread-safe and durable (flushed
    and fsynced before it returns).
    """

    def __init__(self, path: Path, repair: bool = False):
        self.path = Path(path)
        self._lock = threading.Lock()
        self._check_path()
        self.dropped = self._drop_torn()
        self.moved = self._repair() if repair else 0

    def _check_path(self) -> None:
        try:
            mode = self.path.lstat().st_mode
        except FileNotFoundError:
            return
        except OSError as error:
            raise StoreError(f"{self.path}: cannot read ({error.strerror})") from None
        if stat.S_ISLNK(mode):
            raise StoreError(f"{self.path}: a symbolic link; a run folder's files are never "
                             "followed")
        if not stat.S_ISREG(mode):
            raise StoreError(f"{self.path}: not a regular file")

    def _read(self) -> bytes:
        return _read_regular(self.path) if os.path.lexists(self.path) else b""

    def _drop_torn(self) -> int:
        """Truncate an incomplete or unparsable last line; the number of bytes dropped."""
        data = self._read()
        end = len(data)
        if data and not data.endswith(b"\n"):
            end = data.rfind(b"\n") + 1
        elif data:
            last = data.rstrip(b"\n").rfind(b"\n") + 1
            try:
                json.loads(data[last:end])
            except ValueError:
                end = last
        if end < len(data):
            fd = _open_regular(self.path, os.O_RDWR)
            try:
                os.ftruncate(fd, end)
                os.fsync(fd)
            finally:
                os.close(fd)
        return len(data) - end

    def _repair(self) -> int:
        """Move the damaged lines to :data:`DAMAGED`; the number of lines moved."""
        lines = self._read().splitlines(keepends=True)
        bad = [line for line in lines if record_fault(line) is not None
               or table_fault(json.loads(line)) is not None]
        if not bad:
            return 0
        damaged_lines = set(bad)
        damaged = self.path.with_name(DAMAGED)
        fd = _open_regular(damaged, os.O_WRONLY | os.O_CREAT | os.O_APPEND)
        with os.fdopen(fd, "ab") as handle:
            handle.writelines(line if line.endswith(b"\n") else line + b"\n" for line in bad)
            handle.flush()
            os.fsync(handle.fileno())
        tmp = _fresh_tmp(self.path)
        fd = _open_regular(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL)
        with os.fdopen(fd, "wb") as handle:
            handle.writelines(line for line in lines if line not in damaged_lines)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, self.path)
        return len(bad)

    def records(self) -> list[dict]:
        """Every record, in order; a damaged line is a StoreError naming its number."""
        return parse_records(self.path, self._read(), REPAIR_HINT)

    def checked_records(self) -> list[dict]:
        """:meth:`records`, each also checked to make table rows (a StoreError naming the
        first line that does not)."""
        records = self.records()
        checked_tables(self.path, records)
        return records

    def keys(self) -> set[str]:
        """The keys of the finished units."""
        return {record["unit"] for record in self.records()}

    def append(self, record: dict) -> None:
        """Append one unit's record durably."""
        line = json.dumps(record, separators=(",", ":"), allow_nan=False) + "\n"
        with self._lock:
            fd = _open_regular(self.path, os.O_WRONLY | os.O_CREAT | os.O_APPEND)
            with os.fdopen(fd, "ab") as handle:
                handle.write(line.encode("utf-8"))
                handle.flush()
                os.fsync(handle.fileno())


def frame(rows: Iterable[dict] | pd.DataFrame, columns: dict[str, str]) -> pd.DataFrame:
    """A DataFrame with exactly ``columns`` (missing ones empty), typed; empty strings are
    missing values (as they read back from CSV)."""
    df = rows.copy() if isinstance(rows, pd.DataFrame) else pd.DataFrame(list(rows))
    for name in columns:
        if name not in df:
            df[name] = None
    df = df[list(columns)].astype(columns)
    for name, dtype in columns.items():
        if dtype == "string":
            df[name] = df[name].mask(df[name] == "")
    return df


def truth_label(row: dict) -> str:
    """The ground-truth label a truth solve's row gives (``docs/runs.md``)."""
    s = row.get("objective")
    if s is not None and abs(s) <= BORDERLINE_MARGIN:
        return "borderline"
    if row["status"] == "optimal" and row.get("check_passed"):
        return "feasible"
    if row["status"] == "infeasible" and row.get("certificate_verified"):
        return "infeasible"
    return ""


def tables(records: list[dict]) -> dict[str, pd.DataFrame]:
    """The run's tables from its journal records (labels from the truth units)."""
    truth_rows = [row for r in records if r["kind"] == "truth" for row in r["rows"]]
    truth = {row["instance"]: row for row in truth_rows}
    results, forces, series = [], [], []
    references = [{"status": "uncertain", **row,
                   **({"reason": row.get("message", "")} if "reason" not in row else {})}
                  for r in records if r["kind"] == "reference" for row in r["rows"]]
    for record in records:
        if record["kind"] == "solve":
            for row in record["rows"]:
                if row["instance"] in truth:
                    known = truth[row["instance"]]
                    row = {**row, "label": truth_label(known), "label_source": known["solver"],
                           "truth_objective": known["objective"]}
                results.append(row)
            first = record["rows"][0] if record["rows"] else None
            for contact, values in enumerate(record.get("forces") or []):
                forces.extend(
                    {"unit": record["unit"], "instance": first["instance"],
                     "solver": first["solver"], "settings": first["settings"], "repeat": 0,
                     "contact": contact, "component": component, "value": value}
                    for component, value in enumerate(values)
                )
        elif record["kind"] == "tracking" and record["series"] is not None:
            series.append(series_frame(record["unit"], record["series"]))
    for row in truth_rows:
        row.update(label=truth_label(row), label_source=row["solver"],
                   truth_objective=row["objective"])
    out = {"results": frame(results, RESULTS_COLUMNS), "forces": frame(forces, FORCES_COLUMNS),
           "truth": frame(truth_rows, RESULTS_COLUMNS),
           "references": frame(references, REFERENCES_COLUMNS)}
    tracking = pd.concat(series, ignore_index=True) if series else pd.DataFrame()
    out["tracking"] = frame(tracking, TRACKING_COLUMNS)
    return out


def _fresh_tmp(path: Path) -> Path:
    """``path``'s temporary name, with whatever was there (a symbolic link too) removed."""
    tmp = path.with_name(path.name + ".tmp")
    with contextlib.suppress(FileNotFoundError):
        tmp.unlink()
    return tmp


def write_tables(run_dir: Path) -> dict[str, pd.DataFrame]:
    """Write ``<table>.csv`` and ``<table>.parquet`` of every table from the journal, each
    to a temporary file renamed over the old one (never written through a symlink)."""
    run_dir = Path(run_dir)
    journal = Journal(run_dir / JOURNAL)
    out = checked_tables(journal.path, journal.records())
    for name, df in out.items():
        for path, write in ((run_dir / f"{name}.csv", df.to_csv),
                            (run_dir / f"{name}.parquet", df.to_parquet)):
            tmp = _fresh_tmp(path)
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
        records = parse_records(path, _read_regular(path))
    except StoreError:
        return None
    counts = {"results": 0, "truth": 0, "references": 0}
    for record in records:
        table = {"solve": "results", "truth": "truth", "reference": "references"}.get(
            record["kind"])
        if table is not None:
            counts[table] += len(record["rows"])
    return counts


#: run.json keys → (the types allowed, required)
RUN_JSON_KEYS: dict[str, tuple[tuple[type, ...], bool]] = {
    "schema": ((str,), True), "run_id": ((str,), True), "suite": ((str,), True),
    "options": ((dict,), True), "results_schema": ((int,), False),
    "solvers": ((dict,), False), "unsupported": ((list,), False), "units": ((int,), False),
    "time_limit_s": ((int, float), False), "settings": ((list,), False),
    "repeats": ((list,), False), "executor": ((dict,), False),
    "parallel_timings": ((bool,), False), "started": ((str, type(None)), False),
    "finished": ((str, type(None)), False), "wall_time_s": ((int, float), False),
    "environment": ((dict,), False),
}


def run_json_faults(data) -> list[str]:
    """Why ``data`` is not a ``run.json`` of :data:`RUN_SCHEMA` (empty: it is one)."""
    if not isinstance(data, dict):
        return [f"must be a JSON object, not a {type(data).__name__}"]
    faults = []
    for key, (types, required) in RUN_JSON_KEYS.items():
        if key not in data:
            if required:
                faults.append(f"{key}: missing")
            continue
        value = data[key]
        if not isinstance(value, types) or (isinstance(value, bool) and bool not in types):
            faults.append(f"{key}: must be {' or '.join(_TYPE_NAMES[t] for t in types)}")
    if isinstance(data.get("schema"), str) and data["schema"] != RUN_SCHEMA:
        faults.append(f"schema: {data['schema']!r} is not {RUN_SCHEMA!r}")
    return faults


_TYPE_NAMES = {str: "a string", dict: "an object", int: "an integer", float: "a number",
               list: "an array", bool: "true or false", type(None): "null"}


def read_run_json(run_dir: Path) -> dict:
    """``run.json`` of a run folder ({} when absent), checked against its schema (a
    StoreError naming the first fault when unreadable or off the schema)."""
    path = Path(run_dir) / RUN_JSON
    if not os.path.lexists(path):
        return {}
    try:
        fd = _open_regular(path, os.O_RDONLY)
        with os.fdopen(fd, "rb") as handle:
            raw = handle.read(RUN_JSON_MAX_BYTES + 1)
        if len(raw) > RUN_JSON_MAX_BYTES:
            raise StoreError(f"{path}: larger than {RUN_JSON_MAX_BYTES} bytes")
        data = json.loads(raw.decode("utf-8"))
    except StoreError:
        raise
    except (OSError, ValueError) as error:
        raise StoreError(f"{path}: unreadable ({error})") from None
    faults = run_json_faults(data)
    if faults:
        raise StoreError(f"{path}: {faults[0]} (not a {RUN_SCHEMA} file)")
    return data


def write_run_json(run_dir: Path, data: dict) -> None:
    """Write ``run.json`` atomically (a temporary file, then a rename); no NaN or ±inf."""
    path = Path(run_dir) / RUN_JSON
    text = json.dumps(data, indent=1, sort_keys=False, allow_nan=False) + "\n"
    tmp = _fresh_tmp(path)
    with os.fdopen(_open_regular(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL), "wb") as handle:
        handle.write(text.encode("utf-8"))
    os.replace(tmp, path)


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


def _fault(error: OSError) -> str:
    return error.strerror or type(error).__name__


class RunLock:
    """An exclusive lock on a run folder: ``fcntl.flock`` on its :data:`LOCK` file, which
    holds the pid of the holder. Released when the holder exits, however it exits (the
    kernel drops the lock with the file descriptor); the file itself stays."""

    def __init__(self, run_dir: Path, created: bool = False):
        self.path = Path(run_dir) / LOCK
        self.created = created
        self._fd: int | None = None

    def acquire(self) -> None:
        """Take the lock, or a StoreError naming the pid of the process that holds it."""
        import fcntl

        fd = _open_regular(self.path, os.O_RDWR | os.O_CREAT)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as error:
            holder = os.read(fd, 32).decode("ascii", "replace").strip() or "unknown"
            os.close(fd)
            if error.errno in (errno.EWOULDBLOCK, errno.EAGAIN):
                raise StoreError(f"{self.path.parent}: in use by another gfobench run (pid "
                                 f"{holder}); wait for it to end or choose another --out"
                                 ) from None
            raise StoreError(f"{self.path}: cannot lock ({_fault(error)})") from None
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode("ascii"))
        os.fsync(fd)
        self._fd = fd

    def release(self) -> None:
        """Drop the lock; a folder this run created and left without a ``run.json`` (the
        run was refused before it began) is removed again."""
        if self._fd is None:
            return
        folder = self.path.parent
        if self.created and set(os.listdir(folder)) <= PRE_RUN_FILES:
            for name in PRE_RUN_FILES:
                with contextlib.suppress(FileNotFoundError):
                    (folder / name).unlink()
            with contextlib.suppress(OSError):
                folder.rmdir()
        os.close(self._fd)
        self._fd = None

    def __enter__(self) -> RunLock:
        self.acquire()
        return self

    def __exit__(self, *exc) -> None:
        self.release()


def open_run_dir(run_dir: Path) -> RunLock:
    """Make ``run_dir`` (``--out``) ready for a run and lock it: created when missing; an
    existing folder must be a run (hold ``run.json``) or empty. The lock is held on
    return; a StoreError (one line) names why the folder cannot be used."""
    run_dir = Path(run_dir)
    try:
        created = not os.path.lexists(run_dir)
        if not created and not run_dir.is_dir():
            raise StoreError(f"--out {run_dir}: exists and is not a folder")
        run_dir.mkdir(parents=True, exist_ok=True)
        if not os.path.lexists(run_dir / RUN_JSON):
            others = sorted(set(os.listdir(run_dir)) - PRE_RUN_FILES)
            if others:
                raise StoreError(f"--out {run_dir}: an existing folder that is not a "
                                 f"gfobench run (no {RUN_JSON}; it holds {others[0]!r}); "
                                 "choose another --out")
    except OSError as error:
        raise StoreError(f"--out {run_dir}: cannot use it as a run folder "
                         f"({_fault(error)})") from None
    lock = RunLock(run_dir, created)
    lock.acquire()
    return lock
