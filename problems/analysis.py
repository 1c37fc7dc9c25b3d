"""Grasp analysis (paper §§2–3): rank of G, internal forces, hyperstaticity,
reachability of the internal forces by joint torques (Proposition 1) and force closure.

Numerical decisions
-------------------
* rank G is the core's (:attr:`Grasp.equilibrium`, the scaled G, relative threshold
  :data:`gfobench.problems.equilibrium.RANK_TOL`); ker G is its basis A.
* A range (of J, of T_τ's generator) is spanned by the left singular vectors whose singular
  values exceed :data:`RANK_TOL` times the largest.
* dim(U ∩ V) of two subspaces with orthonormal bases U (m, k) and V (m, l) is k + l minus
  the rank of the stacked [U V], whose singular values are √(1 ± cos θ_i) over the
  principal angles θ_i (and ones): a shared direction is a singular value below
  :data:`SUBSPACE_TOL` times the largest (principal angle below about √2 · 1e-7 rad).
* Force closure: rank G = 6 and an internal force strictly inside every friction cone,
  force limits ignored. The cone test is one SOCP solved with Clarabel's own API on
  :func:`gfobench.problems.conic.conic_constraints` (shared margin, no limits, w = 0)
  plus the normalization Σ_i n_i·p_i ≤ 1 N (λ_i for a frictionless contact), which keeps
  it bounded: max s s.t. G t = 0, α_i‖p_i‖ − n_i·p_i + s ≤ 0, n_i·p_i ≥ s. t = 0, s = 0 is
  always feasible, so s* ≥ 0; a strictly interior internal force exists ⇔ s* >
  :data:`CLOSURE_TOL` [N per newton of total normal force], far above Clarabel's 1e-8
  tolerances.
* The hand tests are dense (full SVDs of len(t) × len(t) matrices): a grasp with a hand
  and len(t) > :data:`MAX_HAND_SIZE` is refused with :class:`AnalysisError`, as is any
  linear-algebra failure (one line, never a traceback).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
import scipy.sparse as sp

from .conic import conic_constraints, normal_force_weights
from .equilibrium import RANK_TOL
from .grasp import Grasp

#: relative singular-value threshold for shared directions of two subspaces
SUBSPACE_TOL = 1e-7
#: s* above which an internal force is strictly inside every friction cone [N]
CLOSURE_TOL = 1e-6
#: the largest len(t) of a grasp whose hand is analyzed (dense len(t)² matrices, ~70 MB each)
MAX_HAND_SIZE = 3000


class AnalysisError(ValueError):
    """The analysis of a (valid) grasp could not be computed; the message is one line."""


@dataclass(frozen=True)
class GraspAnalysis:
    """What :func:`analyze` found.

    Attributes
    ----------
    name : the grasp's name;  n_contacts : number of contacts;  models : their models.
    G_shape : (6, len(t));  rank : rank of the scaled G;  kernel_dim : dim ker G.
    jacobian_shape : (len(t), q), or None without a hand.
    hyperstatic_dim : dim(ker Jᵀ ∩ ker G), or None without a hand.
    reachable_dim : dim(ker G ∩ T_τ), or None without a hand or for a hyperstatic grasp
        (T_τ needs J M_h⁻¹ Jᵀ + Gᵀ M_o⁻¹ G invertible).
    unit_inertias : whether M_h and M_o were both absent (identity), or None without a hand.
    closure_status : Clarabel's status of the force-closure SOCP.
    closure_margin : its optimum s* [N per newton of total normal force], or None when
        Clarabel did not solve it.
    """

    name: str
    n_contacts: int
    models: tuple[str, ...]
    G_shape: tuple[int, int]
    rank: int
    kernel_dim: int
    jacobian_shape: tuple[int, int] | None
    hyperstatic_dim: int | None
    reachable_dim: int | None
    unit_inertias: bool | None
    closure_status: str
    closure_margin: float | None

    @property
    def hyperstatic(self) -> bool | None:
        """ker Jᵀ ∩ ker G ≠ {0}; None without a hand."""
        return None if self.hyperstatic_dim is None else self.hyperstatic_dim > 0

    @property
    def interior_internal_force(self) -> bool | None:
        """An internal force strictly inside every friction cone exists (s* > tol);
        None when the SOCP was not solved."""
        return None if self.closure_margin is None else self.closure_margin > CLOSURE_TOL

    @property
    def force_closure(self) -> bool | None:
        """rank G = 6 and an interior internal force; None when undetermined."""
        if self.rank < 6:
            return False
        return self.interior_internal_force

    @property
    def proposition_1(self) -> str:
        """``holds``, ``fails``, ``not applicable (hyperstatic)`` or ``no hand``."""
        if self.hyperstatic is None:
            return "no hand"
        if self.hyperstatic:
            return "not applicable (hyperstatic)"
        return "holds" if self.reachable_dim == self.kernel_dim else "fails"

    def to_dict(self) -> dict:
        """A JSON-ready dict: the fields and the derived verdicts."""
        out = asdict(self)
        out.update(
            hyperstatic=self.hyperstatic,
            proposition_1=self.proposition_1,
            interior_internal_force=self.interior_internal_force,
            force_closure=self.force_closure,
            closure_tolerance=CLOSURE_TOL,
        )
        return out

    def lines(self) -> list[str]:
        """The analysis as human-readable lines, one fact each."""
        m = self.G_shape[1]
        out = [
            f"grasp: {self.name}, {self.n_contacts} contacts ({', '.join(self.models)})",
            f"grasp matrix G: 6×{m}, rank {self.rank} (torque rows scaled by the grasp length)",
            f"internal forces: dim ker G = {self.kernel_dim}",
        ]
        if self.jacobian_shape is None:
            out.append(
                "hand: none given, so the hyperstatic test and Proposition 1 "
                "(reachable internal forces) are not computed"
            )
        else:
            inertias = "unit inertias" if self.unit_inertias else "the given inertias"
            out.append(f"hand Jacobian J: {self.jacobian_shape[0]}×{self.jacobian_shape[1]}, "
                       f"{inertias}")
            out.append(self._hyperstatic_line())
            out.append(self._reachable_line())
        out.append(self._closure_line())
        return out

    def _hyperstatic_line(self) -> str:
        if self.hyperstatic:
            return (f"hyperstatic: yes, dim(ker Jᵀ ∩ ker G) = {self.hyperstatic_dim} "
                    "(contact forces that load neither joints nor object: rigid-body dynamics "
                    "cannot determine them)")
        return "hyperstatic: no, ker Jᵀ ∩ ker G = {0}"

    def _reachable_line(self) -> str:
        if self.hyperstatic:
            return (
                "reachable internal forces: Proposition 1 does not apply — the grasp is "
                "hyperstatic, so J M_h⁻¹ Jᵀ + Gᵀ M_o⁻¹ G is singular and T_τ is undefined"
            )
        verdict = "Proposition 1 holds" if self.proposition_1 == "holds" else (
            "Proposition 1 fails numerically")
        return (f"reachable internal forces: {self.reachable_dim} of {self.kernel_dim} "
                f"directions of ker G (dim ker G ∩ T_τ = {self.reachable_dim}; {verdict})")

    def _closure_line(self) -> str:
        if self.closure_margin is None:
            interior = f"cone test undetermined (Clarabel status {self.closure_status})"
        elif self.interior_internal_force:
            interior = ("an internal force strictly inside every friction cone, "
                        f"s* = {self.closure_margin:.4g} N")
        else:
            interior = ("no internal force strictly inside every friction cone, "
                        f"s* = {self.closure_margin:.3g} N ≤ {CLOSURE_TOL:g} N")
        if self.force_closure is None:
            verdict = "undetermined"
        else:
            verdict = "yes" if self.force_closure else "no"
        rank = f"rank G = {self.rank}" + (" < 6" if self.rank < 6 else "")
        # a deficient rank alone answers no, whatever the cones allow: say so
        joiner = ", though there is " if self.rank < 6 and self.interior_internal_force else "; "
        return f"force closure: {verdict} ({rank}{joiner}{interior})"


def analyze(grasp: Grasp) -> GraspAnalysis:
    """Analyze ``grasp`` (see the module docstring for the numerical decisions).

    Raises
    ------
    AnalysisError : the hand is too large for the dense tests, or linear algebra failed.
    """
    if grasp.hand is not None and grasp.size > MAX_HAND_SIZE:
        raise AnalysisError(
            f"the hand tests are dense and limited to len(t) ≤ {MAX_HAND_SIZE} "
            f"(this grasp has len(t) = {grasp.size})"
        )
    try:
        with np.errstate(all="ignore"):
            return _analyze(grasp)
    except np.linalg.LinAlgError as error:
        raise AnalysisError(f"linear algebra failed ({error})") from error


def _analyze(grasp: Grasp) -> GraspAnalysis:
    """:func:`analyze` without its guards."""
    jacobian_shape = hyperstatic_dim = reachable_dim = unit_inertias = None
    if grasp.hand is not None:
        A = grasp.equilibrium.A
        hand = grasp.hand
        J = np.asarray(hand.jacobian, dtype=float)
        if J.shape[0] != grasp.size:
            raise ValueError(f"the hand Jacobian has {J.shape[0]} rows, len(t) is {grasp.size}")
        jacobian_shape = (int(J.shape[0]), int(J.shape[1]))
        unit_inertias = hand.joint_inertia is None and hand.object_inertia is None
        _, ker_JT = range_and_complement(J)
        hyperstatic_dim = intersection_dim(ker_JT, A)
        if hyperstatic_dim == 0:
            reachable_dim = intersection_dim(reachable_forces(grasp), A)
    status, margin = closure_margin(grasp)
    return GraspAnalysis(
        name=grasp.name,
        n_contacts=grasp.n_contacts,
        models=tuple(sorted(grasp.model_names)),
        G_shape=(6, grasp.size),
        rank=grasp.equilibrium.rank,
        kernel_dim=grasp.size - grasp.equilibrium.rank,
        jacobian_shape=jacobian_shape,
        hyperstatic_dim=hyperstatic_dim,
        reachable_dim=reachable_dim,
        unit_inertias=unit_inertias,
        closure_status=status,
        closure_margin=margin,
    )


def range_and_complement(M: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Orthonormal bases (m, r) of range(M) and (m, m − r) of its orthogonal complement
    ker Mᵀ, for M (m, q); r counts singular values above :data:`RANK_TOL` × the largest."""
    U, s, _ = np.linalg.svd(M, full_matrices=True)
    r = int(np.sum(s > RANK_TOL * s[0])) if s.size and s[0] > 0 else 0
    return U[:, :r], U[:, r:]


