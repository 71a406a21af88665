"""Final states of many switched runs: sixth-order steps aligned with the switches (numba).

The energy map of the impulse heuristic (paper fig. 8) needs only the final state of each
run, and the cable speed is piecewise constant: it switches on the start-grid ticks
``k dt`` where an impulse starts or ends (:mod:`models.heuristic`, rule 5). Between two
switches the right-hand side is smooth, so a high-order one-step scheme with steps far
longer than the tick is accurate, provided no step straddles a switch. This kernel:

1. asks the law for the cable speed and its next switch tick, exactly as the 1-ms kernel
   of :mod:`models.fastsim` does (the same numba law functions: the rule is unchanged);
2. steps from tick to tick with Butcher's sixth-order, seven-stage Runge-Kutta method
   (:mod:`models.rk6`),
   at most ``max_ticks`` ticks per step and never past the next switch;
3. when a step contains a bottom crossing or a turning point, takes it again: a step to
   one tick before the event (estimated on the cubic Hermite interpolant of the long step),
   then one-tick steps until the event, which is located and reported to the law on the
   one-tick step exactly as in :mod:`models.fastsim` (cubic Hermite interpolants, the
   law's reaction from the next tick on).

So the law sees the events in the same one-tick step, and impulses start on the same
ticks, as with the 1-ms RK4 kernel; only the integration between switches differs.
Measured on the 300-s maps (``benchmarks/bench_energy_map.py``): against the 1-ms RK4 map
at most 4.2e-10 relative in E(T)/E(0) over all 41 x 41 cells and 3.3e-7 over all
101 x 101 (two cells above 1e-8, where one kernel or the other, one each, starts an impulse
a tick apart: the start grid makes the map discontinuous in the event times); against
scipy's DOP853 (rtol 1e-12, the same start grid) 4.0e-10 on 8 sampled cells. With
``max_ticks`` = 80 the 41 x 41 map already has 6 cells off by 1e-6 to 1e-5.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from models.checks import InputError, check_int_range, check_positive, whole_steps
from models.dynamics import G
from models.fastsim import (
    _STATE_SIZE,
    LAW_CONSTANT,
    LAW_IMPULSE,
    _check_initial_states,
    _crossed,
    _hermite_root,
    _law_failed,
    _law_init,
    _law_update,
    _locate_events,
    rhs_numba,
)
from models.rk6 import rk6_pendulum_step

__all__ = ["MAX_TICKS", "final_states"]

MAX_TICKS = 50
"""Default longest step, in ticks of the start grid (50 ms at dt = 1 ms); see the module
docstring for the measured accuracy, ``tests/test_fastmap.py`` for the checks."""


@njit(cache=True, fastmath=False)
def rk6_step(theta, omega, r, u, h, g):
    """One step of :func:`models.rk6.rk6_pendulum_step` at constant cable speed ``u``.

    Returns the new ``(theta, omega, r)`` (rad, rad/s, m) after ``h`` seconds; ``r`` is
    exact (``r + u h``), and ``omega' = (-2 u omega - g sin theta) / r`` at each node.
    """
    i0 = 1.0 / r
    i13 = 1.0 / (r + h * u / 3.0)
    i23 = 1.0 / (r + 2.0 * h * u / 3.0)
    i12 = 1.0 / (r + 0.5 * h * u)
    i1 = 1.0 / (r + h * u)
    two_u = -2.0 * u
    theta_new, omega_new = rk6_pendulum_step(
        theta, omega, h, two_u * i0, -g * i0, two_u * i13, -g * i13, two_u * i23, -g * i23,
        two_u * i12, -g * i12, two_u * i1, -g * i1)
    return theta_new, omega_new, r + h * u


@njit(cache=True, fastmath=False)
def _event_tick(k, ticks, x0, x1, u, dt, g):
    """Tick index of the one-tick step that should hold the first event of a long step.

    Estimated on the cubic Hermite interpolants of the long step (theta with slopes omega,
    omega with slopes omega'); one tick earlier as a margin for the estimate's error.
    """
    h = ticks * dt
    s = 1.0
    if _crossed(x0[0], x1[0]):
        s = min(s, _hermite_root(x0[0], x1[0], x0[1], x1[1], h))
    if _crossed(x0[1], x1[1]):
        a0 = rhs_numba(x0[0], x0[1], x0[2], u, g, False)[1]
        a1 = rhs_numba(x1[0], x1[1], x1[2], u, g, False)[1]
        s = min(s, _hermite_root(x0[1], x1[1], a0, a1, h))
    return max(k, min(k + ticks - 1, int(math.floor(k + s * ticks)) - 1))


@njit(cache=True, fastmath=False)
def _to_event(i, k, k_end, x, u, law, p, st, dt, g, events, counts):
    """From tick ``k`` (state ``x``), one-tick steps until an event or tick ``k_end``.

    Returns the tick reached and its state; an event found is reported to the law.
    """
    theta, omega, r = x
    while k < k_end:
        theta1, omega1, r1 = rk6_step(theta, omega, r, u, dt, g)
        if _crossed(theta, theta1) or _crossed(omega, omega1):
            _locate_events(i, k, dt, (theta, omega, r), (theta1, omega1, r1), u, g, False,
                           law, p, st, events, counts)
            return k + 1, theta1, omega1, r1
        theta, omega, r = theta1, omega1, r1
        k += 1
    return k, theta, omega, r


@njit(cache=True, fastmath=False)
def _advance_one(i, x0, law, p, n_ticks, dt, g, max_ticks, events, counts, final, failed):
    st = np.zeros(_STATE_SIZE)
    theta, omega, r = x0[i, 0], x0[i, 1], x0[i, 2]
    _law_init(law, p, st, theta, omega, r, g, dt)
    k, u, next_change = 0, 0.0, 0.0
    while k < n_ticks:
        if k >= next_change:
            u, next_change = _law_update(law, p, st, k)
        k_end = min(k + max_ticks, n_ticks)
        if next_change < k_end:
            k_end = int(next_change)
        theta1, omega1, r1 = rk6_step(theta, omega, r, u, (k_end - k) * dt, g)
        if _crossed(theta, theta1) or _crossed(omega, omega1):
            x = (theta, omega, r)
            k_event = _event_tick(k, k_end - k, x, (theta1, omega1, r1), u, dt, g)
            if k_event > k:  # no event before k_event: one step there
                x = rk6_step(theta, omega, r, u, (k_event - k) * dt, g)
                if _crossed(theta, x[0]) or _crossed(omega, x[1]):  # estimate too late
                    k_event, x = k, (theta, omega, r)
            k, theta, omega, r = _to_event(i, k_event, k_end, x, u, law, p, st, dt, g,
                                           events, counts)
            next_change = min(next_change, float(k))  # the law may have reacted
        else:
            k, theta, omega, r = k_end, theta1, omega1, r1
    final[i, 0], final[i, 1], final[i, 2] = theta, omega, r
    failed[i] = _law_failed(law, st)


@njit(cache=True, parallel=True, fastmath=False)
def _advance_all(x0, law, params, n_ticks, dt, g, max_ticks, events, counts, final, failed):
    for i in prange(x0.shape[0]):
        _advance_one(i, x0, law, params[i], n_ticks, dt, g, max_ticks, events, counts, final,
                     failed)


def final_states(x0, duration: float, law: int, law_params, *, g: float = G,
                 dt: float = 1e-3, max_ticks: int = MAX_TICKS) -> tuple[np.ndarray, np.ndarray]:
    """Final states of ``n`` runs of a cable-speed law, by steps aligned with its switches.

    Parameters
    ----------
    x0 : array_like, shape (n, 3)
        Initial ``[theta (rad), omega (rad/s), r (m)]`` per run.
    duration : float
        Horizon, s; a multiple of ``dt``.
    law : int
        ``models.fastsim.LAW_CONSTANT`` or ``LAW_IMPULSE``.
    law_params : array_like, shape (n, 5)
        One parameter row per run (:func:`models.heuristic.impulse_law_row`).
    g : float
        Gravity, m/s^2.
    dt : float
        Start grid (tick) of the law, s: switches and events are resolved on it, as in
        :func:`models.fastsim.simulate_batch` with the same ``dt``.
    max_ticks : int
        Longest step, in ticks.

    Returns
    -------
    final : ndarray, shape (n, 3)
        ``[theta, omega, r]`` at ``duration``.
    law_failed : ndarray of bool, shape (n,)
        The law could not be applied as specified (impulse slots exhausted).
    """
    states = _check_initial_states(x0)
    params = np.array(law_params, dtype=float, ndmin=2)
    if states.ndim != 2 or states.shape[1] != 3 or params.shape != (states.shape[0], 5):
        raise InputError(f"x0 must be (n, 3) and law_params (n, 5), got {states.shape} and "
                         f"{params.shape}")
    if law not in (LAW_CONSTANT, LAW_IMPULSE):
        raise InputError(f"law must be LAW_CONSTANT or LAW_IMPULSE, got {law!r}")
    dt = check_positive("dt", dt)
    n_ticks = whole_steps("duration", check_positive("duration", duration), dt)
    max_ticks = check_int_range("max_ticks", max_ticks, 1)
    n = states.shape[0]
    final, failed = np.zeros((n, 3)), np.zeros(n, dtype=np.bool_)
    events, counts = np.zeros((n, 2, 0, 4)), np.zeros((n, 2), dtype=np.int64)
    _advance_all(states, np.int64(law), params, np.int64(n_ticks), float(dt),
                 float(check_positive("g", g)), np.int64(max_ticks), events, counts, final,
                 failed)
    return final, failed
