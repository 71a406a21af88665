"""Same configuration, same numbers: two runs of ``run_ocp.py solve`` on one tiny problem
(separate processes, separate output folders) write byte-identical tables.

Wall times are the only thing allowed to differ, and they live in summary.json only
(``solve_time_s``, ``comparison_solve_time_s``), never in a CSV.
"""

import json
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
TINY_TOML = "[horizon]\nduration = 8.0\n\n[method]\nintervals = 40\n"
TABLES = ("solution.csv", "comparison.csv", "comparison_trajectories.csv")
WALL_TIMES = ("solve_time_s", "comparison_solve_time_s")


@pytest.fixture(scope="module")
def two_runs(tmp_path_factory) -> tuple[Path, Path]:
    root = tmp_path_factory.mktemp("reproducible")
    config = root / "tiny.toml"
    config.write_text(TINY_TOML)
    outs = (root / "A", root / "B")
    for out in outs:
        done = subprocess.run([sys.executable, "run_ocp.py", "--quiet", "solve", "--config",
                               str(config), "--out", str(out)], cwd=REPO,
                              capture_output=True, text=True, timeout=300)
        assert done.returncode == 0, done.stderr
    return outs


@pytest.mark.parametrize("name", TABLES)
def test_two_solve_runs_write_identical_tables(two_runs, name):
    first, second = ((out / name).read_bytes() for out in two_runs)
    assert first.count(b"\n") > 1  # a header and data
    assert first == second


def test_two_solve_runs_differ_in_wall_time_only(two_runs):
    first, second = (json.loads((out / "summary.json").read_text()) for out in two_runs)
    assert all(key in first for key in WALL_TIMES)
    for summary in (first, second):
        for key in WALL_TIMES:
            summary.pop(key)
    assert first == second
