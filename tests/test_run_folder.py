"""The run folder under attack, through the real command line: option ranges, a damaged
``run.json`` or journal, an unusable ``--out``, the lock, a folder that is not a run, and
``report``/``check`` falling back between CSV and Parquet. Every refusal is one line and
exit 2, never a traceback.

One real run (a fake solver on one load-ratio member, ``tests/fake_solvers.py``) is made
once; each test damages a copy of it.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest
from typer.testing import CliRunner

from gfobench.benchmarks import fragility, store, suite_run
from gfobench.benchmarks.cli import app
from gfobench.benchmarks.plan import solve_key

TESTS = Path(__file__).resolve().parent
STEADY, HANG = "margin:test-steady", "margin:test-hang"
GFOBENCH = Path(sys.executable).parent / "gfobench"
RUN = ["run", "--suite", "smoke", "--solvers", STEADY, "--instances", "fivefinger-lr0.5"]


@pytest.fixture(scope="module")
def steady():
    """The fake steady solver, registered here and (through the environment) in workers."""
    with pytest.MonkeyPatch.context() as patch:
        patch.syspath_prepend(str(TESTS))
        import fake_solvers

        fake_solvers.register(patch, "Steady", "Hanging")
        yield


@pytest.fixture(scope="module")
def made(steady, tmp_path_factory) -> Path:
    """The run, with an empty fragility table: a baseline too (``check RUN --baseline RUN``)."""
    out = tmp_path_factory.mktemp("made") / "run"
    result = invoke(*RUN, "--out", str(out))
    assert result.exit_code == 0, result.output
    (out / "fragility.csv").write_text(",".join(fragility.COLUMNS) + "\n")
    return out


@pytest.fixture
def run_copy(made, tmp_path) -> Path:
    copy = tmp_path / "run"
    shutil.copytree(made, copy)
    return copy


def invoke(*args: str):
    result = CliRunner().invoke(app, list(args))
    assert result.exception is None or isinstance(result.exception, SystemExit), result.output
    return result


def refused(result, *fragments: str) -> None:
    """One line, exit 2, no traceback, every fragment in it."""
    assert result.exit_code == 2, result.output
    assert "Traceback" not in result.output
    lines = result.output.strip().splitlines()
    assert len(lines) == 1, result.output
    for fragment in fragments:
        assert fragment in lines[0]


# -- options ----------------------------------------------------------------------------

@pytest.mark.parametrize(("args", "message"), [
    (["--repeats", "1001"], "--repeats: must be from 1 to 1000"),
    (["--repeats", "100000000"], "--repeats: must be from 1 to 1000"),
    (["--repeats", "12345678901234567890123"], "--repeats: must be from 1 to 1000"),
    (["--time-limit", "inf"], "--time-limit: must be a finite number of seconds"),
    (["--time-limit", "nan"], "--time-limit: must be a finite number of seconds"),
    (["--time-limit", "-1"], "--time-limit: must be a finite number of seconds"),
    (["--time-limit", "1e6"], "≤ 86400"),
    (["--solvers", ","], "--solvers: ',': an empty list"),
    (["--instances", " , "], "--instances: ' , ': an empty list"),
    (["--settings", ","], "--settings: ',': an empty list"),
    (["-j", "300", "--force-jobs"], "-j: at most 256 workers, even with --force-jobs"),
])
def test_run_refuses_options_out_of_range(tmp_path, args, message):
    refused(invoke("run", "--suite", "smoke", *args, "--out", str(tmp_path / "r")), message)
    assert not (tmp_path / "r").exists()


@pytest.mark.parametrize(("args", "option"), [(["-j", "{n}"], "-j:"),
                                              (["--dask", "local:{n}"], "--dask local:{n}:")])
def test_run_caps_workers_at_the_cpu_count_unless_forced(tmp_path, args, option):
    more = str((os.cpu_count() or 1) + 1)
    args = [a.format(n=more) for a in args]
    refused(invoke("run", "--suite", "smoke", *args, "--out", str(tmp_path / "r")),
            f"{option.format(n=more)} {more} workers on", "--force-jobs")


@pytest.mark.parametrize(("args", "message"), [
    (["--rtol", "nan"], "--rtol: must be a finite number ≥ 0"),
    (["--rtol", "-1"], "--rtol: must be a finite number ≥ 0"),
    (["--atol", "inf"], "--atol: must be a finite number ≥ 0"),
])
def test_compare_refuses_tolerances_that_are_not_finite_and_non_negative(made, args, message):
    refused(invoke("compare", str(made), str(made), *args), message)


def test_check_of_a_run_against_itself_is_ok(made):
    result = invoke("check", str(made), "--baseline", str(made))
    assert result.exit_code == 0 and result.output.startswith("ok:"), result.output


# -- run.json ---------------------------------------------------------------------------

@pytest.mark.parametrize(("text", "message"), [
    ("", "run.json: unreadable"),
    ("garbage", "run.json: unreadable"),
    ("[]", "run.json: must be a JSON object, not a list"),
    ('{"schema": "gfobench.run/1", "run_id": "r", "suite": "smoke", "options": []}',
     "run.json: options: must be an object"),
    ('{"schema": "gfobench.run/9", "run_id": "r", "suite": "smoke", "options": {}}',
     "run.json: schema: 'gfobench.run/9' is not"),
])
@pytest.mark.parametrize("command", ["run", "report", "check"])
def test_a_damaged_run_json_is_refused(run_copy, tmp_path, text, message, command):
    (run_copy / "run.json").write_text(text)
    args = {"run": [*RUN, "--out", str(run_copy)],
            "report": ["report", str(run_copy), "-o", str(tmp_path / "report")],
            "check": ["check", str(run_copy), "--baseline", str(run_copy)]}[command]
    refused(invoke(*args), message)


# -- the journal ------------------------------------------------------------------------

@pytest.mark.parametrize(("damage", "message"), [
    (b"garbage\n", "line 1: not JSON"),
    (b"\xff\xfe{}\n", "line 1: not UTF-8"),
    (b"[1, 2]\n", "line 1: not a JSON object (a list)"),
    (b'{"kind": "solve", "rows": []}\n', "line 1: unit: missing or not a string"),
])
def test_a_damaged_middle_journal_line_is_refused_with_its_number(run_copy, damage,
                                                                  message):
    journal = run_copy / store.JOURNAL
    good = journal.read_bytes()
    journal.write_bytes(damage + good)
    refused(invoke(*RUN, "--out", str(run_copy)), message, "--repair")
    assert journal.read_bytes() == damage + good


def test_repair_moves_the_damaged_lines_aside_and_resumes(run_copy):
    journal = run_copy / store.JOURNAL
    good = journal.read_bytes()
    journal.write_bytes(b"garbage\n" + good + b"[1, 2]\n")
    result = invoke(*RUN, "--out", str(run_copy), "--repair")
    assert result.exit_code == 0, result.output
    assert "moved 2 damaged journal lines" in result.output
    assert "2 of 2 units already done" in result.output  # the solve and its reference
    assert journal.read_bytes() == good
    assert (run_copy / store.DAMAGED).read_bytes() == b"garbage\n[1, 2]\n"


def test_a_record_that_makes_no_rows_is_refused_then_repaired_and_rerun(run_copy):
    journal = run_copy / store.JOURNAL
    records = [json.loads(line) for line in journal.read_bytes().splitlines()]
    record = next(r for r in records if r["kind"] == "solve")
    record["rows"][0]["objective"] = "not a number"
    journal.write_text(json.dumps(record) + "\n")
    refused(invoke(*RUN, "--out", str(run_copy)), "line 1: does not make table rows", "--repair")
    result = invoke(*RUN, "--out", str(run_copy), "--repair")
    assert result.exit_code == 0, result.output
    assert "moved 1 damaged journal lines" in result.output
    assert len(store.load_run(run_copy).results) == len(record["rows"])
    assert json.loads((run_copy / store.DAMAGED).read_bytes()) == record


def test_a_journal_that_is_a_directory_is_refused(run_copy):
    (run_copy / store.JOURNAL).unlink()
    (run_copy / store.JOURNAL).mkdir()
    refused(invoke(*RUN, "--out", str(run_copy)), "journal.jsonl: not a regular file")


def test_the_journal_is_never_followed_through_a_symlink(run_copy, tmp_path):
    victim = tmp_path / "unrelated.txt"
    victim.write_bytes(b"precious\nno final newline")
    (run_copy / store.JOURNAL).unlink()
    (run_copy / store.JOURNAL).symlink_to(victim)
    refused(invoke(*RUN, "--out", str(run_copy), "--repair"), "a symbolic link")
    assert victim.read_bytes() == b"precious\nno final newline"


# -- the folder -------------------------------------------------------------------------

@pytest.mark.parametrize("kind", ["file", "dev-null", "proc", "long-name"])
def test_an_unusable_out_is_refused(steady, tmp_path, kind):
    out = {"file": tmp_path / "plain.txt", "dev-null": Path("/dev/null"),
           "proc": Path("/proc/gfobench-test/run"), "long-name": tmp_path / ("x" * 300)}[kind]
    if kind == "file":
        out.write_text("not a folder")
    refused(invoke(*RUN, "--out", str(out)), f"--out {out}")
    if kind == "file":
        assert out.read_text() == "not a folder"


def test_a_folder_that_is_not_a_run_is_not_adopted(steady, tmp_path):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "results.csv").write_text("my own data\n")
    refused(invoke(*RUN, "--out", str(out)), "not a gfobench run", "'results.csv'")
    assert (out / "results.csv").read_text() == "my own data\n"
    assert sorted(os.listdir(out)) == ["results.csv"]


def test_a_second_run_on_a_locked_folder_names_the_holder(run_copy):
    with store.RunLock(run_copy):
        assert (run_copy / store.LOCK).read_text().strip() == str(os.getpid())
        refused(invoke(*RUN, "--out", str(run_copy)), "in use by another gfobench run",
                f"pid {os.getpid()}")
    result = invoke(*RUN, "--out", str(run_copy))
    assert result.exit_code == 0 and "2 of 2 units already done" in result.output


def test_two_runs_started_on_one_folder_the_second_refuses(steady, tmp_path):
    out = tmp_path / "run"
    first = subprocess.Popen(
        [str(GFOBENCH), "run", "--suite", "smoke", "--solvers", HANG, "--instances",
         "fivefinger-lr0.5", "--time-limit", "30", "--out", str(out)],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        lock = out / store.LOCK
        for _ in range(600):  # until the first run holds the lock and has begun
            if (out / store.RUN_JSON).exists() and lock.exists() and lock.read_text():
                break
            time.sleep(0.1)
        assert lock.read_text().strip() == str(first.pid)
        second = subprocess.run(
            [str(GFOBENCH), "run", "--suite", "smoke", "--solvers", HANG, "--instances",
             "fivefinger-lr0.5", "--time-limit", "30", "--out", str(out)],
            capture_output=True, text=True)
        assert second.returncode == 2, second.stderr
        assert second.stderr.strip() == (f"{out}: in use by another gfobench run (pid "
                                         f"{first.pid}); wait for it to end or choose "
                                         "another --out")
        assert first.poll() is None
    finally:
        first.kill()
        first.wait()
    # the first run may have journaled its quick units (the reference of the instance) by
    # now; the second wrote nothing, so no unit is in the journal twice
    journal = out / store.JOURNAL
    units = [json.loads(line)["unit"] for line in journal.read_bytes().splitlines()] \
        if journal.exists() else []
    assert len(units) == len(set(units))
    assert solve_key("fivefinger-lr0.5", HANG, "default") not in units  # killed while it hung


def test_a_refused_run_leaves_no_folder_behind(steady, tmp_path):
    out = tmp_path / "new"
    refused(invoke("run", "--suite", "smoke", "--instances", "nope", "--out", str(out)),
            "instance 'nope'")
    assert not out.exists()


# -- report and check: CSV and Parquet --------------------------------------------------

def test_report_falls_back_from_a_broken_parquet_to_the_csv(run_copy, tmp_path):
    (run_copy / "truth.parquet").write_bytes(b"PAR1 not parquet at all")
    result = invoke("report", str(run_copy), "-o", str(tmp_path / "report"))
    assert result.exit_code == 0, result.output
    assert "truth.parquet: unreadable" in result.output
    assert "read truth.csv instead" in result.output
    assert "truth.csv: unreadable" not in result.output


def test_check_falls_back_from_a_broken_parquet_to_the_csv(run_copy):
    (run_copy / "results.parquet").write_bytes(b"\x00" * 64)
    result = invoke("check", str(run_copy), "--baseline", str(run_copy))
    assert result.exit_code == 0, result.output
    assert "results.parquet: unreadable" in result.output and "ok:" in result.output


@pytest.mark.parametrize("command", ["report", "check"])
@pytest.mark.parametrize("cut", ["mid-row", "row-boundary"])
def test_a_truncated_csv_without_parquet_is_refused(run_copy, tmp_path, command, cut):
    (run_copy / "results.parquet").unlink()
    path = run_copy / "results.csv"
    data = path.read_bytes()
    if cut == "mid-row":
        path.write_bytes(data[:-10])
        message = "results.csv: truncated"
    else:
        path.write_bytes(data[: data.rstrip(b"\n").rfind(b"\n") + 1])
        message = "rows, the journal holds"
    args = {"report": ["report", str(run_copy), "-o", str(tmp_path / "report")],
            "check": ["check", str(run_copy), "--baseline", str(run_copy)]}[command]
    refused(invoke(*args), message)


def test_both_forms_broken_names_both(run_copy):
    (run_copy / "results.parquet").write_bytes(b"junk")
    path = run_copy / "results.csv"
    path.write_bytes(path.read_bytes()[:-10])
    refused(invoke("check", str(run_copy), "--baseline", str(run_copy)),
            "results.parquet: unreadable", "results.csv: truncated")


def test_the_documented_ranges_are_the_enforced_ones():
    text = (TESTS.parent / "docs" / "runs.md").read_text(encoding="utf-8")
    assert f"1 to {suite_run.REPEATS_MAX}" in text
    assert f"{suite_run.FORCED_JOBS_MAX}" in text and "--force-jobs" in text
    assert f"{suite_run.TIME_LIMIT_MAX_S:g} s" in text
