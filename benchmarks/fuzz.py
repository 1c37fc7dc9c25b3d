"""Fuzzing the grasp-file readers: mutated files through ``validate``, ``analyze`` and
``solve``.

:func:`mutate` turns a valid ``gfobench.grasp/1`` document into the bytes of a damaged file
(a value, a key, a type, the structure or the raw bytes changed); the test suite drives it
with hypothesis in-process, and ``python -m gfobench.benchmarks.fuzz`` runs a campaign
through the real command line, in batches::

    python -m gfobench.benchmarks.fuzz --files 100000 --batch 1000 --out /tmp/fuzz

Each batch is one ``gfobench validate`` call on all its files, then one ``gfobench analyze
--json`` and one ``gfobench solve --json`` call on the files that validated. A batch
passes when every call exits 0, 1 or 2 within the time limit, prints no traceback, every
stderr line is one fault naming one of the files, and every file is answered (``F: ok``
or its fault lines; one analysis and one solve record per valid file). The campaign
prints one line per batch and a total, and exits 1 if any batch failed.
"""

from __future__ import annotations

import json
import math
import random
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

#: built-in instances the mutations start from (a hand, soft and frictionless contacts,
#: a family member with many contacts)
SEEDS = ("twodisk-rest", "twodisk-soft", "nosecone", "fivefinger", "sphere-n8-s1")
#: the solver of the campaign's and the test's ``solve`` calls
FUZZ_SOLVER = "barrier:newton"
#: replacement values of a value mutation; ``RAW`` entries are spliced in as JSON text
RAW_PREFIX = "@@raw:"
VALUES: tuple = (
    0, -1, 1, 0.5, 2, 1e-320, 1e-31, 1e-12, 1e6, 1e12, 1e200, 1e300, -1e300, 1e308, -1e308,
    math.nan, math.inf, -math.inf, True, False, None, "", "1", "hard", "soft", "frictionless",
    "m", "mm", "N", "a\nb\x1b[31m", "\u202e\u0000", [], {}, [0], [1, 2, 3], [0, 0, 0],
    [1, 0, 0], [[1, 0], [0, 1]], {"": 1}, {"a": None},
    RAW_PREFIX + "9" * 4301, RAW_PREFIX + "-" + "9" * 5000, RAW_PREFIX + "1e400",
    RAW_PREFIX + "[" * 5000 + "]" * 5000, RAW_PREFIX + "[" * 900 + "]" * 900,
)
#: replacement keys of a key mutation
KEYS = ("", " ", "frition", "mu ", "a\nb", "\x00", "\u00e9", "k" * 300, "contacts", "hand")
#: the kinds of mutation, each equally likely
KINDS = ("value", "scale", "key", "drop", "type", "structure", "bytes")


def seed_documents() -> list[dict]:
    """The ``gfobench.grasp/1`` documents of :data:`SEEDS` (SI units)."""
    from gfobench.problems import instances, io

    return [io.to_dict(instances.build(name)) for name in SEEDS]


def _paths(node, prefix=()) -> list[tuple]:
    """Every path (a tuple of keys and indices) to a node under ``node``, itself first."""
    out = [prefix]
    if isinstance(node, dict):
        for key, value in node.items():
            out += _paths(value, (*prefix, key))
    elif isinstance(node, list):
        for k, value in enumerate(node):
            out += _paths(value, (*prefix, k))
    return out


def _get(doc, path: tuple):
    for key in path:
        doc = doc[key]
    return doc


def _set(doc, path: tuple, value):
    if not path:
        return value
    _get(doc, path[:-1])[path[-1]] = value
    return doc


def _dumps(doc) -> str:
    """JSON text of ``doc``, :data:`RAW_PREFIX` strings spliced in as raw JSON text."""
    text = json.dumps(doc)
    while RAW_PREFIX in text:
        start = text.index('"' + RAW_PREFIX)
        end = text.index('"', start + 1)
        text = text[:start] + text[start + 1 + len(RAW_PREFIX):end] + text[end + 1:]
    return text


