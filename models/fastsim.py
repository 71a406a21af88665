"""Fast fixed-step RK4 simulator advancing many trajectories at once (numba, parallel).

The paper integrated with a 1 ms output step; we integrate with classical RK4 at a fixed
step ``dt`` (1 ms by default) and locate two kinds of events inside every step:

- bottom crossings (theta changes sign), located on the cubic Hermite interpolant of
  theta (end values and slopes omega);
- turning points (omega changes sign), located on the cubic Hermite interpolant of omega
  (slopes omega' from the right-hand side at both ends of the step).

theta is never wrapped: a mass that swings over the top keeps increasing theta, and
crossings of theta = 2 pi k (k != 0) are not bottom crossings here.

At each event the state ``[t, theta, omega, r]`` is stored (up to ``event_capacity`` per
kind and trajectory; the count goes on), so per-swing data of very long runs (the Poe
full-scale run, ~2.2e8 steps) are kept without recording every step.

Cable-speed laws
----------------
The cable speed is constant over each RK4 step (so a switch happens on a step boundary).
A law is an integer id, a row of float parameters per trajectory and a small float state
array per trajectory. Adding a (phase-locked) law takes four steps:

1. a new id ``LAW_...`` and its parameter layout (a row of ``law_params``);
2. ``_<law>_init(p, state, theta, omega, r, g, dt)``: fill the state at t = 0;
3. ``_<law>_update(p, state, k) -> (u, next_change)``: the speed from step k on (m/s) and
   the step at which the kernel must ask again (it keeps ``u`` in a register until then);
4. ``_<law>_event(p, state, kind, t_event, k, dt)``: react to an event located in step k
   (kind ``BOTTOM`` or ``TURN``); the kernel asks for the speed again at step k + 1;

then one branch in each of ``_law_init``, ``_law_update``, ``_law_event``.
Laws now: ``LAW_CONSTANT`` (uniform lengthening, ``p = [u]``) and ``LAW_IMPULSE`` (the
paper's impulse heuristic, see :mod:`models.heuristic` for the rule and parameters).

Why numba (measured on the shared 2-core study machine, 1681 trajectories, dt = 1 ms, CPU
time per trajectory-step; see ``benchmarks/bench_energy_map.py``):

- numpy vectorised over the batch, constant u, no events: 42 ns (single threaded: every
  RK4 stage is a handful of array operations over 1681 values, dominated by per-call
  overhead and temporaries); adding only the per-step masks that batched events and
  impulse starts need (two sign-change tests, two start-step tests): 49 ns;
- numba, one trajectory per thread, state in registers: 55 ns with events and the
  impulse schedule (51 ns for bare RK4): a single trajectory's RK4 is a chain of
  dependent sin and division latencies;
- numba, four trajectories in lockstep per thread (``_LANES``), law and events as plain
  branches around an interleaved RK4 loop: 38-40 ns with events and schedule, and
  ``prange`` spreads the groups over both cores.

So numba wins by about 1.2x per core against a numpy version that does not even handle
its events yet, and by about 2.5x when both cores are free (numpy stays on one); it also
needs no batch-size temporaries, and keeps per-trajectory branching (events, pending
impulses, future phase-locked laws) simple. The 41 x 41 map of 300 s (5.0e8 steps) took
20-23 s wall while other users kept the load average at 2-3.7 (about one effective core);
the 101 x 101 map (3.1e9 steps) ran at 19 ns per trajectory-step wall when both cores were
available, i.e. about 10 s for 41 x 41 on a free machine. The energy map now runs on
:mod:`models.fastmap` (the same law functions, sixth-order steps of up to 50 ms between the
switches, about 20x faster at the same result to 1e-9); this kernel stays the reference
path (``energy_map(..., method="rk4")``) and runs every recorded trajectory.
"""

from __future__ import annotations

import importlib
import math
from dataclasses import dataclass

import numpy as np
from numba import njit, prange

from models.checks import (
    InputError,
    check_angle,
    check_finite,
    check_int_range,
    check_positive,
    whole_steps,
)
from models.dynamics import G
from models.reference import Trajectory

__all__ = [
    "LAW_CONSTANT",
    "LAW_IMPULSE",
    "BOTTOM",
    "TURN",
    "EVENT_FIELDS",
    "BatchResult",
    "rhs_numba",
    "simulate_batch",
    "simulate_constant_speed",
    "uncached_kernels",
]

