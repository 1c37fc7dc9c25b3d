"""The paper's barrier/Newton solvers: ``barrier:newton`` and ``barrier:newton-phase1``.

Both minimize the paper's cost V_κ (eq. 14, :mod:`gfobench.problems.cost`) over the
equilibrium set {t : G t + w = 0} by damped Newton with an Armijo line search, in t, with
the structured step of :mod:`gfobench.solvers.newton.kernels` (block-diagonal Hessian,
an r×r Schur complement of the row-reduced G, or for small grasps with dim ker G ≤ r the
reduced Hessian in a basis of ker G; O(n) per step). A wrench outside range(G)
is ``infeasible`` at once, with the certificate ``(u_out, λ = 0)``.

``barrier:newton`` — the procedure of §6 (Problem 1), with errata 4 and 5 of docs/errata.md:

1. κ̄ = κ_rel · min fmin (κ_rel = 1e-2); minimize V_κ̄ from the warm start or the best projected
   multiple β·t_nom, β ∈ {1, √2, 2, 2√2}, of the nominal squeeze t_nom (every contact
   pushing along n at (fmin + fmax)/2): the one with the least max σ. A start outside
   Ω^κ̄ would meet the stiff quadratic pieces of V_κ̄ (curvature 3/κ̄⁴): a loose phase
   comes first, V_K from K = 3 · min fmin, then K ← K/10 while K > κ̄ and the point is
   outside Ω^κ̄ (the minimizer of V_κ̄ is unchanged; docs/newton.md has the measurement
   that chose it).
2. Proposition 2: when every σ_ij < −κ at the minimizer it is argmin V_0 → ``optimal``.
3. Proposition 3 (as docs/errata.md reads it): ``infeasible`` when the box 𝒴 of eq. (20)
   around ŷ_κ holds no feasible point. The proposition holds in any basis of ker G; the
   one used is [−B⁻¹N; I] of a pivoted elimination of Gr's r ≤ 6 rows
   (:func:`.kernels.kernel_coordinates`), whose coordinates are t's m − r free components
   y = t_N themselves, so no basis is formed and the box is bounds on t_N.
   Δk_i = safety · κ · max over a grid of ξ of |[dŷ/dξ]_i| (dŷ/dξ = −H⁻¹ ∂²V/∂y∂ξ at
   (ξ, ŷ_ξ), the implicit-function theorem), and at least safety · max |ŷ_ξ,i − ŷ_κ,i|
   (the displacement the grid itself shows). The grid is ξ_j = κ · m^(−j/8),
   j = 0 … 8 (from κ down to κ/m; the next level's grid goes on from there), each ŷ_ξ a
   warm-started Newton minimization. The sup over (0, κ/m) is left to the safety factor
   (10): for a feasible grasp ŷ_ξ stops moving once ξ is below the optimum's margin, and
   |dŷ/dξ| stays of the order of the sampled values (an active quadratic piece's
   curvature 3/ξ⁴ grows as fast as its ξ-derivative 12(σ+ξ)/ξ⁵ times ξ). When a grid
   minimization fails (the Newton system of V_ξ becomes too ill-conditioned for small ξ
   on an infeasible grasp), the grid ends there and the box is built from the points
   computed. When a grid point already satisfies Proposition 2, the procedure stops with
   ``optimal`` (step 2 at k = ξ). The box test is the margin problem restricted to the
   box, solved by phase I (below) from the V_κ minimizer with the box's bounds as log
   barriers (diagonal in the contacts' Hessian blocks: O(n) per step); ``infeasible``
   only when phase I's duality gap proves s* < −max(1e-6, 10·tol) · max fmax. Each
   half-width is at least 1e-6 · max fmax (BOX_FLOOR). A larger box only makes the test
   more cautious (an infeasible grasp has no feasible point in any box).
   The certificate attached is the one the V_κ minimizer holds: λ_ij ∝ ω_ij φ'_κ(σ_ij),
   u ∝ −T Gr ∇V_κ (stationarity makes t_κ minimize Σλσ(t) + uᵀ(G t + w), so the checker's
   bound is at least Σλ_ij σ_ij(t_κ)); it is attached when that sum is positive (the
   violated pieces dominate), otherwise the verdict stands without one.
4. Otherwise κ ← κ/m (m = 10) and back to 1, at most ``max_reductions`` (4) times; then
   ``undetermined``: Proposition 3 proves no s* above −1e-6 max fmax, so a grasp nearer
   the boundary is left open at any κ.
5. Where the procedure ends without a verdict (:data:`FALLBACK_REASONS`: undetermined, or
   a Newton system of V_κ that fails — on infeasible grasps whose force limits span 1e3
   and more the violated pieces' curvature 3/κ⁴ beside the rest is beyond double
   precision), the verdict is phase I's (``barrier:newton-phase1``, below, whose duality
   gap decides nearer the boundary), ``info["fallback"]`` saying so; option
   ``fallback=false`` keeps the procedure's ``failed`` with ``info["reason"]``.

``barrier:newton-phase1`` — feasibility first: the margin problem max s s.t.
σ_ij(t) + s ≤ 0, G t + w = 0 by a log-barrier path-following method on (t, s) with the
same Newton core (the margin variable is a border of the Schur system; each constraint
enters through the standard barrier of its cone, smooth at p = 0). It ends with a
strictly interior start (s > 0), then the minimizer of V_0 (κ = 0) → ``optimal``; or with
s* < 0 proved by the centred duality gap, and the certificate λ_ij = (∂f_ij/∂s)/τ (the
barrier duals), u = T ν/τ (ν the equality multipliers), normalized to Σλ = 1 →
``infeasible``; or, when the gap closes with s* ≈ 0, ``failed`` with reason
``borderline``. A contact whose force is zero on the whole equilibrium set (σ's kink)
makes its minimum-force row violated everywhere: ``infeasible`` with that row's
certificate.

Stopping rule: Newton stops once λ² ≤ 2·eps·V (λ² the squared Newton decrement, so λ²/2
estimates V − V*) and takes that last full step; eps = 1e-6, 1e-10, 1e-14 at the accuracy levels
``low``, ``default``, ``high``. Deep in Newton's region of quadratic convergence the last
step squares the error: V − V* ≲ (eps)² V, far inside the targets (V within 1e-9 and
forces within 1e-6 of the optimum at ``default``, forces within 1e-9 at ``high``, which
the tests check against an independent oracle).
"""

