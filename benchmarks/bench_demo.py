"""Benchmark (not a test): ``run_ocp.py demo`` end to end, against its one-minute target.

Two runs in subprocesses into fresh folders: the first with an empty numba cache (a fresh
clone compiles the simulation kernels it needs), the second with that cache warm, which
is what a user meets from the second run on. The target, under 60 s on 2 cores, is for
the warm run; the cold one is reported beside it. The rows give the demo's optimum's
re-simulated gain, read from its summary.json.

Usage: ``python -m benchmarks.bench_demo``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

__all__ = ["run", "TARGET_S"]

ROOT = Path(__file__).resolve().parent.parent
TARGET_S = 60.0
"""The demo's wall-time target on 2 cores, s (warm numba cache)."""


def _demo(out: Path, cache: str) -> tuple[float, float]:
    env = {**os.environ, "NUMBA_CACHE_DIR": cache, "OMP_NUM_THREADS": "1",
           "PYTHONPATH": str(ROOT)}
    start = time.perf_counter()
    subprocess.run([sys.executable, "run_ocp.py", "demo", "--out", str(out), "--quiet"],
                   cwd=ROOT, env=env, check=True, capture_output=True, text=True)
    wall = time.perf_counter() - start
    gain = json.loads((out / "solve" / "summary.json").read_text())["resimulated_gain"]
    return wall, float(gain)


def run(quick: bool = False) -> list[dict]:
    """Time the demo cold and warm; rows with keys case, tool, size, wall_s, iterations,
    result, result_check (``quick`` changes nothing: the demo is the quick run)."""
    rows = []
    with tempfile.TemporaryDirectory() as cache, tempfile.TemporaryDirectory() as scratch:
        for label in ("cold numba cache", "warm numba cache"):
            wall, gain = _demo(Path(scratch) / label.split()[0], cache)
            check = ("" if label.startswith("cold") else
                     f"{'PASS' if wall < TARGET_S else 'FAIL'} < {TARGET_S:g} s")
            rows.append({"case": "demo", "tool": f"run_ocp.py demo, {label}", "size": 1,
                         "wall_s": wall, "iterations": 1,
                         "result": f"E(T)/E(0) {gain:.6g}", "result_check": check})
    return rows


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="the same two runs")
    from benchmarks.report import markdown_table

    print(markdown_table(run(parser.parse_args().quick)))
