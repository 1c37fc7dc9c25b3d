"""Compiled kernels of the barrier/Newton solvers and the batch solver: the start, damped
Newton on V_κ with its loose phase, the fast path of ``barrier:newton`` (one grasp, no
Python in between) and the pieces of the procedure that the single solver (Python) and
the batch (:mod:`.batch_kernels`) run.

Everything here is written once in the numpy subset numba compiles (``@njit(cache=True)``
through :func:`gfobench.problems._jit.njit`); with ``NUMBA_DISABLE_JIT=1`` the same source
runs as plain numpy. The named layout of the kernels' state and the shared arguments are
in :mod:`.layout_kernels`, σ and V at a point in :mod:`.value_kernels`, the Newton step
in :mod:`.step_kernels`; phase I (:mod:`.phase1_kernels`) and the tracking laws
(:mod:`.tracking_kernels`) build on them. G and its reduction come from
:mod:`gfobench.problems.equilibrium`.
"""

import numpy as np

from gfobench.problems import equilibrium
from gfobench.problems._jit import njit
from gfobench.problems.contacts import FRICTIONLESS, SOFT
from gfobench.problems.cost import phi_at

from .layout_kernels import (
    ARMIJO,
    BAD_START,
    CONVERGED,
    GEO_E,
    GEO_FMIN,
    GEO_MODELS,
    GEO_OFFSETS,
    GEO_WEIGHTS,
    HALVINGS,
    ITERATION_LIMIT,
    LINE_SEARCH,
    NOT_IN_OMEGA,
    OPTIMAL,
    OUTSIDE_RANGE,
    SINGULAR,
    W_BASIS,
    W_BORDER,
    W_C,
    W_GRAD,
    W_GRAD_TRIAL,
    W_HESS,
    W_HESS_TRIAL,
    W_STEP,
    W_TRIAL,
    W_ZERO,
    ZERO_FORCE,
    contact_geometry,
    grasp_fields,
    make_scratch,
    make_work,
)
from .layout_kernels import FEASIBLE as FEASIBLE
from .layout_kernels import INFEASIBLE as INFEASIBLE

# phase I's outcome codes, re-exported: the solvers read every code from this module
from .layout_kernels import STATUS_BORDERLINE as STATUS_BORDERLINE

# the flat workspace of the tracker and the two-contact kernel, re-exported likewise
from .layout_kernels import WORK_ALIGN as WORK_ALIGN
from .layout_kernels import work_from as work_from
from .layout_kernels import work_size as work_size
from .step_kernels import (
    kkt_step,
    lsq_step,
    null_basis,
    null_space_step,
    project,
    trial_point,
)
from .value_kernels import (
    barrier_derivatives,
    barrier_value,
    contact_values,
    kappa_gradient,
    max_sigma,
    sigma_matrix,
)

#: the loose phase that precedes V_κ̄ from a start outside Ω^κ̄ (:func:`loose_phase`): its
#: stopping rule, its first K relative to min fmin, and the reduction K ← K/LOOSE_REDUCTION
#: between its stages (chosen by measurement on the scaling and agreement suites,
#: docs/newton.md)
LOOSE = 1e-1
LOOSE_KAPPA = 3.0
LOOSE_REDUCTION = 10.0
#: below λ² ≤ NEAR·V the full Newton step is taken without a line search (quadratic region)
NEAR = 1e-10
#: above λ² > EXPAND·V the line search also tries steps longer than Newton's (doubling)
EXPAND = 0.1
EXPANSIONS = 12
#: a full step may raise V by this much (relative) — the rounding of V itself
ROUNDING = 1e-12
#: the multiples β = 2^(k/2), k = 0 … 3, of the nominal squeeze tried for the start
#: (:func:`squeeze_start`)
SQUEEZES = (1.0, 2.0 ** 0.5, 2.0, 2.0 ** 1.5)


