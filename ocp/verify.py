"""Never trust the optimiser's word: re-simulate a solution with the independent reference
integrator (scipy DOP853, restarted at every jump of u) and measure what it achieves."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from models.dynamics import angular_energy
from models.phase import arc_phases, quarter_phase
from models.reference import Trajectory, simulate_piecewise_constant
from models.spectrum import dominant_modulation, swing_frequency
from ocp.problem import Problem

__all__ = ["Verification", "verify_control", "forcing_statistics", "GAIN_TOLERANCE",
           "CONSTRAINT_TOLERANCE"]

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
        Dominant angular frequency of the detrended r(t), searched above half the swing
        frequency, over the swing's mean frequency (from its bottom crossings).
    """

    trajectory: Trajectory
    gain: float
    max_violation: float
    stroke_used: float
    pull_phase: float
    let_phase: float
    modulation_ratio: float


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
    gain = float(angular_energy(traj.theta[-1], traj.omega[-1], traj.r[-1], pend.g)
                 / pend.initial_energy)
    stroke = float(np.sum(np.diff(t_mesh) * np.abs(u)))
    descent = traj.r[-1] - traj.r[0]
    violations = [
        np.max(-lim.pull_speed - u), np.max(u - lim.let_speed),
        lim.min_length - np.min(traj.r), np.max(traj.r) - lim.max_length,
        lim.min_descent_rate * T - descent, descent - lim.max_descent_rate * T,
        stroke - lim.stroke,
    ]
    pull_phase, let_phase, ratio = forcing_statistics(traj)
    return Verification(traj, gain, float(max(0.0, *violations)), stroke, pull_phase,
                        let_phase, ratio)


def forcing_statistics(trajectory: Trajectory) -> tuple[float, float, float]:
    """Where a forcing acts within the swing, and at what frequency.

    Returns
    -------
    pull_phase, let_phase : float
        |u|-weighted mean quarter phase of the pull-in and let-out arcs (NaN if absent).
    modulation_ratio : float
        Dominant angular frequency of the linearly detrended r(t), searched above half the
        swing frequency, over the swing's mean frequency (NaN with < 2 bottom crossings or
        when r(t) has no modulation).
    """
    traj = trajectory
    phase = quarter_phase(traj.t, traj.theta, traj.t_bottom)
    pull_phase, let_phase = arc_phases(phase, traj.u)
    try:
        swing = swing_frequency(traj.t_bottom)
        modulation = dominant_modulation(traj.t, traj.r, min_frequency=0.5 * swing)
        # a linear r(t) (uniform lengthening) has no modulation, only rounding noise
        ratio = modulation.frequency / swing if modulation.depth > 1e-9 else float("nan")
    except ValueError:  # fewer than two bottom crossings: no swing frequency
        ratio = float("nan")
    return pull_phase, let_phase, float(ratio)
