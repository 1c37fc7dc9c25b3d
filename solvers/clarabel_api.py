"""Clarabel's own API: the two idioms every caller of it shares, each written once.

* :func:`clarabel_settings` — quiet ``clarabel.DefaultSettings`` at an accuracy level
  (its row of :data:`gfobench.solvers.backend_settings.TOLERANCES`), or with every one of
  those tolerances at one number, plus the time limit and a caller's own settings.
* :func:`maximize_last` — the margin solve: max x[-1] s.t. b − A x ∈ cones (no quadratic
  term). The margin form of the conic data (:func:`gfobench.problems.conic.conic_constraints`
  with ``margin="shared"``) holds the margin s as its last variable; a caller may append
  another (λ of the largest load along a direction).

Callers: ``margin:clarabel-direct`` and the other Clarabel-API solvers
(:mod:`gfobench.solvers.clarabel_direct`), ``pyramid-lp:clarabel``
(:mod:`gfobench.solvers.pyramid_lp`), the load-ratio construction
(:mod:`gfobench.problems.load_ratio`: λ_max and s*(0)), the force-closure test
(:func:`gfobench.problems.analysis.closure_margin`) and the margin reference
(:mod:`gfobench.benchmarks.references`). HiGHS's idiom is
:func:`gfobench.solvers.pyramid_lp.pyramid_lp_highs`.
"""

from __future__ import annotations

from collections.abc import Mapping

import clarabel
import numpy as np
import scipy.sparse as sp

from . import backend_settings
from .base import Settings


def clarabel_settings(settings: Settings | None = None, *, tol: float | None = None,
                      time_limit: float | None = None,
                      native: Mapping[str, object] | None = None) -> clarabel.DefaultSettings:
    """Clarabel's settings, quiet (``verbose`` off).

    Parameters
    ----------
    settings : the accuracy level (``low``, ``default``, ``high``) whose Clarabel tolerances
        are set; None: Clarabel's own defaults, unless ``tol`` is given.
    tol : every tolerance of Clarabel's row of the accuracy table at this one value (a
        fixed accuracy that does not move with the levels); not with ``settings``.
    time_limit : the time limit [s]; None: none (infinite).
    native : the caller's own settings by Clarabel's names, set last.

    Returns
    -------
    clarabel.DefaultSettings, a fresh object.
    """
    if settings is not None and tol is not None:
        raise ValueError("give the accuracy level or one tolerance, not both")
    options = clarabel.DefaultSettings()
    options.verbose = False
    if settings is not None:
        tolerances = backend_settings.tolerances("clarabel", settings)
    elif tol is not None:
        tolerances = dict.fromkeys(backend_settings.TOLERANCES["clarabel"], float(tol))
    else:
        tolerances = {}
    for name, value in {**tolerances, **(native or {})}.items():
        setattr(options, name, value)
    options.time_limit = float("inf") if time_limit is None else float(time_limit)
    return options


def margin_objective(n_var: int) -> tuple[sp.csc_matrix, np.ndarray]:
    """(P, q) of max x[-1] over ``n_var`` variables in Clarabel's min ½xᵀPx + qᵀx form:
    P the (n_var, n_var) zero matrix, q = −e_last (n_var,)."""
    q = np.zeros(n_var)
    q[-1] = -1.0
    return sp.csc_matrix((n_var, n_var)), q


def maximize_last(A: sp.csc_matrix, b: np.ndarray, cones: list,
                  settings: clarabel.DefaultSettings) -> clarabel.DefaultSolver:
    """The Clarabel solver (built, not yet solved) of max x[-1] s.t. b − A x ∈ ``cones``.

    Parameters
    ----------
    A : (rows, n_var) CSC matrix;  b : (rows,);  cones : Clarabel's cones over the rows.
    settings : from :func:`clarabel_settings`.

    Returns
    -------
    clarabel.DefaultSolver; its ``solve()`` gives x[-1] = the optimum (the margin s* [N], or
    the appended variable's optimum).
    """
    P, q = margin_objective(A.shape[1])
    return clarabel.DefaultSolver(P, q, A, b, cones, settings)
