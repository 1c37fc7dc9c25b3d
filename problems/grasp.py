"""The grasp model: an immutable :class:`Grasp`, stored as arrays over its contacts.

Everything is in SI units (m, N, N·m). ``p_i`` is the force contact i applies to the object,
``n_i`` the unit normal pointing into the object. The file format lives in
:mod:`gfobench.problems.io`; this module knows nothing of files.
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from functools import cache, cached_property
from typing import TYPE_CHECKING

import numpy as np

from . import equilibrium
from .contacts import CONSTRAINTS, FRICTIONLESS, MODEL_CODES, MODELS, SOFT

#: the cached and stored attributes of a grasp that depend on its external wrench
_WRENCH_DEPENDENT = frozenset({"external_wrench", "record", "equilibrium", "content_hash"})


def _frozen(values, shape=None, dtype=float) -> np.ndarray:
    array = np.array(values, dtype=dtype)
    if shape is not None:
        array = array.reshape(shape)
    array.setflags(write=False)
    return array


#: the float fields of a grasp in the order of its record (:attr:`Grasp.record`): name,
#: trailing shape, and whether the field has one row per contact
RECORD_FIELDS = (("positions", (3,), True), ("normals", (3,), True), ("mu", (), True),
                 ("fmin", (), True), ("fmax", (), True), ("weights", (3,), True),
                 ("torsion", (), True), ("reference_point", (3,), False),
                 ("external_wrench", (6,), False))


@cache
def record_layout(n: int) -> tuple[tuple[str, int, tuple[int, ...]], ...]:
    """(field, start, shape) of every float field in the record of a grasp with n
    contacts; the record's length is the last start plus the last size (13 n + 9).
    Computed once per n (every Grasp's construction reads it)."""
    layout, start = [], 0
    for name, trailing, per_contact in RECORD_FIELDS:
        shape = ((n,) if per_contact else ()) + trailing
        layout.append((name, start, shape))
        start += math.prod(shape)
    return tuple(layout)


@cache
def record_length(n: int) -> int:
    """The length of the record of a grasp with n contacts (13 n + 9)."""
    _, start, shape = record_layout(n)[-1]
    return start + math.prod(shape)


@cache
def _record_slots(n: int) -> tuple[tuple[str, int, int, tuple[int, ...] | None], ...]:
    """(field, start, stop, shape) of :func:`record_layout` (n contacts), shape None for a
    one-dimensional field (its slice of the record needs no reshape)."""
    return tuple((name, start, start + math.prod(shape), shape if len(shape) > 1 else None)
                 for name, start, shape in record_layout(n))


@cache
def _field_slots(n: int) -> dict[str, tuple[int, int, tuple[int, ...] | None]]:
    """:func:`_record_slots` by field name: (start, stop, shape)."""
    return {name: (start, stop, shape) for name, start, stop, shape in _record_slots(n)}


@cache
def _record_sizes(n: int) -> list[int]:
    """The number of floats of every field of :func:`record_layout` (n contacts); the
    caller only compares with it."""
    return [stop - start for _, start, stop, _ in _record_slots(n)]


def split_records(records: np.ndarray, n: int) -> dict[str, np.ndarray]:
    """The fields of N stacked records (N, 13 n + 9) of grasps with n contacts, as views
    (N, *shape) — the struct of arrays of a batch."""
    N = records.shape[0]
    return {name: records[:, start:start + int(np.prod(shape))].reshape((N, *shape))
            for name, start, shape in record_layout(n)}


@dataclass(frozen=True, eq=False)
class Hand:
    """The hand's kinematics and inertias (always SI, never unit-converted).

    Attributes
    ----------
    jacobian : (len(t), q) hand Jacobian J in the world frame, rows in t's order.
    joint_inertia : (q, q) M_h, or None (identity).
    object_inertia : (6, 6) M_o, or None (identity).
    """

    jacobian: np.ndarray
    joint_inertia: np.ndarray | None = None
    object_inertia: np.ndarray | None = None

    def __post_init__(self):
        object.__setattr__(self, "jacobian", _frozen(self.jacobian))
        for name in ("joint_inertia", "object_inertia"):
            value = getattr(self, name)
            if value is not None:
                object.__setattr__(self, name, _frozen(value))

    def __reduce__(self):
        """Pickle by the constructor's fields (arrays come back read-only)."""
        return (Hand, (self.jacobian, self.joint_inertia, self.object_inertia))

    @property
    def M_h(self) -> np.ndarray:
        """Joint inertia (q, q), identity when not given."""
        q = self.jacobian.shape[1]
        return np.eye(q) if self.joint_inertia is None else np.asarray(self.joint_inertia)

    @property
    def M_o(self) -> np.ndarray:
        """Object inertia (6, 6), identity when not given."""
        return np.eye(6) if self.object_inertia is None else np.asarray(self.object_inertia)


@dataclass(frozen=True)
class Contact:
    """One contact, as a read-only view of a :class:`Grasp` (SI units)."""

    position: tuple[float, ...]
    normal: tuple[float, ...]
    model: str
    mu: float | None
    fmin: float
    fmax: float
    weights: tuple[float, ...]
    torsion_coefficient: float | None = None


@dataclass(frozen=True, eq=False, init=False)
class Grasp:
    """A grasp and the wrench acting on its object.

    Attributes (n contacts, arrays read-only)
    -----------------------------------------
    name : instance name.
    positions : (n, 3) contact points c_i [m].
    normals : (n, 3) unit inward normals n_i.
    models : (n,) int model codes (0 hard, 1 soft, 2 frictionless).
    mu : (n,) friction coefficients (NaN for frictionless contacts).
    fmin, fmax : (n,) minimum normal force and maximum force [N].
    weights : (n, 3) cost weights ω_ij (NaN past a model's constraint count).
    torsion : (n,) torsion coefficients μ_τ [m] (NaN unless soft).
    reference_point : (3,) o [m].
    external_wrench : (6,) w about o [N, N·m].
    hand : optional :class:`Hand`.
    record : (13 n + 9,) every float field above in one read-only block, in the order of
        :data:`RECORD_FIELDS` (the fields are views of it), so that a batch of grasps
        stacks by one copy per grasp.
    structure : the contact model codes as a tuple, set once at construction (shared by
        :meth:`with_wrenches`): the key of what is chosen per structure, such as a
        solver's compiled fast path (an attribute, not a cached property: the first read
        of a ``functools.cached_property`` takes a lock, ≈ 1–3 µs of a µs solve).
    """

    name: str
    positions: np.ndarray
    normals: np.ndarray
    models: np.ndarray
    mu: np.ndarray
    fmin: np.ndarray
    fmax: np.ndarray
    weights: np.ndarray
    torsion: np.ndarray
    reference_point: np.ndarray
    external_wrench: np.ndarray
    hand: Hand | None
    record: np.ndarray = field(init=False, repr=False)
    structure: tuple[int, ...] = field(init=False, repr=False)

    def __init__(self, name: str, positions, normals, models, mu, fmin, fmax, weights,
                 torsion, reference_point=(0.0, 0.0, 0.0),
                 external_wrench=(0.0, 0.0, 0.0, 0.0, 0.0, 0.0), hand: Hand | None = None):
        """The grasp of the attributes above (array-likes of those shapes, SI units): the
        float fields are copied into one read-only :attr:`record` whose views they
        become (each when first read, :meth:`__getattr__`), ``models`` into a read-only
        int64 array. Written out rather than generated by the dataclass (whose frozen
        ``__init__`` sets each field through ``object.__setattr__`` and then a
        ``__post_init__`` reads them back): a grasp built from another's arrays took
        13.9–15.2 µs that way, 10.3–11.0 µs written out with its views, 7.2 µs with the
        views made when first read (docs/newton.md)."""
        codes = np.array(models, dtype=np.int64)
        n = len(codes)
        if codes.shape != (n,):
            raise ValueError(f"models must have shape ({n},), not {codes.shape}")
        codes.setflags(write=False)
        values = (positions, normals, mu, fmin, fmax, weights, torsion, reference_point,
                  external_wrench)
        parts = [value.ravel() if isinstance(value, np.ndarray) else np.ravel(value)
                 for value in values]
        if [part.size for part in parts] != _record_sizes(n):
            # a field of the wrong size: the error numpy's reshape gives for it
            parts = [np.asarray(value, dtype=float).reshape(shape).ravel()
                     for value, (_, _, shape) in zip(values, record_layout(n), strict=True)]
        record = np.concatenate(parts, dtype=float)
        record.setflags(write=False)
        vars(self).update(name=name, models=codes, hand=hand, record=record,
                          structure=tuple(codes.tolist()))

    # hidden from type checkers, which would otherwise accept any attribute name
    if not TYPE_CHECKING:
        def __getattr__(self, name: str) -> np.ndarray:
            """A float field (``positions`` … ``external_wrench``): its view of
            :attr:`record`, made when the field is first read and kept. The constructor
            makes none, since a solve from the record (``barrier:newton``'s) reads none of
            them: the nine views were 2.5 µs of a construction's 10 µs (docs/newton.md)."""
            state = vars(self)
            record = state.get("record")
            slot = None if record is None else _field_slots(len(state["models"])).get(name)
            if slot is None:
                raise AttributeError(
                    f"{type(self).__name__!r} object has no attribute {name!r}")
            start, stop, shape = slot
            view = record[start:stop] if shape is None else record[start:stop].reshape(shape)
            state[name] = view
            return view

    # -- construction -------------------------------------------------------------------
    @classmethod
    def from_contacts(
        cls,
        name: str,
        contacts: list[Contact] | tuple[Contact, ...],
        reference_point=(0.0, 0.0, 0.0),
        external_wrench=(0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
        hand: Hand | None = None,
    ) -> Grasp:
        """Build a grasp from :class:`Contact` records (SI units)."""
        n = len(contacts)
        weights = np.full((n, 3), np.nan)
        for i, c in enumerate(contacts):
            weights[i, : len(c.weights)] = c.weights
        return cls(
            name=name,
            positions=np.array([c.position for c in contacts], dtype=float),
            normals=np.array([c.normal for c in contacts], dtype=float),
            models=np.array([MODEL_CODES[c.model] for c in contacts], dtype=np.int64),
            mu=np.array([np.nan if c.mu is None else c.mu for c in contacts]),
            fmin=np.array([c.fmin for c in contacts], dtype=float),
            fmax=np.array([c.fmax for c in contacts], dtype=float),
            weights=weights,
            torsion=np.array([
                np.nan if c.torsion_coefficient is None else c.torsion_coefficient
                for c in contacts
            ]),
            reference_point=reference_point,
            external_wrench=external_wrench,
            hand=hand,
        )

    def with_wrench(self, external_wrench, name: str | None = None) -> Grasp:
        """The same grasp under another external wrench (6,) [N, N·m]."""
        return replace(self, external_wrench=external_wrench, name=name or self.name)

    def with_wrenches(self, wrenches, names: Sequence[str] | None = None) -> list[Grasp]:
        """The same grasp under each of N external wrenches, cheaply: one grasp per row of
        ``wrenches`` (N, 6) [N, N·m], named ``names[k]`` (default: this grasp's name).

        Each grasp shares this one's read-only geometry arrays (positions, normals,
        models, μ, force limits, weights, torsion, reference point, hand) and what is
        derived from them alone (offsets, G, the grasp length, the wrench scale); only the
        record is copied, with the wrench in its last 6 numbers, and ``external_wrench``
        is a view of it. What depends on the wrench (``equilibrium``, ``content_hash``) is
        computed when first asked for, as for any grasp. Equal to ``with_wrench`` row by
        row (``==``, ``content_hash``).
        """
        W = np.asarray(wrenches, dtype=float)
        if W.ndim != 2 or W.shape[1] != 6:
            raise ValueError(f"wrenches must have shape (N, 6), not {W.shape}")
        if names is not None and len(names) != len(W):
            raise ValueError(f"{len(names)} names for {len(W)} wrenches")
        records = np.repeat(self.record[None, :], len(W), axis=0)
        records[:, -6:] = W
        records.setflags(write=False)
        _ = self.offsets, self.G, self.scale  # computed once, shared by every new grasp
        for field_name, *_ in _record_slots(self.n_contacts):
            getattr(self, field_name)  # the views of the geometry every new grasp shares
        shared = {key: value for key, value in vars(self).items()
                  if key not in _WRENCH_DEPENDENT}
        new = object.__new__
        out = []
        for k, (record, wrench) in enumerate(zip(list(records), list(records[:, -6:]),
                                                 strict=True)):
            grasp = new(Grasp)
            state = grasp.__dict__
            state.update(shared)
            state["record"] = record
            state["external_wrench"] = wrench
            if names is not None:
                state["name"] = names[k]
            out.append(grasp)
        return out

    # -- views --------------------------------------------------------------------------
    @property
    def n_contacts(self) -> int:
        """The number of contacts n."""
        return len(self.models)

    @property
    def contacts(self) -> tuple[Contact, ...]:
        """Per-contact views (SI units)."""
        out = []
        for i in range(self.n_contacts):
            code = int(self.models[i])
            out.append(
                Contact(
                    position=tuple(map(float, self.positions[i])),
                    normal=tuple(map(float, self.normals[i])),
                    model=MODELS[code],
                    mu=None if code == FRICTIONLESS else float(self.mu[i]),
                    fmin=float(self.fmin[i]),
                    fmax=float(self.fmax[i]),
                    weights=tuple(map(float, self.weights[i, : CONSTRAINTS[code]])),
                    torsion_coefficient=float(self.torsion[i]) if code == SOFT else None,
                )
            )
        return tuple(out)

    @property
    def model_names(self) -> set[str]:
        """The contact models present in the grasp."""
        return {MODELS[int(c)] for c in np.unique(self.models)}

    @cached_property
    def offsets(self) -> np.ndarray:
        """(n + 1,) start index of each contact in t; ``offsets[-1]`` is len(t)."""
        return equilibrium.contact_offsets(self.models)

    @property
    def size(self) -> int:
        """len(t)."""
        return int(self.offsets[-1])

    @cached_property
    def G(self) -> np.ndarray:
        """Grasp matrix (6, len(t)) about the reference point."""
        return equilibrium.grasp_matrix(self.positions, self.normals, self.models,
                                        self.reference_point)

    @cached_property
    def length(self) -> float:
        """The grasp's length L [m] (torque rows are divided by it for residuals)."""
        return float(equilibrium.grasp_length(self.positions, self.reference_point))

    @cached_property
    def scale(self) -> np.ndarray:
        """Row scaling (6,): ones for forces, 1/L for torques."""
        return equilibrium.wrench_scale(self.length)

    @cached_property
    def force_scale(self) -> float:
        """The grasp's force scale [N]: its largest fmax. What is judged in newtons and
        not per contact (a margin s*, a gap between margins, the size of a force vector)
        is relative to it, so that the same grasp in other force units is judged the same
        (the checker's own tolerances are per contact, relative to each fmax_i)."""
        return float(np.max(self.fmax))

    @property
    def G_scaled(self) -> np.ndarray:
        """G with its torque rows divided by L."""
        return self.G * self.scale[:, None]

    @cached_property
    def equilibrium(self) -> Equilibrium:
        """The row-reduced equilibrium system (see :class:`Equilibrium`)."""
        rank, Gr, wr, t_p, residual, u_out, T = equilibrium.reduce_equilibrium(
            self.G, self.external_wrench, self.scale
        )
        return Equilibrium(int(rank), Gr, wr, t_p, float(residual), u_out, T)

    def components(self, t: np.ndarray) -> list[np.ndarray]:
        """Split t (len(t),) into per-contact arrays."""
        o = self.offsets
        return [np.asarray(t[o[i] : o[i + 1]]) for i in range(self.n_contacts)]

    def component_labels(self) -> list[tuple[str, str]]:
        """(label, unit) of every component of t, in order: ``p<i>.x``, ``p<i>.y``,
        ``p<i>.z`` [N] of a hard or soft contact i, a soft contact's torsion ``m<i>``
        [N·m], a frictionless contact's normal force magnitude ``lambda<i>`` [N]."""
        labels = []
        for i, code in enumerate(self.models.tolist()):
            if code == FRICTIONLESS:
                labels.append((f"lambda{i}", "N"))
                continue
            labels += [(f"p{i}.{axis}", "N") for axis in "xyz"]
            if code == SOFT:
                labels.append((f"m{i}", "N·m"))
        return labels

    def contact_forces(self, t: np.ndarray) -> list[list[float]]:
        """The output form of t: per contact the force vector (3 numbers; λn for a
        frictionless contact), a soft contact a 4th, the torsion [N, N·m]."""
        out = []
        for i, x in enumerate(self.components(t)):
            if self.models[i] == FRICTIONLESS:
                out.append([float(v) for v in x[0] * self.normals[i]])
            else:
                out.append([float(v) for v in x])
        return out

    def t_from_contact_forces(self, forces) -> np.ndarray:
        """Inverse of :meth:`contact_forces` (a frictionless contact's λ = n·f)."""
        parts = []
        for i, f in enumerate(forces):
            f = np.asarray(f, dtype=float)
            if self.models[i] == FRICTIONLESS:
                parts.append(np.array([f @ self.normals[i]]))
            else:
                parts.append(f)
        return np.concatenate(parts)

    # -- identity -----------------------------------------------------------------------
    def _content(self) -> dict:
        def clean(a):
            return [None if np.isnan(v) else float(v) for v in np.ravel(a)]

        hand = None
        if self.hand is not None:
            hand = {
                k: None if v is None else np.asarray(v).tolist()
                for k, v in vars(self.hand).items()
            }
        return {
            "positions": clean(self.positions),
            "normals": clean(self.normals),
            "models": self.models.tolist(),
            "mu": clean(self.mu),
            "fmin": clean(self.fmin),
            "fmax": clean(self.fmax),
            "weights": clean(self.weights),
            "torsion": clean(self.torsion),
            "reference_point": clean(self.reference_point),
            "external_wrench": clean(self.external_wrench),
            "hand": hand,
        }

    @cached_property
    def content_hash(self) -> str:
        """SHA-256 (16 hex digits) of the grasp's content (not its name): results key."""
        text = json.dumps(self._content(), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    def __eq__(self, other) -> bool:
        return (
            isinstance(other, Grasp)
            and self.name == other.name
            and self._content() == other._content()
        )

    def __hash__(self) -> int:
        return hash((self.name, self.content_hash))

    def __reduce__(self):
        """Pickle by the constructor's fields, so an unpickled grasp has read-only arrays
        again (numba compiles a second version of every kernel for writeable ones)."""
        fields = (self.name, self.positions, self.normals, self.models, self.mu, self.fmin,
                  self.fmax, self.weights, self.torsion, self.reference_point,
                  self.external_wrench, self.hand)
        return (Grasp, fields)


@dataclass(frozen=True, eq=False)
class Equilibrium:
    """The row-reduced equilibrium of a grasp (see :func:`equilibrium.reduce_equilibrium`).

    Attributes
    ----------
    rank : rank of the scaled G.
    Gr : (rank, len(t)) orthonormal rows with ker Gr = ker G.
    wr : (rank,) with G t + w = 0 ⇔ Gr t + wr = 0 when w ∈ range(G).
    t_p : (len(t),) least-norm particular solution.
    range_residual : scaled distance of w from range(G), relative to 1 + ‖w‖.
    u_out : (6,) certificate multiplier for a wrench outside range(G).
    multiplier_map : (6, rank) maps multipliers y of the rows Gr t + wr to u = T y.
    """

    rank: int
    Gr: np.ndarray
    wr: np.ndarray
    t_p: np.ndarray
    range_residual: float
    u_out: np.ndarray
    multiplier_map: np.ndarray

    @property
    def in_range(self) -> bool:
        """w ∈ range(G) (scaled, within :data:`equilibrium.RANGE_TOL`)."""
        return self.range_residual <= equilibrium.RANGE_TOL

    @cached_property
    def A(self) -> np.ndarray:
        """(len(t), len(t) − rank) orthonormal basis of ker G (may have zero columns).

        Dense: for analysis and tests, never for a solver's inner loop."""
        m = self.Gr.shape[1]
        if self.rank == 0:
            return np.eye(m)
        Q, _ = np.linalg.qr(self.Gr.T, mode="complete")
        return Q[:, self.rank :]
