"""Floquet machinery shared by the Mathieu and Hill charts (docs/MODEL.md §4).

Both equations are Hill equations ``y'' + Q(tau) y = 0`` with a coefficient that is even
and pi-periodic in ``tau``, of the common form::

    Q(tau) = (p1 + alpha p2 cos 2tau) / (1 + beta p2 cos 2tau) - p3

Mathieu: ``p1 = a, p2 = q, alpha = -2, beta = 0, p3 = 0``.
Pendulum (Hill): ``p1 = 4 omega0^2/Omega^2, p2 = epsilon, alpha = 4, beta = 1`` and
``p3 = mu^2`` (the damping shift, see :mod:`models.hill`).

The fundamental matrix ``Y = [[y1, y2], [y1', y2']]`` (``Y(0) = I``) is integrated over
the half period ``[0, pi/2]`` only, by the sixth-order Gauss-Legendre Magnus integrator
with closed-form exponentials in sl(2); the even symmetry then gives the whole monodromy
matrix. The same half-period values split every tongue boundary into one simple zero of a
single function (:func:`nth_boundary`).
"""

from __future__ import annotations

import math

import numba
import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from models.checks import InputError

__all__ = [
    "CHART_STEPS",
    "PRECISE_STEPS",
    "half_period",
    "trace_from_half",
    "monodromy_from_half",
    "multipliers_from_trace",
    "monodromy_ivp",
    "nth_boundary",
    "as_finite_array",
]

CHART_STEPS = 64
"""Magnus steps over the half period for charts: relative error of tr M below 2e-8 on the
default Mathieu chart and 1e-9 on the Hill chart (epsilon <= 0.6); see the tests."""

PRECISE_STEPS = 512
"""Magnus steps over the half period for boundary root finding."""

_PARALLEL_WORK = 1 << 16  # point-steps below which the serial kernel is faster
# columns of half_period() whose zeros are the curves: (side, parity of n) -> column
_COLUMN = (("a", 0, 1), ("a", 1, 0), ("b", 0, 2), ("b", 1, 3))


@numba.njit(cache=True, inline="always")
def _comm(x1, y1, z1, x2, y2, z2):
    # [X1, X2] for traceless X = [[x, y], [z, -x]], again traceless
    return y1 * z2 - y2 * z1, 2.0 * (x1 * y2 - x2 * y1), 2.0 * (z1 * x2 - x1 * z2)


@numba.njit(cache=True, inline="always")
def _expm_sl2(x, y, z):
    # exp(X) = c0 I + c1 X with X^2 = d I, d = x^2 + y z
    d = x * x + y * z
    if abs(d) < 1e-6:
        c0 = 1.0 + d / 2.0 + d * d / 24.0 + d * d * d / 720.0
        c1 = 1.0 + d / 6.0 + d * d / 120.0 + d * d * d / 5040.0
    elif d > 0.0:
        s = math.sqrt(d)
        c0, c1 = math.cosh(s), math.sinh(s) / s
    else:
        s = math.sqrt(-d)
        c0, c1 = math.cos(s), math.sin(s) / s
    return c0 + c1 * x, c1 * y, c1 * z, c0 - c1 * x


@numba.njit(cache=True)
def _coef(p1, p2, p3, alpha, beta, c):
    return (p1 + alpha * p2 * c) / (1.0 + beta * p2 * c) - p3


@numba.njit(cache=True)
def _magnus_point(p1, p2, p3, alpha, beta, cosines, h):
    s15 = math.sqrt(15.0)
    y11, y12, y21, y22 = 1.0, 0.0, 0.0, 1.0
    for k in range(cosines.shape[0]):
        q1 = _coef(p1, p2, p3, alpha, beta, cosines[k, 0])
        q2 = _coef(p1, p2, p3, alpha, beta, cosines[k, 1])
        q3 = _coef(p1, p2, p3, alpha, beta, cosines[k, 2])
        # alpha_1 = h A2, alpha_2 = sqrt15 h/3 (A3 - A1), alpha_3 = 10h/3 (A3 - 2A2 + A1)
        a1x, a1y, a1z = 0.0, h, -h * q2
        a2x, a2y, a2z = 0.0, 0.0, -s15 * h / 3.0 * (q3 - q1)
        a3x, a3y, a3z = 0.0, 0.0, -10.0 * h / 3.0 * (q3 - 2.0 * q2 + q1)
        c1x, c1y, c1z = _comm(a1x, a1y, a1z, a2x, a2y, a2z)
        t = _comm(a1x, a1y, a1z, 2.0 * a3x + c1x, 2.0 * a3y + c1y, 2.0 * a3z + c1z)
        c2x, c2y, c2z = -t[0] / 60.0, -t[1] / 60.0, -t[2] / 60.0
        u = _comm(-20.0 * a1x - a3x + c1x, -20.0 * a1y - a3y + c1y, -20.0 * a1z - a3z + c1z,
                  a2x + c2x, a2y + c2y, a2z + c2z)
        ox = a1x + a3x / 12.0 + u[0] / 240.0
        oy = a1y + a3y / 12.0 + u[1] / 240.0
        oz = a1z + a3z / 12.0 + u[2] / 240.0
        e11, e12, e21, e22 = _expm_sl2(ox, oy, oz)
        y11, y21 = e11 * y11 + e12 * y21, e21 * y11 + e22 * y21
        y12, y22 = e11 * y12 + e12 * y22, e21 * y12 + e22 * y22
    return y11, y21, y12, y22


