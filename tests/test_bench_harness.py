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


def test_result_text_reads_quoted_and_plain_tokens_and_value_reads_minus_inf():
    row = _row("c", "t", 1, 1.0, result="gain=-inf start='phase-locked switch 0.7' arcs=29")
    assert report.result_text(row, "start") == "phase-locked switch 0.7"
    assert report.result_text(row, "arcs") == "29"
    assert report.result_text(row, "missing") == ""
    assert report.result_value(row, "gain") == -math.inf


def test_check_rows_become_headline_bullets_in_case_order():
    rows = [_row("ocp_checks", "project >= best peer", 400, math.nan, result="gap=+1%",
                 check="PASS project >= best peer"),
            _row("mesh_checks", "end to end", 400, 4.2, result="time=4.2",
                 check="PASS < 5 s"),
            _row("mesh_default", "refine", 400, 1.0, check="FAIL |change| < 1e-05")]
    lines = report.check_lines(rows)
    assert lines == ["- end to end: time=4.2 (**PASS < 5 s**)",
                     "- project >= best peer: gap=+1% (**PASS project >= best peer**)"]
    assert lines[0] in report.headline_lines(rows)  # detail rows are not headline checks


def test_mesh_table_puts_the_mesh_gain_beside_the_polished_one_with_the_refinement():
    rows = [_row("mesh_default", "solve (mesh, then exact switches)", 400, 4.9, 300,
                 "gain=78.64 mesh=78.2 polish_gain=+5.6e-03 nlp_gap=2.3e-09 global_s=1.1 "
                 "mesh_s=3 switching_s=0.7 verify_s=0.1 arcs=29 structure=29:2d364ed1"),
            _row("mesh_default", "refine (every arc's sub-mesh doubled)", 400, 0.8, 20,
                 "gain=78.64 refined=78.64 change=-1.5e-09")]
    header, _, line = report.mesh_table(rows).splitlines()
    assert "mesh gain | polished gain" in header and "refined change" in header
    assert line.startswith("| default | 400 | 78.2 | 78.64 | 0.0056 | -1.5e-09 | 2.3e-09 |")
    assert line.endswith("| 4.9 | 29 | 29:2d364ed1 |")
    assert report.mesh_table(rows[1:]) == ""


def test_horizon_table_pairs_the_strategies_on_the_same_mesh():
    rows = [_row("scaling_horizon_solve", "new", 200, 6.0, 1, "swings=5 T=31.7s gain=3.0"),
            _row("scaling_horizon_old_strategy", "old", 200, 2.0, 1, "swings=5 T=31.7s gain=2.0"),
            _row("scaling_horizon_solve", "new", 400, 9.0, 1, "swings=10 T=63.5s gain=9.0")]
    lines = report.horizon_table(rows).splitlines()
    assert len(lines) == 3  # the 10-swing row has no old partner
    assert lines[2] == "| 5 | 31.7 | 200 | 3 | 6 | 2 | 2 | 1.5 | 3 |"


def test_global_and_peer_tables_show_the_gap_and_the_best_start():
    rows = [_row("global_held_out_1", "solve (reported)", 400, 10.0, 1,
                 "gain=2.02 landscape=12 distinct=7 r0=4.9 theta0=0.25 T=48.6 pull=0.5 "
                 "let=0.5 descent_rate=0.0137 stroke=7.05"),
            _row("global_held_out_1", "independent search (24 starts, seed 0)", 400, 40.0,
                 result="gain=2.0"),
            _row("ocp_peer_best", "rockit DirectCollocation radau 3", 400, 99.0,
                 result="gain=17.6 start='steady descent' any_gain=76.1 "
                        "any_start='dynamic programme' any_violation=0.38 feasible=7/8 "
                        "converged=8/8", check="every start solved"),
            _row("ocp_peer_best", "project solve", 400, 5.0,
                 result="gain=78.6 mesh=77.6 mesh_violation=0.02")]
    line = report.global_table(rows).splitlines()[2]
    assert "| held out 1 | 4.9 | 0.25 |" in line and "| 2.02 | 2 | +1.00% | 10 | 40 | 12 | 7 |" \
        in line
    peer, project = report.peer_table(rows).splitlines()[2:]
    assert "| 17.6 | steady descent | 76.1 | 0.38 | dynamic programme | 7/8 | 8/8 |" in peer
    assert "| 78.6 | exact switches | 77.6 | 0.02 | mesh stage | — | — | 5 |" in project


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
