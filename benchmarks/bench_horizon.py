"""Issue 20's horizon rows: ``ocp.solve`` end to end on the horizon sweep's problem
(:func:`benchmarks.bench_scaling._swing_problem`: the benchmark problem, both speeds scaled
by ``HORIZON_SPEED_SCALE``, T = swings small-angle periods, ``INTERVALS_PER_SWING``
intervals per swing), one row per horizon appended to ``horizon.csv``.

    python benchmarks/bench_horizon.py 5 10 20 40 100

The ``code`` column names the tree whose ``ocp`` was imported, so that the same script run
with ``PYTHONPATH`` at another checkout gives the baseline rows of the same minute; the
``commit``, ``load`` and ``date`` columns say which commit, on how busy a machine and when.
One warm-up solve runs first (:func:`benchmarks.bench_speed.warm_up`).
"""

from __future__ import annotations

import sys
import time
import warnings
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.append(str(HERE.parent))  # after PYTHONPATH: the ocp named there is timed

from benchmarks.bench_ocp import benchmark_problem  # noqa: E402
from benchmarks.bench_scaling import INTERVALS_PER_SWING, _swing_problem  # noqa: E402

HORIZON_CSV = HERE / "horizon.csv"


def run(swings: int) -> dict:
    """One end-to-end solve of the sweep's problem over ``swings`` periods."""
    import ocp
    from benchmarks.part_times import cpu_seconds
    from ocp import Collocation, solve
    problem = _swing_problem(benchmark_problem(), swings)
    method = Collocation(degree=3, intervals=INTERVALS_PER_SWING * swings)
    started, cpu = time.perf_counter(), cpu_seconds()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # a failed solve is still a row
        result = solve(problem, method)
    wall, cpu = time.perf_counter() - started, cpu_seconds() - cpu
    return {"code": Path(ocp.__file__).resolve().parents[1].name, "swings": swings,
            "intervals": method.intervals, "gain": f"{result.resimulated_gain:.8f}",
            "verified": result.verified, "wall_s": f"{wall:.2f}", "cpu_s": f"{cpu:.2f}",
            **{f"{stage}_s": f"{s:.2f}" for stage, s in result.stage_times.items()},
            "iterations": result.iterations}


def main(argv: list[str] | None = None) -> None:
    from benchmarks.bench_independent import append_row, provenance
    from benchmarks.bench_speed import warm_up
    warm_up()  # numba's cached kernels loaded before the first row is timed
    for swings in map(int, argv if argv is not None else sys.argv[1:]):
        row = {**run(swings), **provenance()}
        append_row(HORIZON_CSV, row)  # a wider row widens the file's header
        print(row, flush=True)


if __name__ == "__main__":
    main()