LAW_CONSTANT = 0
"""Constant cable speed; ``law_params`` row ``[u]`` (m/s)."""
LAW_IMPULSE = 1
"""Impulse heuristic; row ``[p_pull, p_let, pull_speed, let_speed, impulse_steps]``."""
BOTTOM = 0
"""Event kind: bottom crossing (theta = 0)."""
TURN = 1
"""Event kind: turning point (omega = 0)."""
EVENT_FIELDS = ("t", "theta", "omega", "r")
"""Fields stored at each event (s, rad, rad/s, m)."""

_N_LAW_PARAMS = 5
# state layout of the impulse law
_SLOTS = 8  # impulses active at the same time, at most
_KIND, _LAST_EVENT, _PULL_PENDING, _PULL_AT, _LET_PENDING, _LET_AT = 0, 1, 2, 3, 4, 5
_SPEED, _NEXT_END, _OVERFLOW, _SLOT_END = 6, 7, 8, 9
_SLOT_DELTA = _SLOT_END + _SLOTS
_STATE_SIZE = _SLOT_DELTA + _SLOTS
_UPSWING, _DOWNSWING = 0.0, 1.0
_LANES = 4  # trajectories advanced in lockstep by one thread
_NEVER = 1e300


# --------------------------------------------------------------------------- dynamics
@njit(cache=True, fastmath=False)
def rhs_numba(theta, omega, r, u, g, small_angle):
    """Right-hand side of :func:`models.dynamics.pendulum_rhs` in numba, scalar.

    Returns ``(theta', omega', r')`` in rad/s, rad/s^2, m/s for state ``theta`` (rad),
    ``omega`` (rad/s), ``r`` (m), cable speed ``u`` (m/s), gravity ``g`` (m/s^2).
    """
    restoring = theta if small_angle else math.sin(theta)
    return omega, (-2.0 * u * omega - g * restoring) / r, u


@njit(cache=True, fastmath=False)
def _rk4_step(theta, omega, r, u, dt, g, small_angle):
    half = 0.5 * dt
    a1, b1, _ = rhs_numba(theta, omega, r, u, g, small_angle)
    a2, b2, _ = rhs_numba(theta + half * a1, omega + half * b1, r + half * u, u, g, small_angle)
    a3, b3, _ = rhs_numba(theta + half * a2, omega + half * b2, r + half * u, u, g, small_angle)
    a4, b4, _ = rhs_numba(theta + dt * a3, omega + dt * b3, r + dt * u, u, g, small_angle)
    theta_new = theta + dt / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
    omega_new = omega + dt / 6.0 * (b1 + 2.0 * b2 + 2.0 * b3 + b4)
    return theta_new, omega_new, r + dt * u


# ---------------------------------------------------------------------- event location
@njit(cache=True, fastmath=False)
def _hermite(y0, y1, d0, d1, h, s):
    s2 = s * s
    s3 = s2 * s
    return ((2 * s3 - 3 * s2 + 1) * y0 + (s3 - 2 * s2 + s) * h * d0
            + (3 * s2 - 2 * s3) * y1 + (s3 - s2) * h * d1)


@njit(cache=True, fastmath=False)
def _hermite_slope(y0, y1, d0, d1, h, s):
    s2 = s * s
    return ((6 * s2 - 6 * s) * (y0 - y1) + (3 * s2 - 4 * s + 1) * h * d0
            + (3 * s2 - 2 * s) * h * d1)


@njit(cache=True, fastmath=False)
def _hermite_root(y0, y1, d0, d1, h):
    """Fraction s in (0, 1] of the step where the Hermite cubic crosses zero."""
    if y1 == 0.0:
        return 1.0
    lo, hi = 0.0, 1.0
    s = y0 / (y0 - y1)
    for _ in range(50):
        value = _hermite(y0, y1, d0, d1, h, s)
        if value == 0.0:
            return s
        if (value < 0.0) == (y0 < 0.0):
            lo = s
        else:
            hi = s
        slope = _hermite_slope(y0, y1, d0, d1, h, s)
        s_new = s - value / slope if slope != 0.0 else 0.5 * (lo + hi)
        if not lo < s_new < hi:
            s_new = 0.5 * (lo + hi)
        if abs(s_new - s) < 1e-15:
            return s_new
        s = s_new
    return s