from __future__ import annotations

import time

import numba
import numpy as np

from gfobench import __version__
from gfobench.problems import Grasp, equilibrium
from gfobench.problems._jit import bound
from gfobench.problems.check import SETTINGS_TOL, Certificate
from gfobench.problems.contacts import HARD
from gfobench.problems.cost import KAPPA_REL

from .. import common
from ..base import Backend, Result, Settings, Solver
from ..options import Option
from . import batch_kernels, kernels, phase1_kernels, twocontact_kernels

#: the stopping rule λ² ≤ 2·eps·V of each accuracy level
SETTINGS_EPS = {"low": 1e-6, "default": 1e-10, "high": 1e-14}
#: the Δk grid: ξ_j = κ · m^(−j/GRID_STEPS), j = 0 … GRID_STEPS (from κ down to κ/m)
GRID_STEPS = 8
#: Δk safety factor (a larger box only makes the Proposition-3 test more cautious)
SAFETY = 10.0
#: phase I: the duality gap below which s* ≈ 0 is left undecided, relative to max fmax
BORDER_GAP = 1e-10
#: κ reduced ``max_reductions`` times without a verdict (the procedure's reason)
UNDETERMINED = "undetermined"
#: what a failed kernel status means
FAILURES = {
    kernels.ZERO_FORCE: "a contact force is zero on the whole equilibrium set (the kink of ‖p‖)",
    kernels.BAD_START: "start point not admissible",
    kernels.SINGULAR: "singular Newton system",
    kernels.LINE_SEARCH: "line search failed",
    kernels.ITERATION_LIMIT: "iteration limit",
    batch_kernels.UNDETERMINED: UNDETERMINED,
}
#: the procedure's ends without a verdict after which ``barrier:newton`` takes phase I's
#: answer (option ``fallback``): a Newton system of V_κ that gives no descent direction or
#: no decrease (grasps whose force limits span 1e3 and more, where the violated pieces'
#: curvature 3/κ⁴ beside the rest is beyond double precision), the iteration limit, and
#: κ reduced ``max_reductions`` times without a verdict (``undetermined``: a grasp within
#: 1e-6 max fmax of the boundary, which Proposition 3 cannot prove infeasible): the
#: reasons of :data:`.batch_kernels.FALLBACK_CODES`, on which the batch falls back too
FALLBACK_REASONS = tuple(FAILURES[code] for code in batch_kernels.FALLBACK_CODES)
#: how the note of a verdict the fallback gave begins (``info["fallback"]``, the message)
FALLBACK_NOTE = "phase I's verdict"
_NO_WARM = np.empty(0)
#: the facts of the method's own backend: the numba kernels, held to agreement; the
#: accuracy levels map onto :data:`SETTINGS_EPS` here
NEWTON = Backend("numba", None, True)
#: phase I without bounds on t (:func:`gfobench.solvers.newton.phase1_kernels.make_box`)
_NO_BOX = (np.empty(0, dtype=np.int64), np.empty(0, dtype=np.int64), np.empty(0), np.empty(0))
#: the box's half-widths are at least this, relative to max fmax (a larger box only makes
#: the Proposition-3 test more cautious; it keeps the box's barriers well conditioned)
BOX_FLOOR = 1e-6
#: the fast path's kernel per structure (:attr:`Grasp.structure`) where a fixed-size one
#: exists; every other grasp takes :func:`kernels.barrier_solve`
SPECIAL_KERNELS = {(HARD, HARD): twocontact_kernels.two_hard_solve}
#: the pre-bound entry points of the fast path's kernels (:func:`bound_entry`), by kernel
_ENTRIES: dict = {}
#: the same entry points by :attr:`Grasp.structure`, each with the structure's len(t)
#: (one dict lookup per solve)
_STRUCTURE_ENTRIES: dict = {}


