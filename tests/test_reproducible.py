"""Same configuration, same numbers: two runs of ``run_ocp.py solve`` on one tiny problem
(separate processes, separate output folders) write byte-identical files.

Wall times are the only thing allowed to differ, and they live in solve_timing.json only
(the solve's and each stage's, and the comparison's), which git does not track: rerunning the
study on unchanged code leaves the tracked files as they were.
"""

import json
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow  # end to end: solves, subprocesses, whole commands

REPO = Path(__file__).resolve().parents[1]
TINY_TOML = "[horizon]\nduration = 4.0\n\n[method]\nintervals = 16\n"
TABLES = ("solution.csv", "solution_dense.csv", "solution_arcs.csv", "landscape.csv",
          "certificate.csv",
          "comparison.csv", "comparison_trajectories.csv", "summary.json", "config.toml",
          "solution.png", "landscape.png", "certificate.png", "comparison.png")
WALL_TIMES = ("solve_time_s", "global_time_s", "mesh_time_s", "switching_time_s",
              "verify_time_s", "comparison_solve_time_s")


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
    assert len(first) > 20
    assert first == second


def test_two_solve_runs_differ_in_wall_time_only(two_runs):
    first, second = (json.loads((out / "solve_timing.json").read_text()) for out in two_runs)
    assert set(first) == set(WALL_TIMES) and first["solve_time_s"] > 0
    names = [{p.name for p in out.iterdir()} for out in two_runs]
    assert names[0] == names[1] == {*TABLES, "solve_timing.json", ".poe-ocp-result"}


@pytest.mark.parametrize("path", ["results/solve/solve_timing.json",
                                  "results/poe/poe_timing.json",
                                  "results/animate/animate_timing.json",
                                  "results/mathieu/mathieu_timing.json",
                                  "results/sweep/sweep_timing.csv",
                                  "results/sweep/cases/0123456789abcdef.json",
                                  "results/.solve.lock", "results/.solve.staging-1-x/a.csv"])
def test_timings_the_sweep_cache_and_run_leftovers_are_not_tracked(path):
    ignored = subprocess.run(["git", "check-ignore", "-q", "--no-index", path], cwd=REPO,
                             check=False)
    if ignored.returncode == 128:
        pytest.skip("not a git checkout")
    assert ignored.returncode == 0, f"{path} is not in .gitignore"