@njit(cache=True, fastmath=False)
def _crossed(before, after):
    return before * after < 0.0 or (after == 0.0 and before != 0.0)


# ------------------------------------------------------------------------- impulse law
@njit(cache=True, fastmath=False)
def _first_step_at_or_after(t, dt):
    k = math.ceil(t / dt)
    if (k - 1) * dt >= t:
        k -= 1
    elif k * dt < t:
        k += 1
    return float(k)


@njit(cache=True, fastmath=False)
def _impulse_schedule(p, st, kind, t_start, quarter, dt):
    st[_KIND] = kind
    if kind == _UPSWING:
        pull_at, let_at = t_start + p[0] * quarter, t_start + p[1] * quarter
    else:
        pull_at, let_at = t_start + (1.0 - p[0]) * quarter, t_start + (1.0 - p[1]) * quarter
    st[_PULL_AT] = _first_step_at_or_after(pull_at, dt)
    st[_LET_AT] = _first_step_at_or_after(let_at, dt)
    st[_PULL_PENDING] = 1.0
    st[_LET_PENDING] = 1.0


@njit(cache=True, fastmath=False)
def _impulse_refresh(st):
    speed, next_end = 0.0, _NEVER
    for j in range(_SLOTS):
        end = st[_SLOT_END + j]
        if end >= 0.0:
            speed += st[_SLOT_DELTA + j]
            next_end = min(next_end, end)
    st[_SPEED] = speed
    st[_NEXT_END] = next_end


@njit(cache=True, fastmath=False)
def _impulse_start(st, delta, end_step):
    for j in range(_SLOTS):
        if st[_SLOT_END + j] < 0.0:
            st[_SLOT_END + j] = end_step
            st[_SLOT_DELTA + j] = delta
            _impulse_refresh(st)
            return
    st[_OVERFLOW] = 1.0  # more than _SLOTS impulses at once: the run is flagged


@njit(cache=True, fastmath=False)
def _impulse_init(p, st, theta, omega, r, g, dt):
    for j in range(_STATE_SIZE):
        st[j] = 0.0
    for j in range(_SLOTS):
        st[_SLOT_END + j] = -1.0
    st[_NEXT_END] = _NEVER
    at_extreme = omega == 0.0 and theta != 0.0
    kind = _DOWNSWING if (theta * omega < 0.0 or at_extreme) else _UPSWING
    _impulse_schedule(p, st, kind, 0.0, 0.5 * math.pi * math.sqrt(r / g), dt)


@njit(cache=True, fastmath=False)
def _impulse_update(p, st, k):
    if k >= st[_NEXT_END]:
        for j in range(_SLOTS):
            if 0.0 <= st[_SLOT_END + j] <= k:
                st[_SLOT_END + j] = -1.0
        _impulse_refresh(st)
    if st[_PULL_PENDING] != 0.0 and k >= st[_PULL_AT]:
        st[_PULL_PENDING] = 0.0
        _impulse_start(st, -p[2], k + p[4])
    if st[_LET_PENDING] != 0.0 and k >= st[_LET_AT]:
        st[_LET_PENDING] = 0.0
        _impulse_start(st, p[3], k + p[4])
    next_change = st[_NEXT_END]
    if st[_PULL_PENDING] != 0.0:
        next_change = min(next_change, st[_PULL_AT])
    if st[_LET_PENDING] != 0.0:
        next_change = min(next_change, st[_LET_AT])
    return st[_SPEED], next_change


@njit(cache=True, fastmath=False)
def _impulse_event(p, st, kind, t_event, k, dt):
    if st[_PULL_PENDING] != 0.0:  # still pending at the end of its quarter: fire now
        st[_PULL_PENDING] = 0.0
        _impulse_start(st, -p[2], k + 1 + p[4])
    if st[_LET_PENDING] != 0.0:
        st[_LET_PENDING] = 0.0
        _impulse_start(st, p[3], k + 1 + p[4])
    quarter = t_event - st[_LAST_EVENT]
    st[_LAST_EVENT] = t_event
    new_kind = _UPSWING if kind == BOTTOM else _DOWNSWING
    _impulse_schedule(p, st, new_kind, t_event, quarter, dt)


