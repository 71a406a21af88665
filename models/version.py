"""The package version, from one source: the ``version`` of pyproject.toml.

An installed checkout (``pip install -e .``) reads it from the installed metadata; a source
tree that is not installed reads pyproject.toml beside the packages.
"""

from __future__ import annotations

import sys
from importlib import metadata
from pathlib import Path

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = ["DISTRIBUTION", "package_version"]

DISTRIBUTION = "poe-ocp"
"""The distribution name in pyproject.toml."""


def package_version() -> str:
    """The version of poe-ocp: installed metadata, else pyproject.toml, else ``0+unknown``."""
    try:
        return metadata.version(DISTRIBUTION)
    except metadata.PackageNotFoundError:
        pyproject = Path(__file__).resolve().parent.parent / "pyproject.toml"
        try:
            return str(tomllib.loads(pyproject.read_text(encoding="utf-8"))["project"]["version"])
        except (OSError, KeyError, tomllib.TOMLDecodeError):
            return "0+unknown"
