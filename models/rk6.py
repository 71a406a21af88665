"""Butcher's sixth-order Runge-Kutta step for ``theta'' = a(t) theta' + b(t) sin(theta)``.

Both pendulums the fast kernels integrate have this form:

- a cable wound at constant speed ``u`` (:mod:`models.fastmap`): ``a = -2u/r``,
  ``b = -g/r`` with ``r = r0 + u t``;
- a prescribed length ``r = L (1 + eps cos(Omega t + phi))`` (:mod:`models.finite_amplitude`):
  ``a = -2 r'/r``, ``b = -g/r``.

The method has seven stages at the nodes 0, 1/3, 2/3, 1/3, 1/2, 1/2, 1, so the caller
supplies ``(a, b)`` at the five distinct nodes (Butcher, *Numerical Methods for Ordinary
Differential Equations*, 2nd ed. (2008), §324; its order is measured in
``tests/test_fastmap.py``).
"""

from __future__ import annotations

import math

from numba import njit

__all__ = ["rk6_pendulum_step"]

_B1, _B3, _B5 = 11.0 / 120.0, 27.0 / 40.0, -4.0 / 15.0


@njit(cache=True, fastmath=False, inline="always")
def rk6_pendulum_step(theta, omega, h, a0, b0, a13, b13, a23, b23, a12, b12, a1, b1):
    """One step of length ``h`` from ``(theta, omega)``; ``(a_c, b_c)`` at node ``c h``.

    Returns the new ``(theta, omega)``.
    """
    k1t, k1w = omega, a0 * omega + b0 * math.sin(theta)
    w = omega + h * k1w / 3.0
    k2t, k2w = w, a13 * w + b13 * math.sin(theta + h * k1t / 3.0)
    w = omega + h * (2.0 / 3.0) * k2w
    k3t, k3w = w, a23 * w + b23 * math.sin(theta + h * (2.0 / 3.0) * k2t)
    w = omega + h * (k1w / 12.0 + k2w / 3.0 - k3w / 12.0)
    k4t, k4w = w, a13 * w + b13 * math.sin(theta + h * (k1t / 12.0 + k2t / 3.0 - k3t / 12.0))
    w = omega + h * (-k1w / 16.0 + 9.0 * k2w / 8.0 - 3.0 * k3w / 16.0 - 3.0 * k4w / 8.0)
    k5t, k5w = w, a12 * w + b12 * math.sin(
        theta + h * (-k1t / 16.0 + 9.0 * k2t / 8.0 - 3.0 * k3t / 16.0 - 3.0 * k4t / 8.0))
    w = omega + h * (9.0 * k2w / 8.0 - 3.0 * k3w / 8.0 - 3.0 * k4w / 4.0 + k5w / 2.0)
    k6t, k6w = w, a12 * w + b12 * math.sin(
        theta + h * (9.0 * k2t / 8.0 - 3.0 * k3t / 8.0 - 3.0 * k4t / 4.0 + k5t / 2.0))
    w = omega + h * (9.0 * k1w / 44.0 - 9.0 * k2w / 11.0 + 63.0 * k3w / 44.0
                     + 18.0 * k4w / 11.0 - 16.0 * k6w / 11.0)
    k7t, k7w = w, a1 * w + b1 * math.sin(
        theta + h * (9.0 * k1t / 44.0 - 9.0 * k2t / 11.0 + 63.0 * k3t / 44.0
                     + 18.0 * k4t / 11.0 - 16.0 * k6t / 11.0))
    theta_new = theta + h * (_B1 * (k1t + k7t) + _B3 * (k3t + k4t) + _B5 * (k5t + k6t))
    omega_new = omega + h * (_B1 * (k1w + k7w) + _B3 * (k3w + k4w) + _B5 * (k5w + k6w))
    return theta_new, omega_new
