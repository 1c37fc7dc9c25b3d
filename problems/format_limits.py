"""The file format ``gfobench.grasp/1``'s facts: its schema id, units, tolerances, size
limits and the range of every kind of number (docs/format.md, "Limits").

Read by the validating reader (:mod:`gfobench.problems.grasp_reader`), the fault lines
(:mod:`gfobench.problems.fault_text`) and the file I/O (:mod:`gfobench.problems.io`, which
re-exports every name here).
"""

from __future__ import annotations

from dataclasses import dataclass

SCHEMA = "gfobench.grasp/1"
#: length units and how many of each make one metre
LENGTH_UNITS: dict[str, float] = {"m": 1.0, "cm": 100.0, "mm": 1000.0}
FORCE_UNITS: tuple[str, ...] = ("N",)
#: allowed deviation of ‖n‖ from 1
NORMAL_TOL = 1e-6
#: relative asymmetry allowed in an inertia matrix
SYMMETRY_TOL = 1e-9
#: the largest grasp file read [bytes] (10,000 contacts in full precision are ~3.3 MB)
MAX_FILE_BYTES = 16 * 2**20
#: the longest instance name [characters]
MAX_NAME_LENGTH = 200
#: the most contacts a grasp may have
MAX_CONTACTS = 10_000
#: an integer literal with more digits than this is read as a float (so it is refused as
#: not finite or out of range, never parsed digit by digit)
MAX_INTEGER_DIGITS = 400
#: the allowed range (low, high, unit) of each kind of number, in SI units; ``low`` is the
#: least magnitude of a positive quantity, or -high for a signed one
RANGES: dict[str, tuple[float, float, str]] = {
    "length": (-1e3, 1e3, "m"),  # positions and the reference point, per coordinate
    "force": (1e-9, 1e6, "N"),  # fmin and fmax
    "mu": (1e-6, 100.0, ""),
    "torsion_coefficient": (1e-9, 1e3, "m"),
    "weight": (1e-6, 1e6, ""),
    "wrench_force": (-1e10, 1e10, "N"),
    "wrench_torque": (-1e10, 1e10, "N·m"),
    "jacobian": (-1e6, 1e6, ""),  # SI: m per rad (revolute) or 1 (prismatic)
    "inertia": (-1e6, 1e6, ""),  # entries [kg, kg·m², kg·m]
}
#: the least eigenvalue of an inertia matrix and its largest condition number
MIN_INERTIA_EIGENVALUE = 1e-12
MAX_INERTIA_CONDITION = 1e12
#: the most faults listed for one file (a last line counts the others)
MAX_FAULTS = 100
#: the most joints (columns of the hand Jacobian)
MAX_JOINTS = 1000
#: longest rendering of a value or an unknown key in a fault line [characters]
SHOW_LIMIT = 40

TOP_REQUIRED = ("schema", "name", "external_wrench", "contacts", "units")
TOP_OPTIONAL = ("reference_point", "hand")
CONTACT_REQUIRED = ("position", "normal", "fmin", "fmax")
CONTACT_OPTIONAL = ("model", "mu", "weights", "torsion_coefficient")
HAND_REQUIRED = ("jacobian",)
HAND_OPTIONAL = ("joint_inertia", "object_inertia")
UNITS_REQUIRED = ("length", "force")


@dataclass(frozen=True)
class Unit:
    """A file's length unit: its name and how many of it make one metre."""

    name: str
    per_metre: float


SI = Unit("m", 1.0)
