"""Solving the optimal-forcing problem: a pipeline of four stages, each reported.

1. **Global stage** (:mod:`ocp.global_search`): a dynamic programme over quarter swings
   on the slow variables (amplitude, cable length, time left) plans the shape of the
   optimum, played out on the exact dynamics. It is one start among the structured ones
   of :func:`ocp.guess.default_guesses` (steady descent, phase-locked laws, shorten then
   return, impulses in the budget, pumping, riding an amplitude ceiling) and any the
   caller adds.
2. **Mesh stage** (:mod:`ocp.collocation`): every start is solved on the coarsest mesh of
   the continuation (:func:`mesh_levels`); that is the landscape of local optima. The
   programme's plan is also solved directly on the final mesh (it resolves the swing
   better than a coarse mesh does), and the best coarse optima are carried to the final
   mesh level by level. Optima that keep swinging rank before those that go over the top.
   Starts stopped at the multi-start's iteration cap are not dropped unseen: the
   programme's plans and the best two that still swing are continued from where they
   stopped (:func:`_to_rescue`); on short cables released near 50 degrees every start
   stops at the cap, and the answer was among them.
3. **Switching times** (:mod:`ocp.arcs`): the best final-mesh optimum's arcs become the
   decision variables; each arc has its own collocation sub-mesh, and the arcs are cut at
   the turning points (omega = 0 imposed there), where the tension and the angle are
   extreme. This takes the mesh out of the answer. An answer that loses to the mesh
   solution or breaks a bound on its re-simulation is solved again without the cuts, and
   the better kept; when that one loses too, the mesh solution is reported
   (:func:`_lost_to_mesh`).
   **Straight path** (:func:`_straight_stage`; the largest energy without a stroke
   budget on a lossless pendulum, the programme's own model, on final meshes of more than
   :data:`STRAIGHT_ABOVE` intervals, where the mesh NLP is what costs): the programme's
   plan goes straight to this stage, from its own
   play-out, and the coarse multi-start only ranks the other starts; those that may beat
   the plan go to it straight from their coarse optimum. No NLP is solved on the final
   mesh, whose size grows with N: the switching-time NLP grows with the arcs. An answer
   not certified by its sign rule sends the search down the mesh stage's path as well
   (the coarse runs kept), and the better is reported (at a tie, the mesh path's:
   :func:`_straight_kept`). Measured, loaded
   (``benchmarks/horizon.csv``): the 40-swing horizon sweep's optimum 3.98241207 as
   before, without the 1600-interval NLP that took 85 of its 89 s.
4. **Verification and certificate** (:mod:`ocp.verify`, :mod:`ocp.certificate`): the
   exact-switch control is re-simulated by DOP853 and every declared constraint checked
   on the dense trajectory; the costates from the NLP's multipliers give the switching
   function, whose sign rule the control must obey.

Why a dynamic programme (measured on the default problem, N = 400): the earlier search of
seven hand-picked starts reported 47.85; an independent multi-start found 78.05 under the
taut cable; the programme's plan alone, solved once on the final mesh, reaches 78.19, and
the switching-time stage 78.64.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Mapping
from dataclasses import dataclass, replace
from functools import partial

import numpy as np
from tqdm.auto import tqdm

from models.checks import InputError
from models.dynamics import small_angle_frequency
from ocp.arcs import (
    SwitchingSolution,
    SwitchingTimes,
    control_pieces,
    drop_short_arcs,
    solve_switching_times,
)
from ocp.certificate import certify
from ocp.collocation import Transcription
from ocp.declaration import declare
from ocp.forked import in_forks
from ocp.global_search import QuarterSwingProgramme, plan_forcing
from ocp.guess import default_guesses, grid_average, prolong, restrict, simulated_guess
from ocp.ipopt_options import check_ipopt_options
from ocp.problem import Collocation, Objective, Problem, check_instance
from ocp.result import LandscapeRow, OCPResult, Run, warn_if_failed
from ocp.verify import CONSTRAINT_TOLERANCE, GAIN_TOLERANCE, gain_gap, judge, verify_control

__all__ = ["solve", "refine", "mesh_levels", "MIN_COARSE_INTERVALS",
           "COARSE_INTERVALS_PER_SWING", "PLAN_LABEL", "PROGRAMME", "SWITCHING"]

log = logging.getLogger(__name__)

PLAN_LABEL = "dynamic programme"
"""Label of the global stage's start."""

UNPRICED_LABEL = "dynamic programme, no budget"
"""Label of the global stage's second start under a stroke budget: the plan without it.
Measured on a held-out problem (r0 9.3 m, theta0 0.301 rad, T 35.5 s, stroke 18 m): the
priced plan led to 4.633, an independent 24-start search to 4.937, this start to 5.040."""

PROGRAMME = QuarterSwingProgramme()
"""The global stage's default grids."""

SWITCHING = SwitchingTimes()
"""The switching-time stage's default sub-meshes (in the mesh stage's scheme)."""

MIN_COARSE_INTERVALS = 100
"""The coarse multi-start runs on the coarsest halving of the mesh with at least this many
intervals (below it a quarter-swing spans too few intervals to resolve the pumping)."""

COARSE_INTERVALS_PER_SWING = 10
"""...and at least this many per small-angle period 2 pi sqrt(r(0)/g) of the horizon
(measured on a 40-swing horizon: 3.49 from a 100-interval coarse mesh against 3.93 from
400)."""

FALLBACKS = 2
"""Besides the programme's plan, the best coarse optimum is carried to the final mesh; if
it fails to converge or goes over the top there, the next ones are, up to this many."""

CARRY_FRACTION = 0.85
"""...but only if its coarse gain is at least this fraction of the plan's on the final
mesh (a coarse mesh resolves the swing less well: the default problem's plan reaches 70.0
on 100 intervals and 78.2 on 400). Measured on budgeted problems, structured starts within
this margin went on to beat the plan (e.g. 3.049 against the plan's 3.000); on the default
problem the best structured start (34.2 coarse, 47.9 final) is no longer carried, which
saves a second."""

RESTRUCTURES = 3
"""Switching-time solves started again from the last one, at most: when an arc stretched
to the bound of its sub-intervals (each start gives every arc sub-intervals for its new
duration), or when the control breaks the sign rule of its certificate somewhere (an arc
the mesh solution did not have: a short piece at the rule's speed, a needle variation, is
put where the rule is broken worst, and the times solved again). A restart is kept only if
it does not lower the gain."""

CERTIFIED = 0.999
"""Agreement with the sign rule at which the structure is left as it is."""

SUBMESH_REFINEMENTS = 2
"""Times the switching-time solution's sub-meshes are made twice as fine while its NLP gain
and its re-simulation differ by more than :data:`ocp.verify.GAIN_TOLERANCE` (measured: a
12-s damped problem, b = 0.05 1/s, k = 0.01 1/m, whose 68 sub-intervals left a gap of
4.7e-6)."""

COARSE_TOLERANCE = 1e-6
"""IPOPT tolerance on the coarser levels, which only rank and prepare the final solve."""

COARSE_MAX_ITER = 150
"""IPOPT iteration limit of the multi-start runs. Converged starts take 10-100 iterations
(default problem: 11-93); longer climbs were, in every case measured, a swing on its way
over the top (before the taut cable) or a start that cannot meet the constraints (a 2-m
cable released at 1.2 rad: five starts at the limit, 14 s of the 23-s solve at 300)."""