def fast_kernel(grasp: Grasp):
    """The compiled fast path for ``grasp``'s structure: :data:`SPECIAL_KERNELS` (two hard
    contacts: scalar code in the coordinate of ker G) or the general
    :func:`kernels.barrier_solve`. Both take and return the same (record, models, κ_rel,
    eps, max_iter, warm, t) → (code, V, steps, κ̄), the forces written into t."""
    return SPECIAL_KERNELS.get(grasp.structure, kernels.barrier_solve)


def bound_entry(grasp: Grasp) -> tuple:
    """(entry, len(t)): :func:`fast_kernel`'s compiled entry point for a solve without a
    warm start, bound once per kernel (:func:`gfobench.problems._jit.bound`), and the
    length of t, both looked up by the grasp's structure: every Grasp's record and models
    are read-only C-contiguous arrays (float64, int64), and the solver passes its κ_rel
    and eps as floats, max_iter as an int and a fresh t, so the types never change."""
    found = _STRUCTURE_ENTRIES.get(grasp.structure)
    if found is None:
        kernel = fast_kernel(grasp)
        entry = _ENTRIES.get(kernel)
        if entry is None:
            entry = _ENTRIES[kernel] = bound(kernel, grasp.record, grasp.models, KAPPA_REL,
                                             SETTINGS_EPS["default"], 200, _NO_WARM,
                                             np.empty(grasp.size))
        found = _STRUCTURE_ENTRIES[grasp.structure] = (entry, grasp.size)
    return found


