"""The global stage: a dynamic programme over quarter swings finds the optimum's shape.

The NLP of the optimal forcing has many local optima -- one per number and placement of
strokes, and per how far the cable is first shortened -- and a local solver started from a
guess lands in the basin of that guess. The shape of the best optimum is decided by slow
variables: the swing's amplitude A, the cable length r and the time left. This module
optimises over them directly.

The programme
-------------
- Stages are quarter swings (extreme to bottom, bottom to extreme). The state at the start
  of a quarter is ``(t, A, r)`` and which kind of quarter comes next.
- An action is a phase-windowed law for the quarter (:mod:`models.quarter_swing`): without
  a stroke budget, one switch phase s (pull in below s, let out above, at full speed);
  with a budget, a pull window and a let window, coasting in between.
- The quarter maps come from the exact dynamics, tabulated on a grid of (A, r) for every
  action (:func:`models.quarter_swing.quarter_swing_table`); the value between grid
  points is interpolated (trilinear in t, ln A, ln r).
- The value is ``ln(E(T)/E(0))`` minus a penalty on a final length outside its bounds;
  turning points beyond the amplitude a taut cable allows (tension ``g cos A >=
  min_tension``) or beyond ``max_angle`` are not admitted.
- With a stroke budget the cable travel is priced (``- price * stroke``, a Lagrangian
  relaxation of the budget) and the price is bisected until the planned travel fits.

The plan is then played out *in closed loop* on the exact dynamics (each quarter's action
chosen from the value function at the state actually reached), which gives the cable
speed u(t) that starts the collocation. What the programme decides is the shape: how far
to shorten the cable, when to let it back out, where to stroke; collocation and the
switching-time stage make it exact.

The kernels run on one thread: the study's sweep already runs one solve per core, and
numba's threads on a loaded machine made one plan 5 to 70 times slower (measured: the
default problem's plan 5 s against 1 s single-threaded, a budgeted one 71 s).

Measured on the default problem (60 s, no budget): the plan shortens the cable to 1.6 m
in the first 22 s, pumps to 90 degrees there, then lets the cable out while pumping at
the tension limit; collocation from it on 400 intervals reaches 78.19 in 88 IPOPT
iterations (the earlier hand-picked multi-start: 47.85; an independent multi-start
reported in the issue: 78.05).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace

import numpy as np
from numba import njit, prange

from models.dynamics import amplitude_from_energy, angular_energy
from models.fastsim import amplitude_numba, energy_numba
from models.quarter_swing import quarter_swing, quarter_swing_table, windowed_speeds
from ocp.forked import idle_cores
from ocp.problem import Problem

__all__ = ["QuarterSwingProgramme", "Plan", "plan_forcing", "largest_turning_amplitude"]

LARGEST_LOG = math.log(np.finfo(float).max)
"""Largest ln-value whose exponential is a finite float."""


@dataclass(frozen=True)
class QuarterSwingProgramme:
    """The dynamic programme's grids (the method of the global stage).

    Attributes
    ----------
    amplitudes, lengths : int
        Grid points in ln A and (at most) in ln r: a short horizon, whose lengths span
        less, gets one point per ``length_spacing`` of ln r (at least 8).
    time_steps : int
        Grid steps over the horizon, at most: one per half of the small-angle quarter at
        the shortest reachable length (at least 20).
    switch_phases : int
        Actions without a stroke budget: switch phases ``linspace(0, 1, switch_phases)``.
    windows : tuple of float
        Actions with a budget: every (pull window, let window) pair of these.
    rk4_step : float
        Step of the quarter-swing tables and of the closed-loop play-out, s.
    penalty : float
        ln-gain lost per unit of relative violation of the final-length bounds.
    price_steps : int
        Bisection steps on the stroke price.
    """

    amplitudes: int = 30
    lengths: int = 30
    time_steps: int = 200
    switch_phases: int = 21
    windows: tuple[float, ...] = (0.0, 0.1, 0.25, 0.5)
    rk4_step: float = 0.01
    penalty: float = 20.0
    price_steps: int = 6
    length_spacing: float = 0.1


@dataclass(frozen=True)
class Plan:
    """A cable-speed history planned by the programme.

    Attributes
    ----------
    label : str
    t : ndarray, shape (n + 1,)
        Times, s; ``u[k]`` holds on ``[t[k], t[k+1])``.
    u : ndarray, shape (n,)
        Cable speed, m/s.
    predicted_gain : float
        ``exp`` of the programme's value at the start (its own estimate of E(T)/E(0)).
    stroke : float
        Cable travel of the play-out, m.
    price : float
        Stroke price used (0 without a budget), ln-gain per m.
    wall_s : float
    """

    label: str
    t: np.ndarray
    u: np.ndarray
    predicted_gain: float
    stroke: float
    price: float
    wall_s: float


def largest_turning_amplitude(problem: Problem) -> float:
    """The largest amplitude a turning point may have, rad: ``arccos(min_tension / g)``
    for a cable (pi/2 when it must stay taut), and at most ``max_angle``; just below pi for
    a rigid rod (the programme plans swings, not full turns)."""
    lim, g = problem.limits, problem.pendulum.g
    largest = math.pi * (1 - 1e-3)
    if math.isfinite(lim.min_tension):
        largest = min(largest, math.acos(max(-1.0, min(1.0, lim.min_tension / g))))
    return min(largest, lim.max_angle)


# --------------------------------------------------------------------------- kernels
@njit(cache=True)
def _locate(first, step, n, x):
    f = (x - first) / step
    if f <= 0.0:
        return 0, 0.0
    if f >= n - 1:
        return n - 2, 1.0
    i = min(int(f), n - 2)
    return i, f - i


@njit(cache=True)
def _interpolate(values, t_grid, log_a, log_r, t, a, r):
    """Trilinear interpolation of ``values[t, ln A, ln r]`` on uniform grids."""
    i, fi = _locate(t_grid[0], t_grid[1] - t_grid[0], t_grid.size, t)
    j, fj = _locate(log_a[0], log_a[1] - log_a[0], log_a.size, math.log(max(a, 1e-300)))
    k, fk = _locate(log_r[0], log_r[1] - log_r[0], log_r.size, math.log(r))
    total = 0.0
    for di in range(2):
        wi = fi if di else 1.0 - fi
        for dj in range(2):
            wj = fj if dj else 1.0 - fj
            for dk in range(2):
                wk = fk if dk else 1.0 - fk
                total += wi * wj * wk * values[i + di, j + dj, k + dk]
    return total


@njit(cache=True)
def _best_action(table, t_grid, log_a, log_r, largest, terminal, price, after, kind, ti, i,
                 j):
    """The value at ``(kind, t_grid[ti], A_i, r_j)``: the best of coasting out the time left
    and every action's quarter, valued at its end on ``after`` (the other kind's values)."""
    best = terminal[i, j]  # coast out the time left
    for k in range(table.shape[3]):
        a1, r1 = table[kind, i, j, k, 0], table[kind, i, j, k, 1]
        t1 = t_grid[ti] + table[kind, i, j, k, 2]
        if t1 > t_grid[-1] or (kind == 1 and a1 > largest):
            continue
        # a quarter shorter than a grid step ends before the next node: read the value
        # there, never the row being computed (its cells are not all written yet)
        v = _interpolate(after, t_grid, log_a, log_r, max(t1, t_grid[ti + 1]), a1, r1) \
            - price * table[kind, i, j, k, 3]
        best = max(best, v)
    return best


@njit(cache=True)
def _fill_row(values, table, t_grid, log_a, log_r, largest, terminal, price, ti, kind):
    n_r = terminal.shape[1]
    for index in range(terminal.size):
        values[kind, ti, index // n_r, index % n_r] = _best_action(
            table, t_grid, log_a, log_r, largest, terminal, price, values[1 - kind], kind,
            ti, index // n_r, index % n_r)


@njit(cache=True, parallel=True)
def _fill_row_on_cores(values, table, t_grid, log_a, log_r, largest, terminal, price, ti,
                       kind):
    """:func:`_fill_row` with the row's cells shared among the cores (the same bits: every
    cell on its own)."""
    n_r = terminal.shape[1]
    for index in prange(terminal.size):
        values[kind, ti, index // n_r, index % n_r] = _best_action(
            table, t_grid, log_a, log_r, largest, terminal, price, values[1 - kind], kind,
            ti, index // n_r, index % n_r)


@njit(cache=True)
def _backward(table, t_grid, log_a, log_r, largest, terminal, price, on_cores):
    """Value ``V[kind, t, A, r]`` (kind 0: at an extreme, a downswing next; 1: at the
    bottom, an upswing next) by backward induction over the time grid; each time row's
    cells shared among the cores if ``on_cores`` (only on idle cores: the many short
    parallel loops each wait for the slowest thread, which on a busy core made the pass
    6 times slower)."""
    n_a, n_r = terminal.shape
    # zeros, not np.empty: the row being computed is read with weight zero (or a rounding
    # error of it) at the next node, and must not hold what the last plan left in memory
    values = np.zeros((2, t_grid.size, n_a, n_r))
    values[0, t_grid.size - 1] = terminal
    values[1, t_grid.size - 1] = terminal
    for ti in range(t_grid.size - 2, -1, -1):
        for kind in range(2):
            if on_cores:
                _fill_row_on_cores(values, table, t_grid, log_a, log_r, largest, terminal,
                                   price, ti, kind)
            else:
                _fill_row(values, table, t_grid, log_a, log_r, largest, terminal, price, ti,
                          kind)
    return values


@njit(cache=True)
def _terminal_value(theta, omega, r, g, energy0, r_low, r_high, penalty, sign):
    energy = energy_numba(theta, omega, r, g)
    miss = max(0.0, r_low - r) + max(0.0, r - r_high)
    return sign * math.log(max(energy, 1e-300) / energy0) - penalty * miss / r_low


@njit(cache=True)
def _play_out(values, t_grid, log_a, log_r, pulls, lets, x0, downswing0, horizon, pull_speed,
              let_speed, coast, g, dt, min_length, max_length, largest, price, energy0,
              r_low, r_high, penalty, sign, speeds):
    """Closed-loop play-out of the programme from ``x0``: per quarter, the action whose
    exactly simulated end state has the best value; in the last quarter, the one whose
    state at T does. Returns the number of speeds written and the cable travel."""
    theta, omega, r = x0[0], x0[1], x0[2]
    t, n, down, travel = 0.0, 0, downswing0, 0.0
    while horizon - t > 1e-9 and n < speeds.size:
        kind = 0 if down else 1
        best, choice = -1e300, 0
        for k in range(pulls.size):
            th, om, r1, d, s = quarter_swing(theta, omega, r, down, pulls[k], lets[k],
                                             pull_speed, let_speed, coast, g, dt,
                                             min_length, max_length, horizon - t)
            if t + d >= horizon - 1e-9:
                v = _terminal_value(th, om, r1, g, energy0, r_low, r_high, penalty, sign)
            else:
                from_a = _amplitude(th, om, r1, g)
                if kind == 1 and from_a > largest:
                    continue
                v = _interpolate(values[1 - kind], t_grid, log_a, log_r, t + d, from_a, r1)
            v -= price * s
            if v > best:
                best, choice = v, k
        theta, omega, r, d, written = windowed_speeds(
            theta, omega, r, down, pulls[choice], lets[choice], pull_speed, let_speed, coast,
            g, dt, min_length, max_length, horizon - t, speeds[n:])
        for m in range(n, n + written):
            travel += abs(speeds[m]) * dt
        n += written
        t += d
        down = not down
    return n, travel


@njit(cache=True)
def _amplitude(theta, omega, r, g):
    return amplitude_numba(energy_numba(theta, omega, r, g), r, g)


# ---------------------------------------------------------------------------- driver
def _actions(problem: Problem, programme: QuarterSwingProgramme) -> tuple[np.ndarray, np.ndarray]:
    if problem.limits.has_stroke_budget or problem.objective.kind == "min_stroke":
        pairs = [(p, q) for p in programme.windows for q in programme.windows if p + q <= 1.0]
        return np.array([p for p, _ in pairs]), np.array([q for _, q in pairs])
    phases = np.linspace(0.0, 1.0, programme.switch_phases)
    return phases, 1.0 - phases


def _grids(problem: Problem, programme: QuarterSwingProgramme, largest: float):
    pend, lim, T = problem.pendulum, problem.limits, problem.horizon.duration
    a0 = float(amplitude_from_energy(pend.initial_energy, pend.length, pend.g))
    floor = DAMPED_AMPLITUDE_FLOOR if problem.objective.kind == "min_energy" else 0.25
    log_a = np.linspace(math.log(max(floor * a0, 1e-4)), math.log(largest), programme.amplitudes)
    shortest = max(lim.min_length, pend.length - lim.pull_speed * T)
    longest = min(lim.max_length, pend.length + lim.let_speed * T)
    longest = max(longest, shortest * (1 + 1e-6))
    n_r = int(np.clip(math.ceil(math.log(longest / shortest) / programme.length_spacing), 8,
                      programme.lengths))
    log_r = np.linspace(math.log(shortest), math.log(longest), n_r)
    quarter = 0.5 * math.pi * math.sqrt(shortest / pend.g)
    n_t = int(np.clip(math.ceil(T / (0.5 * quarter)), 20, programme.time_steps))
    t_grid = np.linspace(0.0, T, n_t + 1)
    return t_grid, log_a, log_r


DAMPED_AMPLITUDE_FLOOR = 0.01
"""Under ``min_energy`` the amplitude grid reaches down to this fraction of the initial
amplitude (0.25 otherwise: an optimum that pumps never swings much below its start)."""


def _objective_terms(problem: Problem) -> tuple[float, float, float]:
    """The programme's sign on ln(E(T)/E(0)) (+1: maximised, -1: minimised) and the cable
    speeds of its windows ``(pull_speed, let_speed)`` as :mod:`models.quarter_swing` reads
    them. Damping (``min_energy``) swaps the windows' speeds: the window near the bottom
    lets out (``-pull_speed = +let_speed``), the one near the extreme pulls in -- the
    paper's reverse law, with the same phases."""
    lim = problem.limits
    if problem.objective.kind == "min_energy":
        return -1.0, -lim.let_speed, -lim.pull_speed
    return 1.0, lim.pull_speed, lim.let_speed