# ------------------------------------------------------------------------ law dispatch
@njit(cache=True, fastmath=False)
def _law_init(law, p, st, theta, omega, r, g, dt):
    if law == LAW_IMPULSE:
        _impulse_init(p, st, theta, omega, r, g, dt)


@njit(cache=True, fastmath=False)
def _law_update(law, p, st, k):
    """Cable speed from step k on, m/s, and the step at which it next has to be asked."""
    if law == LAW_IMPULSE:
        return _impulse_update(p, st, k)
    return p[0], _NEVER


@njit(cache=True, fastmath=False)
def _law_event(law, p, st, kind, t_event, k, dt):
    if law == LAW_IMPULSE:
        _impulse_event(p, st, kind, t_event, k, dt)


@njit(cache=True, fastmath=False)
def _law_failed(law, st):
    return law == LAW_IMPULSE and st[_OVERFLOW] != 0.0


# ------------------------------------------------------------------------------ kernel
@njit(cache=True, fastmath=False)
def _store_event(events, counts, i, kind, t, theta, omega, r):
    n = counts[i, kind]
    if n < events.shape[2]:
        events[i, kind, n, 0] = t
        events[i, kind, n, 1] = theta
        events[i, kind, n, 2] = omega
        events[i, kind, n, 3] = r
    counts[i, kind] = n + 1


@njit(cache=True, fastmath=False)
def _report_event(i, k, dt, kind, s, x0, x1, slopes, u, law, p, st, events, counts):
    theta0, omega0, r0 = x0
    theta1, omega1, _ = x1
    alpha0, alpha1 = slopes
    theta = _hermite(theta0, theta1, omega0, omega1, dt, s)
    omega = _hermite(omega0, omega1, alpha0, alpha1, dt, s)
    t = (k + s) * dt
    _store_event(events, counts, i, kind, t, theta, omega, r0 + s * dt * u)
    _law_event(law, p, st, kind, t, k, dt)


@njit(cache=True, fastmath=False)
def _locate_events(i, k, dt, x0, x1, u, g, small_angle, law, p, st, events, counts):
    """Find, store and report (in time order) the events inside step k, x0 -> x1."""
    theta0, omega0, r0 = x0
    theta1, omega1, r1 = x1
    hit_bottom = _crossed(theta0, theta1)
    hit_turn = _crossed(omega0, omega1)
    if not (hit_bottom or hit_turn):
        return False
    slopes = (rhs_numba(theta0, omega0, r0, u, g, small_angle)[1],
              rhs_numba(theta1, omega1, r1, u, g, small_angle)[1])
    s_bottom = _hermite_root(theta0, theta1, omega0, omega1, dt) if hit_bottom else 2.0
    s_turn = _hermite_root(omega0, omega1, slopes[0], slopes[1], dt) if hit_turn else 2.0
    if s_bottom <= s_turn:
        first, s_first, second, s_second = BOTTOM, s_bottom, TURN, s_turn
    else:
        first, s_first, second, s_second = TURN, s_turn, BOTTOM, s_bottom
    for kind, s in ((first, s_first), (second, s_second)):
        if s <= 1.0:
            _report_event(i, k, dt, kind, s, x0, x1, slopes, u, law, p, st, events, counts)
    return True


@njit(cache=True, fastmath=False)
def _record(rec, i, j, theta, omega, r, u_sum, u_count):
    if j > 0:  # close the previous sample's interval with its mean speed
        rec[i, j - 1, 3] = u_sum / u_count
    rec[i, j, 0], rec[i, j, 1], rec[i, j, 2] = theta, omega, r


