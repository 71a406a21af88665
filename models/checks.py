"""Input checks at the door: each names the offending argument and value."""

from __future__ import annotations

import math
import numbers
import os
from collections.abc import Iterable

__all__ = [
    "InputError",
    "check_real",
    "SolveWarning",
    "check_finite",
    "check_positive",
    "check_nonnegative",
    "check_angle",
    "check_choice",
    "check_int_range",
    "reject_unknown",
    "available_memory",
    "check_memory",
    "format_bytes",
    "MEMORY_FRACTION",
]

MEMORY_FRACTION = 0.5
"""Work whose estimated memory exceeds this fraction of the memory available is refused
at the door (:func:`check_memory`), rather than failing half-way with a MemoryError."""


class InputError(ValueError):
    """Bad input, refused before any work starts. The message names the value."""


def _shown(value) -> str:
    """``repr(value)``, or a short description of an integer too long to print."""
    if isinstance(value, numbers.Integral) and abs(int(value)).bit_length() > 256:
        digits = int(abs(int(value)).bit_length() * math.log10(2)) + 1
        return f"an integer of about {digits} digits"
    return repr(value)


def check_real(name: str, value) -> float:
    """Return ``value`` as a Python float, NaN and infinities included; raise unless it is a
    real number of a numeric type.

    The one type check of every number at the door (constructors, the TOML file, the CLI):
    int, float and numpy's integer and floating types are accepted alike; bool, str,
    Decimal and other objects are refused, and so is an integer beyond the range of a
    double, each with the name of the field.
    """
    if (isinstance(value, bool) or not isinstance(value, numbers.Real)
            or type(value).__name__ == "bool_"):
        raise InputError(f"{name} must be a number, got {_shown(value)}")
    try:
        return float(value)
    except OverflowError:
        raise InputError(f"{name} = {_shown(value)} is beyond the range of a double "
                         f"(about 1.8e308)") from None
    except (TypeError, ValueError):  # a Real that cannot be a float (an exotic type)
        raise InputError(f"{name} must be a number, got {_shown(value)}") from None


class SolveWarning(RuntimeWarning):
    """Warned by ``ocp.solve`` and ``ocp.refine`` when the result they return has
    ``success`` False (it is returned all the same, with its status and message)."""


def check_finite(name: str, value: float) -> float:
    """Return ``float(value)``; raise if it is not a finite real number."""
    number = check_real(name, value)
    if not math.isfinite(number):
        raise InputError(f"{name} must be a finite number, got {value!r}")
    return number


def check_positive(name: str, value: float, *, allow_inf: bool = False) -> float:
    """Return ``value`` if it is > 0 (optionally +inf); raise otherwise."""
    number = _real(name, value, allow_inf)
    if not number > 0:
        raise InputError(f"{name} must be positive, got {value!r}")
    return number


def check_nonnegative(name: str, value: float, *, allow_inf: bool = False) -> float:
    """Return ``value`` if it is >= 0 (optionally +inf); raise otherwise."""
    number = _real(name, value, allow_inf)
    if not number >= 0:
        raise InputError(f"{name} must be non-negative, got {value!r}")
    return number


def check_angle(name: str, value: float) -> float:
    """Return ``value`` if it lies in (-pi, pi] rad; raise otherwise."""
    number = check_finite(name, value)
    if not -math.pi < number <= math.pi:
        raise InputError(f"{name} must lie in (-pi, pi] rad, got {value!r}")
    return number


def check_phase(name: str, value: float) -> float:
    """Return ``value`` if it is a phase of the swing in [0, 1] (a fraction of a quarter
    swing after the bottom, the heuristic's convention); raise otherwise."""
    number = check_finite(name, value)
    if not 0.0 <= number <= 1.0:
        raise InputError(f"{name} must lie in [0, 1], got {value!r}")
    return number


