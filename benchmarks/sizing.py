"""Sizing a grasp: the largest load it holds along a direction and the least forces its
fingers need (``gfobench analyze F --direction dx,dy,dz[,mx,my,mz]``).

* Largest load: λ_max = max λ s.t. G t + λ d̂ = 0, σ_ij(t) ≤ 0 (one SOCP,
  :func:`gfobench.problems.load_ratio.max_load`), d̂ = d/‖d‖ the given direction
  (force [N] then optional torque [N·m] components) made unit; the grasp's own wrench is
  replaced by the load. A direction with a part outside range(G) cannot be held by any
  λ > 0: λ_max is 0 then.
* Least forces under the grasp's own wrench: the optima of ``minmax-normal`` (the largest
  normal force max_i n_i·p_i) and ``minmax-force`` (the largest contact force max_i ‖p_i‖),
  by Clarabel's own API (``:clarabel-direct``), and the ``total-normal`` optimum Σ n_i·p_i
  (a gripper vendor's "total grip force").
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from gfobench.problems import Grasp, load_ratio

#: the solvers of the least forces
SIZING_SOLVERS = {"max_normal_force": "minmax-normal:clarabel-direct",
                  "max_contact_force": "minmax-force:clarabel-direct",
                  "total_normal_force": "total-normal:clarabel-direct"}


class DirectionError(ValueError):
    """A ``--direction`` that is not 3 or 6 finite numbers, not all zero."""


def parse_direction(text: str) -> np.ndarray:
    """The wrench direction (6,) of ``"dx,dy,dz[,mx,my,mz]"`` (torques zero when absent)."""
    try:
        values = [float(part) for part in text.split(",")]
    except ValueError:
        raise DirectionError(f"--direction: {text!r}: must be 3 or 6 comma-separated "
                             "numbers (dx,dy,dz[,mx,my,mz])") from None
    if len(values) not in (3, 6):
        raise DirectionError(f"--direction: {text!r}: must have 3 or 6 components, not "
                             f"{len(values)}")
    d = np.zeros(6)
    d[: len(values)] = values
    if not np.all(np.isfinite(d)) or not np.any(d):
        raise DirectionError(f"--direction: {text!r}: must be finite and not all zero")
    return d


@dataclass(frozen=True)
class Sizing:
    """What :func:`size` found.

    Attributes
    ----------
    direction : d̂ (6,), the unit load direction [N, N·m per unit load].
    max_load : λ_max [N of load along d̂], or None when Clarabel could not solve it.
    max_load_note : why λ_max is 0 or None, else "".
    max_normal_force, max_contact_force, total_normal_force : the least largest normal
        force, the least largest ‖p_i‖ and the least total normal force under the grasp's
        own wrench [N], or None where the solve did not end optimal.
    statuses : solver id → status of each least-force solve.
    """

    direction: list[float]
    max_load: float | None
    max_load_note: str
    max_normal_force: float | None
    max_contact_force: float | None
    total_normal_force: float | None
    statuses: dict[str, str]

    def to_dict(self) -> dict:
        return asdict(self)

    def lines(self) -> list[str]:
        """Human-readable lines."""
        d = ", ".join(f"{v:.4g}" for v in self.direction)
        load = "—" if self.max_load is None else f"{self.max_load:.6g} N"
        note = f" ({self.max_load_note})" if self.max_load_note else ""

        def value(field: str) -> str:
            v = getattr(self, field)
            return f"{v:.6g} N" if v is not None else \
                f"— ({self.statuses[SIZING_SOLVERS[field]]})"

        return [
            f"largest load along ({d}): {load}{note}",
            f"under the grasp's own wrench, least largest normal force (minmax-normal): "
            f"{value('max_normal_force')}",
            f"under the grasp's own wrench, least largest contact force (minmax-force): "
            f"{value('max_contact_force')}",
            f"under the grasp's own wrench, least total normal force (total-normal): "
            f"{value('total_normal_force')}",
        ]


def size(grasp: Grasp, direction: np.ndarray) -> Sizing:
    """Size ``grasp`` along ``direction`` (6,) (see the module docstring)."""
    from gfobench.solvers import get

    d = np.asarray(direction, dtype=float)
    d = d / np.linalg.norm(d)
    note = ""
    if not grasp.with_wrench(d).equilibrium.in_range:
        lam, note = 0.0, "the direction has a part outside range(G)"
    else:
        try:
            lam = load_ratio.max_load(grasp, d)
        except load_ratio.LoadRatioError as error:
            lam, note = None, str(error)
    values, statuses = {}, {}
    for field, solver_id in SIZING_SOLVERS.items():
        result = get(solver_id).solve(grasp)
        statuses[solver_id] = result.status
        values[field] = result.objective if result.status == "optimal" else None
    return Sizing([float(v) for v in d], lam, note, statuses=statuses, **values)
