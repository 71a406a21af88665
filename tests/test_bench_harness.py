"""The benchmark harness on synthetic rows: tables, ratios, headline checks, the regression
flag, and the ``run(quick)`` entry of every benchmark module (no timings are tested)."""

from __future__ import annotations

import importlib
import importlib.util
import inspect
import math
from pathlib import Path

import pytest

from benchmarks import report
from benchmarks.bench_scaling import fit_slope, slope_rows
from benchmarks.run import MODULES, main

ROW_KEYS = set(report.COLUMNS)


def _row(case, tool, size, wall, iterations=1, result="", check=""):
    return {"case": case, "tool": tool, "size": size, "wall_s": wall,
            "iterations": iterations, "result": result, "result_check": check}


@pytest.fixture
def rows():
    return [
        _row("ocp_T60", "poe-ocp solve (end to end)", 400, 2.0, 300, "gain=35.3 nlp=35.3"),
        _row("ocp_T60", "poe-ocp one start (IPOPT call alone)", 400, 1.0, 140, "gain=34.0"),
        _row("ocp_T60", "rockit DirectCollocation radau 3", 400, 25.0, 170, "gain=35.0"),
        _row("ocp_T60", "casadi Opti loop radau 3", 400, math.nan, math.nan,
             "status=skipped", "skipped: cap"),
        _row("energy_map_41x41_300s", "poe-ocp RK4 kernel (numba)", 1681, 10.0),
        _row("energy_map_41x41_300s", "scipy DOP853 reference loop (subset)", 8, 4.0),
        _row("energy_map_41x41_300s", "scipy DOP853 reference loop (scaled)", 1681, 840.0),
    ]


def test_result_value_reads_key_value_tokens(rows):
    assert report.result_value(rows[0], "gain") == pytest.approx(35.3)
    assert report.result_value(rows[0], "nlp") == pytest.approx(35.3)
    assert math.isnan(report.result_value(rows[0], "missing"))


def test_ratios_are_other_over_project_on_same_case_and_size(rows):
    ratios = {(r["case"], r["other"]): r for r in report.ratio_rows(rows)}
    rockit = ratios[("ocp_T60", "rockit DirectCollocation radau 3")]
    assert rockit["ratio"] == pytest.approx(12.5)
    assert rockit["project_gain"] == pytest.approx(35.3)
    assert rockit["other_gain"] == pytest.approx(35.0)
    assert ratios[("energy_map_41x41_300s", "scipy DOP853 reference loop (scaled)")][
        "ratio"] == pytest.approx(84.0)
    # the subset row has another size: no ratio against the full map
    assert ("energy_map_41x41_300s", "scipy DOP853 reference loop (subset)") not in ratios
    assert math.isnan(ratios[("ocp_T60", "casadi Opti loop radau 3")]["ratio"])


def test_headline_passes_and_fails_on_the_measured_numbers(rows):
    text = "\n".join(report.headline_lines(rows))
    assert "12.5x" in text and "PASS" in text
    slow = [dict(r, wall_s=15.0) if r["tool"].startswith("rockit") else r for r in rows]
    assert "(target >= 10x: FAIL)" in "\n".join(report.headline_lines(slow))
    worse = [dict(r, result="gain=30.0") if r["tool"].startswith("poe-ocp solve") else r
             for r in rows]
    assert "at least as high: FAIL" in "\n".join(report.headline_lines(worse))


def test_speed_targets_of_the_issue_pass_and_fail_on_the_wall_time(rows):
    """Rows at N = 400 (2 s target) and N = 800 (5 s target) of the end-to-end solve."""
    timed = rows + [_row("ocp_T60", "poe-ocp solve (end to end)", 800, 6.0, 500, "gain=42")]
    lines = [line for line in report.headline_lines(timed) if "best optimum included" in line]
    assert len(lines) == 2
    assert "N = 400" in lines[0] and "target < 2 s: FAIL" in lines[0]  # 2.0 s is not < 2
    assert "N = 800" in lines[1] and "target < 5 s: FAIL" in lines[1]
    fast = [dict(r, wall_s=1.5) if r["tool"] == "poe-ocp solve (end to end)" else r
            for r in timed]
    assert sum("PASS" in line for line in report.headline_lines(fast)
               if "best optimum included" in line) == 2


def test_markdown_table_has_every_column_and_escapes_pipes(rows):
    table = report.markdown_table([dict(rows[0], result="a|b")])
    header, rule, line = table.splitlines()
    assert header == "| " + " | ".join(report.COLUMNS) + " |"
    assert rule.count("---") == len(report.COLUMNS)
    assert "a\\|b" in line and "| 2 |" in line


def test_regression_flag_above_twenty_percent(rows):
    old = [dict(r) for r in rows]
    new = [dict(r, wall_s=r["wall_s"] * (1.25 if r["tool"].startswith("rockit") else 1.15))
           for r in rows]
    matched, unmatched = report.compare_rows(new, old)
    flagged = {m["tool"] for m in matched if m["regression"]}
    assert flagged == {"rockit DirectCollocation radau 3"}
    assert unmatched == 1  # the skipped (NaN) row has no timed match
    assert report.REGRESSION == pytest.approx(0.20)


def test_bench_markdown_sections(rows):
    text = report.bench_markdown({"bench_ocp": rows[:4], "bench_energy_map": rows[4:]},
                                 {"date": "today", "nproc": "2"}, ["a note"], ["x.png"])
    for piece in ("## Machine", "- nproc: 2", "## Headline checks", "a note", "![x](x.png)",
                  "## `bench_ocp`", "## `bench_energy_map`", "## OCP: the same problem"):
        assert piece in text


def test_slopes_of_synthetic_linear_and_quadratic_data():
    n = [100, 200, 400, 800]
    assert fit_slope(n, [2 * v for v in n]) == pytest.approx(1.0)
    assert fit_slope(n, [v * v for v in n]) == pytest.approx(2.0)
    assert math.isnan(fit_slope([100], [1.0]))
    sweep = [_row("scaling_mesh_one_start", "t", v, 1e-5 * v * v, v) for v in n]
    per_iteration = [r for r in slope_rows(sweep) if "time_per_iteration" in r["tool"]]
    assert "slope=1.000" in per_iteration[0]["result"]
    assert per_iteration[0]["result_check"].startswith("PASS")


@pytest.mark.parametrize("name", [m for m in MODULES
                                  if importlib.util.find_spec(f"benchmarks.{m}")])
def test_every_module_exposes_run_quick(name):
    module = importlib.import_module(f"benchmarks.{name}")
    parameters = inspect.signature(module.run).parameters
    assert "quick" in parameters and parameters["quick"].default is False
    assert "run" in module.__all__


def test_harness_writes_csv_and_markdown(tmp_path: Path, monkeypatch, rows):
    import benchmarks.run as harness

    monkeypatch.setattr(harness, "collect",
                        lambda quick, only=(): ({"bench_ocp": rows}, ["synthetic"]))
    assert main(["--quick", "--out", str(tmp_path)]) == 0
    csv = (tmp_path / "bench.csv").read_text().splitlines()
    assert csv[0] == ",".join(report.COLUMNS) and len(csv) == len(rows) + 1
    text = (tmp_path / "BENCH.md").read_text()
    assert "12.5x" in text and (tmp_path / "bench_ocp_time.png").is_file()
