"""The OCP benchmark's CasADi peers: rockit (direct collocation, multiple shooting) and a
plain Opti transcription, each built once and then solved from any number of guesses.

Each peer states the project's problem (:func:`ocp.declaration.declare`) in its own way:

- dynamics ``theta' = omega, omega' = (-2 u omega - g sin theta)/r, r' = u``;
- ``x(0)`` fixed, ``-pull_speed <= u <= let_speed``, ``min_length <= r <= max_length``,
  the final length ``r(T)`` within :attr:`ocp.problem.Problem.final_length_bounds` (the
  descent and length bounds);
- where the problem has them, the taut cable ``g cos theta + r omega^2 >= min_tension`` and
  ``|theta| <= max_angle``;
- maximise ``E(T)/E(0)``.

Where the path constraints hold: the project and Opti at every collocation state (Radau's
last point is the interval's end); rockit's direct collocation at its control grid and
at every collocation root (``grid="integrator_roots"``); rockit's multiple shooting has no
collocation states, so at its control grid (every node). Nothing forces any tool's bounds
between those points; the re-simulation (:func:`ocp.verify.verify_control`) checks every
constraint on the dense trajectory and at the turning points.

A guess is :func:`guess_from_control`'s dict: u on the mesh and the states it produces
under the project's RK4 at the mesh and Radau points. Opti takes those values directly;
rockit takes u as an N-vector and the states as a linear interpolant in ``ocp.t`` through
exactly those samples (rockit 0.6.7's numeric state guess for direct collocation fails:
``kron`` is not imported in ``direct_collocation.py``), so its collocation states start at
the same values.
"""

from __future__ import annotations

import time

import casadi as ca
import numpy as np

from models.dynamics import angular_energy
from ocp.collocation import IPOPT_DEFAULTS, Transcription
from ocp.declaration import declare
from ocp.guess import simulated_guess
from ocp.problem import Collocation, Problem

__all__ = ["guess_from_control", "RockitPeer", "OptiPeer", "DEGREE", "IPOPT_OPTIONS"]

DEGREE = 3
IPOPT_OPTIONS = IPOPT_DEFAULTS
"""The options of :class:`ocp.collocation.Transcription`, given to every peer too."""


def guess_from_control(problem: Problem, u: np.ndarray) -> dict[str, np.ndarray]:
    """What every tool gets from one start: u (N,), m/s; the states x (3, N + 1) at the mesh
    points ``mesh`` (N + 1,) and xc (3, d, N) at the Radau points ``times`` (d, N), s, as the
    project's RK4 simulates them (:func:`ocp.guess.simulated_guess`); and ``w0``, the same
    guess in the project's layout."""
    transcription = Transcription(declare(problem), Collocation(degree=DEGREE,
                                                                intervals=len(u)))
    w0 = simulated_guess(transcription, np.asarray(u, dtype=float))
    values = transcription.unpack(w0)
    mesh, h = values["t"], values["h"]
    times = mesh[None, :-1] + transcription.collocation_fractions[:, None] * h[None, :]
    return {"u": values["u"], "x": values["x"], "xc": values["xc"], "w0": w0,
            "mesh": mesh, "times": times}


def _gain_expression(problem: Problem, x_final):
    pend = problem.pendulum
    return angular_energy(x_final[0], x_final[1], x_final[2], pend.g) / pend.initial_energy


def _rhs(problem: Problem, x, u):
    g = problem.pendulum.g
    return ca.vertcat(x[1], (-2 * u * x[1] - g * ca.sin(x[0])) / x[2], u)


def _tension(problem: Problem, x):
    return problem.pendulum.g * ca.cos(x[0]) + x[2] * x[1] ** 2


def _state_interpolant(guess: dict, ocp_t):
    """The guess's states as a linear interpolant in time, exact at its samples."""
    x, xc = guess["x"], guess["xc"]
    times = np.concatenate([guess["mesh"][:-1, None], guess["times"].T], axis=1).ravel()
    data = np.concatenate([x[:, :-1, None], xc.transpose(0, 2, 1)], axis=2).reshape(3, -1)
    times, data = np.append(times, guess["mesh"][-1]), np.hstack([data, x[:, -1:]])
    order = np.argsort(times, kind="stable")
    times, data = times[order], data[:, order]
    keep = np.concatenate([[True], np.diff(times) > 1e-9])  # Radau's last point = next mesh
    return ca.vertcat(*[ca.interpolant(f"guess_{i}", "linear", [times[keep]], data[i, keep])(
        ocp_t) for i in range(3)])


