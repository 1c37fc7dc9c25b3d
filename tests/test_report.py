"""The report: ``gfobench report RUN -o DIR`` on a synthetic run folder (docs/runs.md).

The browser half (plots render, nothing leaves the machine, escaping holds in a real
page) is ``test_report_browser.py``.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from plotly.offline import get_plotlyjs
from synthetic_run import HOSTILE, write_synthetic_run
from typer.testing import CliRunner

from gfobench.benchmarks import paper, reporting, sections, store
from gfobench.benchmarks.cli import app
from gfobench.benchmarks.sections.base import Body, SectionEntry, plain
from gfobench.report import (
    Panel,
    Paragraph,
    Plot,
    Report,
    ReportSection,
    Table,
    Trace,
    figures,
    html,
    write_report,
)

#: the report's page, whose table of sections pins every key, title and CSV file
DOCS = Path(__file__).resolve().parent.parent / "docs" / "report.md"
TABLE_HEAD = "| key | section (its title) | CSV files |\n|---|---|---|\n"


def docs_sections() -> list[tuple[str, str, tuple[str, ...]]]:
    """(key, title, CSV files) of every row of docs/report.md's table of sections."""
    text = DOCS.read_text(encoding="utf-8")
    rows = []
    for line in text.split(TABLE_HEAD)[1].split("\n\n")[0].splitlines():
        key, title, files = (cell.strip() for cell in line.strip("|").split("|"))
        rows.append((key.strip("`"), title, tuple(re.findall(r"`([a-z0-9_]+)`", files))))
    return rows


#: (id, title) of every section, in order: stable so that two reports diff
SECTIONS = tuple((key, title) for key, title, _ in docs_sections())
#: every CSV a report writes, whatever the run holds
TABLES = {name for _, _, files in docs_sections() for name in files}


def report_cli(*args: str):
    return CliRunner().invoke(app, ["report", *map(str, args)])


@pytest.fixture(scope="module")
def synthetic(tmp_path_factory):
    return write_synthetic_run(tmp_path_factory.mktemp("synthetic") / "run")


@pytest.fixture(scope="module")
def rendered(synthetic, tmp_path_factory):
    out = tmp_path_factory.mktemp("report")
    result = report_cli(synthetic, "-o", out)
    assert result.exit_code == 0, result.output
    return out, result.stdout, (out / "index.html").read_text(encoding="utf-8")


def test_report_prints_the_path_of_index_html(rendered):
    out, stdout, _ = rendered
    assert stdout.strip() == str(out / "index.html")


def test_report_defaults_to_the_run_folder(tmp_path):
    run = write_synthetic_run(tmp_path / "run", tracking=False)
    result = report_cli(run)
    assert result.exit_code == 0, result.output
    assert result.stdout.strip() == str(run / "report" / "index.html")
    assert (run / "report" / "index.html").is_file()


def test_one_csv_per_table(rendered, synthetic):
    out, _, _ = rendered
    written = {p.stem for p in out.glob("*.csv")}
    assert written == TABLES
    report = reporting.build_report(store.load_run(synthetic))
    for table in report.tables():
        frame = pd.read_csv(out / f"{table.key}.csv")
        assert list(frame.columns) == [str(c) for c in table.frame.columns], table.key
        assert len(frame) == len(table.frame), table.key


def test_sections_present_in_order_with_stable_titles(rendered):
    _, _, page = rendered
    found = re.findall(r'<section id="([^"]+)">\s*<h2>([^<]+)</h2>', page)
    assert tuple(found) == SECTIONS


def test_the_list_of_sections_is_the_docs_table(synthetic):
    assert tuple((s.key, s.title) for s in sections.SECTIONS) == SECTIONS
    assert sections.SECTION_KEYS == tuple(key for key, _ in SECTIONS)
    report = reporting.build_report(store.load_run(synthetic))
    written = [(s.key, s.title, tuple(b.key for b in s.blocks if isinstance(b, Table)))
               for s in report.sections]
    assert written == docs_sections()


def test_the_docs_describe_the_sections_in_order():
    text = DOCS.read_text(encoding="utf-8").split("## Sections")[1].split("\n## ")[0]
    named = re.findall(r"^\d+\. \*\*([^*]+)\*\*", text, flags=re.M)
    assert len(named) == len(sections.SECTIONS)
    for name, section in zip(named, sections.SECTIONS, strict=True):
        assert section.title.startswith(name), (name, section.title)


