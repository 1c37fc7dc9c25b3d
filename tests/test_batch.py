"""Batch solving: every answer is the single solve's answer."""

from __future__ import annotations

import json
import os
import platform
import subprocess
import sys
from pathlib import Path

import numpy as np
import oracle
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gfobench.problems import instances
from gfobench.problems.check import SETTINGS_TOL, check
from gfobench.problems.io import load
from gfobench.solvers import get
from gfobench.solvers.newton import batch_kernels
from gfobench.solvers.newton.batch import (
    FIELDS,
    STATUSES,
    _status_index,
    kernel_for,
    solve_arrays,
    solve_batch,
)
from gfobench.solvers.newton.solver import BORDER_GAP, BOX_FLOOR, GRID_STEPS, SETTINGS_EPS


def mixed_grasps() -> list:
    """Built-ins, random loaded grasps of several model sequences (feasible and not), an
    overload (Proposition 3), a torque outside range(G) and a limit load (undetermined)."""
    rng = np.random.default_rng(7)
    grasps = [instances.build(name) for name in instances.builtin_names()]
    for k in range(40):
        models = ["hard", "soft", "frictionless"][: 1 + k % 3] * (1 + k % 2)
        grasps.append(oracle.loaded_grasp(k, models, float(rng.uniform(0.0, 12.0))))
    rest = instances.build("twodisk-rest")
    grasps += [rest.with_wrench((0, 0, -20.0, 0, 0, 0), "overloaded"),
               rest.with_wrench((0, 0, 0, 0.1, 0, 0), "torque-x"),
               rest.with_wrench((0, 0, -2 * 8.0 / np.sqrt(1.64), 0, 0, 0), "limit")]
    return grasps


def assert_single_answers(grasps, batch):
    """Every row of ``batch`` is ``barrier:newton``'s answer for its grasp: the same status,
    forces within 1e-10 of the largest force (bitwise and the same Newton steps from the
    general compiled loop, which runs the single solver's kernels; 5e-10 from a lane
    kernel, whose minimizer is more accurate than the single solver's at ``default``),
    NaN rows where there are none, and the checker passes them. Returns the statuses
    seen."""
    solver = get("barrier:newton")
    statuses = set()
    for k, grasp in enumerate(grasps):
        single = solver.solve(grasp)
        statuses.add(single.status)
        assert batch.status[k] == single.status, grasp.name
        general = kernel_for(grasp.models) is batch_kernels.solve_all
        if general:
            assert batch.iterations[k] == (single.iterations or 0)
        if single.forces is None:
            assert np.isnan(batch.forces[k]).all() and np.isnan(batch.objective[k])
            continue
        scale = np.max(np.abs(single.forces))
        error = np.max(np.abs(batch.forces[k, : grasp.size] - single.forces))
        assert error <= (1e-12 if general else 5e-10) * scale, grasp.name
        assert batch.objective[k] == pytest.approx(single.objective,
                                                   rel=1e-12 if general else 1e-9)
        assert check(grasp, batch.forces[k, : grasp.size]).passed
    return statuses


def test_batch_and_single_solves_agree():
    grasps = mixed_grasps()
    batch = solve_batch(grasps)
    assert batch.forces.shape == (len(grasps), max(g.size for g in grasps))
    assert assert_single_answers(grasps, batch) == {"optimal", "infeasible", "failed"}


def test_every_caller_shares_one_compiled_newton_step():
    """numba compiles a kernel once per argument types, read-only flags and literal
    constants included, and the Newton step is the costliest to compile: single solves (a
    Grasp's read-only record), Proposition 3's phase I (a border), the batch (read-only
    views), the records the two-hard batch packs for the general loop and the tracker's
    flat state all reach kkt_step with the same types, and every batch kernel hands the
    general loop (finish) read-only records."""
    from gfobench.solvers.newton import step_kernels
    from gfobench.solvers.newton.tracking import Tracker

    five, over = instances.build("fivefinger"), instances.build("fivefinger-lr2")
    for grasp in (five, over):
        get("barrier:newton").solve(grasp)
    solve_batch([five, over, instances.build("nosecone"), instances.build("twodisk-rest-lr2")])
    arrays = {name: getattr(five, name)[None] for name, _ in FIELDS}
    assert solve_arrays(list(five.models), **arrays).status[0] == "optimal"
    Tracker(five, five.external_wrench).update(1.01 * five.external_wrench)
    # numba's disk cache of each kernel: every signature compiled for this source, in this
    # process or before (a caller loaded from the cache registers none in the dispatcher)
    for kernel in (step_kernels.kkt_step, batch_kernels.finish):
        index = kernel._cache._cache_file._load_index()
        assert len({key[0] for key in index}) == 1, kernel  # (signature, target, …)


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 10_000), infeasible=st.floats(0.0, 1.0))
def test_two_hard_contacts_agree_with_the_single_solver(seed, infeasible):
    """The lane kernel (two hard contacts), with a share of overloads: random two-disk
    loads (feasible up to ≈ 8 N down, overloads 14–30 N) and random two-hard-contact grasps
    of the oracle under loads 0–40 N."""
    rng = np.random.default_rng(seed)
    count = 12
    wrenches = np.zeros((count, 6))
    wrenches[:, 0] = rng.uniform(-3.0, 3.0, count)
    heavy = rng.random(count) < infeasible
    wrenches[:, 2] = -np.where(heavy, rng.uniform(14.0, 30.0, count),
                               rng.uniform(0.0, 8.0, count))
    grasps = instances.build("twodisk-rest").with_wrenches(wrenches)
    grasps += [oracle.loaded_grasp(seed + k, ["hard", "hard"], float(rng.uniform(0.0, 40.0)))
               for k in range(4)]
    assert_single_answers(grasps, solve_batch(grasps))


