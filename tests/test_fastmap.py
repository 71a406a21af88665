"""The aligned sixth-order map kernel: its order, and the same map as the 1-ms RK4 path
and as the adaptive DOP853 reference (same start grid)."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from models.checks import InputError
from models.dynamics import angular_energy, rhs_scalar
from models.fastmap import final_states, rk6_step
from models.fastsim import LAW_CONSTANT
from models.heuristic import energy_map, simulate_heuristic_reference

X0 = [1.0, 0.0, 10.0]
G = 9.81


def _rk6(x, speed, duration, steps):
    theta, omega, r = x
    for _ in range(steps):
        theta, omega, r = rk6_step(theta, omega, r, speed, duration / steps, G)
    return np.array([theta, omega, r])


def test_rk6_converges_at_sixth_order():
    speed, duration = 0.3, 8.0  # a lengthening swing: r(t) enters the stages
    exact = solve_ivp(lambda t, y: rhs_scalar(y, speed, G), (0, duration), X0,
                      method="DOP853", rtol=1e-13, atol=1e-14).y[:, -1]
    errors = [np.max(np.abs(_rk6(X0, speed, duration, n) - exact)) for n in (40, 80, 160)]
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all((orders > 5.6) & (orders < 6.6)), orders


@pytest.mark.slow
def test_constant_speed_run_matches_dop853():
    final, failed = final_states(np.tile(X0, (2, 1)), 60.0, LAW_CONSTANT,
                                 [[0.1, 0, 0, 0, 0], [-0.05, 0, 0, 0, 0]])
    assert not failed.any()
    for speed, state in zip((0.1, -0.05), final, strict=True):
        exact = solve_ivp(lambda t, y, s=speed: rhs_scalar(y, s, G), (0, 60.0), X0,
                          method="DOP853", rtol=1e-12, atol=1e-12).y[:, -1]
        np.testing.assert_allclose(state, exact, rtol=0, atol=1e-9)


@pytest.fixture(scope="module")
def maps():
    phases = np.array([0.0, 0.05, 0.3, 0.75, 0.95, 1.0])
    return (energy_map(phases, phases, X0, 60.0),
            energy_map(phases, phases, X0, 60.0, method="rk4"))


def test_aligned_map_equals_the_1ms_rk4_map(maps):
    aligned, rk4 = maps
    assert np.max(np.abs(aligned.energy_ratio / rk4.energy_ratio - 1)) < 1e-8


@pytest.mark.parametrize("pair", [(0.05, 0.95), (0.95, 0.05), (1.0, 0.0)])
def test_aligned_map_equals_dop853_with_the_same_start_grid(maps, pair):
    aligned, _ = maps
    cell = aligned[(aligned.p_pull == pair[0]) & (aligned.p_let == pair[1])]
    run = simulate_heuristic_reference(X0, 60.0, *pair, start_grid=1e-3,
                                       t_eval=np.array([60.0]))
    reference = angular_energy(run.theta[-1], run.omega[-1], run.r[-1]) / angular_energy(*X0)
    assert math.isclose(float(cell.energy_ratio.iloc[0]), reference, rel_tol=1e-8)


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"method": "euler"}, "method"),
    ({"max_step": 0.0105}, "max_step"),
    ({"max_step": -1.0}, "max_step"),
])
def test_energy_map_refuses_bad_method_or_step(kwargs, match):
    with pytest.raises(InputError, match=match):
        energy_map([0.0], [1.0], X0, 1.0, **kwargs)


def test_final_states_refuses_bad_states():
    with pytest.raises(InputError, match="r\\(0\\)"):
        final_states([1.0, 0.0, -1.0], 1.0, LAW_CONSTANT, [[0, 0, 0, 0, 0]])
