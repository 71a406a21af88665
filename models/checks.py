"""Input checks at the door: each names the offending argument and value."""

from __future__ import annotations

import math
from collections.abc import Iterable

__all__ = [
    "InputError",
    "check_finite",
    "check_positive",
    "check_nonnegative",
    "check_angle",
    "check_choice",
    "check_int_range",
    "reject_unknown",
]


class InputError(ValueError):
    """Bad input, refused before any work starts. The message names the value."""


def check_finite(name: str, value: float) -> float:
    """Return ``float(value)``; raise if it is not a finite real number."""
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be a number, got {value!r}") from None
    if isinstance(value, bool) or not math.isfinite(number):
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


def check_choice(name: str, value: str, choices: Iterable[str]) -> str:
    """Return ``value`` if it is one of ``choices``; raise otherwise."""
    options = tuple(choices)
    if value not in options:
        raise InputError(f"{name} must be one of {', '.join(map(repr, options))}, got {value!r}")
    return value


def check_int_range(name: str, value: int, low: int, high: int | None = None) -> int:
    """Return ``value`` if it is an integer in [low, high]; raise otherwise."""
    if isinstance(value, bool) or not isinstance(value, int):
        raise InputError(f"{name} must be an integer, got {value!r}")
    if value < low or (high is not None and value > high):
        span = f">= {low}" if high is None else f"in [{low}, {high}]"
        raise InputError(f"{name} must be an integer {span}, got {value!r}")
    return value


def reject_unknown(where: str, given: Iterable[str], known: Iterable[str]) -> None:
    """Raise if ``given`` holds a key that is not in ``known``."""
    unknown = sorted(set(given) - set(known))
    if unknown:
        raise InputError(
            f"unknown key{'s' if len(unknown) > 1 else ''} in {where}: {', '.join(unknown)} "
            f"(known: {', '.join(sorted(known))})"
        )


def _real(name: str, value: float, allow_inf: bool) -> float:
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be a number, got {value!r}") from None
    if isinstance(value, bool) or math.isnan(number):
        raise InputError(f"{name} must be a number, got {value!r}")
    if math.isinf(number) and not (allow_inf and number > 0):
        raise InputError(f"{name} must be finite, got {value!r}")
    return number
