"""The journal of a run, ``journal.jsonl``: one JSON object per finished unit, appended
durably; its records checked line by line, a torn last line dropped, damaged lines
moved aside under ``run --repair``."""

from __future__ import annotations

import json
import os
import stat
import threading
from pathlib import Path

import pandas as pd

from .files import StoreError, fresh_tmp, open_regular, read_regular
from .frames import tables

#: the file the damaged journal lines go to under ``run --repair``
DAMAGED = "journal.damaged"
#: the kinds of journal records
KINDS = ("solve", "truth", "tracking", "reference")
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
        return read_regular(self.path) if os.path.lexists(self.path) else b""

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
            fd = open_regular(self.path, os.O_RDWR)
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
        fd = open_regular(damaged, os.O_WRONLY | os.O_CREAT | os.O_APPEND)
        with os.fdopen(fd, "ab") as handle:
            handle.writelines(line if line.endswith(b"\n") else line + b"\n" for line in bad)
            handle.flush()
            os.fsync(handle.fileno())
        tmp = fresh_tmp(self.path)
        fd = open_regular(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL)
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
            fd = open_regular(self.path, os.O_WRONLY | os.O_CREAT | os.O_APPEND)
            with os.fdopen(fd, "ab") as handle:
                handle.write(line.encode("utf-8"))
                handle.flush()
                os.fsync(handle.fileno())