@njit(cache=True, fastmath=False)
def _advance_group(first, x0, law, params, n_steps, dt, g, small_angle, every, rec, events,
                   counts, final, failed):
    """Advance trajectories first .. first + _LANES - 1 in lockstep.

    The lanes are independent dependency chains: interleaving them hides the latency of
    sin and of the divisions (measured: 51 -> 31 ns per trajectory-step for pure RK4).
    """
    lanes = min(_LANES, x0.shape[0] - first)
    st = np.zeros((_LANES, _STATE_SIZE))
    theta, omega, r = np.zeros(_LANES), np.zeros(_LANES), np.zeros(_LANES)
    u, u_sum, next_change = np.zeros(_LANES), np.zeros(_LANES), np.zeros(_LANES)
    for j in range(lanes):
        theta[j], omega[j], r[j] = x0[first + j, 0], x0[first + j, 1], x0[first + j, 2]
        _law_init(law, params[first + j], st[j], theta[j], omega[j], r[j], g, dt)
    theta1, omega1, r1 = np.zeros(_LANES), np.zeros(_LANES), np.zeros(_LANES)
    u_count = 0
    for k in range(n_steps):
        sample = every > 0 and k % every == 0
        for j in range(lanes):  # the law and the recording: mostly skipped
            if k >= next_change[j]:
                u[j], next_change[j] = _law_update(law, params[first + j], st[j], k)
            if sample:
                _record(rec, first + j, k // every, theta[j], omega[j], r[j], u_sum[j],
                        u_count)
                u_sum[j] = 0.0
            u_sum[j] += u[j]
        for j in range(lanes):  # the RK4 steps: independent chains, interleaved
            theta1[j], omega1[j], r1[j] = _rk4_step(theta[j], omega[j], r[j], u[j], dt, g,
                                                    small_angle)
        for j in range(lanes):  # the events: rare
            if _crossed(theta[j], theta1[j]) or _crossed(omega[j], omega1[j]):
                _locate_events(first + j, k, dt, (theta[j], omega[j], r[j]),
                               (theta1[j], omega1[j], r1[j]), u[j], g, small_angle, law,
                               params[first + j], st[j], events, counts)
                next_change[j] = k + 1.0  # the law may have reacted
            theta[j], omega[j], r[j] = theta1[j], omega1[j], r1[j]
        u_count = 1 if sample else u_count + 1
    for j in range(lanes):
        i = first + j
        if every > 0:  # the last sample is the final state, holding the last step's speed
            _record(rec, i, rec.shape[1] - 1, theta[j], omega[j], r[j], u_sum[j], u_count)
            rec[i, rec.shape[1] - 1, 3] = u[j]
        final[i, 0], final[i, 1], final[i, 2] = theta[j], omega[j], r[j]
        failed[i] = _law_failed(law, st[j])


@njit(cache=True, parallel=True, fastmath=False)
def _advance_batch(x0, law, params, n_steps, dt, g, small_angle, every, rec, events, counts,
                   final, failed):
    groups = (x0.shape[0] + _LANES - 1) // _LANES
    for group in prange(groups):
        _advance_group(group * _LANES, x0, law, params, n_steps, dt, g, small_angle, every,
                       rec, events, counts, final, failed)


# ------------------------------------------------------------------------ python side
@dataclass(frozen=True)
class BatchResult:
    """Result of :func:`simulate_batch` for ``n`` trajectories.

    Attributes
    ----------
    t : ndarray, shape (m,)
        Recorded sample times, s (every ``record_every`` steps and the final time; empty
        when nothing is recorded).
    theta, omega, r : ndarray, shape (n, m)
        Recorded states: rad, rad/s, m.
    u : ndarray, shape (n, m)
        Mean cable speed over ``[t_j, t_{j+1})`` (m/s), so ``r[j+1] = r[j] + u[j] (t_{j+1} -
        t_j)``; with ``record_every = 1`` exactly the step's speed. The last sample holds
        the last step's speed.
    final : ndarray, shape (n, 3)
        Final ``[theta, omega, r]``.
    events : ndarray, shape (n, 2, capacity, 4)
        ``events[i, BOTTOM or TURN, j]`` = ``[t, theta, omega, r]`` at the j-th event,
        located on cubic Hermite interpolants inside the step.
    n_events : ndarray of int, shape (n, 2)
        Events that happened (may exceed ``capacity``: then only the first are stored).
    law_failed : ndarray of bool, shape (n,)
        The law could not be applied as specified (impulse slots exhausted).
    dt : float
        Step, s.
    n_steps : int
        Steps taken; the run ends at ``n_steps * dt``.
    """

    t: np.ndarray
    theta: np.ndarray
    omega: np.ndarray
    r: np.ndarray
    u: np.ndarray
    final: np.ndarray
    events: np.ndarray
    n_events: np.ndarray
    law_failed: np.ndarray
    dt: float
    n_steps: int

    def event_table(self, i: int, kind: int) -> np.ndarray:
        """Stored events of trajectory ``i`` of ``kind`` (``BOTTOM``/``TURN``), shape (j, 4)."""
        stored = min(int(self.n_events[i, kind]), self.events.shape[2])
        return self.events[i, kind, :stored]

    def trajectory(self, i: int) -> Trajectory:
        """Trajectory ``i`` as a :class:`models.reference.Trajectory`."""
        overflow = bool(np.any(self.n_events[i] > self.events.shape[2]))
        failed = bool(self.law_failed[i])
        message = "integration successful"
        if failed:
            message = "more impulses active at once than the kernel's slots"
        elif overflow:
            message = f"event capacity {self.events.shape[2]} exceeded: events truncated"
        return Trajectory(
            t=self.t, theta=self.theta[i], omega=self.omega[i], r=self.r[i], u=self.u[i],
            t_bottom=self.event_table(i, BOTTOM)[:, 0].copy(),
            t_turn=self.event_table(i, TURN)[:, 0].copy(),
            success=not (failed or overflow), message=message,
        )


