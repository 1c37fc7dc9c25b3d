"""The runner through the real command line: hung and segfaulting solvers become rows under
``-j 1`` and ``-j 2``, kill -9 and resume give the rows of an uninterrupted run, Dask on a
LocalCluster bound to 127.0.0.1, and the plan and the tracking series on their own.

Test-only solvers (``tests/fake_solvers.py``) are registered through the registry's
``GFOBENCH_EXTRA_SOLVERS`` hook; instances are load-ratio members (labels by construction),
so no ground-truth solves are needed.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from gfobench.benchmarks import plan as planning
from gfobench.benchmarks import runner, store, suites, worker
from gfobench.benchmarks.cli import app
from gfobench.problems import instances

TESTS = Path(__file__).resolve().parent
GFOBENCH = Path(sys.executable).parent / "gfobench"
FAKES = ("Steady", "Hanging", "Crashing")
STEADY, HANG, SEGFAULT = "margin:test-steady", "margin:test-hang", "margin:test-segfault"
#: two feasible and one infeasible instance, labels by construction
INSTANCES = "fivefinger-lr0.5,fivefinger-lr0.9,fivefinger-lr2"
#: the columns an interrupted and resumed run must reproduce (not timings or workers)
VERDICT = ["unit", "instance", "solver", "settings", "repeat", "warm", "status", "objective",
           "check_passed", "certificate_verified", "label", "ratio"]


@pytest.fixture
def fakes(monkeypatch):
    """The fake solvers, registered here and (through the environment) in the workers."""
    monkeypatch.syspath_prepend(str(TESTS))
    import fake_solvers

    fake_solvers.register(monkeypatch, *FAKES)

def invoke(*args: str):
    result = CliRunner().invoke(app, list(args))
    assert result.exception is None or isinstance(result.exception, SystemExit), result.output
    return result


@pytest.mark.parametrize("jobs", ["1", "2"])
def test_hung_and_segfaulting_solvers_become_rows(fakes, tmp_path, jobs):
    out = tmp_path / "run"
    result = invoke("run", "--suite", "smoke", "--solvers", f"{STEADY},{HANG},{SEGFAULT}",
                    "--instances", "fivefinger-lr0.5", "--time-limit", "0.5", "-j", jobs,
                    "--force-jobs", "--out", str(out))
    assert result.exit_code == 0, result.output
    assert f"run: {out}" in result.output
    df = store.load_run(out).results.set_index("solver")
    assert sorted(df.index) == sorted([STEADY, HANG, SEGFAULT])
    assert df.loc[HANG, "status"] == "timeout"
    assert "passed its time limit" in df.loc[HANG, "message"]
    assert df.loc[SEGFAULT, "status"] == "failed"
    assert "SIGSEGV" in df.loc[SEGFAULT, "message"]
    assert df.loc[STEADY, "status"] == "optimal" and df.loc[STEADY, "objective"] == 5.0
    assert set(df["parallel"]) == {int(jobs)}
    meta = json.loads((out / "run.json").read_text())
    assert meta["parallel_timings"] is (jobs == "2")
    assert meta["executor"]["kind"] == ("serial" if jobs == "1" else "joblib")
    assert meta["finished"] is not None
    if jobs == "2":
        assert "in parallel" in result.output


def cli(out: Path, *extra: str) -> list[str]:
    return [str(GFOBENCH), "run", "--suite", "smoke",
            "--solvers", STEADY, "--instances", INSTANCES, "--repeats", "2", "--out", str(out),
            *extra]


def verdicts(out: Path) -> pd.DataFrame:
    df = store.load_run(out).results[VERDICT]
    return df.sort_values(["unit", "warm", "repeat"]).reset_index(drop=True)


def test_kill_and_resume_give_the_rows_of_an_uninterrupted_run(fakes, tmp_path):
    env = {**os.environ, "GFOBENCH_TEST_SLEEP": "0.3"}
    whole, resumed = tmp_path / "whole", tmp_path / "resumed"
    subprocess.run(cli(whole), env=env, check=True, capture_output=True, timeout=120)
    proc = subprocess.Popen(cli(resumed), env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    journal = resumed / store.JOURNAL
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and proc.poll() is None:
        if journal.exists() and journal.read_text().count("\n") >= 1:
            break
        time.sleep(0.05)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    finished = journal.read_text().count("\n")
    # 3 solve units, then 3 reference units (one per instance × formulation)
    assert 1 <= finished < 6, "the run was not interrupted in the middle"
    with open(journal, "a") as handle:  # a write torn by the kill
        handle.write('{"unit": "solve|fivefinger-lr2|margin:test-ste')
    done = subprocess.run(cli(resumed), env=env, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert f"{finished} of 6 units already done" in done.stderr
    assert "dropped a torn last journal line" in done.stderr
    records = store.Journal(journal).records()
    assert len(records) == len({r["unit"] for r in records}) == 6
    pd.testing.assert_frame_equal(verdicts(resumed), verdicts(whole))
    assert len(verdicts(whole)) == 3 * 2


def test_resume_with_other_options_is_refused(fakes, tmp_path):
    out = tmp_path / "run"
    assert invoke("run", "--suite", "smoke", "--solvers", STEADY, "--instances",
                  "fivefinger-lr0.5", "--out", str(out)).exit_code == 0
    result = invoke("run", "--suite", "smoke", "--solvers", STEADY, "--instances",
                    "fivefinger-lr0.9", "--out", str(out))
    assert result.exit_code == 2
    assert "instances: the run was made with ['fivefinger-lr0.5']" in result.output
    again = invoke("run", "--suite", "smoke", "--solvers", STEADY, "--instances",
                   "fivefinger-lr0.5", "--out", str(out))
    # its solve unit and its reference unit
    assert again.exit_code == 0 and "2 of 2 units already done" in again.output


def test_dask_local_cluster(fakes, tmp_path):
    from distributed import LocalCluster

    out = tmp_path / "run"
    with LocalCluster(n_workers=1, threads_per_worker=2, processes=False, protocol="tcp",
                      host="127.0.0.1", dashboard_address=None) as cluster:
        assert cluster.scheduler_address.startswith("tcp://127.0.0.1:")
        result = invoke("run", "--suite", "smoke", "--solvers", f"{STEADY},{SEGFAULT}",
                        "--instances", INSTANCES, "--dask", cluster.scheduler_address,
                        "--out", str(out))
    assert result.exit_code == 0, result.output
    df = store.load_run(out).results
    assert len(df) == 6
    assert set(df.loc[df["solver"] == STEADY, "status"]) == {"optimal"}
    assert set(df.loc[df["solver"] == SEGFAULT, "status"]) == {"failed"}
    assert df["worker"].str.startswith("dask-").all()
    assert set(df["parallel"]) == {2}
    meta = json.loads((out / "run.json").read_text())
    assert meta["executor"]["kind"] == "dask" and meta["parallel_timings"] is True


@pytest.mark.parametrize(("args", "message"), [
    (["--suite", "nope"], "--suite: 'nope': must be one of smoke"),
    (["--solvers", "margin:nope"], "--solvers: 'margin:nope': no such solver"),
    (["--instances", "sphere-n1-s0"], "--instances: unknown instance 'sphere-n1-s0' (n must"),
    (["--settings", "medium"], "--settings: 'medium': must be one of"),
    (["--repeats", "0"], "--repeats: must be from 1 to 1000"),
    (["--family", "torus"], "--family: 'torus': must be one of"),
    (["-j", "0"], "-j: must be ≥ 1"),
    (["--dask", "local:x"], "--dask: 'local:x': local:N needs N ≥ 1"),
])
def test_bad_options_exit_2_with_one_line(tmp_path, args, message):
    result = invoke("run", "--suite", "smoke", *args, "--out", str(tmp_path / "run"))
    assert result.exit_code == 2
    assert message in result.output
    assert "Traceback" not in result.output
    assert len(result.output.strip().splitlines()) == 1


def test_plan_merges_sections_and_lists_unsupported(fakes):
    suite = suites.Suite("t", "test", (
        suites.SuiteSection("agreement", ("fivefinger-lr0.5", "twodisk-soft")),
        suites.SuiteSection("perf", ("fivefinger-lr0.5",), repeats=3, warm=True),
    ))
    request = planning.Request("t", solvers=(STEADY, "pyramid-qp:osqp"))
    plan = planning.plan(suite, request, "rid")
    units = {u.key: u for u in plan.units}
    unit = units[planning.solve_key("fivefinger-lr0.5", STEADY, "default")]
    assert (unit.repeats, unit.warm) == (3, True)
    assert unit.schedule() == [(0, False), (1, False), (2, False), (0, True), (1, True),
                               (2, True)]
    assert unit.meta["sections"] == "agreement;perf"
    assert unit.meta["label"] == "feasible" and unit.meta["ratio"] == 0.5
    assert unit.meta["family"] == "builtin" and unit.meta["base"] == "fivefinger"
    assert ("twodisk-soft", "pyramid-qp:osqp") in plan.unsupported
    assert planning.truth_key("twodisk-soft") in units
    assert planning.truth_key("fivefinger-lr0.5") not in units
    assert plan.solvers[STEADY] == "test"


def test_plan_narrows_and_widens():
    suite = suites.SUITES["smoke"]
    plan = planning.plan(suite, planning.Request("smoke", solvers=("margin:clarabel",),
                                             instances=("twodisk-rest", "sphere-n4-s2")), "r")
    solves = {u.meta["instance"]: u.meta["sections"] for u in plan.units if u.kind == "solve"}
    assert solves == {"twodisk-rest": "paper;perf", "sphere-n4-s2": "agreement"}
    assert not [u for u in plan.units if u.kind == "tracking"]
    family = planning.plan(suite, planning.Request("smoke", solvers=("margin:clarabel",),
                                               family="sphere"), "r")
    names = {u.meta["instance"] for u in family.units}
    assert names and all(n.startswith("sphere-") for n in names)


def test_the_run_compiles_the_kernels_its_units_need(fakes):
    """Before any worker starts, a run warms up each compiled solver once (the first
    settings a unit gives it) and the tracker when a unit tracks; a plan of uncompiled
    solvers starts no compile process."""
    grasp = instances.build(planning.TRACKING_INSTANCE)
    meta = planning.instance_meta(planning.TRACKING_INSTANCE, grasp)

    def unit(kind, solver, settings="default", **extra):
        return planning.Unit(f"{kind}|{solver}|{settings}", kind, planning.TRACKING_INSTANCE,
                             solver, settings, meta=meta, **extra)

    units = [unit("solve", "barrier:newton", "low"), unit("solve", "barrier:newton"),
             unit("solve", "margin:clarabel"), unit("truth", planning.TRUTH_SOLVER, "high"),
             unit("reference", "lmi-logdet", "high"), unit("solve", STEADY),
             unit("reference", "barrier", "high"), unit("solve", "barrier:newton-phase1")]
    assert worker.compile_targets(units) == [("barrier:newton", "low"),
                                             ("barrier:newton-phase1", "default")]
    tracking = planning.Unit(planning.tracking_key("w1", 0.05, "predictor"), "tracking",
                             planning.TRACKING_INSTANCE, profile="w1", dt=0.05,
                             law="predictor", meta=meta)
    assert worker.compile_targets([tracking, unit("solve", STEADY)]) == [("tracking", "")]
    serial = runner.Executor("serial")
    assert runner.compile_ahead([unit("solve", STEADY)], serial) == []
    assert runner.compile_ahead(units, runner.Executor("dask", 2, "local:2")) == []


def test_the_compile_processes_take_one_target_each_the_last_the_rest():
    a, b, c = ("barrier:newton", "default"), ("barrier:newton-phase1", "default"), ("tracking", "")
    assert runner.compile_groups([a, b, c], 2) == [[a], [b, c]]
    assert runner.compile_groups([a, b, c], 1) == [[a, b, c]]
    assert runner.compile_groups([a, b, c], 8) == [[a], [b], [c]]
    assert runner.compile_groups([c], 2) == [[c]]


@pytest.mark.parametrize("cpus", [1, 2])
def test_a_failed_compile_names_its_last_line(monkeypatch, cpus):
    """One process or two (each target failing on its own): the error is the first
    target's last line of stderr."""
    monkeypatch.setattr(runner, "compile_targets", lambda units: [("barrier:nowhere", "low"),
                                                                  ("barrier:elsewhere", "low")])
    monkeypatch.setattr(runner.os, "cpu_count", lambda: cpus)
    with pytest.raises(RuntimeError, match="nowhere"):
        runner.compile_ahead([], runner.Executor("serial"))


