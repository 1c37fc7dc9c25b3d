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
constrained problem at the new wrench (:func:`tracking_kernels.track_update`), so
∂V/∂y stays near zero along a moving optimum.

Each update is one compiled call, timed from Python (dispatch included), so the update
times are comparable with a backend's own Python API (e.g. OSQP's ``update`` + ``solve``).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import pandas as pd

from gfobench.problems import Grasp, equilibrium
from gfobench.problems._jit import bound
from gfobench.problems.contacts import HARD
from gfobench.problems.cost import KAPPA_REL

from ..frames import force_columns, force_rows
from . import kernels, tracking_kernels
from .solver import SETTINGS_EPS

LAWS = ("paper", "predictor")
#: the flags of a tracked sample (:class:`Tracking`)
SAMPLE_STATUSES = ("feasible", "lagging", "infeasible", "failed", "timeout")
#: relative deviation of a time step from the first one that still counts as even
SPACING_RTOL = 1e-6
_LAW_CODES = {"paper": tracking_kernels.PAPER, "predictor": tracking_kernels.PREDICTOR}
#: the dtype :meth:`Tracker.update` accepts (float64 of native byte order; compared by
#: identity first, the common case, then by value: an unpickled array has its own object)
_FLOAT64 = np.dtype(np.float64)
#: the strides of a contiguous (6,) float64 array (the general state's entry reads no other)
_CONTIGUOUS = (8,)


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
    margin : (T,) min_ij −σ_ij of the tracked forces at every sample [N] (> 0: they hold
        the load inside every constraint).
    status : (T,) per sample: ``feasible`` (margin > 0), else what a ``barrier:newton``
        solve of that sample's load says: ``infeasible`` (no forces hold it),
        ``lagging`` (the load is feasible, the tracked forces are not there yet),
        ``failed`` or ``timeout`` (:data:`SAMPLE_STATUSES`).
    """

    times: np.ndarray
    forces: np.ndarray
    update_time_s: np.ndarray
    grad_norm: np.ndarray
    zeta: np.ndarray | None
    margin: np.ndarray | None = None
    status: np.ndarray | None = None

    @property
    def infeasible(self) -> np.ndarray:
        """(T,) bool: the samples whose load no forces can hold."""
        return np.asarray(self.status) == "infeasible"

    def to_frame(self, grasp: Grasp | None = None) -> pd.DataFrame:
        """One row per sample: ``time_s``, ``update_time_s``, ``grad_norm`` [N⁻³],
        ``zeta_per_s`` (NaN for the predictor), ``margin_N``, ``status`` and one column
        per component of t, labelled with its unit after the tracked ``grasp`` (else
        ``t<k>``; :mod:`gfobench.solvers.frames`). :meth:`from_frame` inverts it."""
        T = len(self.times)
        frame = pd.DataFrame({
            "time_s": self.times, "update_time_s": self.update_time_s,
            "grad_norm": self.grad_norm,
            "zeta_per_s": np.full(T, np.nan) if self.zeta is None else self.zeta,
            "margin_N": np.full(T, np.nan) if self.margin is None else self.margin,
            "status": [""] * T if self.status is None else np.asarray(self.status, str),
        })
        forces = pd.DataFrame(self.forces, columns=force_columns(grasp, self.forces.shape[1]))
        return pd.concat([frame, forces], axis=1)

    @classmethod
    def from_frame(cls, frame: pd.DataFrame) -> Tracking:
        """The :class:`Tracking` of :meth:`to_frame`'s output."""
        zeta = frame["zeta_per_s"].to_numpy(dtype=float)
        margin = frame["margin_N"].to_numpy(dtype=float)
        status = frame["status"].to_numpy(dtype="<U10")
        return cls(times=frame["time_s"].to_numpy(dtype=float), forces=force_rows(frame),
                   update_time_s=frame["update_time_s"].to_numpy(dtype=float),
                   grad_norm=frame["grad_norm"].to_numpy(dtype=float),
                   zeta=None if np.isnan(zeta).all() else zeta,
                   margin=None if np.isnan(margin).all() else margin,
                   status=None if not status.any() else status)


