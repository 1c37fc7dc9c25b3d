"""What every command module of the command line shares: help text, refusals, the rich
console and quiet library calls."""

from __future__ import annotations

import contextlib
import ctypes
import inspect
import os
import sys
import warnings
from collections.abc import Iterator
from typing import TYPE_CHECKING, NoReturn

import typer

if TYPE_CHECKING:
    from rich.console import Console


def literal(text: str) -> str:
    """``text`` shown as it is in typer's help, which reads rich markup: every ``[...]``
    that rich would take for a style tag escaped (``[default: RUN/report]``, ``ID[a=1]``)."""
    from rich.markup import escape

    return escape(text)


def help_text(doc: str) -> str:
    """A docstring as help text: paragraphs kept, line breaks inside them removed, shown
    literally (:func:`literal`)."""
    return literal("\n\n".join(" ".join(p.split())
                                for p in inspect.cleandoc(doc).split("\n\n")))


def plain_console(pipe_width: int | None = None) -> Console:
    """A rich console on stdout that prints strings as they are, without markup or emoji
    codes (instance and solver names hold brackets and colons: ``grip[/b]``,
    ``pyramid-lp:highs[facets=4]``); ``pipe_width`` columns wide when stdout is not a
    terminal (None: rich's own width)."""
    from rich.console import Console

    return Console(markup=False, emoji=False,
                   width=None if sys.stdout.isatty() else pipe_width)


def echo_faults(faults: list[str]) -> None:
    """Print one line per fault on stderr (control characters escaped, whitespace runs
    collapsed)."""
    from gfobench.problems.io import printable

    for line in faults:
        typer.echo(" ".join(printable(str(line)).split()), err=True)


def refuse(faults: list[str]) -> NoReturn:
    """Print one line per fault on stderr (see :func:`echo_faults`) and exit with code 2."""
    echo_faults(faults)
    raise typer.Exit(2)


@contextlib.contextmanager
def quiet() -> Iterator[None]:
    """Silence everything printed inside: Python warnings, and whatever a library writes
    to stdout or stderr, at the level of the file descriptors too (so a C library's prints
    are caught). What was printed is discarded; gfobench prints its own lines outside."""
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):
            stream.flush()
    saved = []
    with contextlib.ExitStack() as stack:
        stack.enter_context(warnings.catch_warnings())
        warnings.simplefilter("ignore")
        sink = stack.enter_context(open(os.devnull, "w"))
        try:
            for fd in (1, 2):
                with contextlib.suppress(OSError):
                    saved.append((fd, os.dup(fd)))
                    os.dup2(sink.fileno(), fd)
            with contextlib.redirect_stdout(sink), contextlib.redirect_stderr(sink):
                yield
        finally:
            with contextlib.suppress(Exception):
                ctypes.CDLL(None).fflush(None)  # a C library's buffered prints, into the sink
            with contextlib.suppress(Exception):
                sink.flush()
            for fd, copy in saved:
                os.dup2(copy, fd)
                os.close(copy)
