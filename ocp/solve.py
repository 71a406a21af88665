"""Solving the optimal-forcing problem: multi-start on a coarse mesh, then mesh continuation.

The NLP has many local optima (one per number and placement of pumping strokes), so one
solve from one guess lands almost anywhere. The strategy, fixed and reported in every
result:

1. on the coarsest halving of the mesh with at least ``MIN_COARSE_INTERVALS`` intervals
   and ``COARSE_INTERVALS_PER_SWING`` per small-angle swing period (:func:`mesh_levels`:
   100 for N = 400 and T = 60 s), solve from several structured guesses made on
   the final mesh and averaged onto it, each scaled into the stroke budget: steady descent;
   a phase-locked feedback law (pull in below a switch phase, let out above it) at three
   switch phases, and at two that first shorten the cable and then let it back out to the
   lowest allowed r(T); with a budget, phase-locked impulses as wide as the budget allows;
   pumping at twice the small-swing frequency; plus any guesses the caller adds (e.g. the
   impulse heuristic);
2. carry the best exactly onto each finer level in turn (:func:`ocp.guess.prolong`) and
   solve again (the coarse levels at IPOPT tolerance 1e-6, the final one at 1e-9). Optima
   that keep swinging rank before those that go over the top (where the phases of
   docs/MODEL.md §3 are undefined and a cable goes slack); if the carried candidate does not
   converge or goes over the top on the finer mesh, the next one is tried, up to
   ``FALLBACKS`` times, and the strategy says so;
3. re-simulate the result with the reference integrator (:func:`ocp.verify.verify_control`).
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Mapping
from dataclasses import replace

import numpy as np
from tqdm.auto import tqdm

from models.dynamics import small_angle_frequency
from ocp.collocation import Transcription
from ocp.guess import (
    phase_locked_guess,
    prolong,
    pumping_guess,
    restrict,
    simulated_guess,
    steady_speed,
)
from ocp.problem import Collocation, Problem
from ocp.result import OCPResult, StartRecord
from ocp.verify import CONSTRAINT_TOLERANCE, GAIN_TOLERANCE, verify_control

__all__ = ["solve", "refine", "default_guesses", "mesh_levels", "MIN_COARSE_INTERVALS",
           "COARSE_INTERVALS_PER_SWING"]

log = logging.getLogger(__name__)

MIN_COARSE_INTERVALS = 100
"""The multi-start runs on the coarsest halving of the mesh with at least this many
intervals (below it a quarter-swing spans too few intervals to resolve the pumping)."""

COARSE_INTERVALS_PER_SWING = 10
"""...and at least this many per small-angle period 2 pi sqrt(r(0)/g) of the horizon.
Measured on the bench_scaling horizon problems (N = 40 per swing): with 40 swings the
multi-start on 100, 200 and 400 intervals ends at 3.49, 3.77 and 3.93 (a single start from
the phase-locked guess on the final mesh: 3.77); with 20 swings on 100, 200, 400 at 2.060,
2.059, 2.054."""

PUMP_DEPTHS = (1.0,)
PUMP_PHASES = (0.5,)
SWITCH_PHASES = (0.67, 0.7, 0.75)
RETURN_SWITCH_PHASES = ((0.78, 0.4), (0.78, 0.5))
"""(shorten, return) switch phases of the phase-locked guesses that shorten the cable and
then let it back out to the lowest allowed r(T) (:func:`ocp.guess.phase_locked_guess`)."""
FALLBACKS = 2
"""One candidate is carried from each mesh level to the next (measured: carrying the second
best too cost 15-30 % more time and never changed the optimum on the default, descent and
stroke-budget problems). Only if it fails to converge or goes over the top on the finer
mesh are the next ones tried, up to this many."""

COARSE_TOLERANCE = 1e-6
"""IPOPT tolerance on the coarser levels, which only rank and prepare the final solve."""

COARSE_MAX_ITER = 300
"""IPOPT iteration limit on the coarser levels. A longer climb there has, in every case
measured, been a swing on its way over the top (882 iterations on the default problem's
400-interval level before this limit); cutting it short hands over to the next candidate."""


def _fit_stroke(u: np.ndarray, steady: float, h: float, stroke: float) -> np.ndarray:
    """Shrink the oscillating part of ``u`` until its cable travel fits the budget."""
    if h * np.sum(np.abs(u)) <= stroke:
        return u
    low, high = 0.0, 1.0
    for _ in range(40):
        mid = 0.5 * (low + high)
        fits = h * np.sum(np.abs(steady + mid * (u - steady))) <= stroke
        low, high = (mid, high) if fits else (low, mid)
    return steady + low * (u - steady)


def default_guesses(problem: Problem, intervals: int) -> dict[str, np.ndarray]:
    """The structured cable-speed guesses on a mesh of ``intervals`` (label -> u, m/s)."""
    lim = problem.limits
    steady = steady_speed(problem)
    h = problem.horizon.duration / intervals
    guesses = {"steady descent": np.full(intervals, steady)}
    for switch in SWITCH_PHASES:
        u = phase_locked_guess(problem, intervals, switch)
        guesses[f"phase-locked switch {switch:g}"] = _fit_stroke(u, steady, h, lim.stroke)
    for switch, back in RETURN_SWITCH_PHASES:
        u = phase_locked_guess(problem, intervals, switch, return_below=back)
        guesses[f"phase-locked switch {switch:g} then {back:g}"] = _fit_stroke(
            u, steady, h, lim.stroke)
    if lim.has_stroke_budget:
        guesses["phase-locked impulses in budget"] = _impulses_in_budget(problem, intervals,
                                                                         steady)
    scale = min(lim.pull_speed, lim.let_speed) or max(lim.pull_speed, lim.let_speed)
    if scale > 0:
        for depth in PUMP_DEPTHS:
            for phase in PUMP_PHASES:
                u = np.clip(pumping_guess(problem, intervals, depth * scale, phase),
                            -lim.pull_speed, lim.let_speed)
                guesses[f"pump depth {depth:g} phase {phase:+g}"] = _fit_stroke(
                    u, steady, h, lim.stroke)
    return guesses


def _impulses_in_budget(problem: Problem, intervals: int, steady: float) -> np.ndarray:
    """Phase-locked pull-in around the bottoms and let-out around the extremes, in windows
    of quarter phase [0, w) and (1 - w, 1] with w as wide as the stroke budget allows."""
    h = problem.horizon.duration / intervals
    low, high, best = 0.0, 0.5, np.full(intervals, steady)
    for _ in range(12):
        width = 0.5 * (low + high)
        u = phase_locked_guess(problem, intervals, width, 1 - width, coast=steady)
        if h * np.sum(np.abs(u)) <= problem.limits.stroke:
            low, best = width, u
        else:
            high = width
    return best


def mesh_levels(method: Collocation, problem: Problem | None = None) -> list[Collocation]:
    """The meshes of the continuation, coarsest first: N, N/2, N/4, ... halved while the
    number of intervals stays even and at least ``MIN_COARSE_INTERVALS`` and (given the
    problem) ``COARSE_INTERVALS_PER_SWING`` per small-angle swing period of the horizon."""
    least = MIN_COARSE_INTERVALS
    if problem is not None:
        period = 2 * np.pi / small_angle_frequency(problem.pendulum.length, problem.pendulum.g)
        least = max(least, math.ceil(COARSE_INTERVALS_PER_SWING
                                     * problem.horizon.duration / period))
    levels = [method]
    while levels[0].intervals % 2 == 0 and levels[0].intervals >= 2 * least:
        levels.insert(0, replace(method, intervals=levels[0].intervals // 2))
    return levels


def solve(problem: Problem, method: Collocation | None = None, *,
          guesses: Mapping[str, np.ndarray] | None = None, ipopt_options: dict | None = None,
          progress: bool = False) -> OCPResult:
    """Find the best optimal forcing this strategy reaches, and verify it.

    Parameters
    ----------
    problem : Problem
    method : Collocation, optional
        Transcription (default: Radau, degree 3, 400 intervals).
    guesses : mapping of str to ndarray, optional
        Extra cable-speed guesses on the final mesh, shape (N,), m/s (for example the
        impulse heuristic averaged over each interval).
    ipopt_options : dict, optional
        Extra IPOPT options.
    progress : bool
        Show a progress bar over the starts.

    Returns
    -------
    OCPResult
        ``success`` is False, with IPOPT's status, when no start converged or the final
        solve did not; the arrays then hold the last iterate, re-simulated all the same.
    """
    method = method or Collocation()
    started = time.perf_counter()
    levels = mesh_levels(method, problem)
    coarse_options = {"tol": COARSE_TOLERANCE, "max_iter": COARSE_MAX_ITER,
                      **(ipopt_options or {})}
    first = Transcription(problem, levels[0],
                          coarse_options if levels[0] != method else ipopt_options)
    # guesses are made on the final mesh, where a feedback law resolves the swing, and
    # averaged onto the coarse one
    candidates = {label: restrict(u, levels[0].intervals) for label, u in
                  {**default_guesses(problem, method.intervals), **(guesses or {})}.items()}
    records: list[StartRecord] = []
    runs = []
    for label, u in tqdm(candidates.items(), desc="multi-start", disable=not progress,
                         leave=False):
        run = first.solve(simulated_guess(first, u))
        records.append(_record(label, levels[0].intervals, run))
        runs.append((label, run))
    meshes = {levels[0]: first}

    def transcription_of(level: Collocation) -> Transcription:
        if level not in meshes:
            meshes[level] = Transcription(problem, level, ipopt_options if level == method
                                          else coarse_options)
        return meshes[level]

    ranked = _ranked(runs)
    chains = ranked[: 1 + FALLBACKS]
    finished, set_aside = [], []
    for number, (label, run) in enumerate(chains):
        last_chance = number == len(chains) - 1
        level, run = _continue(run, levels, transcription_of, label, records, last_chance)
        if level == method and run["success"]:
            finished.append((label, run))
            if run["swings"] or last_chance:
                break
        set_aside.append((label, ("went over the top" if run["success"]
                                  else "did not converge") + f" on {level.intervals}"))
    if finished:
        level, (label, final) = method, _ranked(finished)[0]
    elif chains:  # no chain reached the final mesh: report where the last one stopped
        final = run
    else:  # nothing converged on the coarsest mesh
        level, (label, final) = levels[0], runs[-1]
    strategy = (f"best of {len(candidates)} starts on {levels[0].intervals} intervals ({label})"
                + "".join(f", continued on {lv.intervals}" for lv in levels[1:]
                          if lv.intervals <= level.intervals))
    # the reported start is not "set aside", even when it is the best of those that were
    set_aside = [f"{other} {why}" for other, why in set_aside if other != label]
    if set_aside:
        strategy += "; set aside: " + ", ".join(set_aside)
    if finished and not final["swings"]:
        strategy += f"; no start kept swinging on {level.intervals}"
    if level != method:
        strategy += f"; stopped: no start converged on {level.intervals} intervals"
    elapsed = time.perf_counter() - started
    return _result(problem, level, transcription_of(level), final, elapsed, records, strategy)


def _continue(run: dict, levels: list[Collocation], transcription_of, label: str,
              records: list[StartRecord], to_the_end: bool) -> tuple[Collocation, dict]:
    """Carry a coarsest-mesh run through the finer levels; stop at the first level where
    it does not converge or (unless ``to_the_end``) goes over the top. Returns the level
    reached and its run."""
    previous = levels[0]
    for level in levels[1:]:
        fine = transcription_of(level)
        run = fine.solve(prolong(run["w"], previous, level, fine.layout.controls))
        records.append(_record(label, level.intervals, run))
        previous = level
        if not run["success"] or not (run["swings"] or to_the_end):
            break
    return previous, run


def _record(label: str, intervals: int, run: dict) -> StartRecord:
    return StartRecord(label, intervals, run["gain"], run["status"], run["iterations"],
                       run["swings"])


def _ranked(runs: list) -> list:
    """The converged runs, best first: those that keep swinging (never over the top at a
    mesh point) by gain, then the others by gain."""
    converged = [item for item in runs if item[1]["success"]]
    return sorted(converged, key=lambda item: (not item[1]["swings"], -item[1]["gain"]))


def refine(result: OCPResult, ipopt_options: dict | None = None) -> OCPResult:
    """Solve again on twice as many intervals, starting from ``result`` carried over exactly.

    The coarse control is feasible on the fine mesh, so a converged refinement is at least
    as good up to the discretisation error.
    """
    started = time.perf_counter()
    fine_method = result.method.refined()
    fine = Transcription(result.problem, fine_method, ipopt_options)
    final = fine.solve(prolong(result.decision, result.method, fine_method,
                               fine.layout.controls))
    elapsed = time.perf_counter() - started
    records = (*result.starts, _record(f"mesh refinement to {fine_method.intervals}",
                                       fine_method.intervals, final))
    strategy = f"{result.strategy}; refined to {fine_method.intervals} intervals"
    return _result(result.problem, fine_method, fine, final, result.solve_time_s + elapsed,
                   list(records), strategy)


def _regime_note(check) -> str:
    """A warning in words when the re-simulated swing leaves the regime of a taut cable."""
    if check.over_the_top:
        return ("; note: the mass swings over the top (angular energy above 2 g r), "
                f"cable tension down to {check.min_tension:.3g} m/s^2 per unit mass")
    if check.min_tension < 0:
        return (f"; note: the swing reaches {np.degrees(check.max_amplitude):.0f} degrees, "
                f"where a cable would go slack (tension down to {check.min_tension:.3g} "
                "m/s^2 per unit mass)")
    return ""


def _result(problem, method, transcription, final, elapsed, records, strategy) -> OCPResult:
    values = transcription.layout.unpack(final["w"])
    check = verify_control(problem, transcription.mesh, values["u"])
    gain_error = abs(final["gain"] - check.gain) / abs(check.gain)
    verified = gain_error <= GAIN_TOLERANCE and check.max_violation <= CONSTRAINT_TOLERANCE
    success = final["success"] and verified
    if not final["success"]:
        message = f"IPOPT did not converge ({final['status']}); {strategy}"
    elif not verified:
        message = (f"not verified: re-simulated gain {check.gain:.6g} against NLP "
                   f"{final['gain']:.6g} (relative gap {gain_error:.2e}), constraint "
                   f"violation {check.max_violation:.2e}")
    else:
        message = (f"{strategy}; verified by re-simulation (relative gain gap "
                   f"{gain_error:.1e}, constraint violation {check.max_violation:.1e})")
    message += _regime_note(check)
    x = values["x"]
    return OCPResult(
        success=success, status=final["status"], message=message, problem=problem,
        method=method, t=transcription.mesh, theta=x[0], omega=x[1], r=x[2], u=values["u"],
        gain=final["gain"], resimulated_gain=check.gain, verified=verified,
        solve_time_s=elapsed, iterations=sum(r.iterations for r in records),
        strategy=strategy, starts=tuple(records), verification=check, decision=final["w"],
    )
