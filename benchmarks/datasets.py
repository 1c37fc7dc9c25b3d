"""Users' grasp files in runs: ``--instances`` files, folders and globs, ``--dataset DIR``.

An instance spec that names an existing file or folder, holds a glob character
(``*?[``) or ends in ``.json`` is a *path spec*: a folder stands for its ``*.json`` files,
a glob for the files it matches (sorted), a file for itself. Every file is read and
validated by :func:`gfobench.problems.io.load` before anything runs; its instance is
called by the file's ``name`` field, which must be unique among the files and differ from
every built-in, family-member and load-ratio name. Workers rebuild a user instance from
the document the plan hands them (:attr:`UserInstance.document`, SI units), never by name,
and check its content hash against the plan's. A stored run's user instances are read back
from the files its ``run.json`` names (:func:`run_instances`), held to the hashes it
recorded.
"""

from __future__ import annotations

import glob
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from gfobench.problems import Grasp, io

#: the ``family`` column of a user instance
USER_FAMILY = "user"
_GLOB = set("*?[")


@dataclass(frozen=True)
class UserInstance:
    """One user grasp file.

    Attributes
    ----------
    name : the file's ``name`` field (the instance's name in every row).
    file : the path as given or matched.
    grasp : the grasp, SI units.
    document : the ``gfobench.grasp/1`` document of ``grasp`` (SI, every field explicit),
        what a worker rebuilds it from.
    """

    name: str
    file: str
    grasp: Grasp
    document: dict

    def stamp(self) -> dict:
        """What ``run.json`` records of the file, to refuse resuming after a change."""
        return {"file": self.file, "name": self.name,
                "instance_hash": self.grasp.content_hash}


def is_path_spec(spec: str) -> bool:
    """Whether an ``--instances`` item names files (see the module docstring)."""
    return bool(_GLOB & set(spec)) or spec.endswith(".json") or os.path.exists(spec)


def expand(spec: str, option: str) -> tuple[list[str], list[str]]:
    """The files of one path spec, sorted; and the faults (nothing matched)."""
    if os.path.isdir(spec):
        files = sorted(os.path.normpath(p) for p in Path(spec).glob("*.json") if p.is_file())
        return files, [] if files else [f"{option}: {spec}: folder holds no *.json file"]
    if _GLOB & set(spec):
        files = sorted(os.path.normpath(f) for f in glob.glob(spec) if os.path.isfile(f))
        return files, [] if files else [f"{option}: {spec!r}: no file matches"]
    return [os.path.normpath(spec)], []


def rebuild(document: dict, file: str) -> Grasp:
    """The grasp of a user instance from its document (in a worker)."""
    return io.from_dict(document, source=file)


def _reserved(name: str) -> str | None:
    """Why ``name`` cannot name a user instance (None: it can)."""
    from gfobench.problems import families, instances, load_ratio

    if "|" in name or ";" in name:
        return "must not hold '|' or ';' (run keys and section lists use them)"
    if name in instances.builtin_names():
        return "is a built-in instance's name; rename the file's instance"
    if families.is_member_name(name) or load_ratio.is_member_name(name):
        return "has the form of a generated instance's name; rename the file's instance"
    return None


def load_files(files: Sequence[str], taken: dict[str, str] | None = None
               ) -> tuple[list[UserInstance], list[str]]:
    """Every file validated: the user instances and the faults, one line each
    (``FILE: FIELD: RULE``). ``taken`` maps names already used to their file."""
    taken = dict(taken or {})
    out, faults = [], []
    for file in dict.fromkeys(files):
        try:
            grasp = io.load(file)
        except io.GraspFileError as error:
            faults += error.faults
            continue
        why = _reserved(grasp.name)
        if why is not None:
            faults.append(f"{file}: name: {grasp.name!r} {why}")
        elif grasp.name in taken:
            faults.append(f"{file}: name: {grasp.name!r} is also the name in {taken[grasp.name]}"
                          "; instance names must be unique")
        else:
            taken[grasp.name] = file
            out.append(UserInstance(grasp.name, file, grasp, io.to_dict(grasp)))
    return out, faults


def resolve(specs: Sequence[str], dataset: str | None
            ) -> tuple[list[str], list[UserInstance], list[UserInstance], list[str]]:
    """``--instances`` items and ``--dataset``: the names (path specs replaced by their
    instances' names, in order), the ``--instances`` user instances, the ``--dataset``
    ones and the faults."""
    names: list[str] = []
    files: list[str] = []
    faults: list[str] = []
    spec_files: dict[str, list[str]] = {}
    for spec in specs:
        if is_path_spec(spec):
            found, why = expand(spec, "--instances")
            faults += why
            spec_files[spec] = found
            files += found
    dataset_files: list[str] = []
    if dataset is not None:
        if not os.path.isdir(dataset):
            faults.append(f"--dataset: {dataset}: not a folder")
        else:
            dataset_files, why = expand(dataset, "--dataset")
            faults += why
    loaded, file_faults = load_files([*files, *dataset_files])
    by_file = {u.file: u for u in loaded}
    given = [by_file[f] for f in dict.fromkeys(files) if f in by_file]
    in_dataset = [by_file[f] for f in dataset_files if f in by_file]
    for spec in specs:
        if spec in spec_files:
            names += [by_file[f].name for f in spec_files[spec] if f in by_file]
        else:
            names.append(spec)
    return names, given, in_dataset, faults + file_faults


def run_instances(user_files: list[dict] | None) -> tuple[dict[str, Grasp], list[str]]:
    """The user instances of a stored run, read back from the files its ``run.json``
    records (``user_files``: :meth:`UserInstance.stamp` each; paths as the run was given
    them): name → grasp, and the faults, one line per file that is gone, no longer valid
    or changed since the run (its instance's name or content hash differs)."""
    entries = user_files or []
    loaded, faults = load_files([entry["file"] for entry in entries])
    gone = {entry["file"] for entry in entries
            if not os.path.isabs(entry["file"]) and not os.path.exists(entry["file"])}
    # a path the run was given relative to the folder it ran in
    faults = [fault + "; the run was given this path relative to the folder it ran in: "
              "run the command from there" if fault.split(": ", 1)[0] in gone else fault
              for fault in faults]
    by_file = {user.file: user for user in loaded}
    grasps = {}
    for entry in entries:
        user = by_file.get(entry["file"])
        if user is None:  # its faults are listed
            continue
        if user.stamp() != entry:
            faults.append(f"{entry['file']}: changed since the run (instance "
                          f"{entry['name']!r} {entry['instance_hash']} → {user.name!r} "
                          f"{user.grasp.content_hash}); restore it")
        else:
            grasps[user.name] = user.grasp
    return grasps, faults


def resume_faults(old: list[dict] | None, new: list[dict]) -> list[str]:
    """Why a run made with the user files ``old`` (``run.json``) cannot resume with the
    files as they are now, ``new`` (:meth:`UserInstance.stamp` each; empty: it can)."""
    if old is None:
        return []
    now = {entry["file"]: entry for entry in new}
    then = {entry["file"]: entry for entry in old}
    faults = []
    for file, entry in then.items():
        current = now.get(file)
        if current is None:
            faults.append(f"{file}: the run used it, it is gone now; restore it or choose "
                          "another --out")
        elif current != entry:
            faults.append(f"{file}: changed since the run started (instance "
                          f"{entry['name']!r} {entry['instance_hash']} → {current['name']!r} "
                          f"{current['instance_hash']}); restore it or choose another --out")
    faults += [f"{file}: added since the run started; remove it or choose another --out"
               for file in now if file not in then]
    return faults