def _check_initial_states(x0) -> np.ndarray:
    states = np.array(x0, dtype=float, ndmin=2)
    if states.ndim != 2 or states.shape[1] != 3 or states.shape[0] == 0:
        raise InputError(f"x0 must be [theta, omega, r] or an (n, 3) array, got {states.shape}")
    for i, (theta, omega, r) in enumerate(states.tolist()):  # floats: clean messages
        label = "" if states.shape[0] == 1 else f"x0[{i}] "
        check_angle(f"{label}theta(0)", theta)
        check_finite(f"{label}omega(0)", omega)
        check_positive(f"{label}r(0)", r)
    return states


def _step_count(duration: float, dt: float) -> int:
    duration = check_positive("duration", duration)
    dt = check_positive("dt", dt)
    return whole_steps("duration", duration, dt)


def _default_capacity(states: np.ndarray, duration: float, g: float) -> int:
    # twice the quarter-swings of the shortest initial length, plus slack
    quarter = 0.5 * math.pi * math.sqrt(float(np.min(states[:, 2])) / g)
    return int(2 * duration / quarter) + 16


def simulate_batch(
    x0,
    duration: float,
    law: int,
    law_params,
    *,
    g: float = G,
    small_angle: bool = False,
    dt: float = 1e-3,
    record_every: int = 1,
    event_capacity: int | None = None,
) -> BatchResult:
    """Advance ``n`` trajectories with RK4 at a fixed step, in parallel.

    Parameters
    ----------
    x0 : array_like, shape (3,) or (n, 3)
        Initial ``[theta (rad), omega (rad/s), r (m)]`` per trajectory.
    duration : float
        Horizon, s; a multiple of ``dt``.
    law : int
        ``LAW_CONSTANT`` or ``LAW_IMPULSE``.
    law_params : array_like, shape (k,) or (n, k), k <= 5
        Parameters of the law per trajectory (see the law's constant); one row is
        broadcast to every trajectory.
    g : float
        Gravity, m/s^2.
    small_angle : bool
        Linearised model (``sin theta -> theta``).
    dt : float
        Step, s.
    record_every : int
        Record the state every this many steps (0: record nothing, only the final states,
        the events and the counts are returned).
    event_capacity : int, optional
        Events stored per kind and trajectory (0: count only). Default: twice the number
        of quarter-swings of the shortest initial length in ``duration``.

    Returns
    -------
    BatchResult
    """
    states = _check_initial_states(x0)
    n_steps = _step_count(duration, dt)
    g = check_positive("g", g)
    every = check_int_range("record_every", record_every, 0)
    if law not in (LAW_CONSTANT, LAW_IMPULSE):
        raise InputError(f"law must be LAW_CONSTANT or LAW_IMPULSE, got {law!r}")
    params = _law_param_rows(law_params, states.shape[0])
    capacity = (_default_capacity(states, duration, g) if event_capacity is None
                else check_int_range("event_capacity", event_capacity, 0))
    steps = _sample_steps(n_steps, every)
    n = states.shape[0]
    rec = np.zeros((n, steps.size, 4))
    events = np.full((n, 2, capacity, 4), np.nan)
    counts = np.zeros((n, 2), dtype=np.int64)
    final = np.zeros((n, 3))
    failed = np.zeros(n, dtype=np.bool_)
    _advance_batch(states, np.int64(law), params, np.int64(n_steps), float(dt), float(g),
                   bool(small_angle), np.int64(every), rec, events, counts, final, failed)
    return BatchResult(
        t=steps * dt, theta=rec[:, :, 0], omega=rec[:, :, 1], r=rec[:, :, 2], u=rec[:, :, 3],
        final=final, events=events, n_events=counts, law_failed=failed, dt=float(dt),
        n_steps=n_steps,
    )


