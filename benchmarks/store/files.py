"""The files of a run folder: opened never through a symbolic link, written through a
temporary file and a rename; ``run.json`` and its schema; the folder's lock."""

from __future__ import annotations

import contextlib
import errno
import json
import os
import stat
from pathlib import Path

JOURNAL = "journal.jsonl"
RUN_JSON = "run.json"
RUN_SCHEMA = "gfobench.run/1"
#: the largest ``run.json`` read [bytes] (a real one is a few kB)
RUN_JSON_MAX_BYTES = 1 << 20
#: the lock file of a run folder (holds the pid of the ``gfobench run`` using it)
LOCK = "run.lock"
#: what a run folder may hold before it has a ``run.json`` (a run that stopped at once)
PRE_RUN_FILES = frozenset({LOCK, RUN_JSON + ".tmp"})


class StoreError(ValueError):
    """A run folder that cannot be read; the message is one line naming file and fault."""



def open_regular(path: Path, flags: int) -> int:
    """``os.open`` of a regular file that is not a symbolic link (a StoreError else; a FIFO
    is opened without blocking, then refused)."""
    try:
        fd = os.open(path, flags | os.O_NOFOLLOW | os.O_NONBLOCK | os.O_CLOEXEC, 0o644)
    except OSError as error:
        if error.errno == errno.ELOOP:
            raise StoreError(f"{path}: a symbolic link; a run folder's files are never "
                             "followed") from None
        raise StoreError(f"{path}: cannot open ({error.strerror})") from None
    if not stat.S_ISREG(os.fstat(fd).st_mode):
        os.close(fd)
        raise StoreError(f"{path}: not a regular file")
    return fd


def read_regular(path: Path) -> bytes:
    """The bytes of a regular file, not through a symbolic link (a StoreError else)."""
    fd = open_regular(path, os.O_RDONLY)
    with os.fdopen(fd, "rb") as handle:
        return handle.read()


def fresh_tmp(path: Path) -> Path:
    """``path``'s temporary name, with whatever was there (a symbolic link too) removed."""
    tmp = path.with_name(path.name + ".tmp")
    with contextlib.suppress(FileNotFoundError):
        tmp.unlink()
    return tmp


#: run.json keys → (the types allowed, required)
RUN_JSON_KEYS: dict[str, tuple[tuple[type, ...], bool]] = {
    "schema": ((str,), True), "run_id": ((str,), True), "suite": ((str,), True),
    "options": ((dict,), True), "results_schema": ((int,), False),
    "solvers": ((dict,), False), "unsupported": ((list,), False), "units": ((int,), False),
    "time_limit_s": ((int, float), False), "settings": ((list,), False),
    "repeats": ((list,), False), "executor": ((dict,), False),
    "parallel_timings": ((bool,), False), "started": ((str, type(None)), False),
    "finished": ((str, type(None)), False), "wall_time_s": ((int, float), False),
    "environment": ((dict,), False),
}


def run_json_faults(data) -> list[str]:
    """Why ``data`` is not a ``run.json`` of :data:`RUN_SCHEMA` (empty: it is one)."""
    if not isinstance(data, dict):
        return [f"must be a JSON object, not a {type(data).__name__}"]
    faults = []
    for key, (types, required) in RUN_JSON_KEYS.items():
        if key not in data:
            if required:
                faults.append(f"{key}: missing")
            continue
        value = data[key]
        if not isinstance(value, types) or (isinstance(value, bool) and bool not in types):
            faults.append(f"{key}: must be {' or '.join(_TYPE_NAMES[t] for t in types)}")
    if isinstance(data.get("schema"), str) and data["schema"] != RUN_SCHEMA:
        faults.append(f"schema: {data['schema']!r} is not {RUN_SCHEMA!r}")
    return faults


_TYPE_NAMES = {str: "a string", dict: "an object", int: "an integer", float: "a number",
               list: "an array", bool: "true or false", type(None): "null"}


