"""The optimum when the winch's acceleration is finite: the mesh stage on the winch's states.

With a finite a_max (m/s^2) the cable speed u is a state and the control is the cable's
acceleration a = r'' (docs/MODEL.md §1.1)::

    x = (theta, omega, r, u),   x' = winch_rhs(x, a),   |a| <= a_max,   u(0) = 0,

the speed bounds ``-pull_speed <= u <= let_speed`` are bounds on the state u, and the
tension per unit mass is exact, ``g cos theta + r omega^2 - a >= min_tension`` at every
point of the collocation polynomial at ``CHECKPOINTS`` equally spaced fractions of each
interval, both ends included (nothing is left out: r'' is bounded); ``exact_tension=False``
bounds the ideal model's form ``g cos theta + r omega^2`` instead, for comparison with the
ideal optimum. The transcription is direct collocation of the scheme and degree of
:mod:`ocp.collocation` (its coefficients), a piecewise constant on the intervals of
:func:`winch_mesh` (N equal ones, and the two ends of the ramp of each big jump of the
start), end states stored apart with continuity rows. The length bounds are bounds of the
stored states, raised by how far the parabola r may pass them in between. IPOPT gets the
constraint Jacobian and the Lagrangian Hessian assembled from each interval's SX blocks
(:meth:`_WinchNLP._derivatives`). The start is a speed (the ideal
optimum's) played by a rate-limited winch that aims, on each interval, at the speed the
start has at its end (it moves towards it at a_max), rolled out by RK4.

:func:`winch_optimum` is what :func:`ocp.solve.solve` returns for a finite
``limits.max_acceleration``: this stage from the ideal optimum, as an
:class:`~ocp.result.OCPResult`.

After it, :func:`winch_optimum` runs the switching-time stage
(:mod:`ocp.winch_arcs`: the mesh solution's arcs of a = +a_max, -a_max and 0 with their
durations free, the other intervals' a free) and certifies its answer
(:mod:`ocp.winch_certificate`: ``a = a_max sign(lambda_u)`` where no bound is active).
Objectives other than ``max_energy`` are refused. A stroke budget ``limits.stroke`` is kept
conservatively: the trapezoid of |u| on the nodes is bounded (:class:`_WinchNLP`), and the
verification measures the exact travel against it (the switching-time stage is skipped).

Every result is re-simulated by DOP853 on arcs of constant acceleration
(:func:`models.reference.simulate_piecewise_constant` with ``acceleration``), and its exact
tension and every declared constraint are measured there.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace

import casadi as ca
import numpy as np

from models.checks import InputError, check_positive
from models.dynamics import angular_energy, tension, winch_rhs, winch_rhs_scalar
from models.reference import Trajectory, simulate_piecewise_constant
from ocp.arcs import Arc
from ocp.collocation import collocation_coefficients, ipopt_options
from ocp.declaration import FINAL, INTEGRAL, PATH, declare
from ocp.guess import rk4_steps
from ocp.problem import Collocation, Problem
from ocp.result import OCPResult, Run
from ocp.verify import (
    Verification,
    energy_gain,
    forcing_statistics,
    judge,
    largest_amplitude,
)

__all__ = ["WinchResult", "solve_winch", "winch_guess", "verify_winch", "winch_verification",
           "check_winch_problem", "winch_optimum", "winch_travel", "winch_mesh",
           "start_problem"]

NW = 4
"""States of the winch problem: theta, omega, r, u."""

WINCH_DEGREE = 5
"""Least collocation degree of the winch's stage in :func:`winch_optimum`: with no
switching-time stage after it, the mesh solution is the result, and its collocation error
must pass the verification's gain tolerance (1e-6 relative). Measured on the default
problem at a_max = 50 m/s^2, N = 400 (the tension without ``- a``): the NLP's gain and
the DOP853 re-simulation's differ by 2.3e-5 at degree 3 and by 5.4e-11 at degree 5."""

WINCH_IPOPT = {"mu_init": 1e-4, "mumps_pivot_order": 0}
"""IPOPT options of the winch's NLP over :data:`ocp.collocation.IPOPT_DEFAULTS` (a caller's
override them): its start is already near an optimum (:func:`start_problem`'s, played by
the winch on :func:`winch_mesh`), which a larger initial barrier leaves. Measured on the
default problem at a_max = 50 m/s^2, N = 400, degree 5, the tension without ``- a``: from
a start that re-simulates to 78.14, mu_init 1e-3 ends at 78.013, 1e-4 at
78.462 (41 iterations; 1e-6 with bound_push 1e-9 too); with the exact tension, 1e-3 ends
at 80.2498 against 1e-4's 80.7438, and 1e-6 with ``warm_start_init_point`` takes 381
iterations against 131 for the same optimum. MUMPS's AMD ordering (``mumps_pivot_order``
0, against its automatic choice) factors the KKT matrix of these banded blocks faster:
measured on the same problem with the exact tension, the same optima, CPU 6.9 s (130
iterations) against 8.1 s (134) at 50 m/s^2 and 7.6 s against 8.8 s (156 each) at
5 m/s^2."""

