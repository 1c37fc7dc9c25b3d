"""The paper's method: the barrier cost's Newton solver, its batch and tracking forms.

- :mod:`.solver` — ``barrier:newton`` and ``barrier:newton-phase1`` (one grasp at a time),
- :mod:`.batch` — many grasps in one compiled loop (:func:`solve_batch`, :func:`solve_arrays`),
- :mod:`.tracking` — the optimum along a wrench sequence (:func:`track`, §5's laws),
- :mod:`.kernels`, :mod:`.phase1_kernels`, :mod:`.tracking_kernels` — the compiled cores.

Everything else in :mod:`gfobench.solvers` is a baseline the method is compared with.
"""

from .batch import BatchResult, solve_arrays, solve_batch
from .solver import BarrierNewton, BarrierNewtonPhase1
from .tracking import LAWS, Tracking, track

__all__ = ["LAWS", "BarrierNewton", "BarrierNewtonPhase1", "BatchResult", "Tracking",
           "solve_arrays", "solve_batch", "track"]
