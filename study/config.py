"""Configuration files: a TOML file read into ``(Problem, Collocation)``, and the overrides
a sweep applies to one key.

The dict form, and every check of its keys and values, belong to the engine
(:func:`ocp.problem.config_from_dict`); this module reads the file, which is where the
application meets the user's disk.
"""

from __future__ import annotations

import os
import stat
import sys
from dataclasses import fields
from pathlib import Path
from typing import Any

from models.checks import InputError, reject_unknown
from ocp.problem import SECTIONS, Collocation, Problem, config_from_dict

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = ["EXAMPLE_CONFIG", "DEMO_CONFIG", "MAX_CONFIG_BYTES", "load_config",
           "read_config_text", "with_override"]

EXAMPLE_CONFIG = Path(__file__).parent / "examples" / "default.toml"
"""The example problem shipped with the package (the defaults, spelled out)."""
DEMO_CONFIG = Path(__file__).parent / "examples" / "demo.toml"
"""The demo's smaller problem (``run_ocp.py demo``): 30 s on 150 intervals."""

MAX_CONFIG_BYTES = 1 << 20
"""Largest TOML file read (a configuration is a few hundred bytes)."""


def load_config(path: str | Path) -> tuple[Problem, Collocation]:
    """Read a TOML configuration (see ``study/examples/default.toml``).

    The path must name a regular file (a FIFO, a device or a folder is refused before it is
    opened, since reading one could block or never end); a UTF-8 byte-order mark is
    accepted, as editors on some systems write one.
    """
    text = read_config_text(path)
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{path}: not valid TOML ({exc})") from None
    except ValueError as exc:  # e.g. an integer of more than 4300 digits
        raise InputError(f"{path}: a value cannot be read ({exc})") from None
    return config_from_dict(raw)


def read_config_text(path: str | Path) -> str:
    """The file's text, checked: a regular file, at most MAX_CONFIG_BYTES, UTF-8."""
    if not str(path).strip():
        raise InputError(f"--config: an empty path ({str(path)!r}); give a TOML file")
    path = Path(path)
    try:
        info = os.stat(path)
    except FileNotFoundError:
        raise InputError(f"--config: no such file {str(path)!r}") from None
    except OSError as exc:
        raise InputError(f"--config: cannot read {str(path)!r} ({exc.strerror})") from None
    if stat.S_ISDIR(info.st_mode):
        raise InputError(f"--config: {str(path)!r} is a folder, not a TOML file")
    if not stat.S_ISREG(info.st_mode):
        raise InputError(f"--config: {str(path)!r} is not a regular file (a FIFO, a device or "
                         f"a socket); give a TOML file")
    if info.st_size > MAX_CONFIG_BYTES:
        raise InputError(f"--config {str(path)!r}: {info.st_size:,} bytes, more than a "
                         f"configuration can be ({MAX_CONFIG_BYTES:,})")
    try:
        data = path.read_bytes()[:MAX_CONFIG_BYTES + 1]
        return data.decode("utf-8").removeprefix("\ufeff")
    except OSError as exc:
        raise InputError(f"--config: cannot read {str(path)!r} ({exc.strerror})") from None
    except UnicodeDecodeError as exc:
        raise InputError(f"{path}: not UTF-8 text (byte 0x{exc.object[exc.start]:02x} at "
                         f"offset {exc.start}); TOML files are UTF-8") from None


def with_override(config: dict, key: str, value: Any) -> dict:
    """A copy of a nested config dict with ``section.name = value`` set (e.g. for sweeps)."""
    section, _, name = key.partition(".")
    if section not in SECTIONS or not name:
        raise InputError(f"unknown key {key!r}: expected SECTION.NAME with SECTION one of "
                         f"{', '.join(SECTIONS)}")
    reject_unknown(f"[{section}]", [name], [f.name for f in fields(SECTIONS[section])])
    updated = {s: dict(v) for s, v in config.items()}
    updated.setdefault(section, {})[name] = value
    return updated
