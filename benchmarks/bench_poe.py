"""Benchmark (not a test): Poe's full-scale descent, direct and by slow flow.

Rows:

- ``jit_compile``: the poe kernel compiled from a fresh numba cache (subprocess, imports
  included); ``jit_warmup``: its first call in this process (cache load); both excluded
  from the timed runs;
- ``periodic_table``: the periodic OCP over the poe command's grid, its amplitudes capped
  at pi/2 by the taut cable (5 x 5; IPOPT, re-simulated);
- ``direct``: the whole descent (1 m -> 10 m in 2.5 d, 2.16e8 RK4 steps at 1 ms per
  forcing) for the three forcings in one parallel kernel call (target < 60 s on the
  shared 2-core machine); ``--quick``: the first 0.25 d at the same rate;
- ``direct_scipy``: uniform lengthening with scipy's DOP853 (rtol 1e-10) over 200 s,
  scaled to the descent, for scale;
- ``slowflow``: the three slow-flow predictions (target < 1 s), with their agreement
  with the direct runs.

Usage: ``python -m benchmarks.bench_poe [--quick]``.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from dataclasses import replace

from models.poe import FORCINGS, PoeScenario, simulate_poe
from models.reference import simulate_reference
from models.slowflow import heuristic_gain_table, slow_flow, uniform_exponent
from ocp.periodic import periodic_table
from study.poe import agreement, table_grid, taut_amplitudes

__all__ = ["run"]

_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
_COMPILE_SNIPPET = (
    "import time; start = time.perf_counter(); import numpy as np; "
    "from models.poe import PoeScenario, ArcTable, simulate_poe; "
    "w = np.full((2, 2), 0.06); z = np.zeros((2, 2)); "
    "t = ArcTable(np.array([0.0, 3.0]), np.array([1e-6, 1.0]), w, w, z, z); "
    "simulate_poe(PoeScenario(end_length=1.0 + 1e-3, days=20 / 86400), arc_table=t); "
    "print(time.perf_counter() - start)"
)


def _compile_rows(scenario: PoeScenario, arcs) -> list[dict]:
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        done = subprocess.run([sys.executable, "-c", _COMPILE_SNIPPET], env=env, check=True,
                              capture_output=True, text=True, cwd=_ROOT)
    cold = float(done.stdout.strip().splitlines()[-1])
    short = replace(scenario, days=60 / 86400, end_length=scenario.start_length
                    + scenario.rate * 60)
    start = time.perf_counter()
    simulate_poe(short, FORCINGS, arcs)
    warm = time.perf_counter() - start
    note = "excluded from the direct timing"
    return [
        {"case": "jit_compile", "tool": "numba, fresh cache (subprocess, incl. imports)",
         "size": 3, "wall_s": cold, "iterations": 1, "result": "", "result_check": note},
        {"case": "jit_warmup", "tool": "numba first call here (cache load)", "size": 3,
         "wall_s": warm, "iterations": 1, "result": "", "result_check": note},
    ]


def _table_row(scenario: PoeScenario):
    amps, descents = table_grid(scenario)
    amps = taut_amplitudes(amps)  # as the poe command: a taut cable caps the table at pi/2
    start = time.perf_counter()
    table = periodic_table(amps, descents, scenario.impulse_fraction)
    wall = time.perf_counter() - start
    gaps = [res.gain_error for res in table.results]
    row = {"case": f"periodic_table_{amps.size}x{descents.size}",
           "tool": "CasADi + IPOPT collocation, N = 160, d = 3 (each cell re-simulated)",
           "size": len(table.results), "wall_s": wall,
           "iterations": sum(res.iterations for res in table.results),
           "result": f"all verified: {table.success}",
           "result_check": f"max relative gain gap {max(gaps):.1e} (tolerance 1e-4)"}
    return row, table


def _direct_row(scenario: PoeScenario, arcs):
    runs, wall = simulate_poe(scenario, FORCINGS, arcs)
    steps = sum(run.steps for run in runs.values())
    ends = ", ".join(f"{name} {run.amplitude_end:.4g} rad" for name, run in runs.items())
    row = {"case": f"direct_{scenario.days:g}d",
           "tool": "poe RK4 kernel (numba, lockstep, one thread)",
           "size": len(runs), "wall_s": wall, "iterations": steps,
           "result": f"{ends}; {wall / steps * 1e9:.0f} ns per trajectory-step",
           "result_check": "target < 60 s at 2.5 d"}
    return row, runs


def _scipy_row(scenario: PoeScenario, direct_wall: float) -> dict:
    horizon = 200.0
    start = time.perf_counter()
    simulate_reference((scenario.theta0, 0.0, scenario.start_length), (0.0, horizon),
                       scenario.rate, rtol=1e-10, atol=1e-12)
    wall = (time.perf_counter() - start) * scenario.duration / horizon * len(FORCINGS)
    return {"case": f"direct_{scenario.days:g}d", "tool": "scipy DOP853 (uniform, scaled "
            "from 200 s, x3 forcings)", "size": len(FORCINGS), "wall_s": wall,
            "iterations": 1, "result": f"ratio scipy/kernel = {wall / direct_wall:.1f}x",
            "result_check": "no impulse schedule: a lower bound"}


def _slowflow_row(scenario: PoeScenario, table, runs) -> dict:
    amps, descents = table.amplitudes, table.descents
    heuristic = heuristic_gain_table(amps, descents, scenario.p_pull, scenario.p_let,
                                     scenario.impulse_fraction)
    kappas = {"uniform": uniform_exponent, "heuristic": heuristic.interpolant(),
              "optimal": table.gain_table().interpolant()}
    start = time.perf_counter()
    flows = {name: slow_flow(k, scenario.start_length, scenario.end_length, scenario.rate,
                             scenario.theta0) for name, k in kappas.items()}
    wall = time.perf_counter() - start
    checks = ", ".join(f"{name} {agreement(runs[name], flow):.1e}"
                       for name, flow in flows.items())
    return {"case": f"slowflow_{scenario.days:g}d", "tool": "scipy RK45 on the gain tables",
            "size": len(flows), "wall_s": wall,
            "iterations": sum(flow.evaluations for flow in flows.values()),
            "result": ", ".join(f"{n} {f.amplitude_end:.4g} rad" for n, f in flows.items()),
            "result_check": f"max rel. amplitude gap to direct: {checks}; target < 1 s"}


def run(quick: bool = False) -> list[dict]:
    """All rows; ``quick``: the first 0.25 d of the descent at the full-scale rate."""
    scenario = PoeScenario()
    if quick:
        scenario = replace(scenario, days=0.25, end_length=1.0 + scenario.rate * 0.25 * 86400)
    table_row, table = _table_row(scenario)
    arcs = table.arc_table()
    rows = _compile_rows(scenario, arcs) + [table_row]
    direct_row, runs = _direct_row(scenario, arcs)
    rows += [direct_row, _scipy_row(scenario, direct_row["wall_s"]),
             _slowflow_row(scenario, table, runs)]
    return rows


def _print(rows: list[dict]) -> None:
    print(f"{'case':<22} {'tool':<62} {'size':>5} {'wall_s':>9} {'iters':>11}")
    for row in rows:
        print(f"{row['case']:<22} {row['tool'][:62]:<62} {row['size']:>5} "
              f"{row['wall_s']:>9.3f} {row['iterations']:>11}")
        for key in ("result", "result_check"):
            if row[key]:
                print(f"{'':<22} {key}: {row[key]}")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="the first 0.25 d only")
    _print(run(quick=parser.parse_args().quick))
