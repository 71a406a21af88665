"""A first-order certificate of an optimum: Pontryagin's sign rule for the cable speed.

With costates ``lambda = (lambda_theta, lambda_omega, lambda_r)`` the Hamiltonian is
``H = lambda . f(x, u)`` and, since u enters the dynamics affinely, the switching function
is ``sigma = dH/du = lambda_r - 2 omega lambda_omega / r``. At a maximum of E(T)/E(0)
(``lambda(T) = dE/dx / E(0)``, plus the multiplier of an active final-length bound), u
maximises ``sigma u - mu |u|`` on every arc with no active path constraint, ``mu >= 0``
being the multiplier of the stroke budget (0 without one):

- ``u = +let_speed`` where ``sigma > mu``,
- ``u = 0`` where ``|sigma| < mu``,
- ``u = -pull_speed`` where ``sigma < -mu``,

and sigma crosses the thresholds at the switches.

On a rig with damping b and drag k (docs/MODEL.md §1.1) sigma is the same (neither loss
contains u) and the costate equations gain the loss terms' derivatives; the costates here
are the NLP's multipliers of the damped collocation equations, so they carry them. With a
winch of finite acceleration (:mod:`ocp.winch`) the rule does not apply: the control is
a = r'', and its switching function is ``dH/da = lambda_u`` less the multiplier of the
exact tension bound where that is active.

The other objectives (:class:`ocp.problem.Objective`) keep this maximum rule with their own
terminal costate (docs/MODEL.md §3.6): under ``min_energy`` ``lambda(T) = -dE/dx / E(0)``,
the sign of sigma reversed, so that the rule lets the cable out near the bottom and pulls
it in near the extremes; under ``min_stroke`` the cost ``∫|u| dt`` takes the budget's place, with
weight 1 (``mu = 1``: coasting where ``|sigma| < 1``) and ``lambda(T)`` the multiplier of
the target gain. The NLP's multipliers carry the sign (:meth:`ocp.collocation.
Transcription.costates`), so the check itself is the same for every objective.

The costates are estimated from the NLP's multipliers (:meth:`ocp.collocation.
Transcription.costates`) of the switching-time stage, at every sub-mesh node. For any
other control (to show the check fails on one that is not optimal), they solve the same
collocation adjoint equations with the control held fixed (:func:`adjoint_costates`).

Where the rule fails on the NLP's costates, and always under ``min_energy``, :func:`certify`
can ask for a second, independent estimate (``second_opinion``): under ``min_energy`` the
costates of the solution's control held fixed on its DOP853 trajectory (:mod:`ocp.adjoint`:
DOP853's state-transition matrices, lambda(T) from the gradients at DOP853's final state,
the jumps of the NLP's constraint multipliers); under the other objectives the adjoint of
the control held fixed on its own RK4 trajectory (:func:`certify_control`, with the NLP's
multipliers of the final state's bounds), on which the pumping studies' verdicts rest.
Where the two estimates ask for different speeds (their sigmas on different sides of a
threshold), the solution does not determine the sign (:func:`sign_determined`), and the
interval is left out of the check; more than :data:`MAX_UNDETERMINED` of the horizon left
out is a certificate refused, with that reason.

Why always under ``min_energy``: a swing damped to a small E(T) has ill-conditioned costates.
The map from the swing at t = 0 to the swing at T contracts one direction by hundreds, so
the costates grow by as much backwards from T, and with them any error of the NLP's (its
dual tolerance, its barrier, the collocation's phase error at T). On the default pendulum
damped over 60 s, at the solution E(T)/E(0) = 8.0999e-6 of a polish with the objective
unscaled, the propagated sigma matches DOP853 central differences of E(T)/E(0) in one
interval's speed (-1.832e-3 against -1.833e-3 at t = 2.2 s, -4.12e-5 against -4.02e-5 at
30 s; :mod:`ocp.adjoint`) while the NLP's multipliers give -2.4e-6 and +2.7e-6: that
solution lets the cable out where the exact dynamics ask to pull it in, and is refused
(agreement 95.09 %). The optimum the pipeline reports (:func:`ocp.solve.solve`, 5.4744e-6)
is confirmed: the two estimates ask for different speeds on 0.48 % of the horizon, and u
obeys the rule on 99.9999 % of the checked time (74 % of the horizon; the rest touches
the 1-m length bound).
A threshold for "undetermined" scaled with the local swing energy would not separate these
cases: the estimates disagree where the swing is large (the first 35 s), not at the end,
where the swing is 1e-3 rad and the two agree within 2 % (at 8.6694e-6).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import spsolve

from ocp.adjoint import constraint_jumps, propagated_costates, terminal_costate, transition_matrices
from ocp.collocation import Grid, Transcription
from ocp.declaration import PATH, Declaration
from ocp.guess import simulated_guess
from ocp.layout import NX, STATE_NAMES
from ocp.problem import Collocation
from ocp.result import Run

__all__ = ["Certificate", "certify", "certify_control", "adjoint_costates",
           "switching_function", "sign_determined",
           "ACTIVE_TOLERANCE", "SPEED_TOLERANCE", "COLLAPSED_FRACTION", "CERTIFIED_AGREEMENT",
           "MAX_UNDETERMINED"]

ACTIVE_TOLERANCE = 1e-6
"""A path constraint counts as active where it is within this of its bound (its unit)."""

COLLAPSED_FRACTION = 1e-6
"""An interval shorter than this fraction of the horizon is a collapsed arc (the
switching-time NLP shrinks an arc it does not want to a few 1e-9 s, at whatever speed it
had): its Hamiltonian is left out (NaN), since its u is not the control there."""

SPEED_TOLERANCE = 1e-3
"""u agrees with the rule when within this fraction of the larger speed bound."""

CERTIFIED_AGREEMENT = 0.99
"""Agreement with the sign rule below which an optimum is reported as not certified
(``certified: false`` in summary.json, with the reason)."""

MAX_UNDETERMINED = 0.1
"""Largest fraction of the horizon on which the sign of sigma may be undetermined
(:func:`sign_determined`) in a certified optimum: a rule that cannot be read on more of the
horizon certifies nothing, whatever it says on the rest."""


@dataclass(frozen=True)
class Certificate:
    """How well an optimum satisfies the sign rule.

    Attributes
    ----------
    t : ndarray, shape (M + 1,)
        Nodes, s.
    costates : ndarray, shape (3, M + 1)
        lambda at the nodes (gain per rad, per rad/s, per m).
    sigma : ndarray, shape (M + 1,)
        Switching function at the nodes, gain per (m/s) per s.
    threshold : float
        mu, the stroke budget's multiplier (gain per m); 0 without a budget.
    agreement : float
        Fraction of the checked time on which u agrees with the rule.
    max_mismatch : float
        Largest disagreement: how far the interval's mean sigma lies on the wrong side of
        the threshold its u needs, in units of max |sigma|.
    checked_fraction : float
        Fraction of the horizon checked: every interval except those of interior arcs
        (u inside its bounds), those touching an active path constraint, the ones right
        after (where the costates jump), and those where the sign of sigma is not
        determined (``undetermined_fraction``).
    wanted : ndarray, shape (M,)
        The cable speed the rule asks for on each interval, m/s.
    checked : ndarray of bool, shape (M,)
        The intervals checked.
    hamiltonian : ndarray, shape (M,)
        ``H = lambda . f(x, u)`` at the end of each interval (its u), in the objective's
        unit per s; NaN on collapsed intervals (:data:`COLLAPSED_FRACTION`). The problem
        is autonomous, so H is constant along an optimum; with T free (``min_time``, the
        costates those of maximising -T) the end condition is H(T) = 1: a state jump
        along f by f dt reaches the target dt sooner.
    """

    t: np.ndarray
    costates: np.ndarray
    sigma: np.ndarray
    threshold: float
    agreement: float
    max_mismatch: float
    checked_fraction: float
    wanted: np.ndarray = field(default=None, repr=False)
    checked: np.ndarray = field(default=None, repr=False)
    hamiltonian: np.ndarray = field(default=None, repr=False)
    undetermined_fraction: float = 0.0
    """Fraction of the horizon left out because two costate estimates disagree on the
    sign of sigma there (:func:`sign_determined`; 0 without a second opinion)."""

    def needle(self, u: np.ndarray, width: float = 0.02) -> tuple[np.ndarray, np.ndarray]:
        """A needle variation where the rule is broken worst: at the node of a checked,
        disagreeing interval where sigma lies farthest on the wrong side, a short piece
        (``width`` s, at most half the interval) at the speed the rule asks for. Returns
        the new nodes and speeds (the piece's duration is then free in the switching-time
        NLP, which grows it if the rule was right).
        """
        h = np.diff(self.t)
        bad = self.checked & (np.abs(u - self.wanted) > 0) & (h > 0)
        start, end = (_wrong_side(u, self.sigma[:-1], self.threshold),
                      _wrong_side(u, self.sigma[1:], self.threshold))
        k = int(np.argmax(np.where(bad, np.maximum(start, end), -np.inf)))
        half = 0.5 * min(width, 0.5 * h[k])
        at = self.t[k + 1] - half if end[k] >= start[k] else self.t[k] + half
        t = np.insert(self.t, k + 1, [at - half, at + half])
        return t, np.insert(u, k + 1, [self.wanted[k], u[k]])

    @property
    def hamiltonian_end(self) -> float:
        """H at t = T, on the last interval that is not collapsed (1 at a min_time
        optimum)."""
        if self.hamiltonian is None or not np.isfinite(self.hamiltonian).any():
            return float("nan")
        return float(self.hamiltonian[np.isfinite(self.hamiltonian)][-1])

    @property
    def certified(self) -> bool:
        """True when the agreement meets :data:`CERTIFIED_AGREEMENT` (False when nan) and
        the sign of sigma is determined on all but :data:`MAX_UNDETERMINED` of the
        horizon."""
        return bool(self.agreement >= CERTIFIED_AGREEMENT
                    and self.undetermined_fraction <= MAX_UNDETERMINED)

    @property
    def reason(self) -> str:
        """Why the optimum is not certified ('' when it is)."""
        if self.certified:
            return ""
        if self.undetermined_fraction > MAX_UNDETERMINED:
            return (f"the sign of the switching function is not determined on "
                    f"{100 * self.undetermined_fraction:.0f} % of the horizon (more than "
                    f"{100 * MAX_UNDETERMINED:.0f} %): the NLP's costates and those of "
                    "the control held fixed ask for different speeds there, so the "
                    "costates are ill-conditioned (a swing cancelled to a small E(T) "
                    "makes them grow backwards from T)" + (
                        f"; u agrees with the rule on {100 * self.agreement:.2f} % of the "
                        f"{100 * self.checked_fraction:.0f} % of the horizon where it is "
                        "determined" if self.checked_fraction > 0 else ""))
        return (f"u agrees with the sign rule of the switching function on "
                f"{100 * self.agreement:.2f} % of the checked time "
                f"({100 * self.checked_fraction:.0f} % of the horizon), below the "
                f"{100 * CERTIFIED_AGREEMENT:.0f} % required: the first-order conditions "
                "are not met on the rest, so either a better control lies near this one "
                "or the costate estimate is poor there")

    def summary(self) -> dict:
        """The scalars, as written to summary.json."""
        return {"certified": self.certified, "certified_reason": self.reason,
                "certificate_agreement": self.agreement,
                "certificate_max_mismatch": self.max_mismatch,
                "certificate_checked_fraction": self.checked_fraction,
                "certificate_undetermined_fraction": self.undetermined_fraction,
                "stroke_multiplier": self.threshold,
                "hamiltonian_end": self.hamiltonian_end}


def _wrong_side(u: np.ndarray, sigma: np.ndarray, mu: float) -> np.ndarray:
    """How far sigma lies on the wrong side of the threshold that u needs (> 0: u breaks
    the rule there)."""
    return np.where(u > 0, mu - sigma, np.where(u < 0, sigma + mu, np.abs(sigma) - mu))


def switching_function(costates: np.ndarray, omega: np.ndarray, r: np.ndarray) -> np.ndarray:
    """``sigma = lambda_r - 2 omega lambda_omega / r`` (dH/du of the pendulum)."""
    _, lambda_omega, lambda_r = costates
    return lambda_r - 2.0 * omega * lambda_omega / r


def adjoint_costates(transcription: Transcription, w: np.ndarray,
                     final_multipliers: np.ndarray | None = None) -> np.ndarray:
    """Costates at the nodes t_1..t_M of the control in ``w`` held fixed: the solution of
    the collocation adjoint equations (the NLP's stationarity in the states, with every
    inequality multiplier zero but ``final_multipliers``, the bound multipliers of the
    final state (theta, omega, r)(T) in the NLP's convention, e.g. an optimum's on an
    active final-length bound; a final state fixed by its bounds, r(T) = r(0) + descent
    exactly, then counts as an unknown whose multiplier is given). Needs a grid whose
    speeds and durations are all fixed and end states stored apart."""
    tr = transcription
    solver = tr.solver
    jac = ca.DM(solver.get_function("nlp_jac_g")(w, [])[1])
    grad = np.asarray(solver.get_function("nlp_grad_f")(w, [])[1]).ravel()
    bounds = tr.bounds
    unknown = bounds["lbx"] != bounds["ubx"]
    if final_multipliers is not None:
        final = [tr.layout.final_index(name) for name in STATE_NAMES]
        grad[final] += np.asarray(final_multipliers, float)
        unknown[final] = True
    rows, cols = jac.sparsity().get_triplet()
    J = sp.csc_matrix((np.asarray(jac.nonzeros()).ravel(), (rows, cols)), shape=jac.shape)
    free = np.flatnonzero(unknown)
    equal = np.flatnonzero(bounds["lbg"] == bounds["ubg"])
    if free.size != equal.size:
        raise ValueError("adjoint_costates needs a control held fixed (as many equations "
                         f"as states), got {equal.size} equations for {free.size} unknowns")
    lam = np.zeros(jac.shape[0])
    lam[equal] = spsolve(J[equal][:, free].T.tocsc(), -grad[free])
    continuity = lam[tr.rows["continuity"]]
    return continuity.reshape(tr.layout.intervals, NX).T / tr.declaration.objective_scale


def certify_control(declaration: Declaration, t: np.ndarray, u: np.ndarray,
                    method: Collocation | None = None, substeps: int = 20,
                    final_multipliers: np.ndarray | None = None) -> Certificate:
    """The sign rule checked on *any* piecewise-constant control (``u[k]`` on
    ``[t[k], t[k+1])``), with the costates of that control held fixed
    (:func:`adjoint_costates`) -- e.g. to show that a control which is not optimal fails.

    Each interval is a segment of its own with its speed fixed; the states are the
    control's RK4 trajectory (``substeps`` per interval) at the collocation points. The
    costates are the control's sensitivities, without the multipliers an optimum would put
    on its active bounds (the final length, above all) unless ``final_multipliers`` gives
    those of the final state (:func:`adjoint_costates`); else compare it with a problem
    whose final length is free.
    """
    method = method or Collocation("radau", 5, 8)  # the intervals are the control's
    lengths = np.diff(np.asarray(t, float))
    grid = Grid((1,) * lengths.size, tuple(lengths), tuple(np.asarray(u, float)))
    tr = Transcription(declaration, method, grid, store_end_states=True)
    w = simulated_guess(tr, grid.fixed_speeds, substeps=substeps)
    lam = adjoint_costates(tr, w, final_multipliers)
    run = Run("fixed control", "arcs", tr.layout.intervals, tr.gain(w), "fixed control", True,
              0, w=w)
    # lambda(0) is not needed beyond the first interval's mean sigma: lambda(t_1) stands in
    return certify(tr, run, costates=lam, initial_costate=lam[:, 0])


def certify(transcription: Transcription, run: Run, costates: np.ndarray | None = None,
            initial_costate: np.ndarray | None = None,
            second_opinion: bool = False) -> Certificate:
    """Check the sign rule on a solution of ``transcription``.

    Parameters
    ----------
    transcription : Transcription
        With end states stored apart.
    run : Run
        Its solution.
    costates : ndarray, shape (3, M), optional
        lambda at t_1..t_M; default: from the run's multipliers.
    initial_costate : ndarray, shape (3,), optional
        lambda(0); default: from the multipliers of the fixed initial state.
    second_opinion : bool
        Where u breaks the rule on more than ``1 - CERTIFIED_AGREEMENT`` of the checked
        time, and always under ``min_energy``, estimate the costates again, independently
        (the control held fixed: on its DOP853 trajectory under ``min_energy``,
        :mod:`ocp.adjoint`, else on its RK4 trajectory, :func:`certify_control`), and leave
        out the intervals where the two estimates ask for different speeds
        (:func:`sign_determined`).
    """
    tr, dec = transcription, transcription.declaration
    values = tr.unpack(run.w)
    if costates is None:
        costates = tr.costates(run)
    if initial_costate is None:
        initial_costate = run.bound_multipliers[:NX] / dec.objective_scale
    lam = np.hstack([np.asarray(initial_costate, float)[:, None], costates])
    (_, omega, r), u, h = values["x"], values["u"], values["h"]
    sigma = switching_function(lam, omega, r)
    mu = _stroke_multiplier(tr, run)
    low, high = dec.speed_bounds
    scale = max(abs(low), abs(high))
    mean = 0.5 * (sigma[:-1] + sigma[1:])
    wanted = _wanted(mean, mu, dec.speed_bounds)
    checked = _checked_intervals(tr, values) & (h > 0)
    agree = np.abs(u - wanted) <= SPEED_TOLERANCE * scale
    undetermined = np.zeros_like(checked)
    if second_opinion and (dec.objective == "min_energy"
                           or _agreement(h, checked, agree) < CERTIFIED_AGREEMENT):
        undetermined = checked & ~sign_determined(wanted, _second_wanted(tr, run, values, mu))
        checked = checked & ~undetermined
    near = np.where(np.abs(u - high) <= SPEED_TOLERANCE * scale, high,
                    np.where(np.abs(u - low) <= SPEED_TOLERANCE * scale, low, 0.0))
    need = _wrong_side(near, mean, mu)
    norm = max(float(np.max(np.abs(sigma))), np.finfo(float).tiny)
    return Certificate(
        t=values["t"], costates=lam, sigma=sigma, threshold=mu,
        hamiltonian=np.where(h > COLLAPSED_FRACTION * np.sum(h),
                             _hamiltonian(lam[:, 1:], values["x"][:, 1:], u, dec.g), np.nan),
        agreement=_agreement(h, checked, agree),
        max_mismatch=float(max(0.0, np.max(need[checked], initial=0.0)) / norm),
        checked_fraction=float(np.sum(h[checked]) / np.sum(h)), wanted=wanted,
        checked=checked, undetermined_fraction=float(np.sum(h[undetermined]) / np.sum(h)))


def _second_wanted(tr: Transcription, run: Run, values: dict, mu: float) -> np.ndarray:
    """The speeds the rule asks for with a second, independent estimate of the costates:
    under ``min_energy`` the run's control held fixed on its DOP853 trajectory
    (:func:`_propagated_wanted`), under the other objectives on its RK4 trajectory
    (:func:`_fixed_control_wanted`), on which the verdicts of the pumping studies rest (the
    robust study's rigs, the straight path's acceptance in :mod:`ocp.solve`)."""
    if tr.declaration.objective == "min_energy":
        return _propagated_wanted(tr, run, values, mu)
    return _fixed_control_wanted(tr, run, values, mu)


def _propagated_wanted(tr: Transcription, run: Run, values: dict, mu: float) -> np.ndarray:
    """The speeds the rule asks for with the costates of the run's control held fixed on
    its DOP853 trajectory (:mod:`ocp.adjoint`): propagated from lambda(T) of the NLP's
    stationarity with the gradients at DOP853's final state, with the jumps of the NLP's
    constraint multipliers."""
    transitions, final_state = transition_matrices(tr.declaration, values["t"], values["u"])
    lam = propagated_costates(transitions, terminal_costate(tr, run, final_state),
                              constraint_jumps(tr, run))
    _, omega, r = values["x"]
    sigma = switching_function(lam, omega, r)
    return _wanted(0.5 * (sigma[:-1] + sigma[1:]), mu, tr.declaration.speed_bounds)


def _fixed_control_wanted(tr: Transcription, run: Run, values: dict,
                          mu: float) -> np.ndarray:
    """The speeds the rule asks for with the costates of the run's control held fixed
    (:func:`certify_control`, the run's final-state bound multipliers at T); collapsed
    intervals (h = 0, never checked) ask for 0."""
    dec, h = tr.declaration, values["h"]
    final = run.bound_multipliers[[tr.layout.final_index(name) for name in STATE_NAMES]]
    kept = h > 0
    other = certify_control(dec, values["t"][np.concatenate([[True], kept])],
                            values["u"][kept], final_multipliers=final)
    second = np.zeros(h.size)
    second[kept] = _wanted(0.5 * (other.sigma[:-1] + other.sigma[1:]), mu, dec.speed_bounds)
    return second


def sign_determined(wanted: np.ndarray, second: np.ndarray) -> np.ndarray:
    """Where two independent estimates of the costates ask for the same cable speed (m/s,
    per interval): there the solution determines the sign of sigma against the threshold,
    elsewhere the rule cannot be read (the estimates differ by more than sigma's distance
    from the threshold)."""
    return np.asarray(wanted) == np.asarray(second)


def _wanted(mean: np.ndarray, mu: float, bounds: tuple[float, float]) -> np.ndarray:
    """The speed the maximum rule asks for on intervals of mean switching function ``mean``
    (m/s): the let-out bound above mu, the pull-in bound below -mu, 0 between."""
    low, high = bounds
    return np.where(mean > mu, high, np.where(mean < -mu, low, 0.0))


def _agreement(h: np.ndarray, checked: np.ndarray, agree: np.ndarray) -> float:
    """Fraction of the checked time on which u agrees with the rule (NaN if none)."""
    time_checked = float(np.sum(h[checked]))
    return float(np.sum(h[checked & agree]) / time_checked) if time_checked else float("nan")


def _hamiltonian(costates: np.ndarray, x: np.ndarray, u: np.ndarray, g: float) -> np.ndarray:
    """``H = lambda . f(x, u)`` at the nodes t_1..t_M with the u of the interval ending
    there (the pendulum's f: ``(omega, (-2 u omega - g sin theta) / r, u)``)."""
    theta, omega, r = x
    lambda_theta, lambda_omega, lambda_r = costates
    return lambda_theta * omega + lambda_omega * (-2.0 * u * omega - g * np.sin(theta)) / r \
        + lambda_r * u


def _stroke_multiplier(tr: Transcription, run: Run) -> float:
    """mu >= 0 of the stroke budget, gain per m (0 without a budget); 1 when the stroke
    is the objective (``min_stroke``: the costates are then in units of its weight)."""
    if tr.declaration.objective == "min_stroke":
        return 1.0
    for con in tr.declaration.constraints:
        if con.where == "integral" and con.name in run.multipliers:
            return float(abs(run.multipliers[con.name][0]) / con.scale
                         / tr.declaration.objective_scale)
    return 0.0


def _checked_intervals(tr: Transcription, values: dict) -> np.ndarray:
    """Intervals where the rule must hold: u fixed by the grid or at a bound, no path
    constraint active at any of the interval's points, not right after such a point."""
    dec, grid = tr.declaration, tr.grid
    n, d = tr.layout.intervals, tr.method.degree
    free = np.isnan(grid.fixed_speeds)
    points = np.concatenate([values["x"][:, :-1, None], values["xc"].transpose(0, 2, 1)],
                            axis=2)  # (3, M, d + 1): the interval's start and its points
    speeds = np.repeat(values["u"][:, None], d + 1, axis=1)
    active = np.zeros(n, dtype=bool)
    for con in dec.of_kind(PATH):
        if con.variable == "u":
            continue
        value = np.asarray(con.value(points[0], points[1], points[2], speeds), float)
        near = (value - con.low <= ACTIVE_TOLERANCE) | (con.high - value <= ACTIVE_TOLERANCE)
        active |= np.any(near, axis=1)
    touching = active | np.concatenate([[False], active[:-1]]) | \
        np.concatenate([active[1:], [False]])
    return ~free & ~touching
