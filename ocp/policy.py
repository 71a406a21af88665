"""From an optimal schedule to a forcing law: the optimum's switch phases, quarter by quarter.

An optimum is an open-loop schedule: arcs at fixed times, which pump only on the exact
model (docs/MODEL.md §5: a release angle 5 % off loses 46 % of the gain). Its *shape* is a
phase law: in every quarter swing the cable is pulled in around the bottom and let out
around the extremes, with one switch between the two. This module reads that switch phase
off the optimum, quarter by quarter, and tabulates it against time, so that a rig can play
it on what it senses (:class:`models.closed_loop.PhaseLaw`): at each sensed bottom or
turning point it looks up the switch phase of the quarter starting then, and switches when
the sensed phase ``(2/pi) arcsin(|theta| / A)`` (A the last sensed amplitude) crosses it.
The pumping stays locked to the swing's own phase, whatever its frequency, amplitude or
losses; the plan's timing (how long to shorten the cable, when to let it out) is taken from
the optimum as it was, and the amplitude is steered back to the optimum's: a swing below it
is pumped longer in the quarter, one above it less (``amplitude_gain``), never beyond the
largest amplitude a taut cable allows less a margin.

Why the time clock (measured, default problem, 60 s, optimum 78.640): the rig's phase read
from the angle (``arcsin(|theta| / A)``) puts the switches of the growing swings of the
first 22 s, which fall where ``|theta|`` is close to the last amplitude, where a small error
in A moves them far: 67.86 on the nominal rig; the time since the event over the last
measured quarter (the heuristic's clock) reaches 78.08 without amplitude feedback.

Reading the phase: the optimum is re-simulated by DOP853 at its exact switches; each quarter
runs from one event to the next, with A the angle of the turning point before it, which is
what the rig knows. The switch phase of a quarter is the one whose two-window law agrees
with the optimum's cable speed for the longest time over the quarter (a quarter without a
switch gets 1, all pull-in, or 0, all let-out). On a uniform time grid, one table per kind
of quarter, each time takes the phase of the optimum's quarter of that kind that starts
nearest to it (no blending: a phase of 1 means "pull in all the quarter", and a blend of 1
with 0.97 would mean "let out at the extreme").
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pandas as pd

from models.checks import (
    InputError,
    check_finite,
    check_int_range,
    check_nonnegative,
    check_positive,
)
from models.closed_loop import PhaseLaw
from models.reference import simulate_piecewise_constant
from ocp.global_search import largest_turning_amplitude
from ocp.problem import Problem

__all__ = ["FeedbackPolicy", "policy_from_arcs", "policy_from_result", "quarter_phases",
           "POLICY_COLUMNS"]

POLICY_COLUMNS = ("design", "decay_rate", "kind", "t", "time_left", "switch_phase",
                  "amplitude_reference", "amplitude_gain", "largest_phase", "ceiling_gain",
                  "design_log_amplitude", "decay_until", "taut_guard", "guard_lead")
"""Columns of :meth:`FeedbackPolicy.to_frame`: ``design`` the optimum a row was read from
and ``decay_rate`` its sensed amplitude decay rate (1/s; :mod:`ocp.loss_schedule`);
``kind`` is ``"down"`` (a quarter starting at a turning point) or ``"up"`` (starting at the
bottom); ``t``, ``time_left`` and ``decay_until`` in s; ``amplitude_reference`` in rad;
``design_log_amplitude`` is ``ln(A / A(0))`` of the first design's swing at ``t``;
``taut_guard`` (rad) and ``guard_lead`` (s) are the guard's
(:class:`models.closed_loop.PhaseLaw`)."""

_CANDIDATE_PHASES = np.linspace(0.0, 1.0, 201)

AMPLITUDE_GAIN = 1.0
"""Default of ``amplitude_gain`` in :func:`policy_from_arcs`. Measured on 15 rigs of the
default problem whose own optima were solved (θ(0) 0.18-0.22 rad, each with delay/a_max
0/inf, 0.02 s/5 m/s², 0.01 s/20 m/s², 1 mrad of noise), gain over the rig's own optimum:
gain 0 median 0.80, 10th percentile 0.48; 0.5: 0.92, 0.86; 1: 0.94, 0.90; 1.5: 0.93, 0.87;
4: 0.35, 0.04 (over-correction), all with no taut margin."""

LARGEST_PHASE = 0.9
"""Default of ``largest_phase`` in :func:`policy_from_arcs`. Measured with the defaults
above: 1 leaves the four weakest lossy rigs of the robustness study (θ(0) 0.18-0.19 rad,
b 0.007-0.009 1/s, k 0.008-0.009 1/m) pulled to the length bound and no longer pumping
(gains 0.74, 0.85, 0.88, 0.90); 0.9 gives them 22.5-26.6, the 15 re-optimised rigs median
0.93 and 10th percentile 0.89 (1: 0.93, 0.89), slack on 7 of them (1: 11), the nominal rig
75.27 (1: 75.56)."""

TAUT_MARGIN = 0.01
"""Default of ``taut_margin`` in :func:`policy_from_arcs`, rad. Measured on the same 15
rigs with gain 1 (median and 10th percentile of gain / own optimum; rigs slack somewhere;
least tension ``g cos θ + r ω²``) and on the nominal rig (no noise; three noise seeds):
margin 0: 0.94, 0.90, 13 slack, -0.88 m/s²; nominal 76.39, 76.36-76.98;
0.01: 0.93, 0.89, 11, -0.76 m/s²; nominal 75.56, 75.54-76.01;
0.02: 0.92, 0.88, 7, -0.65 m/s²; nominal 74.31, 74.44-75.49 (below 95 % of 78.64);
0.03: 0.91, 0.87, 7, -0.53 m/s²; nominal 73.0.
The optimum's gain is made riding the taut limit: a margin trades gain for tension, and
0.01 rad is the largest that keeps the nominal rig above 95 % of the optimum."""


@dataclass(frozen=True)
class FeedbackPolicy:
    """A switch-phase law read off an optimum, ready for a rig.

    Attributes
    ----------
    law : models.closed_loop.PhaseLaw
        The table the closed-loop simulator plays (time axis only).
    quarters : pandas.DataFrame
        The optimum's quarters: ``start`` (s), ``kind`` (0 down, 1 up), ``amplitude`` (rad,
        the turning point before it), ``length`` (m, at its start), ``switch_phase`` and
        ``agreement`` (fraction of the quarter's time where the law's speed is the
        optimum's).
    horizon : float
        s.
    optimum_gain : float
        E(T)/E(0) of the re-simulated optimum it was read from.
    amplitude_gain : float
        Switch phase per unit of ln(A_ref / A).
    amplitude_ceiling : float
        Largest reference amplitude, rad (the taut limit less the margin).
    largest_phase : float
        Largest switch phase the amplitude feedback sets (where the optimum's is below 1).
    decay_until : float
        Last time the rig senses its decay rate, s (a law of several designs).
    ceiling_gain : float
        Switch phase taken off per unit of ln amplitude above the ceiling (on designs
        after the first).
    taut_guard : float
        Predicted turning amplitude at which an upswing lets the cable out, rad
        (:class:`models.closed_loop.PhaseLaw`; inf: no guard).
    guard_lead : float
        s, the guard forecast's pull-in before it lets out.
    """

    law: PhaseLaw
    quarters: pd.DataFrame
    horizon: float
    optimum_gain: float
    amplitude_gain: float
    amplitude_ceiling: float
    largest_phase: float = 1.0
    decay_until: float = 0.0
    ceiling_gain: float = 0.0
    taut_guard: float = math.inf
    guard_lead: float = 0.0

    def to_frame(self) -> pd.DataFrame:
        """The rule a motor controller runs, one row per quarter of the optimum (the table
        written to policy.csv), columns :data:`POLICY_COLUMNS`.

        At every sensed turning point up to ``decay_until``, the rig's decay rate is
        ``-(ln(A / A(0)) - design_log_amplitude(t)) / t``; it then holds, and the rows used
        are those of the design whose ``decay_rate`` is nearest. At a sensed event of a
        kind (``down``: a turning point, ``up``: a bottom) at time t, take that design's
        row of that kind whose ``t`` is nearest; with A the last sensed amplitude and C the
        largest ``amplitude_reference``, the quarter's switch phase is
        ``clip(switch_phase + amplitude_gain * ln(amplitude_reference / A) - ceiling_gain
        * max(ln(A / C), 0), 0, largest_phase)`` (a design's quarter with switch phase 1
        before ``decay_until`` stays 1); pull in while the phase is below it, let out
        above it (the law's table samples this rule on its time, ln-amplitude and decay
        grids). While it pulls in, the rig forecasts the swing's next turn if it pulled in
        ``guard_lead`` s more and then let out, and lets out for the rest of the quarter
        once that reaches ``taut_guard`` on two samples in a row.
        """
        q = self.quarters
        design = q["design"] if "design" in q else np.zeros(len(q), int)
        rate = q["decay_rate"] if "decay_rate" in q else np.zeros(len(q))
        first = q[design == 0]
        turns = first[first["kind"] == 0]
        curve = np.log(turns["amplitude"].to_numpy() / turns["amplitude"].iloc[0])
        return pd.DataFrame({
            "design": design, "decay_rate": rate,
            "kind": np.where(q["kind"] == 0, "down", "up"), "t": q["start"],
            "time_left": self.horizon - q["start"], "switch_phase": q["switch_phase"],
            "amplitude_reference": np.minimum(q["amplitude"], self.amplitude_ceiling),
            "amplitude_gain": self.amplitude_gain,
            "largest_phase": np.where(q["switch_phase"] >= 1.0, 1.0, self.largest_phase),
            "ceiling_gain": np.where(design == 0, 0.0, self.ceiling_gain),
            "design_log_amplitude": np.interp(q["start"], turns["start"], curve),
            "decay_until": self.decay_until, "taut_guard": self.taut_guard,
            "guard_lead": self.guard_lead})


def _quarter_bounds(trajectory, horizon: float, first_quarter: float):
    """Quarters as (start, end, kind, amplitude, predicted duration): kind 0 starts at a
    turning point; the prediction is the previous quarter's duration, as a rig measures it."""
    events = sorted([(0.0, 0)] + [(float(t), 1) for t in trajectory.t_bottom]
                    + [(float(t), 0) for t in trajectory.t_turn if t > 0])
    turn_angle = np.interp([e[0] for e in events], trajectory.t, np.abs(trajectory.theta))
    quarters, amplitude, predicted = [], float(abs(trajectory.theta[0])), first_quarter
    for i, (start, kind) in enumerate(events):
        if kind == 0:
            amplitude = float(turn_angle[i])
        if i > 0:
            predicted = start - events[i - 1][0]
        end = events[i + 1][0] if i + 1 < len(events) else horizon
        if end > start:
            quarters.append((start, end, kind, amplitude, predicted))
    return quarters


def _phase(theta, t, start, kind, amplitude, predicted, clock: str) -> np.ndarray:
    """The quarter phase a rig senses (:class:`models.closed_loop.PhaseLaw`'s clock)."""
    if clock == "angle":
        return 2 / math.pi * np.arcsin(np.minimum(np.abs(theta) / amplitude, 1.0))
    fraction = np.clip((t - start) / predicted, 0.0, 1.0)
    return 1.0 - fraction if kind == 0 else fraction


def _best_switch(phase: np.ndarray, u: np.ndarray, weight: np.ndarray, kind: int,
                 pull_speed: float, let_speed: float) -> tuple[float, float]:
    """Switch phase whose law agrees longest with ``u``, and that agreement (0..1)."""
    pulling = u < -0.5 * pull_speed
    letting = u > 0.5 * let_speed
    best, best_phase = -1.0, 1.0
    for s in _CANDIDATE_PHASES:
        below = phase < s  # one window, then the other, once per quarter
        if kind == 0:
            law_pulls = np.maximum.accumulate(below)
        else:  # s = 1 pulls the whole upswing (the law never switches on it)
            law_pulls = np.minimum.accumulate(below) if s < 1 else np.ones_like(below)
        agree = np.sum(weight * ((law_pulls & pulling) | (~law_pulls & letting)))
        if agree > best + 1e-12:
            best, best_phase = agree, float(s)
    return best_phase, float(best / max(weight.sum(), 1e-300))


def quarter_phases(problem: Problem, arcs, clock: str = "time") -> tuple[pd.DataFrame, float]:
    """The switch phase of every quarter of an optimum.

    Parameters
    ----------
    problem : Problem
    arcs : sequence of (start, duration, u)
        The optimum's arcs (s, s, m/s).
    clock : {"time", "angle"}
        How the rig senses the phase (:class:`models.closed_loop.PhaseLaw`).

    Returns
    -------
    quarters : pandas.DataFrame
        As :attr:`FeedbackPolicy.quarters`.
    gain : float
        E(T)/E(0) of the re-simulated arcs.
    """
    arcs = [(float(a), float(b), float(c)) for a, b, c in arcs if b > 0]
    if not arcs:
        raise InputError("arcs: an optimum needs at least one arc of positive duration")
    grid = np.array([a[0] for a in arcs] + [arcs[-1][0] + arcs[-1][1]])
    speeds = np.array([a[2] for a in arcs])
    pend, lim, T = problem.pendulum, problem.limits, problem.horizon.duration
    samples = max(20, int(math.ceil(max(a[1] for a in arcs) / 2e-3)))
    traj = simulate_piecewise_constant(grid, speeds, pend.initial_state, g=pend.g,
                                       samples_per_interval=samples, damping=pend.damping,
                                       drag=pend.drag)
    t, order = np.unique(traj.t, return_index=True)
    theta, r, u = traj.theta[order], traj.r[order], traj.u[order]
    weight = np.diff(np.append(t, T))
    rows = []
    first = 0.5 * math.pi * math.sqrt(pend.length / pend.g)
    for start, end, kind, amplitude, predicted in _quarter_bounds(traj, T, first):
        inside = (t >= start) & (t < end)
        phase = _phase(theta[inside], t[inside], start, kind, amplitude, predicted, clock)
        s, agreement = _best_switch(phase, u[inside], weight[inside], kind, lim.pull_speed,
                                    lim.let_speed)
        rows.append((start, kind, amplitude, float(np.interp(start, t, r)), s, agreement))
    frame = pd.DataFrame(rows, columns=["start", "kind", "amplitude", "length", "switch_phase",
                                        "agreement"])
    energy = 0.5 * traj.r[-1] ** 2 * traj.omega[-1] ** 2 \
        + pend.g * traj.r[-1] * (1 - math.cos(traj.theta[-1]))
    return frame, float(energy / pend.initial_energy)


def phase_table(quarters: pd.DataFrame, t_grid: np.ndarray, log_a: np.ndarray,
                ceiling: float, amplitude_gain: float, largest_phase: float,
                ceiling_gain: float = 0.0) -> np.ndarray:
    """Switch phases of an optimum's quarters on a (kind, time, ln amplitude) grid.

    Each time takes the phase of the optimum's quarter of that kind starting nearest to it;
    the amplitude feedback adds ``amplitude_gain * ln(A_ref / A)`` (A_ref the quarter's
    amplitude, at most ``ceiling`` rad), clipped to ``[0, largest_phase]`` except where
    the optimum pulls in the whole quarter (phase 1 stays reachable there).

    Returns
    -------
    ndarray, shape (2, t_grid.size, log_a.size)
    """
    table = np.zeros((2, t_grid.size, log_a.size))
    for kind in (0, 1):
        own = quarters[quarters["kind"] == kind]
        nearest = np.abs(t_grid[:, None] - own["start"].to_numpy()[None, :]).argmin(axis=1)
        phase = own["switch_phase"].to_numpy()[nearest]
        reference = np.log(np.minimum(own["amplitude"].to_numpy()[nearest], ceiling))
        # the amplitude feedback pumps harder up to largest_phase; 1 (pull in all the
        # quarter) stays where the optimum itself pulls in all the quarter
        top = np.where(phase >= 1.0, 1.0, largest_phase)[:, None]
        above = np.maximum(log_a - math.log(ceiling), 0.0)[None, :]
        table[kind] = np.clip(phase[:, None] + amplitude_gain
                              * (reference[:, None] - log_a[None, :])
                              - ceiling_gain * above, 0.0, top)
    return table


def check_law_options(problem: Problem, amplitude_gain: float, taut_margin: float,
                      largest_phase: float, amplitudes: int) -> float:
    """Refuse, naming it, an option :func:`policy_from_arcs` cannot use; return the
    amplitude ceiling, rad (the taut limit less ``taut_margin``)."""
    check_finite("amplitude_gain", amplitude_gain)
    check_int_range("amplitudes", amplitudes, 2)
    largest_phase = check_finite("largest_phase", largest_phase)
    if not 0 < largest_phase <= 1:
        raise InputError(f"largest_phase must lie in (0, 1], got {largest_phase!r}")
    ceiling = largest_turning_amplitude(problem) - check_nonnegative("taut_margin", taut_margin)
    if not ceiling > 0:
        raise InputError(f"taut_margin must be below the largest turning amplitude "
                         f"{largest_turning_amplitude(problem)!r} rad, got {taut_margin!r}")
    return ceiling


def policy_from_arcs(problem: Problem, arcs, *, time_step: float = 0.02,
                     clock: str = "time", amplitude_gain: float = AMPLITUDE_GAIN,
                     taut_margin: float = TAUT_MARGIN, length_margin: float = 0.0,
                     largest_phase: float = LARGEST_PHASE,
                     amplitudes: int = 41) -> FeedbackPolicy:
    """Build the switch-phase law of an optimum given by its arcs.

    Parameters
    ----------
    problem : Problem
        The problem the arcs solve (its release state, g and cable limits).
    arcs : sequence of (start, duration, u)
        s, s, m/s.
    time_step : float
        Spacing of the table's time grid, s.
    clock : {"time", "angle"}
        How the rig senses the phase (:class:`models.closed_loop.PhaseLaw`).
    amplitude_gain : float
        Switch phase added per unit of ``ln(A_opt / A)``: a swing below the optimum's
        amplitude at that time is pumped longer (pull-in, which always adds energy against
        a taut cable, takes more of the quarter), one above it less (0: the optimum's phases
        whatever the amplitude).
    taut_margin : float
        The amplitude the law steers to is the optimum's, but at most the largest a taut
        cable allows (:func:`ocp.global_search.largest_turning_amplitude`) less this, rad:
        the optimum rides that limit, and a rig steered onto it overshoots it.
    length_margin : float
        The law stops the cable this far inside the length bounds, m (the doubt about the
        rig's length at release).
    largest_phase : float
        The amplitude feedback raises a switch phase at most to this, except where the
        optimum itself pulls in the whole quarter: a phase of 1 pulls in all the quarter,
        and a weak swing on a lossy rig pulled to the length bound would stop pumping.
    amplitudes : int
        Points of the table's ln-amplitude axis.

    Returns
    -------
    FeedbackPolicy
    """
    time_step = check_positive("time_step", time_step)
    if problem.pendulum.omega != 0.0:
        raise InputError(f"pendulum.omega must be 0 (a rig is released at rest), got "
                         f"{problem.pendulum.omega!r}")
    if clock not in ("time", "angle"):
        raise InputError(f"clock must be 'time' or 'angle', got {clock!r}")
    quarters, gain = quarter_phases(problem, arcs, clock)
    T = problem.horizon.duration
    t_grid = np.arange(0.0, T + 0.5 * time_step, time_step)
    ceiling = check_law_options(problem, amplitude_gain, taut_margin, largest_phase,
                                amplitudes)
    log_a = np.linspace(math.log(0.25 * quarters["amplitude"].min()), math.log(0.6 * math.pi),
                        amplitudes)
    table = phase_table(quarters, t_grid, log_a, ceiling, amplitude_gain,
                        largest_phase)[..., None]
    law = PhaseLaw(table, (0.0, time_step), (log_a[0], log_a[1] - log_a[0]), (0.0, 1.0),
                   nominal_length=problem.pendulum.length, nominal_g=problem.pendulum.g,
                   clock=clock, length_margin=length_margin)
    return FeedbackPolicy(law, quarters, T, gain, amplitude_gain, ceiling, largest_phase)


def policy_from_result(result, **options) -> FeedbackPolicy:
    """The switch-phase law of an :class:`ocp.result.OCPResult` (its exact-switch arcs);
    ``options`` are those of :func:`policy_from_arcs`.

    Raises
    ------
    InputError
        If the result has no arcs (its switching-time stage failed) or did not succeed.
    """
    if not result.success or not result.arcs:
        raise InputError(f"result: a policy needs a successful optimum with arcs, got success="
                         f"{result.success!r} and {len(result.arcs)} arcs")
    return policy_from_arcs(result.problem, [(a.start, a.duration, a.u) for a in result.arcs],
                            **options)