@numba.njit(cache=True, parallel=True)
def _magnus_parallel(p1, p2, p3, alpha, beta, cosines, h, out):
    for i in numba.prange(p1.size):
        y1, dy1, y2, dy2 = _magnus_point(p1[i], p2[i], p3[i], alpha, beta, cosines, h)
        out[i, 0] = y1
        out[i, 1] = dy1
        out[i, 2] = y2
        out[i, 3] = dy2


@numba.njit(cache=True)
def _magnus_serial(p1, p2, p3, alpha, beta, cosines, h, out):
    # small batches (root finding): no thread start-up, no waiting on a busy machine
    for i in range(p1.size):
        y1, dy1, y2, dy2 = _magnus_point(p1[i], p2[i], p3[i], alpha, beta, cosines, h)
        out[i, 0] = y1
        out[i, 1] = dy1
        out[i, 2] = y2
        out[i, 3] = dy2


def _cosines(steps: int) -> tuple[np.ndarray, float]:
    h = 0.5 * np.pi / steps
    nodes = 0.5 + np.array([-1.0, 0.0, 1.0]) * math.sqrt(15.0) / 10.0
    tau = (np.arange(steps)[:, None] + nodes[None, :]) * h
    return np.ascontiguousarray(np.cos(2.0 * tau)), h


def as_finite_array(name: str, value) -> np.ndarray:
    """``value`` as a float array; raise :class:`InputError` naming the first non-finite."""
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be numeric, got {value!r}") from None
    bad = ~np.isfinite(array)
    if bad.any():
        raise InputError(f"{name} must be finite, got {float(array[bad].flat[0])!r}")
    return array


def half_period(p1, p2, p3, alpha: float, beta: float, steps: int = CHART_STEPS) -> np.ndarray:
    """Fundamental solutions at ``tau = pi/2`` for ``Q = (p1 + alpha p2 c)/(1 + beta p2 c) - p3``.

    Parameters
    ----------
    p1, p2, p3 : array_like
        Coefficient parameters (dimensionless), broadcast together; ``c = cos 2tau``.
    alpha, beta : float
        Fixed shape constants of the coefficient.
    steps : int
        Magnus steps over ``[0, pi/2]``.

    Returns
    -------
    ndarray, shape (broadcast shape, 4)
        ``[y1, y1', y2, y2']`` at ``pi/2``, with ``y1(0) = 1, y1'(0) = 0`` (even solution)
        and ``y2(0) = 0, y2'(0) = 1`` (odd solution).

    Notes
    -----
    Sixth-order Magnus integrator with three Gauss-Legendre nodes: Blanes, Casas, Oteo &
    Ros, Phys. Rep. 470, 151 (2009), eqs. (251) and (257); for ``X`` in sl(2),
    ``exp X = cosh(s) I + sinh(s)/s X`` with ``s^2 = -det X``. The update is exactly
    unimodular, so the Wronskian ``y1 y2' - y1' y2 = 1`` holds to rounding.
    """
    if isinstance(steps, bool) or not isinstance(steps, (int, np.integer)) or steps < 1:
        raise InputError(f"steps must be a positive integer, got {steps!r}")
    b1, b2, b3 = np.broadcast_arrays(*(np.asarray(p, dtype=float) for p in (p1, p2, p3)))
    cosines, h = _cosines(int(steps))
    out = np.empty((b1.size, 4))
    kernel = _magnus_parallel if b1.size * steps >= _PARALLEL_WORK else _magnus_serial
    kernel(np.ascontiguousarray(b1).ravel(), np.ascontiguousarray(b2).ravel(),
                  np.ascontiguousarray(b3).ravel(), float(alpha), float(beta), cosines, h, out)
    return out.reshape(b1.shape + (4,))


def trace_from_half(half: np.ndarray) -> np.ndarray:
    """``tr M = 2 (y1 y2' + y1' y2)`` at ``pi/2`` (Magnus & Winkler, *Hill's Equation*
    (1966), §1.1; McLachlan, *Theory and Application of Mathieu Functions* (1947), §4.7)."""
    y1, dy1, y2, dy2 = np.moveaxis(half, -1, 0)
    return 2.0 * (y1 * dy2 + dy1 * y2)


def monodromy_from_half(half: np.ndarray) -> np.ndarray:
    """Full monodromy matrix over ``[0, pi]`` from the half-period values, shape (..., 2, 2).

    Notes
    -----
    For an even coefficient ``Y(-t) = S Y(t) S`` with ``S = diag(1, -1)``, and
    ``Y(t + pi) = Y(t) M``; at ``t = -pi/2`` this gives ``M = S Y(pi/2)^-1 S Y(pi/2)``
    (Magnus & Winkler, *Hill's Equation*, §1.1).
    """
    y1, dy1, y2, dy2 = np.moveaxis(half, -1, 0)
    m = np.empty(half.shape[:-1] + (2, 2))
    m[..., 0, 0] = y1 * dy2 + y2 * dy1
    m[..., 0, 1] = 2.0 * y2 * dy2
    m[..., 1, 0] = 2.0 * y1 * dy1
    m[..., 1, 1] = y1 * dy2 + y2 * dy1
    return m


