"""Speed of ``barrier:newton`` beside Clarabel, OSQP and itself in batch — the issue's
speed targets, measured side by side in one run (never in tests).

Run ``python -m gfobench.benchmarks.speed [--repeats R] [--batch N] [--batch-repeats K]
[--infeasible-repeats K] [--json FILE]``.

* Single solves: the median wall time of the whole call
  ``get("barrier:newton").solve(grasp)`` on freshly built Grasps solved one after another
  (cold in software: a new object per repeat, nothing cached across grasps; building it
  is not timed), against Clarabel's own ``solver_stats.solve_time`` on the same barrier
  problem through CVXPY (``barrier:clarabel``: V_0 in conic form with ``power(z, −2)`` of
  slacks scaled by min fmin) — its median over the repeats, the model built once per
  structure — and ``barrier:clarabel-direct`` beside it. A second column times
  ``barrier:newton`` with the CPU's caches cold too: each repeat one fresh Grasp through
  ``barrier:newton`` and then both Clarabel solvers, whose work evicts our code and data
  (a call of ≈ 13 µs then takes ≈ 2× longer; Clarabel's ≈ 0.2 ms do not move), as in a
  control loop that runs other code between solves. Instances: the two-disk hand (rest,
  w1, w2) and feasible random sphere grasps n = 2 … 256 at half their largest feasible load
  (the load-ratio member ``<sphere>-lr0.5``; the first seed whose base is strictly
  feasible at rest). The time per Newton step is the (consecutive) solve time over its
  iterations; its log-log slope in n is fitted from 16 to 256.
* The step kernel itself: the Schur Newton step (``kernels.kkt_step``, the step of every
  grasp with len(t) > 12) alone, per n = 4 … 256 on the same sphere members, at their
  start point: one compiled call of ``kernels.repeated_steps`` (the step repeated, the
  Hessian blocks copied back before each), its time over the steps (CPU time of the
  calling thread, median of ``--repeats`` calls); its log-log slope from 16 to 256.
* Infeasible members: the load-ratio members ``<sphere>-lr1.01`` (just past the largest
  load) and ``<sphere>-lr2`` of the same sphere bases, n = 16 … 256: the median wall time
  of ``barrier:newton``'s whole solve on fresh Grasps (its verdict comes from Proposition
  3's box test) against ``margin:clarabel-direct``'s own solve time (its
  ``Result.solve_time_s``) and ``barrier:newton-phase1``'s wall time, each with its
  verdict; the log-log slope of ``barrier:newton``'s time in n per ratio.
* Tracking: the median time of one update of each law along w1 at 1 ms (a compiled call
  timed from Python), against one warm-started OSQP solve of the pyramid QP of the same
  grasp through OSQP's own API (``update`` of the bounds for the new wrench, then
  ``solve``).
* Batch: N fresh two-disk grasps with random feasible loads (vertical up to 8 N, sideways
  up to ±3 N): :func:`gfobench.solvers.newton.batch.solve_batch` on the Grasp objects and
  :func:`gfobench.solvers.newton.batch.solve_arrays` on their struct of arrays, solves per
  second on one core, the median over ``--batch-repeats`` calls (each call solves all N
  from scratch: nothing is kept between calls); every force vector returned by the
  first call is then judged by the checker (not timed). Beside it, ``solve_arrays`` in
  CPU time of the one core on two-disk loads with 60 % overloads and on hard n = 8 sphere
  grasps (:func:`batch_mix_rates`), with the statuses and the checker's verdicts.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from gfobench.problems import Grasp, instances
from gfobench.problems.check import check
from gfobench.problems.cost import KAPPA_REL
from gfobench.problems.grasp import RECORD_FIELDS
from gfobench.solvers import available, get
from gfobench.solvers.newton import kernels
from gfobench.solvers.newton.batch import FIELDS, solve_arrays, solve_batch
from gfobench.solvers.newton.tracking import Tracker, track

SIZES = (2, 4, 8, 16, 32, 64, 128, 256)
#: the infeasible members: sizes and load ratios
INFEASIBLE_SIZES = (16, 32, 64, 128, 256)
INFEASIBLE_RATIOS = (1.01, 2.0)


#: bytes summed between solves to evict the CPU's caches (larger than any L3 here)
EVICT_BYTES = 32 * 2**20


def evict_caches(buffer: np.ndarray) -> float:
    """Touch every cache line of ``buffer`` (:data:`EVICT_BYTES`), which leaves the
    caches holding it instead of the solver's code and data."""
    return float(buffer.sum())


