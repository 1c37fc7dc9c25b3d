"""Fragility of a baseline's verdicts: whether they survive relabelings that change only rounding.

A *relabeling* poses the same problem in other numbers: the contacts in another order
(``permute``), the whole grasp in a rotated frame (``rotate``: positions, normals, the
reference point and w turned by one random rotation; not for the friction pyramids, whose
facets do not turn with the frame: :data:`FRAME_BOUND`), or each component of w moved by
one ulp up or down (``ulp``). Its optimum, its feasibility and its ground truth are those of the
original; only the rounding of every floating-point operation differs, much as it does
between two CPUs or two BLAS builds.

:func:`fragility` solves every verdict of a run again on ``variants`` relabelings of its
instance (cycling permute, rotate, ulp; seeded, so the same run gives the same table) and
records the outcomes (:func:`gfobench.benchmarks.regression.outcome`) and the range of
optimal objectives seen. A verdict is fragile when

- its outcome differs on some relabeling, or an optimal objective differs from the run's
  by more than the settings' agreement tolerance (``relabeling``);
- its backend's raw status is an "almost", "close to" or "inaccurate" one (``raw status``):
  the backend itself says it stopped at the edge of its tolerance; such a verdict may also
  move to ``failed`` and to the outcome its status is close to;
- the solve used more than :data:`TIME_SHARE` of its time limit (``time``): it may also
  move to ``timeout``.

The table (:data:`COLUMNS`) is what ``gfobench baseline`` writes as ``fragility.csv`` and
``gfobench check`` reads from the baseline folder.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pandas as pd

from gfobench.problems import Grasp

from . import regression
from .metrics import objective_tol, relative_gap, verdicts

#: the relabelings, cycled over the variants of a verdict
KINDS = ("permute", "rotate", "ulp")
#: formulations a rotation changes: a friction pyramid's facets are fixed in each contact's
#: tangent basis, which a rotated normal does not carry along, so a rotated grasp has
#: another polyhedral approximation and another optimum (only permute and ulp for these)
FRAME_BOUND = ("pyramid-lp", "pyramid-qp", "pyramid-normal")
#: the least number of variants per verdict
VARIANTS = 16
#: a solve using more than this share of its time limit is fragile
TIME_SHARE = 1.0 / 3.0
#: words of a raw status that say the backend stopped at the edge of its tolerance
ALMOST = ("almost", "close to", "inaccurate")
COLUMNS = [*regression.KEY, "variants", "outcomes", "objective_min", "objective_max",
           "fragile", "reason"]


def _rotation(rng: np.random.Generator) -> np.ndarray:
    """A random proper rotation (3, 3) (QR of a Gaussian matrix, signs fixed)."""
    q, r = np.linalg.qr(rng.standard_normal((3, 3)))
    q = q * np.sign(np.diag(r))
    return q if np.linalg.det(q) > 0 else -q


def relabel(grasp: Grasp, kind: str, rng: np.random.Generator) -> Grasp:
    """``grasp`` relabeled by ``kind`` (:data:`KINDS`), drawn from ``rng``; no hand."""
    fields = {"name": grasp.name, "positions": grasp.positions, "normals": grasp.normals,
              "models": grasp.models, "mu": grasp.mu, "fmin": grasp.fmin, "fmax": grasp.fmax,
              "weights": grasp.weights, "torsion": grasp.torsion,
              "reference_point": grasp.reference_point,
              "external_wrench": grasp.external_wrench}
    if kind == "permute":
        order = rng.permutation(grasp.n_contacts)
        for name in ("positions", "normals", "models", "mu", "fmin", "fmax", "weights",
                     "torsion"):
            fields[name] = fields[name][order]
    elif kind == "rotate":
        R = _rotation(rng)
        w = grasp.external_wrench
        fields.update(positions=grasp.positions @ R.T, normals=grasp.normals @ R.T,
                      reference_point=R @ grasp.reference_point,
                      external_wrench=np.concatenate([R @ w[:3], R @ w[3:]]))
    elif kind == "ulp":
        w = grasp.external_wrench
        up = rng.integers(0, 2, size=6).astype(bool)
        fields["external_wrench"] = np.where(up, np.nextafter(w, np.inf),
                                             np.nextafter(w, -np.inf))
    else:
        raise ValueError(f"relabeling must be one of {KINDS}, not {kind!r}")
    return Grasp(**fields)


def variants(grasp: Grasp, count: int, seed: int, formulation: str = "") -> list[Grasp]:
    """``count`` relabelings of ``grasp``, cycling :data:`KINDS` (without ``rotate`` for
    the formulations of :data:`FRAME_BOUND`), from ``seed``."""
    kinds = tuple(k for k in KINDS if not (k == "rotate" and formulation in FRAME_BOUND))
    rng = np.random.default_rng(seed)
    return [relabel(grasp, kinds[k % len(kinds)], rng) for k in range(count)]


def definitional(message, solve_time_s, time_limit_s) -> list[str]:
    """The reasons a verdict is fragile by definition (raw status, time share)."""
    reasons = []
    text = "" if pd.isna(message) else str(message).lower()
    if any(word in text for word in ALMOST):
        reasons.append(f"raw status {message!r}")
    if not (pd.isna(solve_time_s) or pd.isna(time_limit_s)) and (
            float(solve_time_s) > TIME_SHARE * float(time_limit_s)):
        reasons.append(f"used {float(solve_time_s) / float(time_limit_s):.0%} of its time "
                       "limit")
    return reasons


def _extra_outcomes(message, reasons: list[str]) -> set[str]:
    """The outcomes a verdict fragile by definition may also move to."""
    out = set()
    if any(r.startswith("raw status") for r in reasons):
        text = str(message).lower()
        out |= {"failed", *(("infeasible-verified", "infeasible") if "infeasib" in text
                            else ("optimal",))}
    if any(r.startswith("used") for r in reasons):
        out.add("timeout")
    return out


def fragility(results: pd.DataFrame, count: int = VARIANTS, seed: int = 0,
              progress: Callable[[int, int], None] | None = None,
              users: dict[str, Grasp] | None = None) -> pd.DataFrame:
    """The fragility table (:data:`COLUMNS`) of every verdict of ``results``.

    Each verdict's instance — a user instance from ``users`` (name → grasp, e.g.
    :func:`gfobench.benchmarks.datasets.run_instances`), any other rebuilt by name — is
    relabeled ``count`` times (the seed of a verdict's variants is ``seed`` plus its
    position), solved by its solver at its settings and time limit (each solver warmed up
    first, untimed), and judged by the checker; ``progress(done, total)`` is called after
    each verdict.
    """
    from gfobench.problems.instances import build
    from gfobench.solvers import get

    from .worker import solve_row, warm_up

    rows = verdicts(results).drop_duplicates(regression.KEY).sort_values(regression.KEY)
    grasps: dict[str, Grasp] = dict(users or {})
    warmed: set[tuple[str, str]] = set()
    out = []
    for index, row in enumerate(rows.to_dict("records")):
        name = row["instance"]
        if (row["solver"], row["settings"]) not in warmed:  # JIT and imports, untimed
            warm_up(get(row["solver"]), row["settings"])
            warmed.add((row["solver"], row["settings"]))
        if name not in grasps:
            grasps[name] = build(name)
        grasp = grasps[name]
        base = regression.outcome(row["status"], row["check_passed"],
                                  row["certificate_verified"], row["label"])
        outcomes, objectives, moved = {base}, [row["objective"]], False
        limit = None if pd.isna(row["time_limit_s"]) else float(row["time_limit_s"])
        for variant in variants(grasp, count, seed + index, row["formulation"]):
            result = get(row["solver"]).solve(variant, row["settings"], time_limit=limit)
            judged = solve_row(variant, result, row["settings"], 0, False)
            seen = regression.outcome(judged["status"], judged["check_passed"],
                                      judged["certificate_verified"], row["label"])
            outcomes.add(seen)
            if seen == base == "optimal" and judged["objective"] is not None:
                objectives.append(judged["objective"])
                if not pd.isna(row["objective"]) and relative_gap(
                        judged["objective"], float(row["objective"]), row["formulation"],
                        grasp.force_scale) > objective_tol(row["settings"]):
                    moved = True
        reasons = definitional(row["message"], row["solve_time_s"], row["time_limit_s"])
        if len(outcomes) > 1 or moved:
            reasons.insert(0, "relabeling")
        outcomes |= _extra_outcomes(row["message"], reasons)
        lo, hi = regression.observed_range(
            [None if pd.isna(v) else float(v) for v in objectives])
        out.append({**{k: row[k] for k in regression.KEY}, "variants": count,
                    "outcomes": ";".join(sorted(outcomes)), "objective_min": lo,
                    "objective_max": hi, "fragile": bool(reasons),
                    "reason": "; ".join(reasons)})
        if progress is not None:
            progress(index + 1, len(rows))
    return pd.DataFrame(out, columns=COLUMNS)


def read(path) -> pd.DataFrame:
    """A ``fragility.csv``; ValueError (one line naming the file) when it is missing,
    unreadable or lacks a column of :data:`COLUMNS`."""
    from pathlib import Path

    path = Path(path)
    if not path.is_file():
        raise ValueError(f"{path}: missing; a baseline holds the fragility.csv that "
                         "`gfobench baseline RUN -o DIR` writes")
    try:
        df = pd.read_csv(path, dtype={"instance": str, "solver": str, "settings": str,
                                      "outcomes": str, "reason": str},
                         keep_default_na=False, na_values=[""])
    except (OSError, ValueError) as error:
        raise ValueError(f"{path}: unreadable ({error})") from None
    missing = [c for c in COLUMNS if c not in df]
    if missing:
        raise ValueError(f"{path}: missing columns {', '.join(missing)}")
    return df