@njit
def lift_zero_forces(t, geo, GrT):
    """Move t within the affine set off p_i = 0, where ‖p‖ has its kink: for each hard or
    soft contact with ‖p_i‖ ≤ 1e-12 fmin_i, add the part in ker G of its nominal push
    along n_i. Returns −1, or the first contact whose push has no part in ker G (then
    p_i = 0 on the whole equilibrium set)."""
    models, offsets, normals, alpha, fmin, fmax, e, weights = geo
    m, r = GrT.shape
    for i in range(models.shape[0]):
        o = offsets[i]
        if models[i] == FRICTIONLESS:
            continue
        if np.sqrt(t[o] ** 2 + t[o + 1] ** 2 + t[o + 2] ** 2) > 1e-12 * fmin[i]:
            continue
        # the rare case: its arrays are allocated here, not on every solve
        push = np.zeros(m)
        coef = np.zeros(r)
        f = 0.5 * (fmin[i] + fmax[i])
        for a in range(3):
            push[o + a] = f * normals[i, a]
        for k in range(r):
            coef[k] = 0.0
            for a in range(3):
                coef[k] += GrT[o + a, k] * push[o + a]
        for a in range(m):
            for k in range(r):
                push[a] -= GrT[a, k] * coef[k]
        if np.sqrt(push[o] ** 2 + push[o + 1] ** 2 + push[o + 2] ** 2) <= 1e-12 * f:
            return i
        for a in range(m):
            t[a] += push[a]
    return -1


@njit
def nominal_squeeze(geo, t):
    """t (m,) ← t_nom: every contact pushing along its normal at (fmin + fmax)/2 [N]."""
    models, offsets, normals, alpha, fmin, fmax, e, weights = geo
    t[:] = 0.0
    for i in range(models.shape[0]):
        f = 0.5 * (fmin[i] + fmax[i])
        o = offsets[i]
        if models[i] == FRICTIONLESS:
            t[o] = f
        else:
            for a in range(3):
                t[o + a] = f * normals[i, a]


@njit
def squeeze_start(geo, GrT, wr, t, q, t0, scr):
    """t (m,) ← the projected multiple of the nominal squeeze with the least max σ.

    P(β t_nom) = β q + t0, with q = t_nom − Grᵀ Gr t_nom the part of t_nom in ker G and
    t0 = −Grᵀ wr, is evaluated for β ∈ SQUEEZES (O(m r) once, O(m) per β) and the
    first β of least max σ is kept: a squeeze against a load deeper inside the cones and
    limits than t_nom's projection saves Newton steps. q, t0 (m,) are scratch.
    """
    m, r = GrT.shape
    nominal_squeeze(geo, q)
    t0[:] = 0.0
    for k in range(r):
        v = 0.0
        for a in range(m):
            v += GrT[a, k] * q[a]
        for a in range(m):
            q[a] -= GrT[a, k] * v
            t0[a] -= GrT[a, k] * wr[k]
    best = np.inf
    best_beta = SQUEEZES[0]
    for beta in SQUEEZES:
        for a in range(m):
            t[a] = beta * q[a] + t0[a]
        worst = max_sigma(t, geo, scr)
        if worst < best:
            best = worst
            best_beta = beta
    for a in range(m):
        t[a] = best_beta * q[a] + t0[a]


