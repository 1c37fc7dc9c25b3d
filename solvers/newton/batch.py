"""Solving many grasps at once with ``barrier:newton`` (for users who evaluate thousands
of candidate grasps).

Grasps with the same sequence of contact models are stacked as their records (one row per
grasp, :func:`gfobench.problems.grasp.record_layout`) and solved by one compiled loop
(:func:`gfobench.solvers.newton.batch_kernels.solve_all`) that runs, per grasp, the whole
procedure of a single ``barrier:newton`` solve: G, its reduction, the test w ∈ range(G),
Newton on V_κ̄ and Proposition 2, and where that fails the Proposition-3 box test (Δk
grid, phase I on the box), the κ reductions and the fallback to phase I — no grasp
returns to Python, so every answer is the single solve's. Two structures first go
through a lane kernel laid out for SIMD (two hard contacts, :mod:`.lane_kernels`; n ≥ 3
hard contacts, :mod:`.hard_lane_kernels`), which leaves to that loop every grasp it does
not decide (:func:`kernel_for`). One core, no threads.

:func:`solve_arrays` takes the struct of arrays directly (the fast entry point);
:func:`solve_batch` takes :class:`~gfobench.problems.Grasp` objects and stacks them. The
results are arrays (:class:`BatchResult`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd

from gfobench.problems import Grasp
from gfobench.problems.check import SETTINGS_TOL
from gfobench.problems.contacts import HARD
from gfobench.problems.grasp import RECORD_FIELDS, record_length, split_records

from ..frames import force_columns, force_rows
from . import batch_kernels, hard_lane_kernels, kernels, lane_kernels
from .solver import BORDER_GAP, BOX_FLOOR, GRID_STEPS, SETTINGS_EPS, BarrierNewton

#: the per-grasp fields of a batch, in :func:`solve_arrays`' order (a Grasp's record
#: order), with their shapes
FIELDS = tuple((name, "(N" + ", n" * per_contact + "".join(f", {k}" for k in trailing) + ")")
               for name, trailing, per_contact in RECORD_FIELDS)
#: the structure with its own lane kernel (:mod:`.lane_kernels`): two hard contacts
TWO_HARD = np.array([HARD, HARD])
#: the statuses of a batch, indexed by :func:`_status_index`
STATUSES = np.array(["optimal", "infeasible", "failed"], dtype="<U10")


@dataclass(frozen=True)
class BatchResult:
    """What a batch solve found, in the order of the grasps given (arrays of N rows).

    Attributes
    ----------
    status : (N,) str, ``optimal``, ``infeasible`` or ``failed``.
    forces : (N, len t) t [N, N·m] of each grasp, a NaN row where not ``optimal`` (a
        shorter t of a mixed :func:`solve_batch` padded with NaN).
    objective : (N,) V_0 at the forces (NaN where not ``optimal``).
    iterations : (N,) int, Newton steps (0 for a wrench outside range(G); a lane
        kernel's own count where it decided the grasp, see docs/newton.md "Batch").
    """

    status: np.ndarray
    forces: np.ndarray
    objective: np.ndarray
    iterations: np.ndarray

    def to_frame(self, grasp: Grasp | None = None) -> pd.DataFrame:
        """One row per grasp: ``status``, ``objective`` (V_0), ``iterations`` and one
        column per component of t (the columns of :attr:`forces`), labelled with its unit
        after ``grasp`` (one of the batch's grasps; all must share its contact models) or
        ``t<k>`` without it (:mod:`gfobench.solvers.frames`). A grasp without forces has
        NaN there. :meth:`from_frame` inverts it."""
        frame = pd.DataFrame({"status": self.status.astype(str), "objective": self.objective,
                              "iterations": self.iterations})
        size = self.forces.shape[1]
        forces = pd.DataFrame(self.forces, columns=force_columns(grasp, size))
        return pd.concat([frame, forces], axis=1)

    @classmethod
    def from_frame(cls, frame: pd.DataFrame) -> BatchResult:
        """The :class:`BatchResult` of :meth:`to_frame`'s output."""
        return cls(status=frame["status"].to_numpy(dtype="<U10"), forces=force_rows(frame),
                   objective=frame["objective"].to_numpy(dtype=float),
                   iterations=frame["iterations"].to_numpy(dtype=np.int64))


def solve_batch(grasps: Sequence[Grasp], settings: str = "default", **options) -> BatchResult:
    """Solve every grasp of ``grasps`` with ``barrier:newton`` at accuracy level ``settings``.

    ``options`` are :class:`gfobench.solvers.newton.solver.BarrierNewton`'s (κ_rel, m, …).
    Grasps may mix contact-model sequences; each sequence is one compiled batch, and the
    forces of the shorter t are padded with NaN.
    """
    groups: dict[bytes, list[int]] = {}
    for k, grasp in enumerate(grasps):
        groups.setdefault(grasp.models.tobytes(), []).append(k)
    parts = []
    for members in groups.values():
        chosen = [grasps[k] for k in members]
        records = np.frombuffer(b"".join([g.record for g in chosen])).reshape(len(chosen), -1)
        parts.append(_solve_records(chosen[0].models, records, settings, options))
    if len(parts) == 1:
        return parts[0]
    N = len(grasps)
    size = max((part.forces.shape[1] for part in parts), default=0)
    status = np.empty(N, dtype="<U10")
    forces = np.full((N, size), np.nan)
    objective = np.empty(N)
    iterations = np.empty(N, dtype=np.int64)
    for members, part in zip(groups.values(), parts, strict=True):
        status[members] = part.status
        objective[members] = part.objective
        iterations[members] = part.iterations
        forces[members, : part.forces.shape[1]] = part.forces
    return BatchResult(status=status, forces=forces, objective=objective,
                       iterations=iterations)


def solve_arrays(models, positions, normals, mu, fmin, fmax, weights, torsion, reference_point,
                 external_wrench, settings: str = "default", **options) -> BatchResult:
    """Solve N grasps given as a struct of arrays, all with the contact models ``models``.

    Parameters
    ----------
    models : (n,) int model codes, shared by every grasp.
    positions … external_wrench : the per-grasp arrays of :data:`FIELDS` (SI units,
        the layout of :class:`~gfobench.problems.Grasp`'s attributes with a leading N).
    settings : accuracy settings (``low``, ``default``, ``high``);  options : BarrierNewton's.

    Raises
    ------
    ValueError : unknown settings, or an array whose shape is not its field's.
    """
    models = np.ascontiguousarray(models, dtype=np.int64)
    if models.ndim != 1:
        raise ValueError(f"solve_arrays: models must be (n,), not shape {models.shape}")
    n = models.shape[0]
    given = (positions, normals, mu, fmin, fmax, weights, torsion, reference_point,
             external_wrench)
    N = np.shape(positions)[0] if np.ndim(positions) else 0
    arrays = []
    for (name, trailing, per_contact), values in zip(RECORD_FIELDS, given, strict=True):
        array = np.asarray(values, dtype=float)
        shape = (N, *((n,) if per_contact else ()), *trailing)
        if array.shape != shape:
            raise ValueError(f"solve_arrays: {name} must have shape {shape} (N = {N}, "
                             f"n = {n}), not {array.shape}")
        arrays.append(array)
    kernel = kernel_for(models)
    if kernel is solve_two_hard:
        return _run(kernel, arrays, models, settings, options)
    # the records, field by field through their views: one pass over each of the
    # caller's arrays, contiguous or not
    records = np.empty((N, record_length(n)))
    for view, array in zip(split_records(records, n).values(), arrays, strict=True):
        view[...] = array
    return _run(kernel, [records], models, settings, options)


def _solve_records(models: np.ndarray, records: np.ndarray, settings: str,
                   options: dict) -> BatchResult:
    """One compiled batch over ``records`` (N, 13 n + 9) of grasps with ``models`` (the
    two-hard-contact lanes take the struct of arrays: the records' fields, copied
    contiguous)."""
    kernel = kernel_for(models)
    if kernel is solve_two_hard:
        fields = split_records(records, models.shape[0]).values()
        return _run(kernel, [np.ascontiguousarray(v) for v in fields], models, settings,
                    options)
    return _run(kernel, [records], models, settings, options)


def _run(kernel, data: list[np.ndarray], models: np.ndarray, settings: str,
         options: dict) -> BatchResult:
    """``kernel`` (:func:`kernel_for`) on ``data`` (the records, or for the two-hard
    lanes the struct of arrays) with the solver's options and the settings' constants."""
    if settings not in SETTINGS_EPS:
        raise ValueError(f"settings must be one of {sorted(SETTINGS_EPS)}, not {settings!r}")
    solver = BarrierNewton(**options)
    threshold = max(1e-6, 10.0 * SETTINGS_TOL[settings])
    codes, forces, V, steps = kernel(
        *[_read_only(a, float) for a in data], _read_only(models, np.int64), solver.kappa_rel,
        SETTINGS_EPS[settings], solver.m, solver.max_reductions, solver.max_iterations,
        solver.safety, GRID_STEPS, BOX_FLOOR, threshold, BORDER_GAP, solver.fallback)
    return BatchResult(status=STATUSES[_status_index(codes)], forces=forces, objective=V,
                       iterations=steps)


def solve_two_hard(positions, normals, mu, fmin, fmax, weights, torsion, reference_point,
                   wrench, models, kappa_rel, *general):
    """:func:`.batch_kernels.solve_all` for two hard contacts, from the struct of arrays
    (the read-only fields of :func:`.batch_kernels.pack_records`, N grasps; the other
    arguments and the returns as in solve_all): the SIMD lanes
    (:func:`.lane_kernels.two_hard`), then the general loop
    (:func:`.batch_kernels.finish`) on the grasps they leave, whose records alone are
    packed — read-only, as every batch's records are, so that the loop is the one compiled
    specialization of :func:`_run`'s other kernels."""
    N = mu.shape[0]
    codes = np.empty(N, dtype=np.int64)
    forces = np.empty((N, 6))
    values = np.empty(N)
    steps = np.empty(N, dtype=np.int64)
    lane_kernels.two_hard(positions, normals, mu, fmin, fmax, weights, reference_point, wrench,
                          kappa_rel, codes, forces, values, steps)
    rows = np.flatnonzero(codes == batch_kernels.UNDECIDED)
    if rows.shape[0]:
        records = _read_only(batch_kernels.pack_records(
            positions, normals, mu, fmin, fmax, weights, torsion, reference_point, wrench,
            rows), float)
        left = codes[rows], forces[rows], values[rows], steps[rows]
        batch_kernels.finish(records, models, kappa_rel, *general, *left)
        codes[rows], forces[rows], values[rows], steps[rows] = left
    return codes, forces, values, steps


def kernel_for(models: np.ndarray):
    """The batch kernel for grasps with ``models`` ((n,) int codes): the lane kernel of two
    hard contacts (:func:`solve_two_hard`, :mod:`.lane_kernels`), of n ≥ 3 hard contacts
    (:mod:`.hard_lane_kernels`; both finish the lanes they leave by the general loop), or
    the general compiled loop (:func:`.batch_kernels.solve_all`)."""
    if np.array_equal(models, TWO_HARD):
        return solve_two_hard
    if models.shape[0] >= 3 and np.all(models == HARD):
        return hard_lane_kernels.solve_hard
    return batch_kernels.solve_all


def _status_index(codes: np.ndarray) -> np.ndarray:
    """Per kernel code, its row of :data:`STATUSES`: 0 optimal, 1 infeasible (w ∉ range(G)
    or Proposition 3), 2 failed (a Newton failure, a zero contact force, undetermined)."""
    infeasible = (codes == kernels.OUTSIDE_RANGE) | (codes == kernels.INFEASIBLE)
    return np.where(codes == kernels.OPTIMAL, 0, np.where(infeasible, 1, 2))


def _read_only(values, dtype) -> np.ndarray:
    """A read-only contiguous view of ``values`` (as a Grasp's own arrays are, so the
    batch runs the same compiled code as a single solve; the caller's array is left
    writable)."""
    view = np.ascontiguousarray(values, dtype=dtype).view()
    view.setflags(write=False)
    return view