class BarrierNewton(Solver):
    """``barrier:newton``: the paper's procedure (module docstring); its options are
    :attr:`parameters`."""

    formulation = "barrier"
    backend = "newton"
    backends = {"newton": NEWTON}
    compiled = True
    parameters = (
        Option("kappa_rel", float, KAPPA_REL, "κ̄ / min fmin, the first barrier level",
               minimum=0.0, exclusive=True),
        Option("m", float, 10.0, "the reduction factor κ ← κ/m", minimum=1.0, exclusive=True),
        Option("max_reductions", int, 4, "reductions of κ before the procedure ends "
               "'undetermined' (then phase I decides, see fallback)", minimum=0),
        Option("max_iterations", int, 200, "Newton steps per minimization", minimum=1),
        Option("safety", float, SAFETY, "the Δk safety factor of Proposition 3's box",
               minimum=1.0),
        Option("fallback", bool, True, "decide by phase I (barrier:newton-phase1's answer) "
               "where the procedure ends without a verdict (a singular Newton system, a "
               "failed line search, the iteration limit, undetermined)"),
    )

    def __init__(self, **options):
        super().__init__(**options)
        # the types the pre-bound entry points take (:func:`bound_entry`)
        self.kappa_rel = float(self.options["kappa_rel"])
        self.m = self.options["m"]
        self.max_reductions = self.options["max_reductions"]
        self.max_iterations = int(self.options["max_iterations"])
        self.safety = self.options["safety"]
        self.fallback = self.options["fallback"]

    @classmethod
    def backend_version(cls, **options) -> str | None:
        return f"gfobench {__version__} (numba {numba.__version__})"

    def supports(self, grasp: Grasp) -> bool:
        """Every contact model (answered without inspecting the grasp: the call is timed)."""
        return True

    # -- the fast path: one compiled call --------------------------------------------
    def solve(self, grasp: Grasp, settings: Settings = "default",
              warm_start: Result | np.ndarray | None = None,
              time_limit: float | None = None) -> Result:
        """:meth:`Solver.solve` (the same checks, results and ``info``), lean for the
        common call: without a warm start or a time limit, the checks are one dict lookup
        (every grasp is supported) and the kernel's answer becomes the Result directly;
        every other call takes :meth:`Solver.solve`."""
        eps = SETTINGS_EPS.get(settings)
        if eps is None or warm_start is not None or time_limit is not None:
            return super().solve(grasp, settings, warm_start, time_limit)
        start = time.perf_counter()
        try:
            entry, size = _STRUCTURE_ENTRIES.get(grasp.structure) or bound_entry(grasp)
            t = np.empty(size)
            code, V, steps, kappa = entry(grasp.record, grasp.models, self.kappa_rel, eps,
                                          self.max_iterations, _NO_WARM, t)
            if code == kernels.OPTIMAL:
                return Result(self.id, grasp.name, "optimal", t, V, steps, 0.0,
                              time.perf_counter() - start, None,
                              {"kappa": kappa, "reductions": 0, "proposition": 2,
                               "warm_start": False, "options": self.options_info,
                               "settings": settings})
            result = self._conclude(grasp, settings, None, None, start, code, t, V, steps,
                                    kappa)
        except Exception as error:  # as Solver.solve: a crash is a failed result
            result = self.crashed(grasp, error, start)
        return self.stamped(result, settings)

    def _solve(self, grasp: Grasp, settings: str, warm_start: np.ndarray | None,
               time_limit: float | None) -> Result:
        start = time.perf_counter()
        eps = SETTINGS_EPS[settings]
        t = np.empty(grasp.size)
        if warm_start is None:
            code, V, steps, kappa = bound_entry(grasp)[0](
                grasp.record, grasp.models, self.kappa_rel, eps, self.max_iterations,
                _NO_WARM, t)
        else:
            code, V, steps, kappa = fast_kernel(grasp)(
                grasp.record, grasp.models, self.kappa_rel, eps, self.max_iterations,
                _warm(grasp, warm_start), t)
        return self._conclude(grasp, settings, warm_start, time_limit, start, code, t, V,
                              steps, kappa)

    def _conclude(self, grasp: Grasp, settings: str, warm_start: np.ndarray | None,
                  time_limit: float | None, start: float, code: int, t: np.ndarray,
                  V: float, steps: int, kappa: float) -> Result:
        """The Result of the fast path's kernel answer (code, t, V, steps, κ̄): optimal,
        the range certificate, the rest of the procedure in Python (NOT_IN_OMEGA) or
        failed; ``start`` is the solve's ``time.perf_counter()``."""
        if code == kernels.OPTIMAL:
            return Result(self.id, grasp.name, "optimal", forces=t, objective=V,
                          iterations=steps, solve_time_s=time.perf_counter() - start,
                          info={"kappa": kappa, "reductions": 0, "proposition": 2,
                                "warm_start": warm_start is not None})
        if code == kernels.OUTSIDE_RANGE:
            return self._outside_range(grasp, start, warm_start)
        if code == kernels.NOT_IN_OMEGA:
            result = _Procedure(self, grasp, settings, time_limit, start).run(t, kappa, steps,
                                                                           warm_start)
        else:
            result = Result(self.id, grasp.name, "failed", iterations=steps,
                            solve_time_s=time.perf_counter() - start,
                            info={"reason": FAILURES[code], "kappa": kappa,
                                  "warm_start": warm_start is not None})
        if self.fallback and result.status == "failed" and \
                result.info.get("reason") in FALLBACK_REASONS:
            return self._fall_back(grasp, settings, time_limit, start, result)
        return result

    def _fall_back(self, grasp: Grasp, settings: str, time_limit: float | None,
                   start: float, failed: Result) -> Result:
        """Phase I's answer (:meth:`_phase1`, from its own start) where the procedure
        ``failed`` for a reason of :data:`FALLBACK_REASONS`, with the steps of both;
        ``info["fallback"]`` (and ``message``) says so."""
        if time_limit is not None and time.perf_counter() - start >= time_limit:
            return failed
        result = self._phase1(grasp, settings, None, time_limit, start)
        result.iterations = (result.iterations or 0) + (failed.iterations or 0)
        note = (f"{FALLBACK_NOTE} after V_κ at κ = {failed.info['kappa']:.3g} N: "
                f"{failed.info['reason']}")
        result.info |= {"fallback": note, "message": note}
        return result

    def _phase1(self, grasp: Grasp, settings: str, warm_start: np.ndarray | None,
                time_limit: float | None, start: float) -> Result:
        """``barrier:newton-phase1``'s procedure (module docstring): the margin problem by
        phase I from ``warm_start`` (when strictly interior) or its own start, then argmin
        V_0 from the interior point; ``start`` is the solve's ``time.perf_counter()``."""
        eps = SETTINGS_EPS[settings]
        warm = _warm(grasp, warm_start)
        g = grasp
        geo, GrT, wr, T, residual, u, D = kernels.solver_problem(g.record, g.models)
        if residual > equilibrium.RANGE_TOL:
            return self._outside_range(grasp, start, warm_start)
        info = {"warm_start": warm_start is not None}
        t = None
        if warm.size:
            t = warm.copy()
            kernels.rescale(t, D, True)
            kernels.project(t, GrT, wr, np.empty(GrT.shape[1]))
            if not kernels.max_sigma(t, geo, kernels.make_scratch()) < 0.0:
                t = None
        steps = 0
        if t is None:
            t, zero = kernels.start_point(geo, GrT, wr)
            if zero >= 0:
                return Result(self.id, g.name, "infeasible", iterations=0,
                              certificate=_zero_force_certificate(g, zero, t, GrT, T),
                              solve_time_s=time.perf_counter() - start,
                              info=info | {"reason": FAILURES[kernels.ZERO_FORCE]})
            gap_tol = BORDER_GAP * g.force_scale
            status, s, tau, steps, nu = phase1_kernels.phase1(t, geo, GrT, wr, self.max_iterations,
                                                  gap_tol, _NO_BOX, 0.0)
            info |= {"phase1_margin": s,
                     "phase1_gap": phase1_kernels.barrier_parameter(g.models) / tau}
            if status == kernels.INFEASIBLE:
                lam = phase1_kernels.phase1_duals(t, s, tau, geo)
                total = float(np.nansum(lam))
                certificate = Certificate(u=(T @ nu) / (tau * total), lam=lam / total)
                return Result(self.id, g.name, "infeasible", certificate=certificate,
                              iterations=steps, solve_time_s=time.perf_counter() - start,
                              info=info)
            if status != kernels.FEASIBLE:
                reason = "borderline" if status == kernels.STATUS_BORDERLINE else FAILURES[status]
                return Result(self.id, g.name, "failed", iterations=steps,
                              solve_time_s=time.perf_counter() - start,
                              info=info | {"reason": reason})
            if time_limit is not None and time.perf_counter() - start > time_limit:
                return Result(self.id, g.name, "timeout", iterations=steps,
                              solve_time_s=time.perf_counter() - start, info=info)
        status, V, k, worst = kernels.minimize_from(t, 0.0, eps, self.max_iterations, geo, GrT, wr)
        steps += k
        if status != kernels.CONVERGED or not worst < 0.0:
            return Result(self.id, g.name, "failed", iterations=steps,
                          solve_time_s=time.perf_counter() - start,
                          info=info | {"reason": FAILURES.get(status, "left the interior")})
        kernels.rescale(t, D, False)
        return Result(self.id, g.name, "optimal", forces=t, objective=V, iterations=steps,
                      solve_time_s=time.perf_counter() - start, info=info)

    def _outside_range(self, grasp: Grasp, start: float, warm_start) -> Result:
        """w ∉ range(G): infeasible at once, with the λ = 0 certificate."""
        return Result(self.id, grasp.name, "infeasible",
                      certificate=common.range_certificate(grasp),
                      solve_time_s=time.perf_counter() - start,
                      info={"reason": "wrench outside range(G)",
                            "warm_start": warm_start is not None})


