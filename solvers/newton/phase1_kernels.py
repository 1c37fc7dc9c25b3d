"""Compiled kernels of phase I: max s s.t. σ_ij(t) + s ≤ 0, G t + w = 0, by a log-barrier
path-following method on (t, s) with the Newton step of :mod:`.step_kernels` (the shared arguments
``geo``, ``GrT``, ``wr`` of :mod:`.layout_kernels`; the margin s is a border of the Schur
system). Used by ``barrier:newton-phase1`` and, with bounds on components of t (a box), by
``barrier:newton``'s Proposition-3 box test.
"""

import numpy as np

from gfobench.problems._jit import njit
from gfobench.problems.contacts import COMPONENTS, CONSTRAINTS, FRICTIONLESS, SOFT

from .layout_kernels import (
    ARMIJO,
    BAD_START,
    FEASIBLE,
    GEO_FMIN,
    GEO_MODELS,
    GEO_OFFSETS,
    HALVINGS,
    INFEASIBLE,
    ITERATION_LIMIT,
    LINE_SEARCH,
    SINGULAR,
    STATUS_BORDERLINE,
    W_BORDER,
    W_GRAD,
    W_GRAD_TRIAL,
    W_HESS,
    W_HESS_TRIAL,
    W_NU,
    W_STEP,
    W_TRIAL,
    make_scratch,
    make_work,
)
from .step_kernels import kkt_step, trial_point
from .value_kernels import max_sigma

#: phase I: centring ends at λ² ≤ CENTRED (λ² of the dimensionless log barrier)
CENTRED = 1e-14
#: phase I: below λ² ≤ PHASE1_NEAR a full step in the domain is taken without Armijo
PHASE1_NEAR = 1e-4
#: phase I: a decrement λ² < −UNTRUSTED is no rounding of a centred point's but a Newton
#: system too ill-conditioned to solve (SINGULAR): counted as centred, it had certified a
#: margin ≈ −1e4 N on a grasp of margin +88 N
UNTRUSTED = 1e-7
#: phase I: the barrier parameter grows by this factor per outer iteration
TAU_GROWTH = 10.0
#: phase I: outer iterations allowed
OUTER_LIMIT = 60


# -- phase I: max s s.t. σ_ij(t) + s ≤ 0, G t + w = 0, by a log-barrier path ------------
#
# Each constraint σ_ij + s ≤ 0 enters through the standard barrier of its cone (the cones of
# :mod:`gfobench.problems.conic`): −log(u² − ‖x‖²) for a norm row (‖x‖ ≤ u, barrier
# parameter 2) and −log q for an affine row (q ≥ 0, parameter 1):
#
#   max force (hard, soft)   u = fmax − s,           x = p
#   friction (hard)          u = (n·p − s)/α,        x = p
#   friction (soft)          u = (n·p − s)/α,        x = (p, m/e)
#   min force                q = n·p − fmin − s
#   frictionless             q = fmax − λ − s,  q = λ − fmin − s
#
# Unlike −log(−σ − s), these are smooth at p = 0, where the margin optimum of an infeasible
# grasp often lies (a contact that cannot help pushes nothing). The variables of a contact's
# terms are z = (its components, s); each term adds to the block of its contact, to the
# border ∂²F/∂t∂s and to the scalars ∂F/∂s, ∂²F/∂s².


@njit
def make_cone_scratch():
    """Scratch of the phase-I terms of one contact: (kinds (3,), U (3, 5), C (3,),
    SQ (3, 4), shares (3,), dQ (5,), z (5,), grad (5,), hess (5, 5)) — allocated once per
    phase-I solve, not per contact and evaluation."""
    return (np.zeros(3, dtype=np.int64), np.zeros((3, 5)), np.zeros(3), np.zeros((3, 4)),
            np.zeros(3), np.zeros(5), np.zeros(5), np.zeros(5), np.zeros((5, 5)))


@njit(inline=True)
def _cone_rows(i, geo, kinds, U, C, SQ):
    """Contact i's phase-I rows into kinds (3,), U (3, 5), C (3,), SQ (3, 4) — kind 1 a
    norm row ‖x‖ ≤ u with u = U·z + C and x_a² weighted by SQ, kind 0 an affine row
    q = U·z + C (z = (components, s), s in slot 4); returns their count."""
    models, offsets, normals, alpha, fmin, fmax, e, weights = geo
    kinds[:] = 0
    U[:, :] = 0.0
    C[:] = 0.0
    SQ[:, :] = 0.0
    if models[i] == FRICTIONLESS:
        U[0, 0], U[0, 4], C[0] = -1.0, -1.0, fmax[i]
        U[1, 0], U[1, 4], C[1] = 1.0, -1.0, -fmin[i]
        return 2
    kinds[0] = 1
    U[0, 4], C[0] = -1.0, fmax[i]
    for a in range(3):
        SQ[0, a] = 1.0
        SQ[2, a] = 1.0
        U[1, a] = normals[i, a]
        U[2, a] = normals[i, a] / alpha[i]
    U[1, 4], C[1] = -1.0, -fmin[i]
    kinds[2] = 1
    U[2, 4] = -1.0 / alpha[i]
    if models[i] == SOFT:
        SQ[2, 3] = 1.0 / (e[i] * e[i])
    return 3