def _children(pid: int) -> list[int]:
    """The live (not zombie) processes whose parent is ``pid``, from /proc."""
    found = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            state, ppid = stat.read_text().rsplit(")", 1)[1].split()[:2]
        except (OSError, ValueError):
            continue
        if int(ppid) == pid and state != "Z":
            found.append(int(stat.parent.name))
    return found


def _alive(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def test_compile_processes_end_when_their_parent_is_terminated(fakes):
    """``kill`` (SIGTERM) of a process compiling ahead ends its compile processes too; the
    stand-in target is the steady fake solver, whose warm-up sleeps."""
    parent = subprocess.Popen(
        [sys.executable, "-c", "from gfobench.benchmarks import runner; "
         f"runner.compile_in_processes([({STEADY!r}, 'default')])"],
        env={**os.environ, "GFOBENCH_TEST_SLEEP": "600"})
    deadline = time.monotonic() + 60
    children: list[int] = []
    while not children and time.monotonic() < deadline and parent.poll() is None:
        time.sleep(0.1)
        children = _children(parent.pid)
    try:
        assert children, "no compile process started"
        time.sleep(2.0)  # the child is past its start-up (its imports) and asleep
        parent.terminate()
        parent.wait(timeout=30)
        deadline = time.monotonic() + 30
        while any(map(_alive, children)) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert not any(map(_alive, children)), "a compile process outlived its parent"
    finally:
        for pid in filter(_alive, children):
            os.kill(pid, signal.SIGKILL)


def test_compiling_ahead_says_so_in_one_plain_line_when_stderr_is_no_terminal(
        monkeypatch, capsys):
    from gfobench.benchmarks import suite_run

    for name in ("FORCE_COLOR", "TTY_COMPATIBLE"):
        monkeypatch.delenv(name, raising=False)
    compiled = []
    monkeypatch.setattr(runner, "compile_in_processes", compiled.append)
    suite_run._compile_ahead([], runner.Executor("serial"))  # nothing to compile
    assert capsys.readouterr().err == ""
    monkeypatch.setattr(runner, "compile_targets", lambda units: [("barrier:newton", "low")])
    suite_run._compile_ahead([], runner.Executor("serial"))
    assert compiled == [[("barrier:newton", "low")]]
    lines = capsys.readouterr().err.splitlines()
    assert lines[0] == suite_run.COMPILING
    assert lines[1].startswith("kernels of barrier:newton ready in")


def test_fake_solvers_know_the_warm_up_instances(fakes):
    import fake_solvers

    assert fake_solvers.WARMUP_INSTANCES == worker.WARMUP_INSTANCES


def test_suites_are_well_formed():
    assert {"smoke", "default", "agreement", "feasibility", "scaling", "perf",
            "tracking"} <= set(suites.SUITES)
    for name in ("smoke", "default"):
        suite = suites.SUITES[name]
        assert {s.name for s in suite.sections} == set(suites.SECTION_NAMES)
        assert suite.tracking is not None
    default = suites.SUITES["default"]
    generated = [n for s in default.sections if s.name == "agreement"
                 for n in suites.instance_names(s) if n not in suites.BUILTINS]
    assert len(generated) == 60 + len(suites.MODEL_MEMBERS)
    assert all(int(n.split("-n")[1].split("-")[0]) <= 32 for n in generated)
    ratios = {float(n.rsplit("-lr", 1)[1]) for s in suites.SUITES["feasibility"].sections
              for n in suites.instance_names(s)}
    assert ratios == set(suites.FEASIBILITY_RATIOS)
    sizes = [int(n.split("-n")[1].split("-")[0]) for s in suites.SUITES["scaling"].sections
             for n in suites.instance_names(s)]
    assert min(sizes) == 2 and max(sizes) == 256
    assert suites.SUITES["tracking"].tracking.dts == (0.05, 0.001)


def test_tracking_series_columns():

    grasp = instances.build("twodisk-rest")
    unit = planning.Unit("tracking|w1|0.05|paper", "tracking", "twodisk-rest", profile="w1",
                         dt=0.05, law="paper", meta={"instance": "twodisk-rest"})
    times = np.array([0.0, 0.05])
    wrenches = np.zeros((2, 6))
    wrenches[1, 2] = -10.0
    t = np.array([[7.0, 0.0, 0.0, -7.0, 0.0, 0.0], [8.0, 0.0, 3.0, -6.0, 4.0, 0.0]])
    tracked = SimpleNamespace(forces=t, grad_norm=np.array([0.0, 1e-3]),
                              update_time_s=np.array([1e-5, 2e-5]), zeta=np.array([0.0, 2.0]))
    exact = np.array([[7.3807, 0.0, 0.0, -7.3807, 0.0, 0.0], np.full(6, np.nan)])
    series = worker.tracking_series(unit, grasp, times, wrenches, tracked, exact)
    assert len(series["samples"]["time"]) == 2 and len(series["per_contact"]["normal_force"]) == 4
    df = store.frame(store.series_frame(unit.key, series), store.TRACKING_COLUMNS)
    assert len(df) == 4
    assert df["contact"].tolist() == [0, 1, 0, 1]
    assert df["normal_force"].tolist() == [7.0, 7.0, 8.0, 6.0]
    assert df["force_norm"].tolist() == pytest.approx([7.0, 7.0, np.hypot(8, 3),
                                                       np.hypot(6, 4)])
    assert df["squeeze"].tolist() == [7.0, 7.0, 7.0, 7.0]
    assert df["exact_squeeze"].iloc[0] == pytest.approx(7.3807)
    assert df["exact_squeeze"].iloc[2:].isna().all()
    assert df["wrench_2"].tolist() == [0.0, 0.0, -10.0, -10.0]
    assert df["zeta"].tolist() == [0.0, 0.0, 2.0, 2.0]
    assert set(df["law"]) == {"paper"} and set(df["dt"]) == {0.05}
    assert set(df["unit"]) == {unit.key} and set(df["instance"]) == {"twodisk-rest"}


@pytest.mark.parametrize("solver_id", ["barrier:clarabel", "barrier:clarabel-direct",
                                       "margin:ipopt"])
def test_cold_solves_build_their_model_and_warm_ones_reuse_it(solver_id, monkeypatch):
    """Every cold solve of a unit runs on a fresh solver instance (its setup builds the
    model, whatever ran before in the worker); the warm ones re-solve the first cold
    solve's model. The unit runs in this process, its messages collected."""
    from gfobench.solvers.base import Solver

    built = []
    solve = Solver.solve

    def spied_solve(self, grasp, *args, **kwargs):
        result = solve(self, grasp, *args, **kwargs)
        built.append((grasp.name, result.info["model_built"]))
        return result

    monkeypatch.setattr(Solver, "solve", spied_solve)
    state = worker._WorkerState()
    sent = []
    conn = SimpleNamespace(send=sent.append)
    for name in ("twodisk-rest", "twodisk-w1"):  # one structure: a shared cache would hit
        grasp = instances.build(name)
        unit = planning.Unit(planning.solve_key(name, solver_id, "default"), "solve", name,
                             solver=solver_id, settings="default", repeats=2, warm=True,
                             time_limit=60.0, meta=planning.instance_meta(name, grasp))
        worker._run_solve(unit, conn, state)
    timed = [entry for entry in built if entry[0] in ("twodisk-rest", "twodisk-w1")]
    assert timed[-8:] == [("twodisk-rest", True), ("twodisk-rest", True),
                          ("twodisk-rest", False), ("twodisk-rest", False),
                          ("twodisk-w1", True), ("twodisk-w1", True),
                          ("twodisk-w1", False), ("twodisk-w1", False)]
    rows = [message[1] for message in sent if message[0] == "row"]
    assert [(r["repeat"], r["warm"]) for r in rows] == [(0, False), (1, False), (0, True),
                                                       (1, True)] * 2
    assert all(r["status"] == "optimal" for r in rows)


def test_a_tracking_unit_runs_in_a_worker(tmp_path):

    grasp = instances.build(planning.TRACKING_INSTANCE)
    unit = planning.Unit(planning.tracking_key("w1", 0.05, "predictor"), "tracking",
                         planning.TRACKING_INSTANCE, profile="w1", dt=0.05, law="predictor",
                         time_limit=120.0,
                         meta=planning.instance_meta(planning.TRACKING_INSTANCE, grasp))
    with runner.Supervisor("t", 1, tmp_path / "workers.log") as supervisor:
        record = supervisor.run(unit)
    assert record["error"] is None and record["rows"] == []
    df = store.tables([record])["tracking"]
    assert len(df) == 501 * 2
    assert set(df["profile"]) == {"w1"} and set(df["law"]) == {"predictor"}
    at_rest = df[df["time"] < 15.0]
    assert at_rest["exact_squeeze"].to_numpy() == pytest.approx(7.3807, abs=1e-4)
    assert (df["squeeze"] - df["exact_squeeze"]).abs().max() < 1.0
    assert df["update_time_s"].gt(0).all() and df["zeta"].isna().all()
