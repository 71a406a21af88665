"""Poe's full-scale descent, shortened: the direct simulation against the slow flow, the
adiabatic law, the over-the-top rule, and the ``poe`` command."""

import json
import math
from dataclasses import replace

import numpy as np
import pandas as pd
import pytest

from models import slowflow
from models.checks import InputError
from models.poe import FORCINGS, PoeScenario, simulate_poe
from study.cli import main
from study.poe import agreement, run_poe, table_grid

pytestmark = pytest.mark.slow  # end to end: solves, subprocesses, whole commands

SHORT = PoeScenario(start_length=1.0, end_length=2.0, days=3.0 / 24.0, theta0=0.05)
SMALL_TABLE = {"amplitudes": (0.02, 0.15, 0.3), "n_descents": 2}


@pytest.fixture(scope="module")
def short_study():
    """1 m -> 2 m over 3 h (2.6 times the full-scale rate), 1.1e7 RK4 steps per forcing."""
    return run_poe(SHORT, **SMALL_TABLE)


@pytest.mark.parametrize("forcing", FORCINGS)
def test_slow_flow_predicts_the_direct_simulation_to_2_percent(short_study, forcing):
    run, flow = short_study.runs[forcing], short_study.flows[forcing]
    assert run.success and flow.success and math.isnan(run.t_over)
    assert run.status == flow.status == "reached" and not flow.beyond_table
    assert run.r[-1] == pytest.approx(SHORT.end_length, rel=2e-3)  # the whole descent
    assert run.t.size > 8000  # every turning point was kept
    assert agreement(run, flow) < 0.02
    assert flow.amplitude_end == pytest.approx(run.amplitude_end, rel=0.02)


def test_pumping_forcings_grow_and_the_optimum_wins(short_study):
    end = {name: run.amplitude_end for name, run in short_study.runs.items()}
    assert end["uniform"] < SHORT.theta0 < end["heuristic"] < end["optimal"]


def test_uniform_lengthening_follows_the_adiabatic_law(short_study):
    run = short_study.runs["uniform"]
    law = slowflow.power_law_amplitude(run.r, SHORT.start_length, SHORT.theta0)
    assert np.max(np.abs(run.amplitude / law - 1)) < 0.01
    # the exact invariant r^(3/2) j(A) (Landau-Lifshitz §49), tighter
    exact = slowflow.adiabatic_amplitude(run.r, SHORT.start_length, SHORT.theta0)
    assert np.max(np.abs(run.amplitude / exact - 1)) < 1e-4


def test_action_and_uniform_exponent_limits():
    assert slowflow.action(1e-3) == pytest.approx(math.pi * 1e-6, rel=1e-6)  # j = pi A^2
    assert slowflow.action(math.pi - 1e-9) == pytest.approx(16.0, rel=1e-6)  # the separatrix
    assert slowflow.uniform_exponent(1e-3) == pytest.approx(-1.5, rel=1e-6)
    flow = slowflow.slow_flow(slowflow.uniform_exponent, 1.0, 10.0, 4e-5, 1.0)
    adiabatic = slowflow.adiabatic_amplitude(10.0, 1.0, 1.0)
    assert flow.amplitude_end == pytest.approx(adiabatic, rel=1e-6)


def test_over_the_top_is_recorded_and_stops_the_run():
    scenario = PoeScenario(start_length=1.0, end_length=2.0, days=1.0 / 24.0, theta0=1.0)
    flows = run_poe(scenario, amplitudes=(0.5, 1.5, 2.5, 3.0), n_descents=2).flows
    runs, _ = simulate_poe(scenario, ("uniform", "heuristic"))
    over = runs["heuristic"]
    assert over.success and over.status == "over_the_top" and math.isfinite(over.t_over)
    assert over.t[-1] <= over.t_over < scenario.duration and over.r_over < 2.0
    assert over.steps == pytest.approx(over.t_over / scenario.dt, abs=1)
    assert math.isnan(runs["uniform"].t_over) and runs["uniform"].r_end == pytest.approx(2.0)
    # the slow flow reaches the separatrix close to where the direct run does
    assert flows["heuristic"].status == "over_the_top"
    assert flows["heuristic"].r_over == pytest.approx(over.r_over, rel=0.02)


def test_scenario_refuses_bad_values():
    with pytest.raises(InputError, match="end_length must exceed start_length"):
        PoeScenario(start_length=2.0, end_length=2.0)


