"""Compiled struct-of-arrays kernel of the batch solver for two hard contacts (the
two-disk hand): blocks of :data:`BLOCK` grasps, every lane through the same fixed
number of iterations with branch-free selects, the loops over the lanes innermost so
that LLVM vectorizes them (packed SIMD arithmetic).

With two hard contacts ker G is one-dimensional in closed form: p₁ = a₁ + y e,
p₂ = a₂ − y e with e = (c₁ − c₂)/‖c₁ − c₂‖ and (a₁, a₂) a particular solution of
G t + w = 0 (d × p₁ = b, b = (c₂ − r) × f − τ, solvable iff b·d = 0). Per lane:

1. the most interior point y* = argmin_y max_ij σ_ij by :data:`BISECTIONS` bisections on
   the sign of the active row's slope (max σ is convex in y) over |y| ≤ ‖a₁‖ + fmax₁,
   outside of which ‖p₁‖ > fmax₁; its value M = max σ(y*) (= −s*, the margin problem's
   optimum, in closed form);
2. M > :data:`INFEASIBLE_REL` · max fmax: ``infeasible`` (no equilibrium inside the cones
   and limits, by a margin far above the box test's threshold, so that the single solver's
   Proposition-3 test proves it too);
3. M < −κ̄: :data:`NEWTON_STEPS` Newton steps on V_κ̄(y) from y*, kept inside a bracket
   of the minimizer by bisection where the step leaves it, a last Newton step, then
   Proposition 2 (every σ < −κ̄) → ``optimal``.

A lane with a wrench outside range(G) (or not clearly inside it), coincident contacts,
0 ≤ M + κ̄, M ≤ INFEASIBLE_REL · max fmax, no convergence or Proposition 2 failing is
left to the general compiled loop (:func:`.batch_kernels.solve_one`), which runs the
whole procedure. σ is :func:`gfobench.problems.sigma.hard_rows`, φ_κ
:func:`gfobench.problems.cost.phi_at`.
"""

import numpy as np

from gfobench.problems._jit import njit
from gfobench.problems.contacts import friction_alpha_kernel as friction_alpha
from gfobench.problems.cost import phi_inline
from gfobench.problems.sigma import hard_rows

from . import batch_kernels, kernels

#: α of Coulomb's cone inlined at numba's IR level, as φ_κ is (``cost.phi_inline``): a
#: call stops LLVM's loop vectorizer
alpha_inline = njit(getattr(friction_alpha, "py_func", friction_alpha), inline=True)

#: lanes per block
BLOCK = 64
#: bisections of the margin search (the bracket of ≈ 2 (‖a₁‖ + fmax₁) shrinks by 2⁻³⁶, to
#: ≈ 1e-9 fmax: a start for Newton and M for the coarse tests of the module docstring)
BISECTIONS = 36
#: Newton steps of every lane before the convergence test
NEWTON_STEPS = 8
#: a lane's last Newton step must be below this, relative to the bracket's half-width
STEP_TOL = 1e-9
#: the relative range residual |b·d| / (‖d‖ (‖τ‖ + ‖c₂ − r‖ ‖f‖)) a lane accepts as w ∈
#: range(G) (far below the single solver's RANGE_TOL; above it the general loop decides)
RANGE_REL = 1e-13
#: max σ(y*) above this · max fmax is ``infeasible`` here (1000× the box test's threshold)
INFEASIBLE_REL = 1e-3


#: the rows of the lane data X (ROWS · stride,), row-major (:func:`_setup`): the
#: particular solution a (6), the direction e of ker G (3), the normals (6), the weights ω
#: (6), α, fmin, fmax (2 each), κ̄ and the bracket's half-width; a block's has BLOCK lanes
#: per row (stride BLOCK), one grasp's (:mod:`.twocontact_kernels`) one (stride 1)
A, E, NRM, W, ALPHA, FMIN_, FMAX_, KAPPA, HALF = 0, 6, 9, 15, 21, 23, 25, 27, 28
ROWS = 29
#: the rows of a block's lane state (:func:`_newton`): y, the bracket [lo, hi] and the
#: count of Newton steps that moved y
Y, LO, HI, MOVED = range(4)
STATE = 4


