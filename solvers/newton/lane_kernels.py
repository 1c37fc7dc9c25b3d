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
from gfobench.problems.cost import phi_at
from gfobench.problems.grasp import record_layout
from gfobench.problems.sigma import hard_rows

from . import batch_kernels as B
from . import kernels as K

#: lanes per block
BLOCK = 64
#: bisections of the margin search (the bracket of ≈ 2 (‖a₁‖ + fmax₁) shrinks by 2⁻⁵⁶)
BISECTIONS = 56
#: Newton steps of every lane before the convergence test
NEWTON_STEPS = 10
#: a lane's last Newton step must be below this, relative to the bracket's half-width
STEP_TOL = 1e-9
#: the relative range residual |b·d| / (‖d‖ (‖τ‖ + ‖c₂ − r‖ ‖f‖)) a lane accepts as w ∈
#: range(G) (far below the single solver's RANGE_TOL; above it the general loop decides)
RANGE_REL = 1e-13
#: max σ(y*) above this · max fmax is ``infeasible`` here (1000× the box test's threshold)
INFEASIBLE_REL = 1e-3
#: a lane's code before it is decided (left to the general loop)
UNDECIDED = -1

#: the record's columns of a grasp with two contacts
_START = {name: start for name, start, _ in record_layout(2)}
POSITIONS, NORMALS, MU, FMIN = (_START[k] for k in ("positions", "normals", "mu", "fmin"))
FMAX, WEIGHTS, REFERENCE, WRENCH = (_START[k] for k in ("fmax", "weights", "reference_point",
                                                         "external_wrench"))


@njit(inline=True)
def _contact(i, y, l, a, e, nrm, alpha, fmin, fmax):
    """Contact i (p = a_i ± y e, + for i = 0) of lane l at y: its σ rows and their first
    and second derivatives in y, (s0, s1, s2, d0, d1, d2, h0, h2) (h1 = 0) [N, N/N, 1/N]."""
    sign = 1.0 - 2.0 * i
    ux, uy, uz = sign * e[0, l], sign * e[1, l], sign * e[2, l]
    px = a[3 * i, l] + y * ux
    py = a[3 * i + 1, l] + y * uy
    pz = a[3 * i + 2, l] + y * uz
    nx, ny, nz = nrm[3 * i, l], nrm[3 * i + 1, l], nrm[3 * i + 2, l]
    r = np.sqrt(px * px + py * py + pz * pz)
    pn = px * nx + py * ny + pz * nz
    nu = ux * nx + uy * ny + uz * nz
    ru = (px * ux + py * uy + pz * uz) / r
    r2 = (1.0 - ru * ru) / r
    s0, s1, s2 = hard_rows(r, pn, alpha[i, l], fmin[i, l], fmax[i, l])
    return s0, s1, s2, ru, -nu, alpha[i, l] * ru - nu, r2, alpha[i, l] * r2


@njit(inline=True)
def _max_sigma(y, l, a, e, nrm, alpha, fmin, fmax):
    """max_ij σ_ij of lane l at y and the slope of its row [N, -]."""
    top = -np.inf
    slope = 0.0
    for i in range(2):
        s0, s1, s2, d0, d1, d2, _, _ = _contact(i, y, l, a, e, nrm, alpha, fmin, fmax)
        slope = d0 if s0 > top else slope
        top = max(top, s0)
        slope = d1 if s1 > top else slope
        top = max(top, s1)
        slope = d2 if s2 > top else slope
        top = max(top, s2)
    return top, slope


@njit(inline=True)
def _cost(y, l, a, e, nrm, alpha, fmin, fmax, w, kappa):
    """V_κ of lane l at y with its first two derivatives in y [N⁻², N⁻³, N⁻⁴]."""
    V = 0.0
    g = 0.0
    H = 0.0
    for i in range(2):
        s0, s1, s2, d0, d1, d2, h0, h2 = _contact(i, y, l, a, e, nrm, alpha, fmin, fmax)
        f0, f1, f2 = phi_at(s0, kappa[l])
        V += w[3 * i, l] * f0
        g += w[3 * i, l] * f1 * d0
        H += w[3 * i, l] * (f2 * d0 * d0 + f1 * h0)
        f0, f1, f2 = phi_at(s1, kappa[l])
        V += w[3 * i + 1, l] * f0
        g += w[3 * i + 1, l] * f1 * d1
        H += w[3 * i + 1, l] * f2 * d1 * d1
        f0, f1, f2 = phi_at(s2, kappa[l])
        V += w[3 * i + 2, l] * f0
        g += w[3 * i + 2, l] * f1 * d2
        H += w[3 * i + 2, l] * (f2 * d2 * d2 + f1 * h2)
    return V, g, H


