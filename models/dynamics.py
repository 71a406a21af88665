"""Equations of motion of the radially driven pendulum (docs/MODEL.md §1), written once.

State ``x = [theta, omega, r]`` (rad, rad/s, m), control ``u = r'`` (m/s)::

    theta' = omega
    omega' = (-2 u omega - g sin(theta)) / r - b omega - k r omega |omega|
    r'     = u

with the rig's losses (docs/MODEL.md §1): a linear damping ``b`` (1/s, pivot friction) and
a quadratic air drag ``k`` (1/m) on the bob, whose speed along the swing is ``r omega``.
Both default to 0, the paper's ideal model, and then the loss terms are not built at all,
so the ideal expressions are the same operations as without them.

A winch with a finite acceleration makes the cable speed a state: :func:`winch_rhs` has
``x = [theta, omega, r, u]`` and the control ``a = r''`` (m/s^2), with the same ``omega'``.

The symbolic form (:func:`pendulum_rhs`, CasADi SX) is the single source of truth: the
collocation uses it directly; the numeric simulators use :func:`rhs_scalar` and the batch
kernels of :mod:`models.fastsim`, which the tests check against it point by point.

Energies are per unit mass (J/kg); the mass never matters.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np

from models.checks import check_nonnegative

__all__ = [
    "G",
    "STATE_NAMES",
    "pendulum_rhs",
    "winch_rhs",
    "rhs_scalar",
    "winch_rhs_scalar",
    "check_losses",
    "power_balance",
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
WINCH_STATE_NAMES = ("theta", "omega", "r", "u")


def check_losses(damping: float, drag: float) -> tuple[float, float]:
    """The rig's damping b (1/s) and drag k (1/m) as floats, each finite and >= 0.

    Raises
    ------
    models.checks.InputError
        Naming the key and the value.
    """
    return (check_nonnegative("damping", damping), check_nonnegative("drag", drag))


def _angular_acceleration(theta, omega, r, u, g, small_angle, damping, drag, sin, fabs):
    """``omega'``, rad/s^2: gravity and the Coriolis term of a moving length, then the
    losses; a zero loss adds no operation (the ideal model stays bit for bit)."""
    restoring = theta if small_angle else sin(theta)
    alpha = (-2 * u * omega - g * restoring) / r
    if damping != 0:
        alpha = alpha - damping * omega
    if drag != 0:
        alpha = alpha - drag * r * omega * fabs(omega)
    return alpha


def pendulum_rhs(g: float = G, small_angle: bool = False, damping: float = 0.0,
                 drag: float = 0.0) -> ca.Function:
    """Right-hand side ``xdot = f(x, u)`` as a named CasADi Function.

    Parameters
    ----------
    g : float
        Gravitational acceleration, m/s^2.
    small_angle : bool
        Replace ``sin(theta)`` by ``theta`` (the linearised model, whose exact solution
        under uniform lengthening is a Bessel function).
    damping : float
        Linear damping b, 1/s (``- b omega`` in ``omega'``).
    drag : float
        Quadratic drag k, 1/m (``- k r omega |omega|`` in ``omega'``).

    Returns
    -------
    casadi.Function
        ``pendulum_rhs(x=[theta, omega, r], u=r') -> xdot``; inputs and outputs named.
    """
    damping, drag = check_losses(damping, drag)
    x = ca.SX.sym("x", 3)
    u = ca.SX.sym("u")
    theta, omega, r = x[0], x[1], x[2]
    alpha = _angular_acceleration(theta, omega, r, u, g, small_angle, damping, drag,
                                  ca.sin, ca.fabs)
    xdot = ca.vertcat(omega, alpha, u)
    return ca.Function("pendulum_rhs", [x, u], [xdot], ["x", "u"], ["xdot"])


def winch_rhs(g: float = G, small_angle: bool = False, damping: float = 0.0,
              drag: float = 0.0) -> ca.Function:
    """Right-hand side of the rig whose winch has a finite acceleration.

    The cable speed is a state and the control is the cable's acceleration ``a = r''``;
    ``omega'`` is that of :func:`pendulum_rhs` at the state's ``u``.

    Parameters
    ----------
    g, small_angle, damping, drag
        As in :func:`pendulum_rhs`.

    Returns
    -------
    casadi.Function
        ``winch_rhs(x=[theta, omega, r, u], a=r'') -> xdot``; inputs and outputs named.
    """
    damping, drag = check_losses(damping, drag)
    x = ca.SX.sym("x", 4)
    a = ca.SX.sym("a")
    theta, omega, r, u = x[0], x[1], x[2], x[3]
    alpha = _angular_acceleration(theta, omega, r, u, g, small_angle, damping, drag,
                                  ca.sin, ca.fabs)
    xdot = ca.vertcat(omega, alpha, u, a)
    return ca.Function("winch_rhs", [x, a], [xdot], ["x", "a"], ["xdot"])


def rhs_scalar(x, u: float, g: float = G, small_angle: bool = False, damping: float = 0.0,
               drag: float = 0.0) -> list[float]:
    """The same right-hand side in plain Python floats (fast for scipy's solvers).

    ``damping`` (1/s) and ``drag`` (1/m) are taken as given (checked by the caller once,
    not at every evaluation).
    """
    theta, omega, r = x
    alpha = _angular_acceleration(theta, omega, r, u, g, small_angle, damping, drag,
                                  math.sin, abs)
    return [omega, alpha, u]


def winch_rhs_scalar(x, a: float, g: float = G, small_angle: bool = False,
                     damping: float = 0.0, drag: float = 0.0) -> list[float]:
    """:func:`winch_rhs` in plain Python floats: ``x = [theta, omega, r, u]``, ``a = r''``."""
    theta, omega, r, u = x
    alpha = _angular_acceleration(theta, omega, r, u, g, small_angle, damping, drag,
                                  math.sin, abs)
    return [omega, alpha, u, a]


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


def power_balance(theta, omega, r, u, damping: float = 0.0, drag: float = 0.0, g: float = G):
    """``dE/dt`` of the angular energy :func:`angular_energy` along the motion, W/kg.

    Differentiating ``E = r^2 omega^2 / 2 + g r (1 - cos theta)`` along ``omega'`` of
    :func:`pendulum_rhs`::

        dE/dt = u (g (1 - cos theta) - r omega^2) - b r^2 omega^2 - k r^3 |omega|^3

    The first term is the winch's work on the swing (the cable speed against the part of
    the tension the swing carries); the other two are the losses. It holds for any cable
    motion, so also with a finite winch acceleration (E does not contain ``r''``).
    Works on floats and numpy arrays.
    """
    theta, omega, r, u = (np.asarray(v, dtype=float) for v in (theta, omega, r, u))
    winch = u * (g * (1 - np.cos(theta)) - r * omega**2)
    return winch - damping * r**2 * omega**2 - drag * r**3 * np.abs(omega) ** 3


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
