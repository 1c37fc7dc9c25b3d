"""The paper's experiment (§7) against this run: the two-disk optimum, tracking errors,
time per update, and a table of the paper's claims and errata against what was measured.

The paper (Bicchi, Prattichizzo, Antognetti) reports one number per experiment, read off
its Figs. 4–6 ("around 4.5 N" at rest, "about 10 N" under w1, "about 2.5 N" under w2)
without saying which quantity it plots. We compare each with every quantity we can plot —
the squeeze (n₁·p₁ + n₂·p₂)/2, each contact's normal force n_i·p_i and each contact's
magnitude ‖p_i‖ — on the disturbance's plateau, and say which lie within
:data:`MATCH_RTOL` of it. The model is never tuned to match (docs/errata.md, erratum 8).

All functions are pure functions of the run's DataFrames (docs/runs.md); forces in N,
times in s unless a column name says otherwise.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from gfobench.problems import instances

#: relative distance within which one of our quantities "matches" a number of the paper
MATCH_RTOL = 0.10
#: the paper's time per optimization on its Pentium [s] (§7: "each 50msec")
PAPER_UPDATE_S = 0.050
#: the solver whose two-disk optimum is quoted first (the paper's method)
PAPER_SOLVER = "barrier:newton"
#: the quantities compared with the paper's numbers, as (column stem, label)
QUANTITIES = (
    ("squeeze", "squeeze"),
    ("normal_force_1", "normal force, contact 1"),
    ("normal_force_2", "normal force, contact 2"),
    ("force_norm_1", "‖p‖, contact 1"),
    ("force_norm_2", "‖p‖, contact 2"),
)
QUANTITY_COLUMNS = [f"{stem}_N" for stem, _ in QUANTITIES]


@dataclass(frozen=True)
class Claim:
    """One number of the paper's §7.

    Attributes
    ----------
    profile : the tracking profile (``rest``, ``w1``, ``w2``).
    instance : the static instance with the plateau's wrench.
    value : the paper's number [N].
    quote : what the paper says, paraphrased, and where.
    """

    profile: str
    instance: str
    value: float
    quote: str


CLAIMS = (
    Claim("rest", "twodisk-rest", 4.5, "internal force at rest around 4.5 N (Fig. 4)"),
    Claim("w1", "twodisk-w1", 10.0, "under w1 the optimum rises to about 10 N (Fig. 5)"),
    Claim("w2", "twodisk-w2", 2.5, "under w2 the optimum falls to about 2.5 N (Fig. 6)"),
)

#: the paper's errata of docs/errata.md: (number, what the paper prints, what gfobench does instead)
ERRATA = (
    (1, "eq. 14: a = 3/(2κ²)", "a = 3/(2κ⁴), which makes φ_κ C² at σ = −κ"),
    (2, "eq. 15 prints a third derivative", "Newton's law ẏ = −ζ H⁻¹ ∂V/∂y"),
    (3, "ζ = λ + (∂V/∂w·ẇ)/(gᵀH⁻¹g), unbounded near the optimum",
     "ζ clamped to [0, ζ_max]; beside it the corrected predictor"),
    (4, "Prop. 3: every constraint violated at every contact; eq. 21's Δk",
     "𝒴 ∩ Ω⁰ = ∅ decided by a margin solve on the box; Δk approximated"),
    (5, "proof of Prop. 2: Ω^k ⊆ Ω^k̄ for k < k̄", "the inclusion reversed: Ω^k ⊇ Ω^k̄"),
    (6, "eq. 5: w̃ = Gᵀt; eq. 11's '='", "w̃ = G t; eq. 11 an equivalence"),
    (7, "hard fingers with G ∈ R^{6×8}, J ∈ R^{8×2}",
     "those are soft-finger sizes; with hard fingers G is 6×6 and loses full row rank"),
    (8, "optimum at rest around 4.5 N",
     "a pure squeeze of 7.3807 N per finger; the model is never tuned to match"),
)


def contact_quantities(vectors: np.ndarray, normals: np.ndarray) -> dict[str, float]:
    """The compared quantities of a two-contact force.

    Parameters
    ----------
    vectors : (2, 3) the force p_i of each contact [N].
    normals : (2, 3) the inward unit normal n_i of each contact.
    """
    normal = np.einsum("ij,ij->i", vectors, normals)
    norm = np.linalg.norm(vectors, axis=1)
    return {
        "squeeze_N": float(normal.mean()),
        "normal_force_1_N": float(normal[0]),
        "normal_force_2_N": float(normal[1]),
        "force_norm_1_N": float(norm[0]),
        "force_norm_2_N": float(norm[1]),
    }


def twodisk_optimum(results: pd.DataFrame, forces: pd.DataFrame) -> pd.DataFrame:
    """The two-disk hand's optimum per instance of :data:`CLAIMS` and per ``barrier``
    solver whose first cold solve at ``default`` passed the checker.

    Returns
    -------
    Columns ``instance, solver, barrier_cost, squeeze_N, normal_force_{1,2}_N,
    force_norm_{1,2}_N, paper_N``; the paper's method first within each instance.
    """
    columns = ["instance", "solver", "barrier_cost", *QUANTITY_COLUMNS, "paper_N"]
    passed = results[
        (results["formulation"] == "barrier")
        & (results["settings"] == "default")
        & (results["repeat"] == 0)
        & ~results["warm"].astype(bool)
        & results["check_passed"].astype(bool)
    ]
    rows = []
    for claim in CLAIMS:
        mine = passed[passed["instance"] == claim.instance]
        if mine.empty:
            continue
        normals = np.asarray(instances.build(claim.instance).normals)
        order = sorted(mine["solver"].unique(), key=lambda s: (s != PAPER_SOLVER, s))
        for solver in order:
            f = forces[(forces["instance"] == claim.instance) & (forces["solver"] == solver)]
            f = f[(f["settings"] == "default") & (f["component"] < 3)]
            if f.empty:
                continue
            vectors = (
                f.pivot_table(index="contact", columns="component", values="value")
                .sort_index()
                .to_numpy()
            )
            cost = mine.loc[mine["solver"] == solver, "barrier_cost"].iloc[0]
            rows.append({
                "instance": claim.instance,
                "solver": solver,
                "barrier_cost": float(cost),
                **contact_quantities(vectors, normals),
                "paper_N": claim.value,
            })
    return pd.DataFrame(rows, columns=columns)


def plateau(profile: str) -> tuple[float, float]:
    """The window [s] where the profile's disturbance is fully on (the whole 25 s at rest)."""
    peak = instances.LOAD_PROFILES[profile]
    if peak is None:
        return 0.0, instances.LOAD_PROFILE_DURATION
    _, onset, release = peak
    return onset + instances.RAMP, release


