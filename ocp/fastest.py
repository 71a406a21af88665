"""The least time to reach a gain (``objective.kind = "min_time"``): T free, at most
``horizon.duration``.

The pipeline reaches the target in two steps, each of the existing stages:

1. **Reach**: the fixed-horizon problem at the longest horizon, with the energy maximised
   (a target above 1) or minimised (below 1), solved by :func:`ocp.solve.solve` (global,
   mesh and switching-time stages, verified). Its re-simulated E(t)/E(0) tells whether the
   target can be reached at all: if it never gets there, no forcing does (within what the
   search finds), and the solve fails with the best ratio reached and when. Otherwise the
   fixed-horizon problem is solved again at the time it first crosses the target, until
   that time settles (:data:`REACH_PASSES`), and then bisected on the horizon
   (:data:`REACH_BISECTIONS`) down to the shortest horizon found whose optimum reaches it.
2. **Fastest**: the same mesh with its common interval length free (the horizon T a
   decision variable, :attr:`ocp.declaration.Declaration.free_horizon`), minimising T
   subject to the target gain at the end, started from the reach optimum cut at the time
   it first crosses the target with its cable within the final-length bounds (a feasible
   point); then the switching-time stage, whose arc durations are free and no longer sum
   to a fixed T.

Duality (docs/MODEL.md §3.6) ties the answer to the max-energy optimum: the least time to reach
G*(T) is T (tests/test_objectives.py).
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import replace

import numpy as np

from models.dynamics import angular_energy
from ocp.collocation import Grid, Transcription
from ocp.declaration import declare
from ocp.guess import grid_average, simulated_guess
from ocp.problem import Collocation, Objective, Problem
from ocp.result import OCPResult, warn_if_failed
from ocp.verify import verify_control

__all__ = ["solve_min_time", "reach_objective", "first_crossing", "REACH_LABEL"]

log = logging.getLogger(__name__)

REACH_LABEL = "fastest from the reach optimum"
"""Label of the min-time NLP's start."""

REACH_PASSES = 4
"""Fixed-horizon solves at most: the longest horizon, then each time at the horizon where
the last optimum first crossed the target (an optimum planned for a shorter horizon gets
there sooner). Measured on a 10-s damping problem (longest horizon 15 s): the optimum at
15 s first crosses at 11.06 s and the min-time NLP from there stops at 10.035 s, a local
optimum; from the optimum at 11.06 s it finds the 10 s of the dual problem."""

REACH_CONVERGED = 1e-3
"""The passes stop when the crossing moves by less than this fraction."""

REACH_BISECTIONS = 8
"""Fixed-horizon solves at most, bisecting the horizon once the passes have settled: on
the default problem (target 10 within 60 s) the passes settle at 45.78 s, where the
final-length bound holds only at the end, and the min-time NLP from there stopped at a
local optimum of 39.67 s, while the max_energy optimum at 39.67 s reaches 19.7."""

REACH_STEP = 0.05
"""The first shortening of the horizon below the settled passes, as a fraction (doubled,
up to a half, while the target is still reached)."""

REACH_BRACKET = 0.02
"""The search stops when the bracket is this fraction of its upper end; the min-time NLP
does the rest (on the 8- to 12-s duality problems it finds T from a start 5 % long). On
the default problem (target 10 within 60 s) a bracket of 5 % ended at 39.14 s, from which
the min-time NLP stops at a local optimum of 37.6227 s; the optimum at 38.16 s reaches
11.04, and from there it finds 37.4715 s."""


FASTEST_STARTS = 3
"""The min-time NLP is started from this many of the soonest passes that reached the target
(and converged), and the least T kept: the soonest is not always the best start. Measured
on the default problem (target 10 within 60 s, bracket 2 %): from the pass at 37.67 s it
stops at 37.6439 s, from the pass at 38.16 s it finds 37.4715 s."""


