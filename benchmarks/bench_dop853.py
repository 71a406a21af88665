"""Benchmark (not a test): :func:`models.dop853.simulate_piecewise_constant_fast` against
scipy's :func:`models.reference.simulate_piecewise_constant` on a random 150-piece control
over 40 swings of the benchmark problem (r0 = 10 m, theta0 = 0.2 rad, speeds in
[-0.05, 0.1] m/s: the horizon sweep's limits), CPU time (``time.process_time``) per call
after a warm-up, the best of ``REPEATS``, and the largest differences of the two results.

    python -m benchmarks.bench_dop853
"""

from __future__ import annotations

import math
import time

import numpy as np

from models.dop853 import simulate_piecewise_constant_fast
from models.dynamics import G
from models.reference import simulate_piecewise_constant

PIECES, SWINGS, REPEATS = 150, 40, 3
X0 = (0.2, 0.0, 10.0)


def _cpu_seconds(simulate, *args, **kwargs) -> tuple[float, object]:
    best, result = math.inf, None
    for _ in range(REPEATS):
        started = time.process_time()
        result = simulate(*args, **kwargs)
        best = min(best, time.process_time() - started)
    return best, result


def main() -> None:
    duration = SWINGS * 2 * math.pi * math.sqrt(X0[2] / G)
    rng = np.random.default_rng(20261218)
    t_grid = np.linspace(0.0, duration, PIECES + 1)
    u = rng.uniform(-0.05, 0.1, PIECES)
    simulate_piecewise_constant_fast(t_grid[:3], u[:2], X0)  # warm-up (and compile)
    for samples in (1, 10):
        scipy_s, ref = _cpu_seconds(simulate_piecewise_constant, t_grid, u, X0,
                                    samples_per_interval=samples)
        fast_s, fast = _cpu_seconds(simulate_piecewise_constant_fast, t_grid, u, X0,
                                    samples_per_interval=samples)
        state = max(float(np.max(np.abs(getattr(ref, k) - getattr(fast, k))))
                    for k in ("theta", "omega", "r"))
        events = max(float(np.max(np.abs(ref.t_turn - fast.t_turn))),
                     float(np.max(np.abs(ref.t_bottom - fast.t_bottom))))
        print(f"samples/piece {samples}: scipy {scipy_s * 1e3:.1f} ms, compiled "
              f"{fast_s * 1e3:.2f} ms CPU, speed-up {scipy_s / fast_s:.0f}x; "
              f"max |state diff| {state:.1e}, max |event time diff| {events:.1e} s, "
              f"gain {ref.gain():.12f} vs {fast.gain():.12f}, "
              f"{ref.t_turn.size} turns, {ref.t_bottom.size} bottoms")


if __name__ == "__main__":
    main()
