"""The optimal forcing: the best optimum, verified by re-simulation, at least as good as
the heuristic on identical terms, with the optimum's phase under regression test."""

import importlib
import math
from dataclasses import replace

import numpy as np
import pytest

from ocp.compare import compare_forcings, grid_average
from ocp.problem import EXAMPLE_CONFIG, Collocation, Horizon, Limits, Pendulum, Problem, load_config
from ocp.solve import _ranked, mesh_levels, refine, solve
from ocp.verify import CONSTRAINT_TOLERANCE, GAIN_TOLERANCE

DESCENT_PROBLEM = Problem(Pendulum(theta=0.2, length=10.0),
                          Limits(pull_speed=0.4, let_speed=0.8, min_descent_rate=1.0 / 60),
                          Horizon(duration=60.0))
"""The issue's benchmark problem: T = 60 s, descent >= 1 m, 400 intervals, degree 3."""


@pytest.fixture(scope="module")
def descent_optimum():
    return solve(DESCENT_PROBLEM, Collocation("radau", 3, 400))


@pytest.fixture(scope="module")
def comparison():
    problem, _ = load_config(EXAMPLE_CONFIG)
    return compare_forcings(problem, Collocation("radau", 3, 400))


def test_reports_the_best_optimum_not_the_first(descent_optimum):
    """Plain single solves land between 14.7 and 17.5; the reported optimum must re-simulate
    to at least 17.4, and be the best of the runs it made on the final mesh."""
    assert descent_optimum.success, descent_optimum.message
    assert descent_optimum.resimulated_gain >= 17.4
    final_runs = [s.gain for s in descent_optimum.starts if s.intervals == 400]
    assert descent_optimum.gain == pytest.approx(max(final_runs))
    assert "best of" in descent_optimum.strategy


def test_descent_optimum_keeps_the_strength_of_the_search(descent_optimum):
    """Regression on the search: with the shorten-then-return starts the strategy reaches
    41.73 (BENCH.md, N = 400; 36.11 before them), swinging all the way (never over the
    top)."""
    assert descent_optimum.resimulated_gain >= 41.0
    assert not descent_optimum.verification.over_the_top
    assert descent_optimum.r.min() < 6.0  # the optimum shortens the cable, then returns


def test_swinging_runs_rank_before_those_that_go_over_the_top():
    runs = [("round", {"success": True, "swings": False, "gain": 150.0}),
            ("failed", {"success": False, "swings": True, "gain": 90.0}),
            ("small", {"success": True, "swings": True, "gain": 30.0}),
            ("large", {"success": True, "swings": True, "gain": 40.0})]
    assert [label for label, _ in _ranked(runs)] == ["large", "small", "round"]


def test_optimum_is_verified_by_resimulation(descent_optimum):
    assert descent_optimum.gain_error <= GAIN_TOLERANCE
    assert descent_optimum.verified


def test_constraints_hold_on_the_resimulated_trajectory(descent_optimum):
    traj = descent_optimum.verification.trajectory
    lim = DESCENT_PROBLEM.limits
    tol = CONSTRAINT_TOLERANCE
    assert np.all(descent_optimum.u >= -lim.pull_speed - tol)
    assert np.all(descent_optimum.u <= lim.let_speed + tol)
    assert np.all(traj.r >= lim.min_length - tol) and np.all(traj.r <= lim.max_length + tol)
    assert traj.r[-1] - traj.r[0] >= 1.0 - tol
    assert traj.t[-1] == pytest.approx(60.0)


def test_refinement_never_reports_less(descent_optimum):
    """The N-interval control is representable on 2N intervals: mesh continuation must not
    lose it."""
    finer = refine(descent_optimum)
    assert finer.success and finer.method.intervals == 800
    assert finer.resimulated_gain >= descent_optimum.resimulated_gain * (1 - GAIN_TOLERANCE)


def test_mesh_levels_halve_down_to_about_a_hundred_intervals():
    assert [m.intervals for m in mesh_levels(Collocation(intervals=400))] == [100, 200, 400]
    assert [m.intervals for m in mesh_levels(Collocation(intervals=800))] == [100, 200, 400,
                                                                              800]
    assert [m.intervals for m in mesh_levels(Collocation(intervals=300))] == [150, 300]
    assert [m.intervals for m in mesh_levels(Collocation(intervals=90))] == [90]