CHECKPOINTS = 9
"""Points per interval where the exact tension is bounded (the collocation points alone
leave the swing's turning points between them: measured on the default problem at
a_max = 50 m/s^2, N = 400, the re-simulated tension went 0.036 m/s^2 below its bound)."""


def _assembly(rows: np.ndarray, cols: np.ndarray, shape: tuple[int, int]):
    """The sparsity of the matrix of ``shape`` whose entry (i, j) is the sum of the values
    given at ``(rows, cols) == (i, j)``, and the 0/1 matrix (its nonzeros by the values)
    that sums the values, in that order, into its nonzeros."""
    key = np.asarray(cols) * shape[0] + np.asarray(rows)  # column-major: CasADi's order
    unique, slot = np.unique(key, return_inverse=True)
    pattern = ca.Sparsity.triplet(shape[0], shape[1], (unique % shape[0]).tolist(),
                                  (unique // shape[0]).tolist())
    scatter = ca.DM(ca.Sparsity.triplet(unique.size, key.size, slot.tolist(),
                                        list(range(key.size))), 1.0)
    return pattern, scatter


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
    x : ndarray, shape (4, N + 1)
        The NLP's states theta (rad), omega (rad/s), r (m), u (m/s) at the nodes.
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
    min_tension_without_acceleration : float
        Smallest ``g cos theta + r omega^2`` there (the ideal model's form), m/s^2.
    exact_tension : bool
        The NLP bounded the exact tension (True) or the ideal model's form without ``- a``
        (False); the verification measures the bound in the same form.
    violations : dict of str to float
        Each declared constraint's violation on the re-simulation.
    max_violation : float
    verified : bool
        Converged, the gains agree to ``GAIN_TOLERANCE`` and no constraint is violated by
        more than ``CONSTRAINT_TOLERANCE`` (:func:`ocp.verify.judge`).
    solve_time_s : float
        Wall time of the NLP (building and IPOPT), s.
    verification : Verification
        The re-simulation and what it measures (its ``min_tension`` is the exact one).
    """

    max_acceleration: float
    t: np.ndarray
    u: np.ndarray
    a: np.ndarray
    x: np.ndarray
    gain: float
    resimulated_gain: float
    status: str
    success: bool
    iterations: int
    min_tension: float
    min_tension_without_acceleration: float
    exact_tension: bool
    violations: dict
    max_violation: float
    verified: bool
    solve_time_s: float
    verification: Verification

    @property
    def trajectory(self) -> Trajectory:
        """The DOP853 re-simulation."""
        return self.verification.trajectory

    @property
    def gain_error(self) -> float:
        """Relative gap between the NLP's and the re-simulated gain."""
        return abs(self.gain - self.resimulated_gain) / abs(self.resimulated_gain)

    def arcs_frame(self):
        """Columns start, duration, u, a: one row per interval, ``u(t) = u + a (t - start)``."""
        import pandas as pd

        return pd.DataFrame({"start": self.t[:-1], "duration": np.diff(self.t),
                             "u": self.u[:-1], "a": self.a})


def check_winch_problem(problem: Problem, max_acceleration: float) -> float:
    """a_max checked (finite, > 0), and the problem's parts this stage cannot solve
    refused, each in one line naming the key: an objective other than ``max_energy``."""
    a_max = check_positive("limits.max_acceleration", max_acceleration)
    if problem.objective.kind != "max_energy":
        raise InputError(f"objective.kind = {problem.objective.kind!r}: with a finite "
                         f"limits.max_acceleration only 'max_energy' is supported")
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
    """The collocation NLP: w = [x_0 (4), block_0, ..., block_{N-1}, p], block_k =
    [a_k, x_k,1..d (4d), x_{k+1} (4)] (the end state stored apart, with continuity rows),
    and under a stroke budget p (N + 1) >= |u| at the nodes (else empty). Each interval's
    variables ``[x_k, block_k]`` are contiguous in w.

    With Radau points the last collocation state could be the next node's (no end states
    stored apart): measured on the default problem, N = 400, it ends at the same optima
    with the exact tension, but with the tension without ``- a`` at 74.6318 against
    74.6915 at a_max = 5 m/s^2 and 77.8920 against 77.9715 at 10, so the end states stay.

    The stroke budget is ``sum_k h_k (p_k + p_{k+1}) / 2 <= stroke``: u is linear on each
    interval (r'' = a_k), so |u| is convex there and its trapezoid on the nodes is at least
    its integral; the cable travel of the solution is at most the budget (equal to the
    trapezoid except on the intervals where u changes sign)."""

    def __init__(self, problem: Problem, method: Collocation, a_max: float, mesh: np.ndarray,
                 exact_tension: bool = True, ipopt_extra: dict | None = None) -> None:
        self.problem, self.method, self.a_max = problem, method, a_max
        self.ipopt_extra = ipopt_extra
        self.exact_tension = exact_tension
        self.n, self.d = mesh.size - 1, method.degree
        self.block = 1 + NW * self.d + NW
        self.h = np.diff(mesh)
        self.budget = problem.limits.has_stroke_budget
        self.blocks_end = NW + self.n * self.block
        self.size = self.blocks_end + (self.n + 1 if self.budget else 0)
        self._build()

    def _interval(self) -> tuple[ca.Function, ca.Function, ca.Function]:
        """One interval's rows as SX functions of ``z = [x_k (4), block_k]`` (contiguous in
        w) and h: the rows (collocation residuals, continuity, and under a taut cable the
        tension at the CHECKPOINTS), their Jacobian in z, and the upper triangle of the
        Hessian of ``lam' rows`` in z."""
        pend, d = self.problem.pendulum, self.d
        tau, C, D = collocation_coefficients(d, self.method.scheme)
        f = winch_rhs(pend.g, damping=pend.damping, drag=pend.drag)
        z, h = ca.SX.sym("z", NW + self.block), ca.SX.sym("h")
        x0, a, xc = z[:NW], z[NW], z[NW + 1:NW + 1 + NW * d]
        points = ca.horzcat(x0, ca.reshape(xc, NW, d))
        rates = ca.horzcat(*[f(points[:, j + 1], a) for j in range(d)])
        rows = [ca.vec(points @ C - h * rates), z[NW + 1 + NW * d:] - points @ D]
        if self.problem.limits.taut:
            # the state polynomial at CHECKPOINTS per interval, both ends included (a node
            # is bounded with the acceleration of each of its two intervals)
            checked = points @ _basis(tau, CHECKPOINTS)
            r_ddot = a if self.exact_tension else 0.0  # the ideal form leaves r'' out
            rows.append(tension(checked[0, :], checked[1, :], checked[2, :], r_ddot,
                                g=pend.g).T)
        rows = ca.vertcat(*rows)
        lam = ca.SX.sym("lam", rows.numel())
        hessian = ca.triu(ca.hessian(ca.dot(lam, rows), z)[0])
        return (ca.Function("winch_rows", [z, h], [rows]),
                ca.Function("winch_rows_jacobian", [z, h], [ca.jacobian(rows, z)]),
                ca.Function("winch_rows_hessian", [z, h, lam], [hessian]))

    def _build(self) -> None:
        """The NLP, with its constraint Jacobian and Lagrangian Hessian assembled from the
        intervals' own SX derivatives (:meth:`_derivatives`)."""
        n, lim, pend = self.n, self.problem.limits, self.problem.pendulum
        functions = self._interval()
        w = ca.MX.sym("w", self.size)
        blocks = ca.reshape(w[NW:self.blocks_end], self.block, n)
        x_end = blocks[-NW:, :]  # each interval's end state, the next one's start
        z = ca.vertcat(ca.horzcat(w[:NW], x_end[:, :-1]), blocks)
        h = ca.DM(self.h).T
        per_interval = functions[0].size1_out(0)
        equal = np.zeros(NW * self.d + NW)  # collocation and continuity
        row_low = np.concatenate([equal, np.full(per_interval - equal.size,
                                                  lim.min_tension + TENSION_MARGIN)])
        row_high = np.concatenate([equal, np.full(per_interval - equal.size, np.inf)])
        rows, low, high = [ca.vec(functions[0].map(n)(z, h))], [np.tile(row_low, n)], \
            [np.tile(row_high, n)]
        if self.budget:
            self._stroke_rows(w, x_end, rows, low, high)
        final = x_end[:, -1]
        gain = angular_energy(final[0], final[1], final[2], pend.g) / pend.initial_energy
        g = ca.vertcat(*rows)
        derivatives = self._derivatives(w, z, h, g, functions, ca.vertcat(*rows[1:]))
        options = ipopt_options({**WINCH_IPOPT, **(self.ipopt_extra or {})})
        self.solver = ca.nlpsol("winch_ocp", "ipopt", {"x": w, "f": -gain, "g": g},
                                {**options, **derivatives})
        self.gain = ca.Function("gain", [w], [gain])
        self.lbg, self.ubg = np.concatenate(low), np.concatenate(high)

    def _derivatives(self, w, z, h, g, functions, linear) -> dict:
        """nlpsol's ``jac_g`` and ``hess_lag``: each interval's Jacobian and Hessian
        blocks (SX, exact) mapped over the intervals and scattered into the NLP's sparse
        matrices, so that IPOPT's derivatives cost about what the rows cost (CasADi's own
        MX derivatives of the mapped rows seed every interval with the block's full width:
        measured on the default problem at a_max = 10 m/s^2, N = 400, degree 5, they were
        half of the solve's time). The stroke budget's rows (``linear``, after the
        intervals') are linear: their Jacobian is a constant and they add nothing to the
        Hessian."""
        p = ca.MX.sym("p", 0)
        lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", g.numel())
        jacobian = self._jacobian(w, z, h, functions[1], linear)
        hessian = self._hessian(w, z, h, functions[2], lam_f, lam_g)
        return {"jac_g": ca.Function("nlp_jac_g", [w, p], [g, jacobian], ["x", "p"],
                                     ["g", "jac_g_x"]),
                "hess_lag": ca.Function("nlp_hess_l", [w, p, lam_f, lam_g], [hessian],
                                        ["x", "p", "lam_f", "lam_g"], ["hess_gamma_x_x"])}

    def _copies(self, sparsity: ca.Sparsity, row_step: int) -> tuple[np.ndarray, np.ndarray]:
        """Rows and columns of one interval's block in the NLP, for each interval (its
        variables start ``block`` further on, its rows ``row_step``)."""
        rows, cols = (np.asarray(v) for v in sparsity.get_triplet())
        steps = np.arange(self.n)[:, None]
        return (rows + row_step * steps).ravel(), (cols + self.block * steps).ravel()

    def _jacobian(self, w, z, h, block_jacobian: ca.Function, linear) -> ca.MX:
        per_interval = block_jacobian.size1_out(0)
        rows, cols = self._copies(block_jacobian.sparsity_out(0), per_interval)
        pattern, scatter = _assembly(rows, cols, (per_interval * self.n, self.size))
        values = block_jacobian.map(self.n)(z, h).nz[:]
        jacobian = ca.MX(pattern, ca.mtimes(scatter, values))
        if linear.numel() == 0:
            return jacobian
        constant = ca.Function("stroke_jacobian", [w], [ca.jacobian(linear, w)])
        return ca.vertcat(jacobian, constant(np.zeros(self.size)))

    def _hessian(self, w, z, h, block_hessian: ca.Function, lam_f, lam_g) -> ca.MX:
        """The upper triangle: the intervals' blocks (summed where two share a node) and the
        objective's on the final state."""
        per_interval = block_hessian.size1_in(2)
        rows, cols = self._copies(block_hessian.sparsity_out(0), self.block)
        objective, last = self._objective_hessian(), self.blocks_end - NW
        f_rows, f_cols = (np.asarray(v) + last
                          for v in objective.sparsity_out(0).get_triplet())
        pattern, scatter = _assembly(np.concatenate([rows, f_rows]),
                                     np.concatenate([cols, f_cols]), (self.size, self.size))
        multipliers = ca.reshape(lam_g[:per_interval * self.n], per_interval, self.n)
        values = ca.vertcat(block_hessian.map(self.n)(z, h, multipliers).nz[:],
                            objective(w[last:self.blocks_end], lam_f).nz[:])
        return ca.MX(pattern, ca.mtimes(scatter, values))

    def _objective_hessian(self) -> ca.Function:
        """The upper triangle of the Hessian of ``lam_f * (-gain)`` in the final state."""
        pend = self.problem.pendulum
        final, lam_f = ca.SX.sym("final", NW), ca.SX.sym("lam_f")
        gain = angular_energy(final[0], final[1], final[2], pend.g) / pend.initial_energy
        hessian = ca.triu(ca.hessian(-lam_f * gain, final)[0])
        return ca.Function("objective_hessian", [final, lam_f], [hessian])

    def _stroke_rows(self, w, x_end, rows, low, high) -> None:
        """p_k -+ u_k >= 0 at the nodes, and the trapezoid of p within the budget (its row
        in units of the budget)."""
        p, speed = w[self.blocks_end:], ca.vertcat(w[3], x_end[3, :].T)
        rows += [p - speed, p + speed]
        low += [np.zeros(self.n + 1)] * 2
        high += [np.full(self.n + 1, np.inf)] * 2
        stroke = self.problem.limits.stroke
        rows.append(ca.dot(ca.DM(self.h), p[:-1] + p[1:]) / (2.0 * max(stroke, 1e-12)))
        low.append([-np.inf])
        high.append([1.0 if stroke > 0 else 0.0])

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Variable bounds: x_0 fixed (u(0) = 0), |a| <= a_max, the state bounds at every
        stored state and the final length's bounds."""
        dec, n, d = declare(self.problem), self.n, self.d
        lower, upper = np.full(self.size, -np.inf), np.full(self.size, np.inf)
        lower[:NW] = upper[:NW] = [*self.problem.pendulum.initial_state, 0.0]
        start = NW + np.arange(n) * self.block
        lower[start], upper[start] = -self.a_max, self.a_max
        stored = [start[:, None] + 1 + NW * np.arange(d)[None, :], start[:, None] + 1 + NW * d]
        for row, name in enumerate(("theta", None, "r", "u")):
            if name is None:
                continue
            low, high = dec.bound(name)
            if name == "r":
                low, high = low + self._length_dip(), high - self._length_dip()
            for index in stored:
                lower[index + row], upper[index + row] = low, high
        for con in dec.of_kind(FINAL):
            if con.variable == "r":
                index = self.blocks_end - NW + 2
                lower[index] = max(lower[index], con.low)
                upper[index] = min(upper[index], con.high)
        if self.budget:
            lim = self.problem.limits
            lower[self.blocks_end:] = 0.0
            upper[self.blocks_end:] = max(lim.pull_speed, lim.let_speed)
        return lower, upper

    def _length_dip(self) -> float:
        """How far r may pass a bound between two of an interval's stored states, m.

        u' = a is constant on an interval and r' = u, so the collocation polynomial of r
        (degree >= 2, exact for these) is a parabola of curvature ``|a| <= a_max``: between
        two stored states ``delta`` s apart it lies at most ``a_max delta^2 / 8`` past the
        nearer of them, so that the length bounds, raised by this much at the stored
        states, hold between them too."""
        tau = collocation_coefficients(self.d, self.method.scheme)[0]
        gap = float(np.max(np.diff(np.append(tau, 1.0))))
        return self.a_max * (gap * float(np.max(self.h))) ** 2 / 8.0

    def pack(self, x: np.ndarray, a: np.ndarray, h: np.ndarray, substeps: int = 4) -> np.ndarray:
        """w from node states (4, N + 1), accelerations and interval lengths (N,), the
        collocation states by RK4."""
        fractions = collocation_coefficients(self.d, self.method.scheme)[0][1:]
        pend, parts = self.problem.pendulum, [x[:, 0]]
        for k in range(self.n):
            xc = [_rk4(x[:, k], a[k], f * h[k], pend, max(1, round(f * substeps)))
                  for f in fractions]
            parts += [[a[k]], *xc, x[:, k + 1]]
        if self.budget:
            parts.append(np.abs(x[3]))
        return np.concatenate([np.ravel(p) for p in parts])

    def unpack(self, w: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Node states (4, N + 1), accelerations (N,) and interval lengths (N,)."""
        w = np.asarray(w).ravel()
        blocks = w[NW:self.blocks_end].reshape(self.n, self.block).T
        x = np.hstack([w[:NW, None], blocks[-NW:, :]])
        return x, blocks[0, :], self.h.copy()


def solve_winch(problem: Problem, max_acceleration: float, method: Collocation | None = None,
                start: tuple[np.ndarray, np.ndarray] | None = None,
                exact_tension: bool = True, ipopt_extra: dict | None = None) -> WinchResult:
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
        optimum's); default: at rest. Its jumps place nodes on the mesh
        (:func:`winch_mesh`).
    exact_tension : bool
        Bound the exact tension ``g cos theta + r omega^2 - a`` (the rig's; default) or,
        False, the ideal model's form without ``- a`` (for comparison with the ideal
        optimum, whose bound leaves the impulses of r'' out).
    ipopt_extra : dict, optional
        IPOPT options merged over :data:`ocp.collocation.IPOPT_DEFAULTS`.
    """
    a_max = check_winch_problem(problem, max_acceleration)
    method = method or Collocation()
    started = time.perf_counter()
    mesh = winch_mesh(problem, method.intervals, a_max, start)
    target = np.zeros(mesh.size - 1) if start is None else speed_before(*start, mesh[1:])
    x, a = winch_guess(problem, mesh, target, a_max)
    nlp = _WinchNLP(problem, method, a_max, mesh, exact_tension, ipopt_extra)
    return _solve_nlp(nlp, x, a, np.diff(mesh), started)


def speed_before(t: np.ndarray, u: np.ndarray, times: np.ndarray) -> np.ndarray:
    """The step function ``u[k]`` on ``[t[k], t[k+1])`` just before each of ``times``, m/s:
    what the winch's start aims at by the end of each interval, so that an interval that
    holds a ramp of the mesh (:func:`winch_mesh`) is guessed as that ramp."""
    t, u = np.asarray(t, float), np.asarray(u, float)[: len(t) - 1]
    return u[np.clip(np.searchsorted(t, times, side="left") - 1, 0, u.size - 1)]


RAMP_JUMP = 0.1
"""Jumps of the start's speed of at least this fraction of ``pull_speed + let_speed`` get
the nodes of their ramp on the mesh (:func:`winch_mesh`); the smaller steps of an interior
arc do not."""


def winch_mesh(problem: Problem, intervals: int, a_max: float,
               start: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
    """Nodes of the winch's NLP, s: ``intervals`` equal intervals and, for each jump of the
    start's speed whose ramp ``|du| / a_max`` is shorter than one of them, the two ends of
    that ramp centred on the jump, and the end of the ramp from rest to the start's first
    speed (the uniform nodes closer than a quarter interval to one of these are dropped, so
    that no interval is a sliver).

    Why: the optimum switches between bang arcs at times of its own, and a uniform mesh
    puts each switch on its nearest node; and an open-loop pumping schedule is sensitive to
    the swing's phase, which a first interval of constant r'' from rest (0.15 s to reach
    -0.4 m/s) shifts. Measured on the default problem at a_max = 50 m/s^2, N = 400, with
    the tension without ``- a``: 77.06 on the uniform mesh against the ideal optimum's
    78.64; with the jumps' ramps but not the first one, 77.94.
    """
    duration = problem.horizon.duration
    mesh = np.linspace(0.0, duration, intervals + 1)
    if start is None:
        return mesh
    t, u = np.asarray(start[0], float), np.asarray(start[1], float)[: len(start[0]) - 1]
    lim, h = problem.limits, duration / intervals
    du = np.diff(u)
    big = np.flatnonzero(np.abs(du) >= RAMP_JUMP * (lim.pull_speed + lim.let_speed))
    ramp = np.abs(du[big]) / a_max
    keep = ramp < h
    first = abs(u[0]) / a_max  # the winch starts at rest: its ramp to the start's speed
    ends = np.concatenate([t[big + 1][keep] - ramp[keep] / 2, t[big + 1][keep] + ramp[keep] / 2,
                           [first] if 0 < first < h else []])
    ends = ends[(ends > 0.0) & (ends < duration - 0.25 * h)]
    if ends.size == 0:
        return mesh
    gap = np.min(np.abs(mesh[:, None] - ends[None, :]), axis=1)
    uniform = mesh[(gap >= 0.25 * h) | (mesh == 0.0) | (mesh == duration)]
    return np.unique(np.concatenate([uniform, ends]))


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
                        solve_time_s=time.perf_counter() - started, x=x,
                        exact_tension=nlp.exact_tension)


def verify_winch(problem: Problem, a_max: float, t_mesh: np.ndarray, u: np.ndarray,
                 a: np.ndarray, *, gain: float, status: str, success: bool, iterations: int,
                 solve_time_s: float, x: np.ndarray | None = None,
                 exact_tension: bool = True) -> WinchResult:
    """Re-simulate the winch's control (``u`` at the nodes, ``a`` per interval) by DOP853,
    measure the tension (in the form the NLP bounded) and every declared constraint on it,
    and judge the NLP's gain against the re-simulation's (:func:`ocp.verify.judge`)."""
    check = winch_verification(problem, a_max, t_mesh, u[:-1], a, exact_tension)
    verdict = judge(success and check.trajectory.success, status, gain, check.gain,
                    check.violations)
    traj = check.trajectory
    without = np.concatenate([tension(traj.theta, traj.omega, traj.r, g=problem.pendulum.g),
                              tension(*traj.x_turn, g=problem.pendulum.g)])
    return WinchResult(
        a_max, t_mesh, np.asarray(u, float), np.asarray(a, float),
        np.full((NW, t_mesh.size), np.nan) if x is None else x, gain, check.gain, status,
        success, iterations, min_tension=check.min_tension,
        min_tension_without_acceleration=float(np.min(without)), exact_tension=exact_tension,
        violations=check.violations, max_violation=check.max_violation,
        verified=verdict.success and traj.success,
        solve_time_s=solve_time_s, verification=check)


def winch_verification(problem: Problem, a_max: float, t_mesh: np.ndarray, u: np.ndarray,
                       a: np.ndarray, exact_tension: bool = True) -> Verification:
    """What the winch's control achieves, re-simulated by DOP853.

    Parameters
    ----------
    problem : Problem
    a_max : float
        The winch's greatest acceleration, m/s^2 (the control's ``|a|`` is checked
        against it).
    t_mesh : ndarray, shape (N + 1,)
        Nodes, s.
    u, a : ndarray, shape (N,)
        The cable speed at each interval's start (m/s) and its acceleration there (m/s^2).
    exact_tension : bool
        Measure the tension bound in its exact form ``g cos theta + r omega^2 - a``
        (True) or without ``- a`` (False); ``min_tension`` is the exact one either way.

    Returns
    -------
    Verification
        The violations include ``acceleration`` (``|a|`` over a_max) and ``speed_jump``
        (how far u is from continuous between intervals and from rest at t = 0, m/s).
    """
    pend = problem.pendulum
    u, a = np.asarray(u, float), np.asarray(a, float)
    traj = simulate_piecewise_constant(t_mesh, u, pend.initial_state, g=pend.g,
                                       rtol=1e-11, samples_per_interval=4, acceleration=a,
                                       damping=pend.damping, drag=pend.drag)
    which = np.clip(np.searchsorted(t_mesh, traj.t, side="right") - 1, 0, a.size - 1)
    before = np.clip(np.searchsorted(t_mesh, traj.t, side="left") - 1, 0, a.size - 1)
    r_ddot = np.maximum(a[which], a[before])  # at a node, the worse of its two arcs
    turn = np.clip(np.searchsorted(t_mesh, traj.t_turn, side="right") - 1, 0, a.size - 1)
    states = [np.concatenate([traj.theta, traj.x_turn[0]]),
              np.concatenate([traj.omega, traj.x_turn[1]]),
              np.concatenate([traj.r, traj.x_turn[2]])]
    exact = tension(*states, np.concatenate([r_ddot, a[turn]]), g=pend.g)
    bounded = exact if exact_tension else tension(*states, g=pend.g)
    violations, travel = {}, winch_travel(t_mesh, u, a)
    for con in declare(problem).constraints:
        if con.name == "tension":
            value = bounded
        elif con.where == INTEGRAL:  # the stroke budget, on the exact cable travel
            value = travel
        elif con.where == PATH:
            value = con.value(traj.theta, traj.omega, traj.r, traj.u)
        elif con.where == FINAL:
            value = con.value(traj.theta[-1], traj.omega[-1], traj.r[-1], traj.u[-1])
        else:
            continue
        violations[con.name] = con.violation(value)
    violations["acceleration"] = max(0.0, float(np.max(np.abs(a))) - a_max)
    ends = u + a * np.diff(t_mesh)
    violations["speed_jump"] = float(np.max(np.abs(ends[:-1] - u[1:]), initial=abs(u[0])))
    pull_phase, let_phase, ratio = forcing_statistics(traj)
    energy = angular_energy(traj.theta, traj.omega, traj.r, pend.g)
    return Verification(
        traj, energy_gain(problem, traj), violations, float(max(violations.values())),
        travel, pull_phase, let_phase, ratio,
        max_amplitude=largest_amplitude(traj, pend.g),
        over_the_top=bool(np.any(energy > 2 * pend.g * traj.r)),
        min_tension=float(np.min(exact)), max_abs_theta=float(np.max(np.abs(states[0]))))


def winch_travel(t_mesh: np.ndarray, u: np.ndarray, a: np.ndarray) -> float:
    """``∫|u| dt``, m, exactly, for ``u(t) = u_k + a_k (t - t_k)`` on each interval."""
    h = np.diff(t_mesh)
    end = u + a * h
    same = u * end >= 0
    crossing = (u**2 + end**2) / (2 * np.where(same, 1.0, np.abs(a)))
    return float(np.sum(np.where(same, 0.5 * h * np.abs(u + end), crossing)))


def start_problem(problem: Problem) -> Problem:
    """The ideal winch's problem whose optimum :func:`winch_optimum` starts from: the same
    problem with ``max_acceleration`` inf and, for a taut cable, ``min_tension`` raised by
    :data:`TENSION_MARGIN`, the bound the winch's NLP keeps (so that the start's switch
    times, which :func:`winch_mesh` makes nodes, are optimal for that bound; the plain
    bound when the initial state's tension is within the margin of it)."""
    lim = problem.limits
    ideal = replace(lim, max_acceleration=math.inf)
    if lim.taut:
        try:
            return replace(problem, limits=replace(ideal, min_tension=lim.min_tension
                                                   + TENSION_MARGIN))
        except InputError:  # the initial state's tension is within the margin
            pass
    return replace(problem, limits=ideal)


CERTIFICATE_NOTE = ("no certificate with a finite limits.max_acceleration for the mesh "
                    "stage's answer: the sign rule a = a_max sign(lambda_u) is checked on the "
                    "switching-time stage's arcs (ocp.winch_certificate) only")
"""Why a winch optimum that is the mesh stage's carries no certificate (summary.json)."""


def winch_optimum(problem: Problem, method: Collocation, ideal: OCPResult,
                  ipopt_extra: dict | None = None, switching: bool = True) -> OCPResult:
    """The optimum with the winch of ``problem.limits.max_acceleration``, as an OCPResult.

    The mesh stage (:func:`solve_winch`, the exact tension) starts from ``ideal``, the
    optimum of the same problem with an ideal winch, played by the rate-limited winch;
    the switching-time stage (:func:`ocp.winch_arcs.solve_winch_switching`) then solves
    for its arcs' durations, and its answer is kept when it verifies and its re-simulated
    gain is at least the mesh stage's; the kept answer is certified by the sign rule of
    a (:func:`ocp.winch_certificate.certify_winch`) when it is the switching-time stage's.

    Parameters
    ----------
    problem : Problem
        ``limits.max_acceleration`` finite.
    method : Collocation
        The mesh (N equal intervals, scheme, degree; the degree raised to at least
        :data:`WINCH_DEGREE`).
    ideal : OCPResult
        The optimum of :func:`start_problem`: the start; its search and time are part of
        this one's.
    ipopt_extra : dict, optional
        IPOPT options of the winch's NLPs.
    switching : bool
        Run the switching-time stage (False: the mesh stage's answer, no certificate).

    Returns
    -------
    OCPResult
        ``u`` is the speed at each node (continuous), ``acceleration`` r'' per interval;
        one arc per interval; ``verification.min_tension`` the exact tension on the dense
        re-simulation; ``success`` only if IPOPT converged and the re-simulation verifies
        the gain and every bound.
    """
    method = replace(method, degree=max(method.degree, WINCH_DEGREE))
    mesh = solve_winch(problem, problem.limits.max_acceleration, method,
                       start=(ideal.t, ideal.u), ipopt_extra=ipopt_extra)
    strategy = (f"winch of {problem.limits.max_acceleration:g} m/s^2: mesh stage on "
                f"(theta, omega, r, u) with r'' the control, {mesh.a.size} intervals "
                f"({method.intervals} equal ones and the ideal jumps' ramps), degree "
                f"{method.degree}, from the ideal winch's optimum ({ideal.resimulated_gain:.6g}, "
                f"tension >= {ideal.problem.limits.min_tension:g}) "
                f"played by the rate-limited winch")
    runs = [Run(label="winch", stage="mesh", intervals=method.intervals, gain=mesh.gain,
                status=mesh.status, success=mesh.success, iterations=mesh.iterations,
                objective_value=mesh.gain)]
    times = {"ideal": ideal.solve_time_s, "winch": mesh.solve_time_s}
    stage, certificate, note = mesh, None, CERTIFICATE_NOTE
    if switching:
        from ocp.winch_arcs import solve_winch_switching
        from ocp.winch_certificate import certify_winch

        arcs = solve_winch_switching(problem, problem.limits.max_acceleration, mesh.t, mesh.a,
                                     mesh.x, ipopt_extra)
        if arcs is not None:
            found = arcs.result
            times["winch switching"] = found.solve_time_s
            runs.append(Run(label="winch switching times", stage="arcs",
                            intervals=found.a.size, gain=found.gain, status=found.status,
                            success=found.success, iterations=found.iterations,
                            objective_value=found.gain))
            if found.verified and found.resimulated_gain >= mesh.resimulated_gain:
                stage = found
                m = arcs.multipliers
                certificate = certify_winch(problem, found.t, found.u, found.a, m["final"],
                                            m["times"], m["jumps"], m["rows"])
                strategy += f"; then its {found.a.size} arcs' switching times"
            else:
                note = (f"{CERTIFICATE_NOTE}; the switching-time stage's answer was not kept "
                        f"(verified {found.verified}, re-simulated gain "
                        f"{found.resimulated_gain:.8g} against the mesh stage's "
                        f"{mesh.resimulated_gain:.8g})")
    return _winch_result(problem, method, ideal, stage, strategy, runs, times, certificate,
                         note, mesh.resimulated_gain)


def _winch_result(problem, method, ideal, stage: WinchResult, strategy: str, runs, times,
                  certificate, note: str, mesh_gain: float) -> OCPResult:
    """The kept stage's answer as an OCPResult (one arc per interval)."""
    verdict = judge(stage.success and stage.trajectory.success, stage.status, stage.gain,
                    stage.resimulated_gain, stage.violations)
    x = stage.x
    return OCPResult(
        success=verdict.success, status=stage.status, message=verdict.message(strategy),
        problem=problem, method=method, t=stage.t, theta=x[0], omega=x[1], r=x[2],
        u=stage.u[:-1], gain=stage.gain, resimulated_gain=stage.resimulated_gain,
        verified=verdict.verified, solve_time_s=sum(times.values()),
        iterations=ideal.iterations + sum(run.iterations for run in runs), strategy=strategy,
        starts=(*ideal.starts, *runs),
        arcs=tuple(Arc(float(t0), float(t1 - t0), float(u0), float(a0)) for t0, t1, u0, a0
                   in zip(stage.t[:-1], stage.t[1:], stage.u[:-1], stage.a, strict=True)),
        gain_mesh=mesh_gain, landscape=ideal.landscape, stage_times=times,
        verification=stage.verification, objective_value=stage.gain,
        acceleration=stage.a, certificate=certificate,
        certificate_note=note if certificate is None else "")
