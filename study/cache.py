"""A results cache keyed by what determines a result: the full configuration and the code.

A case's key is the SHA-256 of its canonical configuration (every key spelled out, as
:func:`ocp.problem.config_to_dict` gives it, so a default left implicit and the same value
written out hash alike) together with the *code version*, a SHA-256 of the source files of
the ``models`` and ``ocp`` packages. Any edit of that source therefore invalidates every
cached case: conservative, but a cached number can never come from other code.

Each case is one JSON file, ``<key>.json``, written atomically, holding the key, the code
version, the configuration and the result. A file whose stored configuration or code
version does not match what is asked for (a truncated-hash collision, or a hand edit) is
treated as absent.
"""

from __future__ import annotations

import hashlib
import json
import logging
from collections.abc import Callable
from pathlib import Path

import models
import ocp
from study.io import to_jsonable, write_json

__all__ = ["code_version", "case_key", "case_path", "load_case", "store_case", "KEY_LENGTH"]

log = logging.getLogger(__name__)

KEY_LENGTH = 16
"""Hex digits kept of a case's SHA-256 (64 bits; stored records are checked in full)."""


def code_version(packages: tuple[Path, ...] | None = None) -> str:
    """SHA-256 (hex) of every ``*.py`` file of the given package folders.

    Parameters
    ----------
    packages : tuple of Path, optional
        Package folders (default: those of ``models`` and ``ocp``).

    Returns
    -------
    str
        The digest of each file's path relative to its package's parent folder and its
        bytes, in sorted path order: the same source always gives the same version.
    """
    if packages is None:
        packages = (Path(models.__file__).parent, Path(ocp.__file__).parent)
    digest = hashlib.sha256()
    files = sorted((path.relative_to(folder.parent).as_posix(), path)
                   for folder in packages for path in folder.rglob("*.py")
                   if "__pycache__" not in path.parts)
    for name, path in files:
        digest.update(name.encode() + b"\0")
        digest.update(path.read_bytes() + b"\0")
    return digest.hexdigest()


def _canonical(config: dict, version: str) -> str:
    return json.dumps({"config": to_jsonable(config), "code_version": version},
                      sort_keys=True, separators=(",", ":"))


def case_key(config: dict, version: str) -> str:
    """The cache key of one case: a hex digest of its full configuration and the code.

    Parameters
    ----------
    config : dict
        The case's full nested configuration (as :func:`ocp.problem.config_to_dict` gives).
    version : str
        :func:`code_version`.
    """
    return hashlib.sha256(_canonical(config, version).encode()).hexdigest()[:KEY_LENGTH]


def case_path(folder: str | Path, key: str) -> Path:
    """Where the case ``key`` is stored in ``folder``."""
    return Path(folder) / f"{key}.json"


def load_case(folder: str | Path, key: str, config: dict, version: str,
              check: Callable[[dict], str | None] | None = None) -> dict | None:
    """The stored result of a case, or None (with a warning, so that it is computed again)
    if it is absent, unreadable, not of the stored shape, for another configuration or code
    version, or refused by ``check``.

    Parameters
    ----------
    folder, key, config, version
        Where the case is stored, and what it must hold.
    check : callable, optional
        ``check(result)`` returns why a stored result cannot be used (e.g. a missing
        field), or None.
    """
    path = case_path(folder, key)
    try:
        record = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        return None
    except (OSError, ValueError) as exc:  # UnicodeDecodeError and JSONDecodeError included
        log.warning("ignoring unreadable cache file %s (%s); solving the case again", path,
                    exc)
        return None
    if not isinstance(record, dict) or not isinstance(record.get("result"), dict):
        log.warning("ignoring cache file %s: not a stored case; solving the case again", path)
        return None
    try:
        same = _canonical(record.get("config"), str(record.get("code_version", ""))) == \
            _canonical(config, version)
    except (TypeError, ValueError):  # a config that is not plain JSON data
        same = False
    if not same:
        log.warning("ignoring cache file %s: it holds another configuration or code", path)
        return None
    reason = check(record["result"]) if check is not None else None
    if reason:
        log.warning("ignoring cache file %s: %s; solving the case again", path, reason)
        return None
    return record["result"]


def store_case(folder: str | Path, key: str, config: dict, version: str,
               result: dict) -> Path:
    """Write a case's result atomically as ``folder/<key>.json``."""
    return write_json(case_path(folder, key), {"case_id": key, "code_version": version,
                                               "config": config, "result": result})
