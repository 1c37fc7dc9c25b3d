"""The benchmark suites, declared as data in one place.

A :class:`Suite` is a list of :class:`SuiteSection` s (which instances, which solvers, which
accuracy settings, how many repeats, whether warm solves follow the cold ones) and an
optional :class:`TrackingSpec` (the two-disk experiment's load profiles).
Instances are given by name or by generators (:class:`Members` of the random families,
:class:`LoadRatios` of load-ratio families) that :func:`instance_names` expands. Sizes are
chosen to fit a 2-core machine: ``smoke`` under a minute, ``default`` under three.
"""

from __future__ import annotations

from dataclasses import dataclass

from gfobench.problems import families, instances, load_ratio

#: the sections a report has, in its order
SECTION_NAMES = ("agreement", "feasibility", "scaling", "perf", "paper", "objectives")
#: the paper's formulations and the linearized cones: what a section runs by default
CORE_FORMULATIONS = ("barrier", "margin", "pyramid-lp", "pyramid-qp")
#: the literature's other problems (``gfobench.solvers.objectives``): the objectives section
OBJECTIVE_FORMULATIONS = ("minmax-normal", "minmax-force", "total-normal", "min-norm",
                          "lmi-margin", "lmi-logdet", "pyramid-normal")
#: the default suite's objectives section: the published figures' data (the nose cone
#: with Vanderbei's fmin, the four two-jaw grips), the paper's hand with soft fingers and an
#: infeasible load (few and small, so that ``make bench`` keeps to its three minutes)
OBJECTIVE_INSTANCES = ("nosecone-vanderbei", "twojaw-mu0.2-sf1", "twojaw-mu0.2-sf2",
                       "twojaw-mu0.1-sf1", "twojaw-mu0.1-sf2", "twodisk-soft",
                       "fivefinger-lr2")
#: the section of a run's ``--dataset`` folder (no suite declares it)
DATASET_SECTION = "dataset"
#: the six ratios of a feasibility family (docs/model.md, "Ground truth")
FEASIBILITY_RATIOS = (0.5, 0.9, 0.99, 1.01, 1.1, 2.0)
#: the load ratio of timing and scaling instances
SCALING_RATIO = 0.5
#: the scaling suite's infeasible ratios: just past the boundary and twice the limit, so
#: that detecting infeasibility is timed against n like optimization
SCALING_INFEASIBLE = (1.01, 2.0)
#: n = 2 … 256, log-spaced (factors of about √2)
SCALING_SIZES = (2, 3, 4, 6, 8, 11, 16, 23, 32, 45, 64, 91, 128, 181, 256)
#: the built-in instances (``gfobench.problems.instances``)
BUILTINS = ("twodisk-rest", "twodisk-w1", "twodisk-w2", "twodisk-soft", "nosecone",
            "fivefinger")
#: the two-disk hand of the paper's experiment
TWODISK_INSTANCES = ("twodisk-rest", "twodisk-w1", "twodisk-w2", "twodisk-soft")
#: the experiment's load profiles and the paper's sample time [s]
LOAD_PROFILES = tuple(instances.LOAD_PROFILES)
PAPER_DT = 0.05
FINE_DT = 0.001
LAWS = ("paper", "predictor")
RANDOM_FAMILIES = ("sphere", "box", "cylinder")
#: the contact-model variants of the random families (``box-soft``, …)
MODEL_FAMILIES = tuple(f"{shape}-{variant}" for shape in RANDOM_FAMILIES
                       for variant in families.VARIANT_IDS)
#: soft-finger, frictionless and mixed members of the default suite's agreement section,
#: few and small: one infeasible (box-soft-n4-s1: four soft fingers cannot hold its load)
MODEL_MEMBERS = ("sphere-soft-n8-s1", "box-soft-n4-s1", "box-frictionless-n12-s1",
                 "cylinder-mixed-n6-s1")
#: bases of load-ratio families with other contact models, strictly feasible at rest with
#: a margin s*(0) the load-ratio construction can certify (frictionless grasps need many
#: contacts: box and cylinder members hold w = 0 from 12 on)
MODEL_BASES = ("box-soft-n8-s2", "cylinder-mixed-n6-s1", "box-frictionless-n12-s1")


