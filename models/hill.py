"""The pendulum's exact small-angle Hill equation and its first-order Mathieu map
(docs/MODEL.md §4).

Prescribed length ``r(t) = L (1 + epsilon cos Omega t)``; small angles; with ``x = r theta``
the angular equation ``r theta'' + 2 r' theta' + g theta = 0`` becomes exactly::

    x'' + 2 zeta omega0 x' + ((g - r'') / r) x = 0,        omega0 = sqrt(g / L)

(``zeta = 0`` is the pendulum; ``zeta > 0`` is an optional linear damping, put on ``x``
with the constant rate ``zeta omega0``, which for ``epsilon = 0`` is exactly the damped
model ``theta'' + 2 zeta omega0 theta' + omega0^2 theta = 0`` of :mod:`models.linear`).
In ``tau = Omega t / 2`` (period pi), with ``rho = Omega / omega0``, ``a = 4 / rho^2``::

    x_tt + (4 zeta / rho) x_t + (a + 4 epsilon cos 2tau) / (1 + epsilon cos 2tau) x = 0

Everything is in the dimensionless ``(omega_ratio = Omega/omega0, epsilon)``; every
function broadcasts its array arguments.
"""

from __future__ import annotations

import numpy as np
from scipy.special import mathieu_a, mathieu_b

from models.checks import InputError, check_nonnegative, check_positive
from models.dynamics import G
from models.floquet import (
    CHART_STEPS,
    PRECISE_STEPS,
    as_finite_array,
    half_period,
    multipliers_from_trace,
    nth_boundary,
    trace_from_half,
)
from models.linear import constant_length_model, natural_frequency
from models.spectrum import dominant_modulation

__all__ = [
    "hill_to_mathieu",
    "mathieu_to_hill",
    "hill_trace",
    "hill_multipliers",
    "hill_is_stable",
    "hill_boundary",
    "first_order_boundary",
    "place_forcing",
    "check_hill_point",
]

_ALPHA, _BETA = 4.0, 1.0  # Q = (a + 4 eps c) / (1 + eps c) in the form of models.floquet


def check_hill_point(omega_ratio, epsilon) -> tuple[np.ndarray, np.ndarray]:
    """``(rho, epsilon)`` as arrays, checked: ``rho = Omega/omega0 > 0``, ``0 <= epsilon < 1``
    (r > 0); raise :class:`models.checks.InputError` naming the first bad value."""
    rho = as_finite_array("omega_ratio", omega_ratio)
    eps = as_finite_array("epsilon", epsilon)
    if (rho <= 0).any():
        raise InputError(f"omega_ratio must be positive, got {float(rho[rho <= 0].flat[0])!r}")
    bad = (eps < 0) | (eps >= 1)
    if bad.any():
        raise InputError(f"epsilon must lie in [0, 1) (r > 0), got {float(eps[bad].flat[0])!r}")
    return rho, eps


def hill_to_mathieu(omega_ratio, epsilon) -> tuple[np.ndarray, np.ndarray]:
    """First-order map from ``(Omega/omega0, epsilon)`` to Mathieu's ``(a, q)``.

    Returns
    -------
    (ndarray, ndarray)
        ``a = 4 / rho^2`` and ``q = -2 epsilon (rho^2 - 1) / rho^2``, ``rho = Omega/omega0``.

    Notes
    -----
    Expand ``(a + 4 eps c)/(1 + eps c) = a + (4 - a) eps c + O(eps^2)`` and match
    ``a - 2 q cos 2tau`` (docs/MODEL.md §4; cf. McLachlan (1947), §1.3 for the pendulum with a
    moving support). Principal resonance ``rho = 2``: ``a = 1``, ``q = -1.5 epsilon``.
    """
    rho, eps = check_hill_point(omega_ratio, epsilon)
    return 4.0 / rho**2, -2.0 * eps * (rho**2 - 1.0) / rho**2


