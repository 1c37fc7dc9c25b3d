"""Helpers shared by the model, instance and analysis tests: random grasps of every
contact model, in general position or degenerate (coincident or collinear contacts), and
the margin problem solved with Clarabel's own API."""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from hypothesis import strategies as st

from gfobench.problems import Contact, Grasp
from gfobench.problems.conic import ConicData, conic_constraints
from gfobench.problems.contacts import MODELS

LAYOUTS = ("general", "coincident", "collinear")


def random_grasp(rng: np.random.Generator, models: list[str], layout: str = "general") -> Grasp:
    """A grasp with one contact per entry of ``models`` (SI units, w = 0, no hand).

    ``layout``: ``general`` (points in a 0.2 m cube), ``coincident`` (every contact at one
    point) or ``collinear`` (points on one line).
    """
    n = len(models)
    if layout == "coincident":
        positions = np.tile(rng.uniform(-0.1, 0.1, 3), (n, 1))
    elif layout == "collinear":
        positions = rng.uniform(-0.1, 0.1, 3) + np.outer(rng.uniform(-1, 1, n), rng.normal(size=3))
    else:
        positions = rng.uniform(-0.1, 0.1, (n, 3))
    normals = rng.normal(size=(n, 3))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    contacts = []
    for model, c, nrm in zip(models, positions, normals, strict=True):
        contacts.append(
            Contact(
                position=tuple(c),
                normal=tuple(nrm),
                model=model,
                mu=None if model == "frictionless" else float(rng.uniform(0.2, 1.5)),
                fmin=float(rng.uniform(0.5, 2.0)),
                fmax=float(rng.uniform(5.0, 30.0)),
                weights=tuple(rng.uniform(0.5, 2.0, 2 if model == "frictionless" else 3)),
                torsion_coefficient=float(rng.uniform(0.001, 0.01)) if model == "soft" else None,
            )
        )
    reference = rng.uniform(-0.05, 0.05, 3)
    return Grasp.from_contacts("random", contacts, tuple(reference))


@st.composite
def grasps(draw, min_contacts: int = 1, max_contacts: int = 5, layouts=LAYOUTS) -> Grasp:
    """Random grasps mixing the three contact models."""
    models = draw(st.lists(st.sampled_from(MODELS), min_size=min_contacts, max_size=max_contacts))
    layout = draw(st.sampled_from(layouts))
    seed = draw(st.integers(0, 2**32 - 1))
    return random_grasp(np.random.default_rng(seed), models, layout)


def clarabel_margin(grasp: Grasp) -> tuple[float, ConicData, np.ndarray]:
    """max s s.t. G t + w = 0, σ_ij(t) + s ≤ 0, solved with Clarabel's own API on the
    conic data: (s* [N], the conic data, the duals z)."""
    import clarabel

    data = conic_constraints(grasp, margin="shared")
    q = np.zeros(data.n_var)
    q[data.n_t] = -1.0
    options = clarabel.DefaultSettings()
    options.verbose = False
    solution = clarabel.DefaultSolver(
        sp.csc_matrix((data.n_var, data.n_var)), q, data.A, data.b, data.clarabel_cones(),
        options,
    ).solve()
    assert solution.status == clarabel.SolverStatus.Solved
    return float(solution.x[data.n_t]), data, np.asarray(solution.z)