@njit(inline=True)
def _contact(y, ax, ay, az, ux, uy, uz, nx, ny, nz, alpha, fmin, fmax):
    """A hard contact with p = a + y u (‖u‖ = 1) at y: its σ rows and their first and
    second derivatives in y, (s0, s1, s2, d0, d1, d2, h0, h2) (h1 = 0) [N, -, 1/N].
    Scalars only: the lane loops that call it hold no arrays in it."""
    px = ax + y * ux
    py = ay + y * uy
    pz = az + y * uz
    r = np.sqrt(px * px + py * py + pz * pz)
    pn = px * nx + py * ny + pz * nz
    nu = ux * nx + uy * ny + uz * nz
    inv = 1.0 / r
    ru = (px * ux + py * uy + pz * uz) * inv
    r2 = (1.0 - ru * ru) * inv
    s0, s1, s2 = hard_rows(r, pn, alpha, fmin, fmax)
    return s0, s1, s2, ru, -nu, alpha * ru - nu, r2, alpha * r2


@njit(inline=True)
def _rows(y, X, l, i, stride):
    """:func:`_contact` for contact i of lane l of the lane data X, ``stride`` lanes per
    row (u = e for i = 0, −e for i = 1)."""
    sign = 1.0 - 2.0 * i
    p = (A + 3 * i) * stride + l
    e = E * stride + l
    n = (NRM + 3 * i) * stride + l
    return _contact(y, X[p], X[p + stride], X[p + 2 * stride], sign * X[e],
                    sign * X[e + stride], sign * X[e + 2 * stride], X[n], X[n + stride],
                    X[n + 2 * stride], X[(ALPHA + i) * stride + l],
                    X[(FMIN_ + i) * stride + l], X[(FMAX_ + i) * stride + l])


@njit(inline=True)
def _top(s0, s1, s2, d0, d1, d2, top, slope):
    """The larger of (top, slope) and the rows (s_j, d_j): max σ and its row's slope
    (selects, not ``max``, which the vectorizer does not take)."""
    slope = d0 if s0 > top else slope
    top = s0 if s0 > top else top
    slope = d1 if s1 > top else slope
    top = s1 if s1 > top else top
    slope = d2 if s2 > top else slope
    return (s2 if s2 > top else top), slope


@njit(inline=True)
def _terms(s0, s1, s2, d0, d1, d2, h0, h2, w0, w1, w2, kappa):
    """Σ_j ω_j φ_κ(σ_j) of one contact with its first two derivatives in y."""
    f0, g0, H0 = phi_inline(s0, kappa)
    f1, g1, H1 = phi_inline(s1, kappa)
    f2, g2, H2 = phi_inline(s2, kappa)
    V = w0 * f0 + w1 * f1 + w2 * f2
    g = w0 * g0 * d0 + w1 * g1 * d1 + w2 * g2 * d2
    H = w0 * (H0 * d0 * d0 + g0 * h0) + w1 * H1 * d1 * d1 + w2 * (H2 * d2 * d2 + g2 * h2)
    return V, g, H


@njit(inline=True)
def _max_sigma(y, X, l, stride):
    """max_ij σ_ij of lane l (``stride`` lanes per row) at y and the slope of its row
    [N, -]."""
    s0, s1, s2, d0, d1, d2, _, _ = _rows(y, X, l, 0, stride)
    top, slope = _top(s0, s1, s2, d0, d1, d2, -np.inf, 0.0)
    s0, s1, s2, d0, d1, d2, _, _ = _rows(y, X, l, 1, stride)
    return _top(s0, s1, s2, d0, d1, d2, top, slope)


@njit(inline=True)
def _cost(y, X, l, stride):
    """V_κ̄ of lane l (``stride`` lanes per row) at y with its first two derivatives in y
    [N⁻², N⁻³, N⁻⁴]."""
    w = W * stride + l
    kappa = X[KAPPA * stride + l]
    s0, s1, s2, d0, d1, d2, h0, h2 = _rows(y, X, l, 0, stride)
    V, g, H = _terms(s0, s1, s2, d0, d1, d2, h0, h2, X[w], X[w + stride], X[w + 2 * stride],
                     kappa)
    s0, s1, s2, d0, d1, d2, h0, h2 = _rows(y, X, l, 1, stride)
    V1, g1, H1 = _terms(s0, s1, s2, d0, d1, d2, h0, h2, X[w + 3 * stride], X[w + 4 * stride],
                        X[w + 5 * stride], kappa)
    return V + V1, g + g1, H + H1


@njit
def _bisect(X, S, out, size):
    """One bisection of every lane's bracket [lo, hi] (rows LO, HI of the state S) on
    the slope of max σ, into ``out``. A lane loop without calls, branches around stores or
    writes into the arrays it reads, which LLVM vectorizes."""
    for l in range(size):
        lo = S[LO * BLOCK + l]
        hi = S[HI * BLOCK + l]
        mid = 0.5 * (lo + hi)
        _, slope = _max_sigma(mid, X, l, BLOCK)
        up = slope > 0.0
        out[HI * BLOCK + l] = mid if up else hi
        out[LO * BLOCK + l] = lo if up else mid


