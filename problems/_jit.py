"""The one switch between numba-compiled and pure-numpy kernels.

Kernels are written once, in the subset of numpy that numba compiles. With numba's own
``NUMBA_DISABLE_JIT=1`` in the environment the same source runs as plain numpy; the test
suite runs both and compares them.
"""

from numba import njit as _njit


def njit(function):
    """Compile ``function`` with numba (cached on disk), or return it unchanged when
    ``NUMBA_DISABLE_JIT=1``."""
    return _njit(cache=True)(function)
