"""Poe's scythe at full scale (docs/MODEL.md §2, last paragraph): a days-long descent, simulated
directly, swing by swing, with a fixed-step RK4 kernel.

The scenario: the cable lengthens from ``start_length`` (1 m) to ``end_length`` (10 m)
over ``days`` (2.5 d), a mean rate ``v = (end - start) / duration`` (4.2e-5 m/s), from a
swing released at rest at ``theta0`` (0.05 rad). Three forcings share that mean rate:

``uniform``
    ``r' = v`` throughout.
``heuristic``
    The paper's impulse timing (``p_pull = 0.05``, ``p_let = 0.95``, rule of
    :mod:`models.heuristic`: one pull-in and one let-out impulse per quarter, the quarter's
    duration Q predicted as the previous quarter's measured one) *scaled to the slow
    descent* as follows. The paper's shape is kept: the let-out travel is twice the
    pull-in travel, and each impulse lasts the paper's fraction of the quarter,
    ``f = 0.1 s / (pi/2 sqrt(10 m / g)) = 0.063`` (0.1 s of the small-swing quarter at
    10 m). Both travels are scaled by the same factor so that the net lengthening per
    quarter equals the mean rate times the current (predicted) quarter: pull ``v Q``, let
    ``2 v Q``, so the impulse speeds are constant, ``v / f`` (pull) and ``2 v / f`` (let),
    and the cable travel is ``3 v`` per unit time. (Keeping the paper's pull impulse of
    0.04 m per quarter instead, with the let impulse chosen for the net rate, would pump 4 %
    of a 1 m cable per quarter and throw the scythe over the top in 37 s from 0.05 rad at
    1 m (measured with :func:`models.heuristic.simulate_heuristic`): not a descent.) The
    whole law is then self-similar: in units of r and sqrt(r/g) it depends on the
    amplitude and the descent per swing only.
``optimal``
    Phase-locked arcs at the cable-speed bounds (the heuristic's own speeds), taken from
    the per-swing periodic OCP (:mod:`ocp.periodic`): a pull-in arc around each bottom and a
    let-out arc around each extreme, of half-widths ``w`` and centre offsets ``c`` (fractions
    of the quarter, ``c > 0``: later than the bottom or extreme) interpolated bilinearly in
    a table over amplitude and descent per swing at every event. The part of an arc before
    its bottom or extreme (its head) is timed from the predicted quarter (the last measured
    quarter of the same kind, upswing or downswing, as the two differ by O(descent)) to
    end at the predicted event; the part after it (its tail) starts at the event and also
    runs whatever the head had not yet done, so that every arc keeps its planned travel
    whatever the prediction error.

For both phase-locked laws the first quarter (a downswing from the release at rest) is
predicted as the free quarter-period ``K(sin^2(theta0/2)) sqrt(r/g)`` (the paper's rule
uses the small-angle value; they differ by 0.016 % at 0.05 rad).

Events (bottom crossings, turning points) are located on cubic Hermite interpolants inside
the step with the primitives of :mod:`models.fastsim`. Only the turning points are kept
(time, length, |theta|): per-swing data, never every step. Within a step the cable speed
is the mean of the law over the step, so arcs that start or end inside a step keep their
exact cable travel.

Speed: the forcings advance in lockstep in one thread (independent RK4 chains interleaved,
as in :mod:`models.fastsim`). Measured on the shared 2-core machine (load about 3), three
forcings of 1.08e7 steps: 0.87 s all three in one thread (27 ns per trajectory-step), 1.05 s
two plus one on two threads, 1.49 s one per thread. The full descent (3 x 2.16e8 steps) then
takes about 18-25 s and leaves the second core to the rest of the study.

Over the top: at every bottom crossing the angular energy is compared with ``2 g r`` (the
energy of the unstable top, docs/MODEL.md §1); the first bottom crossing at which it is exceeded (or
a step at which ``|theta| > pi``) is recorded as the over-the-top time, and that forcing's
run stops there: with no turning points there is no amplitude, and a phase-locked law has
no phase to lock to.
"""

