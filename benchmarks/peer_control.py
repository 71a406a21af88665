"""The OCP benchmark's python-control peer: ``control.optimal.solve_ocp`` on the pendulum.

A user who knows python-control would write the benchmark problem (see
:mod:`benchmarks.bench_ocp`) like this: the pendulum as a ``control.NonlinearIOSystem``
(state ``[theta, omega, r]``, input the cable speed u), the gain ``E(T)/E(0)`` as a
(negated) terminal cost, the speed and length bounds as range constraints along the
trajectory, the descent as a terminal range constraint on r(T), and, where the problem has
them, the taut cable ``g cos theta + r omega^2 >= min_tension`` and ``|theta| <= max_angle``
as nonlinear trajectory constraints. The time points are the benchmark's N + 1 mesh points.

What python-control does with it (version 0.10): ``trajectory_method="collocation"`` (its
default for a continuous-time system) makes the states at the time points decision
variables tied by the trapezoidal rule (Kelly, SIAM Review 2017, eq. 3.2), with u a value
*at* each time point (linear in between); ``scipy.optimize.minimize`` (SLSQP, chosen by
scipy for a constrained problem) solves the NLP with finite-difference derivatives. So its
transcription is not Radau-3 (python-control has none) and its u is piecewise linear: the
re-simulation integrates exactly that piecewise-linear u with the project's reference
integrator (:func:`models.reference.simulate_reference`, DOP853 at rtol 1e-11, restarted
at every time point where u has a kink) and checks every constraint on the dense result.

The guess is one of the benchmark's (:func:`benchmarks.peer_casadi.guess_from_control`: the
shared one, or one of the project's starts): its states at the mesh points, and its u at the
start of each interval (the last point repeats the last interval's value).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from models.dynamics import angular_energy, tension
from models.reference import simulate_reference
from ocp.problem import Problem

__all__ = ["TOOL", "pendulum_system", "solve_control", "resimulate", "Resimulation"]

TOOL = "python-control optimal.solve_ocp collocation (trapezoid, SLSQP)"

RTOL = 1e-11
"""Relative tolerance of the re-simulation (that of :func:`ocp.verify.verify_control`)."""


def pendulum_system(g: float):
    """The pendulum ``theta' = omega, omega' = (-2 u omega - g sin theta)/r, r' = u`` as a
    ``control.NonlinearIOSystem`` with the full state as output (g in m/s^2)."""
    import control

    def update(t, x, u, params):
        return np.array([x[1], (-2.0 * u[0] * x[1] - g * np.sin(x[0])) / x[2], u[0]])

    return control.nlsys(update, None, inputs=["u"], states=["theta", "omega", "r"],
                         outputs=["theta", "omega", "r"], name="pendulum")


def _constraints(problem: Problem, system) -> tuple[list, list]:
    """Trajectory and terminal constraints, in python-control's ``(type, A/fun, lb, ub)``."""
    import control.optimal as opt
    from scipy.optimize import LinearConstraint, NonlinearConstraint

    lim, g = problem.limits, problem.pendulum.g
    path = [opt.input_range_constraint(system, [-lim.pull_speed], [lim.let_speed]),
            opt.state_range_constraint(system, [-np.inf, -np.inf, lim.min_length],
                                       [np.inf, np.inf, lim.max_length])]
    if lim.taut:
        path.append((NonlinearConstraint,
                     lambda x, u: np.array([g * np.cos(x[0]) + x[2] * x[1] ** 2]),
                     [lim.min_tension], [np.inf]))
    if lim.bounds_angle:
        path.append((LinearConstraint, np.array([[1.0, 0.0, 0.0, 0.0]]), [-lim.max_angle],
                     [lim.max_angle]))
    low, high = problem.final_length_bounds
    final = [opt.state_range_constraint(system, [-np.inf, -np.inf, low],
                                        [np.inf, np.inf, high])]
    return path, final


