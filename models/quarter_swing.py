"""One quarter swing under a phase-windowed cable law, and its table over amplitude and
length (numba).

A quarter swing runs from an extreme (omega = 0) to the bottom (theta = 0) -- a
*downswing* -- or from the bottom to the next extreme -- an *upswing*. The law pulls the
cable in at full speed while the swing's quarter phase is below ``pull_window`` (near the
bottom), lets it out at full speed while the phase is above ``1 - let_window`` (near the
extreme) and moves it at ``coast`` m/s in between. The phase is read from the state, with
the amplitude that the angular energy implies (``phase = (2/pi) arcsin(|theta| / A)``,
``A = arccos(1 - E / (g r))``), and the law moves on from one window to the next once per
quarter, never back (so a phase that jumps when u changes E cannot make it chatter).
Without a stroke budget the windows fill the quarter (``pull_window + let_window = 1``):
one switch per quarter, the shape of the unbudgeted optima.

These maps are the steps of the dynamic programme over quarter swings in
:mod:`ocp.global_search`. The dynamics are :func:`models.fastsim.rhs_numba` (checked
against the symbolic :func:`models.dynamics.pendulum_rhs`), integrated by classical RK4 at
a fixed step, with the quarter's end located by linear interpolation inside the last step:
the table need only rank strategies, not verify them.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from models.fastsim import amplitude_numba, energy_numba, rhs_numba

__all__ = ["quarter_swing", "quarter_swing_table", "windowed_speeds", "swing_amplitude",
           "QUARTER_FIELDS"]

QUARTER_FIELDS = ("amplitude", "length", "duration", "stroke")
"""What :func:`quarter_swing_table` tabulates at the end of each quarter (rad, m, s, m)."""

_MAX_STEPS = 10_000_000

STEPS_PER_QUARTER = 32
"""RK4 steps per small-angle quarter period in the table (the phase, read from acos and
asin every step, costs more than the step itself): the end state to about 1e-5, enough to
rank the actions."""


@njit(cache=True)
def _rk4(theta, omega, r, u, dt, g):
    half = 0.5 * dt
    a1, b1, _ = rhs_numba(theta, omega, r, u, g, False)
    a2, b2, _ = rhs_numba(theta + half * a1, omega + half * b1, r + half * u, u, g, False)
    a3, b3, _ = rhs_numba(theta + half * a2, omega + half * b2, r + half * u, u, g, False)
    a4, b4, _ = rhs_numba(theta + dt * a3, omega + dt * b3, r + dt * u, u, g, False)
    return (theta + dt / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4),
            omega + dt / 6.0 * (b1 + 2.0 * b2 + 2.0 * b3 + b4), r + dt * u)


@njit(cache=True)
def swing_amplitude(theta, omega, r, g):
    """``2 arcsin(sqrt(E / (2 g r)))`` (= ``arccos(1 - E / (g r))``), rad; pi once the angular
    energy exceeds ``2 g r``."""
    return amplitude_numba(energy_numba(theta, omega, r, g), r, g)


@njit(cache=True)
def _longest_quarter(r, g):
    """Ten small-angle quarters at the starting length: a swing whose quarter takes longer
    is at the separatrix (or going round), where a turning point may never come."""
    return 5.0 * math.pi * math.sqrt(r / g)


@njit(cache=True)
def _phase(theta, omega, r, g):
    amplitude = swing_amplitude(theta, omega, r, g)
    if amplitude <= 0.0:
        return 0.0
    return 2.0 / math.pi * math.asin(min(abs(theta) / amplitude, 1.0))


@njit(cache=True)
def _speed(window, downswing, pull_speed, let_speed, coast):
    """Cable speed in window 0, 1, 2 of the quarter (down: let, coast, pull; up: pull,
    coast, let)."""
    if window == 1:
        return coast
    if (window == 0) == downswing:
        return let_speed
    return -pull_speed


@njit(cache=True)
def _next_window(window, downswing, phase, pull_window, let_window):
    if downswing:
        if window == 0 and phase <= 1.0 - let_window:
            window = 1
        if window == 1 and phase < pull_window:
            window = 2
    else:
        if window == 0 and phase >= pull_window:
            window = 1
        if window == 1 and phase > 1.0 - let_window:
            window = 2
    return window


@njit(cache=True)
def _law(theta, omega, r, window, downswing, pull_window, let_window, pull_speed, let_speed,
         coast, g, min_length, max_length):
    """The window the swing is in now, and its cable speed (0 at a length bound)."""
    window = _next_window(window, downswing, _phase(theta, omega, r, g), pull_window,
                          let_window)
    u = _speed(window, downswing, pull_speed, let_speed, coast)
    if (r <= min_length and u < 0.0) or (r >= max_length and u > 0.0):
        u = 0.0
    return window, u


@njit(cache=True)
def quarter_swing(theta, omega, r, downswing, pull_window, let_window, pull_speed, let_speed,
                  coast, g, dt, min_length, max_length, time_left):
    """Advance one quarter swing (or until ``time_left`` runs out).

    Parameters
    ----------
    theta, omega, r : float
        State at the start (rad, rad/s, m).
    downswing : bool
        The quarter runs to the bottom (else to the next extreme).
    pull_window, let_window : float
        Phase windows of pull-in (near the bottom) and let-out (near the extreme).
    pull_speed, let_speed, coast : float
        m/s (u = -pull_speed, +let_speed, coast).
    g, dt : float
        Gravity (m/s^2), RK4 step (s).
    min_length, max_length : float
        The cable stops at these lengths (m).
    time_left : float
        Stop after this long (s).

    Returns
    -------
    theta, omega, r, duration, stroke : float
        End state, time taken (s) and cable travel (m). A quarter that goes over the top
        (``|theta| >= pi``) or lasts ten small-angle quarters ends there, unfinished.
    """
    t, stroke, window = 0.0, 0.0, 0
    time_left = min(time_left, _longest_quarter(r, g))
    for _ in range(_MAX_STEPS):
        window, u = _law(theta, omega, r, window, downswing, pull_window, let_window,
                         pull_speed, let_speed, coast, g, min_length, max_length)
        step = min(dt, time_left - t)
        if step <= 0.0 or abs(theta) >= math.pi:  # out of time, or over the top
            break
        th1, om1, r1 = _rk4(theta, omega, r, u, step, g)
        before, after = (theta, th1) if downswing else (omega, om1)
        if before != 0.0 and before * after <= 0.0:
            s = before / (before - after)
            return (theta + s * (th1 - theta), omega + s * (om1 - omega), r + s * (r1 - r),
                    t + s * step, stroke + abs(u) * s * step)
        theta, omega, r = th1, om1, r1
        t += step
        stroke += abs(u) * step
    return theta, omega, r, t, stroke


@njit(cache=True)
def windowed_speeds(theta, omega, r, downswing, pull_window, let_window, pull_speed,
                    let_speed, coast, g, dt, min_length, max_length, time_left, speeds):
    """As :func:`quarter_swing`, writing the cable speed of every step into ``speeds``
    (length at least ``time_left / dt + 1``); returns the end state, the duration and the
    number of steps written."""
    t, n, window = 0.0, 0, 0
    for _ in range(_MAX_STEPS):
        window, u = _law(theta, omega, r, window, downswing, pull_window, let_window,
                         pull_speed, let_speed, coast, g, min_length, max_length)
        step = min(dt, time_left - t)
        if step <= 1e-12 or n >= speeds.size:
            break
        th1, om1, r1 = _rk4(theta, omega, r, u, step, g)
        speeds[n] = u
        n += 1
        before, after = (theta, th1) if downswing else (omega, om1)
        theta, omega, r = th1, om1, r1
        t += step
        if before != 0.0 and before * after <= 0.0:
            break
    return theta, omega, r, t, n


@njit(cache=True, parallel=True)
def quarter_swing_table(amplitudes, lengths, pull_windows, let_windows, pull_speed, let_speed,
                        coast, g, dt, min_length, max_length):
    """Every quarter swing of the grid.

    Parameters
    ----------
    amplitudes, lengths : ndarray
        Swing amplitude (rad) and cable length (m) at the start of the quarter: a downswing
        starts at the extreme ``theta = A, omega = 0``, an upswing at the bottom with the
        angular energy of amplitude A.
    pull_windows, let_windows : ndarray, shape (K,)
        The K actions.
    pull_speed, let_speed, coast, g, min_length, max_length : float
        As in :func:`quarter_swing`.
    dt : float
        Largest RK4 step, s (shorter where a quarter has fewer than
        :data:`STEPS_PER_QUARTER` of them).

    Returns
    -------
    ndarray, shape (2, nA, nR, K, 4)
        ``[down/up, amplitude, length, action]`` -> amplitude (rad), length (m), duration
        (s) and stroke (m) at the quarter's end (:data:`QUARTER_FIELDS`).
    """
    n_a, n_r, n_k = amplitudes.size, lengths.size, pull_windows.size
    out = np.zeros((2, n_a, n_r, n_k, 4))
    for index in prange(n_a * n_r):  # every cell on its own: both cores, the same bits
        i, j = index // n_r, index % n_r
        a, r0 = amplitudes[i], lengths[j]
        # at most dt, and at least STEPS_PER_QUARTER steps per small-angle quarter
        step = min(dt, 0.5 * math.pi * math.sqrt(r0 / g) / STEPS_PER_QUARTER)
        speed_at_bottom = 2.0 * math.sin(0.5 * a) * math.sqrt(g / r0)  # E = 2 g r sin^2(a/2)
        for k in range(n_k):
            for kind in range(2):
                down = kind == 0
                th, om, r, d, s = quarter_swing(
                    a if down else 0.0, 0.0 if down else speed_at_bottom, r0, down,
                    pull_windows[k], let_windows[k], pull_speed, let_speed, coast, g, step,
                    min_length, max_length, 1e9)
                out[kind, i, j, k, 0] = swing_amplitude(th, om, r, g)
                out[kind, i, j, k, 1] = r
                out[kind, i, j, k, 2] = d
                out[kind, i, j, k, 3] = s
    return out