@njit
def two_hard(records, kappa_rel, codes, forces, values, steps):
    """The lane kernel (module docstring) over N grasps with two hard contacts.

    Parameters
    ----------
    records : (N, 35) the grasps' records (SI units);  kappa_rel : κ̄ / min fmin.
    codes (N,), forces (N, 6), values (N,), steps (N,) : out; a decided lane gets OPTIMAL
    (its forces [N], V_0 and Newton steps) or INFEASIBLE (NaN forces and V, 0 steps), every
    other lane UNDECIDED.
    """
    N = records.shape[0]
    a = np.empty((6, BLOCK))
    e = np.empty((3, BLOCK))
    nrm = np.empty((6, BLOCK))
    w = np.empty((6, BLOCK))
    alpha = np.empty((2, BLOCK))
    fmin = np.empty((2, BLOCK))
    fmax = np.empty((2, BLOCK))
    kappa = np.empty(BLOCK)
    half = np.empty(BLOCK)
    usable = np.empty(BLOCK, dtype=np.bool_)
    lo = np.empty(BLOCK)
    hi = np.empty(BLOCK)
    y = np.empty(BLOCK)
    count = np.empty(BLOCK, dtype=np.int64)
    for b0 in range(0, N, BLOCK):
        size = min(BLOCK, N - b0)
        for l in range(size):
            _setup(records[b0 + l], l, kappa_rel, a, e, nrm, w, alpha, fmin, fmax, kappa,
                   half, usable)
            lo[l] = -half[l]
            hi[l] = half[l]
        for _ in range(BISECTIONS):
            for l in range(size):
                mid = 0.5 * (lo[l] + hi[l])
                _, slope = _max_sigma(mid, l, a, e, nrm, alpha, fmin, fmax)
                up = slope > 0.0
                hi[l] = mid if up else hi[l]
                lo[l] = lo[l] if up else mid
        live = 0
        for l in range(size):
            y[l] = 0.5 * (lo[l] + hi[l])
            top, _ = _max_sigma(y[l], l, a, e, nrm, alpha, fmin, fmax)
            scale = max(fmax[0, l], fmax[1, l])
            code = UNDECIDED
            code = K.INFEASIBLE if usable[l] and top > INFEASIBLE_REL * scale else code
            codes[b0 + l] = code
            usable[l] = usable[l] and top < -kappa[l]
            live += usable[l]
            lo[l] = -half[l]
            hi[l] = half[l]
            count[l] = 0
        if live:
            for _ in range(NEWTON_STEPS):
                for l in range(size):
                    _, g, H = _cost(y[l], l, a, e, nrm, alpha, fmin, fmax, w, kappa)
                    up = g > 0.0
                    hi[l] = y[l] if up else hi[l]
                    lo[l] = lo[l] if up else y[l]
                    step = y[l] - g / H
                    inside = step >= lo[l] and step <= hi[l]
                    step = step if inside else 0.5 * (lo[l] + hi[l])
                    count[l] += abs(step - y[l]) > STEP_TOL * half[l]
                    y[l] = step
        for l in range(size):
            if usable[l]:
                _finish(y[l], l, a, e, nrm, alpha, fmin, fmax, w, kappa, half, count,
                        b0 + l, codes, forces, values, steps)
            elif codes[b0 + l] == K.INFEASIBLE:
                forces[b0 + l, :] = np.nan
                values[b0 + l] = np.nan
                steps[b0 + l] = 0