RANKING_IPOPT = {"mumps_pivot_order": 0}
"""IPOPT options of the straight path's coarse multi-start (:func:`_straight_stage`), over
the coarse ones: MUMPS's AMD ordering. That NLP is also expanded to scalar operations
(:class:`ocp.collocation.Transcription`'s ``expand``). There the coarse runs only rank the
starts for the switching-time stage, and the NLP is large (N / 4 > 200 intervals) and
solved from every start. Measured on the 40-swing horizon sweep (400 coarse intervals, 9
starts, one after the other): 13.17 s as a graph, 9.27 s expanded, 7.96 s expanded with
AMD, the same converged runs (the two stopped at the cap end 1e-4 apart); at the default
problem's 100 coarse intervals expansion saves nothing. On the mesh stage's path, which
carries its coarse runs on and continues those stopped at the cap, the graph stays: expanded,
the held-out p15's capped runs moved at round-off and its answer fell from 6.661514 to
6.492222. On the straight path's problems the answers stand (p10 and p18 of
benchmarks/independent.csv, and three members of the same family beyond the table that
nobody tuned on, ``benchmarks.independent.family.family(60)``'s p30, p48 and p60, 852-1065
intervals): p10 14.85425175, p18 84.30572494 (against
84.30572498), p30 3096.31009775, p48 458.57851580, p60 543.94400864, each as before; in
30.1 -> 23.6 s, 60.9 -> 43.7 s, 70.7 -> 56.0 s, 98.9 -> 85.7 s and 73.6 -> 69.5 s (these
five also take the mesh path: their multi-start stops at the cap)."""


STRAIGHT_IPOPT = {"mumps_pivot_order": 0}
"""IPOPT options of the straight path's switching-time solves (:func:`_straight_stage`;
a caller's override them): MUMPS's AMD ordering, which factors the KKT matrix of the
arcs' banded sub-meshes faster. Measured on the 40-swing horizon sweep's five
switching-time solves (432-555 sub-intervals): 0.51-1.00 s against 0.60-1.14 s each, the
same iterations and objectives to 1e-10. Not on the mesh path: the least-energy polish
(:func:`_warm_polished`, its barrier started at 1e-9) is not robust to it; measured on the
default pendulum's least E(T)/E(0) over 60 s, with AMD 8.669e-6 (agreement 0.992) against
5.474e-6 (0.99999)."""


RESCUE_MAX_ITER = 600
"""IPOPT iteration limit when a multi-start run stopped at :data:`COARSE_MAX_ITER` is
continued (:func:`_to_rescue`). Measured on two held-out problems of a short cable released
near 50 degrees, where every start stopped at the cap: continued, the programme's plan
converged in 86 more iterations (14.18 against the 6.89 reported without it; an independent
search: 14.23), and under a stroke budget two phase-locked starts in 325 and 435 (5.589 on
221 intervals, 5.737 on 442, against the plan's 5.283; independent: 5.789)."""

RESCUES = 2
"""Capped runs besides the programme's plans that are continued, at most (and only when
fewer than half of the starts converged: on the 40-swing horizon sweep, where most do,
continuing every capped one raised the iterations from 1460 to 1718 for the same optimum
3.98241207; with this rule they stay at 1460, as without the rescue)."""