from __future__ import annotations

import functools
import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numba import njit, prange
from numpy.typing import ArrayLike
from scipy.special import ellipk

from models.checks import InputError, check_angle, check_phase, check_positive
from models.dynamics import G
from models.fastsim import _crossed, _hermite, _hermite_root, _rk4_step, rhs_numba

__all__ = [
    "FORCINGS",
    "SECONDS_PER_DAY",
    "PAPER_IMPULSE_FRACTION",
    "PoeScenario",
    "ArcTable",
    "PoeRun",
    "free_period",
    "simulate_poe",
]

FORCINGS = ("uniform", "heuristic", "optimal")
SECONDS_PER_DAY = 86400.0
_PAPER_LENGTH, _PAPER_IMPULSE = 10.0, 0.1  # m, s (docs/MODEL.md §2)
PAPER_IMPULSE_FRACTION = _PAPER_IMPULSE / (0.5 * math.pi * math.sqrt(_PAPER_LENGTH / G))
"""The paper's impulse duration as a fraction of the small-swing quarter at 10 m (0.063)."""

_UNIFORM, _HEURISTIC, _ARCS = 0, 1, 2
_PROGRESS_STRIDE = 1 << 16  # steps between two progress counts written by the kernel
PROGRESS_INTERVAL_S = 0.5
"""Seconds between two progress reports of :func:`simulate_poe`."""
_SLOTS = 8
_START, _END, _SPEED, _HEAD = 0, 1, 2, 3  # columns of an arc slot


def free_period(amplitude: ArrayLike, length: ArrayLike, g: float = G) -> np.ndarray:
    """Period of the free pendulum, s: ``4 K(sin^2(A/2)) sqrt(r/g)``.

    Notes
    -----
    Complete elliptic integral of the first kind K(m), parameter m = k^2 (scipy's
    convention); Landau & Lifshitz, Mechanics, §11, problem 1.
    """
    m = np.sin(0.5 * np.asarray(amplitude, dtype=float)) ** 2
    return 4.0 * ellipk(m) * np.sqrt(np.asarray(length, dtype=float) / g)


