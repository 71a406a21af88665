"""Never trust the optimiser's word: re-simulate a solution with the independent reference
integrator (scipy DOP853, restarted at every jump of u) and measure what it achieves.

The pipeline's intermediate decisions (where to cut arcs, which candidate stands) re-simulate
with :func:`models.dop853.simulate_piecewise_constant_fast`, scipy's DOP853 compiled
(``compiled=True``); the result it reports is verified by scipy's own."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from models.dop853 import simulate_piecewise_constant_fast
from models.dynamics import amplitude_from_energy, angular_energy, tension
from models.phase import arc_phases, quarter_phase
from models.reference import Trajectory, simulate_piecewise_constant
from models.spectrum import dominant_modulation
from ocp.declaration import FINAL, PATH, Declaration, cable_travel, declare
from ocp.problem import Problem

__all__ = ["Verification", "Verdict", "judge", "verify_control", "constraint_violations",
           "forcing_statistics", "energy_gain", "largest_amplitude", "gain_gap",
           "GAIN_TOLERANCE", "CONSTRAINT_TOLERANCE"]

GAIN_TOLERANCE = 1e-6
"""Largest gap (:func:`gain_gap`) between the NLP's and the re-simulated gain of a verified
result. At the exact switching times the gap measured on the default problem is 1.4e-8; a
uniform-mesh solution, whose collocation error is larger, typically misses this (4e-6 at
N = 400, degree 3) and is reported as such."""

CONSTRAINT_TOLERANCE = 1e-6
"""Largest constraint violation on the re-simulated trajectory of a verified result, in
each constraint's unit."""


@dataclass(frozen=True)
class Verification:
    """What the re-simulated control achieves.

    Attributes
    ----------
    trajectory : Trajectory
        Re-simulated trajectory, sampled several times per interval.
    gain : float
        E(T)/E(0) of the re-simulation.
    violations : dict of str to float
        How far each declared constraint (:mod:`ocp.declaration`) is violated on the
        re-simulated trajectory, in its unit: path constraints at every sample and at every
        turning point (where the tension and |theta| are extreme between jumps of u), the
        final ones at T, the stroke exactly.
    max_violation : float
        The largest of them.
    stroke_used : float
        ``∫|u| dt``, m.
    pull_phase, let_phase : float
        Mean quarter phase (weighted by |u| dt) of the pull-in and let-out arcs.
    modulation_ratio : float
        Dominant frequency of the detrended r, in cycles per swing cycle (see
        :func:`forcing_statistics`).
    max_amplitude : float
        Largest swing amplitude ``arccos(1 - E / (g r))`` on the re-simulated samples, rad
        (pi once it swings over the top).
    over_the_top : bool
        The angular energy exceeds ``2 g r`` somewhere: the mass goes round, not back.
    min_tension : float
        Smallest cable tension per unit mass ``g cos theta + r omega^2`` on the samples and
        turning points, m/s^2 (N/kg), leaving out the impulses of r'' where u jumps.
        Negative: a cable would go slack there (allowed only with ``limits.min_tension``
        below 0, e.g. -inf for a rigid rod).
    max_abs_theta : float
        Largest ``|theta|`` on the samples and turning points, rad.
    integrator : str
        Which DOP853 re-simulated it: ``"scipy"`` (the reference, every reported result)
        or ``"compiled"`` (:mod:`models.dop853`, the pipeline's intermediate decisions).
    """

    trajectory: Trajectory
    gain: float
    violations: dict
    max_violation: float
    stroke_used: float
    pull_phase: float
    let_phase: float
    modulation_ratio: float
    max_amplitude: float
    over_the_top: bool
    min_tension: float
    max_abs_theta: float
    integrator: str = "scipy"


