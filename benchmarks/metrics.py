"""Metrics of a run: pure functions of its ``results`` (and ``forces``) DataFrames.

The columns are those of ``docs/runs.md``. A *verdict* is the first cold solve of a unit
(``repeat == 0`` and not ``warm``): rates, agreement and feasibility use one verdict per
instance × solver × settings, timings use every solve.

Definitions (``docs/report.md``)
-----------------------------------------------
- ``claim_correct``: the claim survives the checker — ``optimal`` with checker-passing
  forces; ``infeasible`` with a verified certificate or on an instance labelled
  ``infeasible``. Failed and timed-out solves make no claim (NA).
- ``success``: the verdict matches the ground truth (``optimal`` ↔ ``feasible``,
  ``infeasible`` ↔ ``infeasible``) and an ``optimal`` one passes the checker. NA on
  ``borderline`` and unlabelled instances (scored apart).
- Agreement: each verdict's objective against the certified reference of its instance ×
  formulation (:mod:`gfobench.benchmarks.references`, solved apart, never an answer under
  test); gaps are relative, |x − x_ref| / |x_ref| (margins: the denominator at least
  :func:`~gfobench.benchmarks.store.frames.margin_floor`, 1e-7 times the grasp's force
  scale, its largest fmax), judged at :data:`OBJECTIVE_TOL` of the settings, forces by
  max |f − f_ref| / ‖f_ref‖∞ (at least the same floor) on its square root; so the same
  grasp in other force units is judged the same; an objective better than the
  reference by more than the tolerance is ``infeasible-side``. The solvers of
  :func:`required_solvers` must pass.
- Time of a solver on a problem (instance × settings): the median over its solves; a
  problem it did not solve (no success, or for unlabelled instances no correct claim) is
  scored at the time limit (shifted geometric means) or as never solved (performance profiles).
- Rankings (:func:`ranking`): within each formulation, feasible and infeasible instances
  apart; shifted geometric mean exp(mean(log(t + sh))) − sh with the shift sh scaled to
  the group's times (:func:`time_shift`: the median of the fastest solver's time per
  problem), so that neither µs nor s solves make the shift meaningless.
"""

from __future__ import annotations

import functools

import numpy as np
import pandas as pd

from gfobench.solvers.formulations import FORMULATIONS

from .store.frames import margin_floor

#: the shift of shifted geometric means [s] of a group in which nothing was solved
TIME_SHIFT_S = 1e-3
#: formulations whose optimum is unique: compared by objective and forces
UNIQUE_OPTIMUM = tuple(f.name for f in FORMULATIONS.values() if f.unique_optimum)
#: formulations maximizing their objective: the best result has the greatest objective
MAXIMIZE = tuple(f.name for f in FORMULATIONS.values() if f.sense == "max")
#: the relative objective tolerance of agreement per accuracy level; forces agree on its
#: square root: a point whose objective is within ε of a strictly convex minimum is only
#: pinned to within about √ε (the minimum is flat to first order)
OBJECTIVE_TOL = {"low": 1e-3, "default": 1e-6, "high": 1e-9}
PROBLEM = ["instance", "settings"]


def objective_tol(settings: str) -> float:
    """The relative objective tolerance of agreement at ``settings`` (a settings name; the
    ``default`` one for any other settings name)."""
    return OBJECTIVE_TOL.get(str(settings), OBJECTIVE_TOL["default"])


def relative_gap(x: float, ref: float, formulation: str, force_scale) -> float:
    """|x − ref| / |ref|, the denominator at least :func:`margin_floor` of the grasp's
    ``force_scale`` [N] for the margin formulations, where a margin at or below it is
    borderline and a relative gap means nothing (V_0 and the pyramid QP's cost are > 0:
    purely relative)."""
    floor = margin_floor(force_scale) if formulation in MAXIMIZE else np.finfo(float).tiny
    return abs(x - ref) / max(abs(ref), floor)


def verdicts(results: pd.DataFrame) -> pd.DataFrame:
    """The first cold solve of every unit."""
    return results[(results["repeat"] == 0) & ~results["warm"].astype(bool)]