def _per_sample(tracking: pd.DataFrame, prefix: str) -> pd.DataFrame:
    """One row per (profile, dt, law, time): the compared quantities, wide over contacts."""
    keys = ["profile", "dt", "law", "time"]
    wide = tracking.pivot_table(
        index=keys,
        columns="contact",
        values=[f"{prefix}normal_force", f"{prefix}force_norm", f"{prefix}squeeze"],
        aggfunc="first",
        dropna=False,
    )
    out = pd.DataFrame(index=wide.index)
    contacts = sorted(tracking["contact"].unique())
    out["squeeze_N"] = wide[f"{prefix}squeeze"][contacts[0]]
    for k, contact in enumerate(contacts[:2], start=1):
        out[f"normal_force_{k}_N"] = wide[f"{prefix}normal_force"][contact]
        out[f"force_norm_{k}_N"] = wide[f"{prefix}force_norm"][contact]
    return out.reset_index()


def exact_plateaus(tracking: pd.DataFrame) -> pd.DataFrame:
    """The exact optimum on each profile's plateau: the median over its samples.

    Returns
    -------
    Columns ``profile, window_start_s, window_end_s, samples, squeeze_N,
    normal_force_{1,2}_N, force_norm_{1,2}_N, paper_N``, in the order of :data:`CLAIMS`.
    """
    columns = ["profile", "window_start_s", "window_end_s", "samples", *QUANTITY_COLUMNS,
               "paper_N"]
    if tracking.empty:
        return pd.DataFrame(columns=columns)
    exact = _per_sample(tracking, "exact_")
    rows = []
    for claim in CLAIMS:
        start, end = plateau(claim.profile)
        on = exact[
            (exact["profile"] == claim.profile)
            & (exact["time"] >= start - 1e-9)
            & (exact["time"] <= end + 1e-9)
        ]
        if on.empty:
            continue
        on = on.drop_duplicates("time")
        rows.append({
            "profile": claim.profile,
            "window_start_s": start,
            "window_end_s": end,
            "samples": len(on),
            **{c: float(on[c].median()) for c in QUANTITY_COLUMNS},
            "paper_N": claim.value,
        })
    return pd.DataFrame(rows, columns=columns)


