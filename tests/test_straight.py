"""The plans straight to the switching-time stage: when it is taken, and that it reaches the
optimum the mesh stage's path reaches from the same starts."""

import importlib
from dataclasses import replace
from types import SimpleNamespace

import pytest

from ocp import Collocation, Horizon, Limits, Pendulum, Problem
from ocp.problem import Objective
from ocp.result import Run, SolveWarning
from ocp.solve import (
    PLAN_LABEL,
    PROGRAMME,
    SWITCHING,
    TIE,
    _certified_straight,
    _goes_straight,
    _landscape_seen,
    _lost_to_mesh,
    _mesh_stage,
    _polish_wanted,
    _starts,
    _Straight,
    _straight_kept,
    _switching_stage,
    solve,
)
from ocp.verify import verify_control

solve_module = importlib.import_module("ocp.solve")  # the module (ocp.solve is the function)

SHORT = Problem(Pendulum(theta=0.2), Limits(), Horizon(10.0))


def test_only_the_largest_energy_without_a_budget_on_a_fine_mesh_goes_straight():
    fine, coarse = Collocation(intervals=1600), Collocation(intervals=400)
    assert _goes_straight(SHORT, fine)
    assert not _goes_straight(SHORT, coarse)
    assert _goes_straight(SHORT, coarse, above=100)
    assert not _goes_straight(replace(SHORT, limits=Limits(stroke=2.0)), fine)
    assert not _goes_straight(replace(SHORT, objective=Objective("min_energy")), fine)


@pytest.mark.parametrize("losses", [{"damping": 0.01}, {"drag": 0.02}])
def test_a_pendulum_the_programme_does_not_model_takes_the_mesh_path(losses):
    damped = replace(SHORT, pendulum=Pendulum(theta=0.2, **losses))
    assert not _goes_straight(damped, Collocation(intervals=1600))


def test_at_a_tie_the_mesh_paths_answer_is_reported():
    """The straight answer is kept over the mesh path's only when it is better by more than
    the tie tolerance, or when the mesh path's does not stand."""
    def answer(value, success=True):
        run = Run("x", "arcs", 10, value, "Solve_Succeeded", success, 10,
                  objective_value=value)
        return SimpleNamespace(run=run, verification=SimpleNamespace(max_violation=0.0))

    def straight(value):
        return _Straight("plan", None, answer(value))

    assert not _straight_kept(SHORT, straight(2.0), answer(2.0 * (1 + TIE / 2)))
    assert not _straight_kept(SHORT, straight(2.0 * (1 + TIE / 2)), answer(2.0))
    assert _straight_kept(SHORT, straight(2.0 * (1 + 2 * TIE)), answer(2.0))
    assert _straight_kept(SHORT, straight(1.0), answer(3.0, success=False))
    assert _straight_kept(SHORT, straight(1.0), None)
    assert not _straight_kept(SHORT, None, answer(1.0))


def _answer(value, violation=0.0, success=True):
    """A switching-time answer as the rules see it: its run and its re-simulation."""
    run = Run("x", "arcs", 10, value, "Solve_Succeeded", success, 10, objective_value=value)
    return SimpleNamespace(run=run, verification=SimpleNamespace(gain=value,
                                                                 max_violation=violation))


def test_switching_times_that_lose_to_their_mesh_solution_give_way_to_it():
    mesh = SimpleNamespace(gain=2.0, max_violation=0.0)
    assert _lost_to_mesh(SHORT, _answer(2.0 * (1 - 2e-3)), mesh)
    assert not _lost_to_mesh(SHORT, _answer(2.0 * (1 - 5e-4)), mesh)  # within the loss
    assert _lost_to_mesh(SHORT, _answer(2.5, violation=1e-3), mesh)  # breaks a bound
    broken_mesh = SimpleNamespace(gain=2.0, max_violation=1e-3)
    assert not _lost_to_mesh(SHORT, _answer(1.0), broken_mesh)
    assert not _lost_to_mesh(SHORT, _answer(1.0, success=False), mesh)
    assert not _lost_to_mesh(SHORT, None, mesh)
    stroke = replace(SHORT, objective=Objective("min_stroke", target=2.0))
    assert not _lost_to_mesh(stroke, _answer(1.0), mesh)  # not an energy: not compared