def test_coarse_mesh_keeps_ten_intervals_per_swing():
    """A 60 s horizon is 9.5 small-angle periods of a 10 m pendulum: 100 intervals suffice;
    253.7 s (40 periods) needs at least 400."""
    assert [m.intervals for m in mesh_levels(Collocation(intervals=400), DESCENT_PROBLEM)] \
        == [100, 200, 400]
    period = 2 * math.pi * math.sqrt(10.0 / 9.81)
    long = replace(DESCENT_PROBLEM, horizon=Horizon(duration=40 * period))
    assert [m.intervals for m in mesh_levels(Collocation(intervals=1600), long)] == [400, 800,
                                                                                     1600]


def test_radau_and_legendre_agree():
    problem = replace(DESCENT_PROBLEM, horizon=Horizon(duration=20.0))
    gains = [solve(problem, Collocation(scheme, 3, 200)).resimulated_gain
             for scheme in ("radau", "legendre")]
    assert gains[0] == pytest.approx(gains[1], rel=5e-3)


def test_budgeted_optimum_pulls_at_the_bottom_and_lets_out_at_the_extremes(comparison):
    """Regression on the optimum's phase with the heuristic's stroke as budget."""
    row = comparison.table.set_index("forcing").loc["ocp_stroke_budget"]
    assert row.success and row.verified
    assert row.pull_phase <= 0.15
    assert row.let_phase >= 0.85
    assert row.modulation_ratio == pytest.approx(2.0, rel=0.10)


def test_free_optimum_is_bang_bang_at_twice_the_swing_frequency(comparison):
    free = comparison.free
    lim = free.problem.limits
    at_bound = np.isclose(free.u, -lim.pull_speed, atol=1e-3) | \
        np.isclose(free.u, lim.let_speed, atol=1e-3)
    assert np.mean(at_bound) >= 0.85
    assert free.verification.modulation_ratio == pytest.approx(2.0, rel=0.10)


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


def test_grid_average_preserves_travel():
    t = np.linspace(0, 1, 1001)
    u = np.where((t > 0.2) & (t < 0.3), -0.4, 0.0)
    mesh = np.linspace(0, 1, 8)
    averaged = grid_average(t, u, mesh)
    assert np.sum(averaged * np.diff(mesh)) == pytest.approx(np.sum(u[:-1] * np.diff(t)))


def test_failed_solve_is_a_result_not_a_crash():
    with pytest.warns(RuntimeWarning, match="not successful"):
        result = solve(replace(DESCENT_PROBLEM, horizon=Horizon(10.0)),
                       Collocation(intervals=40), ipopt_options={"max_iter": 2})
    assert not result.success
    assert result.status == "Maximum_Iterations_Exceeded"
    assert math.isfinite(result.resimulated_gain)


def test_a_start_that_goes_over_the_top_on_a_finer_mesh_hands_over_to_the_next(monkeypatch):
    """The first run on the finer mesh is made to report 'over the top': the continuation
    must set it aside, continue the second-best start instead, and say so."""
    strategy = importlib.import_module("ocp.solve")  # the module; ocp.solve is the function

    class FirstFineRunGoesRound(strategy.Transcription):
        calls = 0

        def solve(self, w0):
            run = super().solve(w0)
            if self.method.intervals == 200:
                FirstFineRunGoesRound.calls += 1
                if FirstFineRunGoesRound.calls == 1:
                    run["swings"] = False
            return run

    monkeypatch.setattr(strategy, "Transcription", FirstFineRunGoesRound)
    problem = replace(DESCENT_PROBLEM, horizon=Horizon(duration=20.0))
    result = solve(problem, Collocation("radau", 3, 200))
    coarse = sorted((s for s in result.starts if s.intervals == 100), key=lambda s: -s.gain)
    fine = [s for s in result.starts if s.intervals == 200]
    assert [s.label for s in fine] == [coarse[0].label, coarse[1].label]
    assert result.success and "set aside: " + coarse[0].label in result.strategy
    assert result.gain == pytest.approx(fine[1].gain)