@dataclass(frozen=True)
class Members:
    """Members ``<family>-n<N>-s<SEED>`` of random families, for every combination."""

    families: tuple[str, ...]
    sizes: tuple[int, ...]
    seeds: tuple[int, ...]

    def names(self) -> list[str]:
        return [families.member_name(f, n, s)
                for f in self.families for n in self.sizes for s in self.seeds]


@dataclass(frozen=True)
class LoadRatios:
    """Load-ratio members ``<base>-lr<ratio>`` of every base at every ratio."""

    bases: tuple[str, ...]
    ratios: tuple[float, ...]

    def names(self) -> list[str]:
        return [load_ratio.member_name(base, ratio)
                for base in self.bases for ratio in self.ratios]


@dataclass(frozen=True)
class SuiteSection:
    """Part of a suite: every solver × instance × settings, ``repeats`` cold solves each
    (and as many warm-started ones when ``warm``). ``solvers`` None means every installed
    solver of the ``formulations`` (by default the paper's and the linearized cones')."""

    name: str
    instances: tuple[str | Members | LoadRatios, ...]
    solvers: tuple[str, ...] | None = None
    formulations: tuple[str, ...] = CORE_FORMULATIONS
    settings: tuple[str, ...] = ("default",)
    repeats: int = 1
    warm: bool = False

    def __post_init__(self):
        if self.name not in (*SECTION_NAMES, DATASET_SECTION):
            raise ValueError(f"section must be one of {SECTION_NAMES} or "
                             f"{DATASET_SECTION!r}, not {self.name!r}")


@dataclass(frozen=True)
class TrackingSpec:
    """Tracking units: every profile × sample time [s] × law, on ``twodisk-rest``."""

    load_profiles: tuple[str, ...] = LOAD_PROFILES
    dts: tuple[float, ...] = (PAPER_DT,)
    laws: tuple[str, ...] = LAWS


@dataclass(frozen=True)
class Suite:
    """A named benchmark: sections, tracking units and the time limit per solve [s]."""

    name: str
    description: str
    sections: tuple[SuiteSection, ...]
    tracking: TrackingSpec | None = None
    time_limit: float = 10.0
    tracking_time_limit: float = 300.0


def instance_names(section: SuiteSection) -> list[str]:
    """The section's instance names, generators expanded, in order, without duplicates."""
    names: list[str] = []
    for item in section.instances:
        for name in [item] if isinstance(item, str) else item.names():
            if name not in names:
                names.append(name)
    return names


