"""What every command module of the command line shares: help text and refusals."""

from __future__ import annotations

import inspect
from typing import NoReturn

import typer


def help_text(doc: str) -> str:
    """A docstring as help text: paragraphs kept, line breaks inside them removed."""
    return "\n\n".join(" ".join(p.split()) for p in inspect.cleandoc(doc).split("\n\n"))


def refuse(faults: list[str]) -> NoReturn:
    """Print one line per fault on stderr and exit with code 2."""
    for line in faults:
        typer.echo(" ".join(str(line).split()), err=True)
    raise typer.Exit(2)
