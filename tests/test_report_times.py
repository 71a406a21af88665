"""REPORT.md holds no wall time: written from the same results with different timing files
(the untracked ``*_timing.json``), it is the same text, byte for byte."""

import json
import shutil
from pathlib import Path

import pytest

from study.report import build_report

RESULTS = Path(__file__).resolve().parents[1] / "results"
TIMINGS = {"solve/solve_timing.json": ["solve_time_s", "global_time_s", "mesh_time_s",
                                       "switching_time_s", "verify_time_s"],
           "paper/paper_timing.json": ["wall_s"],
           "mathieu/mathieu_timing.json": ["chart_seconds", "finite_amplitude_seconds"],
           "poe/poe_timing.json": ["timings_s"]}


def _with_timings(root: Path, seconds: float) -> None:
    for name, keys in TIMINGS.items():
        if (root / name).parent.is_dir():
            (root / name).write_text(json.dumps({key: seconds for key in keys}))


def test_the_report_does_not_change_with_the_wall_times(tmp_path):
    if not (RESULTS / "solve").is_dir():
        pytest.skip("no results/ to report on")
    root = tmp_path / "results"
    shutil.copytree(RESULTS, root, ignore=shutil.ignore_patterns("*.png", "*.gif", "cases"))
    _with_timings(root, 1.25)
    first = build_report(root)
    _with_timings(root, 123456.75)
    assert build_report(root) == first
    assert "123456" not in build_report(root) and "Whole study" not in first