SUITES: dict[str, Suite] = {
    suite.name: suite
    for suite in (
        Suite(
            "smoke",
            "under a minute: the two-disk hand, a few family members, a small feasibility "
            "set, a tiny scaling set, the three profiles at 50 ms and the literature's "
            "formulations on two published figures' instances",
            (
                SuiteSection("paper", TWODISK_INSTANCES),
                SuiteSection("agreement", ("nosecone", "fivefinger",
                                      Members(RANDOM_FAMILIES, (8,), (1,)))),
                SuiteSection("feasibility", (LoadRatios(("fivefinger",), (0.5, 0.9, 1.1, 2.0)),)),
                SuiteSection("scaling", (LoadRatios(tuple(families.member_name("sphere", n, 0)
                                                     for n in (4, 16, 64)),
                                               (SCALING_RATIO,)),)),
                SuiteSection("perf", ("twodisk-rest",), repeats=3, warm=True),
                SuiteSection("objectives", ("nosecone-vanderbei", "twojaw-mu0.2-sf2"),
                        formulations=OBJECTIVE_FORMULATIONS),
            ),
            TrackingSpec(),
            time_limit=5.0,
        ),
        Suite(
            "default",
            "what `make bench` runs: every installed solver of the paper's formulations and "
            "the linearized cones on the built-ins, 60 family members with n ≤ 32 and 4 "
            "soft-finger, frictionless and mixed ones (one solve each), small feasibility "
            "(with those contact models) and scaling (n ≤ 64, 3 repeats) sets, the two-disk "
            "hand and a perf set with 3 cold and warm repeats, the three load profiles at "
            "50 ms and 1 ms, and the literature's formulations on 7 small instances",
            (
                SuiteSection("paper", TWODISK_INSTANCES, repeats=3),
                SuiteSection("agreement", (*BUILTINS, Members(RANDOM_FAMILIES, (4, 8, 16, 32),
                                                         (1, 2, 3, 4, 5)), *MODEL_MEMBERS)),
                SuiteSection("feasibility", (LoadRatios(("fivefinger", "sphere-n8-s1", "box-n8-s2"),
                                                   FEASIBILITY_RATIOS),
                                        LoadRatios(MODEL_BASES, (0.9, 1.1)))),
                SuiteSection("scaling", (LoadRatios(tuple(families.member_name("sphere", n, 0)
                                                     for n in (2, 4, 8, 16, 32, 64)),
                                               (SCALING_RATIO,)),), repeats=3),
                SuiteSection("perf", ("twodisk-rest", "fivefinger", "sphere-n16-s1"), repeats=3,
                        warm=True),
                SuiteSection("objectives", OBJECTIVE_INSTANCES,
                        formulations=OBJECTIVE_FORMULATIONS),
            ),
            TrackingSpec(dts=(PAPER_DT, FINE_DT)),
            time_limit=5.0,
        ),
        Suite(
            "agreement",
            "every installed solver on the built-ins and 150 family members (n 4 … 64) at "
            "the default and high settings",
            (SuiteSection("agreement", (*BUILTINS, Members(RANDOM_FAMILIES, (4, 8, 16, 32, 64),
                                                      tuple(range(1, 11)))),
                     settings=("default", "high")),),
        ),
        Suite(
            "feasibility",
            "load-ratio families at 0.5, 0.9, 0.99, 1.01, 1.1 and 2 on built-ins and family "
            "members",
            (SuiteSection("feasibility", (LoadRatios(("twodisk-rest", "fivefinger"),
                                                FEASIBILITY_RATIOS),
                                     LoadRatios(tuple(Members(RANDOM_FAMILIES, (8, 16),
                                                              (1, 2, 3)).names()),
                                                FEASIBILITY_RATIOS))),),
        ),
        Suite(
            "scaling",
            "sphere grasps at load ratio 0.5 (feasible), 1.01 (just past the boundary) and 2 "
            "(infeasible), n = 2 … 256 log-spaced, 3 seeds, 3 repeats",
            (SuiteSection("scaling", (LoadRatios(tuple(families.member_name("sphere", n, s)
                                                  for n in SCALING_SIZES for s in (0, 1, 2)),
                                            (SCALING_RATIO, *SCALING_INFEASIBLE)),),
                     repeats=3),),
            time_limit=30.0,
        ),
        Suite(
            "perf",
            "10 cold and 10 warm solves of the built-ins and family members n 8 … 32 at "
            "load ratio 0.5",
            (SuiteSection("perf", (*BUILTINS,
                              LoadRatios(tuple(Members(RANDOM_FAMILIES, (8, 16, 32),
                                                       (1, 2)).names()),
                                         (SCALING_RATIO,))), repeats=10, warm=True),),
        ),
        Suite(
            "objectives",
            "the literature's formulations (min-max and total forces, minimum norm, LMI "
            "margin and log-det) on the published figures' data, the built-ins and family "
            "members n 4 … 16, 3 repeats",
            (SuiteSection("objectives", (*OBJECTIVE_INSTANCES, *BUILTINS,
                                    LoadRatios(("sphere-n8-s1", "box-n8-s2"), (0.5, 2.0)),
                                    Members(RANDOM_FAMILIES, (4, 8, 16), (1, 2))),
                     formulations=OBJECTIVE_FORMULATIONS, repeats=3),),
            time_limit=30.0,
        ),
        Suite(
            "models",
            "the soft-finger, frictionless and mixed families: every variant at n 4, 8, 16 "
            "and 32, seeds 1 … 3, and load-ratio families of their feasible bases",
            (SuiteSection("agreement", (Members(MODEL_FAMILIES, (4, 8, 16, 32), (1, 2, 3)),)),
             SuiteSection("feasibility", (LoadRatios(MODEL_BASES, FEASIBILITY_RATIOS),))),
        ),
        Suite(
            "dataset",
            "no instances of its own: the section of the --dataset folder alone",
            (),
        ),
        Suite(
            "tracking",
            "the three 25 s profiles at 50 ms and 1 ms, the paper's law and the corrected "
            "predictor, against the exact optimum at every sample",
            (),
            TrackingSpec(dts=(PAPER_DT, FINE_DT)),
        ),
    )
}