class RockitPeer:
    """The problem in rockit, transcribed once (``scheme`` "dc": DirectCollocation radau 3;
    "ms": MultipleShooting with rockit's default one RK4 step per interval).

    ``split`` holds the declaration and transcription times, s.
    """

    def __init__(self, problem: Problem, intervals: int, scheme: str, first_guess: dict) -> None:
        import rockit

        started = time.perf_counter()
        lim, pend = problem.limits, problem.pendulum
        ocp = rockit.Ocp(T=problem.horizon.duration)
        x, u = ocp.state(3), ocp.control()
        ocp.set_der(x, _rhs(problem, x, u))
        ocp.subject_to(ocp.at_t0(x) == ca.DM(pend.initial_state))
        ocp.subject_to((-lim.pull_speed <= u) <= lim.let_speed)
        grids = ("control", "integrator_roots") if scheme == "dc" else ("control",)
        for grid in grids:
            ocp.subject_to((lim.min_length <= x[2]) <= lim.max_length, grid=grid)
            if lim.taut:
                ocp.subject_to(_tension(problem, x) >= lim.min_tension, grid=grid)
            if lim.bounds_angle:
                ocp.subject_to((-lim.max_angle <= x[0]) <= lim.max_angle, grid=grid)
        low, high = problem.final_length_bounds
        ocp.subject_to((low <= ocp.at_tf(x[2])) <= high)
        ocp.add_objective(-_gain_expression(problem, ocp.at_tf(x)))
        ocp.solver("ipopt", dict(IPOPT_OPTIONS))
        ocp.method(rockit.DirectCollocation(N=intervals, degree=DEGREE, scheme="radau")
                   if scheme == "dc" else rockit.MultipleShooting(N=intervals, intg="rk"))
        self.ocp, self.x, self.u, self.intervals = ocp, x, u, intervals
        self._set_initial(first_guess)
        declared = time.perf_counter()
        ocp._transcribed  # noqa: B018  (rockit transcribes lazily; force it to time it apart)
        self.split = {"declare": declared - started,
                      "transcribe": time.perf_counter() - declared}

    def _set_initial(self, guess: dict) -> None:
        self.ocp.set_initial(self.u, guess["u"])
        self.ocp.set_initial(self.x, _state_interpolant(guess, self.ocp.t))

    def solve(self, guess: dict) -> dict:
        """IPOPT from ``guess``: wall_s (the solve), iterations, status, success, nlp_gain
        and u (N values, m/s)."""
        self._set_initial(guess)
        started = time.perf_counter()
        try:
            sol = self.ocp.solve()
        except RuntimeError:  # rockit raises when IPOPT fails; keep the last iterate
            sol = self.ocp.non_converged_solution
        wall = time.perf_counter() - started
        stats = sol.stats
        _, u_sampled = sol.sample(self.u, grid="control")
        return {"wall_s": wall, "iterations": int(stats["iter_count"]),
                "status": str(stats["return_status"]), "success": bool(stats["success"]),
                "nlp_gain": -float(sol.value(self.ocp.objective)),
                "u": np.asarray(u_sampled, dtype=float).ravel()[: self.intervals].tolist()}


class OptiPeer:
    """The transcription a CasADi user writes in an afternoon: Opti variables, a Python loop
    over the intervals adding the Radau collocation equations (``casadi.collocation_coeff``),
    IPOPT. Built once; ``split`` holds the declaration time, s."""

    def __init__(self, problem: Problem, intervals: int) -> None:
        started = time.perf_counter()
        lim, pend = problem.limits, problem.pendulum
        opti = ca.Opti()
        X, U = opti.variable(3, intervals + 1), opti.variable(intervals)
        self.Xc = self._intervals(problem, opti, X, U, problem.horizon.duration / intervals)
        opti.subject_to(X[:, 0] == ca.DM(pend.initial_state))
        opti.subject_to(opti.bounded(-lim.pull_speed, U, lim.let_speed))
        opti.subject_to(opti.bounded(lim.min_length, X[2, :], lim.max_length))
        low, high = problem.final_length_bounds
        opti.subject_to(opti.bounded(low, X[2, -1], high))
        self.gain = _gain_expression(problem, X[:, -1])
        opti.minimize(-self.gain)
        opti.solver("ipopt", dict(IPOPT_OPTIONS))
        self.opti, self.X, self.U = opti, X, U
        self.split = {"declare": time.perf_counter() - started}

    @staticmethod
    def _intervals(problem: Problem, opti: ca.Opti, X, U, h: float) -> list:
        """One Python loop over the intervals: collocation equations, continuity, and the
        path constraints at every collocation state."""
        tau = ca.collocation_points(DEGREE, "radau")
        C, D, _ = ca.collocation_coeff(tau)
        lim = problem.limits
        states = []
        for k in range(U.numel()):
            Xc = opti.variable(3, DEGREE)
            Z = ca.horzcat(X[:, k], Xc)
            slopes = Z @ C
            for j in range(DEGREE):
                opti.subject_to(slopes[:, j] == h * _rhs(problem, Xc[:, j], U[k]))
            opti.subject_to(Z @ D == X[:, k + 1])
            opti.subject_to(opti.bounded(lim.min_length, Xc[2, :], lim.max_length))
            if lim.taut:
                opti.subject_to(problem.pendulum.g * ca.cos(Xc[0, :])
                                + Xc[2, :] * Xc[1, :] ** 2 >= lim.min_tension)
            if lim.bounds_angle:
                opti.subject_to(opti.bounded(-lim.max_angle, Xc[0, :], lim.max_angle))
            states.append(Xc)
        return states

    def solve(self, guess: dict) -> dict:
        """IPOPT from ``guess`` (see :meth:`RockitPeer.solve`)."""
        opti = self.opti
        opti.set_initial(self.X, guess["x"])
        opti.set_initial(self.U, guess["u"])
        for k, Xc in enumerate(self.Xc):
            opti.set_initial(Xc, guess["xc"][:, :, k])
        started = time.perf_counter()
        try:
            sol = opti.solve()
        except RuntimeError:  # Opti raises when IPOPT fails; keep the last iterate
            sol = opti.debug
        wall = time.perf_counter() - started
        stats = sol.stats()
        return {"wall_s": wall, "iterations": int(stats["iter_count"]),
                "status": str(stats["return_status"]), "success": bool(stats["success"]),
                "nlp_gain": float(sol.value(self.gain)),
                "u": np.asarray(sol.value(self.U), dtype=float).ravel().tolist()}
