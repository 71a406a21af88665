"""Benchmark (not a test): how the optimum's objective changes from N to 2N intervals.

The issue's criterion: E(T)/E(0) changes by less than 0.5 % from N to 2N on the default
problem. Two measurements per problem tell the search apart from the discretisation:

- ``solve N, refine 2N``: the strategy end to end at N (:func:`ocp.solve.solve`), then
  :func:`ocp.solve.refine` to 2N; the change is what a user sees in ``--refine``;
- ``one optimum, N and 2N``: the finest optimum of this benchmark (the solve at the
  largest N, refined to twice that) averaged onto every coarser mesh and polished there by
  one IPOPT run: the same local optimum on each mesh, so its change from N to 2N is the
  discretisation alone (piecewise-constant u cannot switch between mesh points).

A third row per run shows what lies above the swinging optima: on the default problem at
N = 400, the start that pulls in for 85 % of each swing and then lets out
(:func:`ocp.guess.phase_locked_guess` with switch 0.85, return 0.3) solved on 100 intervals
and continued on 200 and 400 as the strategy continues its best start, re-simulated, with
its swing regime (over the top, smallest cable tension).

Problems: the default problem (``ocp/examples/default.toml``), and the comparison's
budgeted problem (the same pendulum with the impulse heuristic's own descent and cable
travel as limits, :func:`ocp.compare.compare_forcings`).

Usage: ``python -m benchmarks.bench_mesh [--quick]``.
"""

from __future__ import annotations

import argparse
import logging
import time
import warnings
from dataclasses import replace

import numpy as np

from models.heuristic import simulate_heuristic
from ocp.collocation import Transcription
from ocp.compare import HEURISTIC_PHASES
from ocp.guess import phase_locked_guess, prolong, restrict, simulated_guess
from ocp.problem import EXAMPLE_CONFIG, Collocation, Problem, load_config
from ocp.result import SolveWarning
from ocp.solve import refine, solve
from ocp.verify import verify_control

__all__ = ["run", "budgeted_problem", "TARGET", "SIZES", "QUICK_SIZES"]

log = logging.getLogger(__name__)

TARGET = 0.005
"""The issue's bound on the relative change of the objective from N to 2N."""

SIZES = {"mesh_default": (200, 400, 800), "mesh_heuristic_budget": (200, 400)}
QUICK_SIZES = {"mesh_default": (200, 400), "mesh_heuristic_budget": (200,)}
"""N per problem (the budgeted problem's solves at 800 and refinements to 1600 take
minutes: measured 98 s for the pair)."""


def budgeted_problem(problem: Problem) -> Problem:
    """``problem`` with the impulse heuristic's own descent (both bounds) and cable travel
    (stroke budget) as limits, as in :func:`ocp.compare.compare_forcings`."""
    pend, lim, T = problem.pendulum, problem.limits, problem.horizon.duration
    heur = simulate_heuristic(pend.initial_state, T, *HEURISTIC_PHASES, g=pend.g,
                              pull_speed=lim.pull_speed, let_speed=lim.let_speed)
    rate = float(heur.r[-1] - heur.r[0]) / T
    stroke = float(np.sum(np.abs(heur.u[:-1]) * np.diff(heur.t)))
    return replace(problem, limits=replace(lim, min_descent_rate=rate, max_descent_rate=rate,
                                           stroke=stroke))


def _check(change: float) -> str:
    return f"{'PASS' if abs(change) < TARGET else 'FAIL'} |change| < {TARGET:.1%}"


def _refinement_rows(case: str, problem: Problem, method: Collocation, sizes) -> tuple:
    rows, finest = [], None
    for n in sizes:
        started = time.perf_counter()
        coarse = solve(problem, replace(method, intervals=n))
        fine = refine(coarse)
        wall = time.perf_counter() - started
        change = fine.resimulated_gain / coarse.resimulated_gain - 1
        rows.append({"case": case, "tool": "solve N, refine 2N", "size": n, "wall_s": wall,
                     "iterations": coarse.iterations + fine.starts[-1].iterations,
                     "result": f"gain={coarse.resimulated_gain:.6g} "
                               f"refined={fine.resimulated_gain:.6g} change={change:+.3%} "
                               f"success={coarse.success and fine.success} "
                               f"swings={not fine.verification.over_the_top}",
                     "result_check": _check(change)})
        finest = fine
    return rows, finest


