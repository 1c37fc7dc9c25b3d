"""The one interface every solver implements, the facts it declares, and its result.

A solver id is ``formulation:backend`` (docs/model.md). A solver module holds one class per family,
deriving from :class:`Solver`, declaring its facts (formulation, backends, options) as
class attributes and implementing :meth:`Solver._solve`; the registry
(:mod:`gfobench.solvers.registry`) maps ids to classes and checks the facts when it
registers one. Solvers never judge their own results: :func:`gfobench.problems.check.check`
does.
"""

from __future__ import annotations

import math
import time
import traceback
from dataclasses import dataclass, field
from typing import Any, ClassVar, Literal, get_args

import numpy as np

from gfobench.problems import Grasp
from gfobench.problems.check import Certificate

from . import backend_settings
from .formulations import FORMULATIONS, Formulation, formulation
from .options import Option, spec_text, validate

#: what a solve concludes (docs/model.md, "Statuses")
Status = Literal["optimal", "infeasible", "failed", "timeout"]
#: the accuracy settings (docs/model.md, "Accuracy settings")
Settings = Literal["low", "default", "high"]
STATUSES: tuple[Status, ...] = get_args(Status)
SETTINGS: tuple[Settings, ...] = get_args(Settings)
__all__ = ["FORMULATIONS", "SETTINGS", "STATUSES", "Backend", "Formulation", "Option",
           "Result", "Settings", "Solver", "Status"]


@dataclass(frozen=True)
class Backend:
    """What the suite needs to know of one backend a solver class runs on.

    Attributes
    ----------
    package : the distribution whose version a run records (None: nothing to record).
    accuracy : the backend's row of :data:`gfobench.solvers.backend_settings.TOLERANCES`, which
        maps the accuracy levels onto its options (None: the solver maps them itself).
    must_agree : whether its answers are held to the agreement tolerance (interior-point
        methods); the others' gaps are measured only.
    native : the backend's own options a caller may pass through, by their own names.
    """

    package: str | None
    accuracy: str | None
    must_agree: bool
    native: tuple[Option, ...] = ()


@dataclass(slots=True)
class Result:
    """One solve (slotted: a solve of a few µs builds one).

    Attributes
    ----------
    solver : the solver id; instance : the grasp's name.
    status : ``optimal`` (forces it holds feasible; for margin and pyramid-lp s* > 0),
        ``infeasible`` (it concludes none exists), ``failed`` or ``timeout``.
    forces : t (len(t),) [N, N·m] or None.
    objective : the formulation's objective (V_0, s*, ½‖t‖²) or None.
    iterations : the backend's iteration count, or None.
    setup_time_s : building the model [s]; solve_time_s : the solve alone [s] (the
        backend's own figure where it reports one).
    certificate : an infeasibility certificate, or None.
    info : raw status, options, messages. ``info["options"]`` is the solver's snapshot of
        its options, one dict shared by every result of that solver: read it, copy it to
        change it.
    """

    solver: str
    instance: str
    status: Status
    forces: np.ndarray | None = None
    objective: float | None = None
    iterations: int | None = None
    setup_time_s: float = 0.0
    solve_time_s: float = 0.0
    certificate: Certificate | None = None
    info: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.status not in STATUSES:
            raise ValueError(f"status must be one of {STATUSES}, not {self.status!r}")

    def to_dict(self, grasp: Grasp | None = None) -> dict:
        """The result as plain Python values (lists, floats, None), for JSON or a frame.

        ``forces`` is t as a list [N, N·m]; given the solve's ``grasp``, ``components``
        labels it (:meth:`Grasp.component_labels`: ``[label, unit]`` per entry) and
        ``contact_forces`` holds :meth:`Grasp.contact_forces`. :meth:`from_dict` inverts
        it (the two grasp-given keys are ignored there).
        """
        forces = None if self.forces is None else [float(v) for v in self.forces]
        out: dict[str, Any] = {
               "solver": self.solver, "instance": self.instance, "status": self.status,
               "forces": forces, "objective": self.objective, "iterations": self.iterations,
               "setup_time_s": self.setup_time_s, "solve_time_s": self.solve_time_s,
               "certificate": None if self.certificate is None else self.certificate.to_dict(),
               "info": {k: v.tolist() if isinstance(v, np.ndarray) else v
                        for k, v in self.info.items()}}
        if grasp is not None:
            out["components"] = [list(label) for label in grasp.component_labels()]
            out["contact_forces"] = (None if self.forces is None
                                     else grasp.contact_forces(self.forces))
        return out

    @classmethod
    def from_dict(cls, data: dict) -> Result:
        """The :class:`Result` of :meth:`to_dict`'s output."""
        forces = data.get("forces")
        certificate = data.get("certificate")
        return cls(data["solver"], data["instance"], data["status"],
                   forces=None if forces is None else np.asarray(forces, dtype=float),
                   objective=data.get("objective"), iterations=data.get("iterations"),
                   setup_time_s=data.get("setup_time_s", 0.0),
                   solve_time_s=data.get("solve_time_s", 0.0),
                   certificate=None if certificate is None else Certificate.from_dict(
                       certificate),
                   info=dict(data.get("info") or {}))