@dataclass(frozen=True)
class PoeScenario:
    """The full-scale descent.

    Attributes
    ----------
    start_length, end_length : float
        Cable length at the start and when the scythe reaches the prisoner, m.
    days : float
        Duration of the descent, days.
    theta0 : float
        Initial angle, rad (released at rest), in (-pi, pi].
    g : float
        Gravity, m/s^2.
    dt : float
        RK4 step, s.
    p_pull, p_let : float
        Impulse phases of the heuristic (the paper's 0.05, 0.95).
    impulse_fraction : float
        Duration of a heuristic impulse as a fraction of the quarter (the paper's 0.063).
    """

    start_length: float = 1.0
    end_length: float = 10.0
    days: float = 2.5
    theta0: float = 0.05
    g: float = G
    dt: float = 1e-3
    p_pull: float = 0.05
    p_let: float = 0.95
    impulse_fraction: float = PAPER_IMPULSE_FRACTION

    def __post_init__(self) -> None:
        check_positive("start_length", self.start_length)
        check_positive("end_length", self.end_length)
        if not self.end_length > self.start_length:
            raise InputError(f"end_length must exceed start_length={self.start_length!r} m, "
                             f"got {self.end_length!r}")
        check_positive("days", self.days)
        check_angle("theta0", self.theta0)
        if self.theta0 == 0 or abs(self.theta0) == math.pi:
            raise InputError(f"theta0 must not be 0 or pi (no swing), got {self.theta0!r}")
        check_positive("g", self.g)
        check_positive("dt", self.dt)
        check_phase("p_pull", self.p_pull)
        check_phase("p_let", self.p_let)
        if not 0.0 < self.impulse_fraction < 1.0:
            raise InputError(f"impulse_fraction must lie in (0, 1), "
                             f"got {self.impulse_fraction!r}")

    @property
    def duration(self) -> float:
        """Duration of the descent, s."""
        return self.days * SECONDS_PER_DAY

    @property
    def rate(self) -> float:
        """Mean lengthening rate, m/s."""
        return (self.end_length - self.start_length) / self.duration

    @property
    def n_steps(self) -> int:
        """RK4 steps of the whole descent."""
        return int(math.ceil(self.duration / self.dt - 1e-9))

    @property
    def pull_speed(self) -> float:
        """Speed of the scaled heuristic's pull-in impulse (and the OCP's bound), m/s."""
        return self.rate / self.impulse_fraction

    @property
    def let_speed(self) -> float:
        """Speed of the scaled heuristic's let-out impulse (and the OCP's bound), m/s."""
        return 2.0 * self.rate / self.impulse_fraction

    def descent_per_swing(self, amplitude: ArrayLike, length: ArrayLike) -> np.ndarray:
        """Net lengthening per swing in units of the length: ``v P(A, r) / r``."""
        return self.rate * free_period(amplitude, length, self.g) / np.asarray(length)

    def caption(self) -> str:
        """The initial state and rates, for figures."""
        return (f"θ(0) = {self.theta0:g} rad, ω(0) = 0, r: {self.start_length:g} → "
                f"{self.end_length:g} m in {self.days:g} d (mean {self.rate:.3g} m/s); "
                f"RK4 dt = {self.dt * 1e3:g} ms; heuristic ({self.p_pull:g}, {self.p_let:g}): "
                f"each impulse lasts {self.impulse_fraction:.3g} of a quarter swing, pulling "
                f"in at {self.pull_speed:.3g} m/s, letting out at {self.let_speed:.3g} m/s")


@dataclass(frozen=True)
class ArcTable:
    """Phase-locked arcs of the optimal forcing over (amplitude, descent per swing).

    Attributes
    ----------
    amplitudes : ndarray, shape (nA,)
        Amplitudes, rad, increasing.
    descents : ndarray, shape (nD,)
        Descent per swing in units of r, increasing.
    pull_width, let_width : ndarray, shape (nA, nD)
        Half-width of the pull-in arc around a bottom and of the let-out arc around an
        extreme, fractions of the quarter.
    pull_offset, let_offset : ndarray, shape (nA, nD)
        Centre of each arc relative to its bottom or extreme, fraction of the quarter.
    amplitude_limit : float
        The largest amplitude the forcing may keep (rad; pi/2 for a cable that must stay
        taut): a swing measured at or above it gets no pull-in arc (letting out alone
        lowers E/r, so the amplitude), and its let-out arc is shortened by the pull-in's
        travel so that the mean descent rate holds; this keeps the played-out arcs,
        interpolated between the table's amplitudes, from carrying the swing past the
        limit.
    """

    amplitudes: np.ndarray
    descents: np.ndarray
    pull_width: np.ndarray
    let_width: np.ndarray
    pull_offset: np.ndarray
    let_offset: np.ndarray
    amplitude_limit: float = math.inf

    def stacked(self) -> np.ndarray:
        """The four arrays stacked, shape (4, nA, nD), in the kernel's order."""
        return np.stack([self.pull_width, self.let_width, self.pull_offset, self.let_offset])


@dataclass(frozen=True)
class PoeRun:
    """One forcing's direct simulation, per turning point.

    Attributes
    ----------
    forcing : str
    t, r, amplitude : ndarray, shape (n,)
        Time (s), length (m) and |theta| (rad) at every turning point.
    t_over, r_over : float
        Time (s) and length (m) at which the swing first went over the top (NaN if never).
    t_end, r_end, amplitude_end : float
        Where the run stopped (s, m) and the last turning-point amplitude (rad).
    steps : int
        RK4 steps taken.
    success : bool
    status : str
        ``"reached"`` (the end length), ``"over_the_top"`` or ``"failed"``.
    message : str
    """

    forcing: str
    t: np.ndarray
    r: np.ndarray
    amplitude: np.ndarray
    t_over: float
    r_over: float
    t_end: float
    r_end: float
    amplitude_end: float
    steps: int
    success: bool
    status: str
    message: str