def test_a_mesh_solution_that_beats_its_switching_times_is_reported_uncertified(monkeypatch):
    """The switching times said to lose (the rule itself is tested above): the mesh solution
    is reported, re-simulated by scipy's DOP853, with no arcs and the reason it has no
    certificate (on 40 intervals its NLP gain is 6e-6 from its re-simulation: reported,
    not verified)."""
    monkeypatch.setattr(solve_module, "_lost_to_mesh", lambda *args: True)
    with pytest.warns(SolveWarning, match="lost to the mesh solution"):
        result = solve(SHORT, Collocation(intervals=40))
    assert result.arcs == () and result.certificate is None
    assert solve_module.LOST in result.strategy
    assert result.verification.integrator == "scipy"
    assert result.resimulated_gain == pytest.approx(result.gain_mesh, rel=1e-9)
    summary = result.summary()
    assert summary["certified"] is False
    assert summary["certified_reason"] == solve_module.LOST_NOTE


def test_a_plans_first_pass_is_polished_unless_a_coarse_answer_beats_it_by_the_margin():
    plan = _Straight("plan", None, _answer(2.0))
    assert _polish_wanted(SHORT, plan, [plan])  # nothing else stands
    assert _polish_wanted(SHORT, plan, [plan, _Straight("x", None, _answer(2.02))])
    assert not _polish_wanted(SHORT, plan, [plan, _Straight("x", None, _answer(2.1))])
    assert _polish_wanted(SHORT, plan, [plan, _Straight("x", None, _answer(3.0, 1e-3))])
    broken = _Straight("plan", None, _answer(2.0, violation=1e-3))
    assert _polish_wanted(SHORT, broken, [broken, _Straight("x", None, _answer(3.0))])


def test_no_straight_answer_is_not_certified():
    assert not _certified_straight(SHORT, None)


def test_a_multi_start_mostly_at_the_cap_has_not_seen_the_landscape():
    def run(status):
        return Run("x", "multi-start", 100, 2.0, status, status == "Solve_Succeeded", 150)

    capped, done = run("Maximum_Iterations_Exceeded"), run("Solve_Succeeded")
    assert not _landscape_seen({"a": capped, "b": capped, "c": done})
    assert _landscape_seen({"a": capped, "b": done})


@pytest.mark.slow
def test_the_straight_answer_is_the_mesh_paths_optimum(monkeypatch):
    """A 10-s problem on 40 intervals, sent straight: solve's straight answer against the
    mesh stage's path (the plan on the final mesh, then its switching times) from the same
    starts; both are re-simulated by DOP853 here, and the straight one must be
    certified."""
    monkeypatch.setattr(solve_module, "STRAIGHT_ABOVE", 0)
    method = Collocation(intervals=40)
    result = solve(SHORT, method)
    assert result.success and result.verified, result.message
    assert "straight" in result.strategy and result.decision is None
    assert result.certificate.certified
    starts, _, _ = _starts(SHORT, method, None, PROGRAMME)
    best, search, _ = _mesh_stage(SHORT, method, starts, {}, False)
    transcription = search.transcription(method)
    values = transcription.unpack(best.w)
    check = verify_control(SHORT, values["t"], values["u"])
    mesh_path = _switching_stage(SHORT, method, best, transcription, check, {},
                                 SWITCHING.for_mesh(method))
    again = verify_control(SHORT, mesh_path.t, mesh_path.u).gain
    assert result.resimulated_gain >= again * (1 - 1e-6)
    assert any(run.label == PLAN_LABEL and run.stage == "arcs" for run in result.starts)
    assert 1.0 < result.gain_mesh < result.resimulated_gain  # the play-out it started from
