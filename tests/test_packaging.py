"""The package list of pyproject.toml: a non-editable install (a wheel) holds only the
packages listed there, so a new subpackage left out of it would be missing from every
installed copy while the checkout's tests still pass."""

from __future__ import annotations

import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
#: folders of the checkout that are not part of the package
OUTSIDE = {".venv", "build", "tests", "results", ".git"}


def test_every_subpackage_of_the_checkout_is_listed_in_pyproject():
    setuptools = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))[
        "tool"]["setuptools"]
    found = {"gfobench"}
    for folder in ROOT.iterdir():
        if folder.is_dir() and folder.name not in OUTSIDE:
            found |= {".".join(("gfobench", *init.parent.relative_to(ROOT).parts))
                      for init in folder.rglob("__init__.py")}
    listed = set(setuptools["packages"]) - {"gfobench.report.templates"}
    assert found == listed
    for name in listed - {"gfobench"}:
        top = ".".join(name.split(".")[:2])
        assert (ROOT / setuptools["package-dir"][top]).is_dir(), name