def constraint_violations(declaration: Declaration, trajectory: Trajectory, t_nodes: np.ndarray,
                          u: np.ndarray) -> dict[str, float]:
    """Each declared constraint's violation on a trajectory of the piecewise-constant ``u``
    (``u[k]`` on ``[t_nodes[k], t_nodes[k+1])``), in its unit."""
    traj = trajectory
    states = (np.concatenate([traj.theta, traj.x_turn[0]]),
              np.concatenate([traj.omega, traj.x_turn[1]]),
              np.concatenate([traj.r, traj.x_turn[2]]))
    speeds = np.concatenate([traj.u, np.interp(traj.t_turn, traj.t, traj.u)])
    out = {}
    for con in declaration.constraints:
        if con.where == PATH:
            value = u if con.variable == "u" else con.value(*states, speeds)
        elif con.where == FINAL:
            value = con.value(traj.theta[-1], traj.omega[-1], traj.r[-1], traj.u[-1])
        else:  # INTEGRAL of |u|, exact for a piecewise-constant u
            value = cable_travel(t_nodes, u)
        out[con.name] = con.violation(value)
    return out


@dataclass(frozen=True)
class Verdict:
    """Whether a solve's word holds up under re-simulation.

    Attributes
    ----------
    converged : bool
        IPOPT's own word (``stats()["success"]``).
    status : str
        IPOPT's return status.
    nlp_gain, resimulated_gain : float
        E(T)/E(0) as the NLP has it and as the independent re-simulation finds it.
    gain_error : float
        Their gap (:func:`gain_gap`: relative above E(0), in units of E(0) below it).
    max_violation : float
        Largest constraint violation on the re-simulation, in the constraint's unit.
    worst : str
        The constraint it belongs to.
    verified : bool
        Both within their tolerances.
    """

    converged: bool
    status: str
    nlp_gain: float
    resimulated_gain: float
    gain_error: float
    max_violation: float
    worst: str
    verified: bool

    @property
    def success(self) -> bool:
        """Converged and verified: the only result that counts as an optimum."""
        return self.converged and self.verified

    def message(self, strategy: str) -> str:
        """One sentence: what failed, or how closely the re-simulation confirms the NLP."""
        if not self.converged:
            return f"IPOPT did not converge ({self.status}); {strategy}"
        if not self.verified:
            return (f"not verified: re-simulated gain {self.resimulated_gain:.8g} against NLP "
                    f"{self.nlp_gain:.8g} (gap {self.gain_error:.2e} of max(E(T), E(0))); largest "
                    f"constraint violation {self.max_violation:.2e} ({self.worst}); {strategy}")
        return (f"{strategy}; verified by re-simulation (gain gap "
                f"{self.gain_error:.1e}, constraint violation {self.max_violation:.1e})")


def gain_gap(nlp_gain: float, resimulated_gain: float) -> float:
    """The gap between the NLP's and the re-simulated E(T)/E(0), in units of the larger of
    E(T) and E(0): ``|nlp - resimulated| / max(|resimulated|, 1)``.

    A gain above 1 is compared relatively, as before; a gain below 1 (damping) absolutely,
    as a fraction of E(0). The reason is where the gap comes from: the collocation error of
    the NLP's states, which is absolute, at the scale of the swing the trajectory has had
    (E(0) at least), and does not shrink with E(T). Measured on the default pendulum damped
    (``min_energy``, 60 s; ``python -m benchmarks.bench_damping``): DOP853 gives E(T)/E(0) =
    2.23949e-05 at every rtol from 1e-9 to 1e-13 (spread 1.4e-11), so the integrator is
    converged; the NLP's value lies 1.0e-10 of E(0) from it, a relative gap of 4.6e-6, above
    the tolerance, on a swing that reached 2.4 E(0) on the way. The gap on the pumping
    optimum (78.64) is 1.8e-7 of E(0), a relative 2.3e-9. A wrong solution still fails: a
    gap of more than ``GAIN_TOLERANCE`` of E(0) is a swing left with energy the NLP does not
    see (tests/test_verify.py).
    """
    return float(abs(nlp_gain - resimulated_gain) / max(abs(resimulated_gain), 1.0))