class _Procedure:
    """The rest of §6's procedure once Proposition 2 failed at κ̄: the Proposition-3
    box test, then κ ← κ/m (Python around the compiled kernels; the rare path)."""

    def __init__(self, solver: BarrierNewton, grasp: Grasp, settings: str,
                 time_limit: float | None, start: float):
        self.solver, self.grasp, self.settings = solver, grasp, settings
        self.start = start
        self.deadline = None if time_limit is None else start + time_limit
        self.eps = SETTINGS_EPS[settings]
        g = grasp
        self.geo, self.GrT, self.wr, self.T, _, _, self.D = kernels.solver_problem(g.record,
                                                                                   g.models)
        self.free = kernels.kernel_coordinates(self.GrT)

    def expired(self) -> bool:
        """Whether the solve's time limit has passed."""
        return self.deadline is not None and time.perf_counter() > self.deadline

    def left(self) -> float | None:
        """Seconds left of the time limit (None: no limit)."""
        return None if self.deadline is None else max(0.0, self.deadline - time.perf_counter())

    def result(self, status: str, **fields) -> Result:
        """The solve's Result; ``forces``, if given, in the solvers' coordinates t̃ (rescaled
        to t here, :func:`kernels.torsion_coordinates`)."""
        info = fields.pop("info")
        if fields.get("forces") is not None:
            kernels.rescale(fields["forces"], self.D, False)
        return Result(self.solver.id, self.grasp.name, status,
                      solve_time_s=time.perf_counter() - self.start, info=info, **fields)

    def run(self, t: np.ndarray, kappa: float, steps: int, warm_start) -> Result:
        """The procedure from the fast path's V_κ̄ minimizer t (m,) [N, N·m], whose array
        it takes over."""
        s = self.solver
        kernels.rescale(t, self.D, True)
        info = {"warm_start": warm_start is not None}
        for reduction in range(s.max_reductions + 1):
            info |= {"kappa": kappa, "reductions": reduction}
            if reduction:
                status, V, k, worst = kernels.minimize_from(t, kappa, self.eps, s.max_iterations,
                                                      self.geo, self.GrT, self.wr)
                steps += k
                if status != kernels.CONVERGED:
                    return self.result("failed", iterations=steps,
                                       info=info | {"reason": FAILURES[status]})
                if worst < -kappa:
                    return self.result("optimal", forces=t, objective=V, iterations=steps,
                                       info=info | {"proposition": 2})
            if self.expired():
                return self.result("timeout", iterations=steps,
                                   info=info | {"timed_out_in": "the κ reductions"})
            verdict = self.box_test(t, kappa)
            steps += verdict.pop("steps")
            kind = verdict.pop("verdict")
            if kind == "timeout":
                return self.result("timeout", iterations=steps, info=info | verdict)
            if kind == "optimal":
                return self.result("optimal", forces=verdict.pop("forces"),
                                   objective=verdict.pop("objective"), iterations=steps,
                                   info=info | verdict | {"proposition": 2})
            if kind == "infeasible":
                return self.result("infeasible", certificate=verdict.pop("certificate"),
                                   iterations=steps, info=info | verdict | {"proposition": 3})
            info |= verdict
            kappa /= s.m
        return self.result("failed", iterations=steps, info=info | {"reason": UNDETERMINED})

    def box_test(self, t: np.ndarray, kappa: float) -> dict:
        """Proposition 3 at κ: the Δk grid, then the margin solve restricted to 𝒴.

        Returns a dict with ``verdict`` (``optimal`` with forces/objective when a grid
        point satisfies Proposition 2, ``infeasible`` with a certificate, ``open``, or
        ``timeout`` when the time limit passed: the clock is read before every grid
        minimization, and the box's margin solve gets the time left),
        ``steps`` (Newton steps spent) and what was measured (``box_margin``, ``xi``…).
        """
        s = self.solver
        free = self.free
        y_hat = t[free]
        slope = np.zeros(len(free))
        shift = np.zeros(len(free))
        t_xi = t.copy()
        steps = 0
        lowest = kappa
        for j in range(GRID_STEPS + 1):
            xi = kappa * s.m ** (-j / GRID_STEPS)
            if self.expired():
                return {"verdict": "timeout", "steps": steps, "timed_out_in": "the Δk grid"}
            if j:
                status, V, k, worst = kernels.minimize_from(t_xi, xi, self.eps, s.max_iterations,
                                                      self.geo, self.GrT, self.wr)
                steps += k
                if status != kernels.CONVERGED:
                    break
                if worst < -xi:
                    return {"verdict": "optimal", "steps": steps, "forces": t_xi,
                            "objective": V, "xi": xi}
            ok, dt = kernels.kappa_sensitivity(t_xi, xi, self.geo, self.GrT)
            if not ok:
                break
            slope = np.maximum(slope, np.abs(dt[free]))
            shift = np.maximum(shift, np.abs(t_xi[free] - y_hat))
            lowest = xi
        scale = self.grasp.force_scale
        delta = np.maximum(s.safety * np.maximum(kappa * slope, shift), BOX_FLOOR * scale)
        threshold = max(1e-6, 10.0 * SETTINGS_TOL[self.settings]) * scale
        proved, margin, k = self.box_margin(t, y_hat, delta, threshold, self.left())
        steps += k
        if margin is None and self.expired():
            return {"verdict": "timeout", "steps": steps, "timed_out_in": "the box's margin solve"}
        found = {"steps": steps, "box_margin": margin, "grid_lowest_xi": lowest,
                 "box_halfwidth": float(np.max(delta, initial=0.0))}
        if proved:
            return found | {"verdict": "infeasible", "certificate": self.certificate(t, kappa)}
        return found | {"verdict": "open"}

    def box_margin(self, t: np.ndarray, y_hat: np.ndarray, delta: np.ndarray,
                   threshold: float, time_limit: float | None = None
                   ) -> tuple[bool, float | None, int]:
        """max s s.t. σ_ij(t) + s ≤ 0, G t + w = 0, |t_N − ŷ| < Δk (componentwise): the
        margin problem restricted to the box 𝒴, by phase I with the box's bounds as
        log barriers (O(n) per step), from the V_κ minimizer t (the box's centre).

        Parameters
        ----------
        t : (m,) the V_κ minimizer [N];  y_hat, delta : (h,) the box's centre t_N and
        half-widths [N];  threshold : the margin below which infeasibility is claimed [N];
        time_limit : seconds left for the solve (None: no limit). Phase I is one compiled
        call (O(n) per step, ≈ 30 steps), so the limit is read before it: with no time
        left it is not started.

        Returns
        -------
        (proved, s, steps): ``proved`` when phase I's duality gap shows s* < −threshold;
        s [N] the margin of phase I's last point (s ≤ s*; NaN when it failed at once,
        None when it was not started).
        """
        if time_limit is not None and not time_limit > 0.0:
            return False, None, 0
        free = self.free
        box = phase1_kernels.make_box(free, y_hat - delta, y_hat + delta,
                                      self.geo[kernels.GEO_OFFSETS])
        gap_tol = BORDER_GAP * self.grasp.force_scale
        status, margin, _, steps, _ = phase1_kernels.phase1(t.copy(), self.geo, self.GrT, self.wr,
                                                self.solver.max_iterations, gap_tol, box,
                                                threshold)
        return status == kernels.INFEASIBLE, float(margin), steps

    def certificate(self, t: np.ndarray, kappa: float) -> Certificate | None:
        """The certificate held by the V_κ minimizer t: λ_ij = ω_ij φ'_κ(σ_ij) and
        u = −T Gr ∇V_κ(t), normalized to Σλ = 1 — attached when the lower bound it
        carries by stationarity, Σ λ_ij σ_ij(t), is positive (else None: a claim only)."""
        lam, gradient = kernels.penalty_duals(t, kappa, self.geo)
        total = float(np.nansum(lam))
        if not float(np.nansum(lam * kernels.sigmas(t, self.geo))) > 0.0:
            return None
        return Certificate(u=-(self.T @ (self.GrT.T @ gradient)) / total, lam=lam / total)


