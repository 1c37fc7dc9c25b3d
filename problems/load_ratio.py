"""Load-ratio families: instances whose feasibility is known by construction.

From a base grasp whose w = 0 is strictly feasible (margin s*(0) > :data:`REST_MARGIN`), a
load direction d ∈ range(G) and the largest load along it,

    λ_max = max λ  s.t.  G t + λ d = 0,  σ_ij(t) ≤ 0        (one SOCP),

the member at ratio r carries the wrench w = r · λ_max · d. The feasible set of loads is
convex and holds 0 strictly inside, so r < 1 is feasible and r > 1 infeasible: the labels
are ``feasible`` / ``infeasible`` by construction, no solver is asked.

Names are rebuildable from the name alone: ``<base>-lr<ratio>`` (``sphere-n8-s1-lr0.9``,
``fivefinger-lr1.1``), base any name :func:`gfobench.problems.instances.build_base` accepts, ratio
a plain decimal in canonical form (``0.5``, ``2``, not ``0.50`` or ``2.0``). Ratios within
:data:`BOUNDARY_GAP` of 1 are refused: their label would rest on λ_max's last digits.

The direction: a standard normal draw in the scaled wrench space (forces in N, torques
divided by the grasp length L), seeded by the first 8 bytes (little-endian) of the SHA-256
of the base name, projected onto range(G) there, scaled back (torques times L) and
normalized so that the scaled wrench ‖D d‖ = 1; λ_max is then in newtons of scaled wrench.
:func:`project_direction` and :func:`max_load` take a given direction instead.

λ_max is solved with Clarabel's own API on :func:`gfobench.problems.conic.conic_constraints`
(``margin=None``, zero wrench) plus one column for λ, with every tolerance the accuracy levels
set at :data:`SOLVE_TOL` (fixed, so that the instances do not move with the accuracy levels;
:data:`FALLBACK_TOL` where that ends AlmostSolved, as it does on some soft-finger
grasps); s*(0) the same way on the margin form. Both are cached per base within a process.

A member's wrench does not depend on the CPU: an interior-point λ_max differs between
machines (and between orderings of the contacts) in its last ~12 bits, so λ_max is rounded
to :data:`LAMBDA_DIGITS` significant digits and each component of the direction to
:data:`DIRECTION_DIGITS`; the wrench r · λ_max · d of these rounded numbers, and the
member's content hash, are then the same everywhere. Rounding moves λ_max by at most
5e-11 relative, far inside :data:`BOUNDARY_GAP`, so the labels stand.
"""

from __future__ import annotations

import hashlib
import re
from dataclasses import dataclass
from functools import cache

import numpy as np
import scipy.sparse as sp

from . import equilibrium, instances
from .conic import ConicData, conic_constraints
from .grasp import Grasp

#: the ratios of a family when none are given (docs/model.md: timing and scaling use 0.5)
RATIOS = (0.5, 0.9, 1.1, 2.0)
#: a ratio must differ from 1 by at least this
BOUNDARY_GAP = 1e-4
#: the least margin s*(0) [N] of a base at rest (docs/model.md's borderline is |s*| ≤ 1e-6)
REST_MARGIN = 1e-6
#: Clarabel's tolerances for λ_max and s*(0)
SOLVE_TOL = 1e-10
#: the tolerance of a second try where :data:`SOLVE_TOL` ends AlmostSolved
FALLBACK_TOL = 1e-7
#: significant digits kept of λ_max and of each component of the direction
LAMBDA_DIGITS = 10
DIRECTION_DIGITS = 12
_NAME = re.compile(r"(?P<base>.+)-lr(?P<ratio>[0-9]+(\.[0-9]+)?)")


class LoadRatioError(ValueError):
    """A name or base that cannot make a load-ratio member (the message says why)."""


@dataclass(frozen=True)
class LoadRatioMember:
    """One member of a load-ratio family.

    Attributes
    ----------
    grasp : the base grasp under w = ratio · lambda_max · direction, named after the member.
    base : the base instance's name;  ratio : r.
    label : ``feasible`` (r < 1) or ``infeasible`` (r > 1), by construction.
    lambda_max : the largest feasible load along the direction [N of scaled wrench].
    direction : (6,) d [N, N·m], in range(G), ‖D d‖ = 1.
    """

    grasp: Grasp
    base: str
    ratio: float
    label: str
    lambda_max: float
    direction: np.ndarray


def format_ratio(ratio: float) -> str:
    """The canonical text of a ratio in member names (``0.9``, ``2``)."""
    return np.format_float_positional(float(ratio), trim="-")


def member_name(base: str, ratio: float) -> str:
    """``<base>-lr<ratio>``, e.g. ``sphere-n8-s1-lr0.9``."""
    _check_ratio(float(ratio))
    return f"{base}-lr{format_ratio(ratio)}"


def parse_member_name(name: str) -> tuple[str, float]:
    """(base, ratio) of a member name; LoadRatioError when it is not one."""
    match = _NAME.fullmatch(name)
    if match is None:
        raise LoadRatioError(f"{name!r} is not <base>-lr<ratio>")
    ratio = float(match["ratio"])
    if format_ratio(ratio) != match["ratio"]:
        raise LoadRatioError(
            f"{name!r}: write the ratio as {format_ratio(ratio)!r} (canonical decimal)"
        )
    _check_ratio(ratio, name)
    return match["base"], ratio


def is_member_name(name: str) -> bool:
    """Whether ``name`` has the form ``<base>-lr<digits>`` of a load-ratio member (neither
    the base nor the ratio's canonical form is checked: :func:`member` says what is wrong)."""
    return _NAME.fullmatch(name) is not None