def scored(results: pd.DataFrame) -> pd.DataFrame:
    """``results`` with the boolean columns ``claim_correct`` and ``success`` (nullable)."""
    df = results.copy()
    status, label = df["status"], df["label"].fillna("")
    passed = df["check_passed"].fillna(False).astype(bool)
    verified = df["certificate_verified"].fillna(False).astype(bool)
    optimal, infeasible = status == "optimal", status == "infeasible"
    claim = pd.Series(pd.NA, index=df.index, dtype="boolean")
    claim[optimal] = passed[optimal]
    claim[infeasible] = (verified | (label == "infeasible"))[infeasible]
    success = pd.Series(pd.NA, index=df.index, dtype="boolean")
    known = label.isin(["feasible", "infeasible"])
    success[known] = ((optimal & passed & (label == "feasible"))
                      | (infeasible & (label == "infeasible")))[known]
    df["claim_correct"], df["success"] = claim, success
    return df


def rates(results: pd.DataFrame, by: tuple[str, ...] = ("solver",)) -> pd.DataFrame:
    """Per group: ``verdicts``, ``scored`` (labelled feasible/infeasible), ``success_rate``,
    ``claims``, ``correct_rate``, ``borderline``, ``failed``, ``timeout``."""
    df = scored(verdicts(results))
    g = df.groupby(list(by), sort=True)
    out = pd.DataFrame({
        "verdicts": g.size(),
        "scored": g["success"].count(),
        "successes": g["success"].sum(),
        "claims": g["claim_correct"].count(),
        "correct": g["claim_correct"].sum(),
        "borderline": g["label"].apply(lambda s: int((s == "borderline").sum())),
        "failed": g["status"].apply(lambda s: int((s == "failed").sum())),
        "timeout": g["status"].apply(lambda s: int((s == "timeout").sum())),
    })
    out["success_rate"] = out["successes"] / out["scored"].where(out["scored"] > 0)
    out["correct_rate"] = out["correct"] / out["claims"].where(out["claims"] > 0)
    columns = ["verdicts", "scored", "success_rate", "claims", "correct_rate", "borderline",
               "failed", "timeout"]
    return out[columns].reset_index()


#: the formulations whose solvers on interior-point backends (the classes' ``must_agree``
#: fact: Clarabel, through CVXPY or its own API, and Ipopt) must agree with the certified
#: reference; the others are measured and reported (docs/solvers.md, "Which solvers must
#: agree")
REQUIRED_FORMULATIONS = ("barrier", "margin", "minmax-normal", "minmax-force",
                         "total-normal", "min-norm", "lmi-logdet")
#: solvers exempt at a settings level: the conic barrier forms through Clarabel cannot reach
#: ``high`` in double precision (their measured gaps are in docs/solvers.md)
EXEMPT = {"high": ("barrier:clarabel", "barrier:clarabel-direct")}
#: the verdicts of :func:`agreement`
AGREEMENT_VERDICTS = ("pass", "off", "infeasible-side", "uncertain", "no reference",
                      "no answer")


@functools.cache
def required_solvers(settings: str) -> tuple[str, ...]:
    """The installed solver ids that must agree at ``settings``: those of
    :data:`REQUIRED_FORMULATIONS` whose backend the class declares ``must_agree``, less
    :data:`EXEMPT`'s."""
    from gfobench.solvers.registry import REGISTRY, facts, installed

    return tuple(s for s in REGISTRY
                 if s.split(":", 1)[0] in REQUIRED_FORMULATIONS and installed(s)
                 and facts(s).must_agree and s not in EXEMPT.get(settings, ()))


def is_required(solver: str, settings: str) -> bool:
    """Whether ``solver`` (a spec: its id, options aside) must agree at ``settings``."""
    return solver.split("[", 1)[0] in required_solvers(str(settings))


def _reference_forces(references: pd.DataFrame) -> dict[tuple[str, str], np.ndarray]:
    import json

    out = {}
    for row in references.itertuples(index=False):
        if isinstance(row.forces, str) and row.forces:
            out[(row.instance, row.formulation)] = np.array(
                [v for contact in json.loads(row.forces) for v in contact], dtype=float)
    return out


