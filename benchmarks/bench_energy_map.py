"""Benchmark (not a test): the energy map of the impulse heuristic (paper fig. 8).

The 41 x 41 map of 300 s (1681 runs) and the 101 x 101 map (10201 runs), each in one
parallel numba kernel call. The project's path is :mod:`models.fastmap`: Butcher's
sixth-order Runge-Kutta with steps of up to 50 ms that never straddle a switch of the
cable speed, events resolved on the 1-ms start grid (the impulse rule unchanged). It is
compared with

- the previous path, fixed 1-ms RK4 steps (:mod:`models.fastsim`, kept as the reference
  path), on the whole 41 x 41 map: wall time and the largest relative difference;
- a loop of per-run scipy DOP853 runs of the adaptive reference heuristic
  (models.heuristic.simulate_heuristic_reference, rtol 1e-12, the same start grid) on a
  random subset: the accuracy check max |E - E_DOP853| / E <= 1e-6, and its time scaled;
- vectorised numpy RK4 and a plain-Python RK4 loop at 1 ms (constant cable speed, no
  events, no scheduling: lower bounds of those approaches), run for a few thousand steps
  or a few whole runs and scaled.

Timings are the best of ``REPEATS`` runs (other users share the machine). Compilation is
excluded by a warm-up call; the cold compile time (fresh numba cache, in a subprocess) and
the warm-up (cache load) are reported on their own rows.

Beside the project's number sits a physical-limit estimate: the kernel's steps (at least
``T / 50 ms`` per run; switches and events add about 10 %) x ``FLOPS_PER_STEP`` over the
machine's floating-point rate, measured in this run with a float64 numpy matmul (BLAS, all
cores: close to the peak rate). A step of :func:`models.fastmap.rk6_step` is 184
arithmetic operations counted from its source (7 stages, 5 reciprocals), its 7 sines
counted as one flop each; events and the
impulse schedule are not counted, so the limit is optimistic.

Usage: ``python -m benchmarks.bench_energy_map [--quick]``.
"""

from __future__ import annotations

import argparse
import math
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

from models.dynamics import G, angular_energy
from models.heuristic import energy_map, simulate_heuristic_reference

__all__ = ["run"]

X0 = (1.0, 0.0, 10.0)
DT = 1e-3
MAX_STEP = 0.05
FLOPS_PER_STEP = 184
"""Operations in one step of models.fastmap.rk6_step, sines counted as one."""
REPEATS = 3
ACCURACY = 1e-6
"""The issue's accuracy check: max |E - E_DOP853| / E on the subset."""
TARGETS_S = {41: 2.0, 101: 10.0}
"""The issue's wall-time targets of the aligned kernel, by map size."""
PROJECT = "poe-ocp aligned RK6 kernel (numba)"
_COMPILE_SNIPPET = (
    "import time; start = time.perf_counter(); "
    "from models.heuristic import energy_map; "
    "energy_map([0.0, 1.0], [0.0, 1.0], [1.0, 0.0, 10.0], 0.1); "
    "energy_map([0.0, 1.0], [0.0, 1.0], [1.0, 0.0, 10.0], 0.1, method='rk4'); "
    "print(time.perf_counter() - start)"
)


def _case(n: int, horizon: float) -> str:
    return f"energy_map_{n}x{n}_{horizon:g}s"


