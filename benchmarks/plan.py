"""Work units and the plan of a run.

A :class:`Unit` is one line of a run's journal (``docs/runs.md``): a ``solve`` unit (one
instance, solver and settings: ``repeats`` cold solves, then as many warm-started ones), a
``truth`` unit (one ``margin:clarabel`` solve at ``default``), a ``reference`` unit (the
certified reference of one instance × formulation, :mod:`gfobench.benchmarks.references`;
its ``solver`` field holds the formulation) or a ``tracking`` unit (one profile × sample
time × law). :func:`plan` turns a suite and the command line's narrowing
into units; :mod:`gfobench.benchmarks.worker` runs them and
:mod:`gfobench.benchmarks.runner` places the workers.
"""

from __future__ import annotations

import fnmatch
import functools
import json
from collections.abc import Sequence
from dataclasses import dataclass, field

from gfobench.problems import Grasp, instances

from . import datasets, suites
from .datasets import USER_FAMILY, UserInstance
from .store import json_safe

#: the two-disk hand: tracking units run on it
TRACKING_INSTANCE = "twodisk-rest"
#: the ground-truth solver and its settings (docs/model.md, "Ground truth")
TRUTH_SOLVER = "margin:clarabel"
TRUTH_SETTINGS = "default"
#: the ``family`` column of a built-in or published instance (and its load-ratio members)
BUILTIN_FAMILY = "builtin"


class PlanError(ValueError):
    """Bad options: one line per fault in ``faults``."""

    def __init__(self, faults: list[str]):
        super().__init__("\n".join(faults))
        self.faults = faults


@dataclass(frozen=True)
class Unit:
    """One work unit.

    Attributes
    ----------
    key : the journal key (``docs/runs.md``); kind : ``solve``, ``truth``, ``reference`` or
        ``tracking``.
    instance : the instance's name (``twodisk-rest`` for tracking units). Workers build
        it themselves (a grasp that crossed a pipe would hold writeable arrays, a different
        numba specialization from the one warmed up, compiled inside the timed solve):
        from the name, or for a user instance from ``document``.
    file, document : a user instance's file and its ``gfobench.grasp/1`` document (SI);
        empty and None for every other instance.
    solver, settings, repeats, warm : what a solve or truth unit runs.
    profile, dt, law : what a tracking unit runs (dt in s).
    time_limit : per solve (tracking: for the whole unit) [s].
    meta : the row columns fixed by the plan (instance, family, sections, …).
    """

    key: str
    kind: str
    instance: str
    solver: str = ""
    settings: str = TRUTH_SETTINGS
    repeats: int = 1
    warm: bool = False
    profile: str = ""
    dt: float = 0.0
    law: str = ""
    time_limit: float = 10.0
    meta: dict = field(default_factory=dict)
    file: str = ""
    document: dict | None = None

    def schedule(self) -> list[tuple[int, bool]]:
        """(repeat, warm) of each solve, in order: the cold ones, then the warm ones."""
        cold = [(r, False) for r in range(self.repeats)]
        return cold + [(r, True) for r in range(self.repeats)] if self.warm else cold


def solve_key(instance: str, solver: str, settings: str) -> str:
    return f"solve|{instance}|{solver}|{settings}"


def truth_key(instance: str) -> str:
    return f"truth|{instance}"


def reference_key(instance: str, formulation: str) -> str:
    return f"reference|{instance}|{formulation}"


def tracking_key(profile: str, dt: float, law: str) -> str:
    return f"tracking|{profile}|{dt:g}|{law}"


@dataclass(frozen=True)
class Request:
    """What ``gfobench run`` was asked for (None: the suite's own choice)."""

    suite: str
    solvers: tuple[str, ...] | None = None
    instances: tuple[str, ...] | None = None
    family: str | None = None
    settings: tuple[str, ...] | None = None
    repeats: int | None = None
    time_limit: float | None = None
    dataset: str | None = None

    def options(self) -> dict:
        """The options a resumed run must repeat (``run.json`` ``options``)."""
        return {"suite": self.suite,
                "solvers": None if self.solvers is None else list(self.solvers),
                "instances": None if self.instances is None else list(self.instances),
                "family": self.family,
                "settings": None if self.settings is None else list(self.settings),
                "repeats": self.repeats, "time_limit_s": self.time_limit,
                "dataset": self.dataset}


