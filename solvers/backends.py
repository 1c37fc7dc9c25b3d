"""The facts of every backend the solver modules run on: one :class:`Backend` record each.

A solver class lists the records of the backends it runs on (its ``backends``); a record
names the distribution whose version a run records, its row of the accuracy table
(:data:`gfobench.solvers.backend_settings.TOLERANCES`), whether its answers must agree (the
interior-point methods) and the backend's own options a caller may pass through. The
options the accuracy level or the time limit sets are not among them: they are refused
with that reason (:meth:`gfobench.solvers.base.Solver.reserved_options`).
"""

from __future__ import annotations

from .base import Backend
from .options import Option


def _iterations(name: str, what: str = "iterations") -> Option:
    """The backend option ``name``: the most ``what`` it takes (its own default if unset)."""
    return Option(name, int, None, f"the most {what} the backend takes (unset: its own "
                  "default)", minimum=1, backend=True)


CLARABEL = Backend("clarabel", "clarabel", True, (
    _iterations("max_iter"),
    Option("equilibrate_enable", bool, None, "Clarabel's data equilibration (unset: on)",
           backend=True),
))
ECOS = Backend("ecos", "ecos", False, (_iterations("max_iters"),))
SCS = Backend("scs", "scs", False, (
    _iterations("max_iters"),
    Option("acceleration_lookback", int, None, "SCS's Anderson acceleration memory "
           "(0: off; unset: its default)", minimum=0, backend=True),
))
IPOPT = Backend("casadi", "ipopt", True, (
    _iterations("max_iter"),
    Option("mu_strategy", str, None, "Ipopt's barrier-parameter update (unset: monotone)",
           choices=("monotone", "adaptive"), backend=True),
))
HIGHS = Backend("highspy", "highs", False, (
    _iterations("simplex_iteration_limit", "simplex iterations"),
    _iterations("qp_iteration_limit", "QP iterations"),
))
OSQP = Backend("osqp", "osqp", False, (
    _iterations("max_iter"),
    Option("polish", bool, True, "OSQP's solution polishing (its advice for accurate "
           "solutions)", backend=True),
    Option("adaptive_rho", bool, None, "OSQP's step-size adaptation (unset: on)",
           backend=True),
))
PROXQP = Backend("proxsuite", "proxqp", False, (_iterations("max_iter"),))
PIQP = Backend("piqp", "piqp", False, (_iterations("max_iter"),))
DAQP = Backend("daqp", "daqp", False, (_iterations("iter_limit"),))
QUADPROG = Backend("quadprog", "quadprog", False)
