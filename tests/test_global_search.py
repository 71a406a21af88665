"""The global stage: quarter-swing maps against exact references, and the dynamic
programme's plan against its own re-simulation and the simple laws it must beat."""

import math
from dataclasses import replace

import numpy as np
import pytest
from scipy.special import ellipk

from models.quarter_swing import quarter_swing, quarter_swing_table
from ocp.global_search import QuarterSwingProgramme, largest_turning_amplitude, plan_forcing
from ocp.problem import Horizon, Limits, Pendulum, Problem
from ocp.verify import verify_control

G = 9.81


@pytest.mark.parametrize("amplitude", [0.1, 1.0, 1.5])
def test_a_free_quarter_lasts_the_exact_quarter_period(amplitude):
    """No cable motion: the quarter from an extreme to the bottom lasts K(k) sqrt(r/g)
    (k = sin^2(A/2), complete elliptic integral) and keeps the amplitude."""
    r = 4.0
    theta, omega, length, duration, stroke = quarter_swing(
        amplitude, 0.0, r, True, 0.0, 0.0, 0.4, 0.8, 0.0, G, 1e-3, 1.0, 100.0, 1e9)
    exact = ellipk(math.sin(amplitude / 2) ** 2) * math.sqrt(r / G)
    assert duration == pytest.approx(exact, rel=1e-5)
    assert theta == pytest.approx(0.0, abs=1e-6) and stroke == 0.0 and length == r
    # the end state is interpolated linearly inside the last 1-ms step
    assert 0.5 * r**2 * omega**2 == pytest.approx(G * r * (1 - math.cos(amplitude)), rel=1e-5)


def test_letting_out_all_quarter_moves_the_cable_at_full_speed():
    theta, omega, length, duration, stroke = quarter_swing(
        0.5, 0.0, 4.0, True, 0.0, 1.0, 0.4, 0.8, 0.0, G, 1e-3, 1.0, 100.0, 1e9)
    assert length - 4.0 == pytest.approx(0.8 * duration, rel=1e-9)
    assert stroke == pytest.approx(0.8 * duration, rel=1e-9)


def test_pulling_in_at_the_bottom_and_out_at_the_extreme_pumps():
    """The paper's work argument: a swing gains amplitude when the cable is pulled in
    around the bottom and let out around the extremes, and loses it the other way."""
    table = quarter_swing_table(np.array([0.3]), np.array([5.0]), np.array([0.3, 0.0]),
                                np.array([0.3, 1.0]), 0.4, 0.8, 0.0, G, 1e-3, 1.0, 100.0)
    up = table[1, 0, 0]  # upswings: pull (phase < 0.3) then let (phase > 0.7), or let all
    assert up[0, 0] > 0.3 > up[1, 0]


def test_the_largest_turning_amplitude_follows_the_cable():
    assert largest_turning_amplitude(Problem()) == pytest.approx(math.pi / 2)
    rod = Problem(limits=Limits(min_tension=-math.inf, max_angle=math.inf))
    assert math.pi * 0.99 < largest_turning_amplitude(rod) < math.pi
    stiff = Problem(limits=Limits(min_tension=0.5 * G))
    assert largest_turning_amplitude(stiff) == pytest.approx(math.acos(0.5))


@pytest.fixture(scope="module")
def plan():
    problem = Problem(Pendulum(length=4.0, theta=0.2), Limits(min_descent_rate=0.05),
                      Horizon(duration=20.0))
    return problem, plan_forcing(problem, QuarterSwingProgramme(time_steps=100))


def test_the_plan_is_bang_bang_and_ends_within_the_length_bounds(plan):
    problem, p = plan
    assert set(np.round(np.unique(p.u), 12)) <= {-0.4, 0.8, 0.0}
    check = verify_control(problem, p.t, p.u)
    low, high = problem.final_length_bounds
    assert low - 0.2 <= check.trajectory.r[-1] <= high
    assert abs(p.stroke - check.stroke_used) < 1e-9


def test_the_plan_beats_steady_descent_and_predicts_its_own_gain(plan):
    problem, p = plan
    planned = verify_control(problem, p.t, p.u).gain
    steady = verify_control(problem, np.array([0.0, 20.0]), np.array([0.05])).gain
    assert planned > 3 * steady
    assert p.predicted_gain == pytest.approx(planned, rel=0.25)


def test_a_stroke_budget_is_priced_until_the_plan_fits():
    problem = Problem(Pendulum(length=4.0, theta=0.2), Limits(stroke=3.0),
                      Horizon(duration=20.0))
    p = plan_forcing(problem, QuarterSwingProgramme(time_steps=100))
    assert p.price > 0 and p.stroke <= 3.0


def test_the_programme_does_not_depend_on_what_it_planned_before():
    """The backward pass never takes a value from memory it has not written: a quarter
    shorter than a grid step reads the next node's value. Before, such a read took whatever
    the last plan of the same shapes left in memory (a 40-swing plan of 145 pieces became
    one of 69 after the default problem was planned in the same process)."""
    grids = QuarterSwingProgramme(time_steps=20)  # steps of 6 s: the quarters are shorter
    released = Problem(Pendulum(length=10.0, theta=0.2), horizon=Horizon(120.0))
    first = plan_forcing(released, grids)
    plan_forcing(replace(released, pendulum=Pendulum(length=10.0, theta=0.6)), grids)
    again = plan_forcing(released, grids)
    np.testing.assert_array_equal(first.u, again.u)
    assert first.predicted_gain == again.predicted_gain


def test_the_backward_pass_on_both_cores_gives_the_same_bits():
    """The programme's values from the pass that shares each time row among the cores
    equal the serial pass's, bit for bit (every cell is computed on its own)."""
    from ocp.global_search import _backward

    problem = Problem(Pendulum(length=3.0, theta=0.4), horizon=Horizon(15.0))
    grids = QuarterSwingProgramme(time_steps=40, amplitudes=12, lengths=10)
    captured = []

    def kept(*args):
        captured.append(args)
        return _backward(*args)

    import ocp.global_search as programme
    programme._backward, original = kept, programme._backward
    try:
        plan_forcing(problem, grids)
    finally:
        programme._backward = original
    arguments = captured[0][:-1]
    np.testing.assert_array_equal(_backward(*arguments, False), _backward(*arguments, True))
