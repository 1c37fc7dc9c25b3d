"""The registry of solver ids: ``formulation:backend`` → the class implementing it.

Adding a solver on an installed backend is one module (a :class:`~gfobench.solvers.base.
Solver` subclass declaring its facts) and one line here. Modules are imported on first
use, so a missing backend only affects its own ids; every class is checked when it is
first imported (:func:`check_class`: a known formulation, its backend among its declared
ones, a row of the accuracy table for it), so a faulty declaration is one clear error, not
a failure in the middle of a run.

Solvers from outside the repository register through the entry-point group
:data:`ENTRY_POINT_GROUP` (``gfobench.solvers``): each entry point is named by the solver id
and points at its class (``"margin:mybackend" = "mypackage.solvers:MyMargin"``), and is
loaded when this module is imported. :func:`register` does the same from Python.

Test-only solvers: ``GFOBENCH_EXTRA_SOLVERS="module:Class,..."`` (importable module paths)
registers each class under its own id ``formulation:backend`` when this module is imported.
"""

from __future__ import annotations

import importlib
import os
from importlib import metadata
from typing import Any

from . import backend_settings
from .base import Backend, Solver
from .formulations import FORMULATIONS
from .options import OptionError, expand

#: id → (module in gfobench.solvers, class name, fixed constructor options)
REGISTRY: dict[str, tuple[str, str, dict]] = {
    "barrier:newton": ("newton.solver", "BarrierNewton", {}),
    "barrier:newton-phase1": ("newton", "BarrierNewtonPhase1", {}),
    "barrier:clarabel": ("cvxpy_socp", "CvxpyBarrier", {"backend": "clarabel"}),
    "barrier:ecos": ("cvxpy_socp", "CvxpyBarrier", {"backend": "ecos"}),
    "barrier:scs": ("cvxpy_socp", "CvxpyBarrier", {"backend": "scs"}),
    "margin:clarabel": ("cvxpy_socp", "CvxpyMargin", {"backend": "clarabel"}),
    "margin:ecos": ("cvxpy_socp", "CvxpyMargin", {"backend": "ecos"}),
    "margin:scs": ("cvxpy_socp", "CvxpyMargin", {"backend": "scs"}),
    "barrier:clarabel-direct": ("clarabel_direct", "ClarabelBarrier", {}),
    "margin:clarabel-direct": ("clarabel_direct", "ClarabelMargin", {}),
    "margin:scs-direct": ("scs_direct", "ScsMargin", {}),
    "barrier:ipopt": ("ipopt", "IpoptBarrier", {}),
    "margin:ipopt": ("ipopt", "IpoptMargin", {}),
    "pyramid-lp:highs": ("pyramid_lp", "PyramidLP", {"backend": "highs"}),
    "pyramid-lp:clarabel": ("pyramid_lp", "PyramidLP", {"backend": "clarabel"}),
    **{
        f"pyramid-qp:{name}": ("pyramid_qp", "PyramidQP", {"backend": name})
        for name in ("osqp", "proxqp", "piqp", "daqp", "quadprog", "clarabel", "highs")
    },
    **{
        f"{formulation}:{backend}": ("cvxpy_objectives", cls, {"backend": backend})
        for formulation, cls in (("minmax-normal", "CvxpyMinmaxNormal"),
                                 ("minmax-force", "CvxpyMinmaxForce"),
                                 ("total-normal", "CvxpyTotalNormal"),
                                 ("min-norm", "CvxpyMinNorm"))
        for backend in ("clarabel", "ecos", "scs")
    },
    "minmax-normal:clarabel-direct": ("clarabel_objectives", "ClarabelMinmaxNormal", {}),
    "minmax-force:clarabel-direct": ("clarabel_objectives", "ClarabelMinmaxForce", {}),
    "total-normal:clarabel-direct": ("clarabel_objectives", "ClarabelTotalNormal", {}),
    "min-norm:clarabel-direct": ("clarabel_objectives", "ClarabelMinNorm", {}),
    "pyramid-normal:highs": ("pyramid_normal", "PyramidNormal", {}),
    **{
        f"{formulation}:{backend}": ("cvxpy_lmi", cls, {"backend": backend})
        for formulation, cls in (("lmi-margin", "CvxpyLmiMargin"),
                                 ("lmi-logdet", "CvxpyLmiLogdet"))
        for backend in ("clarabel", "scs")
    },
}