# -- damped Newton on V_κ -----------------------------------------------------------------
@njit
def minimize(t, kappa, eps, max_iter, geo, GrT, wr, dk, scr, work):
    """Damped Newton with Armijo backtracking on V_κ over {Gr t + wr = 0}.

    ``t`` (m,) is a point of the affine set (V_κ finite there); it is overwritten by the
    minimizer. Every trial point is projected back onto the affine set, so the rounding
    of long early steps does not accumulate in the equilibrium residual. The rule: stop
    once λ² ≤ 2·eps·V (λ² the squared Newton decrement, so λ²/2 ≈ V − V*), after one
    last full step. Far out (λ² > EXPAND·V) the line search also tries longer steps.
    Below λ² ≤ NEAR·V full steps are taken without a line search; a decrement that stops
    shrinking there, a full step that makes V worse beyond rounding there, or a negative
    decrement (no descent direction left) is the rounding floor, as is a negative one no
    larger than a full step's just taken that left less than the rule; after any other
    negative decrement the step is taken again in its least-squares form
    (:func:`lsq_step`), and is SINGULAR only when that gives none. A step is accepted only
    when it lowers V. The step is :func:`null_space_step` when dim ker G ≤ rank G (small
    grasps such as the two-disk hand, m ≤ 12), else the Schur-complement :func:`kkt_step`:
    ``dk`` is :func:`null_basis`'s answer, dim ker G with its basis in work[W_BASIS], or
    −1 (computed once by the caller for all the minimizations of a solve).

    Returns
    -------
    (status, V, steps): status CONVERGED, BAD_START, SINGULAR, LINE_SEARCH or
    ITERATION_LIMIT; V = V_κ(t).
    """
    g, g2, Hb, Hb2 = work[W_GRAD], work[W_GRAD_TRIAL], work[W_HESS], work[W_HESS_TRIAL]
    d, t2, nob = work[W_STEP], work[W_TRIAL], work[W_BORDER]
    zero, c, A = work[W_ZERO], work[W_C], work[W_BASIS]
    nob[:] = 0.0
    zero[:] = 0.0
    V = barrier_derivatives(t, kappa, geo, scr, g, Hb)
    if not np.isfinite(V):
        return BAD_START, V, 0
    lam2_prev = np.inf
    # λ² of the last step when it was a full one (α = 1), else +∞
    lam2_full = np.inf
    for step in range(max_iter):
        if dk >= 0:
            ok, lam2 = null_space_step(g, Hb, A, dk, geo, work)
        else:
            ok, lam2, _ = kkt_step(g, zero, Hb, GrT, geo, work, nob, 0.0, 1.0)
        if not ok:
            return SINGULAR, V, step
        if lam2 < 0.0:
            # no descent left: the rounding floor when λ² is noise beside V, or beside the
            # decrement of a full step just taken that left less than the rule's: a full
            # Newton step squares λ²/V, and (λ²_full/V)² ≤ 2·eps. Wide force ranges put the
            # floor above NEAR·V (fmax/fmin ≈ 2e4: λ²/V 1.1e-7, then −3e-9)
            if -lam2 <= NEAR * V or (-lam2 <= lam2_full and (lam2_full / V) ** 2 <= 2.0 * eps):
                return CONVERGED, V, step
            # else rounding lost the descent direction (block curvatures spanning beyond
            # double precision): the same step in its least-squares form
            lam2 = lsq_step(g, Hb, GrT, geo, work, dk >= 0)
            if not lam2 > 0.0:
                return SINGULAR, V, step
        final = lam2 <= 2.0 * eps * V
        # below λ² ≤ NEAR·V the full step, kept when it does not make V worse beyond
        # rounding; else Armijo's rule, from α = 1 or the expanded α
        near = final or lam2 <= NEAR * V
        alpha = 1.0
        if not near and lam2 > EXPAND * V:
            alpha = _expanded_step(t, d, V, lam2, kappa, geo, GrT, wr, scr, t2, c)
            if alpha == 0.0:
                alpha = 0.5
        # the first trial with its derivatives (usually accepted), the halvings by value
        # only, and the derivatives of the halving accepted: the derivatives of a rejected
        # point are never needed. One call of each in the loop, since every inlined call
        # is compiled again (docs/newton.md)
        halvings = 0
        accepted = False
        while True:
            if not accepted:
                trial_point(t, d, alpha, GrT, wr, t2, c)
            if halvings == 0 or accepted:
                V2 = barrier_derivatives(t2, kappa, geo, scr, g2, Hb2)
                if accepted:
                    break
            else:
                V2 = barrier_value(t2, kappa, geo, scr)
            if near:
                accepted = np.isfinite(V2) and V2 <= V + ROUNDING * abs(V)
                break
            accepted = V2 <= V - ARMIJO * alpha * lam2 and V2 < V
            if accepted:
                if halvings == 0:
                    break
            elif halvings == HALVINGS:
                break
            else:
                alpha *= 0.5
                halvings += 1
        if not accepted:
            # a full step worse beyond rounding although λ² ≤ NEAR·V: the precision of the
            # Newton direction is exhausted (the rounding floor)
            return (CONVERGED if near else LINE_SEARCH), V, step
        t[:] = t2
        V = V2
        g, g2 = g2, g
        Hb, Hb2 = Hb2, Hb
        if near and (final or lam2 >= lam2_prev):
            return CONVERGED, V, step + 1
        lam2_prev = lam2
        lam2_full = lam2 if alpha == 1.0 else np.inf
    return ITERATION_LIMIT, V, max_iter


