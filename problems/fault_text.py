"""The text of a fault line, ``FILE: FIELD: RULE``: how values, types, counts and paths are
shown (one line, control characters escaped, long values elided), and the error that
carries the lines (:class:`GraspFileError`).
"""

from __future__ import annotations

import itertools
import json
import numbers
import re
from collections.abc import Mapping

import numpy as np

from .format_limits import SHOW_LIMIT


class GraspFileError(ValueError):
    """A grasp file (or dict) that breaks the format; ``faults`` holds one line per fault."""

    def __init__(self, faults: list[str]):
        self.faults = list(faults)
        super().__init__("\n".join(self.faults))


def cannot_write(path, what: str, error: OSError) -> str:
    """The one line of ``what`` (``the run``, ``the report``…) that could not be written at
    ``path``: ``PATH: cannot write WHAT (REASON)``."""
    return f"{path}: cannot write {what} ({error.strerror or error})"


def show(value, limit: int = SHOW_LIMIT) -> str:
    """A short, one-line JSON-like rendering of ``value`` for a fault message (control
    characters escaped, nesting below two levels and long lists elided, at most ``limit``
    characters)."""
    text = render(value, depth=2)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def render(value, depth: int) -> str:
    """``value`` as JSON-like text, containers ``depth`` levels deep at most (never
    recursing further, whatever the document's nesting)."""
    if isinstance(value, Mapping):
        if depth == 0 or not value:
            return "{...}" if value else "{}"
        first = itertools.islice(value.items(), 4)
        items = [f"{render(k, 0)}: {render(v, depth - 1)}" for k, v in first]
        return "{" + ", ".join(items) + (", ...}" if len(value) > 4 else "}")
    if isinstance(value, (list, tuple)):
        if depth == 0 or not value:
            return "[...]" if value else "[]"
        items = [render(v, depth - 1) for v in value[:8]]
        return "[" + ", ".join(items) + (", ...]" if len(value) > 8 else "]")
    if isinstance(value, str) and len(value) > 4 * SHOW_LIMIT:
        value = value[: 4 * SHOW_LIMIT]
    if isinstance(value, LongInteger):
        return repr(value)
    try:
        return json.dumps(value)
    except (TypeError, ValueError):
        return printable(repr(value))


def printable(text: str) -> str:
    """``text`` with every non-printable character (newline, tab, escape, an undecodable
    byte of a file name) written as its Python escape, so it stays on one line."""
    return "".join(
        c if c.isprintable() else c.encode("unicode_escape", "backslashreplace").decode("ascii")
        for c in text
    )


def json_kind(value) -> str:
    """The JSON type name of a parsed value."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, str):
        return "a string"
    if isinstance(value, Mapping):
        return "an object"
    if isinstance(value, (list, tuple)):
        return "a list"
    if is_number(value):
        return "a number"
    return f"a {type(value).__name__}"


def described(value) -> str:
    """The type and value, e.g. ``a string "1"``; ``null`` alone."""
    return "null" if value is None else f"{json_kind(value)} {show(value)}"


def is_number(value) -> bool:
    """Whether a parsed value is a JSON number (a boolean is not)."""
    return isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))


def counted(n: int, singular: str, plural: str) -> str:
    """``n`` and the noun in its number: ``1 entry``, ``3 entries``."""
    return f"{n} {singular if n == 1 else plural}"


PLAIN_KEY = re.compile(r"[A-Za-z_][A-Za-z0-9_-]{0,39}")


def join_path(path: str, key: str | int) -> str:
    """The path of ``key`` (a list index or an object key) inside ``path``:
    ``contacts[1]``, ``contacts[1].mu``."""
    if isinstance(key, int):
        return f"{path}[{key}]"
    return f"{path}.{key}" if path else key


def key_path(path: str, key: str) -> str:
    """Where a key of the object at ``path`` is reported: ``path.key`` for a plain key,
    else ``path: key '...'`` with the key repr-escaped and truncated."""
    if PLAIN_KEY.fullmatch(key):
        return join_path(path, key)
    shown = repr(key)
    shown = shown if len(shown) <= SHOW_LIMIT else shown[: SHOW_LIMIT - 3] + "..."
    return f"{path or '(top level)'}: key {printable(shown)}"


class LongInteger(float):
    """An integer literal of more than :data:`MAX_INTEGER_DIGITS` digits, read as the
    float it rounds to (infinite past about 309 digits) and shown by its length."""

    digits: int = 0

    def __repr__(self) -> str:
        return f"a {self.digits}-digit integer"
