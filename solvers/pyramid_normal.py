"""``pyramid-normal:highs``: the least total normal force on inscribed friction pyramids, as
an LP — the linearized counterpart of ``total-normal``.

``min cᵀt  s.t.  Gr t + wr = 0,  σ̃_r(t) ≤ 0`` with cᵀt = Σ_i n_i·p_i
(:func:`gfobench.problems.conic.normal_force_weights`), the rows σ̃ of
:func:`gfobench.solvers.pyramid.pyramid_rows` (``inner``, m = 8 facets by default, the
max-force ball by its inscribed linear bound) and the reduced equilibrium rows, solved by
HiGHS (highspy, its default LP algorithm). Inner pyramids lie inside the exact cones, so
every optimal t satisfies the exact constraints and the optimum is at least
``total-normal``'s (by a factor that shrinks with m).

Statuses: ``optimal`` (forces, objective Σ n_i·p_i), ``infeasible`` when HiGHS finds the
pyramid LP infeasible — about the pyramids only, so no certificate is attached (the exact
cones may still hold a solution, as for ``pyramid-lp`` with ``inner``) —, a wrench outside
range(G) ``infeasible`` with the certificate (u_out, 0), the time limit ``timeout``,
anything else ``failed``. No warm start; ``warm_start`` is ignored.
"""

from __future__ import annotations

import time
from importlib.metadata import PackageNotFoundError, version

import numpy as np

from gfobench.problems.conic import normal_force_weights

from . import backend_settings
from .backends import HIGHS
from .base import Result, Solver
from .common import outside_range
from .options import Option
from .pyramid import FACETS, pyramid_rows
from .pyramid_lp import pyramid_lp_highs


class PyramidNormal(Solver):
    """``pyramid-normal:highs``; option ``facets`` (4, 8 or 16)."""

    formulation = "pyramid-normal"
    backend = "highs"
    backends = {"highs": HIGHS}
    models = frozenset({"hard", "frictionless"})
    parameters = (Option("facets", int, 8, "facets m of every friction pyramid",
                         choices=FACETS),)

    def __init__(self, **options):
        super().__init__(**options)
        self.facets = self.options["facets"]

    @classmethod
    def backend_version(cls, **_) -> str | None:
        """highspy's version, or None when it is not installed."""
        try:
            return version(HIGHS.package)
        except PackageNotFoundError:
            return None

    def _solve(self, grasp, settings, warm_start, time_limit) -> Result:
        import highspy
        import scipy.sparse as sp

        start = time.perf_counter()
        if not grasp.equilibrium.in_range:
            return outside_range(self.id, grasp)
        rows = pyramid_rows(grasp, "inner", self.facets)
        A = sp.vstack([sp.csr_matrix(grasp.equilibrium.Gr), rows.C], format="csc")
        highs = pyramid_lp_highs(grasp, rows, A, normal_force_weights(grasp))
        for name, value in {**backend_settings.tolerances("highs", settings),
                            **backend_settings.time_limit_options("highs", time_limit),
                            **self.native_options()}.items():
            highs.setOptionValue(name, value)
        setup = time.perf_counter() - start
        highs.run()
        model_status = highs.getModelStatus()
        info = highs.getInfo()
        status, forces, objective = "failed", None, None
        if model_status == highspy.HighsModelStatus.kOptimal:
            forces = np.asarray(highs.getSolution().col_value)
            status, objective = "optimal", float(normal_force_weights(grasp) @ forces)
        elif model_status == highspy.HighsModelStatus.kInfeasible:
            status = "infeasible"
        elif model_status == highspy.HighsModelStatus.kTimeLimit:
            status = "timeout"
        return Result(
            self.id, grasp.name, status, forces=forces, objective=objective,
            iterations=int(info.simplex_iteration_count) + max(int(info.ipm_iteration_count), 0),
            setup_time_s=setup, solve_time_s=highs.getRunTime(),
            info={"raw_status": highs.modelStatusToString(model_status),
                  "rows": rows.n_rows, "facets": self.facets},
        )