@njit
def loose_phase(t, kappa, K, max_iter, geo, GrT, wr, dk, scr, work):
    """The loose minimizations that bring a start t outside Ω^κ (max σ ≥ −κ) near the
    centre before V_κ: its stiff quadratic pieces (curvature 3/κ⁴) otherwise cost many
    Newton steps. V_K with the mild K, then K ← K/LOOSE_REDUCTION while K > κ, each to the
    loose rule λ² ≤ 2·LOOSE·V, warm-started, until t lies in Ω^κ (dk as :func:`minimize`
    takes it). t (m,) is overwritten; returns the Newton steps spent (0 when t starts in
    Ω^κ). A stage that fails leaves the best point so far (V_κ's own minimization follows
    and reports)."""
    steps = 0
    while K > kappa and max_sigma(t, geo, scr) >= -kappa:
        status, _, k = minimize(t, K, LOOSE, max_iter, geo, GrT, wr, dk, scr, work)
        steps += k
        if status != CONVERGED:
            break
        K /= LOOSE_REDUCTION
    return steps


@njit
def _expanded_step(t, d, V, lam2, kappa, geo, GrT, wr, scr, t2, c):
    """Far from the minimizer (λ² > EXPAND·V) a barrier term dominates and a Newton
    step only widens its margin by a third; try α = 1, 2, 4, … (up to 2^EXPANSIONS) and
    keep the best that satisfies Armijo. Returns that α, or 0 when α = 1 fails."""
    best = V
    best_alpha = 0.0
    alpha = 1.0
    for _ in range(EXPANSIONS + 1):
        trial_point(t, d, alpha, GrT, wr, t2, c)
        V2 = barrier_value(t2, kappa, geo, scr)
        if not (V2 <= V - ARMIJO * alpha * lam2 and V2 < best):
            break
        best = V2
        best_alpha = alpha
        alpha *= 2.0
    return best_alpha


# -- the whole fast path of barrier:newton ---------------------------------------------
@njit
def barrier_core(positions, normals, models, mu, fmin, fmax, weights, torsion,
                 reference_point, wrench, kappa_rel, eps, max_iter, warm, t_out, u_out,
                 scr, work):
    """G, its reduction, the test w ∈ range(G), the start, Newton on V_κ̄ and the
    Proposition 2 test — one grasp, no Python in between. The start is the warm start
    projected onto the equilibrium set, or else the best projected multiple of the nominal
    squeeze (:func:`squeeze_start`), lifted off p_i = 0; when
    it lies outside Ω^κ̄, the loose phase (:func:`loose_phase`, from K = LOOSE_KAPPA ·
    min fmin) comes first (its steps are counted). Newton runs in the coordinates of
    :func:`torsion_coordinates`; warm and t_out are in t.

    Parameters
    ----------
    positions … wrench : the grasp's arrays (see :class:`gfobench.problems.Grasp`).
    kappa_rel : κ̄ = kappa_rel · min fmin;  eps : the stopping rule λ² ≤ 2·eps·V;
    max_iter : Newton steps allowed;  warm : (m,) a start t, or (0,) for t_nom.
    t_out : (m,) out, the forces;  u_out : (6,) out, the certificate multiplier of a
    wrench outside range(G).

    Returns
    -------
    (code, V, steps, κ̄): code OPTIMAL, OUTSIDE_RANGE, NOT_IN_OMEGA or a Newton failure;
    V = V_κ̄(t_out) (= V_0 when OPTIMAL).
    """
    G = equilibrium.grasp_matrix(positions, normals, models, reference_point)
    scale = equilibrium.wrench_scale(equilibrium.grasp_length(positions, reference_point))
    rank, Gr, wr, t_p, residual, u, T = equilibrium.reduce_equilibrium(G, wrench, scale, True)
    kappa = kappa_rel * np.min(fmin)
    if residual > equilibrium.RANGE_TOL:
        u_out[:] = u
        return OUTSIDE_RANGE, np.nan, 0, kappa
    geo = contact_geometry(models, normals, mu, fmin, fmax, weights, torsion)
    GrT, wr, _, D = torsion_coordinates(geo, np.ascontiguousarray(Gr.T), wr, T)
    if D.shape[0] and warm.shape[0]:
        warm = warm / D
    code, V, steps, kappa = reduced_core(geo, GrT, wr, kappa, eps, max_iter, warm, t_out,
                                         scr, work)
    rescale(t_out, D, False)
    return code, V, steps, kappa