def mathieu_to_hill(a, q) -> tuple[np.ndarray, np.ndarray]:
    """Inverse of :func:`hill_to_mathieu`: ``rho = 2/sqrt(a)``, ``epsilon = -2 q/(4 - a)``.

    NaN where there is no pendulum image (``a <= 0``, or ``a = 4`` with ``q != 0``). The
    sign of ``epsilon`` is kept: a point with ``epsilon < 0`` lies off the chart.
    """
    a = as_finite_array("a", a)
    q = as_finite_array("q", q)
    with np.errstate(divide="ignore", invalid="ignore"):
        rho = np.where(a > 0, 2.0 / np.sqrt(np.where(a > 0, a, 1.0)), np.nan)
        eps = np.where((a > 0) & (a != 4.0), -2.0 * q / (4.0 - a), np.nan)
    return rho, eps


def _damped_half(rho, eps, zeta, steps):
    zeta = as_finite_array("zeta", zeta)
    if (zeta < 0).any():
        raise InputError(f"zeta must be non-negative, got {float(zeta[zeta < 0].flat[0])!r}")
    mu = 2.0 * zeta / rho  # damping rate in tau units: x_tt + 2 mu x_t + Q x = 0
    return half_period(4.0 / rho**2, eps, mu**2, _ALPHA, _BETA, steps), np.exp(-np.pi * mu)


def hill_trace(omega_ratio, epsilon, *, zeta=0.0, steps: int = CHART_STEPS) -> np.ndarray:
    """Trace of the monodromy matrix of ``(x, x')`` over one forcing period ``2 pi/Omega``.

    Parameters
    ----------
    omega_ratio : array_like
        ``Omega / omega0`` (dimensionless), > 0.
    epsilon : array_like
        Relative modulation depth (dimensionless), in [0, 1).
    zeta : array_like
        Damping ratio of the ``x`` equation (see the module docstring), >= 0.
    steps : int
        Magnus steps over the half period (default: relative error below 1e-9 for
        epsilon <= 0.6, 5e-7 up to 0.95; the coefficient grows sharp as epsilon -> 1).

    Returns
    -------
    ndarray, broadcast shape of the inputs

    Notes
    -----
    With ``mu = 2 zeta / rho``, ``x = exp(-mu tau) z`` turns the damped equation into the
    undamped Hill equation ``z'' + (Q - mu^2) z = 0``, still even, so ``M_x = exp(-mu pi)
    M_z`` and ``tr M_z = 2 (z1 z2' + z1' z2)(pi/2)`` (Magnus & Winkler, *Hill's Equation*
    (1966), §§1.1, 1.2); ``det M_x = exp(-2 mu pi)``.
    """
    rho, eps = check_hill_point(omega_ratio, epsilon)
    half, decay = _damped_half(rho, eps, zeta, steps)
    return decay * trace_from_half(half)


def hill_multipliers(omega_ratio, epsilon, *, zeta=0.0, steps: int = CHART_STEPS) -> np.ndarray:
    """Floquet multipliers over one forcing period, complex, shape (broadcast shape, 2).

    Larger modulus first; product ``exp(-4 pi zeta / rho)``. A solution grows by
    ``|lambda_1|`` per period ``2 pi / Omega``, i.e. at the rate
    ``Omega ln|lambda_1| / (2 pi)`` per second.

    Notes
    -----
    Roots of ``lambda^2 - tr M lambda + det M = 0`` (Floquet; Magnus & Winkler (1966),
    §1.2), with ``tr M`` from :func:`hill_trace`.
    """
    rho, eps = check_hill_point(omega_ratio, epsilon)
    half, decay = _damped_half(rho, eps, zeta, steps)
    return multipliers_from_trace(decay * trace_from_half(half), decay**2)


def hill_is_stable(omega_ratio, epsilon, *, zeta=0.0, steps: int = CHART_STEPS) -> np.ndarray:
    """True where no solution grows: ``|tr M| < 1 + det M`` (``|tr M| < 2`` undamped).

    Notes
    -----
    For a real 2x2 matrix with ``0 < det M <= 1`` both eigenvalues lie inside the unit
    circle iff ``|tr M| < 1 + det M`` (Jury's criterion for ``lambda^2 - T lambda + D``;
    Magnus & Winkler (1966), §1.2 for ``D = 1``). Damped: asymptotic stability.
    """
    rho, eps = check_hill_point(omega_ratio, epsilon)
    half, decay = _damped_half(rho, eps, zeta, steps)
    return np.abs(decay * trace_from_half(half)) < 1.0 + decay**2


