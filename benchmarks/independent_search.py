"""An independent search for the best optimum, to hold the project's strategy against.

It shares nothing with :mod:`ocp.global_search` and :func:`ocp.guess.default_guesses`:
random closed-loop laws as starts, every one solved on the final mesh by the project's
collocation NLP (the problem, not the strategy), the best few made exact by the
switching-time stage. What it finds is a lower bound on the best optimum; the strategy
should reach it (issue: within 0.5 %).

Starts (seeded, so reproducible):

- *phase-locked schedules*: pull in below a switch phase s, let out above it, with s
  piecewise constant over one to three random stretches of the horizon (``s`` uniform in
  [0.3, 0.95]), then a final stretch of the switch phase that returns the cable to the
  lowest allowed final length;
- *windowed schedules* (with a stroke budget): pull in below p, let out above 1 - q, coast
  between, (p, q) random per stretch, shrunk until the travel fits the budget;
- *random pumping*: u = mean + a cos(2 omega0 t + phi(t)) with a random phase drift.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from models.dynamics import amplitude_from_energy, angular_energy
from ocp.arcs import solve_switching_times
from ocp.collocation import Transcription
from ocp.declaration import declare
from ocp.guess import rk4_hold, simulated_guess, steady_speed
from ocp.problem import Collocation, Problem
from ocp.verify import verify_control

__all__ = ["SearchResult", "independent_search", "random_starts"]

ROLL_OUT_SUBSTEPS = 4
"""RK4 steps per interval when a closed-loop law is rolled out on the mesh."""


def _phase(x, g):
    theta, omega, r = x
    amplitude = float(amplitude_from_energy(angular_energy(theta, omega, r, g), r, g))
    if not np.isfinite(amplitude) or amplitude <= 0:
        return 0.5
    return float(2 / np.pi * np.arcsin(min(abs(theta) / amplitude, 1.0)))


def _scheduled_law(problem: Problem, n: int, windows) -> np.ndarray:
    """Closed-loop law on n intervals: ``windows(t, k) -> (pull_below, let_above, coast)``."""
    lim, g, T = problem.limits, problem.pendulum.g, problem.horizon.duration
    h = T / n
    x = np.array(problem.pendulum.initial_state, float)
    u = np.zeros(n)
    for k in range(n):
        pull_below, let_above, coast = windows(k * h, x)
        phase = _phase(x, g)
        u[k] = (-lim.pull_speed if phase < pull_below else
                lim.let_speed if phase > let_above else coast)
        if (x[2] <= lim.min_length and u[k] < 0) or (x[2] >= lim.max_length and u[k] > 0):
            u[k] = 0.0
        x = rk4_hold(x, u[k], h, g, ROLL_OUT_SUBSTEPS)
    return u


def random_starts(problem: Problem, intervals: int, count: int, seed: int = 0) -> dict:
    """``count`` random starts (label -> u on the mesh, m/s)."""
    rng = np.random.default_rng(seed)
    lim, T = problem.limits, problem.horizon.duration
    low, _ = problem.final_length_bounds
    starts = {}
    for number in range(count):
        kind = number % 3
        if kind == 2:
            starts[f"random pumping {number}"] = _pumping(problem, intervals, rng)
            continue
        stretches = rng.integers(1, 4)
        edges = np.sort(rng.uniform(0, T, stretches - 1))
        if lim.has_stroke_budget or kind == 1:
            pq = rng.uniform(0.02, 0.45, size=(stretches, 2))

            def windows(t, x, edges=edges, pq=pq):
                p, q = pq[np.searchsorted(edges, t)]
                return p, 1 - q, 0.0
            label = f"windowed schedule {number}"
        else:
            phases = rng.uniform(0.3, 0.95, stretches)
            back = rng.uniform(0.3, 0.6)
            speed = lim.let_speed * (1 - back) - lim.pull_speed * back

            def windows(t, x, edges=edges, phases=phases, back=back, speed=speed):
                if speed > 0 and low - x[2] > speed * (T - t):
                    return back, back, 0.0
                s = phases[np.searchsorted(edges, t)]
                return s, s, 0.0
            label = f"phase-locked schedule {number}"
        starts[label] = _fit(problem, intervals, _scheduled_law(problem, intervals, windows))
    return starts


def _pumping(problem: Problem, n: int, rng) -> np.ndarray:
    lim, T = problem.limits, problem.horizon.duration
    omega0 = math.sqrt(problem.pendulum.g / problem.pendulum.length)
    t = (np.arange(n) + 0.5) * T / n
    drift = np.cumsum(rng.normal(0, 0.2, n)) * math.sqrt(T / n)
    depth = rng.uniform(0.3, 1.0) * min(lim.pull_speed, lim.let_speed)
    u = steady_speed(problem) + depth * np.cos(2 * omega0 * t + rng.uniform(0, 2 * np.pi)
                                               + drift)
    return _fit(problem, n, np.clip(u, -lim.pull_speed, lim.let_speed))


def _fit(problem: Problem, n: int, u: np.ndarray) -> np.ndarray:
    """Shrink u towards the steady speed until its travel fits a stroke budget."""
    h, stroke, steady = problem.horizon.duration / n, problem.limits.stroke, steady_speed(problem)
    scale = 1.0
    while h * np.sum(np.abs(steady + scale * (u - steady))) > stroke and scale > 1e-3:
        scale *= 0.9
    return steady + scale * (u - steady)


@dataclass(frozen=True)
class SearchResult:
    """The independent search's best: mesh gain, exact-switch gain (re-simulated)."""

    best_mesh_gain: float
    best_gain: float
    best_label: str
    mesh_gains: dict
    wall_s: float


def independent_search(problem: Problem, method: Collocation, count: int = 24, seed: int = 0,
                       polish_best: int = 3) -> SearchResult:
    """Solve ``count`` random starts on the final mesh and make the best ``polish_best``
    exact; return the best verified (re-simulated) gain."""
    started = time.perf_counter()
    dec = declare(problem)
    tr = Transcription(dec, method)
    runs = {}
    for label, u in random_starts(problem, method.intervals, count, seed).items():
        run = tr.solve(simulated_guess(tr, u), label=label)
        if run.success and run.swings:
            runs[label] = run
    ranked = sorted(runs.values(), key=lambda r: -r.gain)
    best_gain, best_label = -math.inf, ""
    for run in ranked[:polish_best]:
        values = tr.unpack(run.w)
        check = verify_control(problem, values["t"], values["u"])
        sol = solve_switching_times(dec, values["t"], values["u"], values["x"],
                                    check.trajectory.t_turn)
        candidates = [(check.gain, check.max_violation)]
        if sol.run.success:
            polished = verify_control(problem, sol.t, sol.u)
            candidates.append((polished.gain, polished.max_violation))
        for gain, violation in candidates:
            if violation <= 1e-6 and gain > best_gain:
                best_gain, best_label = gain, run.label
    return SearchResult(ranked[0].gain if ranked else math.nan, best_gain, best_label,
                        {label: run.gain for label, run in runs.items()},
                        time.perf_counter() - started)
