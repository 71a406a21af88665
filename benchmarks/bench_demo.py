"""Benchmark (not a test): ``run_ocp.py demo`` end to end, against its one-minute target.

Two runs in subprocesses into fresh folders: the first with an empty numba cache (a fresh
clone compiles the simulation kernels it needs), the second with that cache warm, which
is what a user meets from the second run on. The target, under 60 s on 2 cores, is for
the warm run; the cold one is reported beside it. Each row also gives the CPU time of the
run's whole process tree (the demo runs parts in processes of their own) and the load
average at its start, since a wall time on a shared machine says little alone, and the
demo's optimum's re-simulated gain, read from its summary.json.

Usage: ``python -m benchmarks.bench_demo``.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from study.schema import SUMMARY

__all__ = ["run", "timed_run", "TARGET_S"]

ROOT = Path(__file__).resolve().parent.parent
TARGET_S = 60.0
"""The demo's wall-time target on 2 cores, s (warm numba cache)."""


def _children_cpu() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def timed_run(argv: list[str], cwd: Path, env: dict) -> dict:
    """Run ``python argv`` in ``cwd``; its wall time, the CPU time of its process tree (s)
    and the 1-minute load average at its start. Raises if it fails."""
    load, cpu, start = os.getloadavg()[0], _children_cpu(), time.perf_counter()
    subprocess.run([sys.executable, *argv], cwd=cwd, env=env, check=True,
                   capture_output=True, text=True)
    return {"wall_s": time.perf_counter() - start, "cpu_s": _children_cpu() - cpu,
            "load": load}


def _demo(out: Path, cache: str) -> dict:
    env = {**os.environ, "NUMBA_CACHE_DIR": cache, "OMP_NUM_THREADS": "1",
           "PYTHONPATH": str(ROOT)}
    timing = timed_run(["run_ocp.py", "demo", "--out", str(out), "--quiet"], ROOT, env)
    gain = json.loads((out / "solve" / SUMMARY).read_text())["resimulated_gain"]
    return {**timing, "gain": float(gain)}


def run(quick: bool = False) -> list[dict]:
    """Time the demo cold and warm; rows with keys case, tool, size, wall_s, iterations,
    result, result_check (``quick`` changes nothing: the demo is the quick run)."""
    rows = []
    with tempfile.TemporaryDirectory() as cache, tempfile.TemporaryDirectory() as scratch:
        for label in ("cold numba cache", "warm numba cache"):
            found = _demo(Path(scratch) / label.split()[0], cache)
            check = ("" if label.startswith("cold") else
                     f"{'PASS' if found['wall_s'] < TARGET_S else 'FAIL'} < {TARGET_S:g} s")
            rows.append({"case": "demo", "tool": f"run_ocp.py demo, {label}", "size": 1,
                         "wall_s": found["wall_s"], "iterations": 1,
                         "result": f"gain={found['gain']:.6g} cpu_s={found['cpu_s']:.1f} "
                                   f"load_1min={found['load']:.2f}",
                         "result_check": check})
    return rows


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="the same two runs")
    from benchmarks.report import markdown_table

    print(markdown_table(run(parser.parse_args().quick)))
