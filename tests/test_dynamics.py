"""Equations of motion: the numba RHS against the CasADi Function, and the exact Bessel
solution against the differential equation it claims to solve."""

import numpy as np
import pytest

from models.checks import InputError
from models.dynamics import pendulum_rhs
from models.exact import bessel_coefficients, bessel_uniform_lengthening
from models.fastsim import rhs_numba


@pytest.mark.parametrize("small_angle", [False, True])
@pytest.mark.parametrize("g", [9.81, 1.62])
def test_numba_rhs_equals_casadi_rhs(small_angle, g):
    rng = np.random.default_rng(7)
    f = pendulum_rhs(g=g, small_angle=small_angle)
    for theta, omega, r, u in zip(rng.uniform(-np.pi, np.pi, 200), rng.uniform(-5, 5, 200),
                                  rng.uniform(0.1, 50, 200), rng.uniform(-1, 1, 200),
                                  strict=True):
        expected = np.array(f(x=[theta, omega, r], u=u)["xdot"]).ravel()
        got = np.array(rhs_numba(theta, omega, r, u, g, small_angle))
        np.testing.assert_allclose(got, expected, rtol=1e-14, atol=1e-14)


@pytest.mark.parametrize("theta0, omega0", [(0.01, 0.0), (0.0, 0.02), (-0.03, 0.01)])
def test_bessel_solution_matches_initial_state(theta0, omega0):
    theta, omega = bessel_uniform_lengthening([0.0], theta0, omega0, 10.0, 0.1)
    np.testing.assert_allclose([theta[0], omega[0]], [theta0, omega0], rtol=1e-12,
                               atol=1e-15)


def test_bessel_solution_satisfies_the_linearised_equation():
    # L theta'' + 2 v theta' + g theta = 0, with theta'' from a central difference of omega
    l0, v, g, h = 10.0, 0.1, 9.81, 1e-4
    t = np.linspace(1.0, 199.0, 401)
    theta, _ = bessel_uniform_lengthening(t, 0.01, 0.0, l0, v, g)
    _, omega_plus = bessel_uniform_lengthening(t + h, 0.01, 0.0, l0, v, g)
    _, omega_minus = bessel_uniform_lengthening(t - h, 0.01, 0.0, l0, v, g)
    _, omega = bessel_uniform_lengthening(t, 0.01, 0.0, l0, v, g)
    theta_dd = (omega_plus - omega_minus) / (2 * h)
    residual = (l0 + v * t) * theta_dd + 2 * v * omega + g * theta
    scale = g * np.max(np.abs(theta))
    assert np.max(np.abs(residual)) < 1e-7 * scale
    # and omega is the derivative of theta
    theta_plus, _ = bessel_uniform_lengthening(t + h, 0.01, 0.0, l0, v, g)
    theta_minus, _ = bessel_uniform_lengthening(t - h, 0.01, 0.0, l0, v, g)
    np.testing.assert_allclose((theta_plus - theta_minus) / (2 * h), omega,
                               atol=1e-9 * np.max(np.abs(omega)))


@pytest.mark.parametrize("kwargs, match", [
    ({"l0": -1.0}, "l0 must be positive"),
    ({"v": 0.0}, "v must be positive"),
    ({"theta0": float("nan")}, "theta0"),
])
def test_bessel_refuses_bad_input(kwargs, match):
    args = {"theta0": 0.01, "omega0": 0.0, "l0": 10.0, "v": 0.1, **kwargs}
    with pytest.raises(InputError, match=match):
        bessel_coefficients(**args)
