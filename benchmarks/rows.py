"""The one record of a solve's measured columns: :class:`ResultRow`.

The worker writes one per solve, the runner one per solve a unit did not finish (timed
out, crashed, or not run after a broken warm-up), ``solve --json`` prints one per
instance and the store reads their fields as the measured columns of ``results``
(``docs/runs.md``). The columns the plan fixes (instance, solver, settings, …) are added
beside it.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

from gfobench.problems import Grasp
from gfobench.problems.check import CheckReport

#: the longest message kept in a row [characters]
MESSAGE_CHARS = 300


@dataclass(frozen=True)
class ResultRow:
    """One solve, judged by the checker.

    Attributes
    ----------
    repeat : 0, 1, … within the unit's cold (or warm) solves;  warm : warm-started.
    status : ``optimal``, ``infeasible``, ``failed`` or ``timeout``.
    objective : the formulation's objective, None when none or not finite.
    iterations : the backend's count or None.
    setup_time_s, solve_time_s : building the model, the solve alone [s] (None: not run).
    barrier_cost : the checker's V_0 at the forces [N⁻²], None when not finite or no forces.
    min_margin : the checker's −max σ_ij [N];  equilibrium_residual : its scaled
        ‖G t + w‖; both None without forces.
    check_passed : the checker passed the forces (False without forces).
    certificate_given : the result carried an infeasibility certificate.
    certificate_verified : the checker verified it (False when none was given).
    message : the backend's message or raw status, or why the solve did not finish.
    """

    repeat: int
    warm: bool
    status: str
    objective: float | None = None
    iterations: float | None = None
    setup_time_s: float | None = None
    solve_time_s: float | None = None
    barrier_cost: float | None = None
    min_margin: float | None = None
    equilibrium_residual: float | None = None
    check_passed: bool = False
    certificate_given: bool = False
    certificate_verified: bool = False
    message: str = ""

    @classmethod
    def from_result(cls, grasp: Grasp, result, report: CheckReport, repeat: int = 0,
                    warm: bool = False) -> ResultRow:
        """The row of ``result`` (a :class:`gfobench.solvers.Result` on ``grasp``) and
        the checker's ``report`` on it."""
        from .store import finite_or_none

        has_forces = result.forces is not None
        info = result.info
        message = info.get("message") or info.get("raw_status") or info.get("reason") or ""
        return cls(
            repeat=repeat, warm=warm, status=result.status,
            objective=finite_or_none(result.objective),
            iterations=finite_or_none(result.iterations),
            setup_time_s=finite_or_none(result.setup_time_s),
            solve_time_s=finite_or_none(result.solve_time_s),
            barrier_cost=finite_or_none(report.barrier_cost) if has_forces else None,
            min_margin=finite_or_none(report.min_margin) if has_forces else None,
            equilibrium_residual=(finite_or_none(report.equilibrium_residual)
                                  if has_forces else None),
            check_passed=bool(report.passed) if has_forces else False,
            certificate_given=result.certificate is not None,
            certificate_verified=bool(report.certificate_verified),
            message=str(message)[:MESSAGE_CHARS],
        )

    @classmethod
    def not_run(cls, repeat: int, warm: bool, status: str, why: str) -> ResultRow:
        """The row of a solve that did not finish: ``status`` (``failed`` or
        ``timeout``), nothing measured, ``why`` as its message."""
        return cls(repeat=repeat, warm=warm, status=status, message=why[:MESSAGE_CHARS])

    def to_dict(self) -> dict:
        """The row as the journal and the tables hold it (field name → value)."""
        return asdict(self)
