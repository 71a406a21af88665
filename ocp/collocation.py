"""Direct collocation of the optimal-forcing problem in CasADi (docs/MODEL.md §3).

The transcription is a fixed sequence of small steps:

1. collocation coefficients for the scheme and degree (:func:`collocation_coefficients`);
2. one interval's equations as a named CasADi Function, mapped over all N intervals
   (:func:`interval_function`) – the dynamics come from :func:`models.dynamics.pendulum_rhs`;
3. the decision vector, laid out interval by interval so that the KKT matrix is banded
   (:class:`Layout`; with Radau points the interval's end state is its last collocation
   state, stored once);
4. bounds, constraints, objective, and the IPOPT solver (:class:`Transcription`).

The interval Function is SX; the NLP is an MX graph over its N-fold ``map``, so building
the NLP (derivatives included) costs the same at any N, while each evaluation runs the
compiled SX kernel N times. Measured at N = 400 on this machine: building 0.1 s (MX) against
0.46 s (SX fully expanded), with about the same time per IPOPT iteration (11 ms).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from models.dynamics import angular_energy, pendulum_rhs
from ocp.problem import Collocation, Problem

__all__ = ["collocation_coefficients", "interval_function", "Layout", "Transcription",
           "IPOPT_DEFAULTS"]

NX = 3

IPOPT_DEFAULTS = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes",
                  "ipopt.tol": 1e-9, "ipopt.constr_viol_tol": 1e-9, "ipopt.max_iter": 1000,
                  "ipopt.mu_init": 1e-3}
"""nlpsol options of every transcription (quiet; tight tolerances so that re-simulation
can verify to 1e-4; mu_init 1e-3, measured to find better optima than IPOPT's 0.1 from
the structured guesses). Callers' options are merged over these."""


