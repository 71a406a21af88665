"""Equations of motion of the radially driven pendulum (docs/MODEL.md §1), written once.

State ``x = [theta, omega, r]`` (rad, rad/s, m), control ``u = r'`` (m/s)::

    theta' = omega
    omega' = (-2 u omega - g sin(theta)) / r
    r'     = u

The symbolic form (:func:`pendulum_rhs`, CasADi SX) is the single source of truth: the
collocation uses it directly; the numeric simulators use :func:`rhs_scalar` and the batch
kernels of :mod:`models.fastsim`, which the tests check against it point by point.

Energies are per unit mass (J/kg); the mass never matters.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np

__all__ = [
    "G",
    "STATE_NAMES",
    "pendulum_rhs",
    "rhs_scalar",
    "angular_energy",
    "amplitude_from_energy",
    "total_energy",
    "tension",
    "cartesian",
    "small_angle_frequency",
]

G = 9.81
"""Standard gravity used throughout the study, m/s^2."""

STATE_NAMES = ("theta", "omega", "r")


def pendulum_rhs(g: float = G, small_angle: bool = False) -> ca.Function:
    """Right-hand side ``xdot = f(x, u)`` as a named CasADi Function.

    Parameters
    ----------
    g : float
        Gravitational acceleration, m/s^2.
    small_angle : bool
        Replace ``sin(theta)`` by ``theta`` (the linearised model, whose exact solution
        under uniform lengthening is a Bessel function).

    Returns
    -------
    casadi.Function
        ``pendulum_rhs(x=[theta, omega, r], u=r') -> xdot``; inputs and outputs named.
    """
    x = ca.SX.sym("x", 3)
    u = ca.SX.sym("u")
    theta, omega, r = x[0], x[1], x[2]
    restoring = theta if small_angle else ca.sin(theta)
    xdot = ca.vertcat(omega, (-2 * u * omega - g * restoring) / r, u)
    return ca.Function("pendulum_rhs", [x, u], [xdot], ["x", "u"], ["xdot"])


def rhs_scalar(x, u: float, g: float = G, small_angle: bool = False) -> list[float]:
    """The same right-hand side in plain Python floats (fast for scipy's solvers)."""
    theta, omega, r = x
    restoring = theta if small_angle else math.sin(theta)
    return [omega, (-2.0 * u * omega - g * restoring) / r, u]


def _symbolic(value) -> bool:
    return isinstance(value, (ca.SX, ca.MX, ca.DM))


def _cos(value):
    return ca.cos(value) if _symbolic(value) else np.cos(value)


def _sin(value):
    return ca.sin(value) if _symbolic(value) else np.sin(value)


def angular_energy(theta, omega, r, g: float = G):
    """Angular (oscillation) energy per unit mass, J/kg.

    ``E = r^2 omega^2 / 2 + g r (1 - cos theta)``, referenced to the bottom of the current
    swing, formed as ``2 g r sin^2(theta/2) + r^2 omega^2 / 2``: ``1 - cos theta`` cancels
    in floating point (relative error 1e-4 at theta = 1e-6 rad), the half-angle form does
    not. Works on floats, numpy arrays and CasADi expressions.
    """
    half = _sin(0.5 * theta)
    return 2.0 * g * r * half * half + 0.5 * r**2 * omega**2


def amplitude_from_energy(energy, r, g: float = G):
    """Angular amplitude, rad, of a swing with angular energy ``energy`` at length ``r``.

    ``theta_amp = 2 arcsin(sqrt(E / (2 g r)))`` (the same angle as ``arccos(1 - E/(g r))``
    without its cancellation for small E); NaN where ``E > 2 g r`` (no turning point: the
    mass swings over the top).
    """
    ratio = np.asarray(energy, dtype=float) / (2.0 * g * np.asarray(r, dtype=float))
    with np.errstate(invalid="ignore"):
        return np.where(ratio <= 1, 2.0 * np.arcsin(np.sqrt(np.clip(ratio, 0, 1))), np.nan)


def total_energy(theta, omega, r, u, g: float = G):
    """Total mechanical energy per unit mass, J/kg: ``(u^2 + r^2 omega^2)/2 - g r cos theta``."""
    return 0.5 * (u**2 + r**2 * omega**2) - g * r * _cos(theta)


def tension(theta, omega, r, r_ddot=0.0, g: float = G):
    """Cable tension per unit mass, N/kg: ``T/m = g cos theta + r omega^2 - r''``."""
    return g * _cos(theta) + r * omega**2 - r_ddot


def cartesian(theta, r):
    """Position of the mass, m, pivot at the origin: ``(r sin theta, -r cos theta)``."""
    theta = np.asarray(theta, dtype=float)
    r = np.asarray(r, dtype=float)
    return r * np.sin(theta), -r * np.cos(theta)


def small_angle_frequency(length: float, g: float = G) -> float:
    """Small-swing angular frequency ``sqrt(g / L)``, rad/s."""
    return math.sqrt(g / length)
