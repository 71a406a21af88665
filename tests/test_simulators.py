"""Both simulators (fast fixed-step RK4, adaptive DOP853 reference) against exact and
independent references: the Bessel solution, each other, the adiabatic invariant and
energy conservation."""

import numpy as np
import pytest

from models.checks import InputError
from models.dynamics import angular_energy
from models.exact import bessel_uniform_lengthening
from models.fastsim import (
    LAW_CONSTANT,
    LAW_IMPULSE,
    TURN,
    simulate_batch,
    simulate_constant_speed,
)
from models.heuristic import impulse_law_row
from models.reference import simulate_reference

DT = 1e-3


def _simulate(tool, x0, duration, speed, small_angle=False, every=10):
    if tool == "fast":
        return simulate_constant_speed(x0, duration, speed, small_angle=small_angle,
                                       record_every=every)
    samples = np.linspace(0.0, duration, int(round(duration / (DT * every))) + 1)
    return simulate_reference(x0, (0.0, duration), speed, small_angle=small_angle,
                              t_eval=samples)


@pytest.mark.parametrize("tool", ["fast", "reference"])
def test_small_angle_run_matches_bessel_solution(tool):
    trajectory = _simulate(tool, [0.01, 0.0, 10.0], 200.0, 0.1, small_angle=True)
    assert trajectory.success
    exact, _ = bessel_uniform_lengthening(trajectory.t, 0.01, 0.0, 10.0, 0.1)
    error = np.max(np.abs(trajectory.theta - exact)) / np.max(np.abs(exact))
    assert error < 1e-6


def test_fast_and_adaptive_agree_on_the_nonlinear_paper_run():
    fast = _simulate("fast", [1.0, 0.0, 10.0], 200.0, 0.1)
    adaptive = _simulate("reference", [1.0, 0.0, 10.0], 200.0, 0.1)
    np.testing.assert_allclose(fast.t, adaptive.t, atol=1e-12)
    assert np.max(np.abs(fast.theta - adaptive.theta)) < 1e-8
    assert np.max(np.abs(fast.omega - adaptive.omega)) < 1e-8
    # events: the reference also reports t = 0 (omega(0) = 0) as a turning point
    np.testing.assert_allclose(fast.t_bottom, adaptive.t_bottom, atol=1e-8)
    np.testing.assert_allclose(fast.t_turn, adaptive.t_turn[adaptive.t_turn > 1e-9],
                               atol=1e-8)


def test_adiabatic_law_for_slow_small_swings():
    # theta_amp ~ r^(-3/4) and horizontal amplitude ~ r^(1/4), r from 10 to 30 m
    batch = simulate_batch([0.05, 0.0, 10.0], 2000.0, LAW_CONSTANT, [0.01], record_every=0)
    turns = batch.event_table(0, TURN)
    amplitude, r = np.abs(turns[:, 1]), turns[:, 3]
    assert r[0] < 10.5 and r[-1] > 29.5 and turns.shape[0] > 400
    invariant = amplitude * r**0.75
    assert np.ptp(invariant) / np.mean(invariant) < 0.01
    horizontal = r * np.sin(amplitude) * r**-0.25
    assert np.ptp(horizontal) / np.mean(horizontal) < 0.01
    # the law is not trivially satisfied: the amplitude itself fell by (1/3)^(3/4)
    assert amplitude[-1] / amplitude[0] == pytest.approx(3 ** -0.75, rel=0.01)


@pytest.mark.parametrize("tool", ["fast", "reference"])
def test_angular_energy_conserved_at_constant_length(tool):
    trajectory = _simulate(tool, [1.0, 0.0, 10.0], 300.0, 0.0, every=100)
    energy = angular_energy(trajectory.theta, trajectory.omega, trajectory.r)
    assert np.max(np.abs(energy / energy[0] - 1)) < 1e-10


