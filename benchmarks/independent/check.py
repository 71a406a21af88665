"""The search's own DOP853 check of a piecewise-constant cable speed.

Each arc (constant u over a duration) is integrated by scipy's DOP853 at tight tolerances,
its turning points (omega = 0, where the tension and |theta| are extreme between jumps of
u) located as events, and every constraint of the problem checked on the dense samples and
the events: a taut cable, |theta| <= max_angle, speed, length, descent and stroke bounds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

from .problem import Case, energy, final_length_bounds

__all__ = ["Check", "check_arcs", "TOLERANCE"]

TOLERANCE = 1e-6
"""Allowed violation of any bound on the re-simulated trajectory (in the bound's units)."""


@dataclass(frozen=True)
class Check:
    """What DOP853 says of one control.

    gain : E(T)/E(0) re-simulated.  feasible : every bound holds within TOLERANCE.
    min_tension : smallest g cos theta + r omega^2 (m/s^2).  max_angle : largest |theta|
    (rad).  final_length : r(T) (m).  stroke : integral of |u| dt (m).  reason : the first
    bound that fails, '' when feasible.
    """

    gain: float
    feasible: bool
    min_tension: float
    max_angle: float
    final_length: float
    stroke: float
    reason: str


def _arc(case: Case, x: np.ndarray, u: float, duration: float, samples: int):
    """Integrate one arc; return its end state and the sampled and event states."""
    def rhs(t, y):
        return [y[1], (-2 * u * y[1] - case.g * math.sin(y[0])) / y[2], u]

    sol = solve_ivp(rhs, (0.0, duration), x, method="DOP853", rtol=1e-11, atol=1e-12,
                    dense_output=True, events=lambda t, y: y[1])
    ts = np.linspace(0.0, duration, samples)
    pts = [sol.sol(ts).T] + [ev for ev in sol.y_events if len(ev)]
    return sol.y[:, -1], np.vstack(pts)


def check_arcs(case: Case, u: np.ndarray, durations: np.ndarray) -> Check:
    """Re-simulate u[j] held for durations[j] (m/s, s) and check every bound."""
    u, durations = np.asarray(u, float), np.asarray(durations, float)
    x = case.x0
    samples = [x[None, :]]
    for uj, dj in zip(u, durations, strict=False):
        if dj <= 0:
            continue
        n = max(8, int(math.ceil(dj / 0.005)))
        x, pts = _arc(case, x, float(uj), float(dj), n)
        samples.append(pts)
    pts = np.vstack(samples)
    tension = case.g * np.cos(pts[:, 0]) + pts[:, 2] * pts[:, 1] ** 2
    stroke = float(np.sum(np.abs(u) * durations))
    low, high = final_length_bounds(case)
    tests = [
        ("cable slack", tension.min() >= case.min_tension - TOLERANCE),
        ("angle", np.abs(pts[:, 0]).max() <= case.max_angle + TOLERANCE),
        ("length", pts[:, 2].min() >= case.min_length - TOLERANCE
         and pts[:, 2].max() <= case.max_length + TOLERANCE),
        ("descent", low - TOLERANCE <= x[2] <= high + TOLERANCE),
        ("speed", np.all(u >= -case.pull - 1e-9) and np.all(u <= case.let + 1e-9)),
        ("stroke", stroke <= case.stroke + TOLERANCE),
        ("horizon", abs(durations.sum() - case.duration) <= 1e-6 and durations.min() >= 0),
    ]
    failed = [name for name, ok in tests if not ok]
    return Check(gain=float(energy(x, case.g) / energy(case.x0, case.g)),
                 feasible=not failed, min_tension=float(tension.min()),
                 max_angle=float(np.abs(pts[:, 0]).max()), final_length=float(x[2]),
                 stroke=stroke, reason=", ".join(failed))
