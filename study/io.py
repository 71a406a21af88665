"""Atomic writes: every output goes to a temporary file in the target folder, then is
renamed over the target, so a crash or Ctrl-C never leaves a half-written file.

A file is only ever *replaced* (a new inode renamed over the old name), never rewritten in
place, so a file hard-linked into another folder keeps its content there
(:mod:`study.folders` relies on this to carry a result's files forward without copying).

Whole result folders, written as one run and swapped in at the end, are in
:mod:`study.folders`.
"""

from __future__ import annotations

import gc
import json
import math
import os
import signal
import tempfile
import threading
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
    "signals_deferred",
    "split_timings",
    "merge_timings",
    "TIMING_KEYS",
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


@contextmanager
def signals_deferred() -> Iterator[list[int]]:
    """Hold SIGINT and SIGTERM back (main thread only) and deliver them on leaving.

    For steps that must not be cut in two (swapping a result folder in), or that turn an
    interrupt into a misleading error (matplotlib's renderer reports a Ctrl-C landing in
    it as ``ValueError: Invalid affine transformation matrix``). Yields the list of the
    signals held back so far, so that a long step can stop at a safe point between its
    pieces (raising there; the signal is delivered on leaving)."""
    if threading.current_thread() is not threading.main_thread():
        yield []
        return
    caught: list[int] = []
    kinds = (signal.SIGINT, signal.SIGTERM)
    previous = {kind: signal.signal(kind, lambda number, frame: caught.append(number))
                for kind in kinds}
    try:
        yield caught
    finally:
        for kind, handler in previous.items():
            signal.signal(kind, handler)
        if caught:
            handler = previous[caught[0]]
            if callable(handler):
                handler(caught[0], None)
            elif handler == signal.SIG_DFL:
                os.kill(os.getpid(), caught[0])


def save_figure(target: str | Path, figure, dpi: int = 120) -> Path:
    """Save a matplotlib figure as PNG atomically, close it and free it.

    An interrupt waits for the rendering (which would report it as a ValueError) and for
    the figure's reference cycles to be collected: collected later, at a random moment,
    their weakref callbacks would swallow a Ctrl-C landing in them ("Exception ignored")."""
    import matplotlib.pyplot as plt

    try:
        with atomic_path(target) as tmp:
            with signals_deferred():
                figure.savefig(tmp, dpi=dpi, format="png", metadata={"Software": None})
    finally:
        with signals_deferred():
            plt.close(figure)
            figure.clear()
            gc.collect()
    return Path(target)


def prepare_out_dir(out: str | Path) -> Path:
    """Return ``out`` as a Path, creating it; refuse a path that exists and is not a folder
    (for folders written file by file, such as the study's top folder; a command's result
    folder is a :class:`study.folders.ResultFolder`)."""
    from models.checks import InputError

    out = Path(out)
    if out.exists() and not out.is_dir():
        raise InputError(f"--out must be a folder, but {str(out)!r} is a file")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"--out {str(out)!r}: cannot create the folder ({exc.strerror})") from None
    return out


TIMING_KEYS = ("wall_s", "timings_s", "chart_seconds", "finite_amplitude_chart_seconds",
               "finite_amplitude_seconds")
"""Keys of wall times in the commands' summaries (with every key ending in ``time_s``):
they change from run to run, so they go to an untracked ``*_timing.json`` beside the
summary (:func:`split_timings`), which stays byte-stable."""


def _is_timing(key: str) -> bool:
    return key in TIMING_KEYS or key.endswith("time_s")


def split_timings(data: dict) -> tuple[dict, dict]:
    """``(data without its wall times, the wall times)``, both nested like ``data``.

    Timings are found by key (:data:`TIMING_KEYS`, ``*time_s``) in ``data``, its nested
    dicts and lists of dicts (a list's timings are a list of the same length);
    :func:`merge_timings` puts them back.
    """
    kept, timings = {}, {}
    for key, value in data.items():
        if _is_timing(key):
            timings[key] = value
        elif isinstance(value, dict):
            kept[key], inner = split_timings(value)
            if inner:
                timings[key] = inner
        elif isinstance(value, list) and value and all(isinstance(v, dict) for v in value):
            pairs = [split_timings(item) for item in value]
            kept[key] = [item for item, _ in pairs]
            if any(inner for _, inner in pairs):
                timings[key] = [inner for _, inner in pairs]
        else:
            kept[key] = value
    return kept, timings


def merge_timings(data: dict, timings: dict) -> dict:
    """The inverse of :func:`split_timings`."""
    merged = dict(data)
    for key, value in timings.items():
        here = merged.get(key)
        if _is_timing(key):
            merged[key] = value
        elif isinstance(value, dict) and isinstance(here, dict):
            merged[key] = merge_timings(here, value)
        elif isinstance(value, list) and isinstance(here, list) and len(value) == len(here):
            merged[key] = [merge_timings(a, b) for a, b in zip(here, value, strict=True)]
        else:
            merged[key] = value
    return merged