def _one_optimum_rows(case: str, problem: Problem, finest, sizes) -> list[dict]:
    """The finest optimum averaged onto each mesh of ``sizes`` and polished there."""
    gains, rows = {finest.method.intervals: finest.resimulated_gain}, []
    for n in sorted(sizes, reverse=True):
        mesh = Transcription(problem, replace(finest.method, intervals=n))
        u = restrict(finest.u, n)
        started = time.perf_counter()
        run = mesh.solve(simulated_guess(mesh, u))
        wall = time.perf_counter() - started
        gains[n] = run["gain"]
        change = gains[2 * n] / gains[n] - 1 if 2 * n in gains else float("nan")
        rows.append({"case": case, "tool": "one optimum, N and 2N", "size": n, "wall_s": wall,
                     "iterations": run["iterations"],
                     "result": f"gain={run['gain']:.6g} change_to_2N={change:+.3%} "
                               f"status={run['status']} from={finest.method.intervals}",
                     "result_check": _check(change) if np.isfinite(change) else ""})
    return rows[::-1]


def _over_the_top_row(problem: Problem, method: Collocation) -> dict:
    """One start that pulls in for most of each swing, continued 100 -> 200 -> 400 as the
    strategy continues its best start: where the search goes without the preference for
    swinging optima."""
    started = time.perf_counter()
    levels = [replace(method, intervals=n) for n in (100, 200, 400)]
    coarse = Transcription(problem, levels[0], {"tol": 1e-6})
    u = phase_locked_guess(problem, method.intervals, 0.85, return_below=0.3)
    run = coarse.solve(simulated_guess(coarse, restrict(u, levels[0].intervals)))
    iterations = run["iterations"]
    for previous, level in zip(levels, levels[1:], strict=False):
        mesh = Transcription(problem, level, {"tol": 1e-6} if level != levels[-1] else {})
        run = mesh.solve(prolong(run["w"], previous, level, mesh.layout.controls))
        iterations += run["iterations"]
    wall = time.perf_counter() - started
    values = mesh.layout.unpack(run["w"])
    check = verify_control(problem, mesh.mesh, values["u"])
    return {"case": "mesh_default", "tool": "one start (switch 0.85 then 0.3), continued",
            "size": levels[-1].intervals, "wall_s": wall, "iterations": iterations,
            "result": f"gain={check.gain:.6g} nlp={run['gain']:.6g} status={run['status']} "
                      f"over_the_top={check.over_the_top} min_tension={check.min_tension:.3g} "
                      f"min_length={values['x'][2].min():.3g}",
            "result_check": ""}


def run(quick: bool = False) -> list[dict]:
    """Rows with keys case, tool, size (N), wall_s, iterations, result, result_check."""
    default, method = load_config(EXAMPLE_CONFIG)
    rows = []
    for case, problem in (("mesh_default", default),
                          ("mesh_heuristic_budget", budgeted_problem(default))):
        sizes = (QUICK_SIZES if quick else SIZES)[case]
        log.info("bench_mesh: %s, N = %s", case, ", ".join(map(str, sizes)))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", SolveWarning)  # failures are in the rows
            refined, finest = _refinement_rows(case, problem, method, sizes)
            rows += refined + _one_optimum_rows(case, problem, finest, sizes)
    rows.append(_over_the_top_row(default, method))
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="the smaller meshes only")
    args = parser.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    for row in run(args.quick):
        print(f"{row['case']:22s} {row['tool']:22s} N={row['size']:5d} {row['wall_s']:7.2f} s "
              f"{row['result']}  {row['result_check']}")


if __name__ == "__main__":
    main()
