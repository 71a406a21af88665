"""Canonical Mathieu equation ``y'' + (a - 2 q cos 2tau) y = 0``: Floquet multipliers,
stability and characteristic curves (docs/MODEL.md §4).

Every function is vectorised: ``a`` and ``q`` broadcast together and the result has their
broadcast shape (multipliers add a trailing axis of length 2). The monodromy matrix ``M``
maps ``(y, y')`` at ``tau = 0`` to ``tau = pi``; the equation is stable (all solutions
bounded) where ``|tr M| < 2``.
"""

from __future__ import annotations

import numpy as np

from models.checks import InputError
from models.floquet import (
    CHART_STEPS,
    PRECISE_STEPS,
    as_finite_array,
    half_period,
    monodromy_from_half,
    multipliers_from_trace,
    nth_boundary,
    trace_from_half,
)

__all__ = [
    "monodromy_trace",
    "monodromy_matrix",
    "floquet_multipliers",
    "is_stable",
    "characteristic_value",
]

_ALPHA, _BETA = -2.0, 0.0  # Q = a - 2 q cos 2tau in the form of models.floquet


def _half(a, q, steps: int) -> np.ndarray:
    a = as_finite_array("a", a)
    q = as_finite_array("q", q)
    return half_period(a, q, 0.0, _ALPHA, _BETA, steps)


def monodromy_trace(a, q, *, steps: int = CHART_STEPS) -> np.ndarray:
    """Trace of the monodromy matrix over one period ``pi``.

    Parameters
    ----------
    a, q : array_like
        Mathieu parameters (dimensionless), broadcast together.
    steps : int
        Magnus steps over the half period. The default 64 gives a relative error of
        ``tr M`` below 2e-8 for ``q <= 10, -15 <= a <= 30`` (measured against 1024 steps
        and against DOP853 in ``tests/test_mathieu.py``).

    Returns
    -------
    ndarray, broadcast shape of ``a`` and ``q``
        ``tr M = y1(pi) + y2'(pi)``.

    Notes
    -----
    The coefficient is even in ``tau``, so ``tr M = 2 (y1 y2' + y1' y2)(pi/2)`` from the
    half-period values of the even and odd fundamental solutions (McLachlan, *Theory and
    Application of Mathieu Functions* (1947), §4.7; Magnus & Winkler, *Hill's Equation*
    (1966), §1.1). Integrated by the sixth-order Magnus method of :mod:`models.floquet`.
    """
    return trace_from_half(_half(a, q, steps))


def monodromy_matrix(a, q, *, steps: int = CHART_STEPS) -> np.ndarray:
    """Monodromy matrix ``M = Y(pi)``, shape (broadcast shape, 2, 2).

    Notes
    -----
    ``M = S Y(pi/2)^-1 S Y(pi/2)``, ``S = diag(1, -1)`` (even coefficient; Magnus &
    Winkler, *Hill's Equation*, §1.1); ``det M = 1``.
    """
    return monodromy_from_half(_half(a, q, steps))


def floquet_multipliers(a, q, *, steps: int = CHART_STEPS) -> np.ndarray:
    """The two Floquet multipliers over one period ``pi``.

    Parameters
    ----------
    a, q : array_like
        Mathieu parameters, broadcast together.
    steps : int
        Magnus steps over the half period.

    Returns
    -------
    ndarray of complex, shape (broadcast shape, 2)
        Eigenvalues of ``M``, larger modulus first (a conjugate pair on the unit circle:
        positive imaginary part first). Their product is 1.

    Notes
    -----
    The roots of ``lambda^2 - tr M lambda + 1 = 0`` (Floquet's theorem, ``det M = 1`` by
    Liouville's formula; McLachlan (1947), §4.7).
    """
    return multipliers_from_trace(monodromy_trace(a, q, steps=steps), 1.0)


def is_stable(a, q, *, steps: int = CHART_STEPS) -> np.ndarray:
    """True where all solutions are bounded, ``|tr M| < 2``; broadcast shape of a, q.

    Notes
    -----
    McLachlan (1947), §4.7: ``|tr M| < 2`` gives multipliers ``exp(+-i nu pi)`` on the unit
    circle with non-integer ``nu``; on ``|tr M| = 2`` (the characteristic curves) a
    periodic solution coexists with a linearly growing one, classed unstable here.
    """
    return np.abs(monodromy_trace(a, q, steps=steps)) < 2.0


def characteristic_value(n: int, side: str, q, *, steps: int = PRECISE_STEPS) -> np.ndarray:
    """Characteristic value ``a_n(q)`` (side ``"a"``) or ``b_n(q)`` (side ``"b"``).

    Computed from the Floquet solutions (no series, no scipy), as an independent
    counterpart of ``scipy.special.mathieu_a`` / ``mathieu_b``.

    Parameters
    ----------
    n : int
        Order: ``n >= 0`` for ``a``, ``n >= 1`` for ``b``.
    side : {"a", "b"}
        ``a``: the even periodic solution ``ce_n``; ``b``: the odd one ``se_n``.
    q : array_like
        Mathieu parameter(s), any sign.
    steps : int
        Magnus steps of the integrator used by the root finder.

    Returns
    -------
    ndarray, shape of ``q``
        The tongue boundaries: tongue ``n >= 1`` lies between ``b_n`` and ``a_n``
        (``tr M = +2`` for even ``n``, ``-2`` for odd ``n``).

    Notes
    -----
    Brent's method on one half-period function per curve, bracketed by counting
    Sturm-Liouville eigenvalues (see :func:`models.floquet.nth_boundary`); McLachlan
    (1947), §§2.13, 4.7.
    """
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)):
        raise InputError(f"n must be an integer, got {n!r}")
    q = as_finite_array("q", q)
    values = [nth_boundary(int(n), side, float(v), _ALPHA, _BETA, steps) for v in q.ravel()]
    return np.asarray(values, dtype=float).reshape(q.shape)