# ------------------------------------------------------------------------ arc schedule
@njit(cache=True, fastmath=False)
def _arc_add(arcs, start, end, speed, head):
    """Put an arc ``[start, end)`` of cable speed ``speed`` (m/s) in a free slot; a head
    (``head = 1``) is the part of an arc that is due to end at the next event."""
    if end <= start or speed == 0.0:
        return True
    for j in range(_SLOTS):
        if arcs[j, _SPEED] == 0.0:
            arcs[j, _START], arcs[j, _END], arcs[j, _SPEED] = start, end, speed
            arcs[j, _HEAD] = head
            return True
    return False


@njit(cache=True, fastmath=False)
def _arc_speed(arcs, t0, t1, coast):
    """Mean speed over ``[t0, t1)``, the next arc boundary after ``t1``, the speed after it.

    Frees the slots of arcs that ended by ``t0``.
    """
    travel, next_boundary, after = coast * (t1 - t0), 1e300, coast
    for j in range(_SLOTS):
        speed = arcs[j, _SPEED]
        if speed == 0.0:
            continue
        start, end = arcs[j, _START], arcs[j, _END]
        if end <= t0:
            arcs[j, _SPEED] = 0.0
            continue
        overlap = min(end, t1) - max(start, t0)
        if overlap > 0.0:
            travel += speed * overlap
        if start > t1:
            next_boundary = min(next_boundary, start)
        elif end > t1:
            next_boundary = min(next_boundary, end)
            after += speed
    return travel / (t1 - t0), next_boundary, after


@njit(cache=True, fastmath=False)
def _close_heads(arcs, t_step_end):
    """End every head at the end of the step that holds the event; return the time (s) its
    arc still had to run, which the tail adds, so that each arc keeps its planned travel."""
    unfinished = 0.0
    for j in range(_SLOTS):
        if arcs[j, _SPEED] != 0.0 and arcs[j, _HEAD] != 0.0:
            start, end = arcs[j, _START], arcs[j, _END]
            unfinished += (end - start) - max(0.0, min(end, t_step_end) - start)
            arcs[j, _END] = min(end, t_step_end)
            arcs[j, _HEAD] = 0.0
    return unfinished


@njit(cache=True, fastmath=False)
def _fire_pending(arcs, t_event):
    """Heuristic rule 6: an impulse not started when its quarter ends starts now."""
    for j in range(_SLOTS):
        if arcs[j, _SPEED] != 0.0 and arcs[j, _START] > t_event:
            length = arcs[j, _END] - arcs[j, _START]
            arcs[j, _START], arcs[j, _END] = t_event, t_event + length


@njit(cache=True, fastmath=False)
def _interp_arcs(amps, descents, table, amplitude, descent):
    """Bilinear interpolation of the four arc parameters, clamped to the table's edges."""
    ia = min(max(np.searchsorted(amps, amplitude) - 1, 0), amps.size - 2)
    idx = min(max(np.searchsorted(descents, descent) - 1, 0), descents.size - 2)
    fa = min(max((amplitude - amps[ia]) / (amps[ia + 1] - amps[ia]), 0.0), 1.0)
    fd = min(max((descent - descents[idx]) / (descents[idx + 1] - descents[idx]), 0.0), 1.0)
    out = np.empty(4)
    for q in range(4):
        low = table[q, ia, idx] * (1 - fd) + table[q, ia, idx + 1] * fd
        high = table[q, ia + 1, idx] * (1 - fd) + table[q, ia + 1, idx + 1] * fd
        out[q] = low * (1 - fa) + high * fa
    return out