def test_quick_command_writes_the_files(tmp_path):
    out = tmp_path / "poe"
    argv = ["poe", "--quiet", "--out", str(out), "--end-length", "1.2", "--days", "0.02",
            "--descents", "2", "--rows", "50"]
    assert main(argv) == 0
    direct = pd.read_csv(out / "poe_direct.csv")
    assert list(direct.columns) == ["forcing", "t", "r", "amplitude", "reach"]
    # the swing's horizontal reach: r sin A below 90 degrees, r beyond (the mass passes r)
    assert np.allclose(direct["reach"], direct["r"] * np.sin(np.minimum(direct["amplitude"],
                                                                       np.pi / 2)))
    assert set(direct["forcing"]) == set(FORCINGS)
    assert direct.groupby("forcing").size().max() <= 51
    assert direct["r"].max() == pytest.approx(1.2, rel=1e-3) and direct["t"].min() == 0
    slow = pd.read_csv(out / "poe_slowflow.csv")
    assert list(slow.columns) == ["forcing", "t", "r", "amplitude"]
    assert set(slow["forcing"]) == {*FORCINGS, "adiabatic", "power_law"}
    summary = json.loads((out / "poe_summary.json").read_text())
    assert summary["success"] and summary["initial_state"]["theta_rad"] == 0.05
    assert set(summary["answers"]) == set(FORCINGS)
    assert all(cell["status"] == "Solve_Succeeded" for cell in summary["periodic_ocp"])
    assert summary["rates"]["mean_lengthening_m_per_s"] == pytest.approx(0.2 / 1728.0)
    assert "timings_s" not in summary  # wall times go to the untracked poe_timing.json
    timing = json.loads((out / "poe_timing.json").read_text())
    assert {"direct_s", "slowflow_s", "periodic_table_s", "total_s"} <= set(timing["timings_s"])
    assert all("solve_time_s" in cell for cell in timing["periodic_ocp"])
    for name in ("poe_descent", "poe_periodic"):
        assert (out / f"{name}.png").stat().st_size > 10_000


def test_critical_release_angle_separates_direct_outcomes():
    """Just below the slow flow's critical angle the direct run reaches the prisoner, just
    above it the swing goes over the top first."""
    amplitudes, descents = table_grid(SHORT, (0.02, 1.0, 2.0, 2.5, 3.0), 2)
    kappa = slowflow.heuristic_gain_table(amplitudes, descents).interpolant()
    critical = slowflow.critical_amplitude(kappa, SHORT.start_length, SHORT.end_length, SHORT.rate)
    assert 0.1 < critical < 3.0
    assert math.isnan(slowflow.critical_amplitude(slowflow.uniform_exponent, 1.0, 2.0, SHORT.rate))
    for factor, goes_over in ((0.97, False), (1.03, True)):
        scenario = replace(SHORT, theta0=factor * critical)
        run = simulate_poe(scenario, ("heuristic",))[0]["heuristic"]
        assert (run.status == "over_the_top") is goes_over


def test_the_optimum_holds_a_taut_cable_at_ninety_degrees():
    """Released at 1.3 rad, the optimum pumps to the 90 degrees a taut cable allows and
    stays there: its per-swing OCP cells keep the cable taut (verified swings) and the
    played-out arcs never carry the swing past pi/2, nor the cable down faster than the
    mean rate; the paper's heuristic is not bound."""
    scenario = PoeScenario(start_length=1.0, end_length=1.2, days=0.5 / 24.0, theta0=1.3)
    study = run_poe(scenario, amplitudes=(1.0, 1.5, 2.0), n_descents=2)
    assert study.periodic.amplitudes[-1] == pytest.approx(math.pi / 2)
    assert study.periodic.success  # every cell, at pi/2 too, verified with its constraints
    optimal = study.runs["optimal"]
    assert optimal.amplitude.max() <= math.pi / 2
    assert optimal.amplitude.max() > 1.55  # it reached the limit: the test is not vacuous
    # held at the limit, it still descends at the mean rate: no faster than the others
    assert optimal.r[-1] == pytest.approx(scenario.end_length, rel=2e-3)


def test_report_explains_a_heuristic_past_the_taut_limit():
    """REPORT.md's Poe section names the tension g cos A at the final swing's turning points:
    negative for the heuristic's 1.602 rad (past pi/2, a slack cable), positive for the
    taut optimum's 1.566 rad, and the taut limit arccos(0) = pi/2 it was tabulated to."""
    from study.report import _poe_taut_lines
    summary = {"scenario": {"g": 9.81}, "tables": {"amplitudes_rad": [0.02, math.pi / 2]},
               "answers": {"heuristic": {"amplitude_at_prisoner_rad": 1.602},
                           "optimal": {"amplitude_at_prisoner_rad": 1.566}}}
    text = "".join(_poe_taut_lines(summary))
    assert f"{9.81 * math.cos(1.602):.3g} m/s²: a real cable would go slack" in text
    assert f"tension {9.81 * math.cos(1.566):.3g} m/s²" in text and "1.571 rad" in text