def _mutate_bytes(rng: random.Random, data: bytes) -> bytes:
    """One raw-byte damage: a flip, an insertion, a deletion, a cut, a BOM, bad UTF-8."""
    kind = rng.randrange(6)
    at = rng.randrange(len(data) + 1)
    if kind == 0 and data:
        at = min(at, len(data) - 1)
        return data[:at] + bytes([data[at] ^ (1 << rng.randrange(8))]) + data[at + 1:]
    if kind == 1:
        return data[:at] + bytes(rng.randrange(256) for _ in range(rng.randrange(1, 8))) + data[at:]
    if kind == 2:
        return data[:at] + data[at + rng.randrange(1, 16):]
    if kind == 3:
        return data[:at]
    if kind == 4:
        return b"\xef\xbb\xbf" + data
    return data[:at] + b"\xff\xfe\xc0\x80" + data[at:]


def mutate(rng: random.Random, doc: dict, rounds: int = 1) -> bytes:
    """The bytes of ``doc`` after ``rounds`` random mutations (``doc`` is not changed)."""
    doc = json.loads(json.dumps(doc))
    byte_rounds = 0
    for _ in range(rounds):
        kind = rng.choice(KINDS)
        paths = _paths(doc)
        path = rng.choice(paths)
        node = _get(doc, path)
        if kind == "value":
            doc = _set(doc, path, rng.choice(VALUES))
        elif kind == "scale" and isinstance(node, (int, float)) and not isinstance(node, bool):
            doc = _set(doc, path, node * rng.choice((-1, 0.5, 2, 10, 1e-3, 1e3, 1e-9, 1e9)))
        elif kind == "key" and isinstance(node, dict) and node:
            old = rng.choice(list(node))
            node[rng.choice(KEYS)] = node.pop(old)
        elif kind == "drop" and isinstance(node, (dict, list)) and node:
            if isinstance(node, dict):
                node.pop(rng.choice(list(node)))
            else:
                node.pop(rng.randrange(len(node)))
        elif kind == "type":
            doc = _set(doc, path, rng.choice(([node], {"x": node}, json.dumps(node), None)))
        elif kind == "structure" and isinstance(node, list) and node:
            k = rng.randrange(len(node))
            node.insert(k, json.loads(json.dumps(node[k])))
        elif kind == "bytes":
            byte_rounds += 1
    text = _dumps(doc)
    if rng.random() < 0.05:
        text = text.replace('{"', '{"name": "twice", "', 1)  # a key given twice
    data = text.encode()
    for _ in range(byte_rounds):
        data = _mutate_bytes(rng, data)
    return data


@dataclass
class Verdict:
    """What one command call did with its files; ``problems`` empty when it passed."""

    answered: set[str] = field(default_factory=set)
    problems: list[str] = field(default_factory=list)


def judge_lines(files: list[str], stdout: str, stderr: str, exit_code: int,
                allowed_codes: tuple[int, ...]) -> Verdict:
    """Check one call's output: allowed exit code, no traceback, every stderr line a
    fault of one of ``files``; ``answered`` holds the files named on stderr."""
    verdict = Verdict()
    if exit_code not in allowed_codes:
        verdict.problems.append(f"exit code {exit_code}")
    if "Traceback" in stdout or "Traceback" in stderr:
        verdict.problems.append("a traceback")
    names = set(files)
    for line in stderr.splitlines():
        file = next((f for f in _prefixes(line) if f in names), None)
        if file is None:
            verdict.problems.append(f"a stderr line naming no file: {line[:120]!r}")
        else:
            verdict.answered.add(file)
    return verdict


def _prefixes(line: str) -> list[str]:
    """Every prefix of ``line`` that ends before a ``": "``."""
    return [line[:k] for k in range(len(line)) if line.startswith(": ", k)]


def _run(args: list[str], timeout: float) -> tuple[int | None, str, str]:
    """Exit code (None on a hang: killed at ``timeout``), stdout and stderr of a call."""
    try:
        done = subprocess.run(args, capture_output=True, text=True, errors="replace",
                              timeout=timeout)
    except subprocess.TimeoutExpired:
        return None, "", ""
    return done.returncode, done.stdout, done.stderr


