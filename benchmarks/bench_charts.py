"""Benchmark (not a test): the 400 x 400 Hill stability chart.

The project's path (sixth-order Magnus over the half period, numba, parallel over points)
against a per-point scipy ``solve_ivp`` (DOP853) loop over the full period on a random
subset of the same grid, scaled to the whole grid. JIT compilation is excluded from the
timing by a warm-up call; the cold compile (fresh numba cache, in a subprocess) and the
warm-up (cache load) are reported on their own rows.

Usage: ``python -m benchmarks.bench_charts [--quick]``.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

from models.floquet import CHART_STEPS, monodromy_ivp
from models.hill import hill_trace

__all__ = ["run"]

RANGE_OMEGA = (0.35, 4.5)
RANGE_EPSILON = (0.0, 0.6)
_COMPILE_SNIPPET = (
    "import time; from models.hill import hill_trace; import numpy as np; "
    "start = time.perf_counter(); hill_trace(2.0, 0.1); "
    "hill_trace(np.full((64, 64), 2.0), 0.1); print(time.perf_counter() - start)"
)


def _cold_compile() -> dict:
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        done = subprocess.run([sys.executable, "-c", _COMPILE_SNIPPET], env=env, check=True,
                              capture_output=True, text=True,
                              cwd=os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    return {"case": "jit_compile", "tool": "numba, fresh cache (subprocess, serial + parallel)",
            "size": 1 + 64 * 64, "wall_s": float(done.stdout.strip().splitlines()[-1]),
            "iterations": 2, "result": "", "result_check": "excluded from the chart timing"}


def _grid(n: int) -> tuple[np.ndarray, np.ndarray]:
    return np.meshgrid(np.linspace(*RANGE_OMEGA, n), np.linspace(*RANGE_EPSILON, n))


def _reference_trace(rho: float, eps: float) -> float:
    a = 4.0 / rho**2
    m = monodromy_ivp(lambda s: (a + 4 * eps * np.cos(2 * s)) / (1 + eps * np.cos(2 * s)),
                      np.pi, rtol=1e-10, atol=1e-12)
    return float(np.trace(m))


def _project(n: int, repeats: int) -> tuple[dict, dict, np.ndarray]:
    rho, eps = _grid(n)
    start = time.perf_counter()
    hill_trace(rho[:2, :2], eps[:2, :2])  # warm-up: JIT compile or cache load
    hill_trace(rho[:64, :64], eps[:64, :64])  # and the parallel kernel
    first = time.perf_counter() - start
    walls = []
    for _ in range(repeats):
        start = time.perf_counter()
        trace = hill_trace(rho, eps)
        walls.append(time.perf_counter() - start)
    stable = float(np.mean(np.abs(trace) < 2))
    row = {"case": f"hill_chart_{n}x{n}", "tool": "poe-ocp Magnus-6 half period (numba)",
           "size": rho.size, "wall_s": min(walls), "iterations": CHART_STEPS,
           "result": f"stable fraction {stable:.4f}", "result_check": ""}
    jit = {"case": "jit_warmup", "tool": "numba first calls (compile or cache load)",
           "size": 4 + 64 * 64, "wall_s": first, "iterations": 2, "result": "",
           "result_check": "excluded from the chart timing"}
    return row, jit, trace


def _scipy_subset(n: int, subset: int, trace: np.ndarray, project_wall: float) -> list[dict]:
    rho, eps = _grid(n)
    pick = np.random.default_rng(0).choice(rho.size, size=subset, replace=False)
    start = time.perf_counter()
    reference = np.array([_reference_trace(r, e) for r, e in zip(rho.flat[pick],
                                                                 eps.flat[pick], strict=True)])
    wall = time.perf_counter() - start
    ours = trace.flat[pick]
    error = float(np.max(np.abs(ours - reference) / np.maximum(1.0, np.abs(reference))))
    agree = int(np.sum((np.abs(ours) < 2) == (np.abs(reference) < 2)))
    scaled = wall * rho.size / subset
    return [
        {"case": f"hill_chart_{n}x{n}", "tool": "scipy solve_ivp DOP853 loop (subset)",
         "size": subset, "wall_s": wall, "iterations": subset,
         "result": f"classification agrees {agree}/{subset}",
         "result_check": f"max rel |tr - tr_ref| = {error:.1e}"},
        {"case": f"hill_chart_{n}x{n}", "tool": "scipy solve_ivp DOP853 loop (scaled)",
         "size": rho.size, "wall_s": scaled, "iterations": rho.size,
         "result": f"ratio scipy/poe-ocp = {scaled / project_wall:.0f}x",
         "result_check": "target: poe-ocp < 5 s"},
    ]


def run(quick: bool = False) -> list[dict]:
    """Time the chart; rows with keys case, tool, size, wall_s, iterations, result,
    result_check."""
    n, subset, repeats = (100, 40, 2) if quick else (400, 200, 3)
    row, jit, trace = _project(n, repeats)
    row["result_check"] = "PASS < 5 s" if row["wall_s"] < 5 else "FAIL >= 5 s"
    return [_cold_compile(), jit, row, *_scipy_subset(n, subset, trace, row["wall_s"])]


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="100 x 100, small subset")
    from benchmarks.report import markdown_table

    print(markdown_table(run(parser.parse_args().quick)))