def _law_param_rows(law_params, n: int) -> np.ndarray:
    rows = np.array(law_params, dtype=float, ndmin=2)
    if rows.ndim != 2 or rows.shape[1] > _N_LAW_PARAMS or rows.shape[0] not in (1, n):
        raise InputError(f"law_params must be (k,) or ({n}, k) with k <= {_N_LAW_PARAMS}, "
                         f"got shape {rows.shape}")
    if not np.all(np.isfinite(rows)):
        raise InputError("law_params must be finite")
    padded = np.zeros((n, _N_LAW_PARAMS))
    padded[:, : rows.shape[1]] = rows
    return padded


def _sample_steps(n_steps: int, every: int) -> np.ndarray:
    if every == 0:
        return np.zeros(0, dtype=np.int64)
    steps = np.arange(0, n_steps, every, dtype=np.int64)
    return np.append(steps, n_steps)


def simulate_constant_speed(
    x0,
    duration: float,
    cable_speed: float,
    *,
    g: float = G,
    small_angle: bool = False,
    dt: float = 1e-3,
    record_every: int = 1,
) -> Trajectory:
    """One trajectory under uniform lengthening ``r(t) = r(0) + cable_speed * t``.

    Parameters
    ----------
    x0 : array_like, shape (3,)
        Initial ``[theta (rad), omega (rad/s), r (m)]``.
    duration : float
        Horizon, s (a multiple of ``dt``).
    cable_speed : float
        Constant r', m/s; the length must stay positive over the run.
    g, small_angle, dt, record_every
        As in :func:`simulate_batch` (``record_every`` >= 1 here).

    Returns
    -------
    Trajectory
    """
    states = _check_initial_states(x0)
    speed = check_finite("cable_speed", cable_speed)
    if states.shape[0] != 1:
        raise InputError(f"x0 must be one state [theta, omega, r], got shape {states.shape}")
    if states[0, 2] + speed * duration <= 0:
        raise InputError(f"cable_speed={cable_speed!r} makes the length non-positive "
                         f"before t={duration!r} s")
    check_int_range("record_every", record_every, 1)
    batch = simulate_batch(states, duration, LAW_CONSTANT, [speed], g=g,
                           small_angle=small_angle, dt=dt, record_every=record_every)
    return batch.trajectory(0)


KERNEL_MODULES = ("models.fastsim", "models.fastmap", "models.floquet", "models.finite_amplitude",
                  "models.poe")
"""Modules whose numba kernels are compiled on first use and cached on disk."""


def uncached_kernels(modules: tuple[str, ...] = KERNEL_MODULES) -> list[str]:
    """Names of the numba kernels in ``modules`` that have no valid on-disk cache, so that
    their first call compiles them (seconds each; a caller can say so beforehand).

    Reads numba's cache index (written beside the source, or in ``NUMBA_CACHE_DIR``) as
    numba itself does: an index made for other source (its stamp differs) counts as
    absent. Returns [] if numba's cache cannot be inspected.
    """
    missing, seen = [], set()
    for name in modules:
        module = importlib.import_module(name)
        for attr, value in vars(module).items():
            if id(value) in seen:  # imported from another kernel module
                continue
            seen.add(id(value))
            cache = getattr(value, "_cache", None)
            index = getattr(getattr(cache, "_cache_file", None), "_load_index", None)
            if index is None:
                continue
            try:
                if not index():
                    missing.append(f"{name}.{attr}")
            except Exception:  # numba's private cache layout changed: cannot tell
                return []
    return missing