def plan_forcing(problem: Problem, programme: QuarterSwingProgramme | None = None,
                 label: str = "dynamic programme") -> Plan:
    """Plan the cable speed over the horizon by the quarter-swing dynamic programme.

    Parameters
    ----------
    problem : Problem
    programme : QuarterSwingProgramme, optional
    label : str

    Returns
    -------
    Plan
        Its play-out on the exact dynamics (RK4 at ``programme.rk4_step``), ready to be
        averaged onto a collocation mesh.
    """
    started = time.perf_counter()
    pend, lim, T = problem.pendulum, problem.limits, problem.horizon.duration
    priced = lim.has_stroke_budget or problem.objective.kind == "min_stroke"
    if programme is None:  # a budget prices the stroke: several passes, each on a coarser grid
        programme = QuarterSwingProgramme()
        if priced:
            programme = replace(programme, time_steps=150, amplitudes=20, lengths=20)
    largest = largest_turning_amplitude(problem)
    pulls, lets = _actions(problem, programme)
    t_grid, log_a, log_r = _grids(problem, programme, largest)
    coast = 0.0
    sign, pull_speed, let_speed = _objective_terms(problem)
    table = quarter_swing_table(np.exp(log_a), np.exp(log_r), pulls, lets, pull_speed,
                                let_speed, coast, pend.g, programme.rk4_step,
                                lim.min_length, lim.max_length)
    r_low, r_high = problem.final_length_bounds
    amplitude, length = np.meshgrid(np.exp(log_a), np.exp(log_r), indexing="ij")
    energy = angular_energy(amplitude, 0.0, length, pend.g)
    miss = np.maximum(0.0, r_low - length) + np.maximum(0.0, length - r_high)
    terminal = sign * np.log(energy / pend.initial_energy) - programme.penalty * miss / r_low
    steps = int(math.ceil(T / programme.rk4_step)) + 8
    # moving towards the bottom (theta omega < 0) or released at rest: a downswing first
    downswing = pend.theta * pend.omega < 0 or pend.omega == 0.0

    on_cores = idle_cores() >= 2

    def run(price: float):
        values = _backward(table, t_grid, log_a, log_r, largest, terminal, price, on_cores)
        speeds = np.zeros(steps)
        n, travel = _play_out(values, t_grid, log_a, log_r, pulls, lets,
                              np.array(pend.initial_state, float), downswing, T,
                              pull_speed, let_speed, coast, pend.g, programme.rk4_step,
                              lim.min_length, lim.max_length, largest, price,
                              pend.initial_energy, r_low, r_high, programme.penalty, sign,
                              speeds)
        a0 = _amplitude(*pend.initial_state, pend.g)
        value = _interpolate(values[0 if downswing else 1], t_grid, log_a, log_r, 0.0,
                             max(a0, 1e-300), pend.length)
        return speeds[:n], travel, value + price * travel

    price = 0.0
    speeds, travel, value = run(price)
    if lim.has_stroke_budget and travel > lim.stroke:
        speeds, travel, value, price = _priced(run, lim.stroke, programme.price_steps)
    if problem.objective.kind == "min_stroke" and value > math.log(problem.objective.target):
        speeds, travel, value, price = _priced_for_target(
            run, math.log(problem.objective.target), programme.price_steps)
    t = np.minimum(programme.rk4_step * np.arange(speeds.size + 1), T)
    # at a price the bisection raised without bound, value + price * travel loses its
    # meaning and may exceed the largest exponent: the estimate is then unknown (nan)
    predicted = math.exp(sign * value) if sign * value < LARGEST_LOG else math.nan
    return Plan(label, t, speeds, predicted, float(travel), price,
                time.perf_counter() - started)


