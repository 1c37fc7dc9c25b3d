"""Tracking the optimum along a moving wrench (paper §5, eqs. 15–16).

Two discrete-time laws step the internal forces y (t = t_p(w) + A y, A an orthonormal basis
of ker G, t_p(w) the least-norm particular solution) once per wrench sample, on the
paper's cost V_κ̄ (κ̄ = κ_rel · min fmin, as in the paper's experiment; V_κ̄ is finite
everywhere, so a fixed-step law never leaves its domain, and it equals V_0 where every
σ < −κ̄). ``gain`` is λΔt (1 = a full Newton step). With Δw = w_k − w_{k−1}:

``paper`` — eq. (15) with erratum 2 (ẏ = −ζ H⁻¹ ∂V/∂y) and ζ of eq. (16): t is first
carried to the new equilibrium set with y fixed (t += Δt_p, Δt_p = t_p(w_k) − t_p(w_{k−1})),
then ``t += ζΔt · Δt_N`` with Δt_N the Newton step there and
``ζΔt = gain + (∂V/∂wᵀ Δw) / (∂V/∂yᵀ H⁻¹ ∂V/∂y)`` (ẇΔt ≈ Δw, every derivative at the
carried point). The denominator vanishes at the optimum, so ζ → +∞ while the optimal cost
rises (an onset) and ζ → −∞ while it falls (a release; the law then climbs uphill):
erratum 3 clamps ζ to [0, ζ_max]. The default ζ_max = 2/Δt (ζΔt ≤ 2: the largest multiple
of a Newton step that does not increase V's quadratic model).

``predictor`` — the corrected law ẏ = −H⁻¹(λ ∂V/∂y + ∂²V/∂y∂w · ẇ), forward Euler over one
sample: with H and g at the current t, ``Δt = Δt_p + A Δy``,
``Δy = −H⁻¹(gain · ∂V/∂y + ∂²V/∂y∂w Δw)``. It is one Newton step of the equality-
constrained problem at the new wrench (:func:`_tracking_kernels.track_update`), so
∂V/∂y stays near zero along a moving optimum.

Each update is one compiled call, timed from Python (dispatch included), so the update
times are comparable with a backend's own Python API (e.g. OSQP's ``update`` + ``solve``).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from gfobench.problems import Grasp
from gfobench.problems import equilibrium as eq
from gfobench.problems.cost import KAPPA_REL

from . import _newton_kernels as K
from . import _tracking_kernels as TK
from .newton import PROFILE_EPS

LAWS = ("paper", "predictor")
_LAW_CODES = {"paper": TK.PAPER, "predictor": TK.PREDICTOR}


@dataclass(frozen=True)
class Tracking:
    """The tracked forces along a wrench sequence.

    Attributes
    ----------
    times : (T,) [s].
    forces : (T, len(t)) the tracked t after the update at every sample [N, N·m].
    update_time_s : (T,) wall time of each update [s].
    grad_norm : (T,) ‖∂V_κ̄/∂y‖ after each update [N⁻³].
    zeta : (T,) the clamped ζ of the paper's law [1/s] (None for the predictor).
    """

    times: np.ndarray
    forces: np.ndarray
    update_time_s: np.ndarray
    grad_norm: np.ndarray
    zeta: np.ndarray | None


def track(grasp: Grasp, times, wrenches, law: str = "predictor", gain: float = 1.0,
          zeta_max: float | None = None, start: np.ndarray | None = None,
          kappa_rel: float = KAPPA_REL) -> Tracking:
    """Track the optimum of V_κ̄ along ``wrenches`` sampled at ``times``.

    Parameters
    ----------
    grasp : the grasp (its own wrench is ignored).
    times : (T,) sample times [s], evenly spaced; dt = times[1] − times[0].
    wrenches : (T, 6) the external wrench at each sample [N, N·m], each in range(G).
    law : ``"predictor"`` or ``"paper"`` (module docstring).
    gain : λΔt > 0 (1: a full Newton step per sample).
    zeta_max : the clamp of the paper's ζ [1/s]; default 2/dt.
    start : (len(t),) the initial t; default the exact optimum at wrenches[0] (the
        minimizer of V_κ̄, which is argmin V_0 when Proposition 2 holds).
    kappa_rel : κ̄ / min fmin.

    The update at sample k uses w_k and w_{k−1} (w_{−1} = w_0).
    """
    if law not in LAWS:
        raise ValueError(f"law must be one of {LAWS}, not {law!r}")
    times = np.asarray(times, dtype=float)
    wrenches = np.asarray(wrenches, dtype=float)
    if times.ndim != 1 or wrenches.shape != (len(times), 6) or len(times) == 0:
        raise ValueError(f"times must be (T,) and wrenches (T, 6), T ≥ 1; got "
                         f"{times.shape} and {wrenches.shape}")
    if not (np.all(np.isfinite(times)) and np.all(np.isfinite(wrenches))):
        raise ValueError("times and wrenches must be finite")
    dt = float(times[1] - times[0]) if len(times) > 1 else 1.0
    if not dt > 0.0 or (len(times) > 1 and np.any(np.diff(times) <= 0.0)):
        raise ValueError("times must increase")
    if not gain > 0.0:
        raise ValueError(f"gain must be > 0, not {gain!r}")
    zeta_max = 2.0 / dt if zeta_max is None else float(zeta_max)
    if not zeta_max >= 0.0:
        raise ValueError(f"zeta_max must be ≥ 0, not {zeta_max!r}")
    _check_in_range(grasp, wrenches)

    g = grasp
    geo, GrT, wr, T, _, _ = K.prepare(g.with_wrench(wrenches[0]).record, g.models)
    kappa = kappa_rel * float(np.min(g.fmin))
    if start is None:
        t, _ = K.start_point(geo, GrT, wr)
        status, _, _, _ = K.minimize_from(t, kappa, PROFILE_EPS["default"], 200, geo, GrT, wr)
        if status != K.CONVERGED:
            raise ValueError(f"no optimum of V_κ̄ at wrenches[0] to start from ({status=})")
    else:
        t = np.array(start, dtype=float)
        if t.shape != (g.size,):
            raise ValueError(f"start must have shape ({g.size},), not {t.shape}")
        K.project(t, GrT, wr, np.empty(GrT.shape[1]))

    n_samples = len(times)
    forces = np.empty((n_samples, len(t)))
    update_time = np.empty(n_samples)
    grad_norm = np.empty(n_samples)
    zeta = np.empty(n_samples)
    scr = K.make_scratch()
    work = K.make_work(g.n_contacts, len(t))
    code = _LAW_CODES[law]
    zeta_dt_max = zeta_max * dt
    clock = time.perf_counter
    previous = wrenches[0]
    for k in range(n_samples):
        current = wrenches[k]
        begin = clock()
        zeta_dt = TK.track_update(code, t, previous, current, gain, zeta_dt_max, kappa, geo,
                                  GrT, T, scr, work)
        update_time[k] = clock() - begin
        forces[k] = t
        grad_norm[k] = TK.reduced_gradient_norm(t, kappa, geo, GrT, scr, work)
        zeta[k] = zeta_dt / dt
        previous = current
    return Tracking(times=times, forces=forces, update_time_s=update_time, grad_norm=grad_norm,
                    zeta=zeta if law == "paper" else None)


def _check_in_range(grasp: Grasp, wrenches: np.ndarray) -> None:
    """Refuse a wrench sample outside range(G): no equilibrium to track there."""
    G, scale = grasp.G, grasp.scale
    for w in np.unique(wrenches, axis=0):
        residual = eq.reduce_equilibrium(G, w, scale)[4]
        if residual > eq.RANGE_TOL:
            raise ValueError(f"wrench {w.tolist()} is outside range(G) (scaled residual "
                             f"{residual:.3g}): no equilibrium to track")
