"""The CI regression check: a run's verdicts against a baseline's, by class, never timings.

Both sides are reduced to their verdicts (the first cold solve of each instance × solver ×
settings), matched by instance name, and each verdict to an *outcome* (:func:`outcome`):

======================  ====  ==================================================
outcome                 rank  meaning
======================  ====  ==================================================
``optimal``             3     optimal, forces pass the checker, not on an instance
                              labelled infeasible
``infeasible-verified`` 3     infeasible with a certificate the checker verified
``infeasible``          2     infeasible, no verified certificate, instance
                              labelled infeasible
``failed``/``timeout``  1     no claim (any other status too)
``wrong``               0     a claim that is false or unproven (optimal forces
                              the checker rejects, optimal on an infeasible
                              instance, infeasible on a feasible one or unproven)
======================  ====  ==================================================

A *regression* is a move to a lower rank, a change between different outcomes of the same
rank (``optimal`` ↔ ``infeasible-verified``), an objective leaving its tolerance around
the reference (``agrees`` true → false when both runs have references; without them, the
run's objective farther than the settings' tolerance from the baseline's), or a missing
verdict. Moves to a higher rank and objectives entering their tolerance are improvements:
listed, never failing; so is an objective that moved from the baseline's where only the
run has a reference and agrees with it (a reference the baseline's judge could not certify,
e.g. one certified since).

A baseline verdict is *fragile* (``fragility.csv`` of the baseline folder, written by
``gfobench baseline``; :mod:`gfobench.benchmarks.fragility`) when relabelings that change only
rounding change its outcome or objective, when its raw status is an "almost" one, or when it
used more than a third of its time limit. A fragile verdict may move to any outcome (and any
objective) observed under its relabelings without failing; the table says so. ``strict``
makes every move fail. Instances whose content hash differs from the baseline's are
different problems: their moves are reported apart and fail only when ``strict``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from .metrics import objective_tol, relative_gap, verdicts

KEY = ["instance", "solver", "settings"]
#: outcome → rank (higher is better)
RANK = {"optimal": 3, "infeasible-verified": 3, "infeasible": 2, "failed": 1, "timeout": 1,
        "wrong": 0}
MOVED_COLUMNS = [*KEY, "field", "baseline", "run", "kind"]
#: the kinds of move that fail without ``strict``
FAILING = ("regression",)


def _text(value) -> str:
    if value is None or value is pd.NA or (isinstance(value, float) and value != value):
        return "—"
    return f"{value:.10g}" if isinstance(value, float) else str(value)


def outcome(status: str, check_passed, certificate_verified, label) -> str:
    """The outcome class of one verdict (see the module docstring)."""
    passed = bool(check_passed) if not pd.isna(check_passed) else False
    verified = bool(certificate_verified) if not pd.isna(certificate_verified) else False
    label = "" if pd.isna(label) else str(label)
    if status == "optimal":
        return "optimal" if passed and label != "infeasible" else "wrong"
    if status == "infeasible":
        if verified:
            return "infeasible-verified"
        return "infeasible" if label == "infeasible" else "wrong"
    return "timeout" if status == "timeout" else "failed"


def verdict_table(results: pd.DataFrame, agreement: pd.DataFrame | None = None) -> pd.DataFrame:
    """The verdicts of ``results`` with ``outcome``, ``rank`` and ``agrees`` (the objective
    within its tolerance around the run's reference, NA when unknown)."""
    df = verdicts(results).drop_duplicates(KEY).copy()
    df["outcome"] = [outcome(*r) for r in zip(df["status"], df["check_passed"],
                                              df["certificate_verified"], df["label"],
                                              strict=True)]
    df["rank"] = df["outcome"].map(RANK)
    if agreement is not None and len(agreement):
        agrees = agreement[[*KEY, "agrees"]].drop_duplicates(KEY)
        df = df.merge(agrees, on=KEY, how="left")
    else:
        df["agrees"] = pd.array([pd.NA] * len(df), dtype="boolean")
    return df.reset_index(drop=True)


@dataclass(frozen=True)
class Comparison:
    """What :func:`compare` found.

    Attributes
    ----------
    moved : one row per verdict × field that moved (:data:`MOVED_COLUMNS`, values as
        text; ``kind`` is ``regression``, ``improvement`` or ``fragile``).
    rehashed : the same columns for instances whose content hash differs.
    new : the keys only the run has.
    """

    moved: pd.DataFrame
    rehashed: pd.DataFrame
    new: pd.DataFrame

    def failing(self, strict: bool = False) -> pd.DataFrame:
        """The moves that fail the check."""
        if strict:
            return pd.concat([self.moved, self.rehashed], ignore_index=True)
        return self.moved[self.moved["kind"].isin(FAILING)]


def _observed(fragility: pd.DataFrame | None) -> dict[tuple, dict]:
    if fragility is None or fragility.empty:
        return {}
    out = {}
    for row in fragility.to_dict("records"):
        if not bool(row["fragile"]):
            continue
        outcomes = set(str(row["outcomes"]).split(";")) if not pd.isna(row["outcomes"]) else set()
        out[tuple(row[k] for k in KEY)] = {
            "outcomes": outcomes, "reason": row["reason"],
            "lo": row["objective_min"], "hi": row["objective_max"]}
    return out


def compare(run: pd.DataFrame, baseline: pd.DataFrame,
            fragility: pd.DataFrame | None = None) -> Comparison:
    """Compare two :func:`verdict_table` frames (``fragility``: the baseline's, or None)."""
    fragile = _observed(fragility)
    both = baseline.merge(run, on=KEY, how="outer", suffixes=("_baseline", "_run"),
                          indicator=True)
    moved, rehashed = [], []
    for row in both.to_dict("records"):
        key = tuple(row[k] for k in KEY)
        if row["_merge"] == "right_only":
            continue
        if row["_merge"] == "left_only":
            moved.append([*key, "verdict", "present", "missing", "regression"])
            continue
        into = rehashed if row["instance_hash_baseline"] != row["instance_hash_run"] else moved
        into.extend([*key, *move] for move in _moves(row, fragile.get(key)))
    new = both.loc[both["_merge"] == "right_only", KEY].reset_index(drop=True)
    return Comparison(pd.DataFrame(moved, columns=MOVED_COLUMNS),
                      pd.DataFrame(rehashed, columns=MOVED_COLUMNS), new)


def _moves(row: dict, fragile: dict | None) -> list[list[str]]:
    """[field, baseline, run, kind] of every move of one matched verdict."""
    out = []
    old, new = row["outcome_baseline"], row["outcome_run"]
    if old != new:
        if fragile is not None and new in fragile["outcomes"]:
            kind = "fragile"
        elif RANK[new] > RANK[old]:
            kind = "improvement"
        else:
            kind = "regression"
        out.append(["outcome", old, new, kind])
    if old == new == "optimal":
        move = _objective_move(row, fragile)
        if move is not None:
            out.append(move)
    return out


def _objective_move(row: dict, fragile: dict | None) -> list[str] | None:
    """The objective's move of a verdict optimal on both sides, or None."""
    a, b = row["objective_baseline"], row["objective_run"]
    was, now = row["agrees_baseline"], row["agrees_run"]
    if not (pd.isna(was) or pd.isna(now)):
        if bool(was) == bool(now):
            return None
        kind = "improvement" if bool(now) else "regression"
        if kind == "regression" and fragile is not None and _inside(b, fragile, row):
            kind = "fragile"
        return ["objective", f"{_text(a)} (agrees {bool(was)})",
                f"{_text(b)} (agrees {bool(now)})", kind]
    if pd.isna(a) or pd.isna(b):
        return None if pd.isna(a) and pd.isna(b) else ["objective", _text(a), _text(b),
                                                        "regression"]
    if relative_gap(float(b), float(a), row["formulation_baseline"],
                    row["force_scale_run"]) <= objective_tol(row["settings"]):
        return None
    if not pd.isna(now) and bool(now):
        # only the run has a reference, and its answer agrees with it: the baseline's
        # objective, judged by nothing but itself, was the one off
        return ["objective", _text(a), f"{_text(b)} (agrees True)", "improvement"]
    kind = "fragile" if fragile is not None and _inside(b, fragile, row) else "regression"
    return ["objective", _text(a), _text(b), kind]


def _inside(value: float, fragile: dict, row: dict) -> bool:
    """Whether ``value`` lies in the objective range observed under the relabelings,
    widened by the settings' tolerance."""
    lo, hi = fragile["lo"], fragile["hi"]
    if pd.isna(lo) or pd.isna(hi):
        return False
    tol = objective_tol(row["settings"]) * max(abs(float(lo)), abs(float(hi)))
    return bool(float(lo) - tol <= float(value) <= float(hi) + tol)


def table_lines(df: pd.DataFrame) -> list[str]:
    """A plain-text table (header, rule, rows), columns padded to their widths."""
    cells = [list(df.columns)] + [[_text(v) for v in row] for row in df.itertuples(index=False)]
    widths = [max(len(str(r[i])) for r in cells) for i in range(len(df.columns))]
    lines = ["  ".join(str(c).ljust(w) for c, w in zip(r, widths, strict=True)).rstrip()
             for r in cells]
    return [lines[0], "  ".join("-" * w for w in widths), *lines[1:]]


def observed_range(values) -> tuple[float, float]:
    """(min, max) of the finite values (NaN, NaN when none)."""
    v = np.asarray([x for x in values if x is not None and np.isfinite(x)], dtype=float)
    return (float(v.min()), float(v.max())) if len(v) else (float("nan"), float("nan"))