#: the entry-point group through which installed packages register solvers
ENTRY_POINT_GROUP = "gfobench.solvers"
#: the environment variable naming test-only solver classes (see the module docstring)
EXTRA_SOLVERS_ENV = "GFOBENCH_EXTRA_SOLVERS"
#: id → class of the solvers registered from outside this module
EXTRA: dict[str, type[Solver]] = {}
#: id → why, of the entry points that could not be registered
BROKEN: dict[str, str] = {}


class UnknownSolver(LookupError):
    """An id that is not registered, or whose backend is not installed."""


class RegistrationError(ValueError):
    """A solver class whose declared facts the suite cannot use (one line)."""


def check_class(solver_id: str, cls: type, fixed: dict) -> None:
    """Refuse (RegistrationError) a class that cannot stand behind ``solver_id``: not a
    :class:`Solver`, an unknown formulation, an id other than ``formulation:backend``, a
    backend it does not declare, or an accuracy row the accuracy table lacks."""
    def fault(why: str) -> RegistrationError:
        return RegistrationError(f"solver {solver_id!r} ({cls.__module__}.{cls.__name__}): "
                                 f"{why}")

    if not (isinstance(cls, type) and issubclass(cls, Solver)):
        raise fault("not a subclass of gfobench.solvers.base.Solver")
    name = getattr(cls, "formulation", None)
    if name not in FORMULATIONS:
        raise fault(f"formulation {name!r} is not one of {', '.join(FORMULATIONS)}")
    backend = str(fixed.get("backend", getattr(cls, "backend", None)))
    if solver_id != f"{name}:{backend}":
        raise fault(f"the id must be formulation:backend, here {name}:{backend}")
    if not isinstance(cls.backends.get(backend), Backend):
        raise fault(f"backend {backend!r} is not among its declared backends "
                    f"({', '.join(cls.backends) or 'none'})")
    accuracy = cls.backends[backend].accuracy
    if accuracy is not None and accuracy not in backend_settings.TOLERANCES:
        raise fault(f"backend {backend!r} names accuracy row {accuracy!r}, which "
                    "gfobench.solvers.backend_settings.TOLERANCES lacks (add the row there)")


def register(cls: type[Solver], **fixed: Any) -> str:
    """Register ``cls`` under its id ``formulation:backend`` (``fixed``: constructor
    options every instance gets, e.g. ``backend``); returns the id."""
    solver_id = f"{cls.formulation}:{fixed.get('backend', getattr(cls, 'backend', None))}"
    check_class(solver_id, cls, fixed)
    EXTRA[solver_id] = cls
    REGISTRY[solver_id] = (cls.__module__, cls.__name__, dict(fixed))
    return solver_id


def register_extra(spec: str) -> None:
    """Register ``module:Class,...`` under each class's own id."""
    for item in filter(None, (part.strip() for part in spec.split(","))):
        module, _, name = item.partition(":")
        register(getattr(importlib.import_module(module), name))


def register_entry_points() -> None:
    """Register the class of every entry point of :data:`ENTRY_POINT_GROUP`; its name
    must be the id the class declares. An entry point that does not load or is refused
    is kept in :data:`BROKEN` (its id → why), so that it fails alone, with that reason,
    and every other solver still works."""
    for entry in metadata.entry_points(group=ENTRY_POINT_GROUP):
        try:
            cls = entry.load()
            solver_id = f"{cls.formulation}:{getattr(cls, 'backend', None)}"
            if solver_id != entry.name:
                raise RegistrationError(f"entry point {entry.name!r} of {ENTRY_POINT_GROUP} "
                                        f"({entry.value}) names a class whose id is "
                                        f"{solver_id!r}")
            register(cls)
        except Exception as error:  # a faulty plug-in must not stop the others
            BROKEN[entry.name] = f"{type(error).__name__}: {error}"