@njit
def _newton(X, S, out, size):
    """One Newton step on V_κ̄ of every lane (state S: y, the bracket [lo, hi] of the
    minimizer, the count of steps that moved y more than STEP_TOL · the half-width), kept
    in the bracket by bisection where the step leaves it, into ``out`` (vectorized as
    :func:`_bisect`)."""
    for l in range(size):
        y = S[Y * BLOCK + l]
        lo = S[LO * BLOCK + l]
        hi = S[HI * BLOCK + l]
        _, g, H = _cost(y, X, l, BLOCK)
        up = g > 0.0
        hi = y if up else hi
        lo = lo if up else y
        step = y - g / H
        inside = step >= lo and step <= hi
        step = step if inside else 0.5 * (lo + hi)
        far = abs(step - y) > STEP_TOL * X[HALF * BLOCK + l]
        out[MOVED * BLOCK + l] = S[MOVED * BLOCK + l] + (1.0 if far else 0.0)
        out[Y * BLOCK + l] = step
        out[LO * BLOCK + l] = lo
        out[HI * BLOCK + l] = hi


@njit
def two_hard(positions, normals, mu, fmin, fmax, weights, reference_point, wrench, kappa_rel,
             codes, forces, values, steps):
    """The lane kernel (module docstring) over N grasps with two hard contacts.

    Parameters
    ----------
    positions … wrench : the grasps' fields (:func:`.batch.solve_two_hard`; SI units);
    kappa_rel : κ̄ / min fmin.
    codes (N,), forces (N, 6), values (N,), steps (N,) : out; a decided lane gets OPTIMAL
    (its forces [N], V_0 and Newton steps) or INFEASIBLE (NaN forces and V; as its steps
    the BISECTIONS of the margin search that decided it, no Newton step), every other lane
    ``batch_kernels.UNDECIDED``.
    """
    N = mu.shape[0]
    X = np.empty(ROWS * BLOCK)
    S = np.zeros(STATE * BLOCK)
    out = np.zeros(STATE * BLOCK)
    usable = np.empty(BLOCK, dtype=np.bool_)
    for b0 in range(0, N, BLOCK):
        size = min(BLOCK, N - b0)
        for l in range(size):
            usable[l] = _setup(positions, normals, mu, fmin, fmax, weights, reference_point,
                               wrench, b0 + l, X, l, kappa_rel)
            S[LO * BLOCK + l] = -X[HALF * BLOCK + l]
            S[HI * BLOCK + l] = X[HALF * BLOCK + l]
        for _ in range(BISECTIONS):
            _bisect(X, S, out, size)
            S, out = out, S
        live = 0
        for l in range(size):
            y = 0.5 * (S[LO * BLOCK + l] + S[HI * BLOCK + l])
            top, _ = _max_sigma(y, X, l, BLOCK)
            scale = max(X[FMAX_ * BLOCK + l], X[(FMAX_ + 1) * BLOCK + l])
            infeasible = usable[l] and top > INFEASIBLE_REL * scale
            codes[b0 + l] = kernels.INFEASIBLE if infeasible else batch_kernels.UNDECIDED
            usable[l] = usable[l] and top < -X[KAPPA * BLOCK + l]
            live += usable[l]
            S[Y * BLOCK + l] = y
            S[LO * BLOCK + l] = -X[HALF * BLOCK + l]
            S[HI * BLOCK + l] = X[HALF * BLOCK + l]
            S[MOVED * BLOCK + l] = 0.0
        if live:
            for _ in range(NEWTON_STEPS):
                _newton(X, S, out, size)
                S, out = out, S
        for l in range(size):
            if usable[l]:
                _finish(S[Y * BLOCK + l], X, l, S[MOVED * BLOCK + l], b0 + l, codes, forces,
                        values, steps)
            elif codes[b0 + l] == kernels.INFEASIBLE:
                forces[b0 + l, :] = np.nan
                values[b0 + l] = np.nan
                steps[b0 + l] = BISECTIONS


