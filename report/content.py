"""What a report is made of: sections of paragraphs, key figures, tables and plots.

These records are the contract between the code that computes a report's content
(:mod:`gfobench.benchmarks.sections`, one module per section) and the code that renders it
(this package). They
hold plain data — strings, numbers, pandas DataFrames, numpy arrays — and nothing of
gfobench's model, so the view stays a pure view. Every string may come from instance files:
the renderers escape all of them.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pandas as pd


@dataclass(frozen=True)
class Paragraph:
    """A paragraph of plain text (escaped when rendered; no markup)."""

    text: str


@dataclass(frozen=True)
class Highlight:
    """A key figure shown large: ``value`` (already formatted) with a label and a note."""

    label: str
    value: str
    note: str = ""


@dataclass(frozen=True)
class Highlights:
    """A row of :class:`Highlight` cards."""

    items: tuple[Highlight, ...]


@dataclass(frozen=True)
class Table:
    """A table, rendered in the HTML and written as ``<key>.csv``.

    Attributes
    ----------
    key : file stem of its CSV and id of its HTML element (stable across runs).
    title : heading above the table.
    frame : the rows; its columns are the headers (stable, even when it has no rows).
    caption : one line under the title (units, how to read it).
    empty : what the HTML says instead of the table when ``frame`` has no rows.
    folded : shown closed (a click opens it): for long reference tables.
    percent : columns of fractions shown as percentages (the CSV keeps the fractions).
    """

    key: str
    title: str
    frame: pd.DataFrame
    caption: str = ""
    empty: str = "No rows in this run."
    folded: bool = False
    percent: tuple[str, ...] = ()


@dataclass(frozen=True)
class Trace:
    """One line, set of markers, box or set of bars of a :class:`Plot`.

    Attributes
    ----------
    name : legend entry (traces with the same name share one legend entry and colour).
    x : (k,) abscissae, numbers or category labels; empty for a box of ``y`` alone.
    y : (k,) ordinates.
    panel : index into the plot's ``panels``.
    style : ``line``, ``markers``, ``lines+markers``, ``step`` (a staircase), ``box``
        or ``bar``.
    dash : ``solid``, ``dash``, ``dot`` or ``dashdot``.
    color : a CSS colour, or empty for the palette's next colour (by ``name``).
    width : line width [px].
    hover : (k,) hover text per point, or empty.
    """

    name: str
    x: np.ndarray | tuple = ()
    y: np.ndarray | tuple = ()
    panel: int = 0
    style: str = "line"
    dash: str = "solid"
    color: str = ""
    width: float = 2.0
    hover: tuple[str, ...] = ()


@dataclass(frozen=True)
class Panel:
    """One set of axes of a :class:`Plot`."""

    title: str = ""
    x_title: str = ""
    y_title: str = ""
    log_x: bool = False
    log_y: bool = False


@dataclass(frozen=True)
class Plot:
    """A figure of one or more panels laid out on a grid, rendered with plotly.

    Attributes
    ----------
    key : id of its HTML element (stable across runs).
    title : heading above the figure.
    panels : the axes, filled row by row into ``columns`` columns.
    traces : what is drawn, each on its panel.
    caption : one line under the figure.
    columns : panels per row.
    height : height of one row of panels [px].
    stacked : bars stacked rather than side by side.
    empty : what the HTML says instead of the figure when there are no traces.
    """

    key: str
    title: str
    panels: tuple[Panel, ...]
    traces: tuple[Trace, ...]
    caption: str = ""
    columns: int = 1
    height: int = 360
    stacked: bool = False
    empty: str = "No data for this figure in this run."


Block = Paragraph | Highlights | Table | Plot


@dataclass(frozen=True)
class ReportSection:
    """A titled part of the report; ``empty`` replaces its blocks when it has no data."""

    key: str
    title: str
    blocks: tuple[Block, ...] = ()
    empty: str = ""


@dataclass(frozen=True)
class Report:
    """A whole report: a title, a subtitle and its sections, in order."""

    title: str
    subtitle: str
    sections: tuple[ReportSection, ...] = field(default_factory=tuple)

    def tables(self) -> list[Table]:
        """Every table of every section (those of empty sections included), in order."""
        return [b for s in self.sections for b in s.blocks if isinstance(b, Table)]

    def plots(self) -> list[Plot]:
        """Every plot of the sections that have data, in order."""
        return [
            b for s in self.sections if not s.empty for b in s.blocks if isinstance(b, Plot)
        ]