def tracking_errors(tracking: pd.DataFrame) -> pd.DataFrame:
    """Errors of each tracked series against the exact optimum at every sample.

    Returns
    -------
    Per ``profile, dt_ms, law``: ``samples``, ``max_squeeze_error_N``,
    ``rms_squeeze_error_N``, ``max_normal_force_error_N``, ``max_force_norm_error_N``
    (the worst contact), ``max_grad_norm`` and ``final_grad_norm`` (‖∂V/∂y‖ after the
    update), ``zeta_min``, ``zeta_max`` (the paper's clamped ζ; empty for the predictor)
    and ``exact_missing`` (samples whose exact solve failed).
    """
    columns = ["profile", "dt_ms", "law", "samples", "max_squeeze_error_N",
               "rms_squeeze_error_N", "max_normal_force_error_N", "max_force_norm_error_N",
               "max_grad_norm", "final_grad_norm", "zeta_min", "zeta_max", "exact_missing"]
    if tracking.empty:
        return pd.DataFrame(columns=columns)
    t = tracking.assign(
        squeeze_error=(tracking["squeeze"] - tracking["exact_squeeze"]).abs(),
        normal_error=(tracking["normal_force"] - tracking["exact_normal_force"]).abs(),
        norm_error=(tracking["force_norm"] - tracking["exact_force_norm"]).abs(),
    )
    rows = []
    for (profile, dt, law), g in t.groupby(["profile", "dt", "law"], sort=False):
        samples = g.drop_duplicates("time").sort_values("time")
        rows.append({
            "profile": profile,
            "dt_ms": 1000.0 * dt,
            "law": law,
            "samples": len(samples),
            "max_squeeze_error_N": samples["squeeze_error"].max(),
            "rms_squeeze_error_N": float(np.sqrt(np.nanmean(samples["squeeze_error"] ** 2))),
            "max_normal_force_error_N": g["normal_error"].max(),
            "max_force_norm_error_N": g["norm_error"].max(),
            "max_grad_norm": g["grad_norm"].max(),
            "final_grad_norm": g.loc[g["time"] == g["time"].max(), "grad_norm"].max(),
            "zeta_min": g["zeta"].min(),
            "zeta_max": g["zeta"].max(),
            "exact_missing": int(samples["exact_squeeze"].isna().sum()),
        })
    return pd.DataFrame(rows, columns=columns).sort_values(
        ["profile", "dt_ms", "law"], key=_profile_order, ignore_index=True
    )


def _profile_order(column: pd.Series) -> pd.Series:
    if column.name == "profile":
        order = {c.profile: k for k, c in enumerate(CLAIMS)}
        return column.map(order)
    return column


def update_times(tracking: pd.DataFrame) -> pd.DataFrame:
    """Time per tracking update against the paper's 50 ms per optimization.

    Returns
    -------
    Per ``dt_ms, law`` (all profiles): ``updates``, ``median_us``, ``p95_us``, ``max_us``
    [µs] and ``paper_over_median`` (50 ms over our median: how many times faster).
    """
    columns = ["dt_ms", "law", "updates", "median_us", "p95_us", "max_us",
               "paper_over_median"]
    if tracking.empty:
        return pd.DataFrame(columns=columns)
    samples = tracking.drop_duplicates(["profile", "dt", "law", "time"])
    rows = []
    for (dt, law), g in samples.groupby(["dt", "law"]):
        u = g["update_time_s"].dropna().to_numpy()
        if not len(u):
            continue
        median = float(np.median(u))
        rows.append({
            "dt_ms": 1000.0 * dt,
            "law": law,
            "updates": len(u),
            "median_us": 1e6 * median,
            "p95_us": 1e6 * float(np.percentile(u, 95)),
            "max_us": 1e6 * float(u.max()),
            "paper_over_median": PAPER_UPDATE_S / median if median > 0 else np.nan,
        })
    return pd.DataFrame(rows, columns=columns)


