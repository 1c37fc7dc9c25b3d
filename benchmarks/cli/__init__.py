"""The ``gfobench`` command line (typer): a thin layer over the Python API.

Each group of commands lives in its own module with a ``register(app)`` function; this
module only assembles them. Bad input exits with code 2 and one line per fault, never a
traceback.
"""

from __future__ import annotations

import importlib

import typer

app = typer.Typer(
    name="gfobench",
    help="Benchmark suite for grasp-force optimization (Bicchi, Prattichizzo, Antognetti).",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)

#: modules of this package that add commands, in help order
COMMAND_MODULES = ("problems", "solve", "run", "check", "report", "compare")

for _name in COMMAND_MODULES:
    try:
        _module = importlib.import_module(f"gfobench.benchmarks.cli.{_name}")
    except ModuleNotFoundError as _error:
        if _error.name != f"gfobench.benchmarks.cli.{_name}":
            raise
        continue
    _module.register(app)


def main() -> None:
    """Entry point of the ``gfobench`` console script."""
    app()
