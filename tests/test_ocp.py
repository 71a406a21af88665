"""The optimal forcing end to end: the default problem's optimum swings on a taut cable,
is exact (switching times) and certified (sign rule), verified by re-simulation, at least
as good as the heuristic on identical terms, with the optimum's phase under regression
test; the landscape of the search; a rigid rod; failure as a result."""

import math
from dataclasses import replace

import numpy as np
import pytest

from ocp.problem import Collocation, Horizon, Limits, Pendulum, Problem
from ocp.solve import PLAN_LABEL, mesh_levels, refine, solve
from ocp.verify import CONSTRAINT_TOLERANCE
from study.compare import compare_forcings
from study.config import EXAMPLE_CONFIG, load_config
from study.io import write_csv

pytestmark = pytest.mark.slow  # end to end: solves, subprocesses, whole commands

SHORT = Problem(Pendulum(length=3.0, theta=0.3), horizon=Horizon(duration=12.0))
"""Twelve seconds of a 3-m pendulum: the pipeline in a few seconds."""


@pytest.fixture(scope="module")
def default_optimum():
    problem, method = load_config(EXAMPLE_CONFIG)
    return solve(problem, method)


@pytest.fixture(scope="module")
def comparison():
    problem, _ = load_config(EXAMPLE_CONFIG)
    return compare_forcings(problem, Collocation("radau", 3, 200))


def test_the_default_optimum_swings_on_a_taut_cable(default_optimum):
    res = default_optimum
    assert res.success, res.message
    v = res.verification
    assert not v.over_the_top and v.max_abs_theta < math.pi
    assert v.min_tension >= -1e-6  # on the dense re-simulation, turning points included
    assert v.max_violation <= CONSTRAINT_TOLERANCE
    assert set(v.violations) == {"cable speed", "length", "angle", "tension", "final length"}


def test_the_default_optimum_is_exact_and_resimulates_to_1e_7(default_optimum):
    res = default_optimum
    assert res.arcs and res.gain_error < 1e-7
    assert res.switch_times.size == len(res.arcs) - 1
    # a node at every switch: the control is constant between consecutive nodes
    starts = np.array([a.start for a in res.arcs])
    assert np.all(np.min(np.abs(res.t[:, None] - starts[None, :]), axis=0) < 1e-12)
    assert res.resimulated_gain > res.gain_mesh  # the exact switches beat their start


def test_the_default_optimum_is_the_best_known(default_optimum):
    """The issue's bar: an independent search reached 78.6388 (benchmarks/independent.csv),
    and 78.05 on the same 400-interval mesh; the earlier strategy reported 47.85. On 400
    intervals the switching times start from the mesh stage's optimum."""
    assert default_optimum.gain_mesh >= 78.0
    assert default_optimum.resimulated_gain >= 78.6388


def test_the_ideal_rig_keeps_the_default_optimum(default_optimum):
    """With no damping, no drag (the defaults) the optimum is the regression reference
    78.6398 at N = 400, and the summary's configuration says so."""
    pendulum = default_optimum.summary()["config"]["pendulum"]
    assert (pendulum["damping"], pendulum["drag"]) == (0.0, 0.0)
    assert default_optimum.resimulated_gain == pytest.approx(78.6398, abs=1e-4)


def test_the_default_optimum_obeys_the_sign_rule(default_optimum):
    cert = default_optimum.certificate
    assert cert.agreement >= 0.99 and cert.checked_fraction > 0.5


def test_finer_sub_meshes_move_the_gain_by_less_than_1e_5(default_optimum):
    finer = refine(default_optimum)
    assert finer.success, finer.message
    assert finer.u.size > default_optimum.u.size
    assert finer.resimulated_gain == pytest.approx(default_optimum.resimulated_gain, rel=1e-5)


def test_the_landscape_lists_every_start_and_marks_the_reported_one(default_optimum):
    frame = default_optimum.landscape_frame()
    assert PLAN_LABEL in set(frame.label) and frame.reported.sum() == 1
    assert len(frame) == len({run.label for run in default_optimum.starts
                              if run.stage != "arcs"})
    reported = frame[frame.reported].iloc[0]
    assert reported.label == PLAN_LABEL
    assert reported.final_gain == pytest.approx(default_optimum.gain_mesh, rel=1e-4)
    assert np.all(frame.final_gain.dropna() <= reported.final_gain + 1e-9)


def test_budgeted_optimum_pulls_at_the_bottom_and_lets_out_at_the_extremes(comparison):
    """Regression on the optimum's phase (exact switches) with the heuristic's stroke as
    budget."""
    row = comparison.table.set_index("forcing").loc["ocp_stroke_budget"]
    assert row.success and row.verified
    assert row.pull_phase <= 0.15
    assert row.let_phase >= 0.85
    assert row.modulation_ratio == pytest.approx(2.0, rel=0.10)
    assert comparison.budgeted.arcs  # the phases are those of the exact-switch solution


def test_the_budgeted_optimum_obeys_the_sign_rule_with_its_threshold(comparison):
    cert = comparison.budgeted.certificate
    assert cert.threshold > 0  # the budget is active: coasting where |sigma| < mu
    assert cert.agreement >= 0.99