def reach_objective(problem: Problem) -> Objective:
    """The fixed-horizon objective that reaches the target fastest in spirit: the most
    energy for a target above 1, the least for one below."""
    return Objective("max_energy" if problem.objective.target >= 1.0 else "min_energy")


def first_crossing(t: np.ndarray, ratio: np.ndarray, target: float, pumping: bool,
                   feasible: np.ndarray | None = None) -> float | None:
    """The first time (s) at which ``ratio`` reaches ``target`` from below (``pumping``)
    or from above where ``feasible`` holds too (the final-length bounds: a trajectory cut
    there is a feasible point of the min-time problem); linearly interpolated between
    samples when the ratio alone decides; None if it never gets there."""
    gets_there = ratio >= target if pumping else ratio <= target
    allowed = np.ones(t.size, bool) if feasible is None else np.asarray(feasible, bool)
    reached = gets_there & allowed
    if not reached.any():
        return None
    k = int(np.argmax(reached))
    if k == 0 or gets_there[k - 1] or not allowed[k - 1]:
        return float(t[k])
    a, b = ratio[k - 1], ratio[k]
    return float(t[k - 1] + (target - a) / (b - a) * (t[k] - t[k - 1]))


def _unreached(problem: Problem, reach: OCPResult, t: np.ndarray, ratio: np.ndarray,
               pumping: bool) -> OCPResult:
    """The failed result of a target the reach optimum never gets to."""
    k = int(np.argmax(ratio) if pumping else np.argmin(ratio))
    T = problem.horizon.duration
    message = (f"objective.target = {problem.objective.target!r} is not reached within "
               f"horizon.duration = {T!r} s: the best E(t)/E(0) the "
               f"{reach_objective(problem).kind} optimum reaches is {ratio[k]:.6g}, at "
               f"t = {t[k]:.4g} s ({reach.message})")
    return replace(reach, problem=problem, success=False, status="Target_Not_Reached",
                   message=message, objective_value=math.nan)


def _bisected(reached, crossing: float) -> list:
    """Fixed-horizon optima on shorter horizons than ``crossing`` (s), where the passes
    settled: G*(T) does not fall as T grows (the cable may wait at its length), so a
    horizon whose optimum reaches the target bounds the least time from above, one whose
    optimum does not, from below. The horizon is shortened by :data:`REACH_STEP`, the step
    doubled while the target is still reached, then the bracket bisected down to
    :data:`REACH_BRACKET`. Returns the passes that reached it, soonest last."""
    low, high, step, found = 0.0, crossing, REACH_STEP, []
    for _ in range(REACH_BISECTIONS):
        if high - low <= REACH_BRACKET * high:
            break
        trial = high * (1 - step) if low == 0.0 else 0.5 * (low + high)
        result, t, _, sooner = reached(trial)
        log.info("min_time: the optimum at horizon %.6g s %s", trial,
                 "does not reach the target" if sooner is None
                 else f"reaches it at {sooner:.6g} s")
        if sooner is None:
            low = trial
        else:
            high, step = min(sooner, trial), min(2 * step, 0.5)
            found.append((result, float(t[-1]), high))
    return found


def _fastest_mesh(problem: Problem, method: Collocation, reach: OCPResult, crossing: float,
                  ipopt_options: dict | None, label: str):
    """The min-time NLP on ``method``'s mesh (T free), from ``reach`` cut at ``crossing``."""
    n = method.intervals
    grid = Grid((n,), (crossing,), (math.nan,), free_durations=True)
    transcription = Transcription(declare(problem), method, grid, ipopt_options=ipopt_options)
    u0 = grid_average(reach.t, reach.u, np.linspace(0.0, crossing, n + 1))
    run = transcription.solve(simulated_guess(transcription, u0, durations=[crossing]),
                              label=label, stage="mesh")
    return transcription, run