def agreement(results: pd.DataFrame, forces: pd.DataFrame,
              references: pd.DataFrame | None = None) -> pd.DataFrame:
    """Every verdict against the certified reference of its instance × formulation.

    Returns one row per formulation × instance × settings × solver with ``objective``,
    ``reference`` and ``reference_status`` (:mod:`gfobench.benchmarks.references`),
    ``objective_gap`` (:func:`relative_gap`), ``forces_gap`` (``barrier`` and
    ``pyramid-qp``: max |f − f_ref| / max(‖f_ref‖∞, :func:`margin_floor`)), ``tolerance``
    (:func:`objective_tol` of the settings), ``required`` (:func:`is_required`),
    ``verdict`` (:data:`AGREEMENT_VERDICTS`) and ``agrees`` (pass: true; off or
    infeasible-side: false; else NA). An optimal answer passes when its objective gap is
    ≤ tolerance and its forces gap ≤ √tolerance; it is ``infeasible-side`` when its
    objective is better than the reference's (below it for minimization, above for
    maximization) by more than the tolerance: it bent a constraint, and it is reported,
    never taken as the optimum. Only ``certified`` and ``agreed`` references judge.
    """
    from .references import USABLE

    keys = ["formulation", *PROBLEM]
    df = verdicts(results)[[*keys, "solver", "status", "objective", "check_passed",
                            "force_scale"]].copy()
    if references is None or references.empty:
        refs = pd.DataFrame(columns=["formulation", "instance", "reference",
                                     "reference_status"])
        ref_forces = {}
    else:
        refs = references[["formulation", "instance", "objective", "status"]].rename(
            columns={"objective": "reference", "status": "reference_status"})
        refs = refs.drop_duplicates(["formulation", "instance"])
        ref_forces = _reference_forces(references)
    out = df.merge(refs, on=["formulation", "instance"], how="left")
    vectors = {key: g.sort_values(["contact", "component"])["value"].to_numpy(dtype=float)
               for key, g in forces.groupby(["instance", "settings", "solver"])}
    gaps, fgaps, tols, verdict = [], [], [], []
    for row in out.itertuples(index=False):
        tol = objective_tol(row.settings)
        tols.append(tol)
        status = None if pd.isna(row.reference_status) else str(row.reference_status)
        usable = status in USABLE and not pd.isna(row.reference)
        answered = row.status == "optimal" and not pd.isna(row.objective)
        gap = fgap = np.nan
        if usable and answered:
            x, ref = float(row.objective), float(row.reference)
            floor = margin_floor(row.force_scale)
            gap = relative_gap(x, ref, row.formulation, row.force_scale)
            f = vectors.get((row.instance, row.settings, row.solver))
            f_ref = ref_forces.get((row.instance, row.formulation))
            if row.formulation in UNIQUE_OPTIMUM and f is not None and f_ref is not None \
                    and f.shape == f_ref.shape:
                fgap = float(np.max(np.abs(f - f_ref)) / max(np.max(np.abs(f_ref)), floor))
            better = (x - ref) if row.formulation in MAXIMIZE else (ref - x)
            if better > tol * max(abs(ref), floor if row.formulation in MAXIMIZE else 0.0):
                verdict.append("infeasible-side")
            elif gap <= tol and not fgap > tol**0.5:
                verdict.append("pass")
            else:
                verdict.append("off")
        elif not answered:
            verdict.append("no answer")
        elif status is None:
            verdict.append("no reference")
        else:
            verdict.append("uncertain")
        gaps.append(gap)
        fgaps.append(fgap)
    out["objective_gap"], out["forces_gap"], out["tolerance"] = gaps, fgaps, tols
    out["required"] = [is_required(s, t) for s, t in zip(out["solver"], out["settings"],
                                                          strict=True)]
    out["verdict"] = verdict
    out["agrees"] = pd.array([True if v == "pass" else False if v in ("off", "infeasible-side")
                              else pd.NA for v in verdict], dtype="boolean")
    columns = [*keys, "solver", "status", "objective", "reference", "reference_status",
               "objective_gap", "forces_gap", "tolerance", "required", "verdict", "agrees"]
    return out[columns].sort_values([*keys, "solver"]).reset_index(drop=True)


