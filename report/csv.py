"""One CSV per table of a report: ``<key>.csv``, full precision, headers even when empty."""

from __future__ import annotations

from pathlib import Path

from .content import Report


def write_csvs(report: Report, out: Path) -> list[Path]:
    """Write every table of ``report`` into the folder ``out``; return the paths, in order.

    Raises
    ------
    ValueError : two tables share a key (their CSVs would overwrite each other).
    """
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    seen: set[str] = set()
    for table in report.tables():
        if table.key in seen:
            raise ValueError(f"two tables have the key {table.key!r}")
        seen.add(table.key)
        path = out / f"{table.key}.csv"
        table.frame.to_csv(path, index=False, lineterminator="\n")
        paths.append(path)
    return paths