def hill_boundary(n: int, side: str, epsilon, *, steps: int = PRECISE_STEPS) -> np.ndarray:
    """Exact boundary of the ``n``-th Hill tongue (undamped), as ``Omega/omega0`` vs epsilon.

    Parameters
    ----------
    n : int
        Tongue index: its tip is at ``Omega/omega0 = 2/n`` for ``epsilon -> 0``.
    side : {"a", "b"}
        ``a``: boundary where the even solution is (anti)periodic; ``b``: the odd one
        (the same naming as ``scipy.special.mathieu_a`` / ``mathieu_b``).
    epsilon : array_like
        Modulation depths, in [0, 1).
    steps : int
        Magnus steps of the root finder's integrator.

    Returns
    -------
    ndarray, shape of ``epsilon``
        ``Omega/omega0`` on the boundary; NaN where its ``a = 4/rho^2`` is not positive.

    Notes
    -----
    Root of one half-period function in ``a`` by Brent's method, bracketed by counting
    Sturm-Liouville eigenvalues (:func:`models.floquet.nth_boundary`; McLachlan (1947),
    §4.7); the coefficient increases with ``a`` at fixed epsilon, so the ordering holds.
    """
    _, eps = check_hill_point(1.0, epsilon)
    roots = np.array([nth_boundary(int(n), side, float(e), _ALPHA, _BETA, steps)
                      for e in eps.ravel()]).reshape(eps.shape)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(roots > 0, 2.0 / np.sqrt(np.abs(roots)), np.nan)


def first_order_boundary(n: int, side: str, q) -> tuple[np.ndarray, np.ndarray]:
    """Mathieu characteristic curve ``a_n(q)`` or ``b_n(q)`` mapped onto the pendulum chart.

    Parameters
    ----------
    n : int
        Order of the characteristic value.
    side : {"a", "b"}
        ``scipy.special.mathieu_a`` or ``mathieu_b``.
    q : array_like
        Mathieu parameters along the curve, either sign (scipy applies
        ``a_2k+1(-q) = b_2k+1(q)``, so ``side`` always names the even/odd solution).

    Returns
    -------
    (ndarray, ndarray)
        ``(Omega/omega0, epsilon)`` through :func:`mathieu_to_hill`; NaN off the chart.

    Notes
    -----
    Characteristic values: Abramowitz & Stegun (1964), ch. 20; McLachlan (1947), §2.13.
    """
    if side not in ("a", "b"):
        raise InputError(f"side must be 'a' or 'b', got {side!r}")
    q = as_finite_array("q", q)
    a = mathieu_a(n, q) if side == "a" else mathieu_b(n, q)
    return mathieu_to_hill(a, q)


def place_forcing(t, r, omega0: float | None = None, *, g: float = G,
                  min_ratio: float = 0.5) -> tuple[float, float]:
    """Chart coordinates ``(Omega/omega0, epsilon)`` of a length history ``r(t)``.

    Parameters
    ----------
    t, r : ndarray, shape (n,)
        Times, s, and cable length, m (e.g. an OCP optimum or a heuristic run).
    omega0 : float, optional
        Reference frequency, rad/s. Default: from the poles of the constant-length model
        at the mean length (:func:`models.linear.natural_frequency`), ``sqrt(g / Lmean)``.
    g : float
        Gravity, m/s^2 (used only for the default ``omega0``).
    min_ratio : float
        Lowest Omega/omega0 searched for the peak. An optimum that shortens the cable and
        lets it out again has most of its detrended variance in that slow drift, far below
        any tongue it pumps in; the default 0.5 keeps tongues 1-3 (tips at 2, 1, 2/3).

    Returns
    -------
    (float, float)
        Dominant modulation frequency over ``omega0`` and its relative depth.

    Notes
    -----
    The dominant harmonic of the linearly detrended ``r(t)``
    (:func:`models.spectrum.dominant_modulation`; docs/MODEL.md §4).
    """
    t = np.asarray(t, dtype=float)
    r = np.asarray(r, dtype=float)
    if omega0 is None:
        mean_length = check_positive("mean length", float(np.mean(r)))
        omega0, _ = natural_frequency(constant_length_model(mean_length, g=g))
    omega0 = check_positive("omega0", omega0)
    mod = dominant_modulation(t, r, min_frequency=min_ratio * omega0)
    return mod.frequency / omega0, check_nonnegative("epsilon", mod.depth)
