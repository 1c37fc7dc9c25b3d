"""The results store of a run folder (``docs/runs.md`` is its contract).

``journal.jsonl`` is the source of truth: one JSON object per finished unit, appended,
flushed and fsynced (:mod:`.journal`). ``results``, ``forces``, ``truth``, ``tracking``
and ``references`` tables (CSV and Parquet) are built from it (:mod:`.frames`) and
written and read back by :mod:`.stored`; ``run.json`` holds provenance, and the folder is
locked while a run uses it (:mod:`.files`). This package is their one interface:
``store.load_run``, ``store.Journal``, ``store.RESULTS_COLUMNS`` …
"""

from __future__ import annotations

from .files import (
    JOURNAL,
    LOCK,
    PRE_RUN_FILES,
    RUN_JSON,
    RUN_JSON_KEYS,
    RUN_JSON_MAX_BYTES,
    RUN_SCHEMA,
    RunLock,
    StoreError,
    open_run_dir,
    read_run_json,
    run_json_faults,
    write_run_json,
)
from .frames import (
    ADDED_COLUMNS,
    FORCES_COLUMNS,
    LEGACY_FORCE_SCALE,
    MARGIN_FLOOR,
    REFERENCES_COLUMNS,
    RESULTS_COLUMNS,
    RESULTS_SCHEMA,
    TABLES,
    TRACKING_COLUMNS,
    finite_floats,
    finite_or_none,
    frame,
    json_safe,
    margin_floor,
    series_frame,
    tables,
    truth_label,
)
from .journal import (
    DAMAGED,
    KINDS,
    REPAIR_HINT,
    ROW_KEYS,
    UNIT_ROW_KEYS,
    Journal,
    checked_tables,
    parse_records,
    record_fault,
    table_fault,
)
from .stored import (
    Run,
    load_run,
    read_table,
    write_tables,
)

__all__ = [
    "ADDED_COLUMNS",
    "DAMAGED",
    "FORCES_COLUMNS",
    "JOURNAL",
    "Journal",
    "KINDS",
    "LEGACY_FORCE_SCALE",
    "LOCK",
    "MARGIN_FLOOR",
    "PRE_RUN_FILES",
    "REFERENCES_COLUMNS",
    "REPAIR_HINT",
    "RESULTS_COLUMNS",
    "RESULTS_SCHEMA",
    "ROW_KEYS",
    "RUN_JSON",
    "RUN_JSON_KEYS",
    "RUN_JSON_MAX_BYTES",
    "RUN_SCHEMA",
    "Run",
    "RunLock",
    "StoreError",
    "TABLES",
    "TRACKING_COLUMNS",
    "UNIT_ROW_KEYS",
    "checked_tables",
    "finite_floats",
    "finite_or_none",
    "frame",
    "json_safe",
    "load_run",
    "margin_floor",
    "open_run_dir",
    "parse_records",
    "read_run_json",
    "read_table",
    "record_fault",
    "run_json_faults",
    "series_frame",
    "table_fault",
    "tables",
    "truth_label",
    "write_run_json",
    "write_tables",
]
