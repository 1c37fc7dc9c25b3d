"""The one switch between numba-compiled and pure-numpy kernels.

Kernels are written once, in the subset of numpy that numba compiles. With numba's own
``NUMBA_DISABLE_JIT=1`` in the environment the same source runs as plain numpy; the test
suite runs both and compares them.
"""

from numba import njit as _njit


def njit(function):
    """Compile ``function`` with numba (cached on disk), or return it unchanged when
    ``NUMBA_DISABLE_JIT=1``.

    ``error_model="numpy"``: a float division by zero gives ±inf or NaN as it does in
    numpy (the pure-numpy path), instead of raising ZeroDivisionError. It is also what
    keeps small kernels fast: the raise paths numba adds to every division must release
    the arrays in scope, and their reference counting then cannot be pruned.
    """
    return _njit(cache=True, error_model="numpy")(function)