def collocation_coefficients(degree: int, scheme: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Collocation points and coefficients on the unit interval.

    Returns
    -------
    tau : ndarray, shape (d + 1,)
        0 followed by the d collocation points.
    C : ndarray, shape (d + 1, d)
        ``C[r, j]``: derivative at ``tau[j + 1]`` of the Lagrange basis polynomial r.
    D : ndarray, shape (d + 1,)
        Values of the basis polynomials at 1 (the interval's end state).

    Notes
    -----
    As in CasADi's ``direct_collocation.py`` example (Gillis & Andersson).
    """
    tau = np.append(0.0, ca.collocation_points(degree, scheme))
    C = np.zeros((degree + 1, degree))
    D = np.zeros(degree + 1)
    for r in range(degree + 1):
        basis = np.poly1d([1.0])
        for s in range(degree + 1):
            if s != r:
                basis *= np.poly1d([1.0, -tau[s]]) / (tau[r] - tau[s])
        D[r] = basis(1.0)
        C[r] = np.polyder(basis)(tau[1:])
    return tau, C, D


def interval_function(problem: Problem, method: Collocation, h: float) -> ca.Function:
    """One interval's collocation residuals and end state.

    ``interval(x0 (3), xc (3d, the d collocation states stacked), u) -> (residual (3d),
    x_end (3))``; the residual is ``sum_r C[r, j] x_r - h f(x_j, u)`` for each point j.
    """
    d = method.degree
    _, C, D = collocation_coefficients(d, method.scheme)
    f = pendulum_rhs(problem.pendulum.g)
    x0 = ca.SX.sym("x0", NX)
    xc = ca.SX.sym("xc", NX * d)
    u = ca.SX.sym("u")
    points = ca.horzcat(x0, ca.reshape(xc, NX, d))
    slopes = points @ C
    rates = ca.horzcat(*[f(x=points[:, j + 1], u=u)["xdot"] for j in range(d)])
    residual = ca.vec(slopes - h * rates)
    x_end = points @ D
    return ca.Function("interval", [x0, xc, u], [residual, x_end],
                       ["x0", "xc", "u"], ["residual", "x_end"])


@dataclass(frozen=True)
class Layout:
    """Where each quantity sits in the decision vector ``w``.

    ``w = [x_0 (3), block_0, ..., block_{N-1}]`` with ``block_k = [x_k,1..d (3d, the
    collocation states), u_k (1, or u+_k and u-_k with a stroke budget), x_{k+1} (3)]``.
    With ``shared_end`` (Radau points, whose last point is the interval's end) x_{k+1} *is*
    the last collocation state and is not stored again: 23 % fewer variables and no
    continuity constraints.
    """

    intervals: int
    degree: int
    controls: int  # 1: u; 2: u+ and u- (stroke budget)
    shared_end: bool = False

    @classmethod
    def for_method(cls, method: Collocation, controls: int) -> Layout:
        """The layout of ``method``'s mesh: end states shared for Radau without a stroke
        budget, stored apart otherwise.

        Both are the same NLP, but IPOPT's path, and so the local optimum it reaches,
        differs. Measured at N = 400 on twelve budgeted problems (the default problem with the
        heuristic's descent and stroke 2, 4.4, 8, 16 m; the default study's sweep over stroke
        2-16 m and descent rate 0, 0.02 m/s), separate end states reached the better optimum
        six times, the worse one twice (by 1 % and 4 %), and the same four times. Without a
        budget, with the multi-start of :mod:`ocp.solve` as it now is, shared ones reach
        47.85 (default problem) and 41.73 (descent >= 1 m) against 47.92 and 41.61 for
        separate ones, 13-15 % faster per iteration (4.8-5.0 against 5.6-5.7 ms).
        """
        shared = method.scheme == "radau" and controls == 1
        return cls(method.intervals, method.degree, controls, shared)

    @property
    def block(self) -> int:
        """Entries of ``w`` per interval."""
        return NX * self.degree + self.controls + (0 if self.shared_end else NX)

    @property
    def size(self) -> int:
        """Length of ``w``."""
        return NX + self.intervals * self.block

    @property
    def final_length_index(self) -> int:
        """Index of r(T) in ``w``."""
        if self.shared_end:  # r of the last collocation state of the last block
            return NX + (self.intervals - 1) * self.block + NX * self.degree - 1
        return self.size - 1

    def unpack(self, w: np.ndarray) -> dict[str, np.ndarray]:
        """Named arrays from a numeric ``w``: x (3, N+1), xc (3, d, N), u (N,), u_split."""
        w = np.asarray(w, dtype=float).ravel()
        n, d, c = self.intervals, self.degree, self.controls
        blocks = w[NX:].reshape(n, self.block).T
        xc = blocks[: NX * d].reshape(d, NX, n).transpose(1, 0, 2)
        u = blocks[NX * d : NX * d + c]
        x_next = xc[:, -1, :] if self.shared_end else blocks[NX * d + c :]
        return {"x": np.hstack([w[:NX, None], x_next]), "xc": xc,
                "u": u[0] - u[1] if c == 2 else u[0], "u_split": u}

    def pack(self, x: np.ndarray, xc: np.ndarray, u_split: np.ndarray) -> np.ndarray:
        """Inverse of :meth:`unpack`: x (3, N+1), xc (3, d, N), u_split (controls, N)."""
        n, d = self.intervals, self.degree
        parts = [xc.transpose(1, 0, 2).reshape(NX * d, n),
                 np.reshape(u_split, (self.controls, n))]
        if not self.shared_end:
            parts.append(x[:, 1:])
        return np.concatenate([x[:, 0], np.vstack(parts).T.ravel()])


class Transcription:
    """The NLP of one problem on one mesh, ready to solve from any initial guess.

    Parameters
    ----------
    problem : Problem
    method : Collocation
    ipopt_options : dict, optional
        Extra IPOPT options (merged over quiet defaults).
    """

    def __init__(self, problem: Problem, method: Collocation,
                 ipopt_options: dict | None = None) -> None:
        self.problem = problem
        self.method = method
        self.h = problem.horizon.duration / method.intervals
        budget = problem.limits.has_stroke_budget
        self.layout = Layout.for_method(method, 2 if budget else 1)
        self._build(ipopt_options or {})

    def _build(self, ipopt_options: dict) -> None:
        lay, n, d = self.layout, self.method.intervals, self.method.degree
        w = ca.MX.sym("w", lay.size)
        blocks = ca.reshape(w[NX:], lay.block, n)
        xc = blocks[: NX * d, :]
        u_split = blocks[NX * d : NX * d + lay.controls, :]
        u = u_split[0, :] - u_split[1, :] if lay.controls == 2 else u_split
        x_next = xc[NX * (d - 1) :, :] if lay.shared_end else blocks[NX * d + lay.controls :, :]
        x = ca.horzcat(w[:NX], x_next[:, :-1])
        step = interval_function(self.problem, self.method, self.h).map(n)
        out = step(x0=x, xc=xc, u=u)
        constraints = [ca.vec(out["residual"])]
        if not lay.shared_end:
            constraints.append(ca.vec(x_next - out["x_end"]))
        if lay.controls == 2:
            constraints.append(self.h * ca.sum2(ca.sum1(u_split)))
        g = ca.vertcat(*constraints)
        theta_T, omega_T, r_T = x_next[0, -1], x_next[1, -1], x_next[2, -1]
        pend = self.problem.pendulum
        gain = angular_energy(theta_T, omega_T, r_T, pend.g) / pend.initial_energy
        options = dict(IPOPT_DEFAULTS)
        options.update({k if k.startswith("ipopt.") or k in ("print_time",) else f"ipopt.{k}": v
                        for k, v in ipopt_options.items()})
        self.solver = ca.nlpsol("pendulum_ocp", "ipopt", {"x": w, "f": -gain, "g": g}, options)
        self._gain = ca.Function("gain", [w], [gain], ["w"], ["gain"])
        self._bounds()

    def _bounds(self) -> None:
        lay, n, d = self.layout, self.method.intervals, self.method.degree
        lim, pend = self.problem.limits, self.problem.pendulum
        state_low = np.array([-np.inf, -np.inf, lim.min_length])
        state_high = np.array([np.inf, np.inf, lim.max_length])
        if lay.controls == 2:
            u_low, u_high = np.zeros(2), np.array([lim.let_speed, lim.pull_speed])
        else:
            u_low, u_high = np.array([-lim.pull_speed]), np.array([lim.let_speed])
        states = d if lay.shared_end else d + 1
        block_low = np.insert(np.tile(state_low, states), NX * d, u_low)
        block_high = np.insert(np.tile(state_high, states), NX * d, u_high)
        lbw = np.concatenate([pend.initial_state, np.tile(block_low, n)])
        ubw = np.concatenate([pend.initial_state, np.tile(block_high, n)])
        lbw[lay.final_length_index], ubw[lay.final_length_index] = \
            self.problem.final_length_bounds
        n_g = NX * d * n + (0 if lay.shared_end else NX * n)
        lbg, ubg = np.zeros(n_g), np.zeros(n_g)
        if lay.controls == 2:
            lbg, ubg = np.append(lbg, 0.0), np.append(ubg, lim.stroke)
        self.bounds = {"lbx": lbw, "ubx": ubw, "lbg": lbg, "ubg": ubg}

    def solve(self, w0: np.ndarray) -> dict:
        """Run IPOPT from ``w0``; return the raw solution with IPOPT's statistics."""
        sol = self.solver(x0=w0, **self.bounds)
        stats = self.solver.stats()
        w = np.asarray(sol["x"]).ravel()
        return {"w": w, "gain": -float(sol["f"]), "swings": self.swings(w),
                "success": bool(stats["success"]), "status": str(stats["return_status"]),
                "iterations": int(stats.get("iter_count", -1))}

    def swings(self, w: np.ndarray) -> bool:
        """Whether the angular energy stays at most ``2 g r`` at every mesh point of ``w``
        (the pendulum swings back rather than going round)."""
        theta, omega, r = self.layout.unpack(w)["x"]
        g = self.problem.pendulum.g
        return bool(np.all(angular_energy(theta, omega, r, g) <= 2 * g * r))

    def gain(self, w: np.ndarray) -> float:
        """The NLP's objective E(T)/E(0) at ``w``."""
        return float(self._gain(w=w)["gain"])

    @property
    def mesh(self) -> np.ndarray:
        """Mesh times t_0..t_N, s."""
        return np.linspace(0.0, self.problem.horizon.duration, self.method.intervals + 1)

    @property
    def collocation_times(self) -> np.ndarray:
        """Collocation times, shape (d, N), s."""
        tau, _, _ = collocation_coefficients(self.method.degree, self.method.scheme)
        return self.mesh[:-1][None, :] + self.h * tau[1:, None]
