"""Benchmark (not a test): is the reported optimum the best one? (issue 15)

On the default problem (``study/examples/default.toml``) and on problems held out from the
project's tuning, drawn (seeded, :func:`held_out_problems`) from the family

- length r(0) 3-12 m, theta(0) 0.05-0.4 rad (released at rest), horizon 20-120 s,
- speed bounds: pull 0.2-0.6 m/s, let 0.4-1.2 m/s,
- mean descent rate (r(T) - r(0))/T >= 0-0.03 m/s,
- stroke budget: none (half the draws) or 2-20 m,

with the other limits at their defaults (1 <= r <= 100 m, taut cable, no full turn),
:func:`ocp.solve.solve` at N = ``INTERVALS`` (Radau 3) is held against an independent
random multi-start (:func:`benchmarks.independent_search.independent_search`: its own
random closed-loop starts, every one solved on the same mesh, the best few made exact by
the switching-time stage; seed fixed). Rows: both gains (re-simulated), the gap, the times,
the size of the project's landscape (starts, and distinct local optima among them). Check:
reported >= independent - ``TOLERANCE``, per problem.

Draws are uniform in each range; a budget below ``STROKE_MARGIN`` times the descent it must
pay for, or a configuration the project refuses (for instance too few intervals per swing)
is drawn again. The draws are made before any solve, so the problems depend on the seed
alone, never on the code under test.

Reproducibility: the default problem's ``solution.csv`` (:meth:`ocp.result.OCPResult.
solution_frame` written by :func:`study.io.write_csv`, as the solve command writes it), from
this process and from a fresh one, compared byte for byte. (One worker against two, on a
sweep: ``tests/test_sweep.py::test_serial_and_pool_runs_give_identical_files``.)

Usage: ``python -m benchmarks.bench_global [--quick]``.
"""

from __future__ import annotations

import argparse
import hashlib
import logging
import math
import subprocess
import sys
import tempfile
import warnings
from pathlib import Path

import numpy as np

from benchmarks.independent_search import independent_search
from benchmarks.report import print_rows
from ocp.problem import (
    Collocation,
    Horizon,
    InputError,
    Limits,
    Pendulum,
    Problem,
    check_resolution,
)
from ocp.result import OCPResult, SolveWarning
from ocp.solve import solve
from study.config import EXAMPLE_CONFIG, load_config
from study.io import write_csv
from study.schema import SOLUTION

__all__ = ["run", "held_out_problems", "describe", "distinct_optima", "HELD_OUT_SEED",
           "SEARCH_SEED", "PROBLEMS", "QUICK_PROBLEMS", "STARTS", "QUICK_STARTS", "TOLERANCE",
           "INTERVALS", "CHECKS"]

log = logging.getLogger(__name__)

HELD_OUT_SEED = 20150
"""Seed of the held-out draws (chosen once, never tuned on)."""
SEARCH_SEED = 0
"""Seed of the independent search's starts."""
PROBLEMS, QUICK_PROBLEMS = 8, 2
"""Held-out problems in the full and in the quick run (besides the default problem)."""
STARTS, QUICK_STARTS = 24, 6
"""Starts of the independent search."""
TOLERANCE = 0.005
"""The reported optimum may lie at most this far (relative) below the independent one."""
INTERVALS = 400
STROKE_MARGIN = 1.5
"""A drawn budget must be at least this many times the descent it has to pay for."""
DISTINCT_RTOL = 1e-4
"""Gains closer than this (relative) count as one local optimum."""

CHECKS = "global_checks"
SOLVE_TOOL = "solve (reported)"
RANGES = {"length": (3.0, 12.0), "theta": (0.05, 0.4), "duration": (20.0, 120.0),
          "pull_speed": (0.2, 0.6), "let_speed": (0.4, 1.2), "descent_rate": (0.0, 0.03),
          "stroke": (2.0, 20.0)}
"""The held-out family (units: m, rad, s, m/s, m/s, m/s, m)."""


def held_out_problems(count: int, seed: int = HELD_OUT_SEED,
                      method: Collocation | None = None) -> list[Problem]:
    """``count`` problems drawn from the held-out family (see the module docstring)."""
    rng = np.random.default_rng(seed)
    method = method or Collocation(intervals=INTERVALS)
    problems = []
    while len(problems) < count:
        draw = {key: rng.uniform(*bounds) for key, bounds in RANGES.items()}
        budget = rng.random() < 0.5
        stroke = draw["stroke"] if budget else math.inf
        if stroke < STROKE_MARGIN * draw["descent_rate"] * draw["duration"]:
            continue
        try:
            problem = Problem(
                Pendulum(length=draw["length"], theta=draw["theta"], omega=0.0),
                Limits(pull_speed=draw["pull_speed"], let_speed=draw["let_speed"],
                       min_descent_rate=draw["descent_rate"], stroke=stroke),
                Horizon(duration=draw["duration"]))
            check_resolution(problem, method)
        except InputError:
            continue
        problems.append(problem)
    return problems


def describe(problem: Problem) -> str:
    """The problem's drawn parameters as key=value tokens."""
    pend, lim = problem.pendulum, problem.limits
    return (f"r0={pend.length:.3g} theta0={pend.theta:.3g} T={problem.horizon.duration:.4g} "
            f"pull={lim.pull_speed:.3g} let={lim.let_speed:.3g} "
            f"descent_rate={lim.min_descent_rate:.3g} stroke={lim.stroke:.3g}")


