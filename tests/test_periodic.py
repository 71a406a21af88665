"""The per-swing periodic OCP: verified by re-simulation, never worse than the heuristic on
its own terms, physically placed arcs, and the small-descent linear-programme limit."""

import math

import numpy as np
import pytest

from models.checks import InputError
from models.poe import PAPER_IMPULSE_FRACTION
from models.slowflow import heuristic_swing_control, swing_gain
from ocp.periodic import (
    PeriodicProblem,
    heuristic_control,
    periodic_table,
    solve_periodic,
    swing_transcription,
)
from ocp.problem import Collocation

DESCENT = 1e-4
F = PAPER_IMPULSE_FRACTION


@pytest.fixture(scope="module")
def solved():
    """Optimal swings at three amplitudes, on the heuristic's terms."""
    return {a: solve_periodic(PeriodicProblem.heuristic_terms(a, DESCENT, F))
            for a in (0.05, 1.0, 1.5)}


@pytest.mark.parametrize("amplitude", [0.05, 1.0, 1.5])
def test_resimulated_gain_matches_the_nlp(solved, amplitude):
    res = solved[amplitude]
    assert res.success, res.message
    assert res.gain_error <= 1e-4
    # the gain is 1 + O(descent): check the increment too, far more demanding
    assert abs(res.gain - res.resimulated_gain) <= 1e-4 * (res.resimulated_gain - 1.0)


@pytest.mark.parametrize("scheme", ["radau", "legendre"])
def test_both_schemes_verify_and_agree(scheme):
    problem = PeriodicProblem.heuristic_terms(0.5, DESCENT, F)
    res = solve_periodic(problem, Collocation(scheme=scheme, degree=3, intervals=160))
    assert res.success, res.message
    reference = solve_periodic(problem)  # radau, the default
    assert res.resimulated_gain - 1 == pytest.approx(reference.resimulated_gain - 1, rel=2e-3)


@pytest.mark.parametrize("amplitude", [0.05, 1.0, 1.5])
def test_optimum_beats_the_heuristic_at_equal_descent(solved, amplitude):
    res = solved[amplitude]
    heuristic = swing_gain(*heuristic_swing_control(amplitude, DESCENT, impulse_fraction=F),
                           amplitude)
    assert res.problem.descent == DESCENT and res.r[-1] - 1 == pytest.approx(DESCENT,
                                                                            rel=1e-9)
    assert res.stroke_used <= res.problem.stroke * (1 + 1e-8)
    assert res.resimulated_gain > heuristic > 1.0


def test_heuristic_is_a_feasible_point_of_the_nlp():
    problem = PeriodicProblem.heuristic_terms(1.0, DESCENT, F)
    tr = swing_transcription(problem)
    mesh = tr.grid.nodes()
    u = heuristic_control(problem, mesh, impulse_fraction=F)
    h = np.diff(mesh)
    assert np.sum(h * u) == pytest.approx(DESCENT, rel=1e-9)
    assert np.sum(h * np.abs(u)) <= problem.stroke * (1 + 1e-9)
    assert u.min() >= -problem.pull_speed * (1 + 1e-12)
    assert u.max() <= problem.let_speed * (1 + 1e-12)


@pytest.mark.parametrize("amplitude", [0.05, 1.0, 1.5])
def test_pull_at_the_bottom_let_at_the_extremes(solved, amplitude):
    res = solved[amplitude]
    assert res.pull_phase < 0.1 and res.let_phase > 0.9
    # bang-off-bang at the bounds, centred, as wide as the budget allows (the heuristic's
    # impulse fraction: same travel at the same speed)
    assert res.pull_width == pytest.approx(F, rel=1e-3)
    assert res.let_width == pytest.approx(F, rel=1e-3)
    assert abs(res.pull_offset) < 0.02 and abs(res.let_offset) < 0.02


def test_small_descent_limit_is_the_linear_programme():
    """For small A and descent, dE/dt = -u (r w^2 - g (1 - cos th)) on the free swing gives,
    for centred arcs of half-width a = (pi/2) F (in swing phase) at speeds v and 2v,
    d ln(eps)/d ln(r) = 9 sin(2a) / (4a) - 3/2."""
    a = 0.5 * math.pi * F
    expected = 9 * math.sin(2 * a) / (4 * a) - 1.5
    res = solve_periodic(PeriodicProblem.heuristic_terms(0.02, 1e-5, F),
                         Collocation(intervals=320))
    exponent = math.log(res.resimulated_gain) / math.log1p(1e-5) - 1
    # measured: 2.9657 at 320 intervals and 2.9610 at 640 (expected 2.9706); the NLP at 320
    # intervals also lands on 2.9699 when E is formed as g r (1 - cos th), a rounding-level
    # change, so the mesh's own spread is some 3e-3 of the exponent
    assert exponent == pytest.approx(expected, rel=5e-3)


def test_table_solves_every_cell_and_reports_status():
    table = periodic_table([0.1, 1.0], [5e-5, 1e-4], F, Collocation(intervals=80))
    assert table.success and len(table.records()) == 4
    assert all(r["status"] == "Solve_Succeeded" for r in table.records())
    gains = table.gain_table().gain
    assert np.all(gains > 1) and np.all(np.diff(gains, axis=1) > 0)  # more descent, more gain
    assert table.arc_table().pull_width.shape == (2, 2)


@pytest.mark.parametrize("kwargs, match", [
    ({"amplitude": 0.0}, "amplitude must be positive"),
    ({"amplitude": 3.2}, r"amplitude must lie in \(0, pi\)"),
    ({"descent": -1e-4}, "descent must be non-negative"),
    ({"stroke": 1e-5}, "stroke=1e-05 is less than the descent"),
    ({"pull_speed": 1.0}, "pulled in to zero length"),
    ({"descent": 1.0}, "exceeds let_speed"),
])
def test_problem_refuses_bad_values(kwargs, match):
    values = {"amplitude": 1.0, "descent": 1e-4, "pull_speed": 1e-3, "let_speed": 2e-3,
              "stroke": 3e-4, **kwargs}
    with pytest.raises(InputError, match=match):
        PeriodicProblem(**values)