def solve_control(problem: Problem, guess: dict) -> dict:
    """Solve ``problem`` with ``control.optimal.solve_ocp`` from a guess.

    Parameters
    ----------
    problem : Problem
    guess : dict
        :func:`benchmarks.peer_casadi.guess_from_control`: ``u`` (N,), m/s; ``x`` (3, N + 1) at the
        mesh points ``mesh`` (N + 1,), s.

    Returns
    -------
    dict
        wall_s (declaration and solve, s), split (s per phase), iterations (SLSQP's),
        status, success, nlp_gain (python-control's terminal cost, negated) and u (N + 1
        values at the mesh points, m/s, linear in between).
    """
    import control.optimal as opt

    pend = problem.pendulum
    mesh = np.asarray(guess["mesh"], dtype=float)
    u_guess = np.append(guess["u"], guess["u"][-1])[None, :]
    start = time.perf_counter()
    system = pendulum_system(pend.g)
    path, final = _constraints(problem, system)
    energy0 = pend.initial_energy

    def terminal_cost(x, u):
        return -angular_energy(x[0], x[1], x[2], pend.g) / energy0

    ocp = opt.OptimalControlProblem(
        system, mesh, lambda x, u: 0.0, trajectory_constraints=path,
        terminal_cost=terminal_cost, terminal_constraints=final,
        initial_guess=(np.asarray(guess["x"]), u_guess), trajectory_method="collocation")
    declared = time.perf_counter()
    res = ocp.compute_trajectory(np.asarray(pend.initial_state, dtype=float),
                                 print_summary=False)
    done = time.perf_counter()
    u = np.asarray(res.inputs, dtype=float).reshape(-1)
    return {"wall_s": done - start, "split": {"declare": declared - start,
                                              "solve": done - declared},
            "iterations": int(getattr(res, "nit", -1)), "status": _status(res),
            "success": bool(res.success), "nlp_gain": -float(res.cost), "u": u.tolist()}


def _status(res) -> str:
    return "".join(word.capitalize() for word in str(res.message).split()[:6]) or "unknown"


@dataclass(frozen=True)
class Resimulation:
    """What python-control's piecewise-linear u achieves, re-simulated.

    Attributes
    ----------
    gain : float
        E(T)/E(0) of the re-simulation.
    max_violation : float
        Largest violation of a speed, length, descent, tension or angle bound on the dense
        re-simulated trajectory (m, m/s, m/s^2 or rad).
    """

    gain: float
    max_violation: float


def resimulate(problem: Problem, mesh: np.ndarray, u: np.ndarray,
               samples_per_interval: int = 4) -> Resimulation:
    """Integrate u, linear between its values at ``mesh`` (s; u in m/s), interval by
    interval with DOP853 at rtol 1e-11, and measure the gain and the constraints."""
    pend, lim, T = problem.pendulum, problem.limits, problem.horizon.duration
    mesh, u = np.asarray(mesh, dtype=float), np.asarray(u, dtype=float)
    x = np.asarray(pend.initial_state, dtype=float)
    theta, omega, r = [x[:1]], [x[1:2]], [x[2:]]
    for k in range(mesh.size - 1):
        t0, t1 = mesh[k], mesh[k + 1]

        def speed(t, state, t0=t0, t1=t1, k=k):
            return u[k] + (u[k + 1] - u[k]) * (t - t0) / (t1 - t0)

        piece = simulate_reference(x, (t0, t1), speed, g=pend.g, rtol=RTOL, atol=1e-12,
                                   t_eval=np.linspace(t0, t1, samples_per_interval + 1))
        x = np.array([piece.theta[-1], piece.omega[-1], piece.r[-1]])
        theta.append(piece.theta[1:])
        omega.append(piece.omega[1:])
        r.append(piece.r[1:])
    theta, omega, r = (np.concatenate(v) for v in (theta, omega, r))
    gain = float(angular_energy(theta[-1], omega[-1], r[-1], pend.g) / pend.initial_energy)
    descent = r[-1] - r[0]
    violations = [np.max(-lim.pull_speed - u), np.max(u - lim.let_speed),
                  lim.min_length - np.min(r), np.max(r) - lim.max_length,
                  lim.min_descent_rate * T - descent, descent - lim.max_descent_rate * T]
    if lim.taut:  # r'' = du/dt is part of the tension when u is piecewise linear
        r_ddot = np.repeat(np.diff(u) / np.diff(mesh), samples_per_interval)
        cable = tension(theta[1:], omega[1:], r[1:], r_ddot, g=pend.g)
        violations.append(lim.min_tension - np.min(cable))
    if lim.bounds_angle:
        violations.append(np.max(np.abs(theta)) - lim.max_angle)
    return Resimulation(gain, float(max(0.0, *violations)))
