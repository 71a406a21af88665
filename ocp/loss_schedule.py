"""A switch-phase law scheduled on the losses a rig senses: several optima, one table each.

A law read off the lossless optimum (:func:`ocp.policy.policy_from_arcs`) pumps a lossy rig
on the lossless plan: it shortens the cable for as long as the lossless optimum does and
then pumps towards the lossless optimum's amplitudes. A lossy optimum starts pumping
earlier, at a longer cable, and its switch phases differ. This module builds one law from
several optima of the same rig with different losses (the *designs*: the nominal release,
length and gravity, and a damping b and drag k each), and lets the rig choose between
them by what it senses.

The choice: every design shortens the cable through the first quarters (switch phase 1),
so up to ``decay_until`` (a little before the first design starts pumping) every rig
drives the same command, and the amplitude it senses at each turning point,
``ln(A / A(0))``, falls below the first design's by an amount that grows with its losses.
The sensed amplitude decay rate ``-(ln(A / A(0)) - ln(A_0 / A_0(0))) / t`` (1/s; the
first design's curve, A(0) the rig's own release amplitude) is held from ``decay_until``
on, and each time of the table takes the switch phases of the design whose own rate at
``decay_until`` is nearest (no blending of two designs' phases: a blend of a quarter one
design pulls in whole with one the other pumps would be neither).

Damping and drag cannot be told apart from the shortening swing: drag loses
``ln A`` at a rate ``(4 / 3 pi) k sqrt(g r) A`` (small angle, fixed length), damping at
``b / 2``, and while the cable is pulled in the bob's speed amplitude ``sqrt(g r) A``
varies by only about 20 % (A 0.22 to 0.41 rad while r falls from 8.8 to 3.8 m), so the two
regressors are nearly collinear. Measured (a least-squares fit of ``b`` and ``k`` to the
six turning points up to 17.2 s of the pull-in, each loss's sensitivity simulated by
DOP853): condition number 2.7e4; noise-free it returns (b, k) = (0.005, 0) as (0.0050,
0.0000) but (0, 0.01) as (0.0082, 0.0051); with 1 mrad of angle noise its b scatters by
±0.03 1/s over five noise seeds, three times the range drawn. Only the decay rate, one
combination of the two, is sensed; the law then plays the design of that rate.

A rig whose losses are mostly linear damping, driven on a design with drag, is pumped past
the taut limit once the swing is large (drag grows with the amplitude). The rig's taut
guard (``taut_guard``, ``guard_lead``; :class:`models.closed_loop.PhaseLaw`) holds it
back: it lets the cable out on any swing it forecasts to turn above the guard. The lossy
designs can also steer below the taut ceiling (``ceiling_gain``, in switch phase per unit
of ln amplitude above it; the first design keeps its own plan), which the guard makes
unneeded (default 0). The defaults were chosen on held-out rigs (seed 7 of the
robustness study), never on the rigs the law is judged on.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pandas as pd

from models.checks import (
    InputError,
    check_int_range,
    check_nonnegative,
    check_positive,
)
from models.closed_loop import PhaseLaw
from ocp.policy import (
    AMPLITUDE_GAIN,
    LARGEST_PHASE,
    TAUT_MARGIN,
    FeedbackPolicy,
    check_law_options,
    phase_table,
    quarter_phases,
)
from ocp.problem import Problem

__all__ = ["policy_from_designs", "decay_curve", "lossy", "CEILING_GAIN", "DECAY_POINTS",
           "DECAY_MARGIN", "TAUT_GUARD",
           "GUARD_LEAD"]

CEILING_GAIN = 0.0
"""Default ``ceiling_gain`` of :func:`policy_from_designs`: with the taut guard
(:data:`TAUT_GUARD`) holding the cable taut, the ceiling feedback only costs gain. Chosen
on held-out rigs: the robustness study's 200 rigs of seed 7 (never seed 22's, whose
re-optimised subset is the test), guard 1.57 rad, lead 0.03 s; median gain over the 200 /
rigs slack somewhere / least ``g cos θ + r ω²`` (m/s²): 0: 35.68 / 0 / +0.003; 5: 35.58 /
0 / +0.067; with lead 0.02 s: 0: 35.89 / 2 / -0.009; 2: 35.55 / 0 / +0.001; 5: 35.24 / 0
/ +0.001; 10: 35.11 / 0 / +0.017; 20: 35.32 / 0 / +0.017. Without the guard (lead 0.07 s
of fixed lead, no sensed response): 0: 35.74 / 49 / -0.245; 10: 35.13 / 6 / -0.111; 20:
35.32 / 1 / -0.034. The nominal rig plays the first design, which this leaves alone."""

TAUT_GUARD = 1.57
"""Default ``taut_guard`` of :func:`policy_from_designs`, rad. Chosen with ``guard_lead``
on the same held-out rigs (seed 7, criterion: the largest median gain with no rig slack)
and on the nominal rig under 12 noise seeds (100-111, asked: at least 0.95 x 78.64 =
74.71), ceiling gain 0, as (guard, lead): rigs slack of 200 / least tension (m/s²) /
median gain / nominal least and median: (1.57, 0.025): 2 / -0.009 / 35.69 / 76.32, 76.68;
(1.57, 0.03): 0 / +0.003 / 35.68 / 76.01, 76.27; (1.57, 0.04): 0 / +0.054 / 35.60 /
75.30, 75.91; (1.565, 0.03): 0 / +0.083 / 35.46 / 75.31, 75.98. Without a guard: 49
slack, to -0.245 m/s², and the nominal rig at 77.5. The optimum rides the taut limit, so
the guard trades some nominal gain for a taut cable on every rig."""

GUARD_LEAD = 0.03
"""Default ``guard_lead`` of :func:`policy_from_designs`, s (see :data:`TAUT_GUARD`): the
margin over the winch response the rig senses."""

DECAY_POINTS = 41
"""Points of the table's decay-rate axis."""