def test_optimum_beats_the_heuristic_on_identical_terms(comparison):
    table = comparison.table.set_index("forcing")
    budget = table.loc["heuristic", "stroke_m"]
    assert table.loc["heuristic_grid", "stroke_m"] <= budget + 1e-9
    assert table.loc["ocp_stroke_budget", "stroke_m"] <= budget + CONSTRAINT_TOLERANCE
    for forcing in ("heuristic_grid", "ocp_stroke_budget", "ocp_free", "uniform"):
        assert table.loc[forcing, "descent_m"] == pytest.approx(
            table.loc["heuristic", "descent_m"], abs=1e-6)
    assert table.loc["ocp_stroke_budget", "gain"] >= table.loc["heuristic_grid", "gain"]
    assert table.loc["ocp_free", "gain"] >= table.loc["ocp_stroke_budget", "gain"]
    # the paper's claim, on these terms: timed impulses beat uniform lengthening
    assert table.loc["heuristic", "gain"] > table.loc["uniform", "gain"]


@pytest.fixture(scope="module")
def short_optima():
    return {scheme: solve(SHORT, Collocation(scheme, 3, 120)) for scheme in ("radau",
                                                                              "legendre")}


def test_radau_and_legendre_agree_to_1e_5(short_optima):
    radau, legendre = short_optima["radau"], short_optima["legendre"]
    assert radau.success and legendre.success
    assert legendre.resimulated_gain == pytest.approx(radau.resimulated_gain, rel=1e-5)


def test_the_switching_times_take_the_mesh_out_of_the_answer(short_optima):
    """From N = 120 and 240 the mesh optima differ; where they share a structure, the
    exact-switch optima agree to 1e-5."""
    coarse = short_optima["radau"]
    fine = solve(SHORT, Collocation("radau", 3, 240))
    assert fine.gain_mesh != pytest.approx(coarse.gain_mesh, rel=1e-4)
    if [a.u for a in fine.arcs] == [a.u for a in coarse.arcs]:
        assert fine.resimulated_gain == pytest.approx(coarse.resimulated_gain, rel=1e-5)
    else:  # another local optimum: at least as good, never worse
        assert fine.resimulated_gain >= coarse.resimulated_gain * (1 - 1e-5)


def test_the_same_configuration_gives_the_same_bytes(short_optima, tmp_path):
    again = solve(SHORT, Collocation("radau", 3, 120))
    for name, result in (("a", short_optima["radau"]), ("b", again)):
        write_csv(tmp_path / f"{name}.csv", result.solution_frame())
    assert (tmp_path / "a.csv").read_bytes() == (tmp_path / "b.csv").read_bytes()


def test_a_rigid_rod_may_go_over_the_top_and_is_flagged():
    """Without the cable (min_tension = -inf) and the no-full-turn bound (max_angle = inf),
    a short, fast pendulum pumped long enough goes round; the result says so."""
    rod = Problem(Pendulum(length=1.5, theta=1.0), Limits(min_tension=-math.inf,
                                                          max_angle=math.inf),
                  Horizon(duration=12.0))
    res = solve(rod, Collocation(intervals=120))
    assert res.verified, res.message
    assert res.verification.over_the_top and "over the top" in res.message
    assert res.verification.min_tension < 0  # a cable would have gone slack


def test_mesh_levels_halve_down_to_about_a_hundred_intervals():
    assert [m.intervals for m in mesh_levels(Collocation(intervals=400))] == [100, 200, 400]
    assert [m.intervals for m in mesh_levels(Collocation(intervals=300))] == [150, 300]
    assert [m.intervals for m in mesh_levels(Collocation(intervals=90))] == [90]


def test_an_odd_mesh_is_halved_rounding_up_and_carried_by_simulation():
    """401 intervals get the coarse levels 201 and 101; a start carried from 101 onto 201
    keeps the cable's travel between the fine nodes and is the trajectory that control
    makes (DOP853, an independent integrator, to the RK4 guess's accuracy)."""
    from models.reference import simulate_piecewise_constant
    from ocp.collocation import Transcription
    from ocp.declaration import declare
    from ocp.guess import grid_average, simulated_guess
    from ocp.solve import _carried

    assert [m.intervals for m in mesh_levels(Collocation(intervals=401))] == [101, 201, 401]
    problem = Problem(horizon=Horizon(duration=20.0))
    coarse, fine = (Transcription(declare(problem), Collocation(intervals=n)) for n in (101, 201))
    t_coarse = np.linspace(0.0, 20.0, 102)
    u_coarse = 0.3 * np.sign(np.sin(2 * np.pi * t_coarse[:-1] / 3.2))
    w = _carried(simulated_guess(coarse, u_coarse), coarse, fine)
    values = fine.unpack(w)
    assert values["u"] == pytest.approx(grid_average(t_coarse, u_coarse, values["t"]))
    replay = simulate_piecewise_constant(values["t"], values["u"],
                                         problem.pendulum.initial_state, rtol=1e-10)
    end = np.array([replay.theta[-1], replay.omega[-1], replay.r[-1]])
    assert values["x"][:, -1] == pytest.approx(end, abs=1e-4)


def test_coarse_mesh_keeps_ten_intervals_per_swing():
    """60 s is 9.5 small-angle periods of a 10-m pendulum: 100 intervals suffice; 40
    periods need at least 400."""
    problem = Problem()
    assert [m.intervals for m in mesh_levels(Collocation(intervals=400), problem)] \
        == [100, 200, 400]
    period = 2 * math.pi * math.sqrt(10.0 / 9.81)
    long = replace(problem, horizon=Horizon(duration=40 * period))
    assert [m.intervals for m in mesh_levels(Collocation(intervals=1600), long)] == [400, 800,
                                                                                     1600]


def test_failed_solve_is_a_result_not_a_crash():
    with pytest.warns(RuntimeWarning, match="not successful"):
        result = solve(SHORT, Collocation(intervals=40), ipopt_options={"max_iter": 2})
    assert not result.success
    assert result.status == "Maximum_Iterations_Exceeded"
    assert math.isfinite(result.resimulated_gain)