def test_hard_lanes_agree_with_the_general_loop():
    """The lane kernel of n ≥ 3 hard contacts against the general compiled loop on the
    same records: random hard grasps n = 3 … 8 of the oracle under loads 0–60 N (feasible
    and infeasible) and a sphere member at 0–3 times its half load. The statuses equal
    the general loop's at ``default``, the optimal forces are within 1e-10 of the largest
    force of the general loop's at ``high`` (the tighter minimizer)."""
    rng = np.random.default_rng(3)
    grasps = [oracle.loaded_grasp(k, ["hard"] * (3 + k % 6), float(rng.uniform(0.0, 60.0)))
              for k in range(30)]
    sphere = instances.build("sphere-n8-s0-lr0.5")
    grasps += sphere.with_wrenches(sphere.external_wrench[None] * rng.uniform(0, 3, (10, 1)))
    statuses = set()
    for n in sorted({g.n_contacts for g in grasps}):
        group = [g for g in grasps if g.n_contacts == n]
        models = group[0].models
        assert kernel_for(models) is not batch_kernels.solve_all
        records = np.stack([g.record for g in group])
        lanes = solve_batch(group)
        codes, _, _, _ = general(records, models, "default")
        _, forces, _, _ = general(records, models, "high")
        assert np.array_equal(lanes.status, STATUSES[_status_index(codes)])
        optimal = lanes.status == "optimal"
        scale = np.max(np.abs(forces[optimal]), axis=1)
        error = np.max(np.abs(lanes.forces[optimal] - forces[optimal]), axis=1)
        assert np.all(error <= 1e-10 * scale)
        statuses |= set(lanes.status)
    assert statuses >= {"optimal", "infeasible"}


def general(records, models, level):
    """The general compiled loop on ``records`` at accuracy ``level`` (default options),
    read-only as every batch's records (the loop's one compiled specialization)."""
    records = records.view()
    records.setflags(write=False)
    return batch_kernels.solve_all(records, models, 1e-2, SETTINGS_EPS[level], 10.0, 4, 200,
                                   10.0, GRID_STEPS, BOX_FLOOR,
                                   max(1e-6, 10.0 * SETTINGS_TOL[level]), BORDER_GAP, True)


#: grasps whose force limits span 1e3 and more (tests/data/wide): the procedure ends
#: undetermined or its Newton systems fail on some, and phase I decides
WIDE = sorted((Path(__file__).parent / "data" / "wide").glob("*.json"))


def test_the_batch_falls_back_to_phase_i_as_the_single_solver_does():
    """Every verdict, force vector and step count is the single solver's, with the fallback
    (phase I decides where the procedure ends undetermined) and without it."""
    grasps = [load(path) for path in WIDE]
    for options, spec in (({}, "barrier:newton"),
                          ({"fallback": False}, "barrier:newton[fallback=false]")):
        batch = solve_batch(grasps, **options)
        for k, grasp in enumerate(grasps):
            single = get(spec).solve(grasp)
            assert batch.status[k] == single.status, (spec, grasp.name, single.info)
            assert batch.iterations[k] == single.iterations
            if single.status == "optimal":
                assert np.array_equal(batch.forces[k, : grasp.size], single.forces)
    assert "failed" in solve_batch(grasps, fallback=False).status
    assert "failed" not in solve_batch(grasps).status


def test_struct_of_arrays_input():
    base = instances.build("twodisk-rest")
    loads = np.linspace(0.0, 11.0, 12)
    wrenches = np.zeros((len(loads), 6))
    wrenches[:, 2] = -loads
    arrays = {name: np.repeat(getattr(base, name)[None], len(loads), axis=0)
              for name, _ in FIELDS}
    arrays["external_wrench"] = wrenches
    result = solve_arrays(base.models, **arrays)
    assert list(result.status) == ["optimal"] * len(loads)
    for k, w in enumerate(wrenches):
        single = get("barrier:newton").solve(base.with_wrench(w))
        assert np.allclose(result.forces[k], single.forces, rtol=0, atol=1e-10 * 10.0)
    assert arrays["external_wrench"].flags.writeable, "the caller's arrays stay writable"


def test_an_empty_batch():
    result = solve_batch([])
    assert result.status.shape == (0,) and result.forces.shape[0] == 0


