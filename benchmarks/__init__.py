"""The command line, suites, load-ratio families, the runner, the results store, metrics.

For notebooks and scripts: :func:`run_suite` runs a suite as ``gfobench run`` does and
returns the stored run (:class:`gfobench.benchmarks.store.Run`: pandas frames
``results``, ``forces``, ``truth``, ``tracking`` and ``meta``); :func:`open_run` opens a
stored run folder the same way. Both are imported on first use, so that importing the
package (and ``gfobench --help``) stays fast.
"""

from __future__ import annotations

__all__ = ["RunRefused", "open_run", "run_suite"]


def open_run(path):
    """The stored run in folder ``path`` (:class:`gfobench.benchmarks.store.Run`);
    :class:`gfobench.benchmarks.store.StoreError` when it cannot be read."""
    from .store import load_run

    return load_run(path)


def __getattr__(name: str):
    if name in ("run_suite", "RunRefused"):
        from . import suite_run

        return getattr(suite_run, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