@njit(inline=True)
def _setup(positions, normals, mu, fmin, fmax, weights, reference_point, wrench, k, X, l,
           kappa_rel):
    """Lane l's data (the rows of :data:`ROWS`) from grasp k of the struct of arrays (the
    fields of :func:`.batch.solve_two_hard`, read in place: no record is packed); returns
    whether the lane can be decided here (:func:`setup_geometry`)."""
    for i in range(2):
        for c in range(3):
            X[(NRM + 3 * i + c) * BLOCK + l] = normals[k, i, c]
            X[(W + 3 * i + c) * BLOCK + l] = weights[k, i, c]
        X[(ALPHA + i) * BLOCK + l] = alpha_inline(mu[k, i])
        X[(FMIN_ + i) * BLOCK + l] = fmin[k, i]
        X[(FMAX_ + i) * BLOCK + l] = fmax[k, i]
    return setup_geometry(X, l, BLOCK, kappa_rel, positions[k, 0, 0], positions[k, 0, 1],
                          positions[k, 0, 2], positions[k, 1, 0], positions[k, 1, 1],
                          positions[k, 1, 2], reference_point[k, 0], reference_point[k, 1],
                          reference_point[k, 2], wrench[k, 0], wrench[k, 1], wrench[k, 2],
                          wrench[k, 3], wrench[k, 4], wrench[k, 5])


@njit(inline=True)
def setup_geometry(X, l, stride, kappa_rel, c1x, c1y, c1z, c2x, c2y, c2z, rx, ry, rz, fx, fy,
                   fz, tx, ty, tz):
    """Lane l's rows A, E, KAPPA and HALF of the lane data X (``stride`` lanes per row: BLOCK
    in a block, 1 for one grasp) from the contact points c₁, c₂ [m], the reference point r
    [m] and the wrench (f [N], τ [N·m]); the rows FMIN_ and FMAX_ must be set. Returns
    whether the lane can be decided here (w clearly in range(G), distinct contacts). Every
    reader of a grasp (the struct of arrays here, a record in :mod:`.twocontact_kernels`)
    ends in this one function."""
    dx, dy, dz = c1x - c2x, c1y - c2y, c1z - c2z
    qx, qy, qz = c2x - rx, c2y - ry, c2z - rz
    # d × p₁ = b = q × f − τ (q = c₂ − r), p₁ = b × d / ‖d‖² + y e
    bx = qy * fz - qz * fy - tx
    by = qz * fx - qx * fz - ty
    bz = qx * fy - qy * fx - tz
    L2 = dx * dx + dy * dy + dz * dz
    L = np.sqrt(L2)
    size = L * (np.sqrt(tx * tx + ty * ty + tz * tz)
                + np.sqrt(qx * qx + qy * qy + qz * qz) * np.sqrt(fx * fx + fy * fy + fz * fz))
    X[A * stride + l] = (by * dz - bz * dy) / L2
    X[(A + 1) * stride + l] = (bz * dx - bx * dz) / L2
    X[(A + 2) * stride + l] = (bx * dy - by * dx) / L2
    X[(A + 3) * stride + l] = -fx - X[A * stride + l]
    X[(A + 4) * stride + l] = -fy - X[(A + 1) * stride + l]
    X[(A + 5) * stride + l] = -fz - X[(A + 2) * stride + l]
    X[E * stride + l] = dx / L
    X[(E + 1) * stride + l] = dy / L
    X[(E + 2) * stride + l] = dz / L
    X[KAPPA * stride + l] = kappa_rel * min(X[FMIN_ * stride + l],
                                            X[(FMIN_ + 1) * stride + l])
    a1 = np.sqrt(X[A * stride + l] ** 2 + X[(A + 1) * stride + l] ** 2
                 + X[(A + 2) * stride + l] ** 2)
    X[HALF * stride + l] = a1 + X[FMAX_ * stride + l]
    return L > 0.0 and abs(bx * dx + by * dy + bz * dz) <= RANGE_REL * size


@njit
def _finish(y, X, l, moved, k, codes, forces, values, steps):
    """A last Newton step of lane l, the convergence test and Proposition 2: OPTIMAL with
    the forces, V_0 and the steps into row k, or left UNDECIDED
    (:data:`.batch_kernels.UNDECIDED`)."""
    _, g, H = _cost(y, X, l, BLOCK)
    step = g / H
    y -= step
    top, _ = _max_sigma(y, X, l, BLOCK)
    if not (abs(step) <= STEP_TOL * X[HALF * BLOCK + l] and top < -X[KAPPA * BLOCK + l]):
        return
    V, _, _ = _cost(y, X, l, BLOCK)
    codes[k] = kernels.OPTIMAL
    values[k] = V
    steps[k] = int(moved) + 1
    for c in range(3):
        forces[k, c] = X[(A + c) * BLOCK + l] + y * X[(E + c) * BLOCK + l]
        forces[k, 3 + c] = X[(A + 3 + c) * BLOCK + l] - y * X[(E + c) * BLOCK + l]
