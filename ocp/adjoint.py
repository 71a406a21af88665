"""The costates of a control held fixed, propagated backwards along DOP853.

The certificate's second estimate of the costates (:func:`ocp.certificate.certify` with
``second_opinion``). Along a piecewise-constant control the costates obey
``lambda' = -(df/dx)^T lambda`` between the constraints' touches, so that over each
interval ``lambda(t_k) = Phi_k^T lambda(t_{k+1})``, ``Phi_k`` the state-transition matrix
``dx(t_{k+1}) / dx(t_k)`` of the exact dynamics; where a constraint pushes on the state
(an active length or angle bound, the tension, a turning point's omega = 0) lambda jumps
by that constraint's multiplier times its gradient. Here ``Phi_k`` comes from DOP853 on
the variational equations (``Phi' = (df/dx) Phi``, the swing's Jacobian written out), the
value at T and the jumps from the NLP (its costate at T and its constraints' multipliers):
what is independent of the NLP is the propagation, which is the ill-conditioned part. A
swing damped to a small E(T) contracts one direction of the swing by hundreds over the
horizon, so its costates grow by as much backwards from T, and an error anywhere in the
NLP's stationarity (its dual tolerance) grows with them; the exact propagation does not
carry that error.

Measured on the default pendulum damped (``study/examples/damping.toml``), with lambda(T) =
-dE/dx / E(0) at DOP853's final state and no jumps (the control's own gradient), the interval
mean of the propagated sigma against DOP853 central differences of E(T)/E(0) in that
interval's speed (rtol 1e-13, step 1e-8 m/s):

- on the reported arcs of the optimum (``python -m benchmarks.bench_damping --skip-others``):
  2.6702e-1 against 2.6691e-1 at t = 1.97 s, 9.1163e-2 against 9.0534e-2 at 22.27 s,
  3.8587e-3 against 3.8619e-3 at 29.87 s, 3.32e-6 against 4.11e-6 at 44.88 s, where an
  interval spans a third of a swing at the 1-m cable and the two-point mean of sigma is a
  poor quadrature;
- on the solution E(T)/E(0) = 8.0999e-6 of the damping polish with the objective unscaled
  (the code of f88fc34): -1.8322e-3 against -1.833e-3 at 2.168 s, -6.288e-4 against
  -6.262e-4 at 22.30 s, -4.12e-5 against -4.02e-5 at 29.96 s, while the NLP's multipliers
  give -2.4e-6, +1.1e-6 and +2.7e-6 there, and the fixed-control collocation adjoint on its
  RK4 trajectory (:func:`ocp.certificate.certify_control`) -7.9e-2 at t = 0 (-1.92e-3
  here), its RK4 E(T) being the swing's rounding error amplified by the contraction;
  rtol 1e-10 instead of 1e-12 moves the propagated sigma by at most 5.6e-6 (0.3 %).

Which final state the gradient is taken at matters as much: at 8.6694e-6 the NLP's
(theta, omega)(T) differs from DOP853's by 6e-8 rad (1.6e-4 of the final swing), and
propagated from the NLP's lambda(T) sigma(0) is -3.8e-6, from DOP853's -1.9e-3.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
from scipy.integrate import solve_ivp

from models.dynamics import rhs_scalar
from ocp.collocation import Transcription
from ocp.declaration import PATH, Declaration
from ocp.layout import NX, STATE_NAMES
from ocp.result import Run

__all__ = ["swing_jacobian", "transition_matrices", "propagated_costates", "constraint_jumps",
           "terminal_costate", "ADJOINT_RTOL"]

ADJOINT_RTOL = 1e-11
"""DOP853's relative tolerance on the variational equations (the verification's)."""


def swing_jacobian(x: np.ndarray, u: float, g: float, damping: float = 0.0,
                   drag: float = 0.0) -> np.ndarray:
    """``df/dx`` of the swing ``f = (omega, (-2 u omega - g sin theta)/r - b omega - k r omega
    |omega|, u)`` at ``x = (theta, omega, r)`` (rad, rad/s, m) and cable speed u (m/s),
    shape (3, 3), rows the rates of (theta, omega, r)."""
    theta, omega, r = x
    jac = np.zeros((NX, NX))
    jac[0, 1] = 1.0
    jac[1, 0] = -g * np.cos(theta) / r
    jac[1, 1] = -2.0 * u / r - damping - 2.0 * drag * r * abs(omega)
    jac[1, 2] = (2.0 * u * omega + g * np.sin(theta)) / r**2 - drag * omega * abs(omega)
    return jac


def _variational(u: float, g: float, damping: float, drag: float):
    """The swing with its state-transition matrix, ``y = (x, vec Phi)`` (column-major)."""
    def rhs(_, y):
        phi = y[NX:].reshape(NX, NX, order="F")
        return np.concatenate([rhs_scalar(y[:NX], u, g, False, damping, drag),
                               (swing_jacobian(y[:NX], u, g, damping, drag) @ phi)
                               .ravel(order="F")])
    return rhs


def transition_matrices(declaration: Declaration, t: np.ndarray, u: np.ndarray,
                        rtol: float = ADJOINT_RTOL) -> tuple[np.ndarray, np.ndarray]:
    """DOP853's state-transition matrices ``Phi_k = dx(t_{k+1}) / dx(t_k)`` of the control
    ``u[k]`` (m/s) held on ``[t[k], t[k+1])`` (s) from the declaration's initial state, shape
    (M, 3, 3) (the identity on an interval of zero length), and the state at T, shape (3,).
    ``rtol`` is DOP853's relative tolerance, the absolute one 1e-3 of it."""
    t, u = np.asarray(t, float), np.asarray(u, float)
    dec = declaration
    transitions, y = np.tile(np.eye(NX), (u.size, 1, 1)), np.asarray(dec.initial_state, float)
    for k in np.flatnonzero(np.diff(t) > 0):
        sol = solve_ivp(_variational(u[k], dec.g, dec.damping, dec.drag), (t[k], t[k + 1]),
                        np.concatenate([y, np.eye(NX).ravel(order="F")]), method="DOP853",
                        rtol=rtol, atol=1e-3 * rtol)
        y = sol.y[:NX, -1]
        transitions[k] = sol.y[NX:, -1].reshape(NX, NX, order="F")
    return transitions, y