class Solver:
    """Base class: subclasses declare the class attributes and implement :meth:`_solve`.

    Class attributes
    ----------------
    formulation : a key of :data:`FORMULATIONS`.
    backend : the id's backend, for a class with one; a class with several takes it as
        the ``backend`` argument (the registry's fixed option).
    backends : backend name → :class:`Backend`, its facts.
    parameters : the options of the method itself (:class:`Option`); with the chosen
        backend's ``native`` options they are every option the class accepts.
    models : the contact models it supports.
    compiled : its solves run numba-compiled kernels, which the runner compiles (or loads
        from numba's disk cache) once before any worker starts (docs/runs.md).

    An instance holds ``options`` (every declared option with a value, defaults filled
    in), ``given`` (those the caller gave), ``base_id`` (``formulation:backend``) and
    ``id``, its spec: the base id, then ``[name=value,...]`` of the options given.
    """

    formulation: ClassVar[str]
    backend: str
    backends: ClassVar[dict[str, Backend]] = {}
    parameters: ClassVar[tuple[Option, ...]] = ()
    models: ClassVar[frozenset[str]] = frozenset({"hard", "soft", "frictionless"})
    compiled: ClassVar[bool] = False

    def __init__(self, backend: str | None = None, **options: Any) -> None:
        if backend is not None:
            self.backend = backend
        if getattr(self, "backend", None) not in self.backends:
            raise ValueError(f"backend must be one of {tuple(self.backends)}, "
                             f"not {getattr(self, 'backend', None)!r}")
        self.base_id = f"{self.formulation}:{self.backend}"
        declared = self.declared_options(self.backend)
        self.given = validate(self.base_id, declared, options,
                              self.reserved_options(self.backend))
        self.options = {name: o.default for name, o in declared.items()
                        if o.default is not None} | self.given
        self.id = spec_text(self.base_id, declared, self.given)
        #: ``info["options"]`` of every result: one snapshot, shared (not copied per solve)
        self.options_info = dict(self.options)

    @classmethod
    def declared_options(cls, backend: str) -> dict[str, Option]:
        """Every option the class takes on ``backend``, by name, in declared order."""
        return {o.name: o for o in (*cls.parameters, *cls.backends[backend].native)}

    @classmethod
    def reserved_options(cls, backend: str) -> dict[str, str]:
        """Backend options a caller cannot set, each with the reason: those the accuracy
        level and the time limit set."""
        accuracy = cls.backends[backend].accuracy
        if accuracy is None:
            return {}
        reserved = {name: "the accuracy level (--settings low, default or high) sets it"
                    for name in backend_settings.TOLERANCES.get(accuracy, {})}
        return reserved | {name: "the time limit (--time-limit) sets it"
                           for name in backend_settings.TIME_LIMIT_OPTIONS.get(accuracy, ())}

    @classmethod
    def formulation_record(cls) -> Formulation:
        """The :class:`Formulation` record of the class's formulation."""
        return formulation(cls.formulation)

    @property
    def facts(self) -> Backend:
        """The facts of this instance's backend."""
        return self.backends[self.backend]

    def native_options(self) -> dict[str, Any]:
        """The backend's own options given, by its names (to pass through)."""
        names = {o.name for o in self.facts.native}
        return {name: value for name, value in self.given.items() if name in names}

    @classmethod
    def backend_version(cls, **options: Any) -> str | None:
        """The backend's version string, or None when it is not installed (``options``
        are the registry's fixed options, e.g. ``backend``)."""
        return None

    def supports(self, grasp: Grasp) -> bool:
        """Whether every contact model of ``grasp`` is one this solver handles."""
        return grasp.model_names <= self.models

    def solve(
        self,
        grasp: Grasp,
        settings: Settings = "default",
        warm_start: Result | np.ndarray | None = None,
        time_limit: float | None = None,
    ) -> Result:
        """Solve ``grasp`` at the accuracy ``settings`` (``low``, ``default``, ``high``).

        ``warm_start`` is a previous result or forces t; ``time_limit`` is in seconds
        (finite and > 0, or None for none): a solve that reaches it stops with status
        ``timeout``. An exception inside the backend becomes a ``failed`` result with its
        message.
        """
        self.check_call(grasp, settings, time_limit)
        if isinstance(warm_start, Result):
            warm_start = warm_start.forces
        start = time.perf_counter()
        try:
            result = self._solve(grasp, settings, warm_start, time_limit)
        except Exception as error:  # a backend's crash is a failed result, not ours
            result = self.crashed(grasp, error, start)
        return self.stamped(result, settings)

    def check_call(self, grasp: Grasp, settings: str, time_limit: float | None) -> None:
        """Refuse (ValueError) an unknown ``settings``, a ``time_limit`` that is not a finite
        number of seconds > 0 or None, and a grasp with a contact model not supported."""
        if settings not in SETTINGS:
            raise ValueError(f"settings must be one of {SETTINGS}, not {settings!r}")
        if time_limit is not None and not (math.isfinite(time_limit) and time_limit > 0):
            raise ValueError(f"time_limit must be a finite number of seconds > 0, not "
                             f"{time_limit!r}")
        if not self.supports(grasp):
            raise ValueError(
                f"{self.id} does not support contact models {sorted(grasp.model_names)}"
            )

    def crashed(self, grasp: Grasp, error: Exception, start: float) -> Result:
        """The ``failed`` result of an exception inside the backend (its message and a
        short traceback in ``info``); ``start`` is the solve's ``time.perf_counter()``."""
        return Result(
            self.id,
            grasp.name,
            "failed",
            solve_time_s=time.perf_counter() - start,
            info={
                "message": f"{type(error).__name__}: {error}",
                "traceback": traceback.format_exc(limit=4),
            },
        )

    def stamped(self, result: Result, settings: str) -> Result:
        """``result`` with ``info["options"]`` (:attr:`options_info`) and
        ``info["settings"]`` where the solver did not set them."""
        info = result.info
        if "options" not in info:
            info["options"] = self.options_info
        if "settings" not in info:
            info["settings"] = settings
        return result

    def _solve(
        self,
        grasp: Grasp,
        settings: Settings,
        warm_start: np.ndarray | None,
        time_limit: float | None,
    ) -> Result:
        raise NotImplementedError