def matches(values: dict[str, float], claim: float, rtol: float = MATCH_RTOL) -> list[str]:
    """The labels of :data:`QUANTITIES` whose value lies within ``rtol`` of ``claim``."""
    return [
        label
        for stem, label in QUANTITIES
        if np.isfinite(values.get(f"{stem}_N", np.nan))
        and abs(values[f"{stem}_N"] - claim) <= rtol * abs(claim)
    ]


def _quantities_text(values: dict[str, float]) -> str:
    return (
        f"squeeze {values['squeeze_N']:.4g} N; normal force {values['normal_force_1_N']:.4g}"
        f" / {values['normal_force_2_N']:.4g} N; ‖p‖ {values['force_norm_1_N']:.4g}"
        f" / {values['force_norm_2_N']:.4g} N"
    )


def closest(values: dict[str, float], claim: float) -> str:
    """The quantity of :data:`QUANTITIES` nearest to ``claim``, with its value and
    relative distance, as text."""
    stem, label = min(
        QUANTITIES, key=lambda q: abs(values.get(f"{q[0]}_N", np.inf) - claim)
    )
    value = values[f"{stem}_N"]
    return f"{label}: {value:.4g} N ({100 * (value - claim) / claim:+.0f} %)"


def _our_values(static: pd.DataFrame, plateaus: pd.DataFrame, claim: Claim):
    """(values, source) for ``claim``: the exact optimum on the tracking plateau if the run
    tracked that profile, else the paper's method's static solve (or the first barrier
    solver's)."""
    on = plateaus[plateaus["profile"] == claim.profile]
    if not on.empty:
        return on.iloc[0].to_dict(), f"exact optimum on the {claim.profile} plateau"
    mine = static[static["instance"] == claim.instance]
    if not mine.empty:
        row = mine.iloc[0]
        return row.to_dict(), f"{row['solver']} on {claim.instance}"
    return None, ""


def claims_table(
    static: pd.DataFrame,
    plateaus: pd.DataFrame,
    updates: pd.DataFrame,
    errors: pd.DataFrame,
    results: pd.DataFrame,
) -> pd.DataFrame:
    """What the paper claims against what this run measured.

    Parameters
    ----------
    static : :func:`twodisk_optimum`; plateaus : :func:`exact_plateaus`;
    updates : :func:`update_times`; errors : :func:`tracking_errors`;
    results : the run's results (for the paper's procedure on infeasible instances).

    Returns
    -------
    Columns ``claim, paper, this_run, source, closest, matches``: one row per number of
    :data:`CLAIMS`, one for the time per optimization, one per erratum of :data:`ERRATA`.
    ``matches`` lists the quantities within :data:`MATCH_RTOL`, ``none``, or ``not
    measured``; errata rows say ``erratum``.
    """
    rows = []
    for claim in CLAIMS:
        values, source = _our_values(static, plateaus, claim)
        if values is None:
            rows.append({"claim": claim.quote, "paper": f"≈{claim.value:g} N",
                         "this_run": "not in this run", "source": "", "closest": "",
                         "matches": "not measured"})
            continue
        found = matches(values, claim.value)
        rows.append({
            "claim": claim.quote,
            "paper": f"≈{claim.value:g} N",
            "this_run": _quantities_text(values),
            "source": source,
            "closest": closest(values, claim.value),
            "matches": "; ".join(found) if found else "none",
        })
    rows.append(_update_row(updates, results))
    rows.extend(_erratum_rows(static, plateaus, errors, results))
    return pd.DataFrame(rows, columns=["claim", "paper", "this_run", "source", "closest",
                                       "matches"])


