"""A first-order certificate of the winch's optimum: the sign rule for the acceleration.

With the state x = (theta, omega, r, u), the control a = r'' and costates
``lambda = (lambda_theta, lambda_omega, lambda_r, lambda_u)``, the Hamiltonian is
``H = lambda_theta omega + lambda_omega alpha(theta, omega, r, u) + lambda_r u +
lambda_u a`` (alpha the angular acceleration of docs/MODEL.md §1.1, losses included). a
enters affinely, so its switching function is ``dH/da = lambda_u``, and at a maximum of
E(T)/E(0), where no constraint is active, ``a = a_max sign(lambda_u)``. The costate
equations are ``lambda' = -(df/dx)^T lambda``; their new row is
``lambda_u' = -(lambda_r - 2 omega lambda_omega / r) = -sigma``, sigma the ideal model's
switching function (:func:`ocp.certificate.switching_function`): the winch integrates the
ideal switching function.

Where the rule does not apply, the interval is *undetermined* (left out of the check):

- on a plateau at a speed bound the state constraint is active: there lambda_u = 0 and
  its multiplier is sigma (>= 0 at ``+let_speed``, <= 0 at ``-pull_speed``), so lambda_u
  is set to 0 through the plateau (the speed bound's multiplier enters only the row of
  lambda_u, whose value no other costate equation reads);
- where the exact tension bound is active the rule is ``dH/da = lambda_u - nu``, nu the
  tension's multiplier;
- on an arc of constant a inside its bounds (a free piece of the switching-time stage,
  :attr:`WinchCertificate.free_fraction`).

The costates are the adjoint of the control held fixed, integrated backwards by DOP853
along the DOP853 re-simulation, from ``lambda(T) = dE/dx / E(0)`` plus the final-length
multiplier; an active path row (tension, length, angle) of the switching-time NLP adds
its multiplier times the row's gradient as a jump ``lambda(t-) - lambda(t+)`` at its node
(:func:`ocp.winch_arcs.solve_winch_switching`). So the states and costates are those of
an integrator independent of the NLP; the NLP gives only the multipliers of its active
inequalities.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

from models.dynamics import winch_rhs_scalar
from ocp.certificate import CERTIFIED_AGREEMENT
from ocp.problem import Problem

__all__ = ["WinchCertificate", "certify_winch", "winch_costates", "SAMPLES_PER_ARC",
           "ZERO_SWITCHING"]

SAMPLES_PER_ARC = 16
"""Points of each arc at which lambda_u is checked (the midpoints of equal parts)."""

ZERO_SWITCHING = 1e-3
"""|lambda_u| at most this fraction of its largest value on the arcs the rule applies to
counts as zero: there the sign is not determined (a ramp starts and ends at lambda_u = 0,
where it leaves and enters a plateau)."""

MIN_CHECKED = 0.01
"""Least fraction of the horizon on which the rule must be checked for a certificate: a
rule read on less certifies nothing, whatever it says there."""

LEVEL = 1e-6
"""An arc's a is at a_max (or 0) within this fraction of a_max."""

SPEED_TOLERANCE = 1e-3
"""u sits at a speed bound within this fraction of ``pull_speed + let_speed``."""


