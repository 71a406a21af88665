"""Benchmark (not a test): how the project's OCP scales with the mesh and with the horizon.

Two sweeps on the problem of :mod:`benchmarks.bench_ocp` (theta(0) = 0.2 rad, r(0) = 10 m,
-0.4 <= u <= 0.8 m/s, mean descent >= 1/60 m/s, taut cable and no full turn, Radau
degree 3):

- **mesh**: T = 60 s, N = 100 ... 1600 intervals;
- **horizon**: T = 5 ... 40 small-angle swing periods 2 pi sqrt(r(0)/g), at a fixed
  ``INTERVALS_PER_SWING`` intervals per period (so N grows with T), with both speed limits
  scaled by ``HORIZON_SPEED_SCALE``: at the full speeds the optimum pumps the swing over the
  top within about 20 swings (E(T)/E(0) ~ 4e5 at 20 swings, IPOPT stops at max_iter; measured
  before the cable was taut by default), which would time IPOPT on a different, degenerate
  problem; the scale is kept so that the sweep stays comparable with earlier runs.

At each point, one IPOPT solve from a fixed guess (the phase-locked law of
:func:`ocp.guess.phase_locked_guess` at switch phase 0.75, simulated into states; build and
guess excluded from the time), which gives a clean time per IPOPT iteration (the row also
gives the part of it spent in the NLP's function evaluations, ``fun_ms_per_iter``, and the
fraction of iterations that needed an inertia correction, i.e. extra factorisations); and,
in both sweeps, the full :func:`ocp.solve.solve` (global stage, mesh stage, switching times
and verification, end to end). Log-log slopes (least squares of log y on log N) are reported
on their own rows: time, iterations and time per iteration against N. The check: time per
iteration grows no faster than linearly, slope <= ``SLOPE_LIMIT``.

Issue 15's horizon benchmark, on the horizon sweep's problems: the new strategy
(:func:`ocp.solve.solve`, its ``scaling_horizon_solve`` row) beside the old one
(``solve(problem, method, programme=None, switching=None)``: the structured starts on a
coarse mesh, the best carried to the final mesh, the mesh solution reported; case
``scaling_horizon_old_strategy``), with gain and time; :mod:`benchmarks.report` tabulates
the ratios.

Usage: ``python -m benchmarks.bench_scaling [--quick]``.
"""

from __future__ import annotations

import argparse
import logging
import math
import time
import warnings
from dataclasses import replace

import numpy as np

from benchmarks.bench_ocp import SWITCH_PHASE, benchmark_problem
from models.dynamics import small_angle_frequency
from ocp.collocation import Transcription
from ocp.declaration import declare
from ocp.guess import phase_locked_guess, simulated_guess
from ocp.problem import Collocation, Horizon, Problem
from ocp.solve import solve

__all__ = ["run", "fit_slope", "slope_rows", "SLOPE_LIMIT", "INTERVALS_PER_SWING",
           "MESH_SINGLE", "HORIZON_SPEED_SCALE", "MESH_FULL", "HORIZON_SINGLE", "HORIZON_FULL",
           "SLOPE_CASE", "HORIZON_OLD", "TOOL_OLD"]

log = logging.getLogger(__name__)

SLOPE_LIMIT = 1.2
"""Largest acceptable log-log slope of the time per IPOPT iteration against N."""

INTERVALS_PER_SWING = 40
HORIZON_SPEED_SCALE = 1 / 8
"""Factor on both speed limits in the horizon sweep (see the module docstring)."""
MESH_SINGLE = "scaling_mesh_one_start"
MESH_FULL = "scaling_mesh_solve"
HORIZON_SINGLE = "scaling_horizon_one_start"
HORIZON_FULL = "scaling_horizon_solve"
HORIZON_OLD = "scaling_horizon_old_strategy"
SLOPE_CASE = "scaling_slope"
TOOL_SINGLE = "poe-ocp one start (IPOPT call alone)"
TOOL_FULL = "poe-ocp solve (end to end)"
TOOL_OLD = "poe-ocp old strategy (structured starts, mesh solution)"


def fit_slope(x, y) -> float:
    """Least-squares slope of log y against log x (NaN with < 2 finite positive points)."""
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    ok = np.isfinite(x) & np.isfinite(y) & (x > 0) & (y > 0)
    if np.count_nonzero(ok) < 2:
        return math.nan
    return float(np.polyfit(np.log(x[ok]), np.log(y[ok]), 1)[0])