def _solves_per_solver(run: sections.RunTables) -> Body:
    """A section made the way a real one is: a table computed from the run's results."""
    counts = run.results.groupby("solver").size().rename("solves").reset_index()
    return Body((Paragraph("Solves per solver."),
                 Table("extra_solves", "Solves per solver", counts)),
                empty="" if len(counts) else "No solves.")


def test_a_section_registered_in_the_list_shows_in_the_report(synthetic, tmp_path,
                                                               monkeypatch):
    extra = SectionEntry("extra", "Solves per solver, an extra section", _solves_per_solver)
    monkeypatch.setattr(sections, "SECTIONS", (*sections.SECTIONS[:2], extra,
                                               *sections.SECTIONS[2:]))
    result = report_cli(synthetic, "-o", tmp_path)
    assert result.exit_code == 0, result.output
    page = (tmp_path / "index.html").read_text(encoding="utf-8")
    found = re.findall(r'<section id="([^"]+)">\s*<h2>([^<]+)</h2>', page)
    assert tuple(found) == (*SECTIONS[:2], ("extra", extra.title), *SECTIONS[2:])
    counts = pd.read_csv(tmp_path / "extra_solves.csv")
    results = pd.read_csv(synthetic / "results.csv")
    assert dict(zip(counts["solver"], counts["solves"], strict=True)) == \
        results.groupby("solver").size().to_dict()


def test_no_remote_script_or_link_sources(rendered):
    _, _, page = rendered
    tags = re.findall(r"<(?:script|link|img|iframe)\b[^>]*>", page, flags=re.I)
    assert tags, "the page has script tags"
    for tag in tags:
        assert not re.search(r"(src|href)\s*=\s*[\"']?\s*(https?:)?//", tag, re.I), tag
    assert not re.search(r"@import|url\(\s*[\"']?(https?:)?//", page.split("<script>")[0])


def test_plotly_is_inlined_once(rendered):
    _, _, page = rendered
    assert page.count(get_plotlyjs()[:400]) == 1


def test_every_plot_div_has_its_figure(rendered):
    _, _, page = rendered
    keys = re.findall(r'data-figure="([^"]+)"', page)
    assert len(keys) >= 10
    payload = re.search(r'id="gfobench-figures">(.*?)</script>', page, re.S).group(1)
    data = json.loads(payload)
    assert sorted(data) == sorted(keys)
    assert all(data[k]["data"] for k in keys)


def test_instance_names_are_escaped(rendered):
    _, _, page = rendered
    page = page.replace(get_plotlyjs(), "")
    assert HOSTILE not in page
    assert "&lt;script&gt;alert(1)&lt;/script&gt;" in page
    payload = re.search(r'id="gfobench-figures">(.*?)</script>', page, re.S).group(1)
    assert "<" not in payload and ">" not in payload
    figure_text = json.loads(payload)
    hover = [h for f in figure_text.values() for t in f["data"] for h in t.get("hovertext") or []]
    assert any("&lt;script&gt;" in h for h in hover)


def test_the_paper_numbers_are_compared_with_every_quantity(synthetic):
    run = store.load_run(synthetic)
    results, forces = plain(run.results), plain(run.forces)
    tracking = plain(run.tracking)
    static = paper.twodisk_optimum(results, forces)
    assert static.groupby("instance")["solver"].first().eq("barrier:newton").all()
    rest = static[static["instance"] == "twodisk-rest"].iloc[0]
    assert rest["squeeze_N"] == pytest.approx(7.3807, rel=1e-6)
    plateaus = paper.exact_plateaus(tracking)
    claims = paper.claims_table(static, plateaus, paper.update_times(tracking),
                                paper.tracking_errors(tracking), results)
    by_claim = claims.set_index("claim")["matches"]
    assert by_claim[paper.CLAIMS[0].quote] == "none"
    assert by_claim[paper.CLAIMS[1].quote] == "‖p‖, contact 1; ‖p‖, contact 2"
    assert by_claim[paper.CLAIMS[2].quote] == "normal force, contact 2; ‖p‖, contact 2"
    assert (claims["matches"] == "erratum").sum() == len(paper.ERRATA)
    assert "within 50 ms" in set(claims["matches"])