def read_run_json(run_dir: Path) -> dict:
    """``run.json`` of a run folder ({} when absent), checked against its schema (a
    StoreError naming the first fault when unreadable or off the schema)."""
    path = Path(run_dir) / RUN_JSON
    if not os.path.lexists(path):
        return {}
    try:
        fd = open_regular(path, os.O_RDONLY)
        with os.fdopen(fd, "rb") as handle:
            raw = handle.read(RUN_JSON_MAX_BYTES + 1)
        if len(raw) > RUN_JSON_MAX_BYTES:
            raise StoreError(f"{path}: larger than {RUN_JSON_MAX_BYTES} bytes")
        data = json.loads(raw.decode("utf-8"))
    except StoreError:
        raise
    except (OSError, ValueError) as error:
        raise StoreError(f"{path}: unreadable ({error})") from None
    faults = run_json_faults(data)
    if faults:
        raise StoreError(f"{path}: {faults[0]} (not a {RUN_SCHEMA} file)")
    return data


def write_run_json(run_dir: Path, data: dict) -> None:
    """Write ``run.json`` atomically (a temporary file, then a rename); no NaN or ±inf."""
    path = Path(run_dir) / RUN_JSON
    text = json.dumps(data, indent=1, sort_keys=False, allow_nan=False) + "\n"
    tmp = fresh_tmp(path)
    with os.fdopen(open_regular(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL), "wb") as handle:
        handle.write(text.encode("utf-8"))
    os.replace(tmp, path)


def _fault(error: OSError) -> str:
    return error.strerror or type(error).__name__


class RunLock:
    """An exclusive lock on a run folder: ``fcntl.flock`` on its :data:`LOCK` file, which
    holds the pid of the holder. Released when the holder exits, however it exits (the
    kernel drops the lock with the file descriptor); the file itself stays."""

    def __init__(self, run_dir: Path, created: bool = False):
        self.path = Path(run_dir) / LOCK
        self.created = created
        self._fd: int | None = None

    def acquire(self) -> None:
        """Take the lock, or a StoreError naming the pid of the process that holds it."""
        import fcntl

        fd = open_regular(self.path, os.O_RDWR | os.O_CREAT)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as error:
            holder = os.read(fd, 32).decode("ascii", "replace").strip() or "unknown"
            os.close(fd)
            if error.errno in (errno.EWOULDBLOCK, errno.EAGAIN):
                raise StoreError(f"{self.path.parent}: in use by another gfobench run (pid "
                                 f"{holder}); wait for it to end or choose another --out"
                                 ) from None
            raise StoreError(f"{self.path}: cannot lock ({_fault(error)})") from None
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode("ascii"))
        os.fsync(fd)
        self._fd = fd

    def release(self) -> None:
        """Drop the lock; a folder this run created and left without a ``run.json`` (the
        run was refused before it began) is removed again."""
        if self._fd is None:
            return
        folder = self.path.parent
        if self.created and set(os.listdir(folder)) <= PRE_RUN_FILES:
            for name in PRE_RUN_FILES:
                with contextlib.suppress(FileNotFoundError):
                    (folder / name).unlink()
            with contextlib.suppress(OSError):
                folder.rmdir()
        os.close(self._fd)
        self._fd = None

    def __enter__(self) -> RunLock:
        self.acquire()
        return self

    def __exit__(self, *exc) -> None:
        self.release()


def open_run_dir(run_dir: Path) -> RunLock:
    """Make ``run_dir`` (``--out``) ready for a run and lock it: created when missing; an
    existing folder must be a run (hold ``run.json``) or empty. The lock is held on
    return; a StoreError (one line) names why the folder cannot be used."""
    run_dir = Path(run_dir)
    try:
        created = not os.path.lexists(run_dir)
        if not created and not run_dir.is_dir():
            raise StoreError(f"--out {run_dir}: exists and is not a folder")
        run_dir.mkdir(parents=True, exist_ok=True)
        if not os.path.lexists(run_dir / RUN_JSON):
            others = sorted(set(os.listdir(run_dir)) - PRE_RUN_FILES)
            if others:
                raise StoreError(f"--out {run_dir}: an existing folder that is not a "
                                 f"gfobench run (no {RUN_JSON}; it holds {others[0]!r}); "
                                 "choose another --out")
    except OSError as error:
        raise StoreError(f"--out {run_dir}: cannot use it as a run folder "
                         f"({_fault(error)})") from None
    lock = RunLock(run_dir, created)
    lock.acquire()
    return lock