@njit(inline=True)
def _setup(record, l, kappa_rel, a, e, nrm, w, alpha, fmin, fmax, kappa, half, usable):
    """Lane l's data from a grasp's record: the particular solution a, the direction e of
    ker G, normals, weights, α, limits, κ̄, the half-width of the bracket and whether the
    lane can be decided here (w clearly in range(G), distinct contacts)."""
    rx, ry, rz = record[REFERENCE], record[REFERENCE + 1], record[REFERENCE + 2]
    fx, fy, fz = record[WRENCH], record[WRENCH + 1], record[WRENCH + 2]
    tx, ty, tz = record[WRENCH + 3], record[WRENCH + 4], record[WRENCH + 5]
    dx = record[POSITIONS] - record[POSITIONS + 3]
    dy = record[POSITIONS + 1] - record[POSITIONS + 4]
    dz = record[POSITIONS + 2] - record[POSITIONS + 5]
    qx = record[POSITIONS + 3] - rx
    qy = record[POSITIONS + 4] - ry
    qz = record[POSITIONS + 5] - rz
    # d × p₁ = b = q × f − τ (q = c₂ − r), p₁ = b × d / ‖d‖² + y e
    bx = qy * fz - qz * fy - tx
    by = qz * fx - qx * fz - ty
    bz = qx * fy - qy * fx - tz
    L2 = dx * dx + dy * dy + dz * dz
    L = np.sqrt(L2)
    size = L * (np.sqrt(tx * tx + ty * ty + tz * tz)
                + np.sqrt(qx * qx + qy * qy + qz * qz) * np.sqrt(fx * fx + fy * fy + fz * fz))
    usable[l] = L > 0.0 and abs(bx * dx + by * dy + bz * dz) <= RANGE_REL * size
    a[0, l] = (by * dz - bz * dy) / L2
    a[1, l] = (bz * dx - bx * dz) / L2
    a[2, l] = (bx * dy - by * dx) / L2
    a[3, l] = -fx - a[0, l]
    a[4, l] = -fy - a[1, l]
    a[5, l] = -fz - a[2, l]
    e[0, l], e[1, l], e[2, l] = dx / L, dy / L, dz / L
    for k in range(6):
        nrm[k, l] = record[NORMALS + k]
        w[k, l] = record[WEIGHTS + k]
    for i in range(2):
        alpha[i, l] = friction_alpha(record[MU + i])
        fmin[i, l] = record[FMIN + i]
        fmax[i, l] = record[FMAX + i]
    kappa[l] = kappa_rel * min(fmin[0, l], fmin[1, l])
    half[l] = np.sqrt(a[0, l] ** 2 + a[1, l] ** 2 + a[2, l] ** 2) + fmax[0, l]


@njit(inline=True)
def _finish(y, l, a, e, nrm, alpha, fmin, fmax, w, kappa, half, count, k, codes, forces,
            values, steps):
    """A last Newton step of lane l, the convergence test and Proposition 2: OPTIMAL with
    the forces, V_0 and the steps into row k, or UNDECIDED."""
    _, g, H = _cost(y, l, a, e, nrm, alpha, fmin, fmax, w, kappa)
    step = g / H
    y -= step
    top, _ = _max_sigma(y, l, a, e, nrm, alpha, fmin, fmax)
    if not (abs(step) <= STEP_TOL * half[l] and top < -kappa[l]):
        return
    V, _, _ = _cost(y, l, a, e, nrm, alpha, fmin, fmax, w, kappa)
    codes[k] = K.OPTIMAL
    values[k] = V
    steps[k] = count[l] + 1
    for c in range(3):
        forces[k, c] = a[c, l] + y * e[c, l]
        forces[k, 3 + c] = a[3 + c, l] - y * e[c, l]


@njit
def solve_two_hard(records, models, kappa_rel, eps, m_factor, max_reductions, max_iter,
                   safety, grid_steps, box_floor, threshold_rel, gap_rel):
    """:func:`.batch_kernels.solve_all` for two hard contacts: :func:`two_hard`, then the
    general loop on the lanes it left (same arguments and returns)."""
    N = records.shape[0]
    codes = np.empty(N, dtype=np.int64)
    forces = np.empty((N, 6))
    values = np.empty(N)
    steps = np.empty(N, dtype=np.int64)
    two_hard(records, kappa_rel, codes, forces, values, steps)
    u = np.zeros(6)
    scr = K.make_scratch()
    work = K.make_work(2, 6)
    for k in range(N):
        if codes[k] == UNDECIDED:
            codes[k], values[k], steps[k] = B.solve_one(
                records[k], models, kappa_rel, eps, m_factor, max_reductions, max_iter,
                safety, grid_steps, box_floor, threshold_rel, gap_rel, forces[k], u, scr,
                work)
    return codes, forces, values, steps