@dataclass(frozen=True)
class WinchCertificate:
    """How well a winch's optimum obeys ``a = a_max sign(lambda_u)``.

    Attributes
    ----------
    t : ndarray
        Sample times, s.
    sigma : ndarray
        lambda_u there, gain per (m/s): the switching function of a.
    threshold : float
        0 (no stroke budget: the rule's threshold).
    agreement : float
        Fraction of the checked time on which a agrees with the rule (NaN if none checked).
    checked_fraction : float
        Fraction of the horizon checked.
    undetermined_fraction : float
        Fraction left out: at a speed bound, with the tension bound active, or lambda_u
        within :data:`ZERO_SWITCHING` of 0.
    plateau_agreement : float
        Fraction of the time at a speed bound on which sigma has the multiplier's sign
        (>= 0 at let_speed, <= 0 at -pull_speed; NaN without plateaus).
    free_fraction : float
        Fraction of the horizon on arcs whose a is inside its bounds and not 0 (the
        switching-time stage's free pieces: where the optimum rides the tension bound
        between the NLP's nodes, or leaves a speed bound), left out (undetermined): the
        rule asks a bang there, and a constant a inside the bounds is first-order
        optimal only through the multipliers of the constraints it touches.
    """

    t: np.ndarray
    sigma: np.ndarray
    threshold: float
    """0 always: no stroke budget reaches this stage (the ideal certificate's mu)."""
    agreement: float
    checked_fraction: float
    undetermined_fraction: float
    """Includes ``free_fraction`` and the plateaus."""
    plateau_agreement: float
    free_fraction: float = 0.0

    def summary(self) -> dict:
        """The scalars, as written to summary.json."""
        measured = {"agreement": self.agreement, "checked_fraction": self.checked_fraction,
                    "undetermined_fraction": self.undetermined_fraction,
                    "plateau_agreement": self.plateau_agreement,
                    "free_fraction": self.free_fraction}
        return {"certified": self.certified, "certified_reason": self.reason,
                **{f"certificate_{name}": value for name, value in measured.items()},
                "stroke_multiplier": self.threshold}

    @property
    def certified(self) -> bool:
        """The agreement meets :data:`ocp.certificate.CERTIFIED_AGREEMENT` on at least
        :data:`MIN_CHECKED` of the horizon, and so does the plateaus' sign of sigma."""
        plateau = math.isnan(self.plateau_agreement) or \
            self.plateau_agreement >= CERTIFIED_AGREEMENT
        return bool(self.checked_fraction >= MIN_CHECKED
                    and self.agreement >= CERTIFIED_AGREEMENT and plateau)

    @property
    def reason(self) -> str:
        """Why it is not certified ('' when it is)."""
        if self.certified:
            return ""
        if self.checked_fraction < MIN_CHECKED:
            return (f"the sign rule a = a_max sign(lambda_u) is checked on "
                    f"{100 * self.checked_fraction:.2f} % of the horizon only (less than "
                    f"{100 * MIN_CHECKED:.0f} %): elsewhere a speed bound or the tension bound "
                    f"is active, or a is a free piece inside its bounds "
                    f"({100 * self.free_fraction:.1f} %); sigma has the speed bound's sign on "
                    f"{100 * self.plateau_agreement:.2f} % of the plateaus")
        plateaus = "" if math.isnan(self.plateau_agreement) else (
            f", sigma has the speed bound's sign on {100 * self.plateau_agreement:.2f} % of "
            "the plateaus")
        return (f"a agrees with a_max sign(lambda_u) on {100 * self.agreement:.2f} % of the "
                f"checked time ({100 * self.checked_fraction:.1f} % of the horizon){plateaus}; "
                f"{100 * CERTIFIED_AGREEMENT:.0f} % of each is required")


def _costate_rate(x: np.ndarray, lam: np.ndarray, g: float, damping: float,
                  drag: float) -> np.ndarray:
    """``-(df/dx)^T lambda`` of the winch's dynamics at the state x."""
    theta, omega, r, u = x
    d_theta = -g * math.cos(theta) / r
    d_omega = -2.0 * u / r - damping - 2.0 * drag * r * abs(omega)
    d_r = (2.0 * u * omega + g * math.sin(theta)) / r**2 - drag * omega * abs(omega)
    d_u = -2.0 * omega / r
    l_theta, l_omega, l_r, _ = lam
    return -np.array([l_omega * d_theta, l_theta + l_omega * d_omega, l_omega * d_r,
                      l_omega * d_u + l_r])


def winch_costates(problem: Problem, t: np.ndarray, a: np.ndarray, final: np.ndarray,
                   jump_times=(), jumps=None, plateau: np.ndarray | None = None,
                   samples: int = SAMPLES_PER_ARC, rtol: float = 1e-11):
    """The states and costates at ``samples`` midpoints of each arc (``a[k]`` on
    ``[t[k], t[k+1])``, from the initial state at rest), by DOP853 forwards and backwards.

    Parameters
    ----------
    final : ndarray, shape (4,)
        lambda(T).
    jump_times, jumps : array_like, ndarray (4, K)
        ``lambda(t-) - lambda(t+)`` at each time (active inequality rows).
    plateau : ndarray of bool, shape (M,), optional
        Arcs at a speed bound: lambda_u = 0 there.

    Returns
    -------
    times : ndarray, shape (M, samples)
    states, costates : ndarray, shape (4, M, samples)
    """
    pend = problem.pendulum
    loss = (pend.g, False, pend.damping, pend.drag)
    t, a = np.asarray(t, float), np.asarray(a, float)
    x = np.array([*pend.initial_state, 0.0])
    dense = []
    for k in range(a.size):
        sol = solve_ivp(lambda _, y, acc=a[k]: winch_rhs_scalar(y, acc, *loss),
                        (t[k], t[k + 1]), x, method="DOP853", rtol=rtol, atol=1e-12,
                        dense_output=True)
        dense.append(sol.sol)
        x = sol.y[:, -1]
    times = t[:-1, None] + (np.arange(samples) + 0.5)[None, :] / samples * np.diff(t)[:, None]
    states = np.stack([dense[k](times[k]) for k in range(a.size)], axis=1)
    costates = np.zeros_like(states)
    jump_times = np.asarray(jump_times, float)
    jumps = np.zeros((4, 0)) if jumps is None else np.asarray(jumps, float)
    lam = np.asarray(final, float).copy()
    plateau = np.zeros(a.size, bool) if plateau is None else np.asarray(plateau, bool)
    for k in range(a.size - 1, -1, -1):
        inside = (jump_times >= t[k]) & (jump_times < t[k + 1])
        cuts = np.unique(np.concatenate([[t[k], t[k + 1]], jump_times[inside]]))[::-1]
        for hi, lo in zip(cuts[:-1], cuts[1:], strict=True):
            at = jump_times == hi  # at T: the final bounds' share of lambda(T)
            lam = lam + jumps[:, at].sum(axis=1)
            if plateau[k]:
                lam[3] = 0.0
            sol = solve_ivp(lambda s, y, k=k: _costate_rate(dense[k](s), y, *loss[:1],
                                                            *loss[2:]),
                            (hi, lo), lam, method="DOP853", rtol=rtol, atol=1e-12,
                            dense_output=True)
            span = (times[k] <= hi) & (times[k] >= lo)
            if span.any():
                costates[:, k, span] = sol.sol(times[k][span])
            lam = sol.y[:, -1]
        if plateau[k]:
            costates[3, k, :] = 0.0
            lam[3] = 0.0
    return times, states, costates


