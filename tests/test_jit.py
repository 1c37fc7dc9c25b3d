"""The compiled-kernel cache: one directory per digest of every kernel source, so that a
change in a callee's file (numba watches only a function's own file) recompiles its
callers."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

from gfobench.problems import _jit


def test_kernel_sources_are_every_file_that_compiles_kernels():
    users = {str(path.relative_to(_jit.ROOT)) for folder in ("problems", "solvers", "benchmarks",
                                                              "report")
             for path in (_jit.ROOT / folder).rglob("*.py")
             if "_jit import njit" in path.read_text()}
    assert set(_jit.KERNEL_SOURCES) == users | {"problems/_jit.py"}


def test_the_cache_directory_follows_every_kernel_source(tmp_path, monkeypatch):
    for name in _jit.KERNEL_SOURCES:
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(_jit.ROOT / name, tmp_path / name)
    monkeypatch.setattr(_jit, "ROOT", tmp_path)
    _jit.cache_dir.cache_clear()
    try:
        before = _jit.cache_dir()
        with open(tmp_path / "problems/sigma.py", "a") as handle:
            handle.write("\n# an edit of a callee's file\n")
        _jit.cache_dir.cache_clear()
        after = _jit.cache_dir()
    finally:
        _jit.cache_dir.cache_clear()
    assert before != after
    assert Path(after).name.startswith("gfobench-numba-")


def test_compiled_kernels_are_cached_in_the_digest_directory(tmp_path):
    code = ("import numpy as np; from gfobench.problems import equilibrium; "
            "print(equilibrium.contact_offsets(np.array([0, 1, 2]))[-1])")
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path)}
    env.pop("NUMBA_DISABLE_JIT", None)
    run = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                         timeout=900)
    assert run.returncode == 0, run.stderr
    assert run.stdout.strip() == "8"
    (folder,) = tmp_path.iterdir()
    assert folder.name.startswith("gfobench-numba-")
    assert any(folder.rglob("equilibrium.contact_offsets*.nbi"))