def propagated_costates(transitions: np.ndarray, terminal: np.ndarray,
                        jumps: np.ndarray | None = None) -> np.ndarray:
    """Costates at the nodes t_0..t_M from ``lambda(T) = terminal`` backwards:
    ``lambda(t_k) = Phi_k^T lambda(t_{k+1}) + jumps[:, k]``.

    Parameters
    ----------
    transitions : ndarray, shape (M, 3, 3)
        The intervals' state-transition matrices (:func:`transition_matrices`).
    terminal : ndarray, shape (3,)
        lambda(T), in the objective's unit per rad, per rad/s, per m.
    jumps : ndarray, shape (3, M + 1), optional
        lambda's jump at each node, added after the propagation to it (the last one
        ignored: ``terminal`` has it); default none.

    Returns
    -------
    ndarray, shape (3, M + 1)
    """
    m = len(transitions)
    jumps = np.zeros((NX, m + 1)) if jumps is None else np.asarray(jumps, float)
    lam = np.zeros((NX, m + 1))
    lam[:, -1] = terminal
    for k in range(m - 1, -1, -1):
        lam[:, k] = transitions[k].T @ lam[:, k + 1] + jumps[:, k]
    return lam


def constraint_jumps(transcription: Transcription, run: Run) -> np.ndarray:
    """The jumps of lambda at the nodes t_0..t_M that the NLP's constraints put there, shape
    (3, M + 1), in the costates' units (:meth:`ocp.collocation.Transcription.costates`):
    minus each multiplier times its constraint's gradient in the state, over the objective
    scale -- the bounds on the states (length, angle), the general path constraints
    (tension) and the turning points' omega = 0. A multiplier at a collocation point is
    put at its interval's end (t_{k+1}): the intervals touching an active constraint are
    not checked (:func:`ocp.certificate.certify`), the earlier ones see the jump whole.
    The last node's are left out (lambda(T) is the NLP's own, with them)."""
    tr, dec = transcription, transcription.declaration
    n, d = tr.layout.intervals, tr.method.degree
    bounds = tr.layout.unpack(np.zeros(tr.layout.size) if run.bound_multipliers is None
                              else run.bound_multipliers)
    jumps = -bounds["x"].copy()
    jumps[:, 1:] -= bounds["xc"].sum(axis=1)
    values = tr.unpack(run.w)
    points = values["xc"].transpose(0, 2, 1).reshape(NX, n * d)  # interval by interval
    speeds = np.repeat(values["u"], d)
    if tr.method.scheme != "radau":  # the end states are path points too
        points = np.hstack([points, values["x"][:, 1:]])
        speeds = np.concatenate([speeds, values["u"]])
    owner = np.concatenate([np.repeat(np.arange(1, n + 1), d),
                            np.arange(1, n + 1)])[:speeds.size]  # the node each point goes to
    for con in dec.of_kind(PATH):
        if con.variable is not None or con.name not in run.multipliers:
            continue
        gradient = np.asarray(_state_gradient(con).map(speeds.size)(points, speeds[None, :]))
        push = gradient * np.asarray(run.multipliers[con.name]).ravel() / con.scale
        for row in range(NX):
            jumps[row] -= np.bincount(owner, push[row], minlength=n + 1)
    if "turning point" in run.multipliers:
        omega = STATE_NAMES.index("omega")
        jumps[omega, list(tr.grid.turning_nodes)] -= run.multipliers["turning point"]
    jumps[:, [0, -1]] = 0.0
    return jumps / dec.objective_scale