def run_batch(gfobench: str, files: list[str], timeout: float) -> tuple[list[str], dict]:
    """Validate, analyze and solve one batch through the command line; the problems found
    and counts (files, valid, refusals, analyses, solves, hangs)."""
    problems, hangs = [], 0
    code, out, err = _run([gfobench, "validate", *files], timeout)
    if code is None:
        return [f"validate of {len(files)} files hung"], {"hangs": 1}
    verdict = judge_lines(files, out, err, code, (0, 2))
    valid = [line[: -len(": ok")] for line in out.splitlines() if line.endswith(": ok")]
    unanswered = set(files) - verdict.answered - set(valid)
    both = verdict.answered & set(valid)
    problems += [f"validate: {p}" for p in verdict.problems]
    problems += [f"validate: {f} not answered" for f in sorted(unanswered)]
    problems += [f"validate: {f} both ok and faulty" for f in sorted(both)]
    counts = {"files": len(files), "valid": len(valid), "refused": len(verdict.answered)}
    if valid:
        for command, extra, key in (("analyze", [], "analyzed"),
                                    ("solve", ["--solver", FUZZ_SOLVER], "solved")):
            code, out, err = _run([gfobench, command, *valid, "--json", *extra], timeout)
            if code is None:
                problems.append(f"{command} of {len(valid)} files hung")
                hangs += 1
                continue
            verdict = judge_lines(valid, out, err, code, (0, 1))
            problems += [f"{command}: {p}" for p in verdict.problems]
            records = [json.loads(line) for line in out.splitlines() if line.strip()]
            if len(records) + len(verdict.answered) != len(valid):
                problems.append(f"{command}: {len(records)} records and "
                                f"{len(verdict.answered)} failures for {len(valid)} files")
            if command == "solve":
                problems += [f"solve: {r['file']}: optimal without a finite residual"
                             for r in records
                             if r["status"] == "optimal" and r["equilibrium_residual"] is None]
            counts[key] = len(records)
    counts["hangs"] = hangs
    return problems, counts


def campaign(files: int = 100_000, batch: int = 1000, out: str = "fuzz-campaign",
             seed: int = 0, timeout: float = 600.0) -> int:
    """Run a campaign of ``files`` mutated files, ``batch`` per call, written under the
    scratch folder ``out`` (emptied per batch and removed at the end); a call running
    longer than ``timeout`` seconds counts as a hang. Prints one line per batch and the
    totals; returns the exit code (1 if any batch had a problem)."""
    gfobench = shutil.which("gfobench") or str(Path(sys.executable).with_name("gfobench"))
    rng = random.Random(seed)
    seeds = seed_documents()
    scratch = Path(out)
    totals: dict[str, int] = {}
    failures = 0
    for k in range(math.ceil(files / batch)):
        shutil.rmtree(scratch, ignore_errors=True)
        scratch.mkdir(parents=True)
        names = []
        for j in range(min(batch, files - k * batch)):
            path = scratch / f"b{k}-{j}.json"
            path.write_bytes(mutate(rng, rng.choice(seeds), rounds=rng.choice((1, 1, 2, 3))))
            names.append(str(path))
        started = time.perf_counter()
        problems, counts = run_batch(gfobench, names, timeout)
        for key, value in counts.items():
            totals[key] = totals.get(key, 0) + value
        failures += bool(problems)
        shown = ", ".join(f"{key} {value}" for key, value in counts.items())
        print(f"batch {k}: {shown}; {len(problems)} problems; "
              f"{time.perf_counter() - started:.1f} s", flush=True)
        for line in problems[:20]:
            print(f"  {line}", flush=True)
    shutil.rmtree(scratch, ignore_errors=True)
    shown = ", ".join(f"{key} {value}" for key, value in totals.items())
    print(f"total: {shown}; batches with problems: {failures}")
    return 1 if failures else 0


def main(argv: list[str] | None = None) -> int:
    """``python -m gfobench.benchmarks.fuzz [--files N] [--batch B] [--out DIR] [--seed S]
    [--timeout T]``."""
    import argparse

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--files", type=int, default=100_000, help="mutated files in all")
    parser.add_argument("--batch", type=int, default=1000, help="files per call")
    parser.add_argument("--out", default="fuzz-campaign", help="scratch folder")
    parser.add_argument("--seed", type=int, default=0, help="random seed")
    parser.add_argument("--timeout", type=float, default=600.0,
                        help="seconds after which a call counts as hung")
    args = parser.parse_args(argv)
    return campaign(args.files, args.batch, args.out, args.seed, args.timeout)


if __name__ == "__main__":
    sys.exit(main())