register_entry_points()
register_extra(os.environ.get(EXTRA_SOLVERS_ENV, ""))


def base_id(spec: str) -> str:
    """The id of a solver spec (``ID`` or ``ID[name=value,...]``)."""
    return spec.partition("[")[0].strip()


def solver_class(solver_id: str) -> type[Solver]:
    """The class behind ``solver_id`` (a spec's id part; imports and checks its module)."""
    solver_id = base_id(solver_id)
    if solver_id in BROKEN and solver_id not in REGISTRY:
        raise UnknownSolver(f"solver {solver_id!r} (a plug-in of {ENTRY_POINT_GROUP}) "
                            f"cannot be registered: {BROKEN[solver_id]}")
    if solver_id not in REGISTRY:
        raise UnknownSolver(
            f"unknown solver {solver_id!r}; available: {', '.join(available())}"
        )
    if solver_id in EXTRA:
        return EXTRA[solver_id]
    module, name, fixed = REGISTRY[solver_id]
    cls = getattr(importlib.import_module(f"gfobench.solvers.{module}"), name)
    check_class(solver_id, cls, fixed)
    return cls


def get(spec: str, **options: Any) -> Solver:
    """A solver instance for ``spec`` — an id, or ``ID[name=value,...]`` — with its
    options and ``options`` (recorded in every result). OptionError (one line listing the
    valid options) for an unknown or ill-typed option; UnknownSolver for an unknown id."""
    combinations = expand(spec)
    if len(combinations) != 1:
        raise OptionError(f"{spec!r} names {len(combinations)} solvers; get takes one")
    solver_id, texts = combinations[0]
    twice = sorted(set(texts) & set(options))
    if twice:
        raise OptionError(f"{solver_id}: option {twice[0]!r} given in the spec and as an "
                          "argument")
    cls = solver_class(solver_id)
    fixed = REGISTRY[solver_id][2]
    solver = cls(**fixed, **texts, **options)
    if cls.backend_version(**fixed) is None:
        raise UnknownSolver(
            f"solver {solver_id!r} is not installed; available: {', '.join(available())}"
        )
    return solver


def version(spec: str) -> str | None:
    """The backend version of ``spec``'s solver, or None when it is not installed."""
    solver_id = base_id(spec)
    return solver_class(solver_id).backend_version(**REGISTRY[solver_id][2])


def facts(spec: str) -> Backend:
    """The declared facts of ``spec``'s backend (imports its module)."""
    solver_id = base_id(spec)
    cls = solver_class(solver_id)
    return cls.backends[str(REGISTRY[solver_id][2].get("backend", getattr(cls, "backend", None)))]


def installed(solver_id: str) -> bool:
    """Whether ``solver_id``'s module imports and its backend is present."""
    try:
        version_string = version(solver_id)
    except ImportError:
        return False
    return version_string is not None


def available() -> list[str]:
    """Every registered id whose backend is installed, in registry order."""
    return [solver_id for solver_id in REGISTRY if installed(solver_id)]


def importable() -> list[str]:
    """Every registered id whose module imports (installed or not), in registry order."""
    ids = []
    for solver_id in REGISTRY:
        try:
            solver_class(solver_id)
        except ImportError:
            continue
        ids.append(solver_id)
    return ids


def packages() -> list[str]:
    """The distributions whose versions a run records for the registered solvers."""
    found = (facts(s).package for s in importable())
    return list(dict.fromkeys(p for p in found if p is not None))