@njit(cache=True, fastmath=False)
def _schedule(law, p, arcs, bottom, t_event, t_step_end, quarter, r, amplitude, amps,
              descents, table):
    """Plan the quarter that starts at ``t_event`` (at a bottom or at an extreme), located
    in the step that ends at ``t_step_end`` (already taken with the old cable speed).

    ``p = [rate, pull_speed, let_speed, fraction, p_pull, p_let, q0, coast,
    amplitude_limit]``.
    """
    ok = True
    if law == _HEURISTIC:
        _fire_pending(arcs, t_event)
        a_pull = p[4] if bottom else 1.0 - p[4]
        a_let = p[5] if bottom else 1.0 - p[5]
        span = p[3] * quarter
        ok &= _arc_add(arcs, t_event + a_pull * quarter, t_event + a_pull * quarter + span,
                       -p[1], 0.0)
        ok &= _arc_add(arcs, t_event + a_let * quarter, t_event + a_let * quarter + span, p[2],
                       0.0)
    elif law == _ARCS:
        unfinished = _close_heads(arcs, t_step_end)
        descent = p[0] * 4.0 * quarter / r
        w_pull, w_let, c_pull, c_let = _interp_arcs(amps, descents, table, amplitude, descent)
        if amplitude >= p[8]:  # at the amplitude limit: no pull-in arc this swing, and
            # the let-out arc shortened by the travel it no longer returns, so that the
            # cable still descends at the mean rate (not faster)
            w_let = max(w_let - w_pull * p[1] / p[2], 0.0)
            w_pull, c_pull = 0.0, 0.0
        # the tail of the arc around this event, then the head of the arc around the next
        # one, timed by the predicted quarter and due to end at the predicted event; an arc
        # centred farther from its event than its half-width lies wholly on one side of it
        # (at the taut cable's limit, pi/2) and keeps its travel, 2 w quarters at the bound
        w_tail, c_tail, v_tail = (w_pull, c_pull, -p[1]) if bottom else (w_let, c_let, p[2])
        w_head, c_head, v_head = (w_let, c_let, p[2]) if bottom else (w_pull, c_pull, -p[1])
        tail = max(t_step_end, t_event + (c_tail - w_tail) * quarter)
        ok &= _arc_add(arcs, tail, tail + max(min(w_tail + c_tail, 2.0 * w_tail), 0.0) * quarter
                       + unfinished, v_tail, 0.0)
        ok &= _arc_add(arcs, t_event + (1.0 - w_head + c_head) * quarter,
                       t_event + (1.0 + min(w_head + c_head, 0.0)) * quarter, v_head, 1.0)
    return ok


# ------------------------------------------------------------------------------ kernel
@njit(cache=True, fastmath=False)
def _events(law, p, arcs, k, dt, g, x0, x1, u, turns, ev, amps, descents, table):
    """Locate, record and react to the events inside step k (x0 -> x1), in time order.

    ``ev = [n_turns, amplitude, last_event, last_quarter, t_over, r_over, law_ok,
    events_seen]`` is updated in place; returns True when the swing went over the top (the
    run stops).
    """
    theta0, omega0, r0 = x0
    theta1, omega1, r1 = x1
    alpha0 = rhs_numba(theta0, omega0, r0, u, g, False)[1]
    alpha1 = rhs_numba(theta1, omega1, r1, u, g, False)[1]
    s_bottom = _hermite_root(theta0, theta1, omega0, omega1, dt) if _crossed(theta0, theta1) \
        else 2.0
    s_turn = _hermite_root(omega0, omega1, alpha0, alpha1, dt) if _crossed(omega0, omega1) \
        else 2.0
    for bottom, s in ((s_bottom <= s_turn, min(s_bottom, s_turn)),
                      (s_bottom > s_turn, max(s_bottom, s_turn))):
        if s > 1.0:
            continue
        t_event, r_event = (k + s) * dt, r0 + s * dt * u
        if bottom:
            omega = _hermite(omega0, omega1, alpha0, alpha1, dt, s)
            if 0.5 * r_event * omega * omega >= 2.0 * g:  # E >= 2 g r at theta = 0
                ev[4], ev[5] = t_event, r_event
                return True
        else:
            ev[1] = abs(_hermite(theta0, theta1, omega0, omega1, dt, s))
            n = int(ev[0])
            if n < turns.shape[0]:
                turns[n, 0], turns[n, 1], turns[n, 2] = t_event, r_event, ev[1]
            ev[0] = n + 1
        measured = t_event - ev[2]
        # heuristic: the previous quarter (the paper's rule); arcs: the last quarter of the
        # same kind (up/down), whose duration the arc heads must match (they end at events)
        quarter = ev[3] if law == _ARCS and ev[7] >= 1.0 else measured
        ev[2], ev[3], ev[7] = t_event, measured, ev[7] + 1.0
        if not _schedule(law, p, arcs, bottom, t_event, (k + 1) * dt, quarter, r_event,
                         ev[1], amps, descents, table):
            ev[6] = 0.0
    return False


