"""Never trust the optimiser's word: re-simulate a solution with the independent reference
integrator (scipy DOP853, restarted at every jump of u) and measure what it achieves."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from models.dynamics import amplitude_from_energy, angular_energy, tension
from models.phase import arc_phases, quarter_phase
from models.reference import Trajectory, simulate_piecewise_constant
from models.spectrum import dominant_modulation
from ocp.problem import Problem

__all__ = ["Verification", "verify_control", "forcing_statistics", "energy_gain",
           "largest_amplitude", "GAIN_TOLERANCE", "CONSTRAINT_TOLERANCE"]

GAIN_TOLERANCE = 1e-4
"""Largest relative gap between the NLP's and the re-simulated gain of a verified result."""

CONSTRAINT_TOLERANCE = 1e-6
"""Largest constraint violation on the re-simulated trajectory of a verified result."""


@dataclass(frozen=True)
class Verification:
    """What the re-simulated control achieves.

    Attributes
    ----------
    trajectory : Trajectory
        Re-simulated trajectory, sampled several times per interval.
    gain : float
        E(T)/E(0) of the re-simulation.
    max_violation : float
        Largest violation of any constraint (speed, length, descent, stroke), m or m/s.
    stroke_used : float
        ``∫|u| dt``, m.
    pull_phase, let_phase : float
        |u|-weighted mean quarter phase of the pull-in and let-out arcs.
    modulation_ratio : float
        Dominant frequency of the detrended r, in cycles per swing cycle (see
        :func:`forcing_statistics`).
    max_amplitude : float
        Largest swing amplitude ``arccos(1 - E / (g r))`` on the re-simulated samples, rad
        (pi once it swings over the top).
    over_the_top : bool
        The angular energy exceeds ``2 g r`` somewhere: the mass goes round, not back.
    min_tension : float
        Smallest cable tension per unit mass ``g cos theta + r omega^2`` on the samples,
        m/s^2 (N/kg), leaving out the impulses of r'' where u jumps. Negative: a cable
        would go slack there (a swing beyond 90 degrees, or over the top too slowly); the
        problem, as docs/MODEL.md §3 states it, has no such constraint.
    """

    trajectory: Trajectory
    gain: float
    max_violation: float
    stroke_used: float
    pull_phase: float
    let_phase: float
    modulation_ratio: float
    max_amplitude: float
    over_the_top: bool
    min_tension: float


def verify_control(problem: Problem, t_mesh: np.ndarray, u: np.ndarray,
                   samples_per_interval: int = 4, rtol: float = 1e-11) -> Verification:
    """Re-simulate the piecewise-constant ``u`` on ``t_mesh`` and measure it.

    Parameters
    ----------
    problem : Problem
    t_mesh : ndarray, shape (N + 1,)
        Mesh times, s.
    u : ndarray, shape (N,)
        Cable speed per interval, m/s.
    samples_per_interval : int
        Output samples per interval (for the phases and the spectrum).
    rtol : float
        Relative tolerance of DOP853 (<= 1e-10 for verification).
    """
    pend, lim, T = problem.pendulum, problem.limits, problem.horizon.duration
    traj = simulate_piecewise_constant(t_mesh, u, pend.initial_state, g=pend.g, rtol=rtol,
                                       samples_per_interval=samples_per_interval)
    gain = energy_gain(problem, traj)
    stroke = float(np.sum(np.diff(t_mesh) * np.abs(u)))
    descent = traj.r[-1] - traj.r[0]
    violations = [
        np.max(-lim.pull_speed - u), np.max(u - lim.let_speed),
        lim.min_length - np.min(traj.r), np.max(traj.r) - lim.max_length,
        lim.min_descent_rate * T - descent, descent - lim.max_descent_rate * T,
        stroke - lim.stroke,
    ]
    pull_phase, let_phase, ratio = forcing_statistics(traj)
    energy = angular_energy(traj.theta, traj.omega, traj.r, pend.g)
    return Verification(
        traj, gain, float(max(0.0, *violations)), stroke, pull_phase, let_phase, ratio,
        max_amplitude=largest_amplitude(traj, pend.g),
        over_the_top=bool(np.any(energy > 2 * pend.g * traj.r)),
        min_tension=float(np.min(tension(traj.theta, traj.omega, traj.r, g=pend.g))))


def largest_amplitude(trajectory: Trajectory, g: float) -> float:
    """Largest swing amplitude ``arccos(1 - E / (g r))`` over the trajectory's samples, rad;
    pi once the angular energy exceeds ``2 g r`` (over the top: no turning point)."""
    amplitude = amplitude_from_energy(
        angular_energy(trajectory.theta, trajectory.omega, trajectory.r, g), trajectory.r, g)
    return float(np.pi if np.isnan(amplitude).any() else amplitude.max())


def energy_gain(problem: Problem, trajectory: Trajectory) -> float:
    """E(T)/E(0): the angular energy at the trajectory's end over the problem's initial one."""
    g = problem.pendulum.g
    return float(angular_energy(trajectory.theta[-1], trajectory.omega[-1], trajectory.r[-1],
                                g) / problem.pendulum.initial_energy)


def forcing_statistics(trajectory: Trajectory) -> tuple[float, float, float]:
    """Where a forcing acts within the swing, and at what frequency.

    Returns
    -------
    pull_phase, let_phase : float
        |u|-weighted mean quarter phase of the pull-in and let-out arcs (NaN if absent).
    modulation_ratio : float
        Dominant frequency of the linearly detrended r, in cycles per swing cycle (NaN with
        fewer than three bottom crossings, or for a constant cable speed).

    Notes
    -----
    The swing's own frequency changes as the cable length and the amplitude change (by
    about sqrt(2) when an optimum halves the length), so r is resampled against the swing
    phase -- pi per half-swing, linear between bottom crossings -- before the spectrum is
    taken: a forcing locked to twice the swing frequency then shows exactly 2.
    """
    traj = trajectory
    phase = quarter_phase(traj.t, traj.theta, traj.t_bottom)
    pull_phase, let_phase = arc_phases(phase, traj.u)
    return pull_phase, let_phase, _cycles_per_swing(traj)


def _cycles_per_swing(traj: Trajectory) -> float:
    bottoms = traj.t_bottom[(traj.t_bottom > traj.t[0]) & (traj.t_bottom < traj.t[-1])]
    if bottoms.size < 3 or np.ptp(traj.u) == 0:  # a constant cable speed modulates nothing
        return float("nan")
    inside = (traj.t >= bottoms[0]) & (traj.t <= bottoms[-1])
    swing_phase = np.interp(traj.t[inside], bottoms, np.pi * np.arange(bottoms.size))
    modulation = dominant_modulation(swing_phase, traj.r[inside], min_frequency=0.5)
    return float(modulation.frequency)
