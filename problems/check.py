"""The checker: judges forces and infeasibility certificates from the instance alone.

Solvers never judge their own results; every verdict the suite reports comes from here.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .contacts import FRICTIONLESS, SOFT, friction_alpha
from .evaluate import barrier_cost, constraint_values
from .grasp import Grasp

#: tolerance of each accuracy setting (docs/solvers.md): ``high`` is 1e-9, the
#: high-accuracy level of QP benchmarks and what double precision attains on these problems
SETTINGS_TOL = {"low": 1e-4, "default": 1e-7, "high": 1e-9}
#: the splits θ tried for a soft contact's certificate term (any split gives a valid bound)
SOFT_SPLITS = np.linspace(0.0, 1.0, 101)


@dataclass(frozen=True)
class Certificate:
    """An infeasibility certificate: multipliers of the margin problem.

    Attributes
    ----------
    u : (6,) wrench multiplier (of G t + w = 0).
    lam : (n, 3) λ_ij ≥ 0 of σ_ij ≤ 0 (NaN past a model's constraint count), Σλ = 1.
    """

    u: np.ndarray
    lam: np.ndarray

    def to_dict(self) -> dict:
        """The certificate as JSON-ready data: ``u`` and ``lambda`` (null past a model's
        constraint count)."""
        return {
            "u": [float(v) for v in self.u],
            "lambda": [[None if np.isnan(v) else float(v) for v in row] for row in self.lam],
        }

    @classmethod
    def from_dict(cls, data: dict) -> Certificate:
        """The certificate of :meth:`to_dict`'s data."""
        lam = np.array([[np.nan if v is None else v for v in row] for row in data["lambda"]])
        return cls(u=np.asarray(data["u"], dtype=float), lam=lam)


@dataclass(frozen=True)
class CheckReport:
    """What the checker found.

    Attributes
    ----------
    equilibrium_residual : ‖D(G t + w)‖, D dividing torque rows by the grasp length.
    sigma : (n, 3) every σ_ij [N] (NaN past a model's constraint count).
    barrier_cost : V_0(t) (+∞ outside the interior).
    min_margin : −max σ_ij [N].
    tol : the tolerance of the verdict.
    passed : residual ≤ tol·(1 + ‖D w‖) and every σ_ij ≤ tol·fmax_i (each contact's rows
        against its own force scale: one contact of large fmax must not excuse another's
        pull or slip).
    certificate_bound : the certificate's bound (> 0 proves infeasibility) or None.
    certificate_verified : whether a given certificate proves infeasibility, or None.
    """

    equilibrium_residual: float
    sigma: np.ndarray
    barrier_cost: float
    min_margin: float
    tol: float
    passed: bool
    certificate_bound: float | None = None
    certificate_verified: bool | None = None


def check(
    grasp: Grasp,
    forces: np.ndarray | None,
    certificate: Certificate | None = None,
    tol: float | str = "default",
) -> CheckReport:
    """Judge contact forces t (len(t),) and/or an infeasibility certificate.

    ``tol`` is a number or a settings name (``low``, ``default``, ``high``). With
    ``forces=None`` only the certificate is judged (the force fields are NaN).
    """
    tol = SETTINGS_TOL[tol] if isinstance(tol, str) else float(tol)
    bound = verified = None
    if certificate is not None:
        bound = certificate_bound(grasp, certificate)
        verified = bool(np.isfinite(bound) and bound > 0.0)
    if forces is None:
        nan = float("nan")
        return CheckReport(nan, np.full((grasp.n_contacts, 3), nan), nan, nan, tol, False,
                           bound, verified)
    t = np.asarray(forces, dtype=float)
    if t.shape != (grasp.size,) or not np.all(np.isfinite(t)):
        nan = float("nan")
        return CheckReport(nan, np.full((grasp.n_contacts, 3), nan), float("inf"), nan, tol,
                           False, bound, verified)
    scale = grasp.scale
    residual = float(np.linalg.norm(scale * (grasp.G @ t + grasp.external_wrench)))
    S = constraint_values(grasp, t)
    worst = float(np.nanmax(S))
    V0 = barrier_cost(grasp, t, 0.0)[0] if worst < 0 else float("inf")
    w_norm = float(np.linalg.norm(scale * grasp.external_wrench))
    beyond = float(np.nanmax(S - tol * grasp.fmax[:, None]))
    passed = residual <= tol * (1.0 + w_norm) and beyond <= 0.0
    return CheckReport(residual, S, float(V0), -worst, tol, bool(passed), bound, verified)


def certificate_bound(grasp: Grasp, certificate: Certificate) -> float:
    """The certificate's bound; a value > 0 proves that no feasible t exists.

    The bound is derived in docs/model.md, "Infeasibility certificates".

    For feasible t, Σλσ(t) + uᵀ(G t + w) ≤ 0; with v_i = G_iᵀu + (Σ_j λ_ij β_ij) n_i and
    a_i = Σ_j λ_ij α_ij it is at least
    ``uᵀw + Σλγ − Σ_i fmax_i · max(0, ‖v_i‖ − a_i)`` (hard), since ‖p_i‖ ≤ fmax_i.

    Frictionless: v_i = G_iᵀu + λ_i1 − λ_i2 and the term is fmax_i · max(0, −v_i).
    Soft (v_i = (v_p, v_m)): v_p is split as (1−θ)v_p for the ‖p‖ row and θ v_p for the
    elliptic row; with ‖p‖ ≤ fmax and ‖(p, m/e)‖ ≤ fmax/α the term is
    ``fmax · max(0, ‖(1−θ)v_p‖ − λ_i1) + (fmax/α) · max(0, ‖(θ v_p, e v_m)‖ − α λ_i3)``,
    minimized over θ in :data:`SOFT_SPLITS` and then, the term being convex in θ, by a
    bounded scalar search around the best grid point (every θ gives a valid bound).
    """
    u = np.asarray(certificate.u, dtype=float)
    lam = np.asarray(certificate.lam, dtype=float)
    if u.shape != (6,) or lam.shape != (grasp.n_contacts, 3):
        return float("-inf")
    finite = np.isfinite(lam)
    if not np.all(np.isfinite(u)) or np.any(lam[finite] < 0):
        return float("-inf")
    lam = np.where(finite, lam, 0.0)
    alpha = friction_alpha(grasp.mu)
    Gu = grasp.G.T @ u
    total = float(u @ grasp.external_wrench)
    for i in range(grasp.n_contacts):
        l0, l1, l2 = lam[i]
        fmax, fmin = float(grasp.fmax[i]), float(grasp.fmin[i])
        x = Gu[grasp.offsets[i] : grasp.offsets[i + 1]]
        if grasp.models[i] == FRICTIONLESS:
            total += -l0 * fmax + l1 * fmin - fmax * max(0.0, -(x[0] + l0 - l1))
            continue
        total += -l0 * fmax + l1 * fmin
        v_p = x[:3] - (l1 + l2) * grasp.normals[i]
        if grasp.models[i] == SOFT:
            e = float(grasp.torsion[i] / grasp.mu[i])
            a = float(alpha[i])
            norms_p = np.abs(1.0 - SOFT_SPLITS) * np.linalg.norm(v_p)
            norms_q = np.sqrt((SOFT_SPLITS * np.linalg.norm(v_p)) ** 2 + (e * x[3]) ** 2)
            terms = fmax * np.maximum(0.0, norms_p - l0) + fmax / a * np.maximum(
                0.0, norms_q - a * l2
            )
            total -= min(float(np.min(terms)), _refined_split(
                float(np.linalg.norm(v_p)), e * float(x[3]), l0, l2, fmax, a,
                float(SOFT_SPLITS[np.argmin(terms)])))
        else:
            total -= fmax * max(0.0, float(np.linalg.norm(v_p)) - (l0 + alpha[i] * l2))
    return float(total)


def _refined_split(vp: float, em: float, l0: float, l2: float, fmax: float, a: float,
                   theta0: float) -> float:
    """The soft term of :func:`certificate_bound` minimized over θ ∈ [0, 1] near θ0."""
    from scipy.optimize import minimize_scalar

    def term(theta: float) -> float:
        return fmax * max(0.0, (1.0 - theta) * vp - l0) + fmax / a * max(
            0.0, float(np.hypot(theta * vp, em)) - a * l2)

    step = 1.0 / (len(SOFT_SPLITS) - 1)
    lo, hi = max(0.0, theta0 - step), min(1.0, theta0 + step)
    found = minimize_scalar(term, bounds=(lo, hi), method="bounded",
                            options={"xatol": 1e-14})
    return float(min(term(float(found.x)), term(theta0)))


def component_radii(grasp: Grasp) -> np.ndarray:
    """R_i (n,): ‖t_i‖ ≤ R_i for every t_i that satisfies contact i's σ_i·(t_i) ≤ 0.

    Hard: ‖p‖ ≤ fmax. Soft: ‖p‖ ≤ fmax and α‖(p, m/e)‖ ≤ n·p ≤ fmax give |m| ≤ e·fmax/α,
    so R = fmax·√(1 + (e/α)²). Frictionless: 0 < λ ≤ fmax.
    """
    R = np.array(grasp.fmax, dtype=float)
    soft = grasp.models == SOFT
    if np.any(soft):
        e = grasp.torsion[soft] / grasp.mu[soft]
        R[soft] *= np.sqrt(1.0 + (e / friction_alpha(grasp.mu[soft])) ** 2)
    return R


@dataclass(frozen=True)
class BarrierBound:
    """The checker's certificate of a barrier optimum at forces t.

    Attributes
    ----------
    value : V_0(t) (+∞ outside the interior).
    reduced_gradient : ‖P ∇V_0(t)‖, P the orthogonal projector onto ker G.
    decrement : ½ gᵀ H⁻¹ g on ker G (g, H the reduced gradient and Hessian): the quadratic
        model's estimate of V_0(t) − V*, not a bound (NaN where H is not positive definite).
    bound : a proven bound on V_0(t) − V* (see :func:`barrier_bound`).
    """

    value: float
    reduced_gradient: float
    decrement: float
    bound: float


def kernel_basis(grasp: Grasp) -> np.ndarray:
    """Z (len(t), len(t) − rank): orthonormal columns spanning ker G."""
    Gr = np.asarray(grasp.equilibrium.Gr, dtype=float)
    _, _, Vt = np.linalg.svd(Gr, full_matrices=True)
    return Vt[Gr.shape[0]:].T


def dense_hessian(grasp: Grasp, blocks) -> np.ndarray:
    """The (len(t), len(t)) Hessian of V from :func:`evaluate.barrier_cost`'s blocks."""
    H = np.zeros((grasp.size, grasp.size))
    for group, Hk in blocks:
        for k, columns in enumerate(group.columns):
            H[np.ix_(columns, columns)] += Hk[k]
    return H


def barrier_bound(grasp: Grasp, forces: np.ndarray) -> BarrierBound:
    """Certify how far V_0(t) can lie above the barrier optimum V*, from the grasp alone.

    V_0 is convex on the feasible set F = {t : G t + w = 0, σ(t) ≤ 0} (each φ is convex
    and increasing on σ < 0 and each σ_ij is convex). For t ∈ F and every y ∈ F,
    V_0(y) ≥ V_0(t) + gᵀ(y − t) with g = ∇V_0(t), and y − t ∈ ker G, so gᵀ(y − t) =
    (P g)ᵀ(y − t). Contact by contact ‖y_i − t_i‖ ≤ R_i + ‖t_i‖ (:func:`component_radii`),
    hence

        V_0(t) − V* ≤ Σ_i ‖(P g)_i‖ · (R_i + ‖t_i‖).

    The bound is sound whatever produced t (it only uses convexity and the box every
    feasible force lies in); it is small when the reduced gradient is, that is, at a
    polished optimum. The Newton decrement ½ gᵀH⁻¹g on ker G is reported beside it as
    the quadratic model's estimate. The equilibrium residual of t is the checker's to
    judge (:func:`check`); the bound treats t as lying on G t + w = 0.
    """
    t = np.asarray(forces, dtype=float)
    V, g, blocks = barrier_cost(grasp, t, 0.0)
    if not np.isfinite(V):
        return BarrierBound(float(V), float("inf"), float("nan"), float("inf"))
    return convexity_bound(grasp, t, float(V), g, dense_hessian(grasp, blocks))


def convexity_bound(grasp: Grasp, t: np.ndarray, value: float, gradient: np.ndarray,
                    hessian: np.ndarray) -> BarrierBound:
    """The bound of :func:`barrier_bound` for any convex cost, finite and smooth on the
    interior of the feasible set: its ``value`` at t (len(t),), its ``gradient`` (len(t),)
    and ``hessian`` (len(t), len(t)) there give Σ_i ‖(P g)_i‖ · (R_i + ‖t_i‖) ≥ f(t) − f*
    and the decrement (the same convexity argument; used for ``lmi-logdet`` too)."""
    Z = kernel_basis(grasp)
    r = Z.T @ gradient
    Pg = Z @ r
    Hr = Z.T @ hessian @ Z
    try:
        decrement = 0.5 * float(r @ np.linalg.solve(Hr, r)) if len(r) else 0.0
    except np.linalg.LinAlgError:
        decrement = float("nan")
    R = component_radii(grasp)
    bound = 0.0
    for i in range(grasp.n_contacts):
        part = slice(grasp.offsets[i], grasp.offsets[i + 1])
        bound += float(np.linalg.norm(Pg[part])) * (R[i] + float(np.linalg.norm(t[part])))
    return BarrierBound(value, float(np.linalg.norm(Pg)), decrement, bound)


def margin_upper_bound(grasp: Grasp, multipliers: Certificate) -> float:
    """An upper bound on the margin optimum s* from multipliers (u, λ ≥ 0) [N].

    For t with G t + w = 0 and σ(t) ≤ −s* and s* ≥ 0, t lies in the box of
    :func:`certificate_bound`, so Σλσ(t) ≥ b (the bound of those multipliers) while
    Σλσ(t) ≤ −s*·Σλ: s* ≤ −b/Σλ whenever s* ≥ 0. Returns max(−b/Σλ, 0), a bound on s*
    in every case (−∞ handling: +∞ when the multipliers are unusable).
    """
    lam = np.asarray(multipliers.lam, dtype=float)
    total = float(np.nansum(lam))
    b = certificate_bound(grasp, multipliers)
    if not (np.isfinite(b) and total > 0.0):
        return float("inf")
    return max(-b / total, 0.0)