DECAY_MARGIN = 1.0
"""The decay rate is sensed up to this many seconds before the first design pumps, s."""


def decay_curve(quarters: pd.DataFrame) -> tuple[np.ndarray, np.ndarray]:
    """Turning-point times (s) of a design's quarters and ``ln(A / A(0))`` there."""
    turns = quarters[quarters["kind"] == 0]
    amplitude = turns["amplitude"].to_numpy()
    return turns["start"].to_numpy(), np.log(amplitude / amplitude[0])


def _first_pump(quarters: pd.DataFrame, horizon: float) -> float:
    """Start of the first quarter a design does not pull in whole, s (the horizon if none)."""
    pumping = quarters[quarters["switch_phase"] < 1.0]
    return float(pumping["start"].min()) if len(pumping) else horizon


def _design_rate(quarters: pd.DataFrame, reference: tuple, until: float) -> float:
    """A design's decay rate against the reference curve at its last turn up to ``until``
    (0 if it turns no time in (0, until])."""
    t, log_ratio = decay_curve(quarters)
    inside = (t > 0) & (t <= until)
    if not inside.any():
        return 0.0
    last = np.flatnonzero(inside)[-1]
    return float(-(log_ratio[last] - np.interp(t[last], *reference)) / t[last])


def _check_designs(problem: Problem, designs) -> list[tuple[Problem, list]]:
    designs = list(designs)
    if not designs:
        raise InputError("designs: a scheduled law needs at least one (problem, arcs) design")
    pend = problem.pendulum
    for index, (design, _) in enumerate(designs):
        other = design.pendulum
        same = (other.theta, other.length, other.g, other.omega) == (
            pend.theta, pend.length, pend.g, pend.omega)
        if not same or design.limits != problem.limits or design.horizon != problem.horizon:
            raise InputError(f"designs[{index}]: a design must be the problem's rig (release, "
                             f"length, g, limits, horizon) with its own losses only")
    return designs