def agreement_summary(agreement_table: pd.DataFrame) -> pd.DataFrame:
    """Per solver × settings: ``required``, the count of each verdict, the worst
    objective and forces gaps, and ``result`` — ``pass`` when a required solver has no
    ``off`` or ``infeasible-side`` answer, ``FAIL`` when it has, ``measured`` otherwise."""
    rows = []
    for (solver, settings), g in agreement_table.groupby(["solver", "settings"], sort=True):
        counts = g["verdict"].value_counts()
        bad = int(counts.get("off", 0) + counts.get("infeasible-side", 0))
        required = bool(g["required"].any())
        rows.append({"solver": solver, "settings": settings, "required": required,
                     **{v: int(counts.get(v, 0)) for v in AGREEMENT_VERDICTS},
                     "worst_objective_gap": float(g["objective_gap"].max()),
                     "worst_forces_gap": float(g["forces_gap"].max()),
                     "result": ("FAIL" if bad else "pass") if required else "measured"})
    columns = ["solver", "settings", "required", *AGREEMENT_VERDICTS, "worst_objective_gap",
               "worst_forces_gap", "result"]
    return pd.DataFrame(rows, columns=columns)


#: the verdict classes of :func:`confusion`
VERDICTS = ("optimal", "infeasible-verified", "infeasible-claimed", "failed", "timeout")


def _verdict_class(df: pd.DataFrame) -> pd.Series:
    verified = df["certificate_verified"].fillna(False).astype(bool)
    infeasible = np.where(verified, "infeasible-verified", "infeasible-claimed")
    return pd.Series(np.where(df["status"] == "infeasible", infeasible, df["status"]),
                     index=df.index)


def confusion(results: pd.DataFrame) -> pd.DataFrame:
    """Per solver, counts of ground truth (``feasible``, ``infeasible``, ``borderline``)
    × verdict (:data:`VERDICTS`: infeasibility with a verified certificate apart from
    claimed infeasibility); unlabelled instances are left out. Every combination is
    present (zero counts included)."""
    df = verdicts(results)
    df = df[df["label"].isin(["feasible", "infeasible", "borderline"])]
    counts = (df.assign(verdict=_verdict_class(df))
              .groupby(["solver", "label", "verdict"]).size())
    index = pd.MultiIndex.from_product(
        [sorted(df["solver"].unique()), ["feasible", "infeasible", "borderline"], VERDICTS],
        names=["solver", "label", "verdict"])
    return counts.reindex(index, fill_value=0).rename("count").reset_index()


def wrong(results: pd.DataFrame) -> pd.DataFrame:
    """The verdicts that miss the ground truth (``success`` false), per solver."""
    df = scored(verdicts(results))
    df = df[df["success"].eq(False).fillna(False).astype(bool)]
    columns = ["solver", "instance", "settings", "label", "status", "check_passed",
               "certificate_verified", "objective", "message"]
    return df[columns].sort_values(["solver", "instance"]).reset_index(drop=True)


def _solved(df: pd.DataFrame) -> pd.Series:
    """A problem counts as solved: success, or (unlabelled/borderline) a correct claim."""
    return df["success"].fillna(df["claim_correct"]).fillna(False).astype(bool)


def time_medians(results: pd.DataFrame) -> pd.DataFrame:
    """Median setup and solve time [s] over the repeats of every instance × solver ×
    settings, cold and warm apart, over the solves that answered (optimal or infeasible)."""
    df = results[results["status"].isin(["optimal", "infeasible"])]
    keys = ["solver", *PROBLEM, "warm"]
    g = df.groupby(keys)
    return pd.DataFrame({
        "solves": g.size(),
        "setup_time_s": g["setup_time_s"].median(),
        "solve_time_s": g["solve_time_s"].median(),
    }).reset_index()