def intersection_dim(U: np.ndarray, V: np.ndarray) -> int:
    """dim(span U ∩ span V) for orthonormal bases U (m, k), V (m, l): k + l minus the rank
    of [U V] at relative threshold :data:`SUBSPACE_TOL`."""
    k, l = U.shape[1], V.shape[1]
    if k == 0 or l == 0:
        return 0
    s = np.linalg.svd(np.hstack([U, V]), compute_uv=False)
    return k + l - int(np.sum(s > SUBSPACE_TOL * s[0]))


def reachable_forces(grasp: Grasp) -> np.ndarray:
    """Orthonormal basis (len(t), r) of T_τ = (J M_h⁻¹ Jᵀ + Gᵀ M_o⁻¹ G)⁻¹ im(J M_h⁻¹), the
    contact forces reachable by joint torques (paper §3); the grasp must have a hand and
    must not be hyperstatic (otherwise the matrix is singular)."""
    hand, G = grasp.hand, grasp.G
    J_Mh = np.linalg.solve(hand.M_h, hand.jacobian.T).T
    M = J_Mh @ hand.jacobian.T + G.T @ np.linalg.solve(hand.M_o, G)
    basis, _ = range_and_complement(np.linalg.solve(M, J_Mh))
    return basis


def closure_margin(grasp: Grasp) -> tuple[str, float | None]:
    """Clarabel's status and s* of the force-closure SOCP (module docstring); s* is None
    unless the status is ``Solved``."""
    import clarabel

    from gfobench.solvers.clarabel_api import clarabel_settings, maximize_last

    data = conic_constraints(grasp, margin="shared", limits=False, wrench=np.zeros(6))
    normal_force = np.zeros(data.n_var)
    normal_force[: data.n_t] = normal_force_weights(grasp)
    A = sp.vstack([data.A, sp.csr_matrix(normal_force)], format="csc")
    b = np.append(data.b, 1.0)
    cones = data.clarabel_cones() + [clarabel.NonnegativeConeT(1)]
    solution = maximize_last(A, b, cones, clarabel_settings()).solve()
    status = str(solution.status)
    margin = float(solution.x[data.n_t]) if len(solution.x) > data.n_t else math.nan
    if solution.status != clarabel.SolverStatus.Solved or not math.isfinite(margin):
        return status, None
    return status, margin