@njit
def reduced_core(geo, GrT, wr, kappa, eps, max_iter, warm, t_out, scr, work):
    """:func:`barrier_core` after the reduction (GrT, wr of any orthonormal basis of the
    row space of G, w ∈ range(G)): the start, Newton on V_κ at κ = κ̄ and the
    Proposition 2 test. Returns (code, V, steps, κ̄) as :func:`barrier_core`; t_out (m,)
    holds the forces."""
    fmin = geo[GEO_FMIN]
    t = t_out
    c = work[W_C]
    if warm.shape[0] == t.shape[0]:
        t[:] = warm
        project(t, GrT, wr, c)
        if not np.isfinite(barrier_value(t, kappa, geo, scr)):
            squeeze_start(geo, GrT, wr, t, work[W_STEP], work[W_TRIAL], scr)
    else:
        squeeze_start(geo, GrT, wr, t, work[W_STEP], work[W_TRIAL], scr)
    if lift_zero_forces(t, geo, GrT) >= 0:
        return ZERO_FORCE, np.nan, 0, kappa
    dk = null_basis(GrT, work[W_BASIS])
    early = loose_phase(t, kappa, LOOSE_KAPPA * np.min(fmin), max_iter, geo, GrT, wr, dk,
                        scr, work)
    status, V, steps = minimize(t, kappa, eps, max_iter, geo, GrT, wr, dk, scr, work)
    steps += early
    if status != CONVERGED:
        return status, V, steps, kappa
    if max_sigma(t, geo, scr) < -kappa:
        return OPTIMAL, V, steps, kappa
    return NOT_IN_OMEGA, V, steps, kappa


@njit
def barrier_solve(record, models, kappa_rel, eps, max_iter, warm, t):
    """:func:`barrier_core` on a grasp's record (one argument for its ten float fields,
    because numba's dispatch costs per argument) with its own workspace; the forces into
    t (len(t),), the caller's array, unchecked. Returns (code, V, steps, κ̄): scalars only,
    since the entry point boxes a returned array through Python (a six-number kernel took
    2.23 µs a call returning its array against 1.44 µs writing into the caller's,
    docs/newton.md; the certificate of a wrench outside range(G) is the caller's,
    :func:`gfobench.solvers.common.range_certificate`)."""
    n = models.shape[0]
    positions, normals, mu, fmin, fmax, weights, torsion, reference_point, wrench = \
        grasp_fields(record, n)
    u = np.zeros(6)
    return barrier_core(
        positions, normals, models, mu, fmin, fmax, weights, torsion, reference_point,
        wrench, kappa_rel, eps, max_iter, warm, t, u, make_scratch(), make_work(n, t.shape[0]),
    )


@njit
def prepare(record, models):
    """The reduced problem of a grasp given by its record and contact models: (geo, GrT,
    wr, T, residual, u_out)."""
    positions, normals, mu, fmin, fmax, weights, torsion, reference_point, wrench = \
        grasp_fields(record, models.shape[0])
    G = equilibrium.grasp_matrix(positions, normals, models, reference_point)
    scale = equilibrium.wrench_scale(equilibrium.grasp_length(positions, reference_point))
    rank, Gr, wr, t_p, residual, u, T = equilibrium.reduce_equilibrium(G, wrench, scale, True)
    geo = contact_geometry(models, normals, mu, fmin, fmax, weights, torsion)
    return geo, np.ascontiguousarray(Gr.T), wr, T, residual, u


