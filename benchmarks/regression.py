"""The CI regression check: a run's verdicts and optima against a baseline, never timings.

Both sides are reduced to their verdicts (the first cold solve of each instance × solver ×
settings). A verdict *moved* when its ``status``, ``check_passed``,
``certificate_verified`` or ground-truth ``label`` differ, when its ``objective`` differs
by more than ``atol + rtol·|baseline|`` (or exists on one side only), or when a baseline
verdict is missing from the run. Verdicts only the run has are listed as new, not moved.
"""

from __future__ import annotations

import pandas as pd

from .metrics import verdicts

KEY = ["instance", "solver", "settings"]
#: the fields compared exactly
EXACT = ("status", "check_passed", "certificate_verified", "label")
MOVED_COLUMNS = [*KEY, "field", "baseline", "run"]


def _text(value) -> str:
    if value is None or value is pd.NA or (isinstance(value, float) and value != value):
        return "—"
    return f"{value:.10g}" if isinstance(value, float) else str(value)


def compare(run: pd.DataFrame, baseline: pd.DataFrame, rtol: float,
            atol: float) -> tuple[pd.DataFrame, pd.DataFrame]:
    """(moved, new): one row of ``moved`` per verdict × field that moved (columns
    :data:`MOVED_COLUMNS`, values as text); ``new`` the keys only the run has."""
    fields = [*EXACT, "objective"]
    a = verdicts(baseline)[[*KEY, *fields]].drop_duplicates(KEY)
    b = verdicts(run)[[*KEY, *fields]].drop_duplicates(KEY)
    both = a.merge(b, on=KEY, how="outer", suffixes=("_baseline", "_run"), indicator=True)
    moved = []
    for row in both.to_dict("records"):
        key = [row[k] for k in KEY]
        if row["_merge"] == "left_only":
            moved.append([*key, "verdict", "present", "missing"])
            continue
        if row["_merge"] == "right_only":
            continue
        for name in EXACT:
            old, new = row[f"{name}_baseline"], row[f"{name}_run"]
            if _text(old) != _text(new):
                moved.append([*key, name, _text(old), _text(new)])
        old, new = row["objective_baseline"], row["objective_run"]
        if pd.isna(old) != pd.isna(new) or (
                not pd.isna(old) and abs(new - old) > atol + rtol * abs(old)):
            moved.append([*key, "objective", _text(old), _text(new)])
    new_keys = both.loc[both["_merge"] == "right_only", KEY].reset_index(drop=True)
    return pd.DataFrame(moved, columns=MOVED_COLUMNS), new_keys


def table_lines(df: pd.DataFrame) -> list[str]:
    """A plain-text table (header, rule, rows), columns padded to their widths."""
    cells = [list(df.columns)] + [[_text(v) for v in row] for row in df.itertuples(index=False)]
    widths = [max(len(str(r[i])) for r in cells) for i in range(len(df.columns))]
    lines = ["  ".join(str(c).ljust(w) for c, w in zip(r, widths, strict=True)).rstrip()
             for r in cells]
    return [lines[0], "  ".join("-" * w for w in widths), *lines[1:]]
