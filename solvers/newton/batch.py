"""Solving many grasps at once with ``barrier:newton`` (for users who evaluate thousands
of candidate grasps).

Grasps with the same sequence of contact models are stacked into arrays over the batch
(struct of arrays: positions (N, n, 3), μ (N, n), …) and solved by one compiled loop
(:func:`gfobench.solvers.newton.kernels.barrier_batch`) that runs, per grasp, exactly
what a single ``barrier:newton`` solve runs first: G, its reduction, the test
w ∈ range(G), Newton on V_κ̄ and Proposition 2. A grasp that needs more of the paper's
procedure (Proposition 2 fails at κ̄, or Newton fails) is handed to the single solver, so
every answer is the single solve's answer. One core, no threads.

:func:`solve_arrays` takes the struct of arrays directly (the fast entry point);
:func:`solve_batch` takes :class:`~gfobench.problems.Grasp` objects and stacks them.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd

from gfobench.problems import Grasp
from gfobench.problems.grasp import RECORD_FIELDS, split_records

from ..frames import force_columns, force_rows
from . import kernels
from .solver import SETTINGS_EPS, BarrierNewton

#: the per-grasp fields of a batch, in :func:`solve_arrays`' order (a Grasp's record
#: order), with their shapes
FIELDS = tuple((name, "(N" + ", n" * per_contact + "".join(f", {k}" for k in trailing) + ")")
               for name, trailing, per_contact in RECORD_FIELDS)


@dataclass(frozen=True)
class BatchResult:
    """What a batch solve found, in the order of the grasps given.

    Attributes
    ----------
    status : (N,) str, ``optimal``, ``infeasible``, ``failed`` or ``timeout``.
    forces : list of N t arrays (len(t),) [N, N·m], None where not ``optimal``.
    objective : (N,) V_0 at the forces (NaN where not ``optimal``).
    iterations : (N,) Newton steps.
    """

    status: np.ndarray
    forces: list[np.ndarray | None]
    objective: np.ndarray
    iterations: np.ndarray

    def to_frame(self, grasp: Grasp | None = None) -> pd.DataFrame:
        """One row per grasp: ``status``, ``objective`` (V_0), ``iterations`` and one
        column per component of t, labelled with its unit after ``grasp`` (one of the
        batch's grasps; all must share its contact models) or ``t<k>`` without it
        (:mod:`gfobench.solvers.frames`; shorter t padded with NaN). A grasp without
        forces has NaN there. :meth:`from_frame` inverts it."""
        size = max((len(t) for t in self.forces if t is not None), default=0)
        if grasp is not None:
            size = grasp.size
        values = np.full((len(self.status), size), np.nan)
        for k, t in enumerate(self.forces):
            if t is not None:
                values[k, : len(t)] = t
        frame = pd.DataFrame({"status": self.status.astype(str), "objective": self.objective,
                              "iterations": self.iterations})
        forces = pd.DataFrame(values, columns=force_columns(grasp, size))
        return pd.concat([frame, forces], axis=1)

    @classmethod
    def from_frame(cls, frame: pd.DataFrame) -> BatchResult:
        """The :class:`BatchResult` of :meth:`to_frame`'s output."""
        values = force_rows(frame)
        forces = []
        for row in values:
            finite = ~np.isnan(row)
            forces.append(row[: int(finite.nonzero()[0][-1]) + 1].copy() if finite.any()
                          else None)
        return cls(status=frame["status"].to_numpy(dtype="<U10"), forces=forces,
                   objective=frame["objective"].to_numpy(dtype=float),
                   iterations=frame["iterations"].to_numpy(dtype=np.int64))


def solve_batch(grasps: Sequence[Grasp], settings: str = "default", **options) -> BatchResult:
    """Solve every grasp of ``grasps`` with ``barrier:newton`` at accuracy level ``settings``.

    ``options`` are :class:`gfobench.solvers.newton.solver.BarrierNewton`'s (κ_rel, m, …).
    Grasps may mix contact-model sequences; each sequence is one compiled batch.
    """
    groups: dict[bytes, list[int]] = {}
    for k, grasp in enumerate(grasps):
        groups.setdefault(grasp.models.tobytes(), []).append(k)
    parts = []
    for members in groups.values():
        chosen = [grasps[k] for k in members]
        records = np.frombuffer(b"".join([g.record for g in chosen])).reshape(len(chosen), -1)
        arrays = split_records(records, chosen[0].n_contacts)
        parts.append(solve_arrays(chosen[0].models, settings=settings,
                                  names=[g.name for g in chosen], **arrays, **options))
    if len(parts) == 1:
        return parts[0]
    N = len(grasps)
    status = np.empty(N, dtype="<U10")
    forces: list[np.ndarray | None] = [None] * N
    objective = np.empty(N)
    iterations = np.empty(N, dtype=np.int64)
    for members, part in zip(groups.values(), parts, strict=True):
        status[members] = part.status
        objective[members] = part.objective
        iterations[members] = part.iterations
        for k, t in zip(members, part.forces, strict=True):
            forces[k] = t
    return BatchResult(status=status, forces=forces, objective=objective,
                       iterations=iterations)


def solve_arrays(models, positions, normals, mu, fmin, fmax, weights, torsion, reference_point,
                 external_wrench, settings: str = "default", names: Sequence[str] | None = None,
                 **options) -> BatchResult:
    """Solve N grasps given as a struct of arrays, all with the contact models ``models``.

    Parameters
    ----------
    models : (n,) int model codes, shared by every grasp.
    positions … external_wrench : the per-grasp arrays of :data:`FIELDS` (SI units,
        the layout of :class:`~gfobench.problems.Grasp`'s attributes with a leading N).
    settings : accuracy settings;  names : grasp names for the results of the grasps handed
        to the single solver (default ``batch-<k>``);  options : BarrierNewton's.
    """
    solver = BarrierNewton(**options)
    eps = SETTINGS_EPS[settings]
    models = _read_only(models, np.int64)
    arrays = [_read_only(a, float) for a in (positions, normals, mu, fmin, fmax, weights,
                                             torsion, reference_point, external_wrench)]
    codes, t, V, steps = kernels.barrier_batch(arrays[0], arrays[1], models, *arrays[2:],
                                         solver.kappa_rel, eps, solver.max_iterations)
    optimal = codes == kernels.OPTIMAL
    status = np.where(optimal, "optimal", "infeasible").astype("<U10")
    forces: list[np.ndarray | None] = [row if ok else None
                                       for row, ok in zip(t, optimal.tolist(), strict=True)]
    objective = np.where(optimal, V, np.nan)
    iterations = steps
    for k in np.flatnonzero((codes != kernels.OPTIMAL) & (codes != kernels.OUTSIDE_RANGE)):
        grasp = Grasp(name=names[k] if names is not None else f"batch-{k}", positions=arrays[0][k],
                      normals=arrays[1][k], models=models, mu=arrays[2][k], fmin=arrays[3][k],
                      fmax=arrays[4][k], weights=arrays[5][k], torsion=arrays[6][k],
                      reference_point=arrays[7][k], external_wrench=arrays[8][k])
        result = solver.solve(grasp, settings)
        status[k] = result.status
        forces[k] = result.forces
        objective[k] = np.nan if result.objective is None else result.objective
        iterations[k] = result.iterations or 0
    return BatchResult(status=status, forces=forces, objective=objective, iterations=iterations)


def _read_only(values, dtype) -> np.ndarray:
    """A read-only contiguous view of ``values`` (as a Grasp's own arrays are, so the
    batch runs the same compiled code as a single solve; the caller's array is left
    writable)."""
    view = np.ascontiguousarray(values, dtype=dtype).view()
    view.setflags(write=False)
    return view
