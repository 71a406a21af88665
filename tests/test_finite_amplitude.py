"""Tongues at finite amplitude, and forcings placed against the swing's own frequency:
the exact period against an integration, the A -> 0 limit against Floquet, the backbone
against 2 omega(A)/omega0, the paper's run inside the tongue on the corrected axis."""

import numpy as np
import pandas as pd
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from models.charts import backbone_passed
from models.checks import InputError
from models.fastsim import simulate_constant_speed
from models.finite_amplitude import (
    backbone,
    edge_offset_from_floquet,
    finite_amplitude_chart,
    locked_growth,
    tongue_edges,
)
from models.heuristic import simulate_heuristic
from models.hill import hill_boundary, hill_is_stable, hill_multipliers
from models.spectrum import swing_frequency
from models.swing import half_swings, place_forcing_at_swing, swing_frequency_ratio


@pytest.mark.parametrize("amplitude", [0.2, 1.0, 2.5])
def test_exact_swing_frequency_matches_an_integrated_half_period(amplitude):
    def turn(t, y):
        return y[1]

    turn.terminal, turn.direction = True, 1.0  # from theta = A the swing turns at -A
    sol = solve_ivp(lambda t, y: [y[1], -np.sin(y[0])], (1e-9, 50.0), [amplitude, -1e-12],
                    events=turn, rtol=1e-12, atol=1e-13, method="DOP853")
    half_period = sol.t_events[0][0]
    assert float(swing_frequency_ratio(amplitude)) == pytest.approx(np.pi / half_period,
                                                                    rel=1e-8)


def test_half_swings_of_a_free_swing_give_its_amplitude_and_frequency():
    run = simulate_constant_speed([1.0, 0.0, 10.0], 120.0, 0.0, record_every=50)
    swings = half_swings(run.t, run.theta, run.r)
    np.testing.assert_allclose(swings.amplitude, 1.0, atol=2e-4)
    measured = swing_frequency(swings.t_bottom) / np.sqrt(9.81 / 10.0)
    assert measured == pytest.approx(float(swing_frequency_ratio(1.0)), rel=1e-5)


def test_papers_300s_run_sits_in_the_tongue_at_its_own_frequency():
    run = simulate_heuristic([1.0, 0.0, 10.0], 300.0, 0.05, 0.95, record_every=20)
    placed = place_forcing_at_swing(run.t, run.theta, run.r)
    # small-angle axis: far below the tongue, classed stable
    assert placed.omega_ratio < 1.8
    assert hill_is_stable(placed.omega_ratio, placed.epsilon)
    # against omega(A): at 2, inside the first tongue (half-width 1.5 eps)
    assert placed.omega_ratio_swing == pytest.approx(2.0, abs=1.5 * placed.epsilon)
    assert not hill_is_stable(placed.omega_ratio_swing, placed.epsilon)
    # the exact-period frequency agrees with the bottom crossings of the forced run
    assert placed.swing_ratio == pytest.approx(placed.measured_swing_ratio, rel=2e-3)
    assert 1.0 < placed.amplitude < 2.3


@pytest.mark.parametrize(("rho", "eps"), [(1.97, 0.05), (2.0, 0.1), (2.05, 0.1), (2.2, 0.3),
                                          (1.9, 0.02), (2.3, 0.1)])
def test_small_amplitude_growth_is_the_floquet_multiplier_squared(rho, eps):
    growth = float(locked_growth(0.005, rho, eps))
    multiplier = np.abs(hill_multipliers(rho, eps)[0])
    if hill_is_stable(rho, eps):
        assert np.isnan(growth)  # no relative phase locks outside the tongue
    else:
        assert growth == pytest.approx(multiplier**2, rel=1e-4)


def test_small_amplitude_tongue_is_within_one_grid_cell_of_floquet():
    # the default Omega/omega0 spacing (0.01); few epsilon rows keep the test short
    chart = finite_amplitude_chart([0.2], (1.2, 2.6), (0.0, 0.3), (141, 7))
    assert edge_offset_from_floquet(chart) <= 1
    assert (chart["growth"] > 1).sum() > 100