def _one_start(problem: Problem, n: int, case: str, label: str) -> dict:
    transcription = Transcription(declare(problem), Collocation(degree=3, intervals=n))
    w0 = simulated_guess(transcription, phase_locked_guess(problem, n, SWITCH_PHASE))
    start = time.perf_counter()
    out = transcription.solve(w0, label=label)
    wall = time.perf_counter() - start
    stats = transcription.solver.stats()
    iterations = max(out.iterations, 1)
    functions = sum(v for k, v in stats.items() if k.startswith("t_wall_nlp"))
    corrected = np.mean(np.asarray(stats["iterations"]["regularization_size"]) > 0)
    return {"case": case, "tool": TOOL_SINGLE, "size": n, "wall_s": wall,
            "iterations": out.iterations,
            "result": f"{label} gain={out.gain:.6g} "
                      f"ms_per_iter={1e3 * wall / iterations:.4g} "
                      f"fun_ms_per_iter={1e3 * functions / iterations:.4g} "
                      f"inertia_corrected={corrected:.2f}",
            "result_check": out.status}


def _full(problem: Problem, n: int, case: str = MESH_FULL, label: str = "T=60s",
          old: bool = False) -> dict:
    """One end-to-end solve: the new strategy, or (``old``) without the global and the
    switching-time stages."""
    stages = {"programme": None, "switching": None} if old else {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # a failed solve is still a row
        result = solve(problem, Collocation(degree=3, intervals=n), **stages)
    times = " ".join(f"{stage}_s={wall:.3g}" for stage, wall in result.stage_times.items())
    return {"case": case, "tool": TOOL_OLD if old else TOOL_FULL, "size": n,
            "wall_s": result.solve_time_s, "iterations": result.iterations,
            "result": f"{label} gain={result.resimulated_gain:.6g} "
                      f"mesh={result.gain_mesh:.6g} runs={len(result.starts)} "
                      f"over_the_top={result.verification.over_the_top} {times}",
            "result_check": "verified" if result.verified else "NOT verified"}


def _swing_problem(base: Problem, swings: int) -> Problem:
    period = 2 * math.pi / small_angle_frequency(base.pendulum.length, base.pendulum.g)
    limits = replace(base.limits, pull_speed=HORIZON_SPEED_SCALE * base.limits.pull_speed,
                     let_speed=HORIZON_SPEED_SCALE * base.limits.let_speed)
    return replace(base, limits=limits, horizon=Horizon(duration=swings * period))


def slope_rows(rows: list[dict]) -> list[dict]:
    """Log-log slope rows (time, iterations, time per iteration against N) of the sweeps in
    ``rows``; ``result`` holds ``slope=...``, ``result_check`` the verdict on time per
    iteration."""
    out = []
    for case in (MESH_SINGLE, MESH_FULL, HORIZON_SINGLE, HORIZON_FULL):
        picked = [r for r in rows if r["case"] == case]
        if len(picked) < 2:
            continue
        n = [r["size"] for r in picked]
        wall = np.array([r["wall_s"] for r in picked], dtype=float)
        iters = np.array([r["iterations"] for r in picked], dtype=float)
        for quantity, values in (("time", wall), ("iterations", iters),
                                 ("time_per_iteration", wall / iters)):
            slope, top = fit_slope(n, values), fit_slope(n[-2:], values[-2:])
            verdict = ""
            if quantity == "time_per_iteration":
                verdict = (f"PASS <= {SLOPE_LIMIT:g}" if slope <= SLOPE_LIMIT
                           else f"FAIL > {SLOPE_LIMIT:g}")
            out.append({"case": SLOPE_CASE, "tool": f"{case}: {quantity} vs N",
                        "size": len(picked), "wall_s": math.nan, "iterations": math.nan,
                        "result": f"slope={slope:.3f} N={min(n)}..{max(n)} "
                                  f"top_pair={top:.3f} N={n[-2]}..{n[-1]}",
                        "result_check": verdict})
    return out


def run(quick: bool = False) -> list[dict]:
    """Both sweeps and their slopes; rows with keys case, tool, size, wall_s, iterations,
    result, result_check (``size`` is N)."""
    sizes = [100, 200, 400] if quick else [100, 200, 400, 800, 1600]
    swings = [5, 10] if quick else [5, 10, 20, 40]
    base = benchmark_problem()
    rows = []
    for n in sizes:
        log.info("bench_scaling: mesh sweep, N = %d", n)
        rows.append(_one_start(base, n, MESH_SINGLE, "T=60s"))
        rows.append(_full(base, n))
    for count in swings:
        problem = _swing_problem(base, count)
        n = INTERVALS_PER_SWING * count
        log.info("bench_scaling: horizon sweep, %d swings (T = %.1f s, N = %d)", count,
                 problem.horizon.duration, n)
        label = f"swings={count} T={problem.horizon.duration:.4g}s"
        rows.append(_one_start(problem, n, HORIZON_SINGLE, label))
        rows.append(_full(problem, n, HORIZON_FULL, label))
        rows.append(_full(problem, n, HORIZON_OLD, label, old=True))
    rows += slope_rows(rows)
    for row in rows:
        if row["case"] == SLOPE_CASE:
            log.info("bench_scaling: %s %s %s", row["tool"], row["result"],
                     row["result_check"])
    return rows


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="N <= 400, 5 and 10 swings")
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(message)s")
    for item in run(parser.parse_args().quick):
        print(item)