def problem_times(results: pd.DataFrame, column: str = "solve_time_s",
                  warm: bool = False) -> pd.DataFrame:
    """Per solver × problem with cold (or warm) solves: the median ``column`` [s] over them
    and whether the solver solved the problem (its verdict; see the module docstring)."""
    keys = ["solver", *PROBLEM]
    verdict = scored(verdicts(results))
    solved = verdict.assign(solved=_solved(verdict))[[*keys, "solved", "time_limit_s"]]
    df = results[results["warm"].astype(bool) == warm]
    times = df.groupby(keys)[column].median().rename("time_s").reset_index()
    return solved.merge(times, on=keys, how="inner")


def performance_profile(results: pd.DataFrame, column: str = "solve_time_s",
                        warm: bool = False) -> pd.DataFrame:
    """performance profile data (Dolan–Moré): per solver, ``tau`` (ratio to the fastest solver on a
    problem) and ``fraction`` of its problems solved within τ times the best, one row per
    breakpoint (τ = 1 first). Problems no solver solved are left out."""
    df = problem_times(results, column, warm)
    t = df["time_s"].where(df["solved"], np.inf).astype(float)
    df = df.assign(_t=t)
    best = df.groupby(PROBLEM)["_t"].transform("min")
    df = df[np.isfinite(best)].assign(ratio=lambda d: d["_t"] / best[d.index])
    rows = []
    for solver, g in df.groupby("solver"):
        ratios = np.sort(g["ratio"].to_numpy())
        finite = np.unique(ratios[np.isfinite(ratios)])
        taus = np.union1d([1.0], finite)
        for tau in taus:
            rows.append({"solver": solver, "tau": float(tau),
                         "fraction": float(np.mean(ratios <= tau))})
    return pd.DataFrame(rows, columns=["solver", "tau", "fraction"])


def loglog_slopes(results: pd.DataFrame, column: str = "solve_time_s",
                  section: str | None = "scaling") -> pd.DataFrame:
    """Per solver the least-squares slope b of log t = a + b log n over its solved cold
    problems (n = ``n_contacts``; only instances of ``section`` when given), with the
    number of sizes and their range. Solvers with fewer than two sizes are left out."""
    df = results
    if section is not None:
        df = df[df["sections"].fillna("").str.split(";").apply(lambda s: section in s)]
    times = problem_times(df, column)
    times = times[times["solved"] & times["time_s"].gt(0)]
    sizes = df.drop_duplicates("instance").set_index("instance")["n_contacts"]
    times = times.assign(n=times["instance"].map(sizes).astype(float))
    rows = []
    for solver, g in times.groupby("solver"):
        per_n = g.groupby("n")["time_s"].median()
        if len(per_n) < 2:
            continue
        slope, intercept = np.polyfit(np.log(per_n.index.to_numpy(float)),
                                      np.log(per_n.to_numpy(float)), 1)
        rows.append({"solver": solver, "slope": float(slope), "intercept": float(intercept),
                     "sizes": len(per_n), "n_min": int(per_n.index.min()),
                     "n_max": int(per_n.index.max())})
    return pd.DataFrame(rows, columns=["solver", "slope", "intercept", "sizes", "n_min",
                                       "n_max"])


def time_shift(times: pd.DataFrame) -> float:
    """The shift [s] of a group's shifted geometric means: the median over its problems of
    the fastest solver's time on each (``time_s`` of :func:`problem_times`, solved
    problems only), so that the mean is not dominated by differences far below the solve
    times' own scale, whatever that scale is (µs or s). :data:`TIME_SHIFT_S` when nothing
    was solved."""
    solved = times[times["solved"] & times["time_s"].gt(0)]
    if solved.empty:
        return TIME_SHIFT_S
    return float(solved.groupby(PROBLEM)["time_s"].min().median())


#: the instance groups timings are ranked in
TIMING_GROUPS = ("feasible", "infeasible")


def timing_group(label) -> str:
    """``infeasible`` for instances labelled infeasible, else ``feasible``."""
    return "infeasible" if label == "infeasible" else "feasible"


