"""Benchmark (not a test): the 400 x 400 Hill stability chart, and the finite-amplitude chart.

The project's Hill path (sixth-order Magnus over the half period, numba, parallel over
points) against a per-point scipy ``solve_ivp`` (DOP853) loop over the full period on a
random subset of the same grid, scaled to the whole grid. The finite-amplitude chart
(A = 0.2, 0.5, 1, 1.5 rad on 141 x 31 points, 24 phases each: models.finite_amplitude)
against a per-point DOP853 root find of the locked phase (73 phases scanned, Brent on each
sign change) on a few points, scaled. JIT compilation is excluded from the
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
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from models.finite_amplitude import PHASES, finite_amplitude_chart, locked_growth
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


AMPLITUDES = (0.2, 0.5, 1.0, 1.5)


def _period_dop853(amplitude: float, rho: float, eps: float, phi: float):
    """theta'(T) and E(T)/E(0) over one modulation period from a turning point (g = L = 1)."""
    def rhs(t, y):
        r = 1 + eps * np.cos(rho * t + phi)
        return [y[1], -(2 * (-eps * rho * np.sin(rho * t + phi)) * y[1] + np.sin(y[0])) / r]

    y = solve_ivp(rhs, (0, 2 * np.pi / rho), [amplitude, 0.0], method="DOP853", rtol=1e-11,
                  atol=1e-12).y[:, -1]
    r0 = 1 + eps * np.cos(phi)
    return y[1], (0.5 * r0 * y[1] ** 2 + 1 - np.cos(y[0])) / (1 - np.cos(amplitude))


def _locked_dop853(amplitude: float, rho: float, eps: float) -> float:
    phases = np.linspace(0, 2 * np.pi, 73)
    turn = np.array([_period_dop853(amplitude, rho, eps, p)[0] for p in phases])
    gains = [_period_dop853(amplitude, rho, eps, brentq(
        lambda p: _period_dop853(amplitude, rho, eps, p)[0], phases[i], phases[i + 1],
        xtol=1e-12))[1] for i in np.flatnonzero(np.sign(turn[:-1]) * np.sign(turn[1:]) < 0)]
    return max(gains) if gains else float("nan")


def _finite_amplitude_rows(grid: tuple[int, int], subset: int, repeats: int) -> list[dict]:
    case = f"finite_amplitude_chart_{grid[0]}x{grid[1]}x{len(AMPLITUDES)}"
    locked_growth(0.5, np.full(8, 2.0), 0.1)  # warm-up: JIT compile or cache load
    walls = []
    for _ in range(repeats):
        start = time.perf_counter()
        chart = finite_amplitude_chart(AMPLITUDES, resolution=grid)
        walls.append(time.perf_counter() - start)
    inside = chart[chart["growth"] > 1.0]
    pick = inside.iloc[np.random.default_rng(0).choice(len(inside), size=subset, replace=False)]
    start = time.perf_counter()
    reference = np.array([_locked_dop853(a, r, e) for a, r, e in
                          zip(pick["amplitude"], pick["omega_ratio"], pick["epsilon"],
                              strict=True)])
    wall = time.perf_counter() - start
    error = float(np.max(np.abs(pick["growth"].to_numpy() / reference - 1)))
    scaled = wall * len(chart) / subset
    return [
        {"case": case, "tool": f"poe-ocp locked growth, RK6, {PHASES} phases (numba)",
         "size": len(chart), "wall_s": min(walls), "iterations": repeats,
         "result": f"best of {repeats} (worst {max(walls):.3g} s); gain > 1 at "
                   f"{len(inside)} points", "result_check": ""},
        {"case": case, "tool": "scipy DOP853 root find of the locked phase (subset)",
         "size": subset, "wall_s": wall, "iterations": subset,
         "result": "73 phases scanned, Brent on each sign change",
         "result_check": f"max rel |growth - growth_ref| = {error:.1e}"},
        {"case": case, "tool": "scipy DOP853 root find of the locked phase (scaled)",
         "size": len(chart), "wall_s": scaled, "iterations": len(chart),
         "result": f"ratio scipy/poe-ocp = {scaled / min(walls):.0f}x", "result_check": ""},
    ]


def run(quick: bool = False) -> list[dict]:
    """Time the charts; rows with keys case, tool, size, wall_s, iterations, result,
    result_check."""
    n, subset, repeats = (100, 40, 2) if quick else (400, 200, 3)
    row, jit, trace = _project(n, repeats)
    row["result_check"] = "PASS < 5 s" if row["wall_s"] < 5 else "FAIL >= 5 s"
    finite = _finite_amplitude_rows((41, 11) if quick else (141, 31), 2 if quick else 6,
                                    repeats)
    return [_cold_compile(), jit, row, *_scipy_subset(n, subset, trace, row["wall_s"]),
            *finite]


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="100 x 100, small subset")
    from benchmarks.report import markdown_table

    print(markdown_table(run(parser.parse_args().quick)))