def _update_row(updates: pd.DataFrame, results: pd.DataFrame) -> dict:
    row = {"claim": "one optimization every 50 ms on an Intel Pentium (§7)",
           "paper": "50 ms", "source": "", "closest": "", "matches": "not measured"}
    parts, times = [], []
    if not updates.empty:
        fastest = updates.sort_values("median_us").iloc[0]
        parts.append(
            f"tracking update median {fastest['median_us']:.4g} µs "
            f"({fastest['law']}, {fastest['dt_ms']:g} ms)"
        )
        row["source"] = "tracking"
        times.append(float(fastest["median_us"]) / 1e6)
    static = results[
        (results["instance"] == "twodisk-rest")
        & (results["formulation"] == "barrier")
        & ~results["warm"].astype(bool)
        & (results["status"] == "optimal")
    ]
    if not static.empty:
        medians = static.groupby("solver")["solve_time_s"].median()
        solver = PAPER_SOLVER if PAPER_SOLVER in medians.index else medians.idxmin()
        median = float(medians[solver])
        parts.append(f"{solver} cold solve of twodisk-rest median {1e6 * median:.4g} µs")
        row["source"] = "; ".join(filter(None, [row["source"], "results"]))
        times.append(median)
    if times:
        best = min(times)
        row["closest"] = f"{PAPER_UPDATE_S / best:.3g}× faster than the paper (other machine)"
        row["matches"] = "within 50 ms" if best <= PAPER_UPDATE_S else "slower than 50 ms"
    row["this_run"] = "; ".join(parts) if parts else "not in this run"
    return row


def _erratum_evidence(
    number: int,
    static: pd.DataFrame,
    plateaus: pd.DataFrame,
    errors: pd.DataFrame,
    results: pd.DataFrame,
) -> str:
    """What this run measured that bears on erratum ``number`` (empty when nothing)."""
    if number == 3 and not errors.empty:
        worst = errors.groupby("law")["max_grad_norm"].max()
        parts = ["max ‖∂V/∂y‖ " + ", ".join(f"{law} {value:.3g}" for law, value
                                             in worst.items())]
        zeta = errors["zeta_max"].dropna()
        if len(zeta):
            parts.append(f"ζ in [{errors['zeta_min'].min():.3g}, {zeta.max():.3g}]")
        return "; ".join(parts)
    if number == 4:
        mine = results[(results["solver"] == PAPER_SOLVER) & ~results["warm"].astype(bool)]
        feasible = mine[mine["label"] == "feasible"]
        infeasible = mine[mine["label"] == "infeasible"]
        if feasible.empty and infeasible.empty:
            return ""
        false_infeasible = int((feasible["status"] == "infeasible").sum())
        undetermined = int((infeasible["status"] == "failed").sum())
        from gfobench.solvers.newton.solver import FALLBACK_NOTE

        # the procedure ended without a verdict and phase I gave one (the rows' message)
        fallback = int((mine["message"].fillna("").astype(str).str.startswith(FALLBACK_NOTE)
                        & mine["status"].isin(["optimal", "infeasible"])).sum())
        return (
            f"{PAPER_SOLVER}: {false_infeasible} false 'infeasible' of {len(feasible)} "
            f"feasible solves; {undetermined} of {len(infeasible)} infeasible solves "
            "left undetermined" + (f"; {fallback} decided by its fallback to phase I"
                                   if fallback else "")
        )
    if number == 7:
        grasp = instances.build("twodisk-rest")
        soft = instances.build("twodisk-soft")
        return (
            f"hard: G {grasp.G.shape[0]}×{grasp.G.shape[1]}, rank {grasp.equilibrium.rank}; "
            f"soft: G {soft.G.shape[0]}×{soft.G.shape[1]}, rank {soft.equilibrium.rank}"
        )
    if number == 8:
        values, source = _our_values(static, plateaus, CLAIMS[0])
        if values is not None:
            return f"squeeze {values['squeeze_N']:.5g} N ({source})"
    return ""


def _erratum_rows(static, plateaus, errors, results) -> list[dict]:
    rows = []
    for number, printed, fixed in ERRATA:
        evidence = _erratum_evidence(number, static, plateaus, errors, results)
        rows.append({
            "claim": f"erratum {number}",
            "paper": printed,
            "this_run": f"{fixed}" + (f" — measured: {evidence}" if evidence else ""),
            "source": "gfobench errata (docs/errata.md)",
            "closest": "",
            "matches": "erratum",
        })
    return rows
