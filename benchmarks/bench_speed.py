"""Issue 20's speed rows: ``ocp.solve`` end to end at N = 400 on the default problem and on
the benchmark problem (descent >= 1 m), after one warm-up solve in the same process (so
that numba's cached kernels are loaded, as in any study run after its first solve), best
of ``REPEATS``; one row per problem appended to ``speed.csv``.

    python benchmarks/bench_speed.py

Wall and CPU seconds (``time.perf_counter``; the CPU of this process and of the forked
worker of the coarse multi-start, :func:`benchmarks.part_times.cpu_seconds`: the
quarter-swing table and the multi-start run on both cores, so CPU may exceed wall), the
1-minute load average before the first repeat, and the tree whose ``ocp`` ran (as in
``bench_horizon.py``).
"""

from __future__ import annotations

import os
import sys
import time
import warnings
from dataclasses import replace
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.append(str(HERE.parent))  # after PYTHONPATH: the ocp named there is timed

SPEED_CSV = HERE / "speed.csv"
REPEATS = 3
INTERVALS = 400


def warm_up() -> None:
    """One small solve: numba's cached kernels and CasADi's plugins loaded."""
    from ocp import Collocation, Problem, solve
    short = replace(Problem(), horizon=replace(Problem().horizon, duration=10.0))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        solve(short, Collocation(intervals=100))


def run(name: str, problem) -> dict:
    """The best of :data:`REPEATS` end-to-end solves of ``problem`` at N = 400."""
    import ocp
    from benchmarks.part_times import cpu_seconds
    from ocp import Collocation, solve
    load = os.getloadavg()[0]
    times = []
    for _ in range(REPEATS):
        wall, cpu = time.perf_counter(), cpu_seconds()
        result = solve(problem, Collocation(intervals=INTERVALS))
        times.append((time.perf_counter() - wall, cpu_seconds() - cpu))
    best_wall, best_cpu = min(times)
    return {"code": Path(ocp.__file__).resolve().parents[1].name, "problem": name,
            "intervals": INTERVALS, "gain": f"{result.resimulated_gain:.8f}",
            "verified": result.verified, "best_wall_s": f"{best_wall:.2f}",
            "cpu_s": f"{best_cpu:.2f}",
            "all_wall_s": " ".join(f"{w:.2f}" for w, _ in times),
            **{f"{stage}_s": f"{s:.2f}" for stage, s in result.stage_times.items()},
            "iterations": result.iterations, "load": f"{load:.2f}",
            "strategy": result.strategy}


def main() -> None:
    from benchmarks.bench_independent import append_row, provenance
    from benchmarks.bench_ocp import benchmark_problem
    from ocp import Problem
    warm_up()
    for name, problem in (("default", Problem()), ("benchmark", benchmark_problem())):
        row = {**run(name, problem), **provenance()}
        append_row(SPEED_CSV, row)
        print(row, flush=True)


if __name__ == "__main__":
    main()
