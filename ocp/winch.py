"""The optimum when the winch's acceleration is finite: the mesh stage on the winch's states.

With a finite a_max (m/s^2) the cable speed u is a state and the control is the cable's
acceleration a = r'' (docs/MODEL.md §1.1)::

    x = (theta, omega, r, u),   x' = winch_rhs(x, a),   |a| <= a_max,   u(0) = 0,

the speed bounds ``-pull_speed <= u <= let_speed`` are bounds on the state u, and the
tension per unit mass is exact, ``g cos theta + r omega^2 - a >= min_tension`` at every
point of the collocation polynomial at ``CHECKPOINTS`` equally spaced fractions of each
interval, both ends included (nothing is left out: r'' is bounded). The transcription is direct
collocation of the same scheme and degree as :mod:`ocp.collocation` (its coefficients),
a piecewise constant on N equal intervals, end states stored apart with continuity rows.
The start is the ideal optimum's speed averaged on the mesh and played by a rate-limited
winch (the speed moves towards it at a_max), rolled out by RK4.

What this module does not do: the switching-time stage (the arcs of the winch are
bang arcs a = ±a_max, arcs at a speed bound with a = 0, and arcs riding the tension bound
with a = g cos theta + r omega^2 - min_tension, whose times it would solve) and the
certificate (its switching function is ∂H/∂a = lambda_u minus the tension multiplier, not
the sign rule of :mod:`ocp.certificate`); a stroke budget is refused. So its gains are
mesh-stage gains, resolved to the mesh's interval h = T / N.

Every result is re-simulated by DOP853 on arcs of constant acceleration
(:func:`models.reference.simulate_piecewise_constant` with ``acceleration``), and its exact
tension and every declared constraint are measured there.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import casadi as ca
import numpy as np

from models.checks import InputError, check_positive
from models.dynamics import angular_energy, tension, winch_rhs, winch_rhs_scalar
from models.reference import Trajectory, simulate_piecewise_constant
from ocp.collocation import collocation_coefficients, ipopt_options
from ocp.declaration import FINAL, PATH, declare
from ocp.guess import grid_average, rk4_steps
from ocp.problem import Collocation, Problem
from ocp.verify import CONSTRAINT_TOLERANCE, GAIN_TOLERANCE, energy_gain

__all__ = ["WinchResult", "solve_winch", "winch_guess", "verify_winch"]

NW = 4
"""States of the winch problem: theta, omega, r, u."""

CHECKPOINTS = 9
"""Points per interval where the exact tension is bounded (the collocation points alone
leave the swing's turning points between them: measured on the default problem at
a_max = 50 m/s^2, N = 400, the re-simulated tension went 0.036 m/s^2 below its bound)."""


def _basis(tau: np.ndarray, count: int) -> np.ndarray:
    """Lagrange basis polynomials on the nodes ``tau`` at ``count`` equally spaced fractions
    from 0 to 1, shape (len(tau), count): ``points @ basis`` is the polynomial there."""
    at = np.linspace(0.0, 1.0, count)
    basis = np.ones((tau.size, count))
    for r in range(tau.size):
        for s in range(tau.size):
            if s != r:
                basis[r] *= (at - tau[s]) / (tau[r] - tau[s])
    return basis


TENSION_MARGIN = 0.02
"""m/s^2 added to ``min_tension`` in the NLP, so that the re-simulated trajectory, which
the mesh resolves only to its collocation error, keeps the real bound: measured on the
default problem at a_max = 50 m/s^2, N = 400, without it the re-simulated tension went
0.0056 m/s^2 below the bound between the checkpoints."""


@dataclass(frozen=True)
class WinchResult:
    """An optimum with a winch of finite acceleration, re-simulated.

    Attributes
    ----------
    max_acceleration : float
        a_max, m/s^2.
    t : ndarray, shape (N + 1,)
        Mesh nodes, s.
    u : ndarray, shape (N + 1,)
        Cable speed at the nodes, m/s (u(0) = 0).
    a : ndarray, shape (N,)
        Cable acceleration on each interval, m/s^2.
    gain : float
        The NLP's E(T)/E(0).
    resimulated_gain : float
        E(T)/E(0) of the DOP853 re-simulation.
    status : str
        IPOPT's return status.
    success : bool
        IPOPT converged.
    iterations : int
    min_tension : float
        Smallest exact tension ``g cos theta + r omega^2 - a`` on the dense re-simulation
        (turning points included), m/s^2.
    violations : dict of str to float
        Each declared constraint's violation on the re-simulation, the tension exact.
    max_violation : float
    verified : bool
        Converged, the gains agree to ``GAIN_TOLERANCE`` and no constraint is violated by
        more than ``CONSTRAINT_TOLERANCE``.
    solve_time_s : float
        Wall time of the NLP (building and IPOPT), s.
    trajectory : Trajectory
        The re-simulation.
    """

    max_acceleration: float
    t: np.ndarray
    u: np.ndarray
    a: np.ndarray
    gain: float
    resimulated_gain: float
    status: str
    success: bool
    iterations: int
    min_tension: float
    violations: dict
    max_violation: float
    verified: bool
    solve_time_s: float
    trajectory: Trajectory

    def arcs_frame(self):
        """Columns start, duration, u, a: one row per interval, ``u(t) = u + a (t - start)``."""
        import pandas as pd

        return pd.DataFrame({"start": self.t[:-1], "duration": np.diff(self.t),
                             "u": self.u[:-1], "a": self.a})


def _check(problem: Problem, max_acceleration: float) -> float:
    a_max = check_positive("limits.max_acceleration", max_acceleration)
    if problem.limits.has_stroke_budget:
        raise InputError(f"limits.stroke = {problem.limits.stroke!r}: a stroke budget with "
                         "a finite limits.max_acceleration is not supported")
    return a_max


def winch_guess(problem: Problem, t_mesh: np.ndarray, u_target: np.ndarray,
                a_max: float, substeps: int = 4) -> tuple[np.ndarray, np.ndarray]:
    """Node states (4, N + 1) and accelerations (N,) of a winch that follows the speed
    ``u_target[k]`` on each interval as fast as ``a_max`` lets it, from rest."""
    low, high = -problem.limits.pull_speed, problem.limits.let_speed
    h = np.diff(t_mesh)
    pend = problem.pendulum
    x = np.zeros((NW, h.size + 1))
    x[:, 0] = [*pend.initial_state, 0.0]
    a = np.zeros(h.size)
    for k, step in enumerate(h):
        target = float(np.clip(u_target[k], low, high))
        a[k] = float(np.clip((target - x[3, k]) / step, -a_max, a_max))
        x[:, k + 1] = _rk4(x[:, k], a[k], step, pend, substeps)
    return x, a


def _rk4(x, a, span, pend, substeps):
    rig = (pend.g, False, pend.damping, pend.drag)
    return rk4_steps(lambda y: winch_rhs_scalar(y, a, *rig), x, span, substeps)


class _WinchNLP:
    """The collocation NLP: w = [x_0 (4), block_0, ..., block_{N-1}], block_k = [x_k,1..d
    (4d), a_k, x_{k+1} (4)]."""

    def __init__(self, problem: Problem, method: Collocation, a_max: float) -> None:
        self.problem, self.method, self.a_max = problem, method, a_max
        self.n, self.d = method.intervals, method.degree
        self.block = NW * self.d + 1 + NW
        self.h = problem.horizon.duration / self.n
        self.size = NW + self.n * self.block
        self._build()

    def _interval(self) -> ca.Function:
        pend, d = self.problem.pendulum, self.d
        tau, C, D = collocation_coefficients(d, self.method.scheme)
        f = winch_rhs(pend.g, damping=pend.damping, drag=pend.drag)
        x0, xc, a = ca.SX.sym("x0", NW), ca.SX.sym("xc", NW * d), ca.SX.sym("a")
        h = ca.SX.sym("h")
        points = ca.horzcat(x0, ca.reshape(xc, NW, d))
        rates = ca.horzcat(*[f(points[:, j + 1], a) for j in range(d)])
        residual = ca.vec(points @ C - h * rates)
        # the state polynomial at CHECKPOINTS per interval, both ends included (a node is
        # bounded with the acceleration of each of its two intervals)
        checked = points @ _basis(tau, CHECKPOINTS)
        exact = tension(checked[0, :], checked[1, :], checked[2, :], a, g=pend.g)
        return ca.Function("winch_interval", [x0, xc, a, h], [residual, points @ D, exact])

    def _build(self) -> None:
        n, d, lim = self.n, self.d, self.problem.limits
        w = ca.MX.sym("w", self.size)
        blocks = ca.reshape(w[NW:], self.block, n)
        xc, a, x_end = blocks[: NW * d, :], blocks[NW * d, :], blocks[NW * d + 1:, :]
        x = ca.horzcat(w[:NW], x_end[:, :-1])
        out = self._interval().map(n)(x, xc, a, ca.DM.ones(1, n) * self.h)
        rows = [ca.vec(out[0]), ca.vec(x_end - out[1])]
        low = [np.zeros(NW * d * n), np.zeros(NW * n)]
        high = [np.zeros(NW * d * n), np.zeros(NW * n)]
        if lim.taut:
            rows.append(ca.vec(out[2]))
            low.append(np.full(CHECKPOINTS * n, lim.min_tension + TENSION_MARGIN))
            high.append(np.full(CHECKPOINTS * n, np.inf))
        pend = self.problem.pendulum
        final = x_end[:, -1]
        gain = angular_energy(final[0], final[1], final[2], pend.g) / pend.initial_energy
        self.solver = ca.nlpsol("winch_ocp", "ipopt", {"x": w, "f": -gain,
                                                       "g": ca.vertcat(*rows)},
                                ipopt_options())
        self.gain = ca.Function("gain", [w], [gain])
        self.lbg, self.ubg = np.concatenate(low), np.concatenate(high)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Variable bounds: x_0 fixed (u(0) = 0), |a| <= a_max, the state bounds at every
        stored state and the final length's bounds."""
        dec, n, d = declare(self.problem), self.n, self.d
        lower, upper = np.full(self.size, -np.inf), np.full(self.size, np.inf)
        lower[:NW] = upper[:NW] = [*self.problem.pendulum.initial_state, 0.0]
        start = NW + np.arange(n) * self.block
        lower[start + NW * d], upper[start + NW * d] = -self.a_max, self.a_max
        stored = [start[:, None] + NW * np.arange(d)[None, :], start[:, None] + NW * d + 1]
        for row, name in enumerate(("theta", None, "r", "u")):
            if name is None:
                continue
            low, high = dec.bound(name)
            for index in stored:
                lower[index + row], upper[index + row] = low, high
        for con in dec.of_kind(FINAL):
            if con.variable == "r":
                index = start[-1] + NW * d + 1 + 2
                lower[index] = max(lower[index], con.low)
                upper[index] = min(upper[index], con.high)
        return lower, upper

    def pack(self, x: np.ndarray, a: np.ndarray, h: np.ndarray, substeps: int = 4) -> np.ndarray:
        """w from node states (4, N + 1), accelerations and interval lengths (N,), the
        collocation states by RK4."""
        fractions = collocation_coefficients(self.d, self.method.scheme)[0][1:]
        pend, parts = self.problem.pendulum, [x[:, 0]]
        for k in range(self.n):
            xc = [_rk4(x[:, k], a[k], f * h[k], pend, max(1, round(f * substeps)))
                  for f in fractions]
            parts += [*xc, [a[k]], x[:, k + 1]]
        return np.concatenate([np.ravel(p) for p in parts])

    def unpack(self, w: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Node states (4, N + 1), accelerations (N,) and interval lengths (N,)."""
        blocks = np.asarray(w[NW:]).reshape(self.n, self.block).T
        x = np.hstack([np.asarray(w[:NW])[:, None], blocks[NW * self.d + 1:, :]])
        return x, blocks[NW * self.d, :], np.full(self.n, self.h)


def solve_winch(problem: Problem, max_acceleration: float, method: Collocation | None = None,
                start: tuple[np.ndarray, np.ndarray] | None = None) -> WinchResult:
    """The mesh-stage optimum of ``problem`` with a winch of acceleration ``max_acceleration``.

    Parameters
    ----------
    problem : Problem
        Its losses, speed, length, angle and exact tension bounds apply.
    max_acceleration : float
        a_max, m/s^2, finite and > 0.
    method : Collocation, optional
        Scheme, degree and N (default: Radau, 3, 400).
    start : (t, u), optional
        A cable speed to start from, ``u[k]`` on ``[t[k], t[k+1])`` (e.g. the ideal
        optimum's); default: at rest.
    """
    a_max = _check(problem, max_acceleration)
    method = method or Collocation()
    started = time.perf_counter()
    mesh = np.linspace(0.0, problem.horizon.duration, method.intervals + 1)
    target = (np.zeros(method.intervals) if start is None
              else grid_average(start[0], start[1], mesh))
    x, a = winch_guess(problem, mesh, target, a_max)
    return _solve_nlp(_WinchNLP(problem, method, a_max), x, a, np.diff(mesh), started)


def _solve_nlp(nlp: _WinchNLP, x: np.ndarray, a: np.ndarray, h: np.ndarray,
               started: float) -> WinchResult:
    lower, upper = nlp.bounds()
    w0 = np.clip(nlp.pack(x, a, h), lower, upper)
    sol = nlp.solver(x0=w0, lbx=lower, ubx=upper, lbg=nlp.lbg, ubg=nlp.ubg)
    stats = nlp.solver.stats()
    w = np.asarray(sol["x"]).ravel()
    x, a, h = nlp.unpack(w)
    t = np.concatenate([[0.0], np.cumsum(h)])
    t[-1] = nlp.problem.horizon.duration
    return verify_winch(nlp.problem, nlp.a_max, t, x[3], a, gain=float(nlp.gain(w)),
                        status=str(stats["return_status"]), success=bool(stats["success"]),
                        iterations=int(stats.get("iter_count", -1)),
                        solve_time_s=time.perf_counter() - started)


def verify_winch(problem: Problem, a_max: float, t_mesh: np.ndarray, u: np.ndarray,
                 a: np.ndarray, **solved) -> WinchResult:
    """Re-simulate the winch's control (``u`` at the nodes, ``a`` per interval) by DOP853
    and measure the exact tension and every declared constraint on it."""
    pend = problem.pendulum
    traj = simulate_piecewise_constant(t_mesh, u[:-1], pend.initial_state, g=pend.g,
                                       rtol=1e-11, samples_per_interval=4, acceleration=a,
                                       damping=pend.damping, drag=pend.drag)
    which = np.clip(np.searchsorted(t_mesh, traj.t, side="right") - 1, 0, a.size - 1)
    before = np.clip(np.searchsorted(t_mesh, traj.t, side="left") - 1, 0, a.size - 1)
    r_ddot = np.maximum(a[which], a[before])  # at a node, the worse of its two arcs
    turn = np.clip(np.searchsorted(t_mesh, traj.t_turn, side="right") - 1, 0, a.size - 1)
    exact = np.concatenate([tension(traj.theta, traj.omega, traj.r, r_ddot, g=pend.g),
                            tension(*traj.x_turn, a[turn], g=pend.g)])
    violations = {}
    for con in declare(problem).constraints:
        if con.name == "tension":
            value = exact
        elif con.where == PATH:
            value = con.value(traj.theta, traj.omega, traj.r, traj.u)
        elif con.where == FINAL:
            value = con.value(traj.theta[-1], traj.omega[-1], traj.r[-1], traj.u[-1])
        else:
            continue
        violations[con.name] = con.violation(value)
    violations["acceleration"] = max(0.0, float(np.max(np.abs(a))) - a_max)
    worst = float(max(violations.values()))
    resimulated = energy_gain(problem, traj)
    gain = solved.pop("gain")
    verified = (bool(solved["success"]) and traj.success and worst <= CONSTRAINT_TOLERANCE
                and abs(resimulated - gain) <= GAIN_TOLERANCE * max(1.0, abs(resimulated)))
    return WinchResult(a_max, t_mesh, np.asarray(u, float), np.asarray(a, float), gain,
                       resimulated, min_tension=float(np.min(exact)), violations=violations,
                       max_violation=worst, verified=verified, trajectory=traj, **solved)

