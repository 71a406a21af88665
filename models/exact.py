"""Exact small-angle solution of the uniformly lengthening pendulum (docs/MODEL.md §2).

With ``L(t) = l0 + v t`` (v > 0) the linearised equation ``L theta'' + 2 v theta' +
g theta = 0`` becomes Bessel's equation of order one in ``s = 2 sqrt(g L) / v``
(``ds/dt = sqrt(g / L)``)::

    theta(s)       = [A J1(s) + B Y1(s)] / s
    dtheta/ds      = -[A J2(s) + B Y2(s)] / s
    omega = theta' = dtheta/ds * sqrt(g / L)

``A`` and ``B`` follow from ``theta(0)``, ``omega(0)`` by a 2 x 2 linear solve. For the
nonlinear model this is the small-swing limit only.
"""

from __future__ import annotations

import numpy as np
from scipy.special import jv, yv

from models.checks import InputError, check_finite, check_positive
from models.dynamics import G

__all__ = ["bessel_uniform_lengthening", "bessel_coefficients"]


def bessel_coefficients(theta0: float, omega0: float, l0: float, v: float,
                        g: float = G) -> tuple[float, float]:
    """Coefficients ``(A, B)`` of the Bessel solution for the initial state.

    Parameters
    ----------
    theta0 : float
        Initial angle, rad.
    omega0 : float
        Initial angular velocity, rad/s.
    l0 : float
        Initial length, m (> 0).
    v : float
        Lengthening speed, m/s (> 0).
    g : float
        Gravity, m/s^2.

    Returns
    -------
    (float, float)
        ``A``, ``B`` (rad, since ``theta s`` is an angle times a number).
    """
    theta0 = check_finite("theta0", theta0)
    omega0 = check_finite("omega0", omega0)
    l0 = check_positive("l0", l0)
    v = check_positive("v", v)
    g = check_positive("g", g)
    s0 = 2.0 * np.sqrt(g * l0) / v
    rate = np.sqrt(g / l0)  # ds/dt at t = 0, 1/s
    matrix = np.array([[jv(1, s0), yv(1, s0)],
                       [-jv(2, s0) * rate, -yv(2, s0) * rate]]) / s0
    a, b = np.linalg.solve(matrix, [theta0, omega0])
    return float(a), float(b)


def bessel_uniform_lengthening(t, theta0: float, omega0: float, l0: float, v: float,
                               g: float = G) -> tuple[np.ndarray, np.ndarray]:
    """Exact small-angle ``theta(t)``, ``omega(t)`` under ``L(t) = l0 + v t``.

    Parameters
    ----------
    t : array_like
        Times, s (>= 0).
    theta0, omega0, l0, v, g
        As in :func:`bessel_coefficients` (rad, rad/s, m, m/s, m/s^2).

    Returns
    -------
    theta : ndarray
        Angle, rad, shaped like ``t``.
    omega : ndarray
        Angular velocity, rad/s, shaped like ``t``.
    """
    a, b = bessel_coefficients(theta0, omega0, l0, v, g)
    t = np.asarray(t, dtype=float)
    if np.any(~np.isfinite(t)) or np.any(t < 0):
        raise InputError("t must be finite and non-negative")
    length = l0 + v * t
    s = 2.0 * np.sqrt(g * length) / v
    theta = (a * jv(1, s) + b * yv(1, s)) / s
    dtheta_ds = -(a * jv(2, s) + b * yv(2, s)) / s
    return theta, dtheta_ds * np.sqrt(g / length)