@njit(cache=True, fastmath=False)
def _start_lane(law, p, x0, arcs, ev, turns, amps, descents, table):
    """State of one lane at t = 0 (an extreme); ``ev`` as in :func:`_events`."""
    ev[0], ev[1], ev[2], ev[3] = 1.0, abs(x0[0]), 0.0, p[6]
    ev[4], ev[5], ev[6], ev[7] = np.nan, np.nan, 1.0, 0.0
    turns[0, 0], turns[0, 1], turns[0, 2] = 0.0, x0[2], abs(x0[0])
    if not _schedule(law, p, arcs, False, 0.0, 0.0, p[6], x0[2], abs(x0[0]), amps,
                     descents, table):
        ev[6] = 0.0


@njit(cache=True, fastmath=False)
def _descend_group(first, lanes, laws, params, x0, n_steps, dt, g, amps, descents, table,
                   turns, status, done):
    """Forcings ``first .. first + lanes - 1``: the whole descent from an extreme at t = 0,
    advanced in lockstep (independent RK4 chains interleaved hide the latency of sin and
    of the divisions, as in :mod:`models.fastsim`).

    ``status[i]`` receives ``[n_turns, t_over, r_over, t_end, r_end, steps, law_ok]``;
    ``done[first]`` the steps taken so far, every ``_PROGRESS_STRIDE`` steps (read by
    another thread for a progress report).
    """
    arcs, ev = np.zeros((lanes, _SLOTS, 4)), np.zeros((lanes, 8))
    theta, omega, r = np.full(lanes, x0[0]), np.full(lanes, x0[1]), np.full(lanes, x0[2])
    u, after, next_boundary = np.zeros(lanes), np.zeros(lanes), np.full(lanes, -1.0)
    theta1, omega1, r1 = np.zeros(lanes), np.zeros(lanes), np.zeros(lanes)
    steps, running = np.full(lanes, n_steps), lanes
    for j in range(lanes):
        i = first + j
        _start_lane(laws[i], params[i], x0, arcs[j], ev[j], turns[i], amps, descents, table)
    for k in range(n_steps):
        if k % _PROGRESS_STRIDE == 0:
            done[first] = k
        t0, t1 = k * dt, (k + 1) * dt
        for j in range(lanes):  # the law: mostly the cached speed
            if t1 > next_boundary[j]:
                u[j], next_boundary[j], after[j] = _arc_speed(arcs[j], t0, t1,
                                                              params[first + j, 7])
            else:
                u[j] = after[j]
        for j in range(lanes):  # the RK4 steps: independent chains, interleaved
            theta1[j], omega1[j], r1[j] = _rk4_step(theta[j], omega[j], r[j], u[j], dt, g,
                                                    False)
        for j in range(lanes):  # the events: rare
            if steps[j] < n_steps:  # this lane has stopped
                continue
            i = first + j
            if _crossed(theta[j], theta1[j]) or _crossed(omega[j], omega1[j]):
                over = _events(laws[i], params[i], arcs[j], k, dt, g,
                               (theta[j], omega[j], r[j]), (theta1[j], omega1[j], r1[j]),
                               u[j], turns[i], ev[j], amps, descents, table)
                next_boundary[j] = -1.0  # the law may have changed
                if over:
                    steps[j], running = k + 1, running - 1
                    continue
            theta[j], omega[j], r[j] = theta1[j], omega1[j], r1[j]
            if abs(theta[j]) > math.pi:  # over the top between two bottom checks
                ev[j, 4], ev[j, 5] = t1, r[j]
                steps[j], running = k + 1, running - 1
        if running == 0:
            break
    done[first] = n_steps
    for j in range(lanes):
        st = status[first + j]
        st[0], st[1], st[2] = ev[j, 0], ev[j, 4], ev[j, 5]
        st[3], st[4], st[5], st[6] = steps[j] * dt, r[j], steps[j], ev[j, 6]


