"""The grasp's constraints as conic data, in the form Clarabel takes.

Clarabel solves ``min ½xᵀPx + qᵀx  s.t.  A x + z = b,  z ∈ K``. This module builds A, b
and K for the constraints σ_ij(t) + s ≤ 0 and G t + w = 0 — the one place they are written
in conic form. The direct-Clarabel solvers and the force-closure test of the analysis use
it; both call Clarabel's own API on it.

Variables ``x = (t, s...)``: t (len(t)), then the margin variables (none, one shared s, or
one slack per constraint). Rows: the zero cone of the reduced equilibrium ``Gr t + wr = 0``,
then one non-negative cone of all linear constraints, then one second-order cone per
norm constraint:

* max force (hard, soft):  ``(fmax − s, p) ∈ SOC``
* min normal force:        ``n·p − fmin − s ≥ 0``
* friction (hard):         ``((n·p − s)/α, p) ∈ SOC``
* friction (soft):         ``((n·p − s)/α, p, m/e) ∈ SOC``
* frictionless:            ``fmax − λ − s ≥ 0``, ``λ − fmin − s ≥ 0``

With ``limits=False`` (force closure) the max-force rows are dropped, fmin is taken as 0,
and the wrench as given (pass zeros for internal forces).

With ``bound`` one more variable τ [N] follows the margin variables, bounding every
contact's normal force or force magnitude (the min-max formulations minimize it):

* ``bound="normal"``:  ``τ − n·p ≥ 0`` (``τ − λ ≥ 0`` frictionless), non-negative rows
* ``bound="force"``:   ``(τ, p) ∈ SOC`` (``τ − λ ≥ 0`` frictionless); a soft contact's
  torsion is not part of its force

These rows follow the constraints' own rows in their cone blocks, so the rows of σ_ij
(and :func:`certificate_from_duals`) are the same with or without a bound.

Dual variables z map back to the multipliers of σ_ij + s ≤ 0 by ``λ_ij = factor · z[row]``
(:func:`certificate_from_duals`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from . import equilibrium
from .contacts import FRICTIONLESS, SOFT, friction_alpha
from .grasp import Grasp

MARGINS = (None, "shared", "each")
#: what the optional bound variable τ bounds (see the module docstring)
BOUNDS = (None, "normal", "force")


@dataclass(frozen=True)
class ConicData:
    """Conic constraints of a grasp.

    Attributes
    ----------
    A : (rows, n_var) CSC matrix;  b : (rows,);
    cones : list of (kind, dim), kind in ``"zero"``, ``"nonneg"``, ``"soc"``, in row order.
    n_t : len(t); the margin variables follow t.
    margin_columns : (n, 3) column of the margin variable of each σ_ij (−1 where none).
    head_rows : (n, 3) row whose dual gives λ_ij (−1 where the constraint is absent).
    factors : (n, 3) λ_ij = factors · z[head_rows].
    eq_rows : number of equality rows (the first rows).
    multiplier_map : (6, eq_rows) maps equality duals to the wrench multiplier u.
    bound_column : the column of the bound variable τ, or −1 without one.
    """

    A: sp.csc_matrix
    b: np.ndarray
    cones: list[tuple[str, int]]
    n_t: int
    margin_columns: np.ndarray
    head_rows: np.ndarray
    factors: np.ndarray
    eq_rows: int
    multiplier_map: np.ndarray
    bound_column: int = -1

    @property
    def n_var(self) -> int:
        """The number of variables x = (t, margin variables)."""
        return self.A.shape[1]

    def clarabel_cones(self) -> list:
        """The cones as Clarabel cone objects."""
        import clarabel

        kinds = {
            "zero": clarabel.ZeroConeT,
            "nonneg": clarabel.NonnegativeConeT,
            "soc": clarabel.SecondOrderConeT,
        }
        return [kinds[kind](dim) for kind, dim in self.cones]


class _Rows:
    """Accumulates sparse rows in one cone block."""

    def __init__(self) -> None:
        self.entries: list[tuple[int, int, float]] = []
        self.b: list[float] = []

    def add(self, coefficients: dict[int, float], rhs: float) -> int:
        row = len(self.b)
        self.entries.extend((row, col, val) for col, val in coefficients.items() if val != 0.0)
        self.b.append(rhs)
        return row


def conic_constraints(
    grasp: Grasp,
    margin: str | None = "shared",
    limits: bool = True,
    wrench: np.ndarray | None = None,
    bound: str | None = None,
) -> ConicData:
    """Build the conic data of ``grasp`` (see the module docstring).

    Parameters
    ----------
    margin : None (σ ≤ 0), ``"shared"`` (one s: σ_ij + s ≤ 0, the margin problem) or
        ``"each"`` (a slack s_ij per constraint, for the conic barrier).
    limits : False drops the force limits (force closure: friction cones only).
    wrench : (6,) the wrench to balance; the grasp's own by default. It must lie in range(G).
    bound : None, ``"normal"`` or ``"force"``: add τ bounding every n_i·p_i or ‖p_i‖.
    """
    if margin not in MARGINS:
        raise ValueError(f"margin must be one of {MARGINS}, not {margin!r}")
    if bound not in BOUNDS:
        raise ValueError(f"bound must be one of {BOUNDS}, not {bound!r}")
    w = grasp.external_wrench if wrench is None else np.asarray(wrench, dtype=float)
    rank, Gr, wr, _, _, _, T = equilibrium.reduce_equilibrium(grasp.G, w, grasp.scale)
    n, m = grasp.n_contacts, grasp.size
    alpha = friction_alpha(grasp.mu)
    margin_columns = np.full((n, 3), -1, dtype=np.int64)
    next_col = m
    if margin == "shared":
        margin_columns[:] = m
        next_col = m + 1

    def margin_col(i: int, j: int) -> int | None:
        nonlocal next_col
        if margin is None:
            return None
        if margin == "each":
            margin_columns[i, j] = next_col
            next_col += 1
        return int(margin_columns[i, j])

    linear, socs = _Rows(), list[_Rows]()
    heads = {}
    for i in range(n):
        c = int(grasp.offsets[i])
        nrm, fmin, fmax = grasp.normals[i], float(grasp.fmin[i]), float(grasp.fmax[i])
        fmin = fmin if limits else 0.0
        if grasp.models[i] == FRICTIONLESS:
            if limits:
                s = margin_col(i, 0)
                heads[i, 0] = ("lin", linear.add(_with(s, 1.0, {c: 1.0}), fmax), 1.0)
            s = margin_col(i, 1)
            heads[i, 1] = ("lin", linear.add(_with(s, 1.0, {c: -1.0}), -fmin), 1.0)
            continue
        p_cols = [c, c + 1, c + 2]
        if limits:
            s = margin_col(i, 0)
            rows = _Rows()
            rows.add(_with(s, 1.0, {}), fmax)
            for col in p_cols:
                rows.add({col: -1.0}, 0.0)
            heads[i, 0] = ("soc", len(socs), 1.0)
            socs.append(rows)
        s = margin_col(i, 1)
        normal_row = dict(zip(p_cols, -nrm, strict=True))
        heads[i, 1] = ("lin", linear.add(_with(s, 1.0, normal_row), -fmin), 1.0)
        s = margin_col(i, 2)
        a = float(alpha[i])
        rows = _Rows()
        rows.add(_with(s, 1.0 / a, {col: v / a for col, v in normal_row.items()}), 0.0)
        for col in p_cols:
            rows.add({col: -1.0}, 0.0)
        if grasp.models[i] == SOFT:
            e = float(grasp.torsion[i] / grasp.mu[i])
            rows.add({c + 3: -1.0 / e}, 0.0)
        heads[i, 2] = ("soc", len(socs), 1.0 / a)
        socs.append(rows)

    bound_column = -1
    if bound is not None:
        bound_column = next_col
        next_col += 1
        _bound_rows(grasp, bound, bound_column, linear, socs)
    n_var = next_col
    entries: list[tuple[int, int, float]] = []
    b: list[float] = []
    cones: list[tuple[str, int]] = []
    entries.extend((r, col, Gr[r, col]) for r in range(rank) for col in range(m) if Gr[r, col])
    b.extend(-wr)
    if rank:
        cones.append(("zero", rank))
    lin_start = len(b)
    entries.extend((lin_start + r, col, v) for r, col, v in linear.entries)
    b.extend(linear.b)
    if linear.b:
        cones.append(("nonneg", len(linear.b)))
    soc_start = []
    for rows in socs:
        start = len(b)
        soc_start.append(start)
        entries.extend((start + r, col, v) for r, col, v in rows.entries)
        b.extend(rows.b)
        cones.append(("soc", len(rows.b)))

    head_rows = np.full((n, 3), -1, dtype=np.int64)
    factors = np.full((n, 3), np.nan)
    for (i, j), (kind, index, factor) in heads.items():
        head_rows[i, j] = lin_start + index if kind == "lin" else soc_start[index]
        factors[i, j] = factor
    r_idx, c_idx, vals = zip(*entries, strict=True) if entries else ((), (), ())
    A = sp.csc_matrix((vals, (r_idx, c_idx)), shape=(len(b), n_var))
    return ConicData(
        A=A,
        b=np.asarray(b, dtype=float),
        cones=cones,
        n_t=m,
        margin_columns=margin_columns,
        head_rows=head_rows,
        factors=factors,
        eq_rows=int(rank),
        multiplier_map=T,
        bound_column=bound_column,
    )


def _bound_rows(grasp: Grasp, bound: str, column: int, linear: _Rows, socs: list) -> None:
    """Append the rows of τ ≥ n_i·p_i (``normal``) or τ ≥ ‖p_i‖ (``force``) per contact."""
    for i in range(grasp.n_contacts):
        c = int(grasp.offsets[i])
        if grasp.models[i] == FRICTIONLESS:
            linear.add({c: 1.0, column: -1.0}, 0.0)
            continue
        p_cols = [c, c + 1, c + 2]
        if bound == "normal":
            linear.add({**dict(zip(p_cols, grasp.normals[i], strict=True)), column: -1.0}, 0.0)
            continue
        rows = _Rows()
        rows.add({column: -1.0}, 0.0)
        for col in p_cols:
            rows.add({col: -1.0}, 0.0)
        socs.append(rows)


def normal_force_weights(grasp: Grasp) -> np.ndarray:
    """c (len(t),) with cᵀt = Σ_i n_i·p_i, the total normal force [N] (λ_i for a
    frictionless contact, whose force is λ_i n_i)."""
    c = np.zeros(grasp.size)
    for i in range(grasp.n_contacts):
        start = int(grasp.offsets[i])
        if grasp.models[i] == FRICTIONLESS:
            c[start] = 1.0
        else:
            c[start : start + 3] = grasp.normals[i]
    return c


def _with(column: int | None, value: float, coefficients: dict[int, float]) -> dict:
    """``coefficients`` with ``value`` added at ``column`` (when there is one)."""
    out = dict(coefficients)
    if column is not None:
        out[column] = out.get(column, 0.0) + value
    return out


def certificate_from_duals(data: ConicData, z: np.ndarray):
    """The infeasibility certificate (u, λ) held by the duals z of the margin problem.

    Returns a :class:`gfobench.problems.check.Certificate` with λ normalized to Σλ = 1.
    """
    from .check import Certificate

    z = np.asarray(z, dtype=float)
    lam = np.where(data.head_rows >= 0, data.factors * z[np.maximum(data.head_rows, 0)], np.nan)
    u = data.multiplier_map @ z[: data.eq_rows]
    total = np.nansum(lam)
    if total > 0:
        lam, u = lam / total, u / total
    return Certificate(u=u, lam=np.where(np.isnan(lam), np.nan, np.maximum(lam, 0.0)))