@njit
def torsion_coordinates(geo, GrT, wr, T):
    """The reduced problem of :func:`prepare` in the solvers' coordinates t̃, in which a
    soft contact's torsional moment m [N·m] is the component m/e [N] (e = μ_τ/μ): t = D t̃,
    D (m,) e at those components and 1 elsewhere. σ reads a soft contact's m only as m/e,
    so its friction cone α‖(p, m/e)‖ ≤ n·p is round in t̃ and every V, σ and certificate
    (λ, u) is the same at t = D t̃; in t, the torsion's curvature is 1/e² beside the
    forces' (2.5e13 at μ_τ = 1e-7 m, μ = 0.5), which spoiled the Newton steps near a cone's
    boundary (a negative decrement) and the Euclidean start and projections.

    Gr D t̃ + wr = 0 is row-reduced again from the QR factors of D Grᵀ = Q R (modified
    Gram–Schmidt, twice; O(m r²)): G̃rᵀ = Q, w̃r = R⁻ᵀ wr and T̃ = T R⁻¹, since
    yᵀ(Qᵀ t̃ + R⁻ᵀ wr) = (T R⁻¹ y)ᵀ(G t + w). The rank and the range test stay those of
    G itself (:func:`prepare`). geo's e of each soft contact is set to 1 in place.

    Returns
    -------
    (GrT (m, r), wr (r,), T (6, r), D): the inputs themselves and D of length 0 when no
    contact is soft (the answers of such grasps do not change by a bit), else D (m,).
    """
    models, offsets, e = geo[GEO_MODELS], geo[GEO_OFFSETS], geo[GEO_E]
    m, r = GrT.shape
    D = np.ones(m)
    soft = False
    for i in range(models.shape[0]):
        if models[i] == SOFT:
            D[offsets[i] + 3] = e[i]
            e[i] = 1.0
            soft = True
    if not soft:
        return GrT, wr, T, D[:0]
    Q = np.empty((m, r))
    R = np.zeros((r, r))
    for k in range(r):
        for a in range(m):
            Q[a, k] = D[a] * GrT[a, k]
        for _ in range(2):
            for j in range(k):
                c = 0.0
                for a in range(m):
                    c += Q[a, j] * Q[a, k]
                R[j, k] += c
                for a in range(m):
                    Q[a, k] -= c * Q[a, j]
        norm = 0.0
        for a in range(m):
            norm += Q[a, k] * Q[a, k]
        norm = np.sqrt(norm)
        R[k, k] = norm
        for a in range(m):
            Q[a, k] /= norm
    wr_s = np.empty(r)
    T_s = np.empty((T.shape[0], r))
    for k in range(r):
        # forward substitution with Rᵀ (lower): wr_s = R⁻ᵀ wr, and each row of T R⁻¹
        v = wr[k]
        for j in range(k):
            v -= R[j, k] * wr_s[j]
        wr_s[k] = v / R[k, k]
        for a in range(T.shape[0]):
            v = T[a, k]
            for j in range(k):
                v -= T_s[a, j] * R[j, k]
            T_s[a, k] = v / R[k, k]
    return Q, wr_s, T_s, D


@njit
def solver_problem(record, models):
    """:func:`prepare` in the solvers' coordinates t̃ (:func:`torsion_coordinates`): (geo,
    GrT, wr, T, residual, u_out, D), t = D t̃ (D of length 0: t̃ = t)."""
    geo, GrT, wr, T, residual, u = prepare(record, models)
    GrT, wr, T, D = torsion_coordinates(geo, GrT, wr, T)
    return geo, GrT, wr, T, residual, u, D


@njit
def rescale(t, D, inverse):
    """t (m,) ← D t (t̃ to t), or D⁻¹ t with ``inverse`` (t to t̃), in place; nothing for a
    D of length 0 (:func:`torsion_coordinates`)."""
    for a in range(D.shape[0]):
        if inverse:
            t[a] /= D[a]
        else:
            t[a] *= D[a]


@njit
def start_point(geo, GrT, wr):
    """The projected nominal squeeze of :func:`squeeze_start`, lifted off p_i = 0
    (:func:`lift_zero_forces`). Returns (t, the contact forced to p_i = 0 or −1)."""
    m = geo[GEO_OFFSETS][-1]
    t = np.empty(m)
    squeeze_start(geo, GrT, wr, t, np.empty(m), np.empty(m), make_scratch())
    return t, lift_zero_forces(t, geo, GrT)


@njit
def minimize_from(t, kappa, eps, max_iter, geo, GrT, wr):
    """:func:`minimize` with its own workspace; t is overwritten. Returns (status, V,
    steps, max σ)."""
    scr = make_scratch()
    work = make_work(geo[GEO_MODELS].shape[0], t.shape[0])
    dk = null_basis(GrT, work[W_BASIS])
    status, V, steps = minimize(t, kappa, eps, max_iter, geo, GrT, wr, dk, scr, work)
    return status, V, steps, max_sigma(t, geo, scr)