@dataclass(frozen=True)
class Plan:
    """The units of a run, the (instance, solver) pairs not run, the solvers' versions,
    the user files it reads (:meth:`UserInstance.stamp` each)."""

    units: list[Unit]
    unsupported: list[tuple[str, str]]
    solvers: dict[str, str | None]
    time_limit: float
    notes: list[str]
    user_files: list[dict] = field(default_factory=list)


def resolve_solvers(specs: Sequence[str],
                    where: str = "--solvers") -> tuple[list[str], list[str]]:
    """The solvers ``specs`` name — ids, shell patterns of ids, either with options and
    grids (``ID[name=[v1,v2]]``, :mod:`gfobench.solvers.options`) — as canonical specs,
    one per installed id and option combination, in registry order; and the faults (each
    beginning with ``where``, the option that gave the specs)."""
    from gfobench.solvers import REGISTRY, available, get
    from gfobench.solvers.options import OptionError, expand
    from gfobench.solvers.registry import installed

    chosen: dict[str, list[str]] = {}
    faults = []
    for spec in specs:
        try:
            combinations = expand(spec, where)
        except OptionError as error:
            faults.append(str(error))
            continue
        pattern = combinations[0][0]
        matches = [s for s in REGISTRY if fnmatch.fnmatchcase(s, pattern)]
        found = [s for s in matches if installed(s)]
        if not matches:
            faults.append(f"{where}: {pattern!r}: no such solver; known: {', '.join(REGISTRY)}")
        elif not found:
            faults.append(f"{where}: {pattern!r}: not installed; installed: "
                          f"{', '.join(available())}")
        for solver_id in found:
            for _, options in combinations:
                try:
                    name = get(solver_id, **options).id
                except OptionError as error:
                    faults.append(f"{where}: {error}")
                    break
                if name not in chosen.setdefault(solver_id, []):
                    chosen[solver_id].append(name)
    return [name for s in REGISTRY for name in chosen.get(s, [])], faults


def _sections(suite: suites.Suite, wanted: list[str] | None,
              dataset: list[str]) -> list[tuple[suites.SuiteSection, list[str]]]:
    """The suite's sections with their instance names, after ``--instances`` (``wanted``,
    path specs resolved to names), and the ``--dataset`` section."""
    sections = [(section, suites.instance_names(section)) for section in suite.sections]
    if wanted is not None:
        wanted = list(dict.fromkeys(wanted))
        kept = [(section, [n for n in names if n in wanted]) for section, names in sections]
        held = {n for _, names in kept for n in names}
        extra = [n for n in wanted if n not in held]
        if extra:
            kept.append((suites.SuiteSection("agreement", tuple(extra)), extra))
        sections = kept
    if dataset:
        sections.append((suites.SuiteSection(suites.DATASET_SECTION, tuple(dataset)), dataset))
    return [(section, names) for section, names in sections if names]


def instance_meta(name: str, grasp: Grasp, user: bool = False) -> dict:
    """The row columns of an instance: hash, family, base, size, models, force scale,
    ratio, label (``user``: a user file's instance, family ``user``)."""
    from gfobench.problems import families, load_ratio

    if user:
        return {"instance": name, "instance_hash": grasp.content_hash,
                "family": USER_FAMILY, "base": name, "n_contacts": grasp.n_contacts,
                "models": ";".join(sorted(grasp.model_names)),
                "force_scale": grasp.force_scale, "ratio": None, "label": None,
                "label_source": None}
    member = load_ratio.member(name) if load_ratio.is_member_name(name) else None
    base = member.base if member else name
    return {
        "instance": name, "instance_hash": grasp.content_hash,
        "family": (families.parse_member_name(base)[0] if families.is_member_name(base)
                   else BUILTIN_FAMILY),
        "base": base, "n_contacts": grasp.n_contacts,
        "models": ";".join(sorted(grasp.model_names)), "force_scale": grasp.force_scale,
        "ratio": member.ratio if member else None,
        "label": member.label if member else None,
        "label_source": "construction" if member else None,
    }


def _build(names: Sequence[str], faults: list[str],
           users: dict[str, UserInstance]) -> dict[str, Grasp]:

    grasps = {}
    for name in names:
        if name in users:
            grasps[name] = users[name].grasp
            continue
        try:
            grasps[name] = instances.build(name)
        except (KeyError, ValueError) as error:
            message = error.args[0] if error.args else str(error)
            # the message names the instance (instances.build's)
            faults.append(f"--instances: {message}")
    return grasps