def distinct_optima(result: OCPResult, rtol: float = DISTINCT_RTOL) -> int:
    """Distinct local optima among the landscape's converged swinging starts (each start's
    final-mesh gain where it got there, else its coarse one)."""
    gains = sorted(row.final_gain if math.isfinite(row.final_gain) else row.coarse_gain
                   for row in result.landscape if row.regime == "swinging")
    gains = [g for g in gains if math.isfinite(g)]
    return sum(1 for i, g in enumerate(gains) if i == 0 or g > gains[i - 1] * (1 + rtol))


def _solve(problem: Problem, method: Collocation) -> OCPResult:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SolveWarning)  # failures are in the rows
        return solve(problem, method)


def _rows(case: str, label: str, problem: Problem, method: Collocation,
          starts: int) -> tuple[list[dict], OCPResult]:
    log.info("bench_global: %s (%s)", case, describe(problem))
    result = _solve(problem, method)
    log.info("bench_global: %s: reported %.6g in %.1f s; independent search of %d starts",
             case, result.resimulated_gain, result.solve_time_s, starts)
    other = independent_search(problem, method, count=starts, seed=SEARCH_SEED)
    reported, best = result.resimulated_gain, other.best_gain
    gap = reported / best - 1 if math.isfinite(best) else math.nan
    times = " ".join(f"{stage}_s={wall:.3g}" for stage, wall in result.stage_times.items())
    n = method.intervals
    rows = [
        {"case": case, "tool": SOLVE_TOOL, "size": n, "wall_s": result.solve_time_s,
         "iterations": result.iterations,
         "result": f"gain={reported:.8g} mesh={result.gain_mesh:.8g} "
                   f"landscape={len(result.landscape)} distinct={distinct_optima(result)} "
                   f"arcs={len(result.arcs)} {times} {describe(problem)}",
         "result_check": "verified" if result.verified else f"NOT verified: {result.status}"},
        {"case": case, "tool": f"independent search ({starts} starts, seed {SEARCH_SEED})",
         "size": n, "wall_s": other.wall_s, "iterations": math.nan,
         "result": f"gain={best:.8g} mesh={other.best_mesh_gain:.8g} "
                   f"start='{other.best_label}' converged={len(other.mesh_gains)}/{starts}",
         "result_check": "feasible optimum found" if math.isfinite(best)
         else "no feasible optimum found"},
    ]
    ok = result.verified and (not math.isfinite(best) or gap >= -TOLERANCE)
    note = "" if result.verified else " (the reported solve is NOT verified)"
    rows.append({"case": CHECKS, "tool": f"{label}: reported >= independent - "
                                         f"{TOLERANCE:.1%}",
                 "size": n, "wall_s": math.nan, "iterations": math.nan,
                 "result": f"reported={reported:.8g} independent={best:.8g} gap={gap:+.2%} "
                           f"solve_s={result.solve_time_s:.3g} search_s={other.wall_s:.3g} "
                           f"{describe(problem)}{note}",
                 "result_check": f"{'PASS' if ok else 'FAIL'} gap >= -{TOLERANCE:.1%}"})
    return rows, result


def _csv_bytes(result: OCPResult) -> bytes:
    with tempfile.TemporaryDirectory() as folder:
        path = write_csv(Path(folder) / SOLUTION, result.solution_frame())
        return path.read_bytes()


def _reproducible_row(result: OCPResult) -> dict:
    """This process's solution.csv of the default problem against a fresh process's."""
    here = _csv_bytes(result)
    with tempfile.TemporaryDirectory() as folder:
        target = Path(folder) / SOLUTION
        done = subprocess.run([sys.executable, "-m", "benchmarks.bench_global",
                               "--solution-csv", str(target)],
                              cwd=Path(__file__).resolve().parent.parent,
                              capture_output=True, text=True, check=False)
        there = target.read_bytes() if target.is_file() else b""
    same = here == there
    digest = hashlib.sha256(here).hexdigest()[:16]
    failure = "" if done.returncode == 0 else \
        f" child exited {done.returncode}: {(done.stderr.strip().splitlines() or [''])[-1]}"
    return {"case": CHECKS, "tool": "default problem: solution.csv from two processes",
            "size": result.method.intervals, "wall_s": math.nan, "iterations": math.nan,
            "result": f"identical={same} bytes={len(here)} sha256={digest}{failure} "
                      "(1 worker against 2: tests/test_sweep.py::"
                      "test_serial_and_pool_runs_give_identical_files)",
            "result_check": f"{'PASS' if same else 'FAIL'} byte-identical"}


def run(quick: bool = False) -> list[dict]:
    """Rows with keys case, tool, size (N), wall_s, iterations, result, result_check."""
    default, method = load_config(EXAMPLE_CONFIG)
    method = Collocation(method.scheme, method.degree, INTERVALS)
    starts = QUICK_STARTS if quick else STARTS
    rows, first = _rows("global_default", "default problem", default, method, starts)
    for number, problem in enumerate(held_out_problems(QUICK_PROBLEMS if quick else PROBLEMS),
                                     start=1):
        rows += _rows(f"global_held_out_{number}", f"held-out problem {number}", problem,
                      method, starts)[0]
    rows.append(_reproducible_row(first))
    return rows


def _main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true",
                        help=f"{QUICK_PROBLEMS} held-out problems, {QUICK_STARTS} starts")
    parser.add_argument("--solution-csv", type=Path, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.solution_csv:  # the fresh process of the reproducibility row
        default, method = load_config(EXAMPLE_CONFIG)
        result = _solve(default, Collocation(method.scheme, method.degree, INTERVALS))
        write_csv(args.solution_csv, result.solution_frame())
        return
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(message)s")
    print_rows(run(args.quick))


if __name__ == "__main__":
    _main()