def track(grasp: Grasp, times, wrenches, law: str = "predictor", gain: float = 1.0,
          zeta_max: float | None = None, start: np.ndarray | None = None,
          kappa_rel: float = KAPPA_REL) -> Tracking:
    """Track the optimum of V_κ̄ along ``wrenches`` sampled at ``times``.

    Parameters
    ----------
    grasp : the grasp (its own wrench is ignored).
    times : (T,) sample times [s], evenly spaced (within a relative
        :data:`SPACING_RTOL`; unevenly spaced times are refused: both laws assume one
        Δt); dt = times[1] − times[0].
    wrenches : (T, 6) the external wrench at each sample [N, N·m], each in range(G).
    law : ``"predictor"`` or ``"paper"`` (module docstring).
    gain : λΔt > 0 (1: a full Newton step per sample).
    zeta_max : the clamp of the paper's ζ [1/s]; default 2/dt.
    start : (len(t),) the initial t; default the exact optimum at wrenches[0] (the
        minimizer of V_κ̄, which is argmin V_0 when Proposition 2 holds).
    kappa_rel : κ̄ / min fmin.

    The update at sample k uses w_k and w_{k−1} (w_{−1} = w_0). After the loop every
    sample is flagged (:attr:`Tracking.margin`, :attr:`Tracking.status`): the samples
    whose tracked forces leave a constraint are solved once each (distinct loads only)
    to tell an infeasible load from forces that lag behind.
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
    steps = np.diff(times)
    if len(times) > 2 and np.max(np.abs(steps - dt)) > SPACING_RTOL * dt:
        k = int(np.argmax(np.abs(steps - dt)))
        raise ValueError(f"times must be evenly spaced (both laws assume one Δt): step {k} "
                         f"is {steps[k]:.6g} s, the first {dt:.6g} s; resample the wrenches "
                         "or track each evenly spaced stretch on its own (start=)")
    if not gain > 0.0:
        raise ValueError(f"gain must be > 0, not {gain!r}")
    zeta_max = 2.0 / dt if zeta_max is None else float(zeta_max)
    if not zeta_max >= 0.0:
        raise ValueError(f"zeta_max must be ≥ 0, not {zeta_max!r}")
    _check_in_range(grasp, wrenches)

    tracker = Tracker(grasp, wrenches[0], law=law, gain=gain, zeta_dt_max=zeta_max * dt,
                      start=start, kappa_rel=kappa_rel)
    n_samples = len(times)
    forces = np.empty((n_samples, grasp.size))
    update_time = np.empty(n_samples)
    grad_norm = np.empty(n_samples)
    zeta = np.empty(n_samples)
    update = tracker.update
    clock = time.perf_counter
    for k in range(n_samples):
        current = wrenches[k]
        begin = clock()
        update(current)
        update_time[k] = clock() - begin
        forces[k] = tracker.t
        grad_norm[k] = tracker.grad_norm()
        zeta[k] = tracker.zeta_dt / dt
    margin, status = sample_flags(grasp, forces, wrenches)
    return Tracking(times=times, forces=forces, update_time_s=update_time, grad_norm=grad_norm,
                    zeta=zeta if law == "paper" else None, margin=margin, status=status)


class Tracker:
    """One tracking law on one grasp, for a control loop: ``t = tracker.update(w)`` once
    per wrench sample (module docstring; :func:`track` runs it along a whole sequence).

    The whole state (t, the previous wrench, the grasp's geometry and reduction, every
    scratch array) lives in two flat arrays made once here, and each update is one call
    of a compiled entry point bound once (:func:`gfobench.problems._jit.bound`) with
    three arguments: no allocation, no numba dispatch by type. The predictor on two hard
    contacts (the two-disk hand) takes a fixed-size path, chosen here by the grasp's
    structure: one float array of 98 numbers (t, the linear map w ↦ t_p(w) and the
    direction of ker G in closed form, the contacts' geometry, the scratch) and an entry
    of two arguments (:func:`tracking_kernels.two_hard_update`, compiled for a wrench of
    any stride; the general state stays the tested reference, ``tests/test_tracking.py``).
    The paper's law and every other grasp take the general state.

    Parameters
    ----------
    grasp : the grasp (its own wrench is ignored).
    wrench : (6,) the first wrench w_0 [N, N·m], in range(G); also the previous wrench of
        the first update.
    law : ``"predictor"`` or ``"paper"``;  gain : λΔt > 0.
    zeta_dt_max : the clamp of the paper's ζ times Δt (ζΔt ≤ zeta_dt_max; default 2).
    start : (len(t),) the initial t (projected onto the equilibrium set of w_0); default
        the minimizer of V_κ̄ at w_0.
    kappa_rel : κ̄ / min fmin.

    Attributes
    ----------
    t : (len(t),) the tracked forces, a view of the state that every update overwrites
        [N, N·m] (a control loop sends them on at once, so an update allocates nothing; a
        caller that keeps them copies them);  zeta_dt : the last update's clamped ζΔt (NaN
        for the predictor).
    """

    def __init__(self, grasp: Grasp, wrench, law: str = "predictor", gain: float = 1.0,
                 zeta_dt_max: float = 2.0, start: np.ndarray | None = None,
                 kappa_rel: float = KAPPA_REL):
        if law not in LAWS:
            raise ValueError(f"law must be one of {LAWS}, not {law!r}")
        w0 = np.array(wrench, dtype=float)
        if w0.shape != (6,):
            raise ValueError(f"wrench must have shape (6,), not {w0.shape}")
        g = grasp
        geo, GrT, wr, T, _, _ = kernels.prepare(g.with_wrench(w0).record, g.models)
        kappa = kappa_rel * float(np.min(g.fmin))
        if start is None:
            t, _ = kernels.start_point(geo, GrT, wr)
            status, _, _, _ = kernels.minimize_from(t, kappa, SETTINGS_EPS["default"], 200, geo,
                                              GrT, wr)
            if status != kernels.CONVERGED:
                raise ValueError(f"no optimum of V_κ̄ at the first wrench to start from "
                                 f"({status=})")
        else:
            t = np.array(start, dtype=float)
            if t.shape != (g.size,):
                raise ValueError(f"start must have shape ({g.size},), not {t.shape}")
            kernels.project(t, GrT, wr, np.empty(GrT.shape[1]))
        fixed = None
        if law == "predictor" and g.structure == (HARD, HARD):
            fixed = tracking_kernels.make_two_hard_state(float(gain), kappa, geo, GrT, T, t)
        if fixed is not None:
            self._F, self._I = fixed, None
            self.t = fixed[tracking_kernels.X_T:tracking_kernels.X_T + 6]
            # the entry of a strided wrench (numba's layout "A") reads every (6,) array
            self._update = bound(tracking_kernels.two_hard_update, fixed, np.repeat(w0, 2)[::2])
            self._grad_norm = bound(tracking_kernels.two_hard_gradient_norm, fixed)
        else:
            self._F, self._I = tracking_kernels.make_state(_LAW_CODES[law], float(gain),
                                                           float(zeta_dt_max), kappa, geo, GrT,
                                                           T, t)
            self.t = self._F[tracking_kernels.F_T:tracking_kernels.F_T + g.size]
            w_prev = int(self._I[tracking_kernels.I_W_PREV])
            self._F[w_prev:w_prev + 6] = w0
            self._update = bound(tracking_kernels.state_update, self._F, self._I, w0)
            self._grad_norm = bound(tracking_kernels.state_gradient_norm, self._F, self._I)
        self.zeta_dt = float("nan")

    def update(self, w: np.ndarray) -> np.ndarray:
        """Step the law to the new wrench ``w`` (6,) [N, N·m] and return :attr:`t` (the
        state's own array, overwritten by the next update: copy it to keep it).

        ``w`` is a float64 array (native byte order) of shape (6,), contiguous or strided
        (a row of a (T, 6) array, a column of a (6, T) one); anything else is refused
        (ValueError): the pre-bound entry reads the six numbers without a check of its
        own. The test is three attribute reads, the least that keeps the entry safe (its
        argument conversion would read a 2-d array into a 1-d structure)."""
        try:
            wrong = w.ndim != 1 or len(w) != 6 or (w.dtype is not _FLOAT64
                                                   and w.dtype != _FLOAT64)
        except (AttributeError, TypeError):  # not an array
            wrong = True
        if wrong:
            raise ValueError("w must be a float64 array of shape (6,)")
        if self._I is None:
            self._update(self._F, w)
        else:
            if w.strides != _CONTIGUOUS:
                w = np.ascontiguousarray(w)
            self.zeta_dt = self._update(self._F, self._I, w)
        return self.t

    def grad_norm(self) -> float:
        """‖∂V_κ̄/∂y‖ at :attr:`t` [N⁻³]."""
        if self._I is None:
            return self._grad_norm(self._F)
        return self._grad_norm(self._F, self._I)


def sample_flags(grasp: Grasp, forces: np.ndarray, wrenches: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Margin [N] and status (:data:`SAMPLE_STATUSES`) of tracked forces (T, len(t)) under
    wrenches (T, 6) (see :class:`Tracking`)."""
    from gfobench.problems.evaluate import constraint_values

    from .batch import solve_batch

    T, n = len(forces), grasp.n_contacts
    tiled = Grasp(name=grasp.name, positions=np.tile(grasp.positions, (T, 1)),
                  normals=np.tile(grasp.normals, (T, 1)), models=np.tile(grasp.models, T),
                  mu=np.tile(grasp.mu, T), fmin=np.tile(grasp.fmin, T),
                  fmax=np.tile(grasp.fmax, T), weights=np.tile(grasp.weights, (T, 1)),
                  torsion=np.tile(grasp.torsion, T))
    sigma = constraint_values(tiled, np.ravel(forces)).reshape(T, 3 * n)
    margin = -np.nanmax(sigma, axis=1)
    status = np.full(T, "feasible", dtype="<U10")
    outside = ~(margin > 0.0)
    if outside.any():
        loads, inverse = np.unique(wrenches[outside], axis=0, return_inverse=True)
        verdicts = solve_batch(grasp.with_wrenches(loads)).status
        status[outside] = np.where(verdicts == "optimal", "lagging", verdicts)[inverse.ravel()]
    return margin, status


def _check_in_range(grasp: Grasp, wrenches: np.ndarray) -> None:
    """Refuse a wrench sample outside range(G): no equilibrium to track there."""
    G, scale = grasp.G, grasp.scale
    for w in np.unique(wrenches, axis=0):
        residual = equilibrium.reduce_equilibrium(G, w, scale)[4]
        if residual > equilibrium.RANGE_TOL:
            raise ValueError(f"wrench {w.tolist()} is outside range(G) (scaled residual "
                             f"{residual:.3g}): no equilibrium to track")