def test_erratum_4_counts_the_verdicts_of_the_fallback_to_phase_i():
    rows = pd.DataFrame({"solver": ["barrier:newton"] * 4, "warm": [False] * 4,
                         "label": ["feasible", "infeasible", "infeasible", "infeasible"],
                         "status": ["optimal", "infeasible", "infeasible", "failed"],
                         "message": [None, None, "phase I's verdict after V_κ at κ = 1e-06 N: "
                                     "undetermined", "phase I's verdict after V_κ at κ = "
                                     "1e-06 N: undetermined"]})
    empty = pd.DataFrame()
    text = paper._erratum_evidence(4, empty, empty, empty, rows)
    assert text == ("barrier:newton: 0 false 'infeasible' of 1 feasible solves; 1 of 3 "
                    "infeasible solves left undetermined; 1 decided by its fallback to phase I")


def test_tracking_errors_and_update_times(synthetic):
    tracking = plain(store.load_run(synthetic).tracking)
    errors = paper.tracking_errors(tracking)
    assert len(errors) == 3 * 2 * 2
    rest = errors[errors["profile"] == "rest"]
    assert (rest["max_squeeze_error_N"] == 0).all()
    w1 = errors[errors["profile"] == "w1"].set_index(["dt_ms", "law"])
    assert (w1.loc[(50.0, "predictor"), "max_squeeze_error_N"]
            < w1.loc[(50.0, "paper"), "max_squeeze_error_N"])
    assert np.isnan(w1.loc[(50.0, "predictor"), "zeta_max"])
    updates = paper.update_times(tracking)
    assert set(updates["law"]) == {"paper", "predictor"}
    assert (updates["paper_over_median"] > 1000).all()


def test_plateaus_follow_the_profiles():
    assert paper.plateau("rest") == (0.0, 25.0)
    assert paper.plateau("w1") == pytest.approx((15.2, 19.0))
    assert paper.plateau("w2") == pytest.approx((3.2, 9.0))


def test_contact_quantities_and_matches():
    values = paper.contact_quantities(
        np.array([[8.0, 0.0, 6.0], [-2.0, 0.0, 0.0]]), np.array([[1.0, 0, 0], [-1.0, 0, 0]])
    )
    assert values == {"squeeze_N": 5.0, "normal_force_1_N": 8.0, "normal_force_2_N": 2.0,
                      "force_norm_1_N": 10.0, "force_norm_2_N": 2.0}
    assert paper.matches(values, 10.0) == ["‖p‖, contact 1"]
    assert paper.matches(values, 2.1) == ["normal force, contact 2", "‖p‖, contact 2"]
    assert paper.matches(values, 100.0) == []
    assert paper.closest(values, 4.6).startswith("squeeze: 5 N (+9 %)")


def test_sections_without_data_say_so(tmp_path):
    run = write_synthetic_run(tmp_path / "run", tracking=False)
    results = pd.read_csv(run / "results.csv")
    kept = ~results["sections"].str.contains("scaling") & ~results["warm"]
    results[kept].to_csv(run / "results.csv", index=False)
    out = tmp_path / "report"
    result = report_cli(run, "-o", out)
    assert result.exit_code == 0, result.output
    page = (out / "index.html").read_text(encoding="utf-8")
    scaling = page.split('<section id="scaling">')[1].split("</section>")[0]
    assert "This run has no scaling instances" in scaling
    for profile in ("rest", "w1", "w2"):
        assert f"no tracking data for the {profile} profile" in page
    assert "This run has no warm solves" in page
    assert {p.stem for p in out.glob("*.csv")} == TABLES
    assert list(pd.read_csv(out / "scaling_slopes.csv").columns) == [
        "solver", "slope", "intercept", "sizes", "n_min", "n_max"]


def test_a_run_with_no_solves_renders_every_section(tmp_path):
    run = write_synthetic_run(tmp_path / "run", tracking=False)
    results = pd.read_csv(run / "results.csv")
    results.iloc[:0].to_csv(run / "results.csv", index=False)
    result = report_cli(run, "-o", tmp_path / "report")
    assert result.exit_code == 0, result.output
    page = (tmp_path / "report" / "index.html").read_text(encoding="utf-8")
    for key, _ in SECTIONS:
        assert f'<section id="{key}">' in page
    assert page.count('class="empty"') >= 5