def _compile_rows() -> list[dict]:
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        done = subprocess.run([sys.executable, "-c", _COMPILE_SNIPPET], env=env, check=True,
                              capture_output=True, text=True,
                              cwd=os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    cold = float(done.stdout.strip().splitlines()[-1])
    start = time.perf_counter()
    for method in ("aligned", "rk4"):  # warm-up: cache load in this process
        energy_map([0.0, 1.0], [0.0, 1.0], X0, 0.1, method=method)
    warm = time.perf_counter() - start
    return [
        {"case": "jit_compile", "tool": "numba, fresh cache (subprocess, incl. imports)",
         "size": 8, "wall_s": cold, "iterations": 2, "result": "both kernels",
         "result_check": "excluded from the map timing"},
        {"case": "jit_warmup", "tool": "numba first calls here (compile or cache load)",
         "size": 8, "wall_s": warm, "iterations": 2, "result": "both kernels",
         "result_check": "excluded from the map timing"},
    ]


def _numpy_rk4(n_traj: int, n_steps: int, speed: float = 0.0, masks: bool = False) -> float:
    """Vectorised RK4 over the batch, constant cable speed; returns the wall time, s.

    With ``masks``, also the per-step work any batched event/impulse logic needs at the
    least: two sign-change masks and two start-step comparisons, each tested with any().
    """
    theta = np.full(n_traj, X0[0])
    omega = np.full(n_traj, X0[1])
    r = np.full(n_traj, X0[2])
    start_steps = np.full((2, n_traj), n_steps + 1)
    start = time.perf_counter()
    for k in range(n_steps):
        theta_old, omega_old = theta, omega
        r_half, r_full = r + 0.5 * DT * speed, r + DT * speed
        a1, b1 = omega, (-2 * speed * omega - G * np.sin(theta)) / r
        a2 = omega + 0.5 * DT * b1
        b2 = (-2 * speed * a2 - G * np.sin(theta + 0.5 * DT * a1)) / r_half
        a3 = omega + 0.5 * DT * b2
        b3 = (-2 * speed * a3 - G * np.sin(theta + 0.5 * DT * a2)) / r_half
        a4 = omega + DT * b3
        b4 = (-2 * speed * a4 - G * np.sin(theta + DT * a3)) / r_full
        theta = theta + DT / 6 * (a1 + 2 * a2 + 2 * a3 + a4)
        omega = omega + DT / 6 * (b1 + 2 * b2 + 2 * b3 + b4)
        r = r_full
        if masks:
            hits = ((theta_old * theta < 0).any(), (omega_old * omega < 0).any(),
                    (start_steps[0] <= k).any(), (start_steps[1] <= k).any())
            if any(hits):
                start_steps[:, :] = n_steps + 1  # the rare event work would go here
    return time.perf_counter() - start


def _timed_map(n: int, horizon: float, method: str, repeats: int):
    phases = np.linspace(0.0, 1.0, n)
    walls = []
    for _ in range(repeats):
        start = time.perf_counter()
        frame = energy_map(phases, phases, X0, horizon, dt=DT, method=method,
                           max_step=MAX_STEP)
        walls.append(time.perf_counter() - start)
    return min(walls), max(walls), frame


def _map_row(n: int, horizon: float, repeats: int, target: float | None):
    best, worst, frame = _timed_map(n, horizon, "aligned", repeats)
    peak = frame.loc[frame["energy_ratio"].idxmax()]
    ticks = int(round(horizon / DT))
    check = ("" if target is None else
             f"{'PASS' if best < target else 'FAIL'} < {target:g} s")
    row = {"case": _case(n, horizon), "tool": PROJECT, "size": n * n, "wall_s": best,
           "iterations": repeats,
           "result": f"max E/E0 {peak['energy_ratio']:.4g} at ({peak['p_pull']:g}, "
                     f"{peak['p_let']:g}); best of {repeats} (worst {worst:.3g} s); "
                     f"{best / (n * n * ticks) * 1e9:.2f} ns per run-ms",
           "result_check": check}
    return row, frame


def _rk4_row(n: int, horizon: float, aligned, aligned_wall: float) -> dict:
    wall, _, frame = _timed_map(n, horizon, "rk4", 1)
    diff = float(np.nanmax(np.abs(aligned["energy_ratio"].to_numpy()
                                  / frame["energy_ratio"].to_numpy() - 1)))
    ticks = int(round(horizon / DT))
    return {"case": _case(n, horizon), "tool": "1-ms RK4 kernel (numba, the reference path)",
            "size": n * n, "wall_s": wall, "iterations": ticks,
            "result": f"ratio rk4/aligned = {wall / aligned_wall:.1f}x; "
                      f"{wall / (n * n * ticks) * 1e9:.1f} ns per run-step",
            "result_check": f"max rel |E_aligned - E_rk4| over all cells = {diff:.1e}"}


def _numpy_rows(n: int, horizon: float, map_wall: float, probe_steps: int) -> list[dict]:
    rows = []
    for masks, tool, check in (
        (False, "numpy vectorised 1-ms RK4, constant u, no events (scaled)",
         "lower bound: no events, no impulse scheduling"),
        (True, "numpy vectorised 1-ms RK4 + event/start masks (scaled)",
         "still a lower bound: masks only, no event handling"),
    ):
        wall = _numpy_rk4(n * n, probe_steps, masks=masks) * (horizon / DT) / probe_steps
        rows.append({"case": _case(n, horizon), "tool": tool,
                     "size": n * n, "wall_s": wall, "iterations": probe_steps,
                     "result": f"ratio numpy/poe-ocp = {wall / map_wall:.1f}x",
                     "result_check": check})
    return rows


def _scipy_rows(frame, n: int, horizon: float, subset: int, map_wall: float) -> list[dict]:
    pick = np.random.default_rng(0).choice(len(frame), size=subset, replace=False)
    cells = frame.iloc[pick]
    start = time.perf_counter()
    ratios = []
    for p_pull, p_let in zip(cells["p_pull"], cells["p_let"], strict=True):
        run = simulate_heuristic_reference(X0, horizon, p_pull, p_let, start_grid=DT,
                                           t_eval=np.array([horizon]))
        ratios.append(angular_energy(run.theta[-1], run.omega[-1], run.r[-1])
                      / angular_energy(*X0))
    wall = time.perf_counter() - start
    error = float(np.max(np.abs(cells["energy_ratio"].to_numpy() / np.array(ratios) - 1)))
    scaled = wall * len(frame) / subset
    verdict = "PASS" if error <= ACCURACY else "FAIL"
    return [
        {"case": _case(n, horizon), "tool": "scipy DOP853 reference loop (subset)",
         "size": subset, "wall_s": wall, "iterations": subset,
         "result": "rtol 1e-12, same start grid as the kernel",
         "result_check": f"max |E - E_DOP853| / E = {error:.1e} ({verdict} <= {ACCURACY:g})"},
        {"case": _case(n, horizon), "tool": "scipy DOP853 reference loop (scaled)",
         "size": len(frame), "wall_s": scaled, "iterations": len(frame),
         "result": f"ratio scipy/poe-ocp = {scaled / map_wall:.0f}x",
         "result_check": ""},
    ]


def _python_rk4(n_steps: int, speed: float = 0.0) -> float:
    """One trajectory in plain Python floats, constant cable speed; returns the wall time."""
    theta, omega, r = X0
    half, sixth, sin = 0.5 * DT, DT / 6.0, math.sin
    start = time.perf_counter()
    for _ in range(n_steps):
        r_half, r_full = r + half * speed, r + DT * speed
        a1, b1 = omega, (-2.0 * speed * omega - G * sin(theta)) / r
        a2 = omega + half * b1
        b2 = (-2.0 * speed * a2 - G * sin(theta + half * a1)) / r_half
        a3 = omega + half * b2
        b3 = (-2.0 * speed * a3 - G * sin(theta + half * a2)) / r_half
        a4 = omega + DT * b3
        b4 = (-2.0 * speed * a4 - G * sin(theta + DT * a3)) / r_full
        theta += sixth * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
        omega += sixth * (b1 + 2.0 * b2 + 2.0 * b3 + b4)
        r = r_full
    return time.perf_counter() - start


def _python_row(n: int, horizon: float, trajectories: int, map_wall: float) -> dict:
    steps = int(round(horizon / DT))
    wall = sum(_python_rk4(steps) for _ in range(trajectories))
    scaled = wall * n * n / trajectories
    return {"case": _case(n, horizon),
            "tool": "plain-Python 1-ms RK4 loop, constant u, no events (scaled)", "size": n * n,
            "wall_s": scaled, "iterations": trajectories,
            "result": f"ratio python/poe-ocp = {scaled / map_wall:.0f}x; timed {trajectories} "
                      f"whole trajectories ({wall:.3g} s), scaled to {n * n}",
            "result_check": "lower bound: no events, no impulse scheduling"}


def _flop_rate(size: int = 1500, repeats: int = 3) -> float:
    """Measured float64 matmul rate of this machine, flop/s (best of ``repeats``)."""
    a = np.random.default_rng(1).standard_normal((size, size))
    best = math.inf
    for _ in range(repeats):
        start = time.perf_counter()
        a @ a
        best = min(best, time.perf_counter() - start)
    return 2.0 * size**3 / best


def _limit_row(n: int, horizon: float, map_wall: float) -> dict:
    rate = _flop_rate()
    steps = n * n * math.ceil(horizon / MAX_STEP)
    limit = steps * FLOPS_PER_STEP / rate
    return {"case": _case(n, horizon),
            "tool": "physical limit: steps x flops/step / measured matmul rate",
            "size": n * n, "wall_s": limit, "iterations": steps,
            "result": f"{steps:.3g} RK6 steps (at least T / {MAX_STEP:g} s per run) x "
                      f"{FLOPS_PER_STEP} flops / {rate / 1e9:.3g} GFLOP/s (numpy float64 "
                      f"matmul, this run); poe-ocp is {map_wall / limit:.0f}x the limit",
            "result_check": "optimistic: sin counted as 1 flop, events not counted"}


def _large_rows(n: int, horizon: float, repeats: int, subset: int) -> list[dict]:
    row, frame = _map_row(n, horizon, repeats, TARGETS_S.get(n))
    return [row, _scipy_rows(frame, n, horizon, subset, row["wall_s"])[0],
            _limit_row(n, horizon, row["wall_s"])]


def run(quick: bool = False) -> list[dict]:
    """Time the energy maps; rows with keys case, tool, size, wall_s, iterations, result,
    result_check."""
    if quick:
        (n, horizon, subset, probe), large = (11, 100.0, 4, 500), (21, 100.0, 2, 2)
    else:
        (n, horizon, subset, probe), large = (41, 300.0, 8, 2000), (101, 300.0, 8, 2)
    rows = _compile_rows()
    row, frame = _map_row(n, horizon, 2 if quick else REPEATS, TARGETS_S.get(n))
    rows.append(row)
    rows.append(_rk4_row(n, horizon, frame, row["wall_s"]))
    rows += _numpy_rows(n, horizon, row["wall_s"], probe)
    rows += _scipy_rows(frame, n, horizon, subset, row["wall_s"])
    rows.append(_python_row(n, horizon, 1 if quick else 2, row["wall_s"]))
    rows.append(_limit_row(n, horizon, row["wall_s"]))
    rows += _large_rows(large[0], large[1], large[3], large[2])
    return rows


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="11 x 11 and 21 x 21 over 100 s")
    from benchmarks.report import markdown_table

    print(markdown_table(run(parser.parse_args().quick)))