def ranking(results: pd.DataFrame, column: str = "solve_time_s",
            warm: bool = False) -> pd.DataFrame:
    """Solvers ranked by time within each formulation, feasible and infeasible instances
    apart: per formulation × group × solver ``problems``, ``solved``, ``shift_s``
    (:func:`time_shift` of the group), ``shifted_geomean_s`` (unsolved problems at the
    time limit), ``normalized`` (the group's best is 1) and ``rank`` (1 the fastest;
    ties by solver id). Rows by formulation, group, rank."""
    columns = ["formulation", "group", "solver", "problems", "solved", "shift_s",
               "shifted_geomean_s", "normalized", "rank"]
    times = problem_times(results, column, warm)
    if times.empty:
        return pd.DataFrame(columns=columns)
    labels = verdicts(results).drop_duplicates("instance").set_index("instance")["label"]
    times = times.assign(formulation=times["solver"].str.split(":").str[0],
                         group=times["instance"].map(labels).map(timing_group))
    rows = []
    for (formulation, group), g in times.groupby(["formulation", "group"], sort=True):
        shift = time_shift(g)
        t = g["time_s"].where(g["solved"], g["time_limit_s"]).astype(float)
        means = (g.assign(_log=np.log(t + shift)).groupby("solver")
                 .agg(problems=("solved", "size"), solved=("solved", "sum"),
                      _log=("_log", "mean")))
        means["shifted_geomean_s"] = np.exp(means["_log"]) - shift
        means = means.reset_index().sort_values(["shifted_geomean_s", "solver"])
        means["normalized"] = means["shifted_geomean_s"] / means["shifted_geomean_s"].min()
        means["rank"] = np.arange(1, len(means) + 1)
        rows.append(means.assign(formulation=formulation, group=group, shift_s=shift))
    return pd.concat(rows, ignore_index=True)[columns]


def summary(results: pd.DataFrame, forces: pd.DataFrame,
            references: pd.DataFrame | None = None) -> pd.DataFrame:
    """The table ``gfobench run`` prints and the report's summary: per solver
    ``verdicts``, ``success_rate``, ``correct_rate``, the shifted geometric means of cold
    solve time on feasible and on infeasible instances with the rank among its
    formulation's solvers on each (:func:`ranking`), ``agreement`` (pass / FAIL /
    measured at the settings compared, :func:`agreement_summary`) and the worst objective
    gap. Rows by formulation (barrier, margin, pyramid-lp, pyramid-qp), then by rank on
    feasible instances."""
    out = rates(results)[["solver", "verdicts", "success_rate", "correct_rate"]]
    ranks = ranking(results)
    for group in TIMING_GROUPS:
        part = ranks[ranks["group"] == group][["solver", "shifted_geomean_s", "rank"]]
        out = out.merge(part.rename(columns={"shifted_geomean_s": f"sgm_{group}_s",
                                             "rank": f"rank_{group}"}),
                        on="solver", how="left")
    table = agreement(results, forces, references)
    agree = agreement_summary(table)
    if len(agree):
        per_solver = agree.groupby("solver").agg(
            agreement=("result", lambda r: "FAIL" if "FAIL" in set(r) else
                       "pass" if "pass" in set(r) else "measured"),
            worst_gap=("worst_objective_gap", "max")).reset_index()
    else:
        per_solver = pd.DataFrame(columns=["solver", "agreement", "worst_gap"])
    out = out.merge(per_solver, on="solver", how="left")
    return solver_order(out).reset_index(drop=True)


#: the formulations in the order tables list them
FORMULATION_ORDER = ("barrier", "margin", "pyramid-lp", "pyramid-qp")


def solver_order(frame: pd.DataFrame) -> pd.DataFrame:
    """Rows by formulation (:data:`FORMULATION_ORDER`), then ``rank_feasible`` when
    present (unranked last), then solver id."""
    formulation = frame["solver"].str.split(":").str[0]
    order = formulation.map({f: k for k, f in enumerate(FORMULATION_ORDER)}).fillna(
        len(FORMULATION_ORDER))
    rank = (frame["rank_feasible"].astype(float).fillna(np.inf) if "rank_feasible" in frame
            else pd.Series(0.0, index=frame.index))
    return (frame.assign(_order=order, _rank=rank)
            .sort_values(["_order", "_rank", "solver"]).drop(columns=["_order", "_rank"]))
