"""``run_ocp.py mathieu``: files, columns, and one-line refusals of bad input."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from study.cli import main

pytestmark = pytest.mark.slow  # end to end: solves, subprocesses, whole commands

RESOLUTION = 9
AMPLITUDE_GRID = (15, 5)
FAST = ["--amplitude-grid", *map(str, AMPLITUDE_GRID), "--amplitudes", "0.2,1.5"]


@pytest.fixture(scope="module")
def outputs(tmp_path_factory):
    folder = tmp_path_factory.mktemp("mathieu")
    forcings = folder / "forcings.csv"
    pd.DataFrame({"label": ["OCP optimum", "heuristic (0.05, 0.95)"],
                  "omega_ratio": [2.02, 1.98], "epsilon": [0.02, 0.7]}).to_csv(forcings,
                                                                              index=False)
    out = folder / "out"
    status = main(["mathieu", "--out", str(out), "--resolution", str(RESOLUTION), "--quiet",
                   "--forcings", str(forcings), *FAST])
    return status, out


@pytest.fixture(scope="module")
def swing_outputs(tmp_path_factory):
    folder = tmp_path_factory.mktemp("mathieu_swing")
    forcings = folder / "forcings.csv"
    pd.DataFrame({"label": ["large swing", "no swing measured"], "omega_ratio": [1.676, 2.1],
                  "epsilon": [0.002, 0.02], "amplitude": [1.62, np.nan],
                  "swing_ratio": [0.8384, np.nan],
                  "measured_swing_ratio": [0.838, np.nan]}).to_csv(forcings, index=False)
    out = folder / "out"
    status = main(["mathieu", "--out", str(out), "--resolution", str(RESOLUTION), "--quiet",
                   "--forcings", str(forcings), "--amplitudes", "none"])
    return status, out


def test_command_succeeds(outputs):
    status, _ = outputs
    assert status == 0


@pytest.mark.parametrize(("name", "columns"), [
    ("mathieu_chart.csv", ["q", "a", "trace", "stable"]),
    ("hill_chart.csv", ["omega_ratio", "epsilon", "trace", "stable"]),
    ("hill_zoom_chart.csv", ["omega_ratio", "epsilon", "trace", "stable"]),
    ("tongue_boundaries.csv", ["chart", "source", "tongue", "side", "q", "a", "omega_ratio",
                               "epsilon"]),
    ("forcings_placed.csv", ["label", "omega_ratio", "epsilon", "a", "q", "trace", "stable",
                             "growth_per_period"]),
])
def test_tables_have_their_columns(outputs, name, columns):
    table = pd.read_csv(outputs[1] / name)
    assert list(table.columns) == columns
    if name.endswith("chart.csv"):
        assert len(table) == RESOLUTION**2
        assert np.array_equal(table["stable"], np.abs(table["trace"]) < 2)


def test_boundaries_hold_every_chart_and_source(outputs):
    table = pd.read_csv(outputs[1] / "tongue_boundaries.csv")
    pairs = set(zip(table["chart"], table["source"], strict=True))
    assert pairs == {("mathieu", "scipy"), ("mathieu", "floquet"), ("hill", "floquet"),
                     ("hill", "first_order")}


def test_forcings_are_placed_and_the_range_covers_them(outputs):
    placed = pd.read_csv(outputs[1] / "forcings_placed.csv")
    assert placed["stable"].tolist() == [False, False]  # both inside the first tongue
    config = json.loads((outputs[1] / "mathieu_config.json").read_text())
    assert config["epsilon_range"][1] >= 0.7 and config["boundary_check_passed"]
    assert config["omega0_rad_s"] == pytest.approx(np.sqrt(config["g_m_s2"] / config["length_m"]))


def test_forcings_with_a_swing_are_placed_at_their_own_frequency(swing_outputs):
    status, out = swing_outputs
    assert status == 0
    placed = pd.read_csv(out / "forcings_placed.csv")
    large, none = placed.iloc[0], placed.iloc[1]
    assert large["omega_ratio_swing"] == pytest.approx(1.676 / 0.8384)
    assert bool(large["stable"]) and not bool(large["stable_swing"])
    assert np.isnan(none["omega_ratio_swing"]) and np.isnan(none["trace_swing"])
    assert not (out / "finite_amplitude_chart.csv").exists()  # --amplitudes none


def test_finite_amplitude_chart_and_its_checks(outputs):
    chart = pd.read_csv(outputs[1] / "finite_amplitude_chart.csv")
    assert list(chart.columns) == ["amplitude", "omega_ratio", "epsilon", "growth"]
    assert sorted(chart["amplitude"].unique()) == [0.2, 1.5]
    assert len(chart) == 2 * AMPLITUDE_GRID[0] * AMPLITUDE_GRID[1]
    assert (chart["growth"].dropna() > 0).all()
    backbone = pd.read_csv(outputs[1] / "finite_amplitude_backbone.csv")
    assert (backbone["relative_error"].abs() < 0.01).all()
    config = json.loads((outputs[1] / "mathieu_config.json").read_text())
    assert config["backbone_check_passed"] and config["small_amplitude_check_passed"]
    assert config["small_amplitude"] == 0.2


@pytest.mark.parametrize("name", ["mathieu_chart.png", "hill_chart.png",
                                  "hill_chart_forcings.png", "finite_amplitude_chart.png"])
def test_figures_are_written(outputs, name):
    assert (outputs[1] / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize(("options", "named"), [
    (["--resolution", "1"], "1"),
    (["--epsilon-max", "-0.1"], "-0.1"),
    (["--omega-range", "0", "3"], "0.0"),
    (["--epsilon-max", "nan"], "nan"),
    (["--resolution", "abc"], "abc"),
    (["--amplitudes", "0.5,abc"], "abc"),
    (["--amplitudes", "3.5"], "3.5"),
    (["--amplitude-grid", "2", "5"], "2"),
    (["--amplitude-epsilon-max", "1.2"], "1.2"),
])
def test_bad_options_exit_2_with_one_line(tmp_path, capsys, options, named):
    try:
        status = main(["mathieu", "--out", str(tmp_path / "x"), "--quiet", *options])
    except SystemExit as stop:  # argparse's own refusals (a non-integer) exit from parsing
        status = stop.code
    err = capsys.readouterr().err
    assert status == 2
    assert err.count("\n") == 1 and named in err
    assert not (tmp_path / "x").exists()


@pytest.mark.parametrize(("omega", "eps", "named"), [("-1", "0.1", "-1"), ("2", "nan", "nan"),
                                                     ("2", "-0.2", "-0.2")])
def test_bad_forcings_exit_2_naming_the_value(tmp_path, capsys, omega, eps, named):
    csv = tmp_path / "f.csv"
    csv.write_text(f"label,omega_ratio,epsilon\nbad one,{omega},{eps}\n")
    status = main(["mathieu", "--out", str(tmp_path / "x"), "--quiet", "--forcings", str(csv)])
    err = capsys.readouterr().err
    assert status == 2 and err.count("\n") == 1 and named in err and "bad one" in err


def test_unreadable_or_incomplete_forcings_exit_2(tmp_path, capsys):
    csv = tmp_path / "f.csv"
    csv.write_text("label,omega\nx,2\n")
    for path, named in ((tmp_path / "missing.csv", "missing.csv"), (csv, "epsilon")):
        status = main(["mathieu", "--out", str(tmp_path / "x"), "--quiet", "--forcings",
                       str(path)])
        err = capsys.readouterr().err
        assert status == 2 and err.count("\n") == 1 and named in err