def judge(converged: bool, status: str, nlp_gain: float, resimulated_gain: float,
          violations: dict[str, float], gain_tolerance: float = GAIN_TOLERANCE,
          constraint_tolerance: float = CONSTRAINT_TOLERANCE) -> Verdict:
    """The verdict on one solve: the NLP's gain against the re-simulation's, and the
    re-simulation's constraint violations (:func:`constraint_violations`) against the
    tolerances. Every solver of the engine (the OCP, its refinement, the periodic swing)
    reports through it."""
    gain_error = gain_gap(nlp_gain, resimulated_gain)
    worst = max(violations, key=violations.get) if violations else ""
    max_violation = float(violations[worst]) if violations else 0.0
    verified = bool(gain_error <= gain_tolerance and max_violation <= constraint_tolerance)
    return Verdict(bool(converged), str(status), float(nlp_gain), float(resimulated_gain),
                   float(gain_error), max_violation, worst, verified)


def verify_control(problem: Problem, t_mesh: np.ndarray, u: np.ndarray,
                   samples_per_interval: int = 4, rtol: float = 1e-11,
                   compiled: bool = False) -> Verification:
    """Re-simulate the piecewise-constant ``u`` on ``t_mesh`` and measure it.

    Parameters
    ----------
    problem : Problem
    t_mesh : ndarray, shape (N + 1,)
        Nodes, s (any spacing: a uniform mesh or exact switching times).
    u : ndarray, shape (N,)
        Cable speed per interval, m/s.
    samples_per_interval : int
        Output samples per interval (for the phases and the spectrum).
    rtol : float
        Relative tolerance of DOP853 (<= 1e-10 for verification).
    compiled : bool
        Re-simulate with :func:`models.dop853.simulate_piecewise_constant_fast` (scipy's
        DOP853 compiled: the same steps, some 150 times faster) instead of scipy's
        :func:`~models.reference.simulate_piecewise_constant`. For decisions on the way to
        a result, not for the result's own verification.
    """
    pend = problem.pendulum
    simulate = simulate_piecewise_constant_fast if compiled else simulate_piecewise_constant
    traj = simulate(t_mesh, u, pend.initial_state, g=pend.g, rtol=rtol,
                    samples_per_interval=samples_per_interval, damping=pend.damping,
                    drag=pend.drag)
    violations = constraint_violations(declare(problem), traj, t_mesh, u)
    pull_phase, let_phase, ratio = forcing_statistics(traj)
    energy = angular_energy(traj.theta, traj.omega, traj.r, pend.g)
    theta = np.concatenate([traj.theta, traj.x_turn[0]])
    omega = np.concatenate([traj.omega, traj.x_turn[1]])
    r = np.concatenate([traj.r, traj.x_turn[2]])
    return Verification(
        traj, energy_gain(problem, traj), violations, float(max(violations.values())),
        cable_travel(t_mesh, u), pull_phase, let_phase, ratio,
        max_amplitude=largest_amplitude(traj, pend.g),
        over_the_top=bool(np.any(energy > 2 * pend.g * traj.r)),
        min_tension=float(np.min(tension(theta, omega, r, g=pend.g))),
        max_abs_theta=float(np.max(np.abs(theta))),
        integrator="compiled" if compiled else "scipy")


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
        Mean quarter phase (weighted by |u| dt) of the pull-in and let-out arcs (NaN if absent).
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
    pull_phase, let_phase = arc_phases(traj.t, phase, traj.u)
    return pull_phase, let_phase, _cycles_per_swing(traj)


def _cycles_per_swing(traj: Trajectory) -> float:
    bottoms = traj.t_bottom[(traj.t_bottom > traj.t[0]) & (traj.t_bottom < traj.t[-1])]
    if bottoms.size < 3 or np.ptp(traj.u) == 0:  # a constant cable speed modulates nothing
        return float("nan")
    inside = (traj.t >= bottoms[0]) & (traj.t <= bottoms[-1])
    swing_phase = np.interp(traj.t[inside], bottoms, np.pi * np.arange(bottoms.size))
    modulation = dominant_modulation(swing_phase, traj.r[inside], min_frequency=0.5)
    return float(modulation.frequency)