class BarrierNewtonPhase1(BarrierNewton):
    """``barrier:newton-phase1``: phase-I margin maximization, then argmin V_0 (module
    docstring). Option ``max_iterations`` (Newton steps per minimization and per barrier
    level of phase I); the κ options of :class:`BarrierNewton` do not apply."""

    backend = "newton-phase1"
    backends = {"newton-phase1": NEWTON}
    parameters = tuple(o for o in BarrierNewton.parameters if o.name == "max_iterations")

    def __init__(self, **options):
        Solver.__init__(self, **options)
        self.max_iterations = self.options["max_iterations"]

    #: phase I has no one-call fast path: every solve takes the base class's
    solve = Solver.solve

    def _solve(self, grasp: Grasp, settings: str, warm_start: np.ndarray | None,
               time_limit: float | None) -> Result:
        return self._phase1(grasp, settings, warm_start, time_limit, time.perf_counter())


def cost_in_y(grasp: Grasp, y: np.ndarray, kappa: float | None = None):
    """V_κ in the internal-force coordinates y: t = t_p + A y, A an orthonormal basis of
    ker G (dense; for analysis and tests — the solvers stay in t).

    Parameters
    ----------
    y : (dim ker G,) internal-force coordinates [N];  kappa : κ [N] (default κ̄).

    Returns
    -------
    (V, ∂V/∂y (h,), ∂²V/∂y² (h, h), t (len(t),), A (len(t), h)).
    """
    g = grasp
    geo, GrT, wr, _, _, _ = kernels.prepare(g.record, g.models)
    kappa = KAPPA_REL * float(np.min(g.fmin)) if kappa is None else float(kappa)
    r = GrT.shape[1]
    A = np.linalg.qr(GrT, mode="complete")[0][:, r:]
    t = -GrT @ wr + A @ np.asarray(y, dtype=float)
    gradient = np.zeros(len(t))
    blocks = np.zeros((g.n_contacts, 4, 4))
    V = kernels.barrier_derivatives(t, kappa, geo, kernels.make_scratch(), gradient, blocks)
    H = np.zeros((len(t), len(t)))
    for i in range(g.n_contacts):
        o, d = int(g.offsets[i]), int(g.offsets[i + 1] - g.offsets[i])
        H[o:o + d, o:o + d] = blocks[i, :d, :d]
    return V, A.T @ gradient, A.T @ H @ A, t, A


