"""Benchmark (not a test): the 41 x 41 energy map of the impulse heuristic (paper fig. 8).

1681 trajectories of 300 s at dt = 1 ms (5.0e8 RK4 steps) in one parallel numba kernel
call, against (a) the same batch as vectorised numpy RK4 (constant cable speed, no events,
no scheduling: a lower bound of that approach's cost), run for a few thousand steps and
scaled, (b) a plain-Python RK4 loop (floats and ``math.sin``, constant cable speed, no
events: again a lower bound), run on a few whole trajectories and scaled to the map, and (c)
a loop of per-trajectory scipy DOP853 runs of the adaptive reference
heuristic (models.heuristic.simulate_heuristic_reference, same start grid) on a random
subset, scaled to 1681. Compilation is excluded from the timed run by a warm-up call; the
cold compile time (fresh numba cache, in a subprocess) and the warm-up (cache load) are
reported on their own rows.

Beside the project's number sits a physical-limit estimate: steps x ``FLOPS_PER_STEP`` over
the machine's floating-point rate, measured in this run with a float64 numpy matmul (BLAS,
all cores: close to the peak rate). An RK4 step of :func:`models.fastsim._rk4_step` is 57
arithmetic operations (4 right-hand sides of 5, 18 for the stage arguments, 18 for the
update, 1 for dt/2) and 4 sines, counted here as one flop each; events and the impulse
schedule are not counted. The work is thus underestimated, so the limit is optimistic: no
implementation can be faster, and the gap says how far a chain of dependent sin and
division latencies sits from the machine's throughput.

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
FLOPS_PER_STEP = 61
"""Operations in one RK4 step, sines counted as one (see the module docstring)."""
_COMPILE_SNIPPET = (
    "import time; start = time.perf_counter(); "
    "from models.heuristic import energy_map; "
    "energy_map([0.0, 1.0], [0.0, 1.0], [1.0, 0.0, 10.0], 0.01); "
    "print(time.perf_counter() - start)"
)


def _compile_rows() -> list[dict]:
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        done = subprocess.run([sys.executable, "-c", _COMPILE_SNIPPET], env=env, check=True,
                              capture_output=True, text=True,
                              cwd=os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    cold = float(done.stdout.strip().splitlines()[-1])
    start = time.perf_counter()
    energy_map([0.0, 1.0], [0.0, 1.0], X0, 0.01)  # warm-up: cache load in this process
    warm = time.perf_counter() - start
    return [
        {"case": "jit_compile", "tool": "numba, fresh cache (subprocess, incl. imports)",
         "size": 4, "wall_s": cold, "iterations": 1, "result": "",
         "result_check": "excluded from the map timing"},
        {"case": "jit_warmup", "tool": "numba first call here (compile or cache load)",
         "size": 4, "wall_s": warm, "iterations": 1, "result": "",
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


def _map_row(n: int, horizon: float):
    phases = np.linspace(0.0, 1.0, n)
    start = time.perf_counter()
    frame = energy_map(phases, phases, X0, horizon, dt=DT)
    wall = time.perf_counter() - start
    best = frame.loc[frame["energy_ratio"].idxmax()]
    steps = int(round(horizon / DT))
    row = {"case": f"energy_map_{n}x{n}_{horizon:g}s", "tool": "poe-ocp RK4 kernel (numba)",
           "size": n * n, "wall_s": wall, "iterations": steps,
           "result": f"max E/E0 {best['energy_ratio']:.4g} at ({best['p_pull']:g}, "
                     f"{best['p_let']:g}); {wall / (n * n * steps) * 1e9:.1f} ns/traj-step",
           "result_check": ""}
    return row, frame


def _numpy_rows(n: int, horizon: float, map_wall: float, probe_steps: int) -> list[dict]:
    rows = []
    for masks, tool, check in (
        (False, "numpy vectorised RK4, constant u, no events (scaled)",
         "lower bound: no events, no impulse scheduling"),
        (True, "numpy vectorised RK4 + event/start masks (scaled)",
         "still a lower bound: masks only, no event handling"),
    ):
        wall = _numpy_rk4(n * n, probe_steps, masks=masks) * (horizon / DT) / probe_steps
        rows.append({"case": f"energy_map_{n}x{n}_{horizon:g}s", "tool": tool,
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
    error = float(np.max(np.abs(np.array(ratios) / cells["energy_ratio"].to_numpy() - 1)))
    scaled = wall * len(frame) / subset
    return [
        {"case": f"energy_map_{n}x{n}_{horizon:g}s",
         "tool": "scipy DOP853 reference loop (subset)",
         "size": subset, "wall_s": wall, "iterations": subset,
         "result": "same start grid as the kernel",
         "result_check": f"max rel |E_ref - E_kernel| = {error:.1e}"},
        {"case": f"energy_map_{n}x{n}_{horizon:g}s",
         "tool": "scipy DOP853 reference loop (scaled)",
         "size": len(frame), "wall_s": scaled, "iterations": len(frame),
         "result": f"ratio scipy/poe-ocp = {scaled / map_wall:.0f}x",
         "result_check": "target: poe-ocp < 20 s (41 x 41)"},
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
    return {"case": f"energy_map_{n}x{n}_{horizon:g}s",
            "tool": "plain-Python RK4 loop, constant u, no events (scaled)", "size": n * n,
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
    steps = n * n * int(round(horizon / DT))
    limit = steps * FLOPS_PER_STEP / rate
    return {"case": f"energy_map_{n}x{n}_{horizon:g}s",
            "tool": "physical limit: steps x flops/step / measured matmul rate",
            "size": n * n, "wall_s": limit, "iterations": steps,
            "result": f"{steps:.3g} steps x {FLOPS_PER_STEP} flops / {rate / 1e9:.3g} GFLOP/s "
                      f"(numpy float64 matmul, this run); poe-ocp is "
                      f"{map_wall / limit:.0f}x the limit",
            "result_check": "optimistic: sin counted as 1 flop, events not counted"}


def run(quick: bool = False) -> list[dict]:
    """Time the energy map; rows with keys case, tool, size, wall_s, iterations, result,
    result_check."""
    n, horizon, subset, probe = (11, 100.0, 4, 500) if quick else (41, 300.0, 8, 2000)
    rows = _compile_rows()
    row, frame = _map_row(n, horizon)
    if not quick:
        row["result_check"] = "PASS < 20 s" if row["wall_s"] < 20 else "FAIL >= 20 s"
    rows.append(row)
    rows += _numpy_rows(n, horizon, row["wall_s"], probe)
    rows += _scipy_rows(frame, n, horizon, subset, row["wall_s"])
    rows.append(_python_row(n, horizon, 1 if quick else 2, row["wall_s"]))
    rows.append(_limit_row(n, horizon, row["wall_s"]))
    return rows


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="11 x 11 over 100 s")
    from benchmarks.report import markdown_table

    print(markdown_table(run(parser.parse_args().quick)))
