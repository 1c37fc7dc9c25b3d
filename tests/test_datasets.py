"""Users' grasp files in runs, through the real command line: ``--dataset DIR`` (a folder
of ten hand-written files: hard, soft, frictionless and mixed contacts, three infeasible),
files and globs in ``--instances``, refusals before anything runs, resuming after a file
changed, and the report's section on them."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from gfobench.benchmarks import datasets, plan, suites
from gfobench.problems import load

DATA = Path(__file__).parent / "data" / "dataset"
#: solvers without a JIT to warm up: one exact SOCP, one linearized LP that supports
#: hard and frictionless contacts only
SOLVERS = "margin:clarabel,pyramid-lp:highs"
#: the ground truth of each file, by hand: the two-finger pinch of 2 kg needs a normal
#: force of 19.62 / (2 · 0.8) = 12.3 N > fmax 10 N at both fingers; the 5 kg box has two
#: frictionless contacts under it, at most 2 · 10 N < 49 N; the five fingers with μ 0.1
#: cannot lift 3 kg (margin −0.65 N); the others hold their loads with margin ≥ 0.95 N
LABELS = {
    "pinch-hard": "feasible", "pinch-heavy": "infeasible", "pinch-soft": "feasible",
    "tripod-soft": "feasible", "box-frictionless12": "feasible",
    "box-frictionless12-heavy": "infeasible", "mixed-hard-soft": "feasible",
    "palm-frictionless": "feasible", "fivefinger-slippery": "infeasible",
    "mixed-all": "feasible",
}


def _gfobench(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    exe = Path(sys.executable).parent / "gfobench"
    return subprocess.run([str(exe), *args], cwd=cwd, capture_output=True, text=True,
                          timeout=600)


@pytest.fixture(scope="module")
def dataset_run(tmp_path_factory):
    """A run of the ten files with two solvers, and its report."""
    root = tmp_path_factory.mktemp("dataset")
    shutil.copytree(DATA, root / "grasps")
    done = _gfobench("run", "--dataset", "grasps", "--solvers", SOLVERS, "--out", "run",
                     cwd=root)
    assert done.returncode == 0, done.stderr
    report = _gfobench("report", "run", cwd=root)
    assert report.returncode == 0, report.stderr
    return root


def test_the_folder_holds_ten_files_of_every_contact_model():
    grasps = [load(f) for f in sorted(DATA.glob("*.json"))]
    assert sorted(g.name for g in grasps) == sorted(LABELS)
    assert set().union(*(g.model_names for g in grasps)) == {"hard", "soft", "frictionless"}
    assert any(len(g.model_names) == 3 for g in grasps)


def test_a_dataset_run_labels_and_reports_every_instance(dataset_run):
    results = pd.read_csv(dataset_run / "run" / "results.csv")
    assert set(results["instance"]) == set(LABELS)
    assert (results["family"] == "user").all() and (results["sections"] == "dataset").all()
    labels = results.drop_duplicates("instance").set_index("instance")["label"]
    assert labels.to_dict() == LABELS
    hashes = results.drop_duplicates("instance").set_index("instance")["instance_hash"]
    for file in DATA.glob("*.json"):
        grasp = load(file)
        assert hashes[grasp.name] == grasp.content_hash
    table = pd.read_csv(dataset_run / "run" / "report" / "dataset.csv")
    assert table.set_index("instance")["label"].to_dict() == LABELS
    rows = table.set_index("instance")
    assert rows.loc["pinch-soft", "pyramid-lp:highs"] == "not run"
    assert rows.loc["pinch-heavy", "margin:clarabel"] == "infeasible (verified)"
    assert rows.loc["pinch-hard", "pyramid-lp:highs"] == "optimal"
    assert rows.loc["pinch-hard", "file"] == "grasps/pinch-hard.json"
    html = (dataset_run / "run" / "report" / "index.html").read_text()
    assert all(name in html for name in LABELS)


def test_resuming_after_a_file_changed_is_refused_with_the_file_named(dataset_run):
    root = dataset_run
    again = _gfobench("run", "--dataset", "grasps", "--solvers", SOLVERS, "--out", "run",
                      cwd=root)
    assert again.returncode == 0 and "already done" in again.stderr
    path = root / "grasps" / "pinch-hard.json"
    text = path.read_text()
    path.write_text(text.replace('"fmax": 10', '"fmax": 11', 1))
    try:
        refused = _gfobench("run", "--dataset", "grasps", "--solvers", SOLVERS, "--out",
                            "run", cwd=root)
    finally:
        path.write_text(text)
    assert refused.returncode == 2
    lines = refused.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("grasps/pinch-hard.json: changed since")


def _copy(tmp_path: Path) -> Path:
    folder = tmp_path / "grasps"
    shutil.copytree(DATA, folder)
    return folder


def test_a_bad_file_stops_the_run_before_any_solve(tmp_path):
    folder = _copy(tmp_path)
    data = json.loads((folder / "pinch-hard.json").read_text())
    data["name"], data["contacts"][1]["mu"] = "pinch-bad", -0.5
    (folder / "pinch-bad.json").write_text(json.dumps(data))
    done = _gfobench("run", "--dataset", "grasps", "--solvers", SOLVERS, "--out", "run",
                     cwd=tmp_path)
    assert done.returncode == 2
    assert done.stderr.strip().splitlines() == [
        "grasps/pinch-bad.json: contacts[1].mu: must be > 0 (got -0.5)"]
    assert not (tmp_path / "run").exists()


def test_name_clashes_are_refused(tmp_path):
    folder = _copy(tmp_path)
    data = json.loads((folder / "pinch-hard.json").read_text())
    (folder / "pinch-copy.json").write_text(json.dumps(data))
    (folder / "twodisk.json").write_text(json.dumps({**data, "name": "twodisk-rest"}))
    (folder / "member.json").write_text(json.dumps({**data, "name": "box-soft-n4-s1"}))
    done = _gfobench("run", "--dataset", "grasps", "--out", "run", cwd=tmp_path)
    assert done.returncode == 2 and not (tmp_path / "run").exists()
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 3
    assert any(line.startswith("grasps/pinch-hard.json: name: 'pinch-hard' is also the name "
                               "in grasps/pinch-copy.json") for line in lines)
    assert any(line.startswith("grasps/twodisk.json: name: 'twodisk-rest' is a built-in")
               for line in lines)
    assert any(line.startswith("grasps/member.json: name: 'box-soft-n4-s1' has the form")
               for line in lines)


def test_a_run_records_the_versions_of_the_solvers_it_runs_only(tmp_path, monkeypatch):
    """A dataset run's solvers are the core formulations' (not every installed one, which
    ``compare`` would list as differences of environment), with the truth solver and the
    reference methods."""
    from gfobench.benchmarks.references import METHODS
    from gfobench.solvers.registry import installed

    monkeypatch.chdir(tmp_path)
    _copy(tmp_path)
    made = plan.plan(suites.SUITES["dataset"], plan.Request("dataset", dataset="grasps"), "t")
    solved = {u.solver for u in made.units if u.kind in ("solve", "truth")}
    methods = {m for u in made.units if u.kind == "reference" for m in METHODS[u.solver]
               if installed(m)}
    assert set(made.solvers) == solved | methods
    assert not any(s.startswith("minmax-") for s in made.solvers)


def test_globs_and_names_in_instances_make_units_workers_can_rebuild(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    _copy(tmp_path)
    request = plan.Request("smoke", ("margin:clarabel",), ("grasps/pinch-*.json",
                                                           "twodisk-rest"))
    made = plan.plan(suites.SUITES["smoke"], request, "test")
    units = {u.key: u for u in made.units}
    names = {u.instance for u in units.values() if u.kind == "solve"}
    assert names == {"pinch-hard", "pinch-heavy", "pinch-soft", "twodisk-rest"}
    truth = {u.instance for u in units.values() if u.kind == "truth"}
    assert truth == {"pinch-hard", "pinch-heavy", "pinch-soft", "twodisk-rest"}
    for unit in units.values():
        if unit.instance.startswith("pinch"):
            grasp = datasets.rebuild(unit.document, unit.file)
            assert grasp.content_hash == unit.meta["instance_hash"]
            assert unit.meta["family"] == "user" and "agreement" in unit.meta["sections"]
        else:
            assert unit.document is None and unit.file == ""
    assert [f["file"] for f in made.user_files] == [
        "grasps/pinch-hard.json", "grasps/pinch-heavy.json", "grasps/pinch-soft.json"]
    with pytest.raises(plan.PlanError) as error:
        plan.plan(suites.SUITES["smoke"], plan.Request("smoke", instances=("nothing/*.json",)),
                  "test")
    assert error.value.faults == ["--instances: 'nothing/*.json': no file matches"]