def terminal_costate(transcription: Transcription, run: Run,
                     final_state: np.ndarray | None = None) -> np.ndarray:
    """lambda(T), shape (3,), from the NLP's stationarity in the final state without its
    continuity row: minus the gradient of the objective, of the final constraints (the
    final-length bound, a target) times their multipliers and of the final state's bounds
    times theirs, over the objective scale; the gradients at ``final_state`` (theta, omega,
    r at T: e.g. DOP853's, see the module docstring) instead of the NLP's own. The
    costates' units (:meth:`ocp.collocation.Transcription.costates`); a run without
    multipliers gets the objective's gradient alone."""
    tr = transcription
    solver = tr.solver
    final = [tr.layout.final_index(name) for name in STATE_NAMES]
    w = np.array(run.w, float)
    if final_state is not None:
        w[final] = final_state
    lam_g = np.zeros(tr.bounds["lbg"].size)
    for name, rows in tr.rows.items():
        if name != "continuity" and name in run.multipliers:
            lam_g[rows] = np.asarray(run.multipliers[name]).ravel()
    jac = solver.get_function("nlp_jac_g")(w, [])[1]
    pushed = np.asarray(ca.mtimes(jac.T, ca.DM(lam_g))).ravel()[final]
    grad = np.asarray(solver.get_function("nlp_grad_f")(w, [])[1]).ravel()[final]
    bound = np.zeros(NX) if run.bound_multipliers is None else run.bound_multipliers[final]
    return -(grad + pushed + bound) / tr.declaration.objective_scale


def _state_gradient(constraint) -> ca.Function:
    """``d value / d(theta, omega, r)`` of a path constraint, mapped over points (3, P) and
    speeds (P,)."""
    x, u = ca.SX.sym("x", NX), ca.SX.sym("u")
    value = constraint.value(x[0], x[1], x[2], u)
    return ca.Function("gradient", [x, u], [ca.gradient(value, x)])