def test_options_reach_the_batch():
    grasp = instances.build("twodisk-w1")
    loose, tight = (solve_batch([grasp], settings=p) for p in ("low", "high"))
    assert loose.iterations[0] <= tight.iterations[0]
    wide = solve_batch([grasp], kappa_rel=2.0)
    assert wide.status[0] == "optimal"
    assert np.allclose(wide.forces[0], tight.forces[0], atol=1e-9)


def test_struct_of_arrays_refuses_a_wrong_shape():
    base = instances.build("twodisk-rest")
    arrays = {name: np.repeat(getattr(base, name)[None], 3, axis=0) for name, _ in FIELDS}
    arrays["fmin"] = arrays["fmin"][:, :1]
    with pytest.raises(ValueError, match=r"fmin must have shape \(3, 2\)"):
        solve_arrays(base.models, **arrays)
    with pytest.raises(ValueError, match="settings must be one of"):
        solve_batch([base], settings="fast")


PLAIN = """
import json
import numpy as np
from gfobench.problems import instances
from gfobench.solvers.newton.batch import solve_batch
rest = instances.build("twodisk-rest")
loads = rest.with_wrenches([[1.0, 0, -5.0, 0, 0, 0], [0, 0, -20.0, 0, 0, 0],
                            [0, 0, 0, 0.1, 0, 0]])
batch = solve_batch(loads + [instances.build("nosecone"), instances.build("sphere-n4-s0-lr0.5")])
print(json.dumps([batch.status.tolist(), np.nan_to_num(batch.forces, nan=-1.0).tolist(),
                  batch.iterations.tolist()]))
"""


def test_compiled_and_plain_numpy_batches_agree():
    """The batch kernels (the lane kernels of two and of n hard contacts, the general
    loop, the procedure) are one source: with NUMBA_DISABLE_JIT=1 they run as numpy and
    give the same answers."""
    runs = {}
    for jit in ("0", "1"):
        env = dict(os.environ, NUMBA_DISABLE_JIT=jit)
        done = subprocess.run([sys.executable, "-c", PLAIN], env=env, capture_output=True,
                              text=True, check=True)
        runs[jit] = json.loads(done.stdout.strip().splitlines()[-1])
    (status, forces, steps), (status1, forces1, steps1) = runs["0"], runs["1"]
    assert status == status1 and status[:3] == ["optimal", "infeasible", "infeasible"]
    assert steps == steps1
    np.testing.assert_allclose(forces, forces1, rtol=0, atol=1e-12)


VECTORIZED = """
import re
import numpy as np
from gfobench.solvers.newton import hard_lane_kernels as H, lane_kernels
X = np.ones(lane_kernels.ROWS * lane_kernels.BLOCK)
S = np.ones(lane_kernels.STATE * lane_kernels.BLOCK)
lane_kernels._bisect(X, S, S.copy(), lane_kernels.BLOCK)
lane_kernels._newton(X, S, S.copy(), lane_kernels.BLOCK)
n, B = 3, H.BLOCK
rows = lambda k: np.ones(k * B)
H._derivatives(rows(3 * n), rows(3 * n), rows(3 * n), rows(n), rows(n), rows(n), rows(1), n,
               B, rows(6 * n), rows(3 * n), rows(1), np.ones(B, dtype=np.bool_))
H._direction(rows(3 * n), rows(6 * n), rows(3 * n), rows(6), n, B, rows(3 * n))
H._solve(rows(H.PACKED), rows(6), B)
for kernel in (lane_kernels._bisect, lane_kernels._newton, H._derivatives, H._direction,
               H._solve):
    asm = kernel.inspect_asm(kernel.signatures[0])
    print(kernel.__module__.rsplit(".", 1)[1] + "." + kernel.__name__,
          len(re.findall(r"\\bv?sqrtpd\\b", asm)), len(re.findall(r"\\bv?mulpd\\b", asm)))
"""


@pytest.mark.skipif(platform.machine() not in ("x86_64", "AMD64"), reason="x86 assembly")
def test_the_lane_loops_compile_to_packed_arithmetic(tmp_path):
    """LLVM vectorizes the lane loops: their machine code takes square roots of packed
    doubles (sqrtpd), which scalar code never does, or, where a loop takes no root,
    multiplies packed doubles (mulpd). The n-hard lanes' derivative loop, direction and
    6×6 solve had neither while their indices were signed (hard_lane_kernels._lane). A
    fresh cache: numba shows no assembly of cached code."""
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path), NUMBA_DISABLE_JIT="0")
    done = subprocess.run([sys.executable, "-c", VECTORIZED], env=env, capture_output=True,
                          text=True, check=True)
    packed = {name: (int(roots), int(products)) for name, roots, products in
              (line.split() for line in done.stdout.strip().splitlines())}
    assert packed["lane_kernels._bisect"][0] > 0 and packed["lane_kernels._newton"][0] > 0
    assert packed["hard_lane_kernels._derivatives"][0] > 0
    assert packed["hard_lane_kernels._direction"][1] > 0
    assert packed["hard_lane_kernels._solve"][1] > 0
