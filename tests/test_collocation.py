"""The transcription: collocation coefficients, measured convergence order against the
scheme's theory, exact prolongation, and NLP objective against an independent integrator."""

import casadi as ca
import numpy as np
import pytest

from models.dynamics import angular_energy
from models.reference import simulate_piecewise_constant, simulate_reference
from ocp.collocation import Layout, Transcription, collocation_coefficients, interval_function
from ocp.guess import prolong, simulated_guess
from ocp.problem import Collocation, Horizon, Limits, Pendulum, Problem


@pytest.mark.parametrize("scheme", ["radau", "legendre"])
@pytest.mark.parametrize("degree", [1, 2, 3, 5])
def test_coefficients_differentiate_polynomials_exactly(scheme, degree):
    tau, C, D = collocation_coefficients(degree, scheme)
    for power in range(degree + 1):
        values = tau**power
        slopes = power * tau[1:] ** max(power - 1, 0) if power else 0 * tau[1:]
        assert np.allclose(values @ C, slopes, atol=1e-10)
        assert np.isclose(values @ D, 1.0)


def _collocation_end_state(problem, method, u):
    """March the collocation equations interval by interval (an implicit Runge-Kutta
    method: Radau IIA or Gauss-Legendre) with a Newton root finder."""
    h = problem.horizon.duration / method.intervals
    step = interval_function(problem, method, h)
    xc = ca.SX.sym("xc", 3 * method.degree)
    x0 = ca.SX.sym("x0", 3)
    residual = step(x0=x0, xc=xc, u=u)["residual"]
    newton = ca.rootfinder("newton", "newton", ca.Function("res", [xc, x0], [residual]),
                           {"abstol": 1e-14})
    x = np.array(problem.pendulum.initial_state)
    for _ in range(method.intervals):
        guess = np.tile(x, method.degree)
        points = newton(guess, x)
        x = np.asarray(step(x0=x, xc=points, u=u)["x_end"]).ravel()
    return x


@pytest.mark.parametrize("scheme, order", [("radau", 3), ("legendre", 4)])
def test_measured_order_matches_theory(scheme, order):
    """Degree 2: Radau IIA has order 2d - 1 = 3, Gauss-Legendre 2d = 4 at the mesh points."""
    problem = Problem(Pendulum(theta=1.0), Limits(), Horizon(duration=4.0))
    u = 0.1
    exact = simulate_reference(problem.pendulum.initial_state, (0, 4.0), u, rtol=1e-13,
                               atol=1e-13)
    x_exact = np.array([exact.theta[-1], exact.omega[-1], exact.r[-1]])
    errors = [np.linalg.norm(_collocation_end_state(problem, Collocation(scheme, 2, n), u)
                             - x_exact) for n in (10, 20, 40)]
    measured = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all(np.abs(measured - order) < 0.3), measured


@pytest.mark.parametrize("shared_end", [False, True])
def test_layout_pack_unpack_round_trip(shared_end):
    rng = np.random.default_rng(0)
    lay = Layout(intervals=7, degree=3, controls=2, shared_end=shared_end)
    x, xc, u = rng.normal(size=(3, 8)), rng.normal(size=(3, 3, 7)), rng.normal(size=(2, 7))
    if shared_end:  # the end state is the last collocation state
        x[:, 1:] = xc[:, -1, :]
    w = lay.pack(x, xc, u)
    values = lay.unpack(w)
    assert w.size == lay.size
    assert np.array_equal(values["x"], x) and np.array_equal(values["xc"], xc)
    assert np.array_equal(values["u"], u[0] - u[1])
    assert w[lay.final_length_index] == x[2, -1]


def test_prolongation_keeps_the_control_and_the_objective():
    problem = Problem(horizon=Horizon(duration=10.0))
    coarse = Transcription(problem, Collocation(intervals=20))
    u = 0.2 * np.cos(np.linspace(0, 6, 20))
    w = simulated_guess(coarse, u)
    fine_method = Collocation(intervals=40)
    w_fine = prolong(w, coarse.method, fine_method, 1)
    fine = Transcription(problem, fine_method)
    assert np.array_equal(fine.layout.unpack(w_fine)["u"], np.repeat(u, 2))
    assert fine.gain(w_fine) == pytest.approx(coarse.gain(w), rel=1e-12)


def test_nlp_gain_equals_independent_resimulation_of_its_control():
    """At a solution the NLP's energy ratio is what DOP853 finds for the same control."""
    problem = Problem(horizon=Horizon(duration=10.0))
    tr = Transcription(problem, Collocation(intervals=100))
    run = tr.solve(simulated_guess(tr, np.zeros(100)))
    u = tr.layout.unpack(run["w"])["u"]
    check = simulate_piecewise_constant(tr.mesh, u, problem.pendulum.initial_state, rtol=1e-12)
    resimulated = angular_energy(check.theta[-1], check.omega[-1], check.r[-1]) / \
        problem.pendulum.initial_energy
    assert run["success"] and run["gain"] > 1.5  # it pumped
    assert run["gain"] == pytest.approx(resimulated, rel=1e-4)
