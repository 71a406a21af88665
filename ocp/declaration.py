"""What the transcription reads: a problem's dynamics, objective and constraints, each
constraint declared once.

A :class:`Constraint` is an expression of the state and the cable speed, where it applies
(at every point of the trajectory, at the end, or integrated over the horizon) and its
bounds. The same declaration serves the NLP (:mod:`ocp.collocation` turns it into variable
bounds or constraint rows) and the verification (:mod:`ocp.verify` evaluates it on the
re-simulated trajectory), so adding a constraint means one declaration here plus one field
of :class:`ocp.problem.Limits`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from models.dynamics import tension
from ocp.problem import Problem

__all__ = ["Constraint", "Declaration", "declare", "cable_travel", "PATH", "FINAL", "INTEGRAL"]

PATH, FINAL, INTEGRAL = "path", "final", "integral"
"""Where a constraint applies: at every point, at t = T, or to the integral over [0, T]."""


@dataclass(frozen=True)
class Constraint:
    """One constraint ``low <= value(theta, omega, r, u) <= high``.

    Attributes
    ----------
    name : str
        What it bounds, in words (``"tension"``, ``"length"``, ...).
    where : str
        ``PATH`` (every point of the trajectory), ``FINAL`` (t = T) or ``INTEGRAL``
        (``∫ value dt`` over the horizon).
    low, high : float
        Bounds, in ``unit`` (either may be infinite).
    unit : str
    value : callable
        ``value(theta, omega, r, u)``, written so that it works on floats, numpy arrays and
        CasADi expressions alike.
    variable : str or None
        ``"theta"``, ``"r"`` or ``"u"`` when the constraint is a plain bound on that
        variable (the NLP then bounds the variable instead of adding rows). An ``INTEGRAL``
        of ``|u|`` is the only integral the transcription knows: it splits u into
        ``u+ - u-`` and sums ``h (u+ + u-)``.
    scale : float
        The NLP's row is ``value / scale`` (order one): a stroke budget of 3e-5 r(0) per
        swing, unscaled, sits below IPOPT's constraint tolerance and leaves 0.16 % of the
        optimum's exponent unreached (measured on the periodic swing).
    """

    name: str
    where: str
    low: float
    high: float
    unit: str
    value: Callable
    variable: str | None = None
    scale: float = 1.0

    def violation(self, value) -> float:
        """How far ``value`` (a number or an array) lies outside the bounds, in ``unit``."""
        import numpy as np

        value = np.asarray(value, dtype=float)
        if value.size == 0:
            return 0.0
        return float(max(0.0, np.max(self.low - value), np.max(value - self.high)))


@dataclass(frozen=True)
class Declaration:
    """A problem as the transcription sees it.

    Attributes
    ----------
    g : float
        Gravity in the dynamics (1 in the dimensionless periodic problem).
    initial_state : tuple of float
        ``(theta, omega, r)`` at t = 0, fixed.
    duration : float
        Horizon T.
    initial_energy : float
        E(0); the objective is the gain E(T)/E(0).
    constraints : tuple of Constraint
    speed_scale : float
        The NLP's control variables are ``u / speed_scale`` (order one).
    objective_offset, objective_scale : float
        The NLP minimises ``-(gain - objective_offset) * objective_scale`` (the periodic
        problem's gains are 1 + O(1e-4): measured from 1, in units of the largest change).
    """

    g: float
    initial_state: tuple[float, float, float]
    duration: float
    initial_energy: float
    constraints: tuple[Constraint, ...]
    speed_scale: float = 1.0
    objective_offset: float = 0.0
    objective_scale: float = 1.0

    def of_kind(self, where: str) -> tuple[Constraint, ...]:
        """The constraints that apply ``where``."""
        return tuple(c for c in self.constraints if c.where == where)

    def bound(self, variable: str) -> tuple[float, float]:
        """The tightest ``PATH`` bounds on ``variable`` (``-inf, inf`` if none)."""
        low, high = -math.inf, math.inf
        for c in self.of_kind(PATH):
            if c.variable == variable:
                low, high = max(low, c.low), min(high, c.high)
        return low, high

    @property
    def speed_bounds(self) -> tuple[float, float]:
        """``(-pull_speed, let_speed)``."""
        return self.bound("u")

    @property
    def has_stroke_budget(self) -> bool:
        """True when an integral of |u| is bounded."""
        return bool(self.of_kind(INTEGRAL))


def cable_travel(t_nodes, u) -> float:
    """Cable travel ``∫|u| dt`` of a piecewise-constant cable speed (``u[k]`` on
    ``[t_nodes[k], t_nodes[k+1])``), exact; m (or the unit of u times that of t)."""
    return float(np.sum(np.diff(np.asarray(t_nodes, float)) * np.abs(np.asarray(u, float))))


def _speed(theta, omega, r, u):
    return u


def _length(theta, omega, r, u):
    return r


def _angle(theta, omega, r, u):
    return theta


def _travel(theta, omega, r, u):
    return abs(u)


def path_constraints(g: float, pull_speed: float, let_speed: float, min_length: float,
                     max_length: float, min_tension: float, max_angle: float,
                     length_unit: str = "m", speed_unit: str = "m/s",
                     tension_unit: str = "m/s^2") -> list[Constraint]:
    """The path constraints shared by every problem of the study (cable speed, length,
    angle, tension); infinite bounds leave a constraint out."""
    constraints = [
        Constraint("cable speed", PATH, -pull_speed, let_speed, speed_unit, _speed, "u"),
        Constraint("length", PATH, min_length, max_length, length_unit, _length, "r"),
    ]
    if math.isfinite(max_angle):
        constraints.append(Constraint("angle", PATH, -max_angle, max_angle, "rad", _angle,
                                      "theta"))
    if math.isfinite(min_tension):
        constraints.append(Constraint(
            "tension", PATH, min_tension, math.inf, tension_unit,
            lambda theta, omega, r, u: tension(theta, omega, r, g=g)))
    return constraints


def stroke_constraint(stroke: float, unit: str = "m") -> Constraint:
    """``∫ |u| dt <= stroke`` (its row in units of the budget)."""
    return Constraint("stroke", INTEGRAL, 0.0, stroke, unit, _travel,
                      scale=stroke if stroke > 0 else 1.0)


def declare(problem: Problem) -> Declaration:
    """The declaration of the optimal-forcing problem (docs/MODEL.md): cable speed, length,
    angle and tension on every arc, the final length from the descent and length bounds,
    and the stroke budget."""
    pend, lim = problem.pendulum, problem.limits
    constraints = path_constraints(pend.g, lim.pull_speed, lim.let_speed, lim.min_length,
                                   lim.max_length, lim.min_tension, lim.max_angle)
    low, high = problem.final_length_bounds
    constraints.append(Constraint("final length", FINAL, low, high, "m", _length, "r"))
    if lim.has_stroke_budget:
        constraints.append(stroke_constraint(lim.stroke))
    return Declaration(pend.g, pend.initial_state, problem.horizon.duration,
                       pend.initial_energy, tuple(constraints))
