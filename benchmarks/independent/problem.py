"""The problem of SPEC section 3, restated on its own: data, energy, phase and an RK4 step.

State x = [theta, omega, r] (rad, rad/s, m), control u = r' (m/s):
theta' = omega, omega' = (-2 u omega - g sin theta) / r, r' = u. The objective is
E(T)/E(0) with E = r^2 omega^2 / 2 + g r (1 - cos theta) (J/kg).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["Case", "energy", "phase", "rk4", "swing_period", "final_length_bounds"]


@dataclass(frozen=True)
class Case:
    """One optimal-forcing problem (SI units).

    Parameters
    ----------
    name : str
        The case's row in the table (``default``, ``p01``, ...).
    length, theta, omega : float
        Initial cable length (m), angle (rad) and angular speed (rad/s).
    pull, let : float
        Cable speed bounds, -pull <= u <= let (m/s).
    duration : float
        Horizon T (s).
    min_length, max_length : float
        Length bounds on r(t) (m).
    min_rate, max_rate : float
        Bounds on the mean descent rate (r(T) - r(0)) / T (m/s).
    stroke : float
        Budget on the cable travel, integral of |u| dt (m); inf for none.
    min_tension : float
        Lower bound on g cos theta + r omega^2 (m/s^2); 0 is a taut cable.
    max_angle : float
        Bound on |theta| (rad).
    g : float
        Gravity (m/s^2).
    seed : int
        Seed of the search's random starts on this problem.
    """

    name: str
    length: float = 10.0
    theta: float = 0.2
    omega: float = 0.0
    pull: float = 0.4
    let: float = 0.8
    duration: float = 60.0
    min_length: float = 1.0
    max_length: float = 100.0
    min_rate: float = 0.0
    max_rate: float = math.inf
    stroke: float = math.inf
    min_tension: float = 0.0
    max_angle: float = math.pi
    g: float = 9.81
    seed: int = 0

    @property
    def x0(self) -> np.ndarray:
        """Initial state [theta, omega, r]."""
        return np.array([self.theta, self.omega, self.length], float)

    @property
    def has_budget(self) -> bool:
        """True when the cable travel is limited."""
        return math.isfinite(self.stroke)


def final_length_bounds(case: Case) -> tuple[float, float]:
    """Bounds on r(T) from the descent rates and the length bounds (m)."""
    low = max(case.min_length, case.length + case.min_rate * case.duration)
    high = min(case.max_length, case.length + case.max_rate * case.duration)
    return low, high


def energy(x, g: float, cos=np.cos):
    """Angular energy per unit mass E = r^2 omega^2 / 2 + g r (1 - cos theta) (J/kg);
    ``cos`` is casadi.cos for a symbolic state."""
    theta, omega, r = x[0], x[1], x[2]
    return 0.5 * r**2 * omega**2 + g * r * (1 - cos(theta))


def swing_period(r: float, g: float) -> float:
    """Small-angle period 2 pi sqrt(r/g) (s)."""
    return 2 * math.pi * math.sqrt(r / g)


def phase(x: np.ndarray, g: float) -> float:
    """Phase within the quarter swing: 0 at the bottom, 1 at a turning point.

    (2/pi) arcsin(|theta| / A) with A the amplitude implied by the angular energy; a mass
    with energy to go over the top is given phase 0.5.
    """
    theta, _, r = x
    cos_amp = 1 - energy(x, g) / (g * r)
    if cos_amp <= -1 or not np.isfinite(cos_amp):
        return 0.5
    amp = math.acos(min(cos_amp, 1.0))
    if amp <= 0:
        return 0.5
    return 2 / math.pi * math.asin(min(abs(theta) / amp, 1.0))


def _rhs(x: np.ndarray, u: float, g: float) -> np.ndarray:
    theta, omega, r = x
    return np.array([omega, (-2 * u * omega - g * math.sin(theta)) / r, u])


def rk4(x: np.ndarray, u: float, dt: float, g: float) -> np.ndarray:
    """One classical Runge-Kutta step of length dt (s) at constant cable speed u (m/s)."""
    k1 = _rhs(x, u, g)
    k2 = _rhs(x + dt / 2 * k1, u, g)
    k3 = _rhs(x + dt / 2 * k2, u, g)
    k4 = _rhs(x + dt * k3, u, g)
    return x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
