"""Evaluate σ and V for a whole grasp (numpy; for the checker and Python-side callers).

Solvers with compiled inner loops gather the same per-model arrays themselves and call
the kernels of :mod:`sigma` and :mod:`cost` directly.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import sigma
from .contacts import CONSTRAINTS, FRICTIONLESS, HARD, SOFT, friction_alpha
from .cost import contact_cost
from .grasp import Grasp


@dataclass(frozen=True)
class ModelGroup:
    """The contacts of one model: their indices and the t-indices of their components.

    Attributes
    ----------
    model : model code; contacts : (k,) contact indices; columns : (k, d) indices into t.
    """

    model: int
    contacts: np.ndarray
    columns: np.ndarray


def model_groups(grasp: Grasp) -> list[ModelGroup]:
    """One :class:`ModelGroup` per model present, in model-code order."""
    groups = []
    for model in (HARD, SOFT, FRICTIONLESS):
        idx = np.flatnonzero(grasp.models == model)
        if idx.size:
            d = {HARD: 3, SOFT: 4, FRICTIONLESS: 1}[model]
            columns = grasp.offsets[idx][:, None] + np.arange(d)[None, :]
            groups.append(ModelGroup(model, idx, columns))
    return groups


def group_sigma(grasp: Grasp, group: ModelGroup, X: np.ndarray):
    """σ, ∂σ, ∂²σ of one group at its components X (k, d) (see :mod:`sigma`)."""
    i = group.contacts
    if group.model == HARD:
        return sigma.sigma_hard(
            X, grasp.normals[i], friction_alpha(grasp.mu[i]), grasp.fmin[i], grasp.fmax[i]
        )
    if group.model == SOFT:
        mu = grasp.mu[i]
        return sigma.sigma_soft(
            X, grasp.normals[i], friction_alpha(mu), grasp.fmin[i], grasp.fmax[i],
            grasp.torsion[i] / mu,
        )
    return sigma.sigma_frictionless(X, grasp.fmin[i], grasp.fmax[i])


def constraint_values(grasp: Grasp, t: np.ndarray) -> np.ndarray:
    """Every σ_ij at t, shape (n, 3) [N]; NaN past a model's constraint count."""
    out = np.full((grasp.n_contacts, 3), np.nan)
    for group in model_groups(grasp):
        S, _, _ = group_sigma(grasp, group, np.asarray(t)[group.columns])
        out[group.contacts, : S.shape[1]] = S
    return out


def barrier_cost(grasp: Grasp, t: np.ndarray, kappa: float = 0.0):
    """V_κ(t) with its gradient (len(t),) and the Hessian blocks of each group.

    Returns
    -------
    V : float (+∞ outside the interior when κ = 0);  g : (len(t),);
    blocks : list of (group, (k, d, d) Hessian blocks).
    """
    t = np.asarray(t, dtype=float)
    V = 0.0
    g = np.zeros_like(t)
    blocks = []
    for group in model_groups(grasp):
        J = CONSTRAINTS[group.model]
        S, D, Hs = group_sigma(grasp, group, t[group.columns])
        W = np.ascontiguousarray(grasp.weights[group.contacts, :J])
        Vk, gk, Hk = contact_cost(S, D, Hs, W, kappa)
        V += float(np.sum(Vk))
        g[group.columns] = gk
        blocks.append((group, Hk))
    return V, g, blocks