def run_families() -> list[str]:
    """The families ``--family`` keeps (the ``family`` column's values): ``builtin``,
    ``user``, then the random families."""
    from gfobench.problems.families import family_names

    return [BUILTIN_FAMILY, USER_FAMILY, *family_names()]


def _option_faults(request: Request) -> list[str]:
    from gfobench.solvers import SETTINGS

    faults = [f"--settings: {s!r}: must be one of {', '.join(SETTINGS)}"
              for s in request.settings or () if s not in SETTINGS]
    if request.repeats is not None and request.repeats < 1:
        faults.append(f"--repeats: must be ≥ 1 (got {request.repeats})")
    if request.time_limit is not None and not request.time_limit > 0:
        faults.append(f"--time-limit: must be > 0 s (got {request.time_limit})")
    families = run_families()
    if request.family is not None and request.family not in families:
        faults.append(f"--family: {request.family!r}: must be one of "
                      f"{', '.join(sorted(families))}")
    return faults


def _solve_work(sections, grasps: dict[str, Grasp], chosen: list[str] | None,
                solvers: dict, request: Request) -> tuple[dict[str, dict], list]:
    """Solve units as {key: instance, solver, settings, repeats, warm} (sections merged:
    the most repeats, warm if any section is) and the unsupported (instance, solver)."""
    work: dict[str, dict] = {}
    unsupported: list[tuple[str, str]] = []
    for section, names in sections:
        ids = chosen if chosen is not None else [
            s for s in (section.solvers or solvers) if s in solvers
            and (section.solvers or s.split(":")[0] in section.formulations)]
        for name in names:
            for solver_id in ids:
                if not solvers[solver_id].supports(grasps[name]):
                    if (name, solver_id) not in unsupported:
                        unsupported.append((name, solver_id))
                    continue
                for settings in request.settings or section.settings:
                    entry = work.setdefault(solve_key(name, solver_id, settings), {
                        "instance": name, "solver": solver_id, "settings": settings,
                        "repeats": 0, "warm": False})
                    entry["repeats"] = max(entry["repeats"], request.repeats or section.repeats)
                    entry["warm"] = entry["warm"] or section.warm
    return work, unsupported


def plan(suite: suites.Suite, request: Request, run_id: str) -> Plan:
    """The units of ``suite`` narrowed or widened by ``request`` (PlanError on bad options):
    tracking units first, then truth units, then solve units, largest instances first."""
    from gfobench.solvers import available, get
    from gfobench.solvers.registry import installed, version

    faults = _option_faults(request)
    chosen = None
    if request.solvers is not None:
        chosen, solver_faults = resolve_solvers(request.solvers)
        faults += solver_faults
    wanted, given, in_dataset, file_faults = datasets.resolve(request.instances or (),
                                                              request.dataset)
    faults += file_faults
    users = {u.name: u for u in [*given, *in_dataset]}
    sections = _sections(suite, None if request.instances is None else wanted,
                         [u.name for u in in_dataset])
    names = list(dict.fromkeys(n for _, ns in sections for n in ns))
    grasps = _build([*names, TRACKING_INSTANCE], faults, users)
    if not faults and not names and not suite.tracking:
        faults.append(f"--suite {suite.name}: nothing to run"
                      + (" (give --dataset DIR)" if not suite.sections else ""))
    if faults:
        raise PlanError(faults)
    time_limit = request.time_limit or suite.time_limit
    meta = {name: {"run_id": run_id, **instance_meta(name, grasps[name], name in users)}
            for name in names}
    if request.family is not None:
        sections = [(sec, [n for n in ns if meta[n]["family"] == request.family])
                    for sec, ns in sections]
    in_sections: dict[str, list[str]] = {}
    for section, ns in sections:
        for name in ns:
            if section.name not in in_sections.setdefault(name, []):
                in_sections[name].append(section.name)
    for name, joined in in_sections.items():
        meta[name]["sections"] = ";".join(joined)
    solvers = {s: get(s) for s in (chosen if chosen is not None else available())}
    work, unsupported = _solve_work(sections, grasps, chosen, solvers, request)
    units: list[Unit] = []
    if suite.tracking is not None and request.instances is None and request.family is None:
        tracking_meta = {"run_id": run_id,
                         **instance_meta(TRACKING_INSTANCE, grasps[TRACKING_INSTANCE])}
        units += [Unit(tracking_key(p, dt, law), "tracking", TRACKING_INSTANCE, profile=p, dt=dt,
                       law=law, time_limit=suite.tracking_time_limit, meta=tracking_meta)
                  for p in suite.tracking.load_profiles for dt in suite.tracking.dts
                  for law in suite.tracking.laws]
    notes: list[str] = []
    truth_names = [n for n in in_sections if meta[n]["label_source"] is None]
    if truth_names and not installed(TRUTH_SOLVER):
        notes.append(f"{TRUTH_SOLVER} is not installed: instances without a load ratio "
                     "have no ground truth")
    elif truth_names:
        limit = max(time_limit, suite.time_limit)
        units += [Unit(truth_key(n), "truth", n, TRUTH_SOLVER, TRUTH_SETTINGS,
                       time_limit=limit,
                       meta={**meta[n], **_solver_meta(TRUTH_SOLVER),
                             "settings": TRUTH_SETTINGS, "time_limit_s": limit},
                       **_source(users, n))
                  for n in truth_names]
    solves = [Unit(key, "solve", e["instance"], e["solver"], e["settings"],
                   e["repeats"], e["warm"], time_limit=time_limit,
                   meta={**meta[e["instance"]], **_solver_meta(e["solver"]),
                         "settings": e["settings"], "time_limit_s": time_limit},
                   **_source(users, e["instance"]))
              for key, e in work.items()]
    solves.sort(key=lambda u: -u.meta["n_contacts"])
    units += _reference_units(work, meta, max(time_limit, suite.time_limit), users)
    versions = {s: version(s) for s in _recorded_solvers(units + solves, solvers)}
    return Plan(units + solves, unsupported, versions, time_limit, notes,
                [users[n].stamp() for n in users])


