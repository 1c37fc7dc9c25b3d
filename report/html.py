"""The report's ``index.html``: one self-contained, offline page (jinja2, autoescaped).

plotly's JavaScript is inlined once; the figures' data follow as one JSON element, so the
page makes no request at all. Every string from the content is escaped by jinja2's
autoescape (tables, paragraphs, titles) or by :func:`gfobench.report.figures.text`
(everything inside a plot).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import cast

import jinja2
import numpy as np
import pandas as pd
from markupsafe import Markup
from plotly.offline import get_plotlyjs

from gfobench import __version__

from .content import Block, Highlights, Paragraph, Plot, Report, ReportSection, Table
from .figures import figures_json

#: text cells longer than this many characters wrap
WRAP_AT = 48


@dataclass(frozen=True)
class Cell:
    """A table cell as shown (``text``), as sorted (``sort``), whether it is a number and
    whether it is long text that wraps."""

    text: str
    sort: str
    numeric: bool
    wrap: bool = False


def format_number(value: float) -> str:
    """A number as a table shows it: 4 significant digits, ``—`` for a missing value."""
    if not math.isfinite(value):
        return "—" if math.isnan(value) else ("∞" if value > 0 else "−∞")
    if value == 0:
        return "0"
    if 1e-3 <= abs(value) < 1e5:
        return f"{value:.4g}"
    return f"{value:.3e}"


def cell(value: object) -> Cell:
    """The :class:`Cell` of one DataFrame value."""
    if value is None or value is pd.NA or (isinstance(value, float) and math.isnan(value)):
        return Cell("—", "", False)
    if isinstance(value, bool | np.bool_):
        return Cell("yes" if value else "no", "1" if value else "0", False)
    if isinstance(value, int | np.integer):
        return Cell(str(int(value)), str(int(value)), True)
    if isinstance(value, float | np.floating):
        v = float(value)
        return Cell(format_number(v), repr(v) if math.isfinite(v) else "", True)
    text = str(value)
    return Cell(text, text, False, len(text) > WRAP_AT)


def percent_cell(value: object) -> Cell:
    """The :class:`Cell` of a fraction shown as a percentage (sorted by the fraction)."""
    plain = cell(value)
    if not plain.numeric:
        return plain
    return Cell(f"{100 * float(cast(float, value)):.1f} %", plain.sort, True)


def _table_view(table: Table) -> dict:
    frame = table.frame
    formats = [percent_cell if c in table.percent else cell for c in frame.columns]
    return {
        "kind": "table",
        "key": table.key,
        "title": table.title,
        "caption": table.caption,
        "empty": table.empty,
        "folded": table.folded,
        "columns": [str(c) for c in frame.columns],
        "rows": [
            [f(v) for f, v in zip(formats, row, strict=True)]
            for row in frame.itertuples(index=False, name=None)
        ],
    }


def _block_view(block: Block) -> dict:
    if isinstance(block, Paragraph):
        return {"kind": "paragraph", "text": block.text}
    if isinstance(block, Highlights):
        return {"kind": "highlights", "cards": block.items}
    if isinstance(block, Table):
        return _table_view(block)
    if isinstance(block, Plot):
        return {
            "kind": "plot",
            "key": block.key,
            "title": block.title,
            "caption": block.caption,
            "empty": block.empty,
            "has_traces": bool(block.traces),
        }
    raise TypeError(f"not a report block: {type(block).__name__}")


def _section_view(section: ReportSection) -> dict:
    blocks = () if section.empty else section.blocks
    return {
        "key": section.key,
        "title": section.title,
        "empty": section.empty,
        "blocks": [_block_view(b) for b in blocks],
    }


@cache
def _template() -> jinja2.Template:
    environment = jinja2.Environment(
        loader=jinja2.PackageLoader("gfobench.report", "templates"),
        autoescape=True,
        undefined=jinja2.StrictUndefined,
        keep_trailing_newline=True,
    )
    return environment.get_template("index.html.j2")


def render_html(report: Report) -> str:
    """The whole page of ``report`` as a string."""
    plots = [p for p in report.plots() if p.traces]
    return _template().render(
        report=report,
        sections=[_section_view(s) for s in report.sections],
        version=__version__,
        plotly_js=Markup(get_plotlyjs()),
        figures_json=Markup(figures_json(plots)),
    )


def write_html(report: Report, out: Path) -> Path:
    """Write ``index.html`` of ``report`` into the folder ``out``; return its path."""
    out.mkdir(parents=True, exist_ok=True)
    path = out / "index.html"
    path.write_text(render_html(report), encoding="utf-8")
    return path
