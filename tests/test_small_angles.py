"""Small initial swings are valid input: the angular energy and its inversion keep their
relative precision down to theta(0) = 1e-9 rad, and a solve at 1e-6 rad runs and verifies."""

import math

import numpy as np
import pytest

from models.dynamics import G, amplitude_from_energy, angular_energy
from models.fastsim import amplitude_numba, energy_numba
from ocp.problem import Collocation, Horizon, Limits, Pendulum, Problem
from ocp.verify import verify_control


def _series(theta: float, r: float, g: float = G) -> float:
    """g r (1 - cos theta) to O(theta^6): g r theta^2 / 2 (1 - theta^2 / 12)."""
    return g * r * theta**2 / 2 * (1 - theta**2 / 12)


@pytest.mark.parametrize("theta", [1e-3, 1e-6, 1e-9])
def test_energy_agrees_with_its_series(theta):
    """E(0) = 2 g r sin^2(theta/2) against the series (whose next term, theta^4/360, is below
    1e-12 relative at 1e-3 rad): g r (1 - cos theta) would miss by 1e-4 at 1e-6 rad."""
    for energy in (angular_energy(theta, 0.0, 10.0), energy_numba(theta, 0.0, 10.0, G),
                   Pendulum(theta=theta).initial_energy):
        assert energy == pytest.approx(_series(theta, 10.0), rel=1e-12, abs=0)


@pytest.mark.parametrize("theta", [1e-3, 1e-6, 1e-9])
def test_amplitude_inverts_the_energy(theta):
    energy = _series(theta, 10.0)
    assert float(amplitude_from_energy(energy, 10.0)) == pytest.approx(theta, rel=1e-12)
    assert amplitude_numba(energy, 10.0, G) == pytest.approx(theta, rel=1e-12)


def test_tiny_angle_is_accepted():
    assert Pendulum(theta=1e-9).initial_energy > 0
    assert Pendulum(theta=-1e-12, omega=0.0).initial_energy > 0


@pytest.fixture(scope="module")
def optimum_at_1e3():
    """The optimum of a 10-s problem at theta(0) = 1e-3 rad (a few seconds)."""
    from ocp.solve import solve

    problem = Problem(Pendulum(theta=1e-3), Limits(), Horizon(10.0))
    return solve(problem, Collocation(intervals=40))


def test_replayed_at_small_angles_the_gain_is_unchanged(optimum_at_1e3):
    """At small amplitude the swing is linear, so the same cable speed gives the same gain:
    1e-6 and 1e-9 rad to 1e-9, and 1e-3 rad within its O(theta^2) nonlinearity."""
    result = optimum_at_1e3
    assert result.success
    t = np.array([a.start for a in result.arcs] + [result.problem.horizon.duration])
    u = np.array([a.u for a in result.arcs])
    gains = {}
    for theta in (1e-6, 1e-9):
        problem = Problem(Pendulum(theta=theta), result.problem.limits, result.problem.horizon)
        gains[theta] = verify_control(problem, t, u).gain
    assert gains[1e-6] == pytest.approx(gains[1e-9], rel=1e-9, abs=0)
    assert gains[1e-6] == pytest.approx(result.gain, rel=1e-6)


def test_a_solve_at_1e6_runs_and_verifies():
    from ocp.solve import solve

    result = solve(Problem(Pendulum(theta=1e-6), Limits(), Horizon(10.0)),
                   Collocation(intervals=40))
    assert result.success and result.verified, result.message
    assert math.isfinite(result.gain) and result.gain > 1