@njit(cache=True, parallel=True, fastmath=False, nogil=True)
def _descend_batch(laws, params, x0, n_steps, dt, g, amps, descents, table, turns, status,
                   lanes, done):
    groups = (laws.size + lanes - 1) // lanes
    for group in prange(groups):
        first = group * lanes
        _descend_group(first, min(lanes, laws.size - first), laws, params, x0, n_steps, dt,
                       g, amps, descents, table, turns, status, done)


# ------------------------------------------------------------------------ python side
def _law_rows(scenario: PoeScenario, forcings: tuple[str, ...],
              amplitude_limit: float = math.inf) -> tuple[np.ndarray, np.ndarray]:
    s = scenario
    quarter = float(free_period(s.theta0, s.start_length, s.g)) / 4.0
    ids = {"uniform": _UNIFORM, "heuristic": _HEURISTIC, "optimal": _ARCS}
    laws = np.array([ids[name] for name in forcings], dtype=np.int64)
    params = np.array([[s.rate, s.pull_speed, s.let_speed, s.impulse_fraction, s.p_pull,
                        s.p_let, quarter, s.rate if name == "uniform" else 0.0,
                        amplitude_limit if name == "optimal" else math.inf]
                       for name in forcings])
    return laws, params


def _turn_capacity(scenario: PoeScenario) -> int:
    # turning points: two per small-swing period at the start length, the shortest period
    period = 2.0 * math.pi * math.sqrt(scenario.start_length / scenario.g)
    return int(2.0 * scenario.duration / period) + 16