def _check_ratio(ratio: float, name: str | None = None) -> None:
    where = f"{name!r}: " if name else ""
    if not np.isfinite(ratio) or ratio < 0.0:
        raise LoadRatioError(f"{where}the ratio must be a finite number ≥ 0, not {ratio}")
    if abs(ratio - 1.0) < BOUNDARY_GAP:
        raise LoadRatioError(
            f"{where}ratio {ratio} is within {BOUNDARY_GAP:g} of the feasibility boundary "
            "r = 1, where no label is known by construction"
        )


def project_direction(grasp: Grasp, direction) -> np.ndarray:
    """``direction`` (6,) [N, N·m] projected onto range(G) in the scaled wrench space and
    normalized to ‖D d‖ = 1. LoadRatioError when nothing of it lies in range(G)."""
    scale = grasp.scale
    U, _, _ = np.linalg.svd(grasp.G_scaled, full_matrices=False)
    Ur = U[:, : grasp.equilibrium.rank]
    d_scaled = Ur @ (Ur.T @ (scale * np.asarray(direction, dtype=float)))
    norm = float(np.linalg.norm(d_scaled))
    if not norm > 1e-12:
        raise LoadRatioError(f"{grasp.name}: the load direction has no part in range(G)")
    return d_scaled / norm / scale


def seeded_direction(grasp: Grasp, base: str) -> np.ndarray:
    """The family's direction: a standard normal draw in the scaled wrench space, seeded
    by the SHA-256 of ``base``, through :func:`project_direction`."""
    seed = int.from_bytes(hashlib.sha256(base.encode()).digest()[:8], "little")
    draw = np.random.default_rng(seed).standard_normal(6)
    return round_significant(project_direction(grasp, draw / grasp.scale), DIRECTION_DIGITS)


def round_significant(x, digits: int) -> np.ndarray:
    """``x`` (any shape) rounded to ``digits`` significant decimal digits (0 stays 0)."""
    x = np.asarray(x, dtype=float)
    return np.array([float(f"{v:.{digits - 1}e}") for v in x.ravel()]).reshape(x.shape)


def _solve_max(grasp: Grasp, data: ConicData, column: sp.csc_matrix | None) -> float:
    """max of the last variable over the conic data (with ``column`` appended as a new
    last variable when given), by Clarabel at :data:`SOLVE_TOL`, or at
    :data:`FALLBACK_TOL` (still far inside :data:`BOUNDARY_GAP`) when that ends
    AlmostSolved."""
    import clarabel

    from gfobench.solvers.clarabel_api import clarabel_settings, maximize_last

    A = data.A if column is None else sp.hstack([data.A, column], format="csc")
    for tol in (SOLVE_TOL, FALLBACK_TOL):
        result = maximize_last(A, data.b, data.clarabel_cones(), clarabel_settings(tol=tol)).solve()
        if result.status != clarabel.SolverStatus.AlmostSolved:
            break
    if result.status != clarabel.SolverStatus.Solved:
        raise LoadRatioError(f"{grasp.name}: Clarabel could not solve ({result.status})")
    return float(result.x[-1])


def rest_margin(grasp: Grasp) -> float:
    """s*(0): the margin problem's optimum under w = 0 [N]."""
    return _solve_max(grasp, conic_constraints(grasp, margin="shared", wrench=np.zeros(6)), None)


def max_load(grasp: Grasp, direction: np.ndarray) -> float:
    """λ_max = max λ s.t. G t + λ d = 0, σ_ij(t) ≤ 0, for d (6,) in range(G) [N, N·m]."""
    data = conic_constraints(grasp, margin=None, wrench=np.zeros(6))
    d_reduced = equilibrium.reduce_equilibrium(grasp.G, np.asarray(direction, dtype=float),
                                               grasp.scale)[2]
    rows = np.arange(data.eq_rows)
    column = sp.csc_matrix(
        (d_reduced, (rows, np.zeros(data.eq_rows, dtype=int))), shape=(data.A.shape[0], 1)
    )
    return _solve_max(grasp, data, column)


@cache
def _base(base: str) -> tuple[Grasp, np.ndarray, float]:
    """The base grasp, its direction and λ_max (one pair of SOCPs per base and process)."""
    grasp = instances.build_base(base)
    margin = rest_margin(grasp)
    if not margin > REST_MARGIN:
        raise LoadRatioError(
            f"{base}: w = 0 is not strictly feasible (s*(0) = {margin:.3g} N ≤ "
            f"{REST_MARGIN:g} N), so it cannot base a load-ratio family"
        )
    direction = seeded_direction(grasp, base)
    lam = float(round_significant(max_load(grasp, direction), LAMBDA_DIGITS))
    if not lam > 0.0:
        raise LoadRatioError(f"{base}: λ_max = {lam:.3g} ≤ 0 along the family's direction")
    return grasp, direction, lam


def member(name: str) -> LoadRatioMember:
    """The member called ``name`` (``<base>-lr<ratio>``).

    Raises LoadRatioError for a malformed name or an unsuitable base, and
    :class:`gfobench.problems.instances.UnknownInstance` for an unknown base.
    """
    base, ratio = parse_member_name(name)
    grasp, direction, lam = _base(base)
    return LoadRatioMember(
        grasp=grasp.with_wrench(ratio * lam * direction, name=name),
        base=base,
        ratio=ratio,
        label="feasible" if ratio < 1.0 else "infeasible",
        lambda_max=lam,
        direction=direction.copy(),
    )


def family(base_name: str, ratios=RATIOS) -> list[LoadRatioMember]:
    """The members of ``base_name``'s family at ``ratios``, in the order given."""
    return [member(member_name(base_name, r)) for r in ratios]