def check_choice(name: str, value: str, choices: Iterable[str]) -> str:
    """Return ``value`` if it is one of ``choices``; raise otherwise."""
    options = tuple(choices)
    if value not in options:
        raise InputError(f"{name} must be one of {', '.join(map(repr, options))}, got {value!r}")
    return value


def check_int_range(name: str, value: int, low: int, high: int | None = None) -> int:
    """Return ``int(value)`` if it is an integer (Python's or numpy's) in [low, high]; raise
    otherwise."""
    if (isinstance(value, bool) or not isinstance(value, numbers.Integral)
            or type(value).__name__ == "bool_"):
        raise InputError(f"{name} must be an integer, got {_shown(value)}")
    number = int(value)
    if number < low or (high is not None and number > high):
        span = f">= {low}" if high is None else f"in [{low}, {high}]"
        raise InputError(f"{name} must be an integer {span}, got {_shown(value)}")
    return number


def reject_unknown(where: str, given: Iterable[str], known: Iterable[str]) -> None:
    """Raise if ``given`` holds a key that is not in ``known``."""
    unknown = sorted(set(given) - set(known))
    if unknown:
        raise InputError(
            f"unknown key{'s' if len(unknown) > 1 else ''} in {where}: {', '.join(unknown)} "
            f"(known: {', '.join(sorted(known))})"
        )


def _real(name: str, value: float, allow_inf: bool) -> float:
    number = check_real(name, value)
    if math.isnan(number):
        raise InputError(f"{name} must be a number, got {value!r}")
    if math.isinf(number) and not (allow_inf and number > 0):
        raise InputError(f"{name} must be finite, got {value!r}")
    return number


def format_bytes(count: float) -> str:
    """``1536`` -> ``'1.5 KiB'``."""
    for unit in ("B", "KiB", "MiB", "GiB", "TiB"):
        if abs(count) < 1024 or unit == "TiB":
            return f"{count:.0f} {unit}" if unit == "B" else f"{count:.1f} {unit}"
        count /= 1024
    return f"{count:.1f} PiB"  # pragma: no cover


def available_memory() -> int | None:
    """Bytes of memory a new allocation can use (Linux: ``MemAvailable``), or None if the
    system does not say."""
    try:
        with open("/proc/meminfo", encoding="ascii") as handle:
            for line in handle:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (AttributeError, OSError, ValueError):
        return None


def check_memory(name: str, value, needed_bytes: float, what: str) -> None:
    """Raise if ``what`` (set by the option ``name = value``) would need more than
    ``MEMORY_FRACTION`` of the available memory.

    Parameters
    ----------
    name, value
        The option or key responsible, and its value (named in the message).
    needed_bytes : float
        The estimate, bytes.
    what : str
        What needs it, e.g. ``"the energy map"``.
    """
    available = available_memory()
    if available is not None and needed_bytes > MEMORY_FRACTION * available:
        raise InputError(f"{name} = {value!r}: {what} would need about "
                         f"{format_bytes(needed_bytes)} of memory, more than "
                         f"{MEMORY_FRACTION:.0%} of the {format_bytes(available)} available")


STEP_TOLERANCE = 1e-6
"""A duration is a whole number of fixed steps when it lies within this fraction of one
step of a multiple: far above the rounding error of ``duration / dt`` in double precision
(about 1e-16 relative, times the step count), far below any step a user means."""


def whole_steps(name: str, duration: float, dt: float, what: str = "duration") -> int:
    """The number of fixed steps ``dt`` in ``duration``, refused unless it is a positive
    whole number (:data:`STEP_TOLERANCE`).

    Parameters
    ----------
    name : str
        How the message names the duration (its argument or key).
    duration, dt : float
        s (both positive; ``dt`` already checked).
    what : str
        What the duration is, for the message.
    """
    steps = round(duration / dt)
    if steps < 1 or abs(steps * dt - duration) > STEP_TOLERANCE * dt:
        raise InputError(f"{name} must be a positive multiple of dt={dt!r}, got {duration!r}")
    return int(steps)
