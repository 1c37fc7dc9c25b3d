"""The file format ``gfobench.grasp/1``: load, validate and save grasps as JSON.

A file is read only if it is a regular file of at most :data:`MAX_FILE_BYTES` (never a
device, FIFO or directory, and never more than that many bytes), and every fault is
collected, one line each, ``FILE: FIELD: RULE`` (``bad.json: contacts[1].mu: must be > 0
(got -0.5)``); a grasp is built only from a file without faults. Every number must lie in
its documented range (:data:`RANGES`, lengths in metres after unit conversion), so that a
grasp that loads can be analyzed and solved without overflow. Lengths (positions,
reference point, torsion coefficients, the torque part of the external wrench) are
converted to metres on load; the ``hand`` block is always SI. ``save`` writes SI. The
format is described field by field in ``docs/format.md``.

This module reads and writes files; the format's limits are in
:mod:`gfobench.problems.format_limits`, the validating reader in
:mod:`gfobench.problems.grasp_reader` and the fault lines' text in
:mod:`gfobench.problems.fault_text` (their public names are re-exported here).
"""

from __future__ import annotations

import json
import os
import stat
from collections import Counter
from collections.abc import Mapping

from .fault_text import GraspFileError, LongInteger, printable
from .format_limits import (
    FORCE_UNITS,
    LENGTH_UNITS,
    MAX_CONTACTS,
    MAX_FAULTS,
    MAX_FILE_BYTES,
    MAX_INERTIA_CONDITION,
    MAX_INTEGER_DIGITS,
    MAX_JOINTS,
    MAX_NAME_LENGTH,
    MIN_INERTIA_EIGENVALUE,
    NORMAL_TOL,
    RANGES,
    SCHEMA,
    SHOW_LIMIT,
    SI,
    SYMMETRY_TOL,
    Unit,
)
from .grasp import Grasp
from .grasp_reader import from_dict

__all__ = ["FORCE_UNITS", "LENGTH_UNITS", "MAX_CONTACTS", "MAX_FAULTS", "MAX_FILE_BYTES",
           "MAX_INERTIA_CONDITION", "MAX_INTEGER_DIGITS", "MAX_JOINTS", "MAX_NAME_LENGTH",
           "MIN_INERTIA_EIGENVALUE", "NORMAL_TOL", "RANGES", "SCHEMA", "SHOW_LIMIT", "SI",
           "SYMMETRY_TOL", "GraspFileError", "Unit", "from_dict", "load", "printable",
           "read_bounded", "save", "to_dict", "validate"]


class _JSONObject(dict):
    """A JSON object that remembers the keys it saw more than once."""

    duplicates: tuple[str, ...] = ()


def _object_pairs(pairs: list[tuple[str, object]]) -> _JSONObject:
    obj = _JSONObject(pairs)
    if len(obj) < len(pairs):
        counts = Counter(key for key, _ in pairs)
        obj.duplicates = tuple(sorted(key for key, n in counts.items() if n > 1))
    return obj


def to_dict(grasp: Grasp) -> dict:
    """The ``gfobench.grasp/1`` document of ``grasp`` (SI units, every field explicit)."""
    contacts = []
    for c in grasp.contacts:
        entry: dict[str, object] = {"position": list(c.position), "normal": list(c.normal),
                                    "model": c.model}
        if c.mu is not None:
            entry["mu"] = c.mu
        if c.torsion_coefficient is not None:
            entry["torsion_coefficient"] = c.torsion_coefficient
        entry.update(fmin=c.fmin, fmax=c.fmax, weights=list(c.weights))
        contacts.append(entry)
    data: dict[str, object] = {
        "schema": SCHEMA,
        "name": grasp.name,
        "reference_point": [float(x) for x in grasp.reference_point],
        "external_wrench": [float(x) for x in grasp.external_wrench],
        "contacts": contacts,
    }
    if grasp.hand is not None:
        hand: dict[str, object] = {"jacobian": grasp.hand.jacobian.tolist()}
        if grasp.hand.joint_inertia is not None:
            hand["joint_inertia"] = grasp.hand.joint_inertia.tolist()
        if grasp.hand.object_inertia is not None:
            hand["object_inertia"] = grasp.hand.object_inertia.tolist()
        data["hand"] = hand
    data["units"] = {"length": "m", "force": "N"}
    return data


def _format(value, indent: str = "") -> str:
    """JSON text with objects and nested lists spread over lines, number lists inline."""
    inner = indent + "  "
    if isinstance(value, dict):
        items = [f"{inner}{json.dumps(k)}: {_format(v, inner)}" for k, v in value.items()]
        return "{\n" + ",\n".join(items) + "\n" + indent + "}"
    if isinstance(value, list) and any(isinstance(v, (dict, list)) for v in value):
        items = [inner + _format(v, inner) for v in value]
        return "[\n" + ",\n".join(items) + "\n" + indent + "]"
    return json.dumps(value, allow_nan=False)