def multipliers_from_trace(trace, det=1.0) -> np.ndarray:
    """Roots of ``lambda^2 - tr lambda + det = 0``, shape (..., 2), complex.

    Ordered by decreasing modulus; a complex-conjugate pair puts positive imaginary part
    first. The small root is ``det / lambda_1`` (no cancellation when ``|tr|`` is large).
    """
    trace, det = np.broadcast_arrays(np.asarray(trace, dtype=float), np.asarray(det, dtype=float))
    disc = (trace**2 - 4.0 * det).astype(complex)
    root = np.sqrt(disc)
    sign = np.where(trace >= 0, 1.0, -1.0)
    big = 0.5 * (trace + sign * root)
    real = disc.real >= 0
    big = np.where(real, big, 0.5 * (trace + 1j * np.abs(root.imag)))
    small = np.where(big != 0, det / np.where(big != 0, big, 1.0), 0.0)
    return np.stack([big, small], axis=-1)


def monodromy_ivp(coefficient, period: float, rtol: float = 1e-12, atol: float = 1e-13):
    """Reference monodromy matrix of ``y'' + Q(t) y = 0`` over a full period by DOP853.

    Independent of the Magnus path and of the symmetry argument (no half-period trick);
    used by the tests and the benchmark.

    Parameters
    ----------
    coefficient : callable
        ``Q(t)``, scalar in, scalar out.
    period : float
        Period of ``Q``, in the same time unit.

    Returns
    -------
    ndarray, shape (2, 2)
    """

    def rhs(t, y):
        q = coefficient(t)
        return [y[2], y[3], -q * y[0], -q * y[1]]

    sol = solve_ivp(rhs, (0.0, period), [1.0, 0.0, 0.0, 1.0], method="DOP853",
                    rtol=rtol, atol=atol)
    if not sol.success:
        raise RuntimeError(f"reference integration failed: {sol.message}")
    y = sol.y[:, -1]
    return np.array([[y[0], y[1]], [y[2], y[3]]])


def nth_boundary(n: int, side: str, p2: float, alpha: float, beta: float,
                 steps: int = PRECISE_STEPS, scan_step: float = 0.05) -> float:
    """The characteristic value ``p1`` of order ``n`` on ``side`` at fixed ``p2`` (p3 = 0).

    Side ``"a"`` (even periodic or antiperiodic solution) and ``"b"`` (odd one), in the
    naming of ``scipy.special.mathieu_a`` / ``mathieu_b``; order ``n >= 0`` for ``a``,
    ``n >= 1`` for ``b``.

    Notes
    -----
    With ``Y`` at ``pi/2``: ``tr M - 2 = 4 y1' y2`` and ``tr M + 2 = 4 y1 y2'`` (Wronskian),
    so ``a_2k: y1' = 0``, ``a_2k+1: y1 = 0``, ``b_2k: y2 = 0``, ``b_2k+1: y2' = 0``
    (McLachlan (1947), §4.7). Each is a Sturm-Liouville problem on ``[0, pi/2]`` whose
    eigenvalues are simple and increasing in ``p1`` (oscillation theorem), so the root of
    index ``k`` is the ``(k+1)``-th sign change when ``p1`` is scanned upwards from
    ``-|alpha p2| - 1`` (where ``Q < 0`` everywhere and no function vanishes). Each bracket
    is refined by Brent's method on the ``steps``-step integrator.
    """
    if side not in ("a", "b") or n < (0 if side == "a" else 1):
        raise InputError(f"no characteristic value {side}_{n}")
    column = next(c for s, parity, c in _COLUMN if s == side and parity == n % 2)
    k = n // 2 if side == "a" else (n - 1) // 2
    lo = -abs(alpha * p2) - 1.0
    found, chunk = 0, 256
    while True:
        grid = lo + scan_step * np.arange(chunk + 1)
        values = half_period(grid, p2, 0.0, alpha, beta, CHART_STEPS)[:, column]
        signs = np.where(values >= 0, 1.0, -1.0)  # an exact zero counts once
        changes = np.flatnonzero(signs[:-1] != signs[1:])
        if found + changes.size > k:
            i = changes[k - found]
            break
        found += changes.size
        lo = grid[-1]

    def f(p):
        return half_period(p, p2, 0.0, alpha, beta, steps)[column]

    # widen a little: the precise root may sit just outside the chart-accuracy bracket
    left, right = grid[i] - 0.25 * scan_step, grid[i + 1] + 0.25 * scan_step
    if f(left) * f(right) > 0:
        left, right = grid[i], grid[i + 1]
    return float(brentq(f, left, right, xtol=1e-14, rtol=4 * np.finfo(float).eps))