def policy_from_designs(problem: Problem, designs, *, time_step: float = 0.02,
                        amplitude_gain: float = AMPLITUDE_GAIN,
                        taut_margin: float = TAUT_MARGIN, length_margin: float = 0.0,
                        largest_phase: float = LARGEST_PHASE,
                        ceiling_gain: float = CEILING_GAIN, amplitudes: int = 41,
                        decay_points: int = DECAY_POINTS,
                        decay_margin: float = DECAY_MARGIN,
                        taut_guard: float = TAUT_GUARD,
                        guard_lead: float = GUARD_LEAD) -> FeedbackPolicy:
    """Build the loss-scheduled switch-phase law of several optima of one rig.

    Parameters
    ----------
    problem : Problem
        The nominal problem (release at rest, g, cable limits, horizon).
    designs : sequence of (Problem, arcs)
        Optima of ``problem`` with their own damping and drag, arcs ``(start, duration,
        u)`` (s, s, m/s); the first is the reference of the decay rate (the lossless one).
    time_step, amplitude_gain, taut_margin, length_margin, largest_phase, amplitudes
        As in :func:`ocp.policy.policy_from_arcs` (the time clock).
    ceiling_gain : float
        Switch phase taken off per unit of ln amplitude above the taut ceiling, on every
        design but the first.
    decay_points : int
        Points of the decay-rate axis.
    decay_margin : float
        The rate is sensed up to this long before the first design pumps, s.
    taut_guard : float
        The rig lets the cable out on an upswing whose predicted turning amplitude reaches
        this, rad (:class:`models.closed_loop.PhaseLaw`; inf: no guard).
    guard_lead : float
        The guard's forecast pulls in this long before it lets out, s.

    Returns
    -------
    FeedbackPolicy
        ``quarters`` holds every design's quarters with ``design`` (its index) and
        ``decay_rate`` (its rate, 1/s) columns.
    """
    time_step = check_positive("time_step", time_step)
    if problem.pendulum.omega != 0.0:
        raise InputError(f"pendulum.omega must be 0 (a rig is released at rest), got "
                         f"{problem.pendulum.omega!r}")
    designs = _check_designs(problem, designs)
    ceiling = check_law_options(problem, amplitude_gain, taut_margin, largest_phase,
                                amplitudes)
    check_nonnegative("ceiling_gain", ceiling_gain)
    check_int_range("decay_points", decay_points, 2)
    check_nonnegative("decay_margin", decay_margin)
    T = problem.horizon.duration
    solved = [quarter_phases(design, arcs) for design, arcs in designs]
    quarters = [q for q, _ in solved]
    until = max(0.0, min(_first_pump(q, T) for q in quarters) - decay_margin)
    reference = decay_curve(quarters[0])
    rates = np.array([_design_rate(q, reference, until) for q in quarters])
    t_grid = np.arange(0.0, T + 0.5 * time_step, time_step)
    smallest = min(float(q["amplitude"].min()) for q in quarters)
    log_a = np.linspace(math.log(0.25 * smallest), math.log(0.6 * math.pi), amplitudes)
    tables = [_held_table(q, t_grid, log_a, ceiling, amplitude_gain, largest_phase,
                          ceiling_gain if index else 0.0)
              for index, q in enumerate(quarters)]
    low, high = float(rates.min()), float(rates.max())
    axis = np.linspace(low, high, decay_points) if high > low else np.array([low])
    nearest = np.abs(axis[:, None] - rates[None, :]).argmin(axis=1)
    table = np.stack([tables[m] for m in nearest], axis=-1)
    law = PhaseLaw(table, (0.0, time_step), (log_a[0], log_a[1] - log_a[0]), (0.0, 1.0),
                   nominal_length=problem.pendulum.length, nominal_g=problem.pendulum.g,
                   clock="time", length_margin=length_margin,
                   decay_curve=np.interp(t_grid, *reference),
                   decay_axis=(low, (axis[1] - axis[0]) if axis.size > 1 else 1.0),
                   decay_until=until, taut_guard=taut_guard, guard_lead=guard_lead)
    frame = pd.concat([q.assign(design=index, decay_rate=rates[index])
                       for index, q in enumerate(quarters)], ignore_index=True)
    return FeedbackPolicy(law, frame, T, solved[0][1], amplitude_gain, ceiling, largest_phase,
                          decay_until=until, ceiling_gain=ceiling_gain,
                          taut_guard=taut_guard, guard_lead=guard_lead)


def _held_table(quarters, t_grid, log_a, ceiling, amplitude_gain, largest_phase,
                ceiling_gain) -> np.ndarray:
    """:func:`ocp.policy.phase_table`, with every quarter the design pulls in whole held at
    1 whatever the amplitude: the shortening swing then drives the design's own command,
    so that the amplitude it senses measures its losses."""
    table = phase_table(quarters, t_grid, log_a, ceiling, amplitude_gain, largest_phase,
                        ceiling_gain)
    for kind in (0, 1):
        own = quarters[quarters["kind"] == kind]
        nearest = np.abs(t_grid[:, None] - own["start"].to_numpy()[None, :]).argmin(axis=1)
        table[kind][own["switch_phase"].to_numpy()[nearest] >= 1.0] = 1.0
    return table


def lossy(problem: Problem, damping: float, drag: float) -> Problem:
    """The problem with the pendulum's damping (1/s) and drag (1/m) replaced."""
    return dataclasses.replace(problem, pendulum=dataclasses.replace(
        problem.pendulum, damping=damping, drag=drag))
