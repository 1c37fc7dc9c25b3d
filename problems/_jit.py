"""The one switch between numba-compiled and pure-numpy kernels.

Kernels are written once, in the subset of numpy that numba compiles. With numba's own
``NUMBA_DISABLE_JIT=1`` in the environment the same source runs as plain numpy; the test
suite runs both and compares them.
"""

from numba import njit as _njit


def njit(function=None, *, inline: bool = False):
    """Compile ``function`` with numba (cached on disk), or return it unchanged when
    ``NUMBA_DISABLE_JIT=1``. Used bare (``@njit``) or as ``@njit(inline=True)``.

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
    options = {"cache": True, "error_model": "numpy"}
    if inline:
        options["inline"] = "always"
    if function is None:
        return _njit(**options)
    return _njit(**options)(function)
