"""Shared test configuration: the hypothesis profiles, and the numba kernels compiled
before the first test on a source's first run."""

import os
import time
from pathlib import Path

from hypothesis import HealthCheck, settings

settings.register_profile(
    "ci",
    deadline=None,
    derandomize=True,
    max_examples=60,
    suppress_health_check=[HealthCheck.too_slow],
)
settings.register_profile("dev", deadline=None, max_examples=30)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))

#: what a source's first test session compiles before its first test: the default suite's
#: compiled solvers and the tracker (the kernels most tests reach)
COMPILE_TARGETS = [("barrier:newton", "default"), ("barrier:newton-phase1", "default"),
                   ("tracking", "")]


def pytest_sessionstart(session):
    """On a source's first run (numba's cache of it empty) compile :data:`COMPILE_TARGETS`
    first, one process per CPU, as a run does
    (:func:`gfobench.benchmarks.runner.compile_in_processes`), instead of one kernel after
    another inside the tests (the same kernels took 219 s in two processes against 315 s
    in one on 2 cores, docs/runs.md). A failure is left to the tests that need the kernels,
    which compile them themselves."""
    from numba.core import config

    from gfobench.problems import _jit

    if config.DISABLE_JIT or any(Path(_jit.cache_dir()).rglob("*.nbi")):
        return
    from gfobench.benchmarks.runner import compile_in_processes

    reporter = session.config.pluginmanager.getplugin("terminalreporter")
    started = time.monotonic()
    try:
        compile_in_processes(COMPILE_TARGETS)
    except RuntimeError as error:
        message = f"compiling the kernels ahead failed ({error}); the tests compile them"
    else:
        message = f"numba kernels compiled ahead in {time.monotonic() - started:.0f} s"
    if reporter is not None:
        reporter.write_line(message)