def test_batch_equals_single_runs_and_records_mean_speed():
    rows = np.array([impulse_law_row(a, b) for a, b in [(0.1, 0.9), (0.6, 0.2), (1.0, 0.0)]])
    states = [[1.0, 0.0, 10.0], [-0.5, 0.3, 7.0], [0.2, -1.0, 12.0]]
    batch = simulate_batch(states, 20.0, LAW_IMPULSE, rows, record_every=7)
    for i, (state, row) in enumerate(zip(states, rows, strict=True)):
        single = simulate_batch(state, 20.0, LAW_IMPULSE, row, record_every=7)
        np.testing.assert_array_equal(batch.theta[i], single.theta[0])
        np.testing.assert_array_equal(batch.final[i], single.final[0])
    # u[j] is the mean speed over [t_j, t_j+1): r advances by exactly u dt per sample gap
    predicted = batch.r[:, :-1] + batch.u[:, :-1] * np.diff(batch.t)
    np.testing.assert_allclose(predicted, batch.r[:, 1:], atol=1e-12)
    assert batch.t[-1] == pytest.approx(20.0) and np.all(np.diff(batch.t) > 0)


@pytest.mark.parametrize("x0, duration, match", [
    ([4.0, 0.0, 10.0], 1.0, r"theta\(0\) must lie in \(-pi, pi\]"),
    ([1.0, 0.0, -2.0], 1.0, r"r\(0\) must be positive, got -2.0"),
    ([1.0, 0.0, 0.0], 1.0, r"r\(0\) must be positive"),
    ([1.0, float("nan"), 10.0], 1.0, r"omega\(0\) must be a finite number"),
    ([1.0, 0.0, 10.0], 1.0005, "duration must be a positive multiple of dt"),
    ([1.0, 0.0, 10.0], -1.0, "duration must be positive"),
])
def test_fast_simulator_refuses_bad_input(x0, duration, match):
    with pytest.raises(InputError, match=match):
        simulate_constant_speed(x0, duration, 0.1)


def test_shortening_to_zero_length_is_refused():
    with pytest.raises(InputError, match="cable_speed=-1.0"):
        simulate_constant_speed([1.0, 0.0, 10.0], 20.0, -1.0)


def test_event_overflow_is_reported_not_hidden():
    batch = simulate_batch([1.0, 0.0, 10.0], 100.0, LAW_CONSTANT, [0.0], record_every=0,
                           event_capacity=5)
    trajectory = batch.trajectory(0)
    assert batch.n_events[0, TURN] > 5 and batch.event_table(0, TURN).shape == (5, 4)
    assert not trajectory.success and "event capacity 5 exceeded" in trajectory.message
    # counting goes on: one turning point per half period of the constant-length swing
    period = 2 * (batch.event_table(0, TURN)[2, 0] - batch.event_table(0, TURN)[1, 0])
    assert batch.n_events[0, TURN] == int(100.0 / (period / 2))


def test_an_interval_a_few_ulps_long_is_integrated_without_repeated_samples():
    """A collapsed arc of a switching-time solution (1e-14 s at t = 50 s) leaves the
    re-simulation as it is without it (solve_ivp refuses repeated output times)."""
    from models.reference import simulate_piecewise_constant

    x0 = (0.2, 0.0, 10.0)
    with_sliver = simulate_piecewise_constant(np.array([0.0, 50.0, 50.0 + 1e-14, 60.0]),
                                              np.array([0.1, -0.4, 0.1]), x0,
                                              samples_per_interval=4)
    without = simulate_piecewise_constant(np.array([0.0, 50.0, 60.0]), np.array([0.1, 0.1]),
                                          x0, samples_per_interval=4)
    assert np.all(np.diff(with_sliver.t) >= 0)
    assert with_sliver.theta[-1] == pytest.approx(without.theta[-1], abs=1e-9)
    assert with_sliver.r[-1] == pytest.approx(without.r[-1], abs=1e-12)