def _file_problem(mode: int) -> str | None:
    """Why a file of this ``st_mode`` is not read, or None for a regular file."""
    if stat.S_ISREG(mode):
        return None
    if stat.S_ISDIR(mode):
        kind = "a directory"
    elif stat.S_ISFIFO(mode):
        kind = "a FIFO"
    elif stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        kind = "a device"
    elif stat.S_ISSOCK(mode):
        kind = "a socket"
    else:
        kind = "not a regular file"
    return f"cannot read: {kind}, not a regular file"


def _too_large(size: str) -> str:
    return f"cannot read: larger than {MAX_FILE_BYTES} bytes ({size})"


def read_bounded(path: str, limit: int = MAX_FILE_BYTES) -> tuple[bytes | None, str | None]:
    """The bytes of the regular file ``path`` if it has at most ``limit`` of them, or None
    and the reason it is not read.

    The file is checked with ``os.stat`` before it is opened (a device, FIFO, socket or
    directory is never opened, nor a file whose size exceeds ``limit``), opened without
    blocking, checked again, and read ``limit`` + 1 bytes at most (a file that grows or
    whose size the system does not report is still cut off).
    """
    try:
        info = os.stat(path)
        problem = _file_problem(info.st_mode)
        if problem is not None:
            return None, problem
        if info.st_size > limit:
            return None, _too_large(f"{info.st_size} bytes")
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except OSError as error:
        return None, f"cannot read ({error.strerror or error})"
    try:
        problem = _file_problem(os.fstat(fd).st_mode)
        if problem is not None:
            return None, problem
        chunks, size = [], 0
        while size <= limit:
            chunk = os.read(fd, limit + 1 - size)
            if not chunk:
                break
            chunks.append(chunk)
            size += len(chunk)
    except OSError as error:
        return None, f"cannot read ({error.strerror or error})"
    finally:
        os.close(fd)
    if size > limit:
        return None, _too_large("it grew while read")
    return b"".join(chunks), None


def _read_text(path: str) -> tuple[str | None, str | None]:
    """The file's text, or None and the reason it cannot be read."""
    data, problem = read_bounded(path)
    if data is None:
        return None, problem
    try:
        return data.decode("utf-8-sig"), None
    except UnicodeDecodeError as error:
        return None, f"cannot read: not UTF-8 text ({error.reason} at byte {error.start})"


def _parse_int(digits: str) -> int | float:
    """A JSON integer literal; a very long one as a :class:`LongInteger` (never parsed
    digit by digit, so refused as infinite or out of range, not by a traceback)."""
    if len(digits) <= MAX_INTEGER_DIGITS:
        return int(digits)
    number = LongInteger(digits)
    number.digits = len(digits.lstrip("-"))
    return number


def _parse(path) -> tuple[object, list[str]]:
    """The parsed document of file ``path`` and the faults of reading it."""
    source = os.fspath(path)
    shown = printable(source)
    text, problem = _read_text(source)
    if text is None:
        return None, [f"{shown}: (file): {problem}"]
    try:
        return json.loads(text, object_pairs_hook=_object_pairs, parse_int=_parse_int), []
    except json.JSONDecodeError as error:
        where = f"line {error.lineno}, column {error.colno}"
        return None, [f"{shown}: (file): not valid JSON: {error.msg} ({where})"]
    except RecursionError:
        return None, [f"{shown}: (file): not valid JSON: nested too deeply"]


def load(path_or_dict) -> Grasp:
    """Load a grasp from a ``gfobench.grasp/1`` file (str or path) or a parsed dict.

    Returns
    -------
    Grasp in SI units.

    Raises
    ------
    GraspFileError : with every fault, one line ``FILE: FIELD: RULE`` each.
    """
    if isinstance(path_or_dict, Mapping):
        return from_dict(path_or_dict)
    data, faults = _parse(path_or_dict)
    if faults:
        raise GraspFileError(faults)
    return from_dict(data, source=os.fspath(path_or_dict))


def validate(path_or_dict) -> list[str]:
    """The faults of a file (or parsed dict), one line each; empty when it is valid."""
    try:
        load(path_or_dict)
    except GraspFileError as error:
        return error.faults
    return []


def save(grasp: Grasp, path) -> None:
    """Write ``grasp`` to ``path`` as ``gfobench.grasp/1`` (SI units, floats exact).

    Raises
    ------
    GraspFileError : if the grasp breaks the format (so every saved file loads).
    OSError : if the file cannot be written.
    """
    data = to_dict(grasp)
    from_dict(data, source=os.fspath(path))
    with open(path, "w", encoding="utf-8") as handle:
        handle.write(_format(data) + "\n")