def _table_arrays(arc_table: ArcTable | None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    if arc_table is None:  # unused by the uniform and heuristic laws
        return np.array([0.0, 1.0]), np.array([0.0, 1.0]), np.zeros((4, 2, 2))
    amps = np.asarray(arc_table.amplitudes, dtype=float)
    descents = np.asarray(arc_table.descents, dtype=float)
    table = np.ascontiguousarray(arc_table.stacked(), dtype=float)
    if amps.size < 2 or descents.size < 2 or table.shape != (4, amps.size, descents.size):
        raise InputError(f"arc_table must have >= 2 amplitudes and descents and (nA, nD) "
                         f"arrays, got {amps.size}, {descents.size}, {table.shape[1:]}")
    if not (np.all(np.diff(amps) > 0) and np.all(np.diff(descents) > 0)
            and np.all(np.isfinite(table))):
        raise InputError("arc_table: grids must increase and every value must be finite")
    return amps, descents, table


def simulate_poe(scenario: PoeScenario, forcings: tuple[str, ...] = FORCINGS,
                 arc_table: ArcTable | None = None, *,
                 progress: Callable[[float], None] | None = None,
                 ) -> tuple[dict[str, PoeRun], float]:
    """Simulate the whole descent under each forcing, in lockstep in one kernel call.

    Parameters
    ----------
    scenario : PoeScenario
    forcings : tuple of str
        Any of ``FORCINGS``.
    arc_table : ArcTable, optional
        Arcs of the optimal forcing; required when ``"optimal"`` is among ``forcings``.
    progress : callable, optional
        Called from this thread with the fraction of the descent simulated (0 to 1) about
        every ``PROGRESS_INTERVAL_S`` while the kernel runs in another thread, and with 1 at
        the end.

    Returns
    -------
    runs : dict of str to PoeRun
    wall_s : float
        Wall time of the kernel call, s (includes the numba compile on a first call
        without cache).
    """
    forcings = tuple(forcings)
    unknown = sorted(set(forcings) - set(FORCINGS))
    if unknown or not forcings or len(set(forcings)) != len(forcings):
        raise InputError(f"forcings must be distinct names among {FORCINGS}, got {forcings!r}")
    if "optimal" in forcings and arc_table is None:
        raise InputError("the optimal forcing needs an arc_table (from ocp.periodic)")
    amps, descents, table = _table_arrays(arc_table)
    laws, params = _law_rows(scenario, forcings, math.inf if arc_table is None
                             else arc_table.amplitude_limit)
    x0 = np.array([scenario.theta0, 0.0, scenario.start_length])
    turns = np.full((len(forcings), _turn_capacity(scenario), 3), np.nan)
    status = np.zeros((len(forcings), 7))
    started = time.perf_counter()
    lanes = len(forcings)  # all in lockstep in one thread: fastest measured (module doc)
    done = np.zeros(len(forcings), dtype=np.int64)
    kernel = functools.partial(
        _descend_batch, laws, params, x0, np.int64(scenario.n_steps), float(scenario.dt),
        float(scenario.g), amps, descents, table, turns, status, np.int64(lanes), done)
    if progress is None:
        kernel()
    else:
        _run_reporting(kernel, lambda: float(done[0]) / max(scenario.n_steps, 1), progress)
    wall = time.perf_counter() - started
    runs = {name: _run(name, turns[i], status[i]) for i, name in enumerate(forcings)}
    return runs, wall


def _run_reporting(kernel: Callable[[], None], fraction: Callable[[], float],
                   progress: Callable[[float], None]) -> None:
    """Run ``kernel`` (which releases the GIL) in a thread, reporting ``fraction()``."""
    failure: list[BaseException] = []

    def target() -> None:
        try:
            kernel()
        except BaseException as exc:  # handed to the calling thread below
            failure.append(exc)

    # a daemon: an interrupted caller exits without waiting for the descent to end
    worker = threading.Thread(target=target, name="poe-descent", daemon=True)
    worker.start()
    while worker.is_alive():
        worker.join(PROGRESS_INTERVAL_S)
        progress(fraction())
    if failure:
        raise failure[0]
    progress(1.0)


def _run(name: str, turns: np.ndarray, status: np.ndarray) -> PoeRun:
    n_turns, t_over, r_over, t_end, r_end, steps, law_ok = status
    stored = min(int(n_turns), turns.shape[0])
    t, r, amplitude = (turns[:stored, j].copy() for j in range(3))
    over = math.isfinite(t_over)
    if not law_ok:
        status, message = "failed", "more arcs active at once than the kernel's slots"
    elif n_turns > turns.shape[0]:
        status, message = "failed", f"turn capacity {turns.shape[0]} exceeded: data truncated"
    elif over:
        status, message = "over_the_top", (f"over the top at t = {t_over:.6g} s "
                                           f"(r = {r_over:.6g} m): run stopped there")
    else:
        status, message = "reached", f"reached r = {r_end:.6g} m at t = {t_end:.6g} s"
    return PoeRun(forcing=name, t=t, r=r, amplitude=amplitude, t_over=float(t_over),
                  r_over=float(r_over), t_end=float(t_end), r_end=float(r_end),
                  amplitude_end=float(amplitude[-1]) if stored else math.nan,
                  steps=int(steps), success=status != "failed", status=status,
                  message=message)