def _zero_force_certificate(grasp: Grasp, i: int, t: np.ndarray, GrT: np.ndarray,
                            T: np.ndarray) -> Certificate:
    """Contact i's force is zero on the whole equilibrium set, so its normal force
    f_iᵀt = n_i·p_i is constant there (f_i lies in the row space of G) and its
    minimum-force constraint fmin − f_iᵀt > 0 holds everywhere: λ_i,min = 1, u = T Gr f_i
    (Gᵀu = f_i), whose bound is fmin − f_iᵀt."""
    f = np.zeros(len(t))
    o = int(grasp.offsets[i])
    f[o:o + 3] = grasp.normals[i]
    lam = np.where(np.isnan(grasp.weights), np.nan, 0.0)
    lam[i, 1] = 1.0
    return Certificate(u=T @ (GrT.T @ f), lam=lam)


def _warm(grasp: Grasp, warm_start: np.ndarray | None) -> np.ndarray:
    """The warm start as the kernels take it: t (m,), or an empty array for none."""
    if warm_start is None:
        return _NO_WARM
    warm = np.asarray(warm_start, dtype=float)
    if warm.shape != (grasp.size,) or not np.all(np.isfinite(warm)):
        raise ValueError(f"warm_start must be a finite t of shape ({grasp.size},), "
                         f"not an array of shape {warm.shape}")
    return warm
