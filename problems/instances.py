"""Built-in instances, the random families' members and the two-disk experiment's
load profiles (docs/model.md, "Built-in instances").

Every length is written in metres (the sources give centimetres: 13 cm is ``0.13``).
:func:`build` is the one resolver of instance names: it turns any name into its grasp — a
built-in (:func:`builtin_names`), a published instance (:func:`published_names`), a family
member such as ``sphere-n16-s3`` (:mod:`gfobench.problems.families`) or a load-ratio member
such as ``fivefinger-lr0.9`` (:mod:`gfobench.problems.load_ratio`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace
from functools import partial

import numpy as np
from numpy.typing import ArrayLike

from . import families as random_families
from . import load_ratio
from .contacts import FRICTIONLESS, SOFT
from .grasp import Contact, Grasp, Hand

#: duration of each load profile [s]
LOAD_PROFILE_DURATION = 25.0
#: duration of every onset and release ramp [s]
RAMP = 0.2
#: the two disturbances of the experiment, on the ball [N, N·m]
W1 = (0.0, 0.0, -10.0, 0.0, 0.0, 0.0)
W2 = (-6.0, 0.0, 0.0, 0.0, 0.0, 0.0)
#: load profile → (peak wrench (6,) [N, N·m], onset [s], release [s]); None: no disturbance
LOAD_PROFILES: dict[str, tuple[tuple[float, ...], float, float] | None] = {
    "rest": None,
    "w1": (W1, 15.0, 19.0),
    "w2": (W2, 3.0, 9.0),
}


class UnknownInstance(KeyError):
    """An instance name that is neither a built-in nor a family member; ``str`` is the
    message itself (KeyError would quote it)."""

    def __str__(self) -> str:
        return str(self.args[0])


# -- the two-disk hand (paper §7) --------------------------------------------------------
#: contact points c_1, c_2 [m] (paper: (0, 13, 4.5) and (3.5, 13, 4.5) cm)
TWODISK_CONTACTS = ((0.0, 0.13, 0.045), (0.035, 0.13, 0.045))
#: inward normals, along ±x
TWODISK_NORMALS = ((1.0, 0.0, 0.0), (-1.0, 0.0, 0.0))
#: the ball's centre, the reference point [m]
TWODISK_CENTRE = (0.0175, 0.13, 0.045)
#: origins j_1, j_2 of the two revolute joints [m] (paper: (0, 0, 0) and (3.5, 0, 0) cm)
TWODISK_JOINTS = ((0.0, 0.0, 0.0), (0.035, 0.0, 0.0))
#: the joints' axes (along z)
TWODISK_AXES = ((0.0, 0.0, 1.0), (0.0, 0.0, 1.0))
#: soft-finger torsion coefficient μ_τ [m] (5 mm)
TWODISK_TORSION = 0.005


def revolute_jacobian(
    grasp: Grasp, origins: ArrayLike, axes: ArrayLike, joint_of_contact: np.ndarray
) -> np.ndarray:
    """The hand Jacobian J (len(t), q) of revolute joints, one joint moving each contact.

    Contact i, driven by joint k = ``joint_of_contact[i]`` with unit axis a_k through j_k,
    moves at ω a_k × (c_i − j_k) per joint rate ω [rad/s]: those are its force rows [m].
    A soft contact's torsion row is the spin about its normal, a_k · n_i [1]; a
    frictionless contact's row is the normal velocity n_i · (a_k × (c_i − j_k)).

    Parameters
    ----------
    grasp : the grasp (contact points, normals, models; t's order).
    origins, axes : (q, 3) joint origins j_k [m] and unit axes a_k.
    joint_of_contact : (n,) int, the joint that moves each contact.
    """
    origins, axes = np.asarray(origins, dtype=float), np.asarray(axes, dtype=float)
    J = np.zeros((grasp.size, len(axes)))
    for i, k in enumerate(joint_of_contact):
        c = int(grasp.offsets[i])
        velocity = np.cross(axes[k], grasp.positions[i] - origins[k])
        if grasp.models[i] == FRICTIONLESS:
            J[c, k] = grasp.normals[i] @ velocity
            continue
        J[c : c + 3, k] = velocity
        if grasp.models[i] == SOFT:
            J[c + 3, k] = axes[k] @ grasp.normals[i]
    return J


def twodisk(name: str, wrench=(0.0, 0.0, 0.0, 0.0, 0.0, 0.0), model: str = "hard") -> Grasp:
    """The two-disk hand of Bicchi, Prattichizzo & Antognetti (paper §7) holding a ball.

    Provenance: contacts, normals, joints, μ 0.8, fmin 1 N, fmax 10 N and unit weights
    are the paper's §7; the reference point is the ball's centre, midway between the
    contacts. The paper says hard fingers but gives the soft-finger sizes (G 6×8, J 8×2;
    erratum 7 of docs/errata.md): ``model="soft"`` adds μ_τ = 5 mm (a gfobench choice). The hand
    Jacobian is derived from the joint geometry (:func:`revolute_jacobian`, joint i moves
    contact i), 6×2 ``[[-0.13, 0], [0, 0], [0, 0], [0, -0.13], [0, 0], [0, 0]]`` for hard
    fingers; soft fingers add zero torsion rows, which makes that grasp hyperstatic.

    Parameters
    ----------
    name : the instance name.
    wrench : (6,) external wrench about the ball's centre [N, N·m].
    model : ``"hard"`` or ``"soft"``.
    """
    soft = model == "soft"
    contacts = [
        Contact(
            position=position,
            normal=normal,
            model=model,
            mu=0.8,
            fmin=1.0,
            fmax=10.0,
            weights=(1.0, 1.0, 1.0),
            torsion_coefficient=TWODISK_TORSION if soft else None,
        )
        for position, normal in zip(TWODISK_CONTACTS, TWODISK_NORMALS, strict=True)
    ]
    grasp = Grasp.from_contacts(name, contacts, TWODISK_CENTRE, wrench)
    J = revolute_jacobian(grasp, TWODISK_JOINTS, TWODISK_AXES, np.arange(2))
    return replace(grasp, hand=Hand(J))


def nosecone(name: str = "nosecone", fmin: float = 0.01) -> Grasp:
    """The "nose cone" grasp: five contacts on the paraboloid z = x² + y².

    Provenance: Lobo, Vandenberghe, Boyd & Lebret (1998), "Applications of second-order
    cone programming", the grasping-force example; the data are those of Vanderbei's AMPL
    model ``grasp`` (PrincetonLib, "Grasping Force Optimization", after Lobo et al.):
    contacts (x_j, y_j, x_j² + y_j²) with x_j = 0.3 + cos 2πj/5, y_j = sin 2πj/5
    (j = 0…4), inward normals ∝ (−2x_j, −2y_j, 1), μ 0.3, load (0, 0, −1), reference point
    the origin (lengths read as metres), fmax 1. The AMPL model's minimum normal force is
    1e-5 (``nosecone-vanderbei``, whose published optimum of the largest normal force is
    0.49109288); ``nosecone`` uses fmin 0.01. Hard fingers, unit weights. Feasible only by
    a hair (margin s* ≈ 0.0048).
    """
    angle = 2.0 * np.pi * np.arange(5) / 5.0
    x, y = 0.3 + np.cos(angle), np.sin(angle)
    positions = np.column_stack([x, y, x * x + y * y])
    normals = np.column_stack([-2.0 * x, -2.0 * y, np.ones(5)])
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    contacts = [
        Contact(tuple(c), tuple(nrm), "hard", 0.3, fmin, 1.0, (1.0, 1.0, 1.0))
        for c, nrm in zip(positions, normals, strict=True)
    ]
    return Grasp.from_contacts(name, contacts, (0.0, 0.0, 0.0), (0, 0, -1.0, 0, 0, 0))


#: the two-jaw grips: (μ, safety factor S) of each built-in ``twojaw-mu<μ>-sf<S>``
TWOJAW = ((0.2, 1.0), (0.2, 2.0), (0.1, 1.0), (0.1, 2.0))
#: the two-jaw grip's mass [kg], gravity [m/s²] and half the jaw opening [m]
TWOJAW_MASS, GRAVITY, TWOJAW_HALF_WIDTH = 1.0, 9.81, 0.02


def twojaw_name(mu: float, safety: float) -> str:
    """The built-in name of the two-jaw grip with friction μ and safety factor S."""
    return f"twojaw-mu{mu:g}-sf{safety:g}"


def twojaw(mu: float, safety: float) -> Grasp:
    """Two flat jaws holding a 1 kg part at its centre of gravity, under S times its
    weight: the gripper-sizing case of vendors' selection guides (total grip force
    F = m·g·S/μ).

    Two hard contacts at (∓2 cm, 0, 0) with normals (±1, 0, 0), friction μ, fmin 0.01 N,
    fmax 1000 N (neither binds), reference point the part's centre of gravity (the
    origin), w = (0, 0, −S·m·g, 0, 0, 0) with m = 1 kg, g = 9.81 m/s²: the safety factor
    scales the load the jaws must hold.
    """
    contacts = [
        Contact((-side * TWOJAW_HALF_WIDTH, 0.0, 0.0), (side, 0.0, 0.0), "hard", mu, 0.01,
                1000.0, (1.0, 1.0, 1.0))
        for side in (1.0, -1.0)
    ]
    load = safety * TWOJAW_MASS * GRAVITY
    return Grasp.from_contacts(twojaw_name(mu, safety), contacts, (0.0, 0.0, 0.0),
                               (0.0, 0.0, -load, 0.0, 0.0, 0.0))


def fivefinger() -> Grasp:
    """A five-fingered grasp of a 0.3 kg ball of radius 4 cm centred at the origin.

    Provenance: SynGrasp's example hand with five fingertip contacts (μ 0.8, fmin 1 N,
    fmax 30 N, as its ``SGVcost.m`` example); the geometry is gfobench's (docs/model.md):
    contacts at r·d with inward normals −d, d = (cos θ cos φ, sin θ cos φ, sin φ), four
    fingers at θ = 0°, φ = 30°, 10°, −10°, −30° and the thumb at θ = 180°, φ = 0°. Hard
    fingers, unit weights, gravity w = (0, 0, −0.3 · 9.81 N, 0, 0, 0) about the centre.
    """
    theta = np.radians([0.0, 0.0, 0.0, 0.0, 180.0])
    phi = np.radians([30.0, 10.0, -10.0, -30.0, 0.0])
    d = np.column_stack([np.cos(theta) * np.cos(phi), np.sin(theta) * np.cos(phi), np.sin(phi)])
    contacts = [
        Contact(tuple(0.04 * di), tuple(-di), "hard", 0.8, 1.0, 30.0, (1.0, 1.0, 1.0))
        for di in d
    ]
    return Grasp.from_contacts(
        "fivefinger", contacts, (0.0, 0.0, 0.0), (0.0, 0.0, -2.943, 0.0, 0.0, 0.0)
    )


#: built-in name → (builder, one-line description)
BUILTINS: dict[str, tuple[Callable[[], Grasp], str]] = {
    "twodisk-rest": (
        lambda: twodisk("twodisk-rest"),
        "two-disk hand of the paper (§7) holding a ball, hard fingers, no load (w = 0)",
    ),
    "twodisk-w1": (
        lambda: twodisk("twodisk-w1", W1),
        "two-disk hand, hard fingers, disturbance w1 = (0, 0, −10 N) on the ball",
    ),
    "twodisk-w2": (
        lambda: twodisk("twodisk-w2", W2),
        "two-disk hand, hard fingers, disturbance w2 = (−6 N, 0, 0) on the ball",
    ),
    "twodisk-soft": (
        lambda: twodisk("twodisk-soft", model="soft"),
        "two-disk hand, soft fingers (μ_τ 5 mm, G 6×8), no load: a hyperstatic grasp",
    ),
    "nosecone": (
        nosecone,
        "Lobo et al.'s nose cone: 5 contacts on a paraboloid, μ 0.3, feasible by a hair",
    ),
    "fivefinger": (
        fivefinger,
        "five fingers on a 0.3 kg ball of radius 4 cm under gravity, μ 0.8, fmax 30 N",
    ),
}

#: instances of published figures (the report's "published values"): name → (builder,
#: description). Built by :func:`build` like the built-ins, listed apart from them
PUBLISHED: dict[str, tuple[Callable[[], Grasp], str]] = {
    "nosecone-vanderbei": (
        lambda: nosecone("nosecone-vanderbei", fmin=1e-5),
        "the nose cone with fmin 1e-5 N, as Vanderbei's AMPL model grasp (optimum 0.49109288)",
    ),
    **{
        twojaw_name(mu, safety): (
            partial(twojaw, mu, safety),
            f"two flat jaws holding 1 kg under {safety:g}× its weight, μ {mu:g} "
            f"(vendors' rule: total grip force {TWOJAW_MASS * GRAVITY * safety / mu:g} N)",
        )
        for mu, safety in TWOJAW
    },
}


def builtin_names() -> list[str]:
    """The built-in instances, in a fixed order."""
    return list(BUILTINS)


def published_names() -> list[str]:
    """The instances of published figures, in a fixed order."""
    return list(PUBLISHED)


def families() -> dict[str, str]:
    """Family → one-line description with its parameter ranges and naming scheme."""
    return {family: random_families.describe_family(family)
            for family in random_families.family_names()}


def family_members(family: str, count: int, sizes: tuple[int, ...] = (4, 8, 16, 32)) -> list[str]:
    """``count`` member names of ``family``: member k has n = ``sizes[k % len(sizes)]``
    contacts and seed ``k // len(sizes)`` (sphere-n4-s0, sphere-n8-s0, …)."""
    if family not in random_families.family_names():
        raise UnknownInstance(f"unknown family {family!r}; families: "
                              f"{', '.join(random_families.family_names())}")
    return [random_families.member_name(family, sizes[k % len(sizes)], k // len(sizes))
            for k in range(count)]


def build(name: str) -> Grasp:
    """The grasp called ``name``, for every kind of instance name: a built-in, a published
    instance, a family member (``sphere-n16-s3``) or a load-ratio member
    (``fivefinger-lr0.9``, :func:`gfobench.problems.load_ratio.member`).

    Raises
    ------
    UnknownInstance (a KeyError)
        For any other name, with the built-ins and the families' naming schemes.
    gfobench.problems.load_ratio.LoadRatioError (a ValueError)
        For a load-ratio name whose ratio or base cannot make a member (the message says
        why).
    """
    if load_ratio.is_member_name(name):
        return load_ratio.member(name).grasp
    return build_base(name)


def build_base(name: str) -> Grasp:
    """The grasp called ``name`` when it is not a load-ratio member: a built-in, a
    published instance or a family member (the names that may base a load-ratio family).

    Raises
    ------
    UnknownInstance (a KeyError)
        For any other name, with the built-ins and the families' naming schemes.
    """
    if name in BUILTINS:
        return BUILTINS[name][0]()
    if name in PUBLISHED:
        return PUBLISHED[name][0]()
    try:
        return random_families.build_member(name)
    except ValueError as error:
        raise UnknownInstance(_unknown_message(name, error)) from None


def describe(name: str) -> str:
    """One line describing the instance called ``name`` (built-in or family member)."""
    if name in BUILTINS:
        return BUILTINS[name][1]
    if name in PUBLISHED:
        return PUBLISHED[name][1]
    try:
        member = random_families.member(name)
        return f"{member.family} family member: {member.describe()}"
    except ValueError as error:
        raise UnknownInstance(_unknown_message(name, error)) from None


def _unknown_message(name: str, error: ValueError | None = None) -> str:
    """The message of an unknown name; ``error`` (why a family-like name was refused) is
    shown when the name starts with a family's name."""
    reason = f" ({error})" if error and name.split("-")[0] in random_families.FAMILY_IDS else ""
    schemes = ", ".join(f"{shape}-n<N>-s<SEED>" for shape in random_families.FAMILY_IDS)
    schemes += f", <shape>-{'|'.join(random_families.VARIANT_IDS)}-n<N>-s<SEED>"
    return (
        f"unknown instance {name!r}{reason}; built-ins: {', '.join(BUILTINS)}; "
        f"published: {', '.join(PUBLISHED)}; "
        f"families: {schemes} (N = {random_families.N_RANGE[0]}…{random_families.N_RANGE[1]}); "
        "load-ratio members: NAME-lr<RATIO>"
    )


def load_profile_names() -> list[str]:
    """The load profiles of the two-disk experiment."""
    return list(LOAD_PROFILES)


def load_profile(name: str, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """The external wrench of the two-disk experiment over its 25 s, sampled every ``dt``.

    ``rest``: no disturbance. ``w1``: (0, 0, −10 N, 0, 0, 0) on from 15 s to 19 s.
    ``w2``: (−6 N, 0, 0, 0, 0, 0) on from 3 s to 9 s. Each onset ramps linearly from zero
    at the onset time to full 0.2 s later; each release ramps from full at the release
    time to zero 0.2 s later.

    Parameters
    ----------
    name : one of :func:`load_profile_names`.
    dt : sample time [s] (the experiment used 0.05; 0.001 for fine tracking).

    Returns
    -------
    times : (T,) [s], k·dt for k = 0 … ⌊25/dt⌋ (both ends included when dt divides 25).
    wrenches : (T, 6) [N, N·m] the wrench on the ball at each time.
    """
    if name not in LOAD_PROFILES:
        raise KeyError(f"unknown load profile {name!r}; load profiles: "
                       f"{', '.join(LOAD_PROFILES)}")
    if not dt > 0.0:
        raise ValueError(f"dt must be > 0 s (got {dt})")
    # k / (1/dt), not k·dt: the rate 1/dt of a decimal dt is (nearly) an integer, so the
    # onset and release samples fall exactly on their times (15000 · 0.001 ≠ 15.0)
    times = np.arange(int(np.floor(LOAD_PROFILE_DURATION / dt + 1e-9)) + 1) / (1.0 / dt)
    wrenches = np.zeros((len(times), 6))
    profile = LOAD_PROFILES[name]
    if profile is not None:
        peak, onset, release = profile
        level = np.interp(times, [onset, onset + RAMP, release, release + RAMP], [0, 1, 1, 0])
        wrenches = level[:, None] * np.asarray(peak)[None, :] + 0.0  # + 0.0: no −0.0
    return times, wrenches