@njit(inline=True)
def _phase1_contact(i, t, s, geo, cs, want):
    """Contact i's barrier terms at (t, s) with the scratch ``cs``
    (:func:`make_cone_scratch`): returns Σ f and writes the (∂f/∂s) of each row into its
    ``shares`` (3,); with ``want`` also their gradient ``grad`` (5,) and Hessian ``hess``
    (5, 5) in z (slot 4 is s; unused component slots stay zero). Σ f is +∞ outside the
    domain."""
    kinds, U, C, SQ, shares, dQ, z, grad, hess = cs
    d = COMPONENTS[geo[GEO_MODELS][i]]
    o = geo[GEO_OFFSETS][i]
    count = _cone_rows(i, geo, kinds, U, C, SQ)
    for a in range(5):
        z[a] = 0.0
    for a in range(d):
        z[a] = t[o + a]
    z[4] = s
    shares[:] = 0.0
    total = 0.0
    if want:
        grad[:] = 0.0
        hess[:, :] = 0.0
    for j in range(count):
        u = C[j]
        for a in range(5):
            u += U[j, a] * z[a]
        if kinds[j] == 0:
            if not u > 0.0:
                return np.inf
            total -= np.log(u)
            shares[j] = -U[j, 4] / u
            if want:
                for a in range(5):
                    grad[a] -= U[j, a] / u
                    for c in range(5):
                        hess[a, c] += U[j, a] * U[j, c] / (u * u)
            continue
        Q = u * u
        for a in range(4):
            Q -= SQ[j, a] * z[a] * z[a]
        if not (u > 0.0 and Q > 0.0):
            return np.inf
        total -= np.log(Q)
        for a in range(5):
            dQ[a] = 2.0 * u * U[j, a] - (2.0 * SQ[j, a] * z[a] if a < 4 else 0.0)
        shares[j] = -dQ[4] / Q
        if want:
            for a in range(5):
                grad[a] -= dQ[a] / Q
                for c in range(5):
                    d2Q = 2.0 * U[j, a] * U[j, c] - (2.0 * SQ[j, a] if a == c and a < 4 else 0.0)
                    hess[a, c] += dQ[a] * dQ[c] / (Q * Q) - d2Q / Q
    return total


@njit
def make_box(index, lo, hi, offsets):
    """The bounds lo_k < t[index_k] < hi_k as phase I takes them: (index (h,), the
    contact holding each component (h,), lo (h,), hi (h,)); h = 0 for none."""
    contact = np.searchsorted(offsets, index, side="right") - 1
    return index, contact, lo, hi


@njit
def phase1_derivatives(t, s, tau, geo, g, Hb, b, box, cs):
    """F_τ with its derivatives: g (m,) = ∂F/∂t, Hb the t-blocks of ∇²F, b (m,) the
    border ∂²F/∂t∂s; ``box`` (:func:`make_box`) adds −log(hi_k − t_j) − log(t_j − lo_k)
    per bounded component j (diagonal in its contact's block, free of s); cs is the
    scratch of :func:`make_cone_scratch`. Returns (F, ∂F/∂s, ∂²F/∂s²)."""
    models, offsets = geo[GEO_MODELS], geo[GEO_OFFSETS]
    grad, hess = cs[7], cs[8]
    F = -tau * s
    gs = -tau
    hss = 0.0
    for i in range(models.shape[0]):
        f = _phase1_contact(i, t, s, geo, cs, True)
        if not f < np.inf:
            return np.inf, np.nan, np.nan
        F += f
        d = COMPONENTS[models[i]]
        o = offsets[i]
        for a in range(d):
            g[o + a] = grad[a]
            b[o + a] = hess[a, 4]
            for c in range(d):
                Hb[i, a, c] = hess[a, c]
        gs += grad[4]
        hss += hess[4, 4]
    index, contact, lo, hi = box
    for k in range(index.shape[0]):
        j = index[k]
        above, below = hi[k] - t[j], t[j] - lo[k]
        if not (above > 0.0 and below > 0.0):
            return np.inf, np.nan, np.nan
        F -= np.log(above) + np.log(below)
        g[j] += 1.0 / above - 1.0 / below
        slot = j - offsets[contact[k]]
        Hb[contact[k], slot, slot] += 1.0 / (above * above) + 1.0 / (below * below)
    return F, gs, hss


@njit
def barrier_parameter(models):
    """Σ of the phase-I barriers' parameters: 2 per norm row, 1 per affine row (the
    duality gap of a centred point is this over τ)."""
    total = 0
    for i in range(models.shape[0]):
        total += 2 if models[i] == FRICTIONLESS else 5
    return total