@njit
def repeated_steps(t, kappa, geo, GrT, count):
    """The Schur Newton step :func:`kkt_step` on V_κ at t, ``count`` times from the same
    factors' input (the Hessian blocks copied back before each step, since the step
    factors them in place): the step kernel's own time for the speed script. Returns the
    last λ²."""
    n = geo[GEO_MODELS].shape[0]
    m = t.shape[0]
    scr = make_scratch()
    work = make_work(n, m)
    zero, nob, Hb = work[W_ZERO], work[W_BORDER], work[W_HESS]
    barrier_derivatives(t, kappa, geo, scr, work[W_GRAD], work[W_HESS_TRIAL])
    lam2 = 0.0
    for _ in range(count):
        Hb[:] = work[W_HESS_TRIAL]
        _, lam2, _ = kkt_step(work[W_GRAD], zero, Hb, GrT, geo, work, nob, 0.0, 1.0)
    return lam2


@njit
def kappa_sensitivity(t, kappa, geo, GrT):
    """dt̂/dκ at the minimizer t of V_κ: the implicit-function derivative
    −[H Grᵀ; Gr 0]⁻¹ [∂²V/∂t∂κ; 0] (in ker G). Returns (ok, dt/dκ (m,))."""
    scr = make_scratch()
    m = t.shape[0]
    work = make_work(geo[GEO_MODELS].shape[0], m)
    barrier_derivatives(t, kappa, geo, scr, work[W_GRAD], work[W_HESS])
    dg = np.zeros(m)
    kappa_gradient(t, kappa, geo, scr, dg)
    ok, _, _ = kkt_step(dg, np.zeros(GrT.shape[1]), work[W_HESS], GrT, geo, work, np.zeros(m),
                        0.0, 1.0)
    return ok, work[W_STEP].copy()


@njit
def sigmas(t, geo):
    """Every σ_ij(t), (n, 3), NaN past a model's constraint count."""
    return sigma_matrix(t, geo, make_scratch())


@njit
def penalty_duals(t, kappa, geo):
    """The multipliers a V_κ minimizer holds: λ_ij = ω_ij φ'_κ(σ_ij(t)) ((n, 3), NaN past a
    model's count), with ∇V_κ(t) (m,) (= Σ λ_ij ∇σ_ij)."""
    scr = make_scratch()
    n = geo[GEO_MODELS].shape[0]
    weights = geo[GEO_WEIGHTS]
    lam = np.full((n, 3), np.nan)
    g = np.zeros(t.shape[0])
    Hb = np.zeros((n, 4, 4))
    barrier_derivatives(t, kappa, geo, scr, g, Hb)
    for i in range(n):
        J = contact_values(i, t, geo, scr[0])
        for j in range(J):
            lam[i, j] = weights[i, j] * phi_at(scr[0][j], kappa)[1]
    return lam, g


@njit
def kernel_coordinates(GrT):
    """Coordinates of ker G that are components of t: the complement of r pivot columns
    of Gr chosen by Gaussian elimination with complete pivoting (O(m r²), r ≤ 6; the
    first largest pivot in row-major order, as ``np.argmax`` picks it).

    Parameters
    ----------
    GrT : (m, r) the transposed row-reduced G (orthonormal columns).

    Returns
    -------
    (m − r,) int64, the free components' indices, ascending.
    """
    m, r = GrT.shape
    M = np.ascontiguousarray(GrT.T).copy()
    free = np.ones(m, dtype=np.bool_)
    factor = np.empty(r)
    for k in range(r):
        best = -1.0
        row = k
        col = 0
        for i in range(k, r):
            for j in range(m):
                v = abs(M[i, j]) if free[j] else 0.0
                if v > best:
                    best = v
                    row = i
                    col = j
        for j in range(m):
            M[k, j], M[row, j] = M[row, j], M[k, j]
        pivot = M[k, col]
        for j in range(m):
            M[k, j] /= pivot
        for i in range(r):
            factor[i] = M[i, col]
        for i in range(r):
            if i != k:
                for j in range(m):
                    M[i, j] -= factor[i] * M[k, j]
        free[col] = False
    return np.flatnonzero(free)