def _recorded_solvers(units: list[Unit], solvers: dict) -> list[str]:
    """The solvers whose versions a run records (``run.json``'s ``solvers``): those its
    solve and truth units run, in the order of ``solvers``, then the installed methods of
    its reference units and ``barrier:newton`` for its tracking units — not every solver
    installed (a ``--dataset`` run of 22 solvers listed 43, and ``compare`` reported the
    others' versions as differences of environment)."""
    from gfobench.solvers.registry import installed

    from .references import METHODS

    ran = {u.solver for u in units if u.kind in ("solve", "truth")}
    used = dict.fromkeys(s for s in solvers if s in ran)
    for unit in units:
        if unit.kind == "truth":
            used.setdefault(unit.solver)
        elif unit.kind == "reference":
            used.update(dict.fromkeys(m for m in METHODS[unit.solver] if installed(m)))
        elif unit.kind == "tracking":
            used.setdefault("barrier:newton")
    return list(used)


def _source(users: dict[str, UserInstance], name: str) -> dict:
    """The ``file`` and ``document`` fields of a unit of instance ``name``."""
    user = users.get(name)
    return {} if user is None else {"file": user.file, "document": user.document}


def _reference_units(work: dict[str, dict], meta: dict[str, dict], limit: float,
                     users: dict[str, UserInstance]) -> list[Unit]:
    """One ``reference`` unit per instance × formulation solved in the run, its methods'
    solves at :data:`gfobench.benchmarks.references.SETTINGS` (each with ``limit``; a user
    instance's unit carries its document)."""
    from gfobench.solvers.registry import installed

    from .references import METHODS, SETTINGS

    pairs = dict.fromkeys((e["instance"], e["solver"].split(":", 1)[0]) for e in work.values())
    return [Unit(reference_key(name, formulation), "reference", name, formulation, SETTINGS,
                 time_limit=limit,
                 meta={**meta[name], "formulation": formulation}, **_source(users, name))
            for name, formulation in pairs
            if formulation in METHODS and any(installed(m) for m in METHODS[formulation])]



@functools.cache
def _solver_meta(spec: str) -> dict:
    """The row columns of a solver: its spec, formulation, backend and the options its
    spec gives (JSON, ``{}`` for none). Cached: callers copy it into their rows."""
    from gfobench.solvers import get

    solver = get(spec)
    return {"solver": spec, "formulation": solver.formulation, "backend": solver.backend,
            "options": json.dumps(json_safe(solver.given), sort_keys=False)}