def arrays_of(grasp: Grasp) -> dict:
    """The arrays (as Grasp's keyword arguments) that build ``grasp`` anew: what a caller
    that holds its grasps as arrays has before it calls."""
    return {"name": grasp.name, "models": grasp.models,
            **{name: getattr(grasp, name) for name, _, _ in RECORD_FIELDS}}


def rebuilt(arrays: dict) -> Grasp:
    """A new Grasp from a grasp's arrays (:func:`arrays_of`): what a caller holding arrays
    must do."""
    return Grasp(**arrays)


def side_by_side(build, repeats: int) -> dict:
    """``barrier:newton`` beside Clarabel on fresh Grasps from ``build()``, in four regimes.

    Each is the wall time of the whole ``solve``, its median over ``repeats``:

    * ``newton_s``: fresh Grasps (built before the clock starts) solved one after another,
      the issue's measure — nothing cached across grasps in software. The CPU's caches
      hold the solver's code and data from the previous call, less what ``build()`` just
      before it evicted: a two-disk solve took 2.8 µs on the same Grasp again, 6.0 µs
      with ``instances.build`` before it (docs/newton.md);
    * ``newton_built_s``: the same with the Grasp built from its arrays inside the timed
      call (:func:`rebuilt`), so that no work hides in construction;
    * ``newton_evicted_s``: each solve right after :func:`evict_caches`;
    * ``newton_cold_s`` (interleaved): each repeat one fresh Grasp through
      ``barrier:newton``, then ``barrier:clarabel`` and ``barrier:clarabel-direct``
      (their own ``Result.solve_time_s``), whose work leaves the caches cold.

    Returns those medians [s], per Clarabel id its median (None for a backend not
    installed or not ``optimal``) and ``barrier:newton``'s iterations.
    """
    newton = get("barrier:newton")
    others = {i: get(i) for i in ("barrier:clarabel", "barrier:clarabel-direct")
              if i in available()}
    for solver in (newton, *others.values()):
        solver.solve(build())
    buffer = np.ones(EVICT_BYTES // 8)

    def timed(given, make=None) -> tuple[float, int]:
        start = time.perf_counter()
        result = newton.solve(given if make is None else make(given))
        elapsed = time.perf_counter() - start
        assert result.status == "optimal", result.info
        return elapsed, result.iterations

    consecutive = [timed(build())[0] for _ in range(repeats)]
    built = [timed(arrays_of(build()), rebuilt)[0] for _ in range(repeats)]
    evicted = []
    for _ in range(repeats):
        grasp = build()
        evict_caches(buffer)
        evicted.append(timed(grasp)[0])
    cold, times = [], {i: [] for i in others}
    failed: set[str] = set()
    for _ in range(repeats):
        elapsed, iterations = timed(build())
        cold.append(elapsed)
        for i, solver in others.items():
            result = solver.solve(build())
            times[i].append(result.solve_time_s)
            if result.status != "optimal":
                failed.add(i)
    medians = {i: float(np.median(times[i])) if i in times and i not in failed else None
               for i in ("barrier:clarabel", "barrier:clarabel-direct")}
    return medians | {"newton_s": float(np.median(consecutive)),
                      "newton_built_s": float(np.median(built)),
                      "newton_evicted_s": float(np.median(evicted)),
                      "newton_cold_s": float(np.median(cold)), "iterations": iterations}


def sphere_member(n: int) -> str:
    """The half-load member of the first sphere base with n contacts that can carry one."""
    from gfobench.problems import load_ratio

    for seed in range(50):
        name = f"sphere-n{n}-s{seed}-lr0.5"
        try:
            load_ratio.member(name)
        except ValueError:
            continue
        return name
    raise RuntimeError(f"no strictly feasible sphere grasp with {n} contacts in 50 seeds")


def single_solves(repeats: int) -> list[dict]:
    """One row per instance: ours, Clarabel's, Clarabel-direct's times and the ratio."""
    cases = [(name, lambda name=name: instances.build(name), 2)
             for name in ("twodisk-rest", "twodisk-w1", "twodisk-w2")]
    for n in SIZES:
        name = sphere_member(n)
        cases.append((name, lambda name=name: instances.build(name), n))
    rows = []
    for name, build, n in cases:
        measured = side_by_side(build, repeats)
        ours = measured["newton_s"]
        iterations = measured["iterations"]
        clarabel = measured["barrier:clarabel"]
        row = {"instance": name, "n": n, "iterations": iterations,
               "per_step_s": ours / max(iterations, 1), "clarabel_s": clarabel,
               "clarabel_direct_s": measured["barrier:clarabel-direct"]}
        for key, suffix, _ in REGIMES:
            row[key] = measured[key]
            row["ratio" + suffix] = None if clarabel is None else clarabel / measured[key]
        rows.append(row)
    return rows


#: the timed regimes of a single solve (:func:`side_by_side`): its key, the suffix of its
#: ratio column and the report's label
REGIMES = (("newton_s", "", "consecutive"), ("newton_built_s", "_built", "Grasp built"),
           ("newton_evicted_s", "_evicted", "caches evicted"),
           ("newton_cold_s", "_cold", "after Clarabel"))


def infeasible_solves(repeats: int) -> list[dict]:
    """One row per infeasible member: ``barrier:newton``'s median wall time and verdict
    beside ``margin:clarabel-direct``'s own solve time and ``barrier:newton-phase1``'s."""
    from gfobench.problems import load_ratio

    ids = ("barrier:newton", "margin:clarabel-direct", "barrier:newton-phase1")
    solvers = {i: get(i) for i in ids if i in available()}
    rows = []
    for n in INFEASIBLE_SIZES:
        base = sphere_member(n).rsplit("-lr", 1)[0]
        for ratio in INFEASIBLE_RATIOS:
            name = load_ratio.member_name(base, ratio)
            for solver in solvers.values():
                solver.solve(instances.build(name))
            times = {i: [] for i in solvers}
            verdicts = {i: set() for i in solvers}
            for _ in range(repeats):
                for i, solver in solvers.items():
                    grasp = instances.build(name)
                    start = time.perf_counter()
                    result = solver.solve(grasp)
                    elapsed = time.perf_counter() - start
                    own = i == "margin:clarabel-direct"
                    times[i].append(result.solve_time_s if own else elapsed)
                    verdicts[i].add(result.status)
            medians = {i: float(np.median(v)) for i, v in times.items()}
            direct = medians.get("margin:clarabel-direct")
            rows.append({"instance": name, "n": n, "ratio_load": ratio,
                         "newton_s": medians["barrier:newton"],
                         "clarabel_direct_s": direct,
                         "phase1_s": medians.get("barrier:newton-phase1"),
                         "verdicts": {i: sorted(v) for i, v in verdicts.items()},
                         "newton_over_direct": None if direct is None
                         else medians["barrier:newton"] / direct})
    return rows


def infeasible_slopes(rows: list[dict]) -> dict:
    """Per load ratio, the log-log slope of ``barrier:newton``'s time against n."""
    out = {}
    for ratio in INFEASIBLE_RATIOS:
        chosen = [r for r in rows if r["ratio_load"] == ratio]
        out[f"{ratio:g}"] = float(np.polyfit(np.log([r["n"] for r in chosen]),
                                             np.log([r["newton_s"] for r in chosen]), 1)[0])
    return out


#: Schur steps per timed call of the step-kernel rows, over n (at least STEPS_MIN)
STEPS_WORK = 20_000
STEPS_MIN = 20


def step_kernel_times(repeats: int) -> list[dict]:
    """One row per sphere member n = 4 … 256: the Schur step kernel's own time [s per
    step] at the member's start point (CPU time of one ``kernels.repeated_steps`` call
    over its steps, the median of ``repeats`` calls)."""
    rows = []
    for n in SIZES[1:]:
        grasp = instances.build(sphere_member(n))
        geo, GrT, wr, _, _, _ = kernels.prepare(grasp.record, grasp.models)
        t, _ = kernels.start_point(geo, GrT, wr)
        kappa = KAPPA_REL * float(np.min(grasp.fmin))
        count = max(STEPS_MIN, STEPS_WORK // n)
        kernels.repeated_steps(t, kappa, geo, GrT, 1)
        times = []
        for _ in range(repeats):
            start = time.thread_time()
            kernels.repeated_steps(t, kappa, geo, GrT, count)
            times.append((time.thread_time() - start) / count)
        rows.append({"instance": grasp.name, "n": n, "step_s": float(np.median(times))})
    return rows


def step_slope(rows: list[dict], key: str = "per_step_s") -> float:
    """Least-squares slope of log(rows' ``key``, a time per Newton step) against log n,
    n = 16 … 256."""
    chosen = [r for r in rows if r["instance"].startswith("sphere") and 16 <= r["n"] <= 256]
    x = np.log([r["n"] for r in chosen])
    y = np.log([r[key] for r in chosen])
    return float(np.polyfit(x, y, 1)[0])


def osqp_update_time(grasp, wrenches: np.ndarray) -> float:
    """Median time [s] of OSQP's ``update`` (the equality bounds −wr(w)) + ``solve`` of the
    pyramid QP min ½‖t‖² s.t. Gr t + wr = 0, inner 8-facet pyramids, along ``wrenches``."""
    import osqp
    import scipy.sparse as sp

    from gfobench.solvers import backend_settings
    from gfobench.solvers.pyramid import pyramid_rows

    rows = pyramid_rows(grasp, "inner", 8)
    equilibrium = grasp.equilibrium
    T = equilibrium.multiplier_map
    A = sp.vstack([sp.csc_matrix(equilibrium.Gr), rows.C]).tocsc()
    k = rows.C.shape[0]

    def bounds(w):
        wr = T.T @ w
        return np.concatenate([-wr, np.full(k, -np.inf)]), np.concatenate([-wr, -rows.g])

    problem = osqp.OSQP()
    lower, upper = bounds(wrenches[0])
    problem.setup(sp.identity(grasp.size, format="csc"), np.zeros(grasp.size), A, lower, upper,
                  verbose=False, warm_starting=True,
                  **backend_settings.tolerances("osqp", "default"))
    problem.solve()
    times = []
    for w in wrenches:
        lower, upper = bounds(w)
        start = time.perf_counter()
        problem.update(l=lower, u=upper)
        problem.solve()
        times.append(time.perf_counter() - start)
    return float(np.median(times))


def tracker_update_time(grasp, wrenches: np.ndarray) -> float:
    """Median time [s] of :meth:`Tracker.update` (the predictor) along ``wrenches``, as a
    control loop calls it (the method bound once, one wrench row per call)."""
    tracker = Tracker(grasp, wrenches[0])
    update = tracker.update
    clock = time.perf_counter
    times = np.empty(len(wrenches))
    for k in range(len(wrenches)):
        w = wrenches[k]
        start = clock()
        update(w)
        times[k] = clock() - start
    return float(np.median(times))


def tracking_times() -> dict:
    """Median update times [s] along w1 at 1 ms: :class:`Tracker` (the predictor), both
    laws through :func:`track` (its own per-update clock) and OSQP's warm update."""
    grasp = instances.build("twodisk-rest")
    times, wrenches = instances.load_profile("w1", 0.001)
    out = {"tracker": tracker_update_time(grasp, wrenches)}
    out |= {law: float(np.median(track(grasp, times, wrenches, law=law).update_time_s))
            for law in ("predictor", "paper")}
    out["osqp"] = osqp_update_time(grasp, wrenches)
    return out


def batch_rates(count: int, repeats: int = 5, seed: int = 0) -> dict:
    """Two-disk solves per second through solve_batch (Grasps in) and solve_arrays (a
    struct of arrays in), medians over ``repeats`` calls, with the checker's verdict on
    every force vector of the first call."""
    rng = np.random.default_rng(seed)
    base = instances.build("twodisk-rest")
    wrenches = np.zeros((count, 6))
    wrenches[:, 0] = rng.uniform(-3.0, 3.0, count)
    wrenches[:, 2] = -rng.uniform(0.0, 8.0, count)
    grasps = [base.with_wrench(w) for w in wrenches]
    arrays = {name: np.repeat(getattr(base, name)[None], count, axis=0) for name, _ in FIELDS}
    arrays["external_wrench"] = wrenches
    solve_batch(grasps[:10])
    results, grasps_s, arrays_s, build_s = [], [], [], []
    for _ in range(repeats):
        start = time.perf_counter()
        base.with_wrenches(wrenches)  # making the inputs: the count loads of one grasp
        build_s.append(time.perf_counter() - start)
        start = time.perf_counter()
        results.append(solve_batch(grasps))
        grasps_s.append(time.perf_counter() - start)
        start = time.perf_counter()
        soa = solve_arrays(base.models, **arrays)
        arrays_s.append(time.perf_counter() - start)
    result = results[0]
    passed = sum(check(g, t).passed for g, t, s in
                 zip(grasps, result.forces, result.status, strict=True) if s == "optimal")
    return {"count": count, "repeats": repeats,
            "optimal": int(np.sum(result.status == "optimal")),
            "checker_passed": int(passed),
            "agree": bool(np.array_equal(result.forces, soa.forces, equal_nan=True)),
            "grasps_per_s": count / float(np.median(grasps_s)),
            "arrays_per_s": count / float(np.median(arrays_s)),
            "loads_per_s": count / float(np.median(build_s)),
            "grasps_per_s_range": [count / max(grasps_s), count / min(grasps_s)],
            "arrays_per_s_range": [count / max(arrays_s), count / min(arrays_s)]}


def batch_mix_rates(count: int, repeats: int = 5, seed: int = 1) -> list[dict]:
    """Rows of solve_arrays rates [solves/s, CPU time of one core] for the structures the
    batch chooses kernels for: two-disk loads with 60 % overloads (vertical 14–30 N, the
    rest as in :func:`batch_rates`; the lane kernel and the procedure in compiled code)
    and hard n = 8 sphere grasps (the lane kernel of n hard contacts) under 0–1.5 times the
    half-load member's wrench. Medians over ``repeats`` calls; the statuses and the
    checker's verdict on every force vector of the first call (untimed)."""
    from gfobench.problems.grasp import split_records

    rng = np.random.default_rng(seed)
    rest = instances.build("twodisk-rest")
    wrenches = np.zeros((count, 6))
    wrenches[:, 0] = rng.uniform(-3.0, 3.0, count)
    heavy = rng.random(count) < 0.6
    wrenches[:, 2] = -np.where(heavy, rng.uniform(14.0, 30.0, count),
                               rng.uniform(0.0, 8.0, count))
    sphere = instances.build(sphere_member(8))
    cases = [("two-disk, 60 % overloads", rest, wrenches),
             (f"{sphere.name} (n = 8, hard)", sphere,
              sphere.external_wrench[None] * rng.uniform(0.0, 1.5, (count, 1)))]
    rows = []
    for label, base, loads in cases:
        grasps = base.with_wrenches(loads)
        records = np.stack([g.record for g in grasps])
        arrays = split_records(records, base.n_contacts)
        solve_arrays(base.models, **{k: v[:10] for k, v in arrays.items()})
        times, results = [], []
        for _ in range(repeats):
            start = time.process_time()
            results.append(solve_arrays(base.models, **arrays))
            times.append(time.process_time() - start)
        result = results[0]
        passed = sum(check(g, t).passed for g, t, s in
                     zip(grasps, result.forces, result.status, strict=True) if s == "optimal")
        rows.append({"case": label, "count": count,
                     "statuses": {s: int(np.sum(result.status == s))
                                  for s in np.unique(result.status)},
                     "checker_passed": int(passed),
                     "per_s": count / float(np.median(times)),
                     "per_s_range": [count / max(times), count / min(times)]})
    return rows


def _ms(seconds: float | None) -> str:
    return "—" if seconds is None else f"{seconds * 1e3:9.3f}"


def _ratio(value: float | None, width: int = 7, digits: int = 1) -> str:
    return "—".rjust(width) if value is None else f"{value:{width}.{digits}f}×"


def single_lines(figures: dict) -> list[str]:
    """The single-solve table: per instance the times [ms] of every regime with its ratio
    to Clarabel's own solve_time, and the step slope."""
    head = "".join(f"{label:>18}" for _, _, label in REGIMES)
    lines = ["single solves [ms]          n iters  per step   clarabel    direct" + head
             + "   (each: time, clarabel/time)"]
    for r in figures["single"]:
        cells = "".join(f"{_ms(r[key])}{_ratio(r['ratio' + suffix])} "
                        for key, suffix, _ in REGIMES)
        lines.append(f"{r['instance']:<24}{r['n']:>5}{r['iterations']:>6}"
                     f"{_ms(r['per_step_s'])}{_ms(r['clarabel_s'])}"
                     f"{_ms(r['clarabel_direct_s'])} {cells}")
    lines.append(f"time per Newton step: log-log slope {figures['step_slope']:.2f} "
                 "(n = 16 … 256)")
    return lines


def step_lines(figures: dict) -> list[str]:
    """The step kernel's rows: µs per step per n, and its slope."""
    cells = ", ".join(f"n = {r['n']} {r['step_s'] * 1e6:.2f}" for r in figures["step"])
    return [f"Schur step kernel alone [µs per step]: {cells}; log-log slope "
            f"{figures['step_kernel_slope']:.2f} (n = 16 … 256)"]


def infeasible_lines(figures: dict) -> list[str]:
    """The infeasible members' table and the slopes."""
    lines = ["infeasible members [ms]         n  newton  direct  phase1  newton/direct"
             "  verdicts (newton, direct, phase1)"]
    for r in figures["infeasible"]:
        verdicts = ", ".join("/".join(v) for v in r["verdicts"].values())
        lines.append(f"{r['instance']:<28}{r['n']:>5}{_ms(r['newton_s'])}"
                     f"{_ms(r['clarabel_direct_s'])}{_ms(r['phase1_s'])}   "
                     f"{_ratio(r['newton_over_direct'], 8, 2)}  {verdicts}")
    lines.append("barrier:newton on infeasible members: log-log slope "
                 + ", ".join(f"{s:.2f} (ratio {k})"
                             for k, s in figures["infeasible_slopes"].items())
                 + f" (n = {INFEASIBLE_SIZES[0]} … {INFEASIBLE_SIZES[-1]})")
    return lines


def tracking_lines(figures: dict) -> list[str]:
    """The tracking row: every update time beside OSQP's."""
    tracking = figures["tracking"]
    osqp = tracking["osqp"]
    return ["tracking update [µs]: " + ", ".join(
        f"{name} {tracking[name] * 1e6:.2f} ({osqp / tracking[name]:.1f}× faster than OSQP)"
        for name in ("tracker", "predictor", "paper"))
        + f"; OSQP update+solve {osqp * 1e6:.1f}"]


def batch_lines(figures: dict) -> list[str]:
    """The batch row."""
    batch = figures["batch"]
    low, high = batch["grasps_per_s_range"]
    return [f"batch: {batch['count']} two-disk grasps, {batch['optimal']} optimal, "
            f"{batch['checker_passed']} pass the checker; median of "
            f"{batch['repeats']} calls: {batch['grasps_per_s']:,.0f} solves/s from "
            f"Grasps ({low:,.0f}–{high:,.0f}), {batch['arrays_per_s']:,.0f} from arrays; "
            f"inputs built by with_wrenches: {batch['loads_per_s']:,.0f} loads/s"]


def batch_mix_lines(figures: dict) -> list[str]:
    """The batch-from-arrays rows of the mixed cases (overloads, hard n = 8)."""
    lines = []
    for r in figures["batch_mix"]:
        low, high = r["per_s_range"]
        statuses = ", ".join(f"{v} {k}" for k, v in r["statuses"].items())
        lines.append(f"batch from arrays, {r['case']}: {r['count']} grasps ({statuses}; "
                     f"{r['checker_passed']} optimal pass the checker): "
                     f"{r['per_s']:,.0f} solves/s CPU ({low:,.0f}–{high:,.0f})")
    return lines


def measure_single(args) -> dict:
    rows = single_solves(args.repeats)
    return {"single": rows, "step_slope": step_slope(rows)}


def measure_step(args) -> dict:
    rows = step_kernel_times(args.repeats)
    return {"step": rows, "step_kernel_slope": step_slope(rows, "step_s")}


def measure_infeasible(args) -> dict:
    rows = infeasible_solves(args.infeasible_repeats)
    return {"infeasible": rows, "infeasible_slopes": infeasible_slopes(rows)}


def measure_tracking(args) -> dict:
    return {"tracking": tracking_times()}


def measure_batch(args) -> dict:
    return {"batch": batch_rates(args.batch, args.batch_repeats)}


def measure_batch_mix(args) -> dict:
    return {"batch_mix": batch_mix_rates(args.batch, args.batch_repeats)}


#: the sections of a run, in order: (name, measure(args) → figures for the JSON, the
#: report's lines(all figures)); a new row of the script is one more entry
SECTIONS = (("single", measure_single, single_lines),
            ("step", measure_step, step_lines),
            ("infeasible", measure_infeasible, infeasible_lines),
            ("tracking", measure_tracking, tracking_lines),
            ("batch", measure_batch, batch_lines),
            ("batch_mix", measure_batch_mix, batch_mix_lines))
#: the sections' names, in order (``--only``)
SECTION_NAMES = tuple(name for name, _, _ in SECTIONS)


def report(figures: dict, names: tuple[str, ...] = SECTION_NAMES) -> str:
    """The figures of the sections ``names`` (default: every section) as a plain-text
    table."""
    return "\n".join(line for name, _, lines in SECTIONS if name in names
                     for line in lines(figures))


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=" ".join(__doc__.split("\n\n")[0].split()))
    parser.add_argument("--repeats", type=int, default=21,
                        help="solves per instance and regime of the single-solve rows (median)")
    parser.add_argument("--batch", type=int, default=100_000,
                        help="grasps per batch call of the batch rows")
    parser.add_argument("--batch-repeats", type=int, default=5,
                        help="batch calls per batch row (median)")
    parser.add_argument("--infeasible-repeats", type=int, default=5,
                        help="solves per infeasible member and solver (median)")
    parser.add_argument("--json", help="also write the figures to this file")
    parser.add_argument("--only", default=",".join(SECTION_NAMES),
                        help="the sections to run, comma-separated, of "
                             f"{', '.join(SECTION_NAMES)} (default: all)")
    args = parser.parse_args(argv)
    names = tuple(name.strip() for name in args.only.split(",") if name.strip())
    unknown = sorted(set(names) - set(SECTION_NAMES))
    if unknown or not names:
        parser.error(f"--only: unknown section {', '.join(unknown) or '(none)'}; the "
                     f"sections are {', '.join(SECTION_NAMES)}")
    figures: dict = {}
    for name, measure, _ in SECTIONS:
        if name in names:
            figures |= measure(args)
    print(report(figures, names))
    if args.json:
        with open(args.json, "w") as handle:
            json.dump(figures, handle, indent=2)


if __name__ == "__main__":
    main()
