"""The validating reader of ``gfobench.grasp/1`` documents: :func:`from_dict` checks every
field against the format (docs/format.md) and its limits (:mod:`gfobench.problems.format_limits`),
collects every fault as one line (:mod:`gfobench.problems.fault_text`) and builds a grasp
only from a document without faults, lengths converted to metres.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from functools import partial

import numpy as np

from .contacts import COMPONENTS, CONSTRAINTS, MODEL_CODES, MODELS
from .fault_text import (
    GraspFileError,
    counted,
    described,
    is_number,
    join_path,
    json_kind,
    key_path,
    printable,
    show,
)
from .format_limits import (
    CONTACT_OPTIONAL,
    CONTACT_REQUIRED,
    FORCE_UNITS,
    HAND_OPTIONAL,
    HAND_REQUIRED,
    LENGTH_UNITS,
    MAX_CONTACTS,
    MAX_FAULTS,
    MAX_INERTIA_CONDITION,
    MAX_JOINTS,
    MAX_NAME_LENGTH,
    MIN_INERTIA_EIGENVALUE,
    NORMAL_TOL,
    RANGES,
    SCHEMA,
    SI,
    SYMMETRY_TOL,
    TOP_OPTIONAL,
    TOP_REQUIRED,
    UNITS_REQUIRED,
    Unit,
)
from .grasp import Contact, Grasp, Hand


class _Reader:
    """Collects the faults of one document while reading its values."""

    def __init__(self, source: str):
        self.source = printable(source)
        self.faults: list[str] = []
        self.count = 0

    def fault(self, path: str, rule: str) -> None:
        """Record one fault; past :data:`MAX_FAULTS`, only count it."""
        self.count += 1
        if self.count <= MAX_FAULTS:
            line = f"{self.source}: {path}: {rule}"
            self.faults.append(" ".join(line.split()))

    def error(self) -> GraspFileError:
        """The faults found, a last line counting those not listed."""
        hidden = self.count - len(self.faults)
        more = [f"{self.source}: (file): {hidden} more faults not listed"] if hidden else []
        return GraspFileError(self.faults + more)

    def object(self, value, path: str, required, optional) -> Mapping | None:
        """``value`` if it is an object; reports duplicate, unknown and missing keys."""
        if not isinstance(value, Mapping):
            self.fault(path, f"must be an object (got {json_kind(value)})")
            return None
        allowed = (*required, *optional)
        for key in getattr(value, "duplicates", ()):
            self.fault(key_path(path, key), "duplicate key")
        for key in value:
            if key not in allowed:
                self.fault(key_path(path, key), f"unknown key (allowed: {', '.join(allowed)})")
        for key in required:
            if key not in value:
                self.fault(join_path(path, key), "required field is missing")
        return value

    def number(self, value, path: str, kind: str | None = None, unit: Unit = SI) -> float | None:
        """``value`` as a finite float (in the range of ``kind`` if given, with ``unit``
        the file's length unit), or None after a fault."""
        if not is_number(value):
            self.fault(path, f"must be a number (got {described(value)})")
            return None
        try:
            x = float(value)
        except OverflowError:
            x = math.inf
        if not math.isfinite(x):
            self.fault(path, f"must be finite (got {show(value)})")
            return None
        if kind is not None and not self.in_range(x, path, kind, unit):
            return None
        return x

    def in_range(self, x: float, path: str, kind: str, unit: Unit = SI) -> bool:
        """Whether ``x`` lies in the range of ``kind`` (:data:`RANGES`), converted to the
        file's unit for a length; reports a fault if not."""
        low, high, si_unit = RANGES[kind]
        scale = unit.per_metre if si_unit in ("m", "N·m") else 1.0
        shown_unit = unit.name if si_unit == "m" else si_unit.replace("·m", f"·{unit.name}")
        lo, hi = low * scale, high * scale
        if lo <= x <= hi:
            return True
        in_si = f" ({low:g} to {high:g} {si_unit})" if scale != 1.0 else ""
        unit_text = f" {shown_unit}" if shown_unit else ""
        self.fault(path, f"must be in [{lo:g}, {hi:g}]{unit_text}{in_si} (got {x:.6g})")
        return False

    def positive(self, value, path: str, kind: str | None = None,
                 unit: Unit = SI) -> float | None:
        """``value`` as a float > 0 (in the range of ``kind`` if given), or None after a
        fault."""
        x = self.number(value, path)
        if x is not None and x <= 0:
            self.fault(path, f"must be > 0 (got {show(value)})")
            return None
        if x is not None and kind is not None and not self.in_range(x, path, kind, unit):
            return None
        return x

    def vector(self, value, path: str, length: int, positive: bool = False,
               kind: str | None = None, unit: Unit = SI):
        """``value`` as a (length,) float array (entries > 0 if ``positive``, in the range
        of ``kind`` if given), or None after faults."""
        listed = isinstance(value, (list, tuple))
        if not listed or len(value) != length:
            got = counted(len(value), "entry", "entries") if listed else json_kind(value)
            expected = counted(length, "number", "numbers")
            self.fault(path, f"must be a list of {expected} (got {got})")
            return None
        read = self.positive if positive else self.number
        entries = [read(x, join_path(path, k), kind, unit) for k, x in enumerate(value)]
        return None if None in entries else np.array(entries)

    def matrix(self, value, path: str, rows: int | None, cols: int | None, what: str,
               kind: str | None = None):
        """``value`` as a (rows, cols) float array (None: any size ≥ 1; entries in the range
        of ``kind`` if given), or None after faults; ``what`` names the expected shape in
        the fault."""
        listed = isinstance(value, (list, tuple))
        if not listed or not value or (rows is not None and len(value) != rows):
            got = counted(len(value), "row", "rows") if listed else json_kind(value)
            self.fault(path, f"must be a {what} matrix, a list of rows (got {got})")
            return None
        flat = [k for k, row in enumerate(value) if not isinstance(row, (list, tuple))]
        if flat:
            row = value[flat[0]]
            self.fault(
                path,
                f"must be a {what} matrix, a list of rows (row {flat[0]} is {described(row)})",
            )
            return None
        cols = len(value[0]) if cols is None else cols
        if cols == 0:
            self.fault(path, f"must be a {what} matrix with at least one column (got 0)")
            return None
        parsed = [self.vector(row, join_path(path, k), cols, kind=kind)
                  for k, row in enumerate(value)]
        return None if any(row is None for row in parsed) else np.array(parsed)

    def inertia(self, value, path: str, size: int, what: str) -> np.ndarray | None:
        """A symmetric positive definite (size, size) matrix with entries in range, its
        least eigenvalue at least :data:`MIN_INERTIA_EIGENVALUE` and its condition number at
        most :data:`MAX_INERTIA_CONDITION`, or None after faults."""
        M = self.matrix(value, path, size, size, what, kind="inertia")
        if M is None:
            return None
        if np.abs(M - M.T).max() > SYMMETRY_TOL * np.abs(M).max():
            self.fault(path, "must be symmetric")
            return None
        try:
            eigenvalues = np.linalg.eigvalsh(M)
        except np.linalg.LinAlgError:
            eigenvalues = np.array([-1.0])
        if eigenvalues[0] <= 0:
            self.fault(path, "must be positive definite")
            return None
        if eigenvalues[0] < MIN_INERTIA_EIGENVALUE:
            self.fault(path, f"must have every eigenvalue ≥ {MIN_INERTIA_EIGENVALUE:g} "
                             f"(got {eigenvalues[0]:.3g})")
            return None
        condition = eigenvalues[-1] / eigenvalues[0]
        if condition > MAX_INERTIA_CONDITION:
            self.fault(path, f"must have a condition number ≤ {MAX_INERTIA_CONDITION:g} "
                             f"(got {condition:.3g})")
            return None
        return M

    def choice(self, value, path: str, choices) -> str | None:
        if not isinstance(value, str) or value not in choices:
            allowed = show(choices[0]) if len(choices) == 1 else "one of " + ", ".join(choices)
            self.fault(path, f"must be {allowed} (got {show(value)})")
            return None
        return value


def _read_contact(reader: _Reader, value, path: str, unit: Unit | None) -> dict | None:
    """One contact's fields as read (file units; lengths range-checked only when the
    file's ``unit`` is known), or None after faults."""
    n_faults = reader.count
    obj = reader.object(value, path, CONTACT_REQUIRED, CONTACT_OPTIONAL)
    if obj is None:
        return None
    at = partial(join_path, path)
    model = reader.choice(obj.get("model", "hard"), at("model"), MODELS)
    fields = {"model": model}
    if "position" in obj:
        fields["position"] = reader.vector(
            obj["position"], at("position"), 3, kind=None if unit is None else "length",
            unit=unit or SI,
        )
    if "normal" in obj:
        normal = reader.vector(obj["normal"], at("normal"), 3)
        if normal is not None:
            norm = math.hypot(*normal)
            if norm == 0:
                reader.fault(at("normal"), "must not be zero")
            elif abs(norm - 1) > NORMAL_TOL:
                reader.fault(
                    at("normal"),
                    f"must be a unit vector within {NORMAL_TOL:g} (got norm {norm:.9g})",
                )
        fields["normal"] = normal
    fmin = reader.positive(obj["fmin"], at("fmin"), "force") if "fmin" in obj else None
    fmax = reader.positive(obj["fmax"], at("fmax"), "force") if "fmax" in obj else None
    if fmin is not None and fmax is not None and fmin >= fmax:
        reader.fault(
            at("fmax"), f"must be > fmin (got fmax {show(obj['fmax'])}, fmin {show(obj['fmin'])})"
        )
    fields.update(fmin=fmin, fmax=fmax)
    if model is not None:
        _read_model_fields(reader, obj, path, model, fields, unit)
    elif isinstance(obj.get("weights"), (list, tuple)):
        reader.vector(obj["weights"], at("weights"), len(obj["weights"]), True, "weight")
    return fields if reader.count == n_faults else None


def _read_model_fields(reader: _Reader, obj: Mapping, path: str, model: str, fields: dict,
                       unit: Unit | None):
    """The fields whose presence and count depend on the contact model."""
    at = partial(join_path, path)
    if model == "frictionless":
        if "mu" in obj:
            reader.fault(at("mu"), "not allowed on a frictionless contact")
    elif "mu" in obj:
        fields["mu"] = reader.positive(obj["mu"], at("mu"), "mu")
    else:
        reader.fault(at("mu"), f"required field is missing (on a {model} contact)")
    if model == "soft":
        if "torsion_coefficient" in obj:
            fields["torsion_coefficient"] = reader.positive(
                obj["torsion_coefficient"], at("torsion_coefficient"),
                None if unit is None else "torsion_coefficient", unit or SI,
            )
        else:
            reader.fault(at("torsion_coefficient"), "required field is missing (on a soft contact)")
    elif "torsion_coefficient" in obj:
        reader.fault(
            at("torsion_coefficient"), f"only allowed on a soft contact (model is {model})"
        )
    count = int(CONSTRAINTS[MODEL_CODES[model]])
    weights = obj.get("weights", [1.0] * count)
    if isinstance(weights, (list, tuple)) and len(weights) != count:
        reader.fault(
            at("weights"), f"must have {count} entries on a {model} contact (got {len(weights)})"
        )
        return
    fields["weights"] = reader.vector(weights, at("weights"), count, True, "weight")


def _read_hand(reader: _Reader, value, size: int | None) -> Hand | None:
    """The hand block (SI); ``size`` is len(t), None when the contact models are unknown."""
    obj = reader.object(value, "hand", HAND_REQUIRED, HAND_OPTIONAL)
    if obj is None or "jacobian" not in obj:
        return None
    rows = "len(t)" if size is None else f"len(t) = {size}"
    jacobian = obj["jacobian"]
    if (isinstance(jacobian, (list, tuple)) and jacobian and isinstance(jacobian[0], (list, tuple))
            and len(jacobian[0]) > MAX_JOINTS):
        reader.fault("hand.jacobian", f"must have at most {MAX_JOINTS} columns, one per joint "
                                      f"(got {len(jacobian[0])})")
        return None
    J = reader.matrix(obj["jacobian"], "hand.jacobian", size, None, f"{rows} × q", "jacobian")
    M_h = M_o = None
    if "joint_inertia" in obj and J is not None:
        q = J.shape[1]
        M_h = reader.inertia(obj["joint_inertia"], "hand.joint_inertia", q, f"q × q = {q} × {q}")
    if "object_inertia" in obj:
        M_o = reader.inertia(obj["object_inertia"], "hand.object_inertia", 6, "6 × 6")
    return None if J is None else Hand(jacobian=J, joint_inertia=M_h, object_inertia=M_o)


def from_dict(data, source: str = "<dict>") -> Grasp:
    """Build a grasp from a parsed ``gfobench.grasp/1`` document.

    Parameters
    ----------
    data : the document (a JSON object), lengths in its ``units``.
    source : the name that starts every fault line (the file name).

    Returns
    -------
    Grasp in SI units.

    Raises
    ------
    GraspFileError : with every fault of the document, one line each.
    """
    reader = _Reader(source)
    if not isinstance(data, Mapping):
        reader.fault("(top level)", f"must be a JSON object (got {json_kind(data)})")
        raise reader.error()
    obj = reader.object(data, "", TOP_REQUIRED, TOP_OPTIONAL)
    if "schema" in obj and obj["schema"] != SCHEMA:
        reader.fault("schema", f"must be {show(SCHEMA)} (got {show(obj['schema'])})")
    name = obj.get("name")
    if "name" in obj and (not isinstance(name, str) or not name.strip()):
        reader.fault("name", f"must be a non-empty string (got {show(name)})")
    elif "name" in obj and (len(name) > MAX_NAME_LENGTH or not name.isprintable()):
        reader.fault("name", f"must be at most {MAX_NAME_LENGTH} printable characters, no "
                             f"control characters (got {show(name)})")
    unit = None
    if "units" in obj:
        units = reader.object(obj["units"], "units", UNITS_REQUIRED, ())
        if units is not None:
            if "length" in units:
                length = reader.choice(units["length"], "units.length", tuple(LENGTH_UNITS))
                unit = None if length is None else Unit(length, LENGTH_UNITS[length])
            if "force" in units:
                reader.choice(units["force"], "units.force", FORCE_UNITS)
    lengths = None if unit is None else "length"
    reference_point = reader.vector(
        obj.get("reference_point", [0, 0, 0]), "reference_point", 3, kind=lengths,
        unit=unit or SI,
    )
    wrench = None
    if "external_wrench" in obj:
        wrench = reader.vector(obj["external_wrench"], "external_wrench", 6)
        if wrench is not None:
            torque = None if unit is None else "wrench_torque"
            kinds = ["wrench_force"] * 3 + [torque] * 3
            in_range = [kind is None or reader.in_range(x, f"external_wrench[{k}]", kind,
                                                        unit or SI)
                        for k, (x, kind) in enumerate(zip(wrench, kinds, strict=True))]
            wrench = wrench if all(in_range) else None
    contacts = []
    if "contacts" in obj:
        value = obj["contacts"]
        if not isinstance(value, (list, tuple)):
            reader.fault("contacts", f"must be a list of contacts (got {json_kind(value)})")
        elif not value:
            reader.fault("contacts", "must have at least one contact (got 0)")
        elif len(value) > MAX_CONTACTS:
            reader.fault("contacts", f"must have at most {MAX_CONTACTS} contacts "
                                     f"(got {len(value)})")
        else:
            contacts = [_read_contact(reader, c, f"contacts[{i}]", unit)
                        for i, c in enumerate(value)]
    hand = None
    if "hand" in obj:
        models_known = bool(contacts) and all(
            isinstance(c, Mapping) and c.get("model", "hard") in MODELS for c in obj["contacts"]
        )
        size = (
            int(sum(COMPONENTS[MODEL_CODES[c.get("model", "hard")]] for c in obj["contacts"]))
            if models_known
            else None
        )
        hand = _read_hand(reader, obj["hand"], size)
    if reader.count:
        raise reader.error()
    return _build(name, unit.per_metre, reference_point, wrench, contacts, hand)


def _build(name, per_metre, reference_point, wrench, contacts, hand) -> Grasp:
    """The grasp of a fault-free document, lengths divided by ``per_metre`` (to metres)."""
    wrench = np.concatenate([wrench[:3], wrench[3:] / per_metre])
    records = [
        Contact(
            position=tuple(float(x) for x in c["position"] / per_metre),
            normal=tuple(float(x) for x in c["normal"]),
            model=c["model"],
            mu=c.get("mu"),
            fmin=c["fmin"],
            fmax=c["fmax"],
            weights=tuple(float(x) for x in c["weights"]),
            torsion_coefficient=(
                c["torsion_coefficient"] / per_metre if c["model"] == "soft" else None
            ),
        )
        for c in contacts
    ]
    return Grasp.from_contacts(name, records, reference_point / per_metre, wrench, hand)