def _fastest_of(problem: Problem, method: Collocation, passes: list, search,
                ipopt_options: dict | None):
    """The min-time NLP from each of the :data:`FASTEST_STARTS` soonest passes that
    converge (the soonest first; the others only until that many have converged): the
    least T is kept. Returns its transcription, run, pass horizon and crossing (s)."""
    best, converged = None, 0
    for reach, horizon, crossing in reversed(passes):
        transcription, run = _fastest_mesh(problem, method, reach, crossing, ipopt_options,
                                           f"{REACH_LABEL} at {horizon:.6g} s")
        search.runs.append(run)
        log.info("min_time: from the optimum at horizon %.6g s, T = %.6g s (%s)", horizon,
                 run.objective_value, run.status)
        if best is None or (run.success and (not best[1].success
                                             or run.objective_value < best[1].objective_value)):
            best = (transcription, run, horizon, crossing)
        converged += run.success
        if converged >= FASTEST_STARTS:
            break
    return best


def solve_min_time(problem: Problem, method: Collocation, *, guesses=None,
                   ipopt_options: dict | None = None, progress: bool = False,
                   programme=None, switching=None) -> OCPResult:
    """Solve ``min T`` such that E(T)/E(0) reaches ``problem.objective.target``, T at most
    ``problem.horizon.duration`` (see the module docstring; the arguments as for
    :func:`ocp.solve.solve`)."""
    from ocp.solve import _result, _Search, _switching_stage, solve

    started = time.perf_counter()
    target, pend = problem.objective.target, problem.pendulum
    pumping = target >= 1.0
    def reached(horizon: float):
        fixed = replace(problem, horizon=replace(problem.horizon, duration=horizon),
                        objective=reach_objective(problem))
        result = solve(fixed, method, guesses=guesses, ipopt_options=ipopt_options,
                       progress=progress, programme=programme, switching=switching)
        traj = result.verification.trajectory
        ratio = angular_energy(traj.theta, traj.omega, traj.r, pend.g) / pend.initial_energy
        low, high = problem.final_length_bounds
        feasible = (traj.r >= low) & (traj.r <= high)
        crossing = (first_crossing(traj.t, ratio, target, pumping, feasible)
                    if result.success else None)
        return result, traj.t, ratio, crossing

    reach, t, ratio, crossing = reached(problem.horizon.duration)
    if crossing is None or crossing <= 0.0:
        return warn_if_failed(_unreached(problem, reach, t, ratio, pumping))
    passes = [(reach, float(t[-1]), crossing)]
    for _ in range(REACH_PASSES - 1):  # the optimum at its own crossing reaches it sooner
        again, t, _, sooner = reached(crossing)
        if sooner is None:
            break
        settled = sooner >= crossing * (1 - REACH_CONVERGED)
        crossing = min(sooner, crossing)
        passes.append((again, float(t[-1]), crossing))
        if settled:
            break
    passes += _bisected(reached, crossing)
    reached_s = time.perf_counter()
    search = _Search(problem, [method], dict(ipopt_options or {}), [], {})
    transcription, run, horizon, crossing = _fastest_of(problem, method, passes, search,
                                                        ipopt_options)
    values = transcription.unpack(run.w)
    mesh_check = verify_control(problem, values["t"], values["u"])
    switching_started = time.perf_counter()
    solution = None
    if switching is not None and run.success:
        solution = _switching_stage(problem, method, run, transcription, mesh_check,
                                    dict(ipopt_options or {}), switching.for_mesh(method))
    strategy = (f"the {reach_objective(problem).kind} optimum at horizon {horizon:.6g} s "
                f"first reaches the target at {crossing:.6g} s; T minimised from there")
    stage_times = {"reach": reached_s - started, "mesh": switching_started - reached_s,
                   "switching": time.perf_counter() - switching_started}
    return warn_if_failed(_result(problem, method, run, transcription, mesh_check, solution,
                                  search, strategy, started, stage_times,
                                  switching is not None))