def _dop853_period(amplitude, rho, eps, phi):
    """theta'(T) and E(T)/E(0) over one period from a turning point, by DOP853."""
    def rhs(t, y):
        r = 1 + eps * np.cos(rho * t + phi)
        r_dot = -eps * rho * np.sin(rho * t + phi)
        return [y[1], -(2 * r_dot * y[1] + np.sin(y[0])) / r]

    y = solve_ivp(rhs, (0, 2 * np.pi / rho), [amplitude, 0.0], method="DOP853", rtol=1e-11,
                  atol=1e-12).y[:, -1]
    r0 = 1 + eps * np.cos(phi)
    return y[1], (0.5 * r0 * y[1] ** 2 + 1 - np.cos(y[0])) / (1 - np.cos(amplitude))


@pytest.mark.parametrize(("amplitude", "rho", "eps"), [(1.0, 1.85, 0.1), (1.5, 1.3, 0.25)])
def test_locked_growth_matches_a_dop853_root_find_over_the_phase(amplitude, rho, eps):
    phases = np.linspace(0, 2 * np.pi, 73)
    turn = np.array([_dop853_period(amplitude, rho, eps, p)[0] for p in phases])
    gains = []
    for i in np.flatnonzero(np.sign(turn[:-1]) * np.sign(turn[1:]) < 0):
        root = brentq(lambda p: _dop853_period(amplitude, rho, eps, p)[0], phases[i],
                      phases[i + 1], xtol=1e-12)
        gains.append(_dop853_period(amplitude, rho, eps, root)[1])
    assert max(gains) > 1.0
    assert float(locked_growth(amplitude, rho, eps)) == pytest.approx(max(gains), rel=1e-3)


@pytest.mark.parametrize("amplitude", [0.5, 1.5])
def test_backbone_is_two_omega_of_a_within_one_percent(amplitude):
    left, right = tongue_edges(amplitude, 0.02)
    assert 0.5 * (left + right) == pytest.approx(float(backbone(amplitude)), rel=0.01)


def test_large_swing_resonates_visibly_lower():
    left, right = tongue_edges(1.5, 0.02)
    small_angle_left = float(np.min([hill_boundary(1, s, 0.02) for s in "ab"]))
    assert right < small_angle_left - 0.2  # disjoint from the small-angle tongue
    assert 0.5 * (left + right) < 1.75


def test_growth_converges_in_phases_and_steps():
    rho = np.linspace(1.5, 2.1, 13)
    base = locked_growth(1.0, rho, 0.2)
    finer_phi = locked_growth(1.0, rho, 0.2, phases=48)
    finer_t = locked_growth(1.0, rho, 0.2, steps=64)
    assert np.array_equal(np.isnan(base), np.isnan(finer_phi))
    np.testing.assert_allclose(base, finer_phi, rtol=1e-4)
    np.testing.assert_allclose(base, finer_t, rtol=1e-6)


@pytest.mark.parametrize(("args", "match"), [
    ((0.0, 2.0, 0.1), "amplitude"),
    ((np.pi, 2.0, 0.1), "amplitude"),
    ((1.0, 0.0, 0.1), "omega_ratio"),
    ((1.0, 2.0, 1.0), "epsilon"),
    ((1.0, 2.0, np.nan), "epsilon"),
])
def test_bad_input_is_refused(args, match):
    with pytest.raises(InputError, match=match):
        locked_growth(*args)


def test_swing_frequency_ratio_refuses_amplitudes_beyond_the_top():
    with pytest.raises(InputError, match="amplitude"):
        swing_frequency_ratio(3.2)


@pytest.mark.parametrize(("errors", "passed"), [
    ([0.001, 0.005, np.nan], True),  # beyond BACKBONE_CHECK_MAX: not checked
    ([0.001, np.nan, np.nan], False),  # a tongue not found is a failure
    ([0.001, -0.02, 0.0], False),
])
def test_backbone_check_fails_on_a_missing_or_wrong_backbone(errors, passed):
    frame = pd.DataFrame({"amplitude": [0.5, 1.5, 2.8], "relative_error": errors})
    assert backbone_passed(frame) is passed
