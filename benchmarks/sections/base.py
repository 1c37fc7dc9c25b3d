"""What every report section shares: the run's tables as it reads them, the record of a
section in :data:`gfobench.benchmarks.sections.SECTIONS`, and the row orders and filters
more than one section uses.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import pandas as pd

from gfobench.report import ReportSection
from gfobench.report.content import Block
from gfobench.solvers.formulations import FORMULATIONS

from .. import store


def plain(frame: pd.DataFrame) -> pd.DataFrame:
    """``frame`` with numpy dtypes: nullable booleans as bool (missing: False), nullable
    numbers as float (missing: NaN), text as str (missing: empty)."""
    out = {}
    for column in frame.columns:
        values = frame[column]
        dtype = str(values.dtype)
        if dtype == "boolean":
            out[column] = values.fillna(False).astype(bool)
        elif dtype == "Int64" and not values.isna().any():
            out[column] = values.astype("int64")
        elif dtype in ("Float64", "Int64"):
            out[column] = values.astype("float64")
        elif dtype in ("string", "str", "object"):
            out[column] = values.astype("string").fillna("").astype(object)
        else:
            out[column] = values
    return pd.DataFrame(out, index=frame.index)


@dataclass(frozen=True)
class RunTables:
    """A stored run as the sections read it: ``run.json`` and the tables with numpy
    dtypes (:func:`plain`).

    Attributes
    ----------
    meta : run.json.
    results : one row per solve (``docs/runs.md``, "results").
    forces : one row per solve × contact × force component [N].
    tracking : one row per tracking sample × contact.
    references : one row per instance × formulation (the certified references).
    """

    meta: dict
    results: pd.DataFrame
    forces: pd.DataFrame
    tracking: pd.DataFrame
    references: pd.DataFrame

    @classmethod
    def of(cls, run: store.Run) -> RunTables:
        """The tables of the stored run ``run``."""
        return cls(run.meta, plain(run.results), plain(run.forces), plain(run.tracking),
                   plain(run.references))


@dataclass(frozen=True)
class Body:
    """What a section computes: its blocks, and ``empty``, the sentence shown in their
    place when the run has no data for it (empty: it has)."""

    blocks: tuple[Block, ...]
    empty: str = ""


@dataclass(frozen=True)
class SectionEntry:
    """One entry of the list of report sections.

    Attributes
    ----------
    key : the section's HTML id (stable across runs).
    title : its heading (stable, so that two reports diff line by line).
    compute : the run's tables → the section's :class:`Body`.
    """

    key: str
    title: str
    compute: Callable[[RunTables], Body]

    def build(self, run: RunTables) -> ReportSection:
        """The section of ``run``, ready to render."""
        body = self.compute(run)
        return ReportSection(self.key, self.title, body.blocks, empty=body.empty)


def in_section(results: pd.DataFrame, section: str) -> pd.DataFrame:
    """The rows whose ``sections`` list holds ``section``."""
    mask = results["sections"].str.split(";").map(lambda names: section in names)
    return results[mask.astype(bool)]


def formulation_order(frame: pd.DataFrame) -> pd.DataFrame:
    """Rows by formulation (in :data:`FORMULATIONS` order), then solver id."""
    formulation = frame["solver"].str.split(":").str[0]
    rank = formulation.map({f: k for k, f in enumerate(FORMULATIONS)}).fillna(len(FORMULATIONS))
    return frame.assign(_rank=rank).sort_values(["_rank", "solver"]).drop(columns="_rank")
