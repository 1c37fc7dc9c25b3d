"""The one switch between numba-compiled and pure-numpy kernels.

Kernels are written once, in the subset of numpy that numba compiles. With numba's own
``NUMBA_DISABLE_JIT=1`` in the environment the same source runs as plain numpy; the test
suite runs both and compares them.

Compiled kernels are cached on disk. numba keys a function's cache on the source of its
own file only, so a kernel whose callee changed in another file (σ in ``sigma.py`` under
the Newton kernels, say) would load its old machine code. The cache therefore lives in a
directory named by a digest of every file in :data:`KERNEL_SOURCES`: any change to any of
them compiles everything afresh.
"""

import hashlib
import os
from functools import cache
from pathlib import Path
from typing import Any

from numba import njit as _njit
from numba.core import config as _config

#: the package's root folder (``gfobench``)
ROOT = Path(__file__).resolve().parent.parent
#: every file that defines compiled kernels, relative to :data:`ROOT`
KERNEL_SOURCES = ("problems/_jit.py", "problems/contacts.py", "problems/cost.py",
                  "problems/equilibrium.py", "problems/sigma.py", "solvers/newton/kernels.py",
                  "solvers/newton/layout_kernels.py", "solvers/newton/value_kernels.py",
                  "solvers/newton/step_kernels.py", "solvers/newton/phase1_kernels.py",
                  "solvers/newton/tracking_kernels.py", "solvers/newton/twocontact_kernels.py",
                  "solvers/newton/batch_kernels.py", "solvers/newton/lane_kernels.py",
                  "solvers/newton/hard_lane_kernels.py")


@cache
def cache_dir() -> str:
    """The numba cache directory of this source: ``gfobench-numba-<digest>`` under
    ``NUMBA_CACHE_DIR`` when it is set, else under the package's ``__pycache__``."""
    digest = hashlib.sha256()
    for name in KERNEL_SOURCES:
        digest.update((ROOT / name).read_bytes())
    base = _config.CACHE_DIR or str(ROOT / "__pycache__")
    return os.path.join(base, f"gfobench-numba-{digest.hexdigest()[:16]}")


def njit(function=None, *, inline: bool = False):
    """Compile ``function`` with numba (cached on disk in :func:`cache_dir`), or return it
    unchanged when ``NUMBA_DISABLE_JIT=1``. Used bare (``@njit``) or as
    ``@njit(inline=True)``.

    ``error_model="numpy"``: a float division by zero gives ±inf or NaN as it does in
    numpy (the pure-numpy path), instead of raising ZeroDivisionError. It is also what
    keeps small kernels fast: the raise paths numba adds to every division must release
    the arrays in scope, and their reference counting then cannot be pruned.

    ``inline=True`` inlines the function into its compiled callers at numba's IR level
    (``inline="always"``): for the small kernels called several times per Newton step
    with tuples of arrays (``geo``, ``scr``), whose unpacking otherwise costs a reference
    count increment and decrement per array at every call (≈ 0.1–0.2 µs) that numba can
    only prune within one function.
    """
    options: dict[str, Any] = {"cache": True, "error_model": "numpy"}
    if inline:
        options["inline"] = "always"
    if function is None:
        return lambda f: njit(f, inline=inline)
    # numba picks a function's cache directory when it is decorated
    user_dir = _config.CACHE_DIR
    _config.CACHE_DIR = cache_dir()
    try:
        return _njit(**options)(function)
    finally:
        _config.CACHE_DIR = user_dir


def bound(kernel, *example):
    """``kernel``'s compiled entry point for the argument types of ``example`` (compiled or
    loaded from the cache now), which a caller that always passes those types can call
    without numba's dispatch by type (≈ 0.5 µs a call of 6 arguments); the function itself
    when ``NUMBA_DISABLE_JIT=1``.

    The entry point converts its arguments as the signature says and checks nothing: a
    caller must pass exactly the example's types (dtype, dimensions, layout, read-only
    flag).
    """
    if _config.DISABLE_JIT:
        return kernel
    from numba import typeof

    kernel(*example)
    return kernel.overloads[tuple(typeof(value) for value in example)].entry_point