@njit
def phase1(t, geo, GrT, wr, max_iter, gap_tol, box, bound):
    """Phase I by a log-barrier path on (t, s): centre F_τ by damped Newton (the bordered
    step of :func:`kkt_step`), then τ ← 10 τ, until a verdict.

    ``t`` (m,) is a point of the affine set (strictly inside ``box``, :func:`make_box`,
    whose bounds join the constraints); it is overwritten. The start is
    s = −max σ(t) − max(min fmin, |max σ(t)|), so that the worst row's slack is of the
    order of its own σ (with min fmin = 1e-9 N beside a σ of 8e-4 N it was 1e-9: τ₀ was
    2e9 and the path's first centring ended in a broken step), and τ₀ = Σ ∂(barriers)/∂s
    there (∂F/∂s = 0). After each
    centring, with the duality gap γ = (barrier parameter)/τ ≥ s* − s:

    * s > 0 and γ ≤ s: FEASIBLE (t strictly inside, margin s ≥ s*/2);
    * s < 0, γ ≤ −s/2 and s + γ < −bound: INFEASIBLE (s* ≤ s + γ < −bound ≤ 0; with
      bound = 0 the last condition follows from the others);
    * γ ≤ gap_tol: STATUS_BORDERLINE (|s*| ≤ gap_tol).

    Returns
    -------
    (status, s, τ, steps, ν (r,)): ν the multipliers of Gr t + wr = 0 at the last
    centred point (u = T ν/τ); status SINGULAR, LINE_SEARCH or ITERATION_LIMIT on failure.
    """
    models, fmin = geo[GEO_MODELS], geo[GEO_FMIN]
    n = models.shape[0]
    m = t.shape[0]
    r = GrT.shape[1]
    scr = make_scratch()
    work = make_work(n, m)
    g, g2, Hb, Hb2 = work[W_GRAD], work[W_GRAD_TRIAL], work[W_HESS], work[W_HESS_TRIAL]
    d, t2, b = work[W_STEP], work[W_TRIAL], work[W_BORDER]
    b2 = np.zeros(m)
    zero = np.zeros(r)
    c = np.empty(r)
    nu = np.zeros(r)
    worst = max_sigma(t, geo, scr)
    if not np.isfinite(worst):
        return BAD_START, np.nan, np.nan, 0, nu
    s = -worst - max(np.min(fmin), abs(worst))
    cs = make_cone_scratch()
    tau = 0.0
    for i in range(n):
        _phase1_contact(i, t, s, geo, cs, False)
        for j in range(3):
            tau += cs[4][j]
    parameter = barrier_parameter(models) + 2 * box[0].shape[0]
    steps = 0
    for _ in range(OUTER_LIMIT):
        F, gs, hss = phase1_derivatives(t, s, tau, geo, g, Hb, b, box, cs)
        centred = False
        for _ in range(max_iter):
            ok, lam2, ds = kkt_step(g, zero, Hb, GrT, geo, work, b, gs, hss)
            if not ok:
                return SINGULAR, s, tau, steps, nu
            for k in range(r):
                nu[k] = work[W_NU][k]
            if lam2 < -UNTRUSTED:
                return SINGULAR, s, tau, steps, nu
            if lam2 <= CENTRED:
                centred = True
                break
            alpha = 1.0
            accepted = False
            for _ in range(HALVINGS):
                trial_point(t, d, alpha, GrT, wr, t2, c)
                s2 = s + alpha * ds
                F2, gs2, hss2 = phase1_derivatives(t2, s2, tau, geo, g2, Hb2, b2, box, cs)
                # in the quadratic region (λ² ≤ PHASE1_NEAR) the full step is taken once it
                # stays in the domain: its decrease is below the rounding of F
                if F2 <= F - ARMIJO * alpha * lam2 or (lam2 <= PHASE1_NEAR and F2 < np.inf):
                    accepted = True
                    break
                alpha *= 0.5
            steps += 1
            if not accepted:
                return LINE_SEARCH, s, tau, steps, nu
            t[:] = t2
            s = s2
            F, gs, hss = F2, gs2, hss2
            g, g2 = g2, g
            Hb, Hb2 = Hb2, Hb
            b, b2 = b2, b
        if not centred:
            return ITERATION_LIMIT, s, tau, steps, nu
        gap = parameter / tau
        if s > 0.0 and gap <= s:
            return FEASIBLE, s, tau, steps, nu
        if s < 0.0 and gap <= -0.5 * s and s + gap < -bound:
            return INFEASIBLE, s, tau, steps, nu
        if gap <= gap_tol:
            return STATUS_BORDERLINE, s, tau, steps, nu
        tau *= TAU_GROWTH
    return ITERATION_LIMIT, s, tau, steps, nu


@njit
def phase1_duals(t, s, tau, geo):
    """The barrier duals λ_ij = (∂f_ij/∂s)/τ of each row's barrier f_ij ((n, 3), NaN past
    a model's count; Σλ = 1 on the central path) — for a norm row the head of its cone
    dual times the factor of :func:`gfobench.problems.conic.certificate_from_duals`."""
    n = geo[GEO_MODELS].shape[0]
    cs = make_cone_scratch()
    lam = np.full((n, 3), np.nan)
    for i in range(n):
        _phase1_contact(i, t, s, geo, cs, False)
        for j in range(CONSTRAINTS[geo[GEO_MODELS][i]]):
            lam[i, j] = cs[4][j] / tau
    return lam