def mesh_levels(method: Collocation, problem: Problem | None = None) -> list[Collocation]:
    """The meshes of the continuation, coarsest first: N, N/2, N/4, ... (an odd number of
    intervals halved rounding up) while at least ``MIN_COARSE_INTERVALS`` and (given the
    problem) ``COARSE_INTERVALS_PER_SWING`` per small-angle swing period of the horizon.

    An odd level is not refined exactly by the next (:func:`_carried`); without it an odd
    N had no coarse level, and its multi-start ran on the final mesh (measured on the
    benchmark's p01, N = 905: 155 s of CPU, against 74.5 s at N = 904)."""
    least = MIN_COARSE_INTERVALS
    if problem is not None:
        period = 2 * np.pi / small_angle_frequency(problem.pendulum.length, problem.pendulum.g)
        least = max(least, math.ceil(COARSE_INTERVALS_PER_SWING
                                     * problem.horizon.duration / period))
    levels = [method]
    while levels[0].intervals >= 2 * least:
        levels.insert(0, replace(method, intervals=-(-levels[0].intervals // 2)))
    return levels


def _refines(coarse: int, fine: int) -> bool:
    """Whether a mesh of ``fine`` intervals refines one of ``coarse`` by a whole factor."""
    return fine % coarse == 0


def _carried(w: np.ndarray, coarse: Transcription, fine: Transcription) -> np.ndarray:
    """A coarse level's solution as a start on the next: exactly (:func:`prolong`) when the
    fine mesh refines the coarse one by a whole factor, else its cable speeds averaged onto
    the fine mesh and simulated."""
    if _refines(coarse.layout.intervals, fine.layout.intervals):
        return prolong(w, coarse, fine)
    values = coarse.unpack(w)
    return simulated_guess(fine, grid_average(values["t"], values["u"], fine.grid.nodes()))


def _on_level(u: np.ndarray, level: Collocation, duration: float) -> np.ndarray:
    """Cable speeds of the final mesh averaged onto ``level`` (a whole factor coarser, or
    not), m/s."""
    if _refines(level.intervals, u.size):
        return restrict(u, level.intervals)
    return grid_average(np.linspace(0.0, duration, u.size + 1), u,
                        np.linspace(0.0, duration, level.intervals + 1))


@dataclass
class _Search:
    """The mesh stage's bookkeeping: one NLP per level, every run, every start's fate
    (``ranking``: the coarse NLP built for the straight path, :data:`RANKING_IPOPT`)."""

    problem: Problem
    levels: list[Collocation]
    ipopt_options: dict
    runs: list
    meshes: dict
    ranking: bool = False

    def transcription(self, level: Collocation, final: bool | None = None,
                      max_iter: int = COARSE_MAX_ITER) -> Transcription:
        """The NLP on ``level``: at the final tolerance on the final mesh (unless ``final``
        is False: the multi-start's looser runs, capped at ``max_iter`` iterations), else
        capped."""
        final = level == self.levels[-1] if final is None else final
        key = (level, final, None if final else max_iter)
        if key not in self.meshes:
            ranking = self.ranking and not final and level == self.levels[0]
            options = self.ipopt_options if final else {
                "tol": COARSE_TOLERANCE, "max_iter": max_iter,
                **(RANKING_IPOPT if ranking else {}), **self.ipopt_options}
            self.meshes[key] = Transcription(declare(self.problem), level,
                                             ipopt_options=options, expand=ranking)
        return self.meshes[key]

    def rescue(self, run: Run) -> Run:
        """Continue a multi-start run stopped at the iteration cap from where it stopped,
        with :data:`RESCUE_MAX_ITER` iterations (on the coarsest level, looser tolerance)."""
        level = self.levels[0]
        rescued = self.transcription(level, False, RESCUE_MAX_ITER).solve(
            run.w, label=run.label, stage="multi-start")
        self.runs.append(rescued)
        return rescued

    def run(self, level: Collocation, w0: np.ndarray, label: str,
            final: bool | None = None) -> Run:
        """Solve on ``level``; the run's stage is ``"multi-start"`` (capped), ``"mesh"``
        (the final mesh at the final tolerance) or ``"continuation"`` (in between)."""
        final = level == self.levels[-1] if final is None else final
        stage = "mesh" if final else "multi-start" if level == self.levels[0] else \
            "continuation"
        run = self.transcription(level, final).solve(w0, label=label, stage=stage)
        self.runs.append(run)
        return run

    def carry(self, run: Run, label: str, to_the_end: bool) -> Run:
        """Carry a coarsest-level run through the finer levels; stop at the first level
        where it does not converge or (unless ``to_the_end``) goes over the top."""
        for coarse, fine in zip(self.levels[:-1], self.levels[1:], strict=True):
            w0 = _carried(run.w, self.transcription(coarse), self.transcription(fine))
            run = self.run(fine, w0, label)
            if not run.success or not (run.swings or to_the_end):
                break
        return run


def _ranked(runs: list[Run], objective: Objective) -> list[Run]:
    """The converged runs, best first: those that keep swinging (never over the top at a
    node) by their objective, then the others by it."""
    return sorted((r for r in runs if r.success),
                  key=lambda r: (not r.swings, -objective.merit(r.objective_value)))


def _to_rescue(first: dict, objective: Objective) -> list[str]:
    """The multi-start runs stopped at the iteration cap that are continued: the
    programme's plans, and -- when fewer than half of the starts converged, so that the cap
    hid the landscape -- up to :data:`RESCUES` of the others that still swing, best
    objective first."""
    capped = [r for r in first.values() if r.status == "Maximum_Iterations_Exceeded"]
    plans = [r.label for r in capped if r.label in (PLAN_LABEL, UNPRICED_LABEL)]
    if 2 * sum(r.success for r in first.values()) >= len(first):
        return plans
    others = sorted((r for r in capped if r.swings and r.label not in plans
                     and np.isfinite(r.objective_value)),
                    key=lambda r: -objective.merit(r.objective_value))
    return plans + [r.label for r in others[:RESCUES]]


def _may_beat(run: Run, reached: float, objective: Objective) -> bool:
    """Whether a coarse run is close enough to the objective ``reached`` on the final mesh
    or by the switching times to be carried on (:data:`CARRY_FRACTION`, on the gain or, for
    an objective minimised, on its reciprocal)."""
    if objective.maximises:
        return run.objective_value >= CARRY_FRACTION * reached
    return CARRY_FRACTION * run.objective_value <= reached


def _starts(problem: Problem, method: Collocation, guesses, programme):
    """The global stage's plans (unless ``programme`` is None) and the structured starts, as
    cable speeds on the final mesh (label -> u, m/s), and the plans' own controls (label ->
    (t, u), the play-out's steps). Under a stroke budget the plan is made twice: with the
    stroke priced into the budget, and as if there were none (its strokes then cut down to
    the budget by the NLP)."""
    started = time.perf_counter()
    starts, plans = {}, {}
    if programme is not None:
        mesh = np.linspace(0.0, problem.horizon.duration, method.intervals + 1)
        planned = {PLAN_LABEL: problem}
        if problem.limits.has_stroke_budget:
            planned[UNPRICED_LABEL] = replace(problem, limits=replace(problem.limits,
                                                                      stroke=math.inf))
        for label, planned_problem in planned.items():
            plan = plan_forcing(planned_problem, programme, label=label)
            starts[label] = grid_average(plan.t, plan.u, mesh)
            plans[label] = plan.t, plan.u
            log.debug("global stage: %s predicts %.4g in %.2f s", label, plan.predicted_gain,
                      plan.wall_s)
    starts.update({**default_guesses(problem, method.intervals), **(guesses or {})})
    return _distinct(starts), plans, time.perf_counter() - started


def _distinct(starts: dict) -> dict:
    """The starts without repeats: a start whose cable speeds equal an earlier one's, value
    for value, is left out (its solve would be the earlier one's). Two laws can give the
    same speeds: on the default problem the swing never reaches either amplitude ceiling,
    and both ceiling starts are the phase-locked pumping they fall back to (measured: two
    identical coarse runs, 0.24 s each at N = 400; 1.6 s each on the 40-swing horizon)."""
    kept: dict = {}
    for label, u in starts.items():
        same = next((other for other, v in kept.items() if np.array_equal(u, v)), None)
        if same is None:
            kept[label] = u
        else:
            log.debug("start %r is %r again: left out", label, same)
    return kept


def _multi_start(search: _Search, starts: dict, labels: list[str]):
    """Start the coarse multi-start of the starts ``labels`` on forked workers
    (:func:`ocp.forked.in_forks`; the coarse NLP built here first, so that every worker
    inherits it) and return the function that waits for it: ``waited(progress)`` gives
    label -> Run, each recorded in ``search.runs`` in the order of ``labels``;
    ``waited(progress, meanwhile)`` calls ``meanwhile(runs so far)`` (label -> Run) while
    the last runs are still on a worker (:func:`ocp.forked.in_forks`)."""
    level = search.levels[0]
    coarse = search.transcription(level, final=False)
    duration = search.problem.horizon.duration
    tasks = [partial(coarse.solve, simulated_guess(coarse, _on_level(starts[label], level,
                                                                     duration)),
                     label=label, stage="multi-start") for label in labels]
    values = in_forks(tasks)

    def waited(progress: bool, meanwhile=None) -> dict:
        runs = values(lambda done: tqdm(done, total=len(tasks), desc="multi-start",
                                        disable=not progress, leave=False),
                      None if meanwhile is None else lambda done: meanwhile(
                          {labels[index]: run for index, run in done.items()}))
        search.runs.extend(runs)
        return dict(zip(labels, runs, strict=True))

    return waited


def _mesh_stage(problem: Problem, method: Collocation, starts: dict, ipopt_options: dict,
                progress: bool, earlier: _Search | None = None, done: dict | None = None):
    """Coarse multi-start, the plan on the final mesh, continuation of the best: returns
    the best final-mesh run (or the last one tried), the search record and the strategy.
    ``earlier`` and ``done`` are the straight stage's search and coarse runs (label ->
    Run), kept rather than solved again."""
    levels = mesh_levels(method, problem)
    search = earlier or _Search(problem, levels, ipopt_options, [], {})
    done = done or {}
    planned = PLAN_LABEL in starts
    # the plan, directly where it is resolved best -- but under a stroke budget, carried up
    # from the coarse mesh like the other starts (measured on the default problem with
    # budgets 2, 8 and 16 m: the same optima, 7.6-9.8 s instead of 8.8-15.6 s; from the
    # budgeted plan IPOPT takes up to 410 iterations on 400 intervals directly); directly
    # also when a level is odd, where the carry is a re-simulated start, not a continuation
    # (benchmark p02, N = 537 from 269: carried 15.685447, directly 16.092367)
    nested = all(_refines(coarse.intervals, fine.intervals)
                 for coarse, fine in zip(levels[:-1], levels[1:], strict=True))
    direct = planned and len(levels) > 1 and not (declare(problem).has_stroke_budget
                                                  and nested)
    waited = _multi_start(search, starts, [
        label for label in starts
        if not (direct and label == PLAN_LABEL) and label not in done])
    if direct:  # while the multi-start runs on the other cores
        final = search.transcription(method)
        plan = final.solve(simulated_guess(final, starts[PLAN_LABEL]), label=PLAN_LABEL,
                           stage="mesh")
    first = {**done, **waited(progress)}
    objective = problem.objective
    for label in _to_rescue(first, objective):
        if label not in done:
            first[label] = search.rescue(first[label])
    finals, chains = [], _ranked(list(first.values()), objective)
    if direct:
        search.runs.append(plan)  # recorded after the multi-start, as solved after it
        finals.append(plan)
        if plan.success and plan.swings:  # carry a structured start only if it may beat it
            chains = [r for r in chains if _may_beat(r, plan.objective_value, objective)]
    for number, run in enumerate(chains[: 1 + FALLBACKS]):
        if len(levels) > 1:
            finals.append(search.carry(run, run.label, number == FALLBACKS))
        else:  # one level: polish the multi-start's run at the final tolerance
            finals.append(search.run(method, run.w, run.label))
        if finals[-1].success and finals[-1].swings:
            break
    if not finals:  # nothing converged anywhere: report the last run made
        finals = [search.runs[-1]]
    ranked = [r for r in _ranked(finals, objective) if r.intervals == method.intervals]
    best = ranked[0] if ranked else finals[-1]
    strategy = (f"best of {len(starts)} starts on {levels[0].intervals} intervals"
                + (f" and the programme's plan on {method.intervals}"
                   if len(levels) > 1 and planned else "")
                + f" ({best.label}"
                + (", continued on " + ", ".join(str(lv.intervals) for lv in levels[1:])
                   if best.label != PLAN_LABEL and len(levels) > 1 else "") + ")")
    if ranked and not best.swings:
        strategy += f"; no start kept swinging on {method.intervals}"
    return best, search, strategy


def _states_at(t: np.ndarray, trajectory) -> np.ndarray:
    """A re-simulation's states ``[theta, omega, r]`` at the nodes ``t``, shape (3, len(t)),
    interpolated linearly between its samples."""
    return np.vstack([np.interp(t, trajectory.t, row)
                      for row in (trajectory.theta, trajectory.omega, trajectory.r)])


STRAIGHT_SAMPLES = 400
"""Samples, at least, of the re-simulation of a start solved straight to the switching
times (its turning points, the states that set the sub-meshes, its gain)."""


@dataclass(frozen=True)
class _Straight:
    """A switching-time solution made straight from a start's control: which start, the
    re-simulation of the start (its gain is reported as ``gain_mesh``), the solution."""

    label: str
    start_check: object
    solution: SwitchingSolution | None


def _straight_from(problem: Problem, dec, t, u, label: str, reference: float,
                   polish: SwitchingTimes, ipopt_options: dict) -> _Straight:
    """The switching times of the control ``u`` on nodes ``t`` (a plan's play-out or a
    coarse optimum), cut at the turning points of its re-simulation; solved again without
    the cuts when that answer falls below ``reference`` (the start's merit,
    :meth:`ocp.problem.Objective.merit`) by more than :data:`SWITCHING_LOSS` or breaks a
    bound, and the better kept."""
    pieces = control_pieces(t, u)
    nodes = np.array([arc.start for arc in pieces] + [problem.horizon.duration])
    # a plan may hold one speed for the whole horizon (theta(0) ~ 1e-6): samples enough for
    # the verification's spectrum on any number of pieces
    check = verify_control(problem, nodes, np.array([arc.u for arc in pieces]),
                           samples_per_interval=max(4, math.ceil(STRAIGHT_SAMPLES / len(pieces))),
                           compiled=True)
    traj = check.trajectory
    # u holds each speed on its arc, so r is monotone there and shortest at an arc's end:
    # the samples of the re-simulation set the sub-meshes as the mesh's nodes would
    x = _states_at(t, traj)
    cuts = _turning_times(problem, traj)
    solution = _restructured(problem, dec, (t, u, x), cuts, polish, ipopt_options)
    if len(cuts) and not _holds(problem, solution, reference):
        uncut = _restructured(problem, dec, (t, u, x), (), polish, ipopt_options)
        solution = max((solution, uncut), key=lambda s: _standing(problem, s))
    if solution is not None:
        solution = replace(solution, run=replace(solution.run, label=label))
    return _Straight(label, check, solution)


STRAIGHT_ABOVE = 800
"""Final meshes of more intervals than this send the plans straight to the switching-time
stage (:func:`_goes_straight`); smaller ones take the mesh stage's path.

The switching-time NLP keeps the arcs of the play-out it starts from, while the mesh NLP
can change them, so the straight path is taken only where the final mesh's NLP is what
costs and the plan was made for the problem's own dynamics. Measured: on 40 swings, 1600
intervals, the mesh stage took 85 s of 89 s; straight, 21.5 s to the same gain to 8
digits. Below, the straight path is faster but not as sure: on the default problem at
N = 400, 2.9 s against 4.2 s by the mesh path, the same optimum (78.63975744 against
78.63975740), and on the ten lossless held-out problems of benchmarks/independent.csv
without a budget (286-898 intervals) the same gains to 6 digits either way; but on a 3-m
cable over 12 s at N = 240 (tests/test_ocp.py's SHORT) straight from the plan 13.112165
(12 arcs, certified), against 13.369247 (14 arcs) by the mesh path, which adds a pump the
play-out did not have. On damped rigs the programme's plan is made without the damping: on
the robust study's rigs (seed 22), at 400 intervals, straight from the plan 40.46 against
44.54 by the mesh stage's path, and 53.51 / 56.48, 35.82 / 37.41, 55.62 / 57.59 on three
others."""


def _goes_straight(problem: Problem, method: Collocation,
                   above: int | None = None) -> bool:
    """Whether the plans go straight to the switching-time stage: for the largest energy
    without a stroke budget, on a lossless pendulum (the quarter-swing programme's own
    model: no damping, no drag), on a final mesh of more than ``above`` intervals (default
    :data:`STRAIGHT_ABOVE`). Under a budget the plans are carried up from the coarse mesh
    like the other starts (measured on the default problem at the heuristic's stroke, 200
    intervals: straight, 1.7631 in 49 s; through the mesh stage, 1.7926 in 25 s, loaded)."""
    above = STRAIGHT_ABOVE if above is None else above
    return (problem.objective.kind == "max_energy" and method.intervals > above
            and problem.pendulum.lossless and not declare(problem).has_stroke_budget)


def _landscape_seen(first: dict) -> bool:
    """Whether at least half of the coarse multi-start converged. When fewer did, the
    iteration cap hid the landscape, and a certified straight answer is only a local one:
    the mesh stage's path is taken as well, and the better kept (measured on a held-out
    short cable released near 45 degrees, every start at the cap: straight from the plan
    13.211, certified; the plan on the final mesh, then its switching times, 14.233)."""
    return 2 * sum(run.success for run in first.values()) >= len(first)


def _certified_straight(problem: Problem, straight: _Straight | None) -> bool:
    """Whether the straight stage's answer is reported as it is: converged, within the
    constraint tolerance on its re-simulation, and certified by its sign rule
    (:attr:`ocp.certificate.Certificate.certified`). An uncertified one sends the search
    down the mesh stage's path too, and the better is kept (measured on a held-out problem
    with active length bounds: straight from the plan 23.83 at agreement 0.67; by the mesh
    stage 24.40)."""
    if straight is None or not _standing(problem, straight.solution)[1]:
        return False
    solution = straight.solution
    return certify(solution.transcription, solution.run, second_opinion=True).certified


def _polished(problem: Problem, dec, solution: SwitchingSolution, polish: SwitchingTimes,
              ipopt_options: dict) -> SwitchingSolution:
    """The first pass's switching times solved again on the full sub-meshes ``polish``,
    from there and cut at their own turning points (measured on the default problem: from
    the plan, 110 iterations on the full sub-meshes at once; 41 on half of them and 11 more
    on the full ones, the same optimum to 1e-9); the first pass if that fails or breaks a
    bound."""
    x = solution.transcription.unpack(solution.run.w)["x"]
    check = _check_of(problem, solution)
    polished = solve_switching_times(dec, solution.t, solution.u, x,
                                     _turning_times(problem, check.trajectory), polish,
                                     ipopt_options, label=solution.run.label)
    if not polished.run.success:
        return solution
    polished = _resolved(problem, dec, polished, polish, ipopt_options)
    if polished.verification.max_violation > max(check.max_violation, CONSTRAINT_TOLERANCE):
        return solution
    return polished


def _straight_stage(problem: Problem, method: Collocation, starts: dict, plans: dict,
                    ipopt_options: dict, progress: bool, polish: SwitchingTimes):
    """The plans straight to the switching-time stage (a first pass on sub-meshes half as
    fine, polished on the full ones by :func:`_polished` unless a coarse optimum's answer
    beats it: :func:`_polish_wanted`); the coarse multi-start of the other starts ranks
    them, and those that may beat the plans' best go to the switching-time stage straight
    from their coarse optimum, on the full sub-meshes (at most ``1 + FALLBACKS``, until one
    holds; measured on the 40-swing horizon sweep, the best coarse optimum reached
    3.98241207 on the full sub-meshes, 3.93740 from half of them). While the multi-start's
    last runs are still on a worker, the best coarse optimum so far goes straight in the
    caller (kept if it is still the best once every run is in: :func:`_Ahead`).
    No NLP on the final mesh: the switching-time NLP grows with the arcs, the mesh NLP with
    N, and from the same structure both reach the same optimum (measured: the default
    problem's plan, 78.63975740 both ways; the 40-swing horizon sweep's best coarse optimum
    on 400 intervals, 3.98241207 straight, as carried through 800 and 1600 intervals).

    Returns the best :class:`_Straight` (None when none converged), the search record, the
    strategy, the time spent in the switching-time stage (s) and the coarse runs."""
    levels = mesh_levels(method, problem)
    search = _Search(problem, levels, ipopt_options, [], {}, ranking=True)
    coarse = search.transcription(levels[0], final=False)
    dec, objective = declare(problem), problem.objective
    waited = _multi_start(search, starts, [label for label in starts if label not in plans])
    started = time.perf_counter()  # the plans' first passes, while the multi-start runs
    arcs_options = {**STRAIGHT_IPOPT, **ipopt_options}  # the switching-time solves'
    planned = [_straight_from(problem, dec, t, u, label, -math.inf, polish.coarsened(),
                              arcs_options) for label, (t, u) in plans.items()]
    plan = max(planned, key=lambda s: _standing(problem, s.solution), default=None)
    ahead = _Ahead(problem, dec, coarse, polish, arcs_options, plan)
    arcs_s = time.perf_counter() - started
    first = waited(progress, ahead.go)
    for label in _to_rescue(first, objective):
        first[label] = search.rescue(first[label])
    found = list(planned)
    for run in ahead.chains(first.values())[: 1 + FALLBACKS]:
        found.append(ahead.straight(run))
        if _standing(problem, found[-1].solution)[1]:
            break
    started = time.perf_counter()
    if plan is not None and plan.solution is not None and _polish_wanted(problem, plan,
                                                                         found):
        found.append(replace(plan, solution=_polished(problem, dec, plan.solution, polish,
                                                      arcs_options)))
    arcs_s += time.perf_counter() - started + ahead.seconds
    best = max(found, key=lambda s: _standing(problem, s.solution), default=None)
    for straight in found:
        if straight.solution is not None:
            search.runs.append(straight.solution.run)
    strategy = (f"best of {len(starts)} starts: {len(first)} on {levels[0].intervals} "
                f"intervals, the programme's plans and the best coarse optima straight to "
                f"the switching times ({best.label if best else 'none converged'})")
    return best, search, strategy, arcs_s, first


POLISH_MARGIN = 0.02
"""A plan's first pass that a coarse optimum's switching times beat by more than this
fraction of its objective is not polished (:func:`_polish_wanted`): the polish refines the
same arcs, it does not find others. Measured on the 40-swing horizon sweep: the polish
moved the plan's first pass from 3.75116952 to 3.75117000 (1.3e-7), while the best coarse
optimum's switching times stood 6.2 % above (3.98241207); left out, the caller took up
coarse runs 1.0 s sooner."""


def _polish_wanted(problem: Problem, plan: _Straight, found: list) -> bool:
    """Whether the plan's first pass is polished on the full sub-meshes: unless it stands
    (converged, within the constraint tolerance) and an answer from a coarse optimum stands
    above it by more than :data:`POLISH_MARGIN` of its merit. A first pass that breaks a
    bound on the half sub-meshes is always polished: it may hold on the full ones
    (measured on a damped rig: the plan 65.48 once polished)."""
    ours = _standing(problem, plan.solution)
    if not ours[1]:
        return True
    others = [_standing(problem, s.solution) for s in found if s is not plan]
    best = max((o for o in others if o[1]), default=None)
    return best is None or best[2] - ours[2] <= POLISH_MARGIN * abs(ours[2])


class _Ahead:
    """The straight stage's coarse optima to the switching times, one of them possibly
    solved ahead, while the multi-start's last runs were still on a worker: the best
    coarse optimum seen then (:meth:`go`). The result is the same either way, since a
    straight solve depends only on its coarse run; only the time differs."""

    def __init__(self, problem: Problem, dec, coarse: Transcription, polish: SwitchingTimes,
                 ipopt_options: dict, plan: _Straight | None) -> None:
        self.problem, self.dec, self.coarse = problem, dec, coarse
        self.polish, self.ipopt_options, self.plan = polish, ipopt_options, plan
        self.solved: dict = {}  # label -> (run, _Straight)
        self.seconds = 0.0

    def chains(self, runs) -> list[Run]:
        """The converged coarse runs that may beat the plans' best first pass, best first."""
        objective = self.problem.objective
        chains = _ranked(list(runs), objective)
        if self.plan is not None and _standing(self.problem, self.plan.solution)[1]:
            value = self.plan.solution.run.objective_value
            chains = [r for r in chains if _may_beat(r, value, objective)]
        return chains

    def go(self, runs: dict) -> None:
        """Solve the best of the coarse runs so far straight (``runs``: label -> Run)."""
        chains = self.chains(runs.values())
        if chains:
            self.straight(chains[0])

    def straight(self, run: Run) -> _Straight:
        """The switching times straight from the coarse optimum ``run``."""
        if run.label in self.solved and self.solved[run.label][0] is run:
            return self.solved[run.label][1]
        started, values = time.perf_counter(), self.coarse.unpack(run.w)
        straight = _straight_from(self.problem, self.dec, values["t"], values["u"],
                                  run.label, self.problem.objective.merit(run.objective_value),
                                  self.polish, self.ipopt_options)
        self.solved[run.label] = run, straight
        self.seconds += time.perf_counter() - started
        return straight


def _landscape(search: _Search, reported: str) -> tuple[LandscapeRow, ...]:
    rows, meshed = {}, {run.label for run in search.runs if run.stage == "mesh"}
    for run in search.runs:
        row = rows.setdefault(run.label, {"label": run.label, "coarse_gain": math.nan,
                                          "final_gain": math.nan, "regime": "failed",
                                          "iterations": 0, "coarse_objective": math.nan,
                                          "final_objective": math.nan})
        row["iterations"] += run.iterations
        if run.stage == "multi-start":
            row["coarse_gain"], row["coarse_objective"] = run.gain, run.objective_value
        # the final mesh's solve, or (solved straight, with none) the last switching times
        if run.stage == "mesh" or (run.stage == "arcs" and run.label not in meshed):
            row["final_gain"], row["final_objective"] = run.gain, run.objective_value
        row["regime"] = ("failed" if not run.success else
                         "swinging" if run.swings else "over the top")
    return tuple(LandscapeRow(**row, reported=row["label"] == reported)
                 for row in rows.values())


def _turning_times(problem: Problem, trajectory) -> np.ndarray:
    """Where to cut arcs at a turning point: everywhere the swing turns, when the tension
    or the angle is bounded (else nowhere)."""
    lim = problem.limits
    if not (lim.taut or lim.bounds_angle):
        return np.empty(0)
    return trajectory.t_turn


def _switching_stage(problem: Problem, method: Collocation, mesh_run: Run,
                     transcription: Transcription, check, ipopt_options: dict,
                     polish: SwitchingTimes | None = None) -> SwitchingSolution | None:
    """Solve for the exact switching times from the mesh solution, its arcs cut at every
    turning point of its re-simulation; if the solve stretched an arc to the bound of its
    sub-intervals, solve again from there with the arcs' new lengths (at most
    ``RESTRUCTURES`` times). When that answer loses to the mesh solution or breaks a bound
    (:func:`_holds`), solve again from the mesh solution without the cuts and keep the
    better (:func:`_standing`)."""
    values = transcription.unpack(mesh_run.w)
    polish = polish or SwitchingTimes().for_mesh(method)
    dec = declare(problem)
    start = values["t"], values["u"], values["x"]
    cuts = _turning_times(problem, check.trajectory)
    solution = _restructured(problem, dec, start, cuts, polish, ipopt_options)
    if len(cuts) and not _holds(problem, solution,
                                problem.objective.merit(mesh_run.objective_value)):
        log.info("switching times from the turning cuts lost to the mesh solution or broke "
                 "a bound; solving them again without the cuts")
        uncut = _restructured(problem, dec, start, (), polish, ipopt_options)
        solution = max((solution, uncut), key=lambda s: _standing(problem, s))
    if problem.objective.kind == "min_energy" and solution is not None:
        solution = _warm_polished(problem, dec, solution, polish, ipopt_options)
    return solution


WARM_POLISH = {"mu_init": 1e-9, "warm_start_init_point": "yes", "bound_push": 1e-9,
               "bound_frac": 1e-9}
"""IPOPT options of the damping optimum's last polish (:func:`_warm_polished`): a barrier
started where it would end, so that IPOPT stays by the start instead of first pushing the
short arcs away from their bounds."""


def _warm_polished(problem: Problem, dec, solution: SwitchingSolution, polish: SwitchingTimes,
                   ipopt_options: dict) -> SwitchingSolution:
    """A damping optimum's switching times, unless they obey the sign rule on
    :data:`CERTIFIED` of the time already, solved again twice per pass, each without the
    turning cuts, with the objective scaled to 1 (:func:`_unit_objective`) and IPOPT's
    barrier started small (:data:`WARM_POLISH`): from themselves, and from a needle where
    they break the certificate's sign rule worst (:meth:`ocp.certificate.Certificate.
    needle`, the costates confirmed by the second opinion); the best of the three kept
    (:func:`_standing`: converged, within the bounds on its re-simulation, lower E(T)/E(0)),
    until E(T)/E(0) settles (:data:`WARM_SETTLED`, at most :data:`WARM_POLISHES` passes).

    Why: a swing cancelled to a small E(T) is a rugged landscape, and the solve cut at the
    turning points stops where those constraints carry multipliers, its switch times not
    stationary for the exact dynamics. Measured on the default pendulum damped over 60 s
    (``python run_ocp.py solve --config study/examples/damping.toml``): the cut solve ends at
    E(T)/E(0) = 2.2395e-5 (agreement 0.969); the first pass's polish reaches 8.6694e-6 and
    its needle 8.6610e-6, the second pass's needle 5.4744e-6 (the polish from itself
    2.1661e-5), where it settles, certified (agreement 0.9999991, the sign undetermined on
    0.48 % of the horizon). Without the scaling the polishes stop at 8.0999e-6, with the
    cable held 1.4 mm off its 1-m bound by the barrier and the rule broken on 4.9 % of the
    time.

    Each polish starts from the states of the last answer's re-simulation (measured with the
    objective unscaled: from the NLP's own states the second polish ends at 8.7382e-6, where
    the first did)."""
    if certify(solution.transcription, solution.run).agreement >= CERTIFIED:
        return solution  # the rule holds already: nothing for the polish to find
    for _ in range(WARM_POLISHES):
        before = solution.run.objective_value
        scaled = _unit_objective(dec, before)
        traj = _check_of(problem, solution).trajectory
        tried = [_warm_solve(problem, scaled, solution.t, solution.u,
                             _states_at(solution.t, traj), polish, ipopt_options)]
        t, u = certify(solution.transcription, solution.run,
                       second_opinion=True).needle(solution.u)
        x = np.vstack([np.interp(t, solution.t, row)
                       for row in solution.transcription.unpack(solution.run.w)["x"]])
        tried.append(_warm_solve(problem, scaled, t, u, x, polish, ipopt_options))
        solution = max([solution, *(s for s in tried if s is not None)],
                       key=lambda s: _standing(problem, s))
        if solution.run.objective_value > before * (1 - WARM_SETTLED):
            break  # settled (or the polish lost)
    return solution


def _warm_solve(problem: Problem, dec, t, u, x, polish: SwitchingTimes,
                ipopt_options: dict) -> SwitchingSolution | None:
    """The switching times of the control (t, u) from the states x (3, M + 1), no turning
    cuts, IPOPT's barrier started small (:data:`WARM_POLISH`), sub-meshes resolved; None
    when IPOPT does not converge."""
    warm = solve_switching_times(dec, t, u, x, (), polish, {**ipopt_options, **WARM_POLISH},
                                 label="switching times, warm polish")
    return _resolved(problem, dec, warm, polish, ipopt_options) if warm.run.success else None


def _unit_objective(dec, value: float):
    """The declaration with its objective scaled to 1 at ``value`` (E(T)/E(0) of the
    solution polished): IPOPT's tolerances and barrier are absolute, and at E(T)/E(0) ~ 1e-5
    the switching function is ~ 1e-6, below the switching-time NLP's tolerance (1e-7) and
    level with the multiplier mu / (r - r_min) that a barrier mu = 1e-9 puts on a length
    bound 1 mm away. Measured on the default pendulum damped: unscaled, the polish keeps
    r >= 1.0014 m at the cable's shortest, where the bound's barrier multipliers are 7e-7;
    scaled, r touches 1 m and E(T)/E(0) falls lower (docs/MODEL.md §3.4)."""
    return replace(dec, objective_scale=dec.objective_scale / max(abs(value), 1e-300))


WARM_POLISHES = 4
"""Warm passes at most, each from the last's best (:func:`_warm_polished`)."""

WARM_SETTLED = 1e-4
"""The polishes stop when E(T)/E(0) falls by less than this fraction."""


def _check_of(problem: Problem, solution: SwitchingSolution):
    """The solution's re-simulation: the one it carries, else one made now (compiled: a
    decision on the way, not the reported verification)."""
    return solution.verification or verify_control(problem, solution.t, solution.u,
                                                   compiled=True)


def _standing(problem: Problem, solution: SwitchingSolution | None) -> tuple:
    """Rank of a switching-time solution: converged, then within the constraint tolerance
    on its re-simulation, then by its objective."""
    if solution is None or not solution.run.success:
        return (False, False, -math.inf)
    check = _check_of(problem, solution)
    return (True, check.max_violation <= CONSTRAINT_TOLERANCE,
            problem.objective.merit(solution.run.objective_value))


def _holds(problem: Problem, solution: SwitchingSolution | None, reference: float) -> bool:
    """Whether the switching-time solution keeps the ``reference`` merit (the solution it
    started from, :meth:`ocp.problem.Objective.merit`) within :data:`SWITCHING_LOSS` and
    re-simulates within the constraint tolerance."""
    converged, feasible, merit = _standing(problem, solution)
    return converged and feasible and merit >= reference - SWITCHING_LOSS * abs(reference)


def _restructured(problem: Problem, dec, start, cuts, polish: SwitchingTimes,
                  ipopt_options: dict) -> SwitchingSolution | None:
    """The switching times from the mesh solution ``start = (t, u, x)`` with arcs cut at
    ``cuts``, restructured (stretched arcs, needles) and with sub-meshes resolved."""
    t, u, x = start
    solution = solve_switching_times(dec, t, u, x, cuts, polish, ipopt_options)
    if not solution.run.success and len(cuts):
        log.info("switching times did not converge (%s); retrying without turning cuts",
                 solution.run.status)
        solution = solve_switching_times(dec, t, u, x, (), polish, ipopt_options)
    for _ in range(RESTRUCTURES):
        if not solution.run.success:
            break
        x = solution.transcription.unpack(solution.run.w)["x"]
        if solution.stretched:  # the same arcs, each on sub-intervals for its new length
            t, u = solution.t, solution.u
        else:  # a needle where the control breaks the certificate's sign rule worst
            certificate = certify(solution.transcription, solution.run)
            if certificate.agreement >= CERTIFIED:
                break
            t, u = certificate.needle(solution.u)
            x = np.vstack([np.interp(t, solution.t, row) for row in x])
        moved = verify_control(problem, t, u, compiled=True)
        again = solve_switching_times(dec, t, u, x, _turning_times(problem, moved.trajectory),
                                      polish, ipopt_options)
        if not (again.run.success and problem.objective.merit(again.run.objective_value)
                >= problem.objective.merit(solution.run.objective_value)
                - 1e-9 * abs(solution.run.objective_value)):
            break  # not better: the structure stays
        solution = again
    if not solution.run.success:
        return None
    return _resolved(problem, dec, solution, polish, ipopt_options)


def _resolved(problem: Problem, dec, solution: SwitchingSolution, polish: SwitchingTimes,
              ipopt_options: dict) -> SwitchingSolution:
    """The same arcs on sub-meshes twice as fine (at most ``SUBMESH_REFINEMENTS`` times)
    while the solution's NLP gain and its re-simulation differ by more than the
    verification allows: the sub-meshes, not the structure, are then what is wrong. A
    re-simulation that breaks a constraint (a turning point the arcs were not cut at, so
    that the tension or the angle is bounded only at the nodes around it: measured, a
    rig's last swing turning at 59.28 s of 60, slack by 6.7e-3 m/s²; a held-out problem's
    2.6-m cable, a new turning point inside a 0.46-s sub-interval of a let-out arc, slack
    by 0.18 m/s²) is solved again on the same sub-meshes, cut at its own turning points.
    The returned solution carries its verification."""
    check = verify_control(problem, solution.t, solution.u, compiled=True)
    for _ in range(SUBMESH_REFINEMENTS):
        gap_held = gain_gap(solution.run.gain, check.gain) <= GAIN_TOLERANCE
        if gap_held and check.max_violation <= CONSTRAINT_TOLERANCE:
            break
        polish = polish if gap_held else polish.refined()
        x = solution.transcription.unpack(solution.run.w)["x"]
        finer = solve_switching_times(dec, solution.t, solution.u, x,
                                      _turning_times(problem, check.trajectory), polish,
                                      ipopt_options, label="switching times, sub-meshes refined"
                                      if not gap_held else "switching times, cut again")
        if not finer.run.success:
            break
        solution = finer
        check = verify_control(problem, solution.t, solution.u, compiled=True)
    return replace(solution, verification=check)


SWITCHING_LOSS = 1e-3
"""A switching-time solution from the turning cuts that falls this fraction below the mesh
solution's objective, or breaks a bound on its re-simulation, is solved again without the
cuts, and the better kept (measured on a held-out problem with active length bounds: from
the cuts 20.05 with the tension broken by 0.19 m/s^2, against the mesh solution's 24.43)."""


def check_solve_arguments(problem, method, guesses, ipopt_options, progress, programme,
                          switching) -> tuple[Collocation, dict]:
    """Refuse, naming the argument, what :func:`solve` cannot use, before any work; return
    the method (the default if None) and the IPOPT options checked against IPOPT's list
    (:func:`ocp.ipopt_options.check_ipopt_options`, the command line's check)."""
    check_instance("problem", problem, Problem)
    method = Collocation() if method is None else check_instance("method", method, Collocation)
    if not isinstance(progress, (bool, np.bool_)):
        raise InputError(f"progress must be True or False, got {progress!r}")
    for name, value, cls in (("programme", programme, QuarterSwingProgramme),
                             ("switching", switching, SwitchingTimes)):
        if value is not None:
            check_instance(name, value, cls)
    if guesses is not None:
        if not isinstance(guesses, Mapping):
            raise InputError(f"guesses must be a mapping of labels to cable speeds, got "
                             f"{type(guesses).__name__}")
        for label, u in guesses.items():
            try:
                speeds = np.asarray(u, dtype=float)
            except (TypeError, ValueError):
                raise InputError(f"guesses[{label!r}] must be numbers, got {u!r:.80}") from None
            if speeds.shape != (method.intervals,) or not np.isfinite(speeds).all():
                raise InputError(f"guesses[{label!r}] must hold {method.intervals} finite cable "
                                 f"speeds (one per interval), got shape {speeds.shape}")
    checked = check_ipopt_options(ipopt_options or {}, "ipopt_options") if ipopt_options \
        else {}
    return method, checked


def solve(problem: Problem, method: Collocation | None = None, *,
          guesses: Mapping[str, np.ndarray] | None = None, ipopt_options: dict | None = None,
          progress: bool = False, programme: QuarterSwingProgramme | None = PROGRAMME,
          switching: SwitchingTimes | None = SWITCHING) -> OCPResult:
    """Find the best optimal forcing this pipeline reaches, make its switches exact, and
    verify and certify it.

    Parameters
    ----------
    problem : Problem
    method : Collocation, optional
        The mesh stage's transcription (default: Radau, degree 3, 400 intervals).
    guesses : mapping of str to ndarray, optional
        Extra cable-speed starts on the final mesh, shape (N,), m/s (for example the
        impulse heuristic averaged over each interval).
    ipopt_options : dict, optional
        Extra IPOPT options for every NLP.
    progress : bool
        Show a progress bar over the starts.
    programme : QuarterSwingProgramme or None
        The global stage's grids; None leaves the global stage out (the structured starts
        alone).
    switching : SwitchingTimes or None
        The switching-time stage's sub-meshes (its scheme None: the mesh stage's); None
        leaves the stage out and reports the mesh solution. With a finite
        ``limits.max_acceleration`` the winch's own switching-time stage runs only when
        ``switching.winch`` is True (see :class:`ocp.arcs.SwitchingTimes`).

    Returns
    -------
    OCPResult
        ``success`` is False, with IPOPT's status, when the reported solve did not converge
        or its re-simulation does not verify it; the arrays then hold what was reached,
        re-simulated all the same. With a finite ``limits.max_acceleration`` this pipeline
        solves the ideal winch's problem, and :func:`ocp.winch.winch_optimum` starts from
        its optimum (u continuous, ``acceleration`` per interval, the certificate of
        :mod:`ocp.winch_certificate` when its switching-time stage's answer is kept).
    """
    method, ipopt_options = check_solve_arguments(problem, method, guesses, ipopt_options,
                                                  progress, programme, switching)
    if problem.limits.finite_winch:  # r'' the control: ocp.winch, from the ideal optimum
        from ocp.winch import check_winch_problem, start_problem, winch_optimum

        check_winch_problem(problem, problem.limits.max_acceleration)
        ideal = solve(start_problem(problem), method, guesses=guesses,
                      ipopt_options=ipopt_options, progress=progress, programme=programme,
                      switching=switching)
        return warn_if_failed(winch_optimum(problem, method, ideal, ipopt_options,
                                            switching=switching is not None and switching.winch))
    if problem.objective.kind == "min_time":  # T free: reach the target, then the fastest
        from ocp.fastest import solve_min_time

        return solve_min_time(problem, method, guesses=guesses, ipopt_options=ipopt_options,
                              progress=progress, programme=programme, switching=switching)
    started = time.perf_counter()
    starts, plans, global_s = _starts(problem, method, guesses, programme)
    mesh_started = time.perf_counter()
    straight, earlier, done, arcs_s = None, None, None, 0.0
    if switching is not None and plans and _goes_straight(problem, method):
        straight, earlier, strategy, arcs_s, done = _straight_stage(
            problem, method, starts, plans, ipopt_options, progress,
            switching.for_mesh(method))
        if _certified_straight(problem, straight) and _landscape_seen(done):
            stage_times = {"global": global_s,
                           "mesh": time.perf_counter() - mesh_started - arcs_s,
                           "switching": arcs_s}
            return warn_if_failed(_result(
                problem, method, None, None, straight.start_check, straight.solution,
                earlier, strategy, started, stage_times, True, straight.label))
        log.info("no certified switching-time solution straight from the starts; the mesh "
                 "stage's path as well")
    best, search, strategy = _mesh_stage(problem, method, starts, ipopt_options, progress,
                                         earlier, done)
    # the level the reported run was solved on (a continuation level when every run on
    # the final mesh failed)
    transcription = search.transcription(
        next(level for level in search.levels if level.intervals == best.intervals))
    mesh_values = transcription.unpack(best.w)
    # compiled: for the arc cuts; scipy's verifies it if it is the answer (_result)
    mesh_check = verify_control(problem, mesh_values["t"], mesh_values["u"], compiled=True)
    switching_started = time.perf_counter()
    solution = None
    if switching is not None and best.success and best.intervals == method.intervals:
        solution = _switching_stage(problem, method, best, transcription, mesh_check,
                                    ipopt_options, switching.for_mesh(method))
        if _lost_to_mesh(problem, solution, mesh_check):
            strategy += (f"; the switching times ({solution.verification.gain:.6g}) {LOST} "
                         f"({mesh_check.gain:.6g}), which is reported")
            solution = None
    finished = time.perf_counter()
    stage_times = {"global": global_s, "mesh": switching_started - mesh_started - arcs_s,
                   "switching": finished - switching_started + arcs_s}
    if _straight_kept(problem, straight, solution):
        return warn_if_failed(_result(
            problem, method, None, None, straight.start_check, straight.solution, search,
            strategy + f"; the straight switching times ({straight.label}) kept", started,
            stage_times, True, straight.label))
    result = _result(problem, method, best, transcription, mesh_check, solution, search,
                     strategy, started, stage_times, switching is not None)
    return warn_if_failed(result)


def _lost_to_mesh(problem: Problem, solution: SwitchingSolution | None, mesh_check) -> bool:
    """Whether the switching-time answer is worse than the mesh solution it started from,
    both re-simulated (an energy objective): more than :data:`SWITCHING_LOSS` of its gain
    below it, or breaking a bound the mesh solution keeps. Both the cut and the uncut
    solves can lose (measured, with the mesh stage's NLP expanded: the held-out p15's
    switching times 6.4922, its mesh solution 6.6470); the mesh solution is then the
    better answer, and is reported."""
    if solution is None or not solution.run.success or \
            problem.objective.kind not in ("max_energy", "min_energy") or \
            mesh_check.max_violation > CONSTRAINT_TOLERANCE:
        return False
    check = _check_of(problem, solution)
    ours, mesh = (problem.objective.merit(gain) for gain in (check.gain, mesh_check.gain))
    return check.max_violation > CONSTRAINT_TOLERANCE or \
        ours < mesh - SWITCHING_LOSS * abs(mesh)


TIE = 1e-7
"""Relative difference in the objective below which two answers tie (:func:`_straight_kept`)."""


def _straight_kept(problem: Problem, straight: _Straight | None,
                   solution: SwitchingSolution | None) -> bool:
    """Whether the straight answer is reported rather than the mesh stage's path's: it
    ranks above it (:func:`_standing`), and by more than :data:`TIE` of the objective when
    both stand. At a tie the mesh path's answer is reported: the straight one came this
    way because it was not certified or its multi-start hid the landscape (measured on the
    held-out p15, 493 intervals: both 6.661514, the straight answer at agreement 0.495, the
    mesh path's at 1.000)."""
    if straight is None:
        return False
    ours, theirs = _standing(problem, straight.solution), _standing(problem, solution)
    if ours[:2] != theirs[:2] or not ours[1]:
        return ours > theirs
    return ours[2] - theirs[2] > TIE * max(abs(theirs[2]), 1e-300)


def _result(problem, method, best, transcription, mesh_check, solution, search, strategy,
            started, stage_times, switching_asked, reported_label=None) -> OCPResult:
    """The OCPResult of the reported solve: the switching-time ``solution`` if any, else
    the mesh run ``best``. ``best`` and ``transcription`` are None when the switching times
    were solved straight from a start (``reported_label``; ``mesh_check`` then re-simulates
    that start)."""
    verify_started = time.perf_counter()
    runs = list(search.runs)
    if solution is not None:
        if not any(run is solution.run for run in runs):  # the straight stage's are in
            runs.append(solution.run)
        t, u, x, arcs, check = _without_short_arcs(
            problem, solution.t, solution.u,
            solution.transcription.unpack(solution.run.w)["x"], solution.arcs,
            solution.verification)
        reported = solution.run
        certificate = certify(solution.transcription, solution.run, second_opinion=True)
        strategy += f"; exact switching times ({len(arcs)} arcs)"
    else:
        values = transcription.unpack(best.w)
        t, u, x, reported, arcs = values["t"], values["u"], values["x"], best, ()
        check, certificate = mesh_check, None
        if check.integrator != "scipy":  # the reported control: scipy's own
            check = verify_control(problem, t, u)
        if best.success and switching_asked and LOST not in strategy:
            strategy += "; switching times did not converge: the mesh solution is reported"
    verdict = judge(reported.success, reported.status, reported.gain, check.gain,
                    check.violations)
    stage_times = {**stage_times, "verify": time.perf_counter() - verify_started}
    theta, omega, r = x
    return OCPResult(
        success=verdict.success, status=reported.status,
        message=verdict.message(strategy) + _regime_note(check), problem=problem,
        method=method, t=t, theta=theta, omega=omega, r=r, u=u, gain=reported.gain,
        resimulated_gain=check.gain, verified=verdict.verified,
        solve_time_s=time.perf_counter() - started,
        iterations=sum(run.iterations for run in runs), strategy=strategy,
        starts=tuple(runs), arcs=tuple(arcs), gain_mesh=mesh_check.gain,
        certificate=certificate,
        landscape=_landscape(search, reported_label or best.label),
        stage_times=stage_times, verification=check,
        decision=None if best is None else best.w,
        objective_value=reported.objective_value,
        **({"certificate_note": LOST_NOTE} if LOST in strategy else {}))


LOST = "lost to the mesh solution"
"""The phrase of the strategy when :func:`_lost_to_mesh` gave the mesh solution."""

LOST_NOTE = ("the switching times lost to the mesh solution, which is reported; the sign rule "
             "is checked on exact switching times only")
"""Why such a result has no certificate (summary.json's ``certified_reason``)."""


def _without_short_arcs(problem: Problem, t, u, x, arcs, check=None):
    """The switching-time solution with its arcs of at most ``SHORTEST_ARC`` merged away
    (:func:`ocp.arcs.drop_short_arcs`), and its verification; the solution as solved when
    the merge would break a constraint by more than the tolerance (short arcs on an active
    final-length bound add up: merging ten of them can cost more than 1e-6 m). ``check`` is
    the solution's verification when it was already made.

    Under ``min_energy`` nothing is merged: the swing's map contracts E(T) some 600-fold,
    so that merging arcs of 1e-6 s moved the default damping optimum's E(T)/E(0) by 3.7e-4
    of itself, and the reported control would no longer be the certified one."""
    if check is None or check.integrator != "scipy":  # the reported control: scipy's own
        check = verify_control(problem, t, u)
    if problem.objective.kind == "min_energy":
        return t, u, x, tuple(arcs), check
    merged = drop_short_arcs(t, u, x, arcs)
    if len(merged[3]) == len(arcs):
        return t, u, x, tuple(arcs), check
    merged_check = verify_control(problem, merged[0], merged[1])
    if merged_check.max_violation <= max(check.max_violation, CONSTRAINT_TOLERANCE):
        return (*merged, merged_check)
    return t, u, x, tuple(arcs), check


def _regime_note(check) -> str:
    """A warning in words when the re-simulated swing leaves the regime of a taut cable.

    A tension below zero by no more than the verification's constraint tolerance is a taut
    cable (an optimum at the tension bound touches it to round-off). The angle named is the
    largest |theta| the swing reaches, not ``max_amplitude``: that is the energy's amplitude
    ``arccos(1 - E/(g r))``, which exceeds the largest angle while the cable is pulled in.
    """
    if check.over_the_top:
        return ("; note: the mass swings over the top (angular energy above 2 g r), "
                f"cable tension down to {check.min_tension:.3g} m/s^2 per unit mass")
    if check.min_tension < -CONSTRAINT_TOLERANCE:
        return (f"; note: the swing reaches |theta| = {check.max_abs_theta:.4g} rad "
                f"({np.degrees(check.max_abs_theta):.0f} degrees), where a cable would go "
                f"slack (tension down to {check.min_tension:.3g} m/s^2 per unit mass)")
    return ""


def refine(result: OCPResult, ipopt_options: dict | None = None) -> OCPResult:
    """Solve the switching times again with every arc's sub-mesh twice as fine, from the
    result's own arcs: the change of the gain measures what the sub-meshes still cost.

    A result without arcs (its switching-time stage failed) is refined on the uniform
    mesh of 2N intervals instead.
    """
    check_instance("result", result, OCPResult)
    if result.acceleration is not None:
        raise InputError("result: a winch of finite limits.max_acceleration has no switching "
                         "times to refine (solve it on a finer method instead)")
    ipopt_options = check_ipopt_options(ipopt_options, "ipopt_options") if ipopt_options \
        else {}
    started = time.perf_counter()
    problem = result.problem
    if not result.arcs:
        fine = replace(result.method, intervals=2 * result.method.intervals)
        return solve(problem, fine, ipopt_options=ipopt_options)
    dec = declare(problem)
    polish = SWITCHING.for_mesh(result.method).refined()
    cuts = _turning_times(problem, result.verification.trajectory)
    x = np.vstack([result.theta, result.omega, result.r])
    solution = solve_switching_times(dec, result.t, result.u, x, cuts, polish,
                                     ipopt_options, label="refined switching times")
    check = verify_control(problem, solution.t, solution.u)
    theta, omega, r = solution.transcription.unpack(solution.run.w)["x"]
    verdict = judge(solution.run.success, solution.run.status, solution.run.gain, check.gain,
                    check.violations)
    strategy = f"{result.strategy}; sub-meshes refined twice"
    return warn_if_failed(replace(
        result, success=verdict.success, status=solution.run.status,
        message=verdict.message(strategy) + _regime_note(check), t=solution.t, theta=theta,
        omega=omega, r=r, u=solution.u, gain=solution.run.gain,
        resimulated_gain=check.gain, verified=verdict.verified,
        solve_time_s=result.solve_time_s + time.perf_counter() - started,
        strategy=strategy, starts=(*result.starts, solution.run), arcs=solution.arcs,
        objective_value=solution.run.objective_value,
        certificate=certify(solution.transcription, solution.run, second_opinion=True),
        verification=check))
