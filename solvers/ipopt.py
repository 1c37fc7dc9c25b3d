"""Nonlinear programming: ``barrier:ipopt`` and ``margin:ipopt`` (Ipopt through CasADi,
exact first and second derivatives).

Both are in slack form over x = (t, s), with the reduced equilibrium as equality
constraints whose right-hand side is a CasADi parameter p = wr:

* ``barrier``: min Σ ω_ij/(2 s_ij²)  s.t.  σ_ij(t) + s_ij ≤ 0,  Gr t + wr = 0,  s ≥ 0 (as
  bounds). At the optimum s_ij = −σ_ij and the cost is V_0. The naive form, V_0(t) alone,
  meets NaN derivatives wherever an iterate leaves the interior; here a violated σ only
  violates a constraint.
* ``margin``: max s  s.t.  σ_ij(t) + s ≤ 0,  Gr t + wr = 0 (s free).

The start is strictly interior in s and has p ≠ 0: a nominal squeeze (each contact
pushing along its normal with (fmin + fmax)/2, λ the same for frictionless contacts)
projected onto Gr t + wr = 0, with s_ij = max(−σ_ij, κ) (κ = κ_rel · min fmin) for the
barrier and s = −max σ_ij for the margin; ``warm_start`` forces replace the squeeze.

Ipopt's tolerances are absolute, so both are posed in a force unit of the grasp,
F = min fmin (:func:`force_unit`), and a soft contact's torsion m as m/e
(e = μ_τ/μ, the coordinate in which its friction cone is round, as ``barrier:newton``
poses it): x = (D⁻¹t/F, s/F) with D (:func:`variable_scale`) e at the torsions and 1
elsewhere, the constraints divided by F, the barrier's cost multiplied by F²
(Σ ω/(2 (s/F)²)). Posed in newtons, the two-disk hand at 10⁴ times its force limits
(V_0 ≈ 5e-8) ended ``Solve_Succeeded`` 6 % above the optimum, and a grasp of 10 nN limits
was declared infeasible at a margin of +5e-9 N.

σ is written in CasADi symbolics by :func:`sigma_casadi`, which mirrors
:mod:`gfobench.problems.sigma` formula by formula (CasADi needs its own expression graph;
the tests compare both numerically). Options: the level's ``tol``, ``acceptable_tol``,
``constr_viol_tol``, ``compl_inf_tol`` and ``bound_relax_factor`` (0 at ``high``: Ipopt's
default relaxes the bounds s ≥ 0 by 1e-8), ``max_cpu_time``/``max_wall_time`` from the
time limit, quiet (``print_level`` 0, ``sb``), and Ipopt's own ``max_iter`` and
``mu_strategy`` when a caller gives them. One ``nlpsol`` is built per grasp structure,
accuracy level and time limit and reused for new wrenches (the setup time is building it, when
this solve does, and the start point; the solve time is CasADi's ``t_wall_total``). The
margin's multipliers give the infeasibility certificate.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import casadi as ca
import numpy as np

from gfobench.problems import Grasp
from gfobench.problems.check import Certificate
from gfobench.problems.contacts import FRICTIONLESS, SOFT, friction_alpha
from gfobench.problems.cost import KAPPA_REL
from gfobench.problems.evaluate import constraint_values

from . import backend_settings, common
from .backends import IPOPT
from .base import Result, Solver

#: Ipopt return status → outcome (anything else, e.g. Solved_To_Acceptable_Level, fails)
OUTCOME = {
    "Solve_Succeeded": "solved",
    "Infeasible_Problem_Detected": "infeasible",
    "Maximum_CpuTime_Exceeded": "timeout",
    "Maximum_WallTime_Exceeded": "timeout",
}


def sigma_casadi(grasp: Grasp, t: ca.SX) -> tuple[ca.SX, np.ndarray]:
    """Every σ_ij(t) as one CasADi column, mirroring :mod:`gfobench.problems.sigma`.

    Parameters
    ----------
    t : CasADi column (len(t),) of contact components [N, N·m].

    Returns
    -------
    sigma : (K,) the constraints in contact order, j = max force, min normal force,
        friction (frictionless: the first two) [N].
    index : (K, 2) int, the (i, j) of each row.
    """
    alpha = friction_alpha(grasp.mu)
    rows, index = [], []
    for i in range(grasp.n_contacts):
        x = t[int(grasp.offsets[i]) : int(grasp.offsets[i + 1])]
        fmin, fmax = float(grasp.fmin[i]), float(grasp.fmax[i])
        if grasp.models[i] == FRICTIONLESS:
            rows += [x[0] - fmax, fmin - x[0]]
            index += [(i, 0), (i, 1)]
            continue
        p = x[:3]
        r = ca.norm_2(p)
        pn = ca.dot(ca.DM(grasp.normals[i]), p)
        if grasp.models[i] == SOFT:
            e = float(grasp.torsion[i] / grasp.mu[i])
            friction = alpha[i] * ca.norm_2(ca.vertcat(p, x[3] / e)) - pn
        else:
            friction = alpha[i] * r - pn
        rows += [r - fmax, fmin - pn, friction]
        index += [(i, 0), (i, 1), (i, 2)]
    return ca.vertcat(*rows), np.array(index, dtype=np.int64).reshape(-1, 2)


def squeeze_start(grasp: Grasp) -> np.ndarray:
    """A nominal squeeze t (len(t),) projected onto Gr t + wr = 0: each contact pushes
    along its normal with (fmin + fmax)/2 [N] (torsions zero)."""
    t = np.zeros(grasp.size)
    nominal = 0.5 * (grasp.fmin + grasp.fmax)
    for i in range(grasp.n_contacts):
        c = int(grasp.offsets[i])
        if grasp.models[i] == FRICTIONLESS:
            t[c] = nominal[i]
        else:
            t[c : c + 3] = nominal[i] * grasp.normals[i]
    eq = grasp.equilibrium
    return t - eq.Gr.T @ (eq.Gr @ t + eq.wr)


def force_unit(grasp: Grasp) -> float:
    """F = min fmin [N]: the unit in which the NLPs are posed (κ's too)."""
    return float(np.min(grasp.fmin))


def variable_scale(grasp: Grasp) -> np.ndarray:
    """t = F D x (len(t),): F the force unit, D e = μ_τ/μ [m] at each soft contact's
    torsion and 1 elsewhere."""
    scale = np.full(grasp.size, force_unit(grasp))
    soft = np.flatnonzero(grasp.models == SOFT)
    scale[grasp.offsets[soft] + 3] *= grasp.torsion[soft] / grasp.mu[soft]
    return scale


@dataclass
class IpoptModel:
    """One CasADi ``nlpsol`` for one grasp structure, accuracy level and time limit.

    Attributes
    ----------
    solver : the nlpsol; index : (K, 2) the (i, j) of each σ row.
    lbx, ubx, lbg, ubg : bounds; rank : number of equality rows (they come first in g).
    unit : the force unit F [N] of :func:`force_unit` (s/F is the slacks' variable, p =
        wr/F);  scale : (len(t),) F D of :func:`variable_scale` (t = F D x).
    """

    solver: ca.Function
    index: np.ndarray
    lbx: np.ndarray
    ubx: np.ndarray
    lbg: np.ndarray
    ubg: np.ndarray
    rank: int
    unit: float
    scale: np.ndarray


class _IpoptSolver(Solver):
    """Shared machinery: building, caching and calling the nlpsol, mapping its status."""

    backend = "ipopt"
    backends = {"ipopt": IPOPT}

    def __init__(self, **options):
        super().__init__(**options)
        self._models = common.ModelCache()

    @classmethod
    def backend_version(cls, **options) -> str | None:
        if not ca.has_nlpsol("ipopt"):
            return None
        return f"casadi {ca.__version__}"

    def _cost(self, grasp: Grasp, s: ca.SX, index: np.ndarray) -> ca.SX:
        """The objective in the slacks s (in the unit F: s/F); ``index`` (K, 2) is the
        (i, j) of each σ row."""
        raise NotImplementedError

    def _n_slacks(self, n_sigma: int) -> int:
        """How many slack variables s follow t, given K = ``n_sigma`` constraints."""
        raise NotImplementedError

    def _slack_lower_bounds(self, k: int) -> np.ndarray:
        """Lower bounds (k,) of the slacks."""
        raise NotImplementedError

    def _start_slacks(self, grasp: Grasp, sigma: np.ndarray) -> np.ndarray:
        """The slacks' start from the start's σ values (K,)."""
        raise NotImplementedError

    def _build(self, grasp: Grasp, settings: str, time_limit: float | None) -> IpoptModel:
        eq = grasp.equilibrium
        m = grasp.size
        unit, scale = force_unit(grasp), variable_scale(grasp)
        t = ca.SX.sym("t", m)
        sigma, index = sigma_casadi(grasp, ca.DM(scale) * t)
        k = self._n_slacks(index.shape[0])
        s = ca.SX.sym("s", k)
        p = ca.SX.sym("p", eq.rank)
        g = ca.vertcat(ca.mtimes(ca.DM(eq.Gr * (scale / unit)), t) + p, sigma / unit + s)
        options = backend_settings.tolerances("ipopt", settings)
        options |= backend_settings.time_limit_options("ipopt", time_limit)
        options |= {"print_level": 0, "sb": "yes"} | self.native_options()
        solver = ca.nlpsol(
            "gfo", "ipopt",
            {"x": ca.vertcat(t, s), "p": p, "f": self._cost(grasp, s, index), "g": g},
            {"print_time": False, "record_time": True, "ipopt": options},
        )
        n_sigma = index.shape[0]
        lbx = np.r_[np.full(m, -np.inf), self._slack_lower_bounds(k)]
        return IpoptModel(
            solver, index, lbx, np.full(m + k, np.inf),
            np.r_[np.zeros(eq.rank), np.full(n_sigma, -np.inf)], np.zeros(eq.rank + n_sigma),
            eq.rank, unit, scale,
        )

    def _solve(self, grasp, settings, warm_start, time_limit) -> Result:
        if not grasp.equilibrium.in_range:
            return common.outside_range(self.id, grasp)
        start = time.perf_counter()
        key = (common.structure_key(grasp), settings, time_limit)
        model = self._models.get(key)
        built = model is None
        if built:
            model = self._models.put(key, self._build(grasp, settings, time_limit))
        t0 = squeeze_start(grasp) if warm_start is None else np.asarray(warm_start, float)
        sigma0 = constraint_values(grasp, t0)[model.index[:, 0], model.index[:, 1]]
        unit = model.unit
        x0 = np.r_[t0 / model.scale, self._start_slacks(grasp, sigma0) / unit]
        setup = time.perf_counter() - start
        out = model.solver(x0=x0, p=np.asarray(grasp.equilibrium.wr) / unit, lbx=model.lbx,
                           ubx=model.ubx, lbg=model.lbg, ubg=model.ubg)
        stats = model.solver.stats()
        raw = str(stats["return_status"])
        x = np.asarray(out["x"]).ravel()[: grasp.size] * model.scale
        lam_g = np.asarray(out["lam_g"]).ravel()
        fields = {
            "iterations": int(stats["iter_count"]),
            "setup_time_s": setup,
            "solve_time_s": float(stats["t_wall_total"]),
            "info": {"raw_status": raw, "model_built": built,
                     "backend_options": backend_settings.tolerances("ipopt", settings)
                     | self.native_options()},
        }
        return common.conclude(
            self.id, self.formulation_record(), grasp, OUTCOME.get(raw, "failed"), x,
            self._objective(float(out["f"]), unit),
            lambda: self._certificate(grasp, model, lam_g),
            **fields,
        )

    def _objective(self, f: float, unit: float) -> float:
        """The formulation's objective from Ipopt's cost f, posed in the force unit."""
        raise NotImplementedError

    def _certificate(self, grasp: Grasp, model: IpoptModel,
                     lam_g: np.ndarray) -> Certificate | None:
        """An infeasibility certificate from the multipliers λ_g, or None."""
        return None


class IpoptBarrier(_IpoptSolver):
    """``barrier:ipopt``: min Σ ω/(2s²) s.t. σ(t) + s ≤ 0, Gr t + wr = 0, s ≥ 0."""

    formulation = "barrier"

    def _n_slacks(self, n_sigma: int) -> int:
        return n_sigma

    def _slack_lower_bounds(self, k: int) -> np.ndarray:
        return np.zeros(k)

    def _cost(self, grasp: Grasp, s: ca.SX, index: np.ndarray) -> ca.SX:
        weights = grasp.weights[index[:, 0], index[:, 1]]
        return ca.sum1(ca.DM(weights / 2.0) / s**2)

    def _start_slacks(self, grasp: Grasp, sigma: np.ndarray) -> np.ndarray:
        return np.maximum(-sigma, KAPPA_REL * float(np.min(grasp.fmin)))

    def _objective(self, f: float, unit: float) -> float:
        return f / unit**2


class IpoptMargin(_IpoptSolver):
    """``margin:ipopt``: max s s.t. σ(t) + s ≤ 0, Gr t + wr = 0."""

    formulation = "margin"

    def _n_slacks(self, n_sigma: int) -> int:
        return 1

    def _slack_lower_bounds(self, k: int) -> np.ndarray:
        return np.full(k, -np.inf)

    def _cost(self, grasp: Grasp, s: ca.SX, index: np.ndarray) -> ca.SX:
        return -s

    def _start_slacks(self, grasp: Grasp, sigma: np.ndarray) -> np.ndarray:
        return np.array([-np.max(sigma)])

    def _objective(self, f: float, unit: float) -> float:
        return -f * unit

    def _certificate(self, grasp: Grasp, model: IpoptModel,
                     lam_g: np.ndarray) -> Certificate:
        """(u, λ) from Ipopt's multipliers: CasADi's Lagrangian is f + λ_gᵀ g, so the
        rows σ + s ≤ 0 give λ_ij ≥ 0 (Σλ = 1 at a stationary point) and the equality rows
        y with u = T y (:attr:`Equilibrium.multiplier_map`). Posed in the force unit F,
        f, and g are those in newtons over F: the same multipliers."""
        lam = np.where(np.isnan(grasp.weights), np.nan, 0.0)
        lam[model.index[:, 0], model.index[:, 1]] = np.maximum(lam_g[model.rank :], 0.0)
        u = grasp.equilibrium.multiplier_map @ lam_g[: model.rank]
        total = np.nansum(lam)
        return Certificate(u=u / total, lam=lam / total)
