"""The run's tables as DataFrames: their columns and dtypes, and the tables built from
the journal's records (labels from the truth units); JSON-safe values for the journal."""

from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np
import pandas as pd

#: version of the table columns below; bumped on any change (2: ``force_scale``)
RESULTS_SCHEMA = 2

#: results (and truth) columns → pandas dtype
RESULTS_COLUMNS: dict[str, str] = {
    "run_id": "string", "unit": "string", "instance": "string", "instance_hash": "string",
    "family": "string", "base": "string", "n_contacts": "Int64", "models": "string",
    "sections": "string", "label": "string", "label_source": "string",
    "truth_objective": "Float64", "ratio": "Float64", "force_scale": "Float64",
    "solver": "string",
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
ADDED_COLUMNS = frozenset({"options", "force_scale"})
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
#: a margin s* [N] is borderline at or below MARGIN_FLOOR times its grasp's force scale
#: (:attr:`gfobench.problems.Grasp.force_scale`, the largest fmax): the checker's default
#: tolerance, within which forces that bend a limit still pass; margins' relative gaps are
#: relative to at least the same (:func:`margin_floor`)
MARGIN_FLOOR = 1e-7
#: the force scale [N] of a row stored before rows carried one (results schema 1): 10 N,
#: at which :func:`margin_floor` is the absolute 1e-6 N those runs were judged by
LEGACY_FORCE_SCALE = 10.0


def margin_floor(force_scale) -> float:
    """MARGIN_FLOOR · ``force_scale`` [N] (a row's ``force_scale``; None or NaN, a row of
    results schema 1: :data:`LEGACY_FORCE_SCALE`): the least |s*| a margin's relative
    gap is taken against, and the |s*| at or below which an instance is borderline."""
    known = force_scale is not None and not pd.isna(force_scale)
    return MARGIN_FLOOR * (float(force_scale) if known else LEGACY_FORCE_SCALE)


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
    if s is not None and abs(s) <= margin_floor(row.get("force_scale")):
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