def _priced_for_target(run, log_target: float, steps: int):
    """``min_stroke``: the highest stroke price (bisected geometrically) whose plan still
    reaches the target ln-gain -- the least travel the programme finds for it (the price
    is the Lagrange multiplier of the target, inverted)."""
    low, best = 0.0, None
    high = 1.0
    for _ in range(40):  # find a price too high to reach the target
        speeds, travel, value = run(high)
        if value < log_target:
            break
        best, low, high = (speeds, travel, value, high), high, 4.0 * high
    for _ in range(steps):
        mid = math.sqrt(low * high) if low > 0 else 0.25 * high
        speeds, travel, value = run(mid)
        if value >= log_target:
            low, best = mid, (speeds, travel, value, mid)
        else:
            high = mid
    if best is None:
        speeds, travel, value = run(0.0)
        best = (speeds, travel, value, 0.0)
    return best


def _priced(run, stroke: float, steps: int):
    """Bisect the stroke price (geometrically) until the play-out's travel fits."""
    low, high = 0.0, 1.0
    best = None
    for _ in range(40):  # find a price high enough
        speeds, travel, value = run(high)
        if travel <= stroke:
            best = (speeds, travel, value, high)
            break
        low, high = high, 4.0 * high
    if best is None:
        return speeds, travel, value, high
    for _ in range(steps):
        mid = math.sqrt(low * high) if low > 0 else 0.25 * high
        speeds, travel, value = run(mid)
        if travel <= stroke:
            high, best = mid, (speeds, travel, value, mid)
        else:
            low = mid
    return best
