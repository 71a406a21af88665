"""Atomic writes: every output goes to a temporary file in the target folder, then is
renamed over the target, so a crash or Ctrl-C never leaves a half-written file and a
failed run never clobbers a good result."""

from __future__ import annotations

import json
import math
import os
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

__all__ = [
    "atomic_path",
    "write_text",
    "write_json",
    "write_csv",
    "save_figure",
    "prepare_out_dir",
    "to_jsonable",
]


@contextmanager
def atomic_path(target: str | Path) -> Iterator[Path]:
    """Yield a temporary path beside ``target``; rename it over ``target`` on success."""
    target = Path(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=target.suffix, dir=target.parent)
    os.close(fd)
    tmp_path = Path(tmp)
    try:
        yield tmp_path
        os.chmod(tmp_path, 0o644)  # mkstemp makes 0600; results are meant to be read
        os.replace(tmp_path, target)
    finally:
        if tmp_path.exists():
            tmp_path.unlink()


def write_text(target: str | Path, text: str) -> Path:
    """Write ``text`` to ``target`` atomically."""
    with atomic_path(target) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return Path(target)


def to_jsonable(value: Any) -> Any:
    """Convert numpy scalars/arrays and non-finite floats into JSON-safe values."""
    if isinstance(value, dict):
        return {str(k): to_jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [to_jsonable(v) for v in value]
    if hasattr(value, "tolist"):
        return to_jsonable(value.tolist())
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)  # "inf", "-inf", "nan": JSON has no literal for them
    return value


def write_json(target: str | Path, data: dict) -> Path:
    """Write ``data`` as indented JSON atomically (numpy values converted)."""
    return write_text(target, json.dumps(to_jsonable(data), indent=2, sort_keys=False) + "\n")


def write_csv(target: str | Path, frame) -> Path:
    """Write a pandas DataFrame as CSV atomically, with a fixed float format so that the
    same computation always gives byte-identical files."""
    with atomic_path(target) as tmp:
        frame.to_csv(tmp, index=False, float_format="%.10g")
    return Path(target)


def save_figure(target: str | Path, figure, dpi: int = 120) -> Path:
    """Save a matplotlib figure as PNG atomically and close it."""
    import matplotlib.pyplot as plt

    with atomic_path(target) as tmp:
        figure.savefig(tmp, dpi=dpi, format="png", metadata={"Software": None})
    plt.close(figure)
    return Path(target)


def prepare_out_dir(out: str | Path) -> Path:
    """Return ``out`` as a Path, creating it; refuse a path that exists and is not a folder."""
    from models.checks import InputError

    out = Path(out)
    if out.exists() and not out.is_dir():
        raise InputError(f"--out must be a folder, but {str(out)!r} is a file")
    out.mkdir(parents=True, exist_ok=True)
    return out