def test_two_reports_of_one_run_are_identical(synthetic, rendered, tmp_path):
    out, _, page = rendered
    assert report_cli(synthetic, "-o", tmp_path).exit_code == 0
    assert (tmp_path / "index.html").read_text(encoding="utf-8") == page
    for csv in out.glob("*.csv"):
        assert (tmp_path / csv.name).read_bytes() == csv.read_bytes()


@pytest.mark.parametrize("setup, fault", [
    ("missing", "no such run folder"),
    ("no-results", "results.csv: missing"),
    ("bad-json", "run.json: unreadable"),
])
def test_bad_run_folder_is_one_line_and_exit_2(tmp_path, setup, fault):
    run = tmp_path / "run"
    if setup != "missing":
        write_synthetic_run(run, tracking=False)
    if setup == "no-results":
        (run / "results.csv").unlink()
    if setup == "bad-json":
        (run / "run.json").write_text("{not json")
    result = report_cli(run, "-o", tmp_path / "report")
    assert result.exit_code == 2
    assert result.stdout == ""
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and fault in lines[0] and str(run) in lines[0], result.stderr
    assert "Traceback" not in result.output


def test_unwritable_output_is_one_line_and_exit_2(synthetic, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("")
    result = report_cli(synthetic, "-o", blocker / "report")
    assert result.exit_code == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "cannot write the report" in lines[0]


def test_escaping_in_the_view_alone(tmp_path):
    name = '<img src=x onerror="alert(1)">'
    report = Report(name, name, (ReportSection("s", name, (
        Table("t", name, pd.DataFrame({name: [name, 1.5]})),
        Plot("p", name, (Panel(name, name, name),),
             (Trace(name, (name, "b"), (1.0, 2.0), style="bar", hover=(name, name)),)),
    )),))
    page = html.render_html(report).replace(get_plotlyjs(), "")
    assert name not in page and "<img" not in page
    assert page.count("&lt;img src=x onerror=&#34;alert(1)&#34;&gt;") >= 5
    payload = re.search(r'id="gfobench-figures">(.*?)</script>', page, re.S).group(1)
    decoded = json.dumps(json.loads(payload), ensure_ascii=False)
    assert "<img" not in decoded
    escaped = '&lt;img src=x onerror=\\"alert(1)\\"&gt;'
    assert decoded.count(escaped) >= 5  # trace name, category, hover ×2, axis title


@settings(max_examples=40)
@given(st.lists(st.floats(-1e6, 1e6), min_size=1, max_size=3000),
       st.integers(4, 400).map(lambda k: 2 * k))
def test_decimate_keeps_extremes_order_and_budget(values, budget):
    y = np.array(values)
    x = np.arange(len(y), dtype=float)
    dx, dy = figures.decimate(x, y, budget)
    assert len(dy) <= budget if len(y) > budget else len(dy) == len(y)
    assert np.all(np.diff(dx) > 0)
    assert dy.max() == y.max() and dy.min() == y.min()
    assert np.array_equal(y[dx.astype(int)], dy)


@pytest.mark.parametrize("value, text", [
    (0.0, "0"), (7.38070001, "7.381"), (1e-5, "1.000e-05"), (123456.0, "1.235e+05"),
    (float("nan"), "—"), (float("inf"), "∞"),
])
def test_format_number(value, text):
    assert html.format_number(value) == text


def test_percent_columns_show_percentages_and_keep_fractions(tmp_path):
    frame = pd.DataFrame({"solver": ["a", "b"], "success_rate": [0.9375, np.nan]})
    report = Report("t", "s", (ReportSection("s", "S", (
        Table("rates", "Rates", frame, percent=("success_rate",)),)),))
    page = html.render_html(report)
    assert '<td class="num" data-sort="0.9375">93.8 %</td>' in page
    assert '<td data-sort="">—</td>' in page
    write_report(report, tmp_path)
    assert pd.read_csv(tmp_path / "rates.csv")["success_rate"].iloc[0] == 0.9375