def certify_winch(problem: Problem, t: np.ndarray, u: np.ndarray, a: np.ndarray,
                  final: np.ndarray, jump_times=(), jumps=None, rows=None) -> WinchCertificate:
    """Check ``a = a_max sign(lambda_u)`` on a winch's control (``u`` the speed at the
    nodes, (M + 1,); ``a`` per arc, (M,)), with the costates of :func:`winch_costates`.

    ``rows`` names each jump's constraint (default: all ``"tension"``). An arc is checked
    unless it sits at a speed bound (then sigma's sign is checked instead,
    ``plateau_agreement``), holds an active tension row before T (there the rule is
    ``lambda_u - nu``) or has a constant a inside its bounds (``free_fraction``); the
    length and angle rows' jumps only carry their multipliers into the costates. A bang
    arc agrees where ``sign(lambda_u) = sign(a)``, a coast (a = 0, u inside its bounds)
    only where lambda_u is zero (:data:`ZERO_SWITCHING`, left out)."""
    lim = problem.limits
    t, u, a = (np.asarray(v, float) for v in (t, u, a))
    scale = SPEED_TOLERANCE * (lim.pull_speed + lim.let_speed)
    ends = np.stack([u[:-1], u[1:]])
    at_high = np.all(np.abs(ends - lim.let_speed) <= scale, axis=0)
    at_low = np.all(np.abs(ends + lim.pull_speed) <= scale, axis=0)
    plateau = at_high | at_low
    times, states, lam = winch_costates(problem, t, a, final, jump_times, jumps, plateau)
    rows = np.asarray(rows if rows is not None else ["tension"] * np.size(jump_times))
    tension_times = np.asarray(jump_times, float)[(rows == "tension")]
    tension_times = tension_times[tension_times < t[-1]]
    touched = np.array([np.any((tension_times >= t[k]) & (tension_times <= t[k + 1]))
                        for k in range(a.size)], bool)
    weight = np.repeat((np.diff(t) / times.shape[1])[:, None], times.shape[1], axis=1)
    lam_u = lam[3]
    a_max = lim.max_acceleration
    bang = np.abs(np.abs(a) - a_max) <= LEVEL * a_max
    free = ~bang & (np.abs(a) > LEVEL * a_max)  # a inside its bounds, not 0
    eligible = (~plateau & ~touched & ~free)[:, None] & np.ones(lam_u.shape, bool)
    zero = ZERO_SWITCHING * max(float(np.max(np.abs(lam_u[eligible]), initial=0.0)),
                                np.finfo(float).tiny)
    checked = eligible & (np.abs(lam_u) > zero)
    agree = bang[:, None] & (np.sign(a)[:, None] * np.sign(lam_u) > 0)
    sigma = lam[2] - 2.0 * states[1] * lam[1] / states[2]
    on_plateau = plateau[:, None] & ~touched[:, None] & np.ones_like(checked)
    right = np.where(at_high[:, None], sigma >= 0, sigma <= 0)
    total = float(np.sum(weight))
    return WinchCertificate(
        t=times.ravel(), sigma=lam_u.ravel(), threshold=0.0,
        agreement=_fraction(weight, checked, agree),
        checked_fraction=float(np.sum(weight[checked]) / total),
        undetermined_fraction=float(1.0 - np.sum(weight[checked]) / total),
        free_fraction=float(np.sum(np.diff(t)[free]) / (t[-1] - t[0])),
        plateau_agreement=_fraction(weight, on_plateau, right))


def _fraction(weight: np.ndarray, where: np.ndarray, good: np.ndarray) -> float:
    """Fraction of the weighted time ``where`` on which ``good`` holds (NaN if none)."""
    total = float(np.sum(weight[where]))
    return float(np.sum(weight[where & good]) / total) if total else float("nan")
