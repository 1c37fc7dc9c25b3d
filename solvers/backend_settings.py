"""Accuracy settings mapped onto each backend's own option names: one table, as data.

The settings ``low``, ``default`` and ``high`` are judged at relative objective tolerances
1e-3, 1e-6 and 1e-9 (:data:`gfobench.benchmarks.metrics.OBJECTIVE_TOL`; the checker's
residual tolerances :data:`gfobench.problems.check.SETTINGS_TOL` are 1e-4, 1e-7, 1e-9). The
backends are asked for a tenth of the objective tolerance, :data:`BACKEND_TOL` = 1e-4, 1e-7
and 1e-10, so that an answer stopped at its own tolerance lies inside the judged one.
Every solver module takes its backend options from :func:`tolerances` and its time limit
from :func:`time_limit_options`; ``docs/solvers.md`` prints the same table.

Absolute stopping tolerances on the duality gap (Clarabel's ``tol_gap_abs``, ECOS's
``abstol``, ProxQP's and PIQP's ``eps_duality_gap_abs``) would otherwise stop a solve at
an absolute gap of 1e-7 on an objective of 6.6e-4 (a relative error of 1.5e-4): they are
the level's tolerance times :data:`ABS_GAP_FACTOR`, so that the relative criterion
(``tol_gap_rel``, ``reltol``, ``eps_duality_gap_rel``) decides for any objective above
1e-6 of its unit, and a relative target means the same on V_0 = 1e-3 and 1e5.
"""

from __future__ import annotations

from gfobench.problems.check import SETTINGS_TOL

SETTINGS: tuple[str, ...] = tuple(SETTINGS_TOL)
#: the tolerance each level asks the backends for
BACKEND_TOL = {"low": 1e-4, "default": 1e-7, "high": 1e-10}
LOW, DEFAULT, HIGH = (BACKEND_TOL[p] for p in SETTINGS)
#: the backends' tolerances in SETTINGS order: (1e-4, 1e-7, 1e-10)
_T: tuple[float, float, float] = (LOW, DEFAULT, HIGH)
#: absolute duality-gap tolerances are the level's tolerance times this
ABS_GAP_FACTOR = 1e-6
_ABS: tuple[float, float, float] = (LOW * ABS_GAP_FACTOR, DEFAULT * ABS_GAP_FACTOR,
                                     HIGH * ABS_GAP_FACTOR)

#: backend → option → its value at (low, default, high)
TOLERANCES: dict[str, dict[str, tuple[float, float, float]]] = {
    "clarabel": {
        "tol_gap_abs": _ABS,
        "tol_gap_rel": _T,
        "tol_feas": _T,
        "tol_infeas_abs": _T,
        "tol_infeas_rel": _T,
    },
    "ecos": {"abstol": _ABS, "reltol": _T, "feastol": _T},
    "scs": {"eps_abs": _T, "eps_rel": _T, "eps_infeas": _T},
    "ipopt": {
        "tol": _T,
        "acceptable_tol": _T,
        "constr_viol_tol": _T,
        "compl_inf_tol": _T,
        # Ipopt relaxes every bound by this factor (its default 1e-8); exact bounds at high
        "bound_relax_factor": (1e-8, 1e-8, 0.0),
    },
    "highs": {
        "primal_feasibility_tolerance": _T,
        "dual_feasibility_tolerance": _T,
        "ipm_optimality_tolerance": _T,
    },
    "osqp": {"eps_abs": _T, "eps_rel": _T},
    "proxqp": {
        "eps_abs": _T,
        "eps_rel": _T,
        # read only with check_duality_gap=True (set by pyramid_qp): without the gap test
        # ProxQP stops up to 1e-4 above the optimum at eps 1e-7 (qpbenchmark sets both)
        "eps_duality_gap_abs": _ABS,
        "eps_duality_gap_rel": _T,
    },
    "piqp": {
        "eps_abs": _T,
        "eps_rel": _T,
        "eps_duality_gap_abs": _ABS,
        "eps_duality_gap_rel": _T,
    },
    "daqp": {"primal_tol": _T, "dual_tol": _T},
    # quadprog's dual active-set method has no tolerance: it solves to machine precision
    "quadprog": {},
}

#: backend → the names of its own time-limit options [s]; a backend absent here has none
#: (its solver compares the elapsed solve time with the limit afterwards)
TIME_LIMIT_OPTIONS: dict[str, tuple[str, ...]] = {
    "clarabel": ("time_limit",),
    "scs": ("time_limit_secs",),
    "ipopt": ("max_cpu_time", "max_wall_time"),
    "highs": ("time_limit",),
    "osqp": ("time_limit",),
}


def tolerances(backend: str, settings: str) -> dict[str, float]:
    """The options of ``backend`` that the accuracy level ``settings`` sets.

    Parameters
    ----------
    backend : a key of :data:`TOLERANCES` (e.g. ``"clarabel"``, ``"ipopt"``).
    settings : ``"low"``, ``"default"`` or ``"high"``.

    Returns
    -------
    dict option name → value, ready to pass to the backend (a fresh dict).
    """
    if backend not in TOLERANCES:
        raise KeyError(f"no tolerance table for backend {backend!r}")
    if settings not in SETTINGS:
        raise ValueError(f"settings must be one of {SETTINGS}, not {settings!r}")
    column = SETTINGS.index(settings)
    return {name: values[column] for name, values in TOLERANCES[backend].items()}


def time_limit_options(backend: str, seconds: float | None) -> dict[str, float]:
    """The options that impose a time limit of ``seconds`` on ``backend`` ({} for none)."""
    if seconds is None:
        return {}
    return {name: float(seconds) for name in TIME_LIMIT_OPTIONS.get(backend, ())}


def has_time_limit(backend: str) -> bool:
    """Whether ``backend`` enforces a time limit itself."""
    return backend in TIME_LIMIT_OPTIONS
