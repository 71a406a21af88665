"""The transcription: collocation coefficients, measured convergence order against the
scheme's theory, exact prolongation, and NLP objective against an independent integrator."""

import casadi as ca
import numpy as np
import pytest

from models.dynamics import angular_energy
from models.reference import simulate_piecewise_constant, simulate_reference
from ocp.collocation import Grid, Layout, Transcription, collocation_coefficients, interval_function
from ocp.declaration import declare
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
    step = interval_function(problem.pendulum.g, method)
    xc = ca.SX.sym("xc", 3 * method.degree)
    x0 = ca.SX.sym("x0", 3)
    residual = step(x0=x0, xc=xc, u=u, h=h)["residual"]
    newton = ca.rootfinder("newton", "newton", ca.Function("res", [xc, x0], [residual]),
                           {"abstol": 1e-14})
    x = np.array(problem.pendulum.initial_state)
    for _ in range(method.intervals):
        guess = np.tile(x, method.degree)
        points = newton(guess, x)
        x = np.asarray(step(x0=x, xc=points, u=u, h=h)["x_end"]).ravel()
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


@pytest.mark.parametrize("shared_end, timed", [(False, False), (True, False), (False, True)])
def test_layout_pack_unpack_round_trip(shared_end, timed):
    rng = np.random.default_rng(0)
    lay = Layout(intervals=7, degree=3, controls=2, shared_end=shared_end, timed=timed)
    x, xc, u = rng.normal(size=(3, 8)), rng.normal(size=(3, 3, 7)), rng.normal(size=(2, 7))
    h = rng.uniform(0.1, 1.0, 7)
    if shared_end:  # the end state is the last collocation state
        x[:, 1:] = xc[:, -1, :]
    w = lay.pack(x, xc, u, h if timed else None)
    values = lay.unpack(w)
    assert w.size == lay.size
    assert np.array_equal(values["x"], x) and np.array_equal(values["xc"], xc)
    assert np.array_equal(values["u_split"], u)
    assert w[lay.final_index("r")] == x[2, -1]
    if timed:
        assert np.allclose(values["h"], h) and np.allclose(values["t"][1:], np.cumsum(h))


def test_prolongation_keeps_the_control_and_the_objective():
    dec = declare(Problem(horizon=Horizon(duration=10.0)))
    coarse = Transcription(dec, Collocation(intervals=20))
    u = 0.2 * np.cos(np.linspace(0, 6, 20))
    w = simulated_guess(coarse, u)
    fine = Transcription(dec, Collocation(intervals=40))
    w_fine = prolong(w, coarse, fine)
    assert np.allclose(fine.unpack(w_fine)["u"], np.repeat(u, 2), atol=1e-15)
    assert fine.gain(w_fine) == pytest.approx(coarse.gain(w), rel=1e-12)


def test_nlp_gain_equals_independent_resimulation_of_its_control():
    """At a solution the NLP's energy ratio is what DOP853 finds for the same control."""
    problem = Problem(horizon=Horizon(duration=10.0))
    tr = Transcription(declare(problem), Collocation(intervals=100))
    run = tr.solve(simulated_guess(tr, np.zeros(100)))
    values = tr.unpack(run.w)
    check = simulate_piecewise_constant(values["t"], values["u"],
                                        problem.pendulum.initial_state, rtol=1e-12)
    resimulated = angular_energy(check.theta[-1], check.omega[-1], check.r[-1]) / \
        problem.pendulum.initial_energy
    assert run.success and run.gain > 1.5  # it pumped
    assert run.gain == pytest.approx(resimulated, rel=1e-4)


@pytest.mark.parametrize("scheme", ["radau", "legendre"])
def test_each_declared_constraint_is_rows_with_its_own_bounds(scheme):
    """The tension (a general path constraint) is one row per collocation point (and per
    end state for Legendre) with the declared bound; theta and r are variable bounds."""
    problem = Problem(Pendulum(theta=0.5), Limits(min_tension=0.5, max_angle=1.2),
                      Horizon(duration=4.0))
    tr = Transcription(declare(problem), Collocation(scheme, 3, 10))
    rows = tr.rows["tension"]
    points = 3 * 10 + (10 if scheme == "legendre" else 0)
    assert rows.stop - rows.start == points
    assert np.all(tr.bounds["lbg"][rows] == 0.5) and np.all(np.isinf(tr.bounds["ubg"][rows]))
    theta = tr.layout.state_index("theta")
    assert np.all(tr.bounds["lbx"][theta] == -1.2) and np.all(tr.bounds["ubx"][theta] == 1.2)
    assert "angle" not in tr.rows and "length" not in tr.rows


def test_tension_rows_evaluate_the_cable_tension():
    """The NLP's tension rows at a simulated guess are g cos(theta) + r omega^2 there."""
    problem = Problem(horizon=Horizon(duration=4.0))
    tr = Transcription(declare(problem), Collocation(intervals=8))
    w = simulated_guess(tr, np.full(8, 0.1))
    g_fun = tr.solver.get_function("nlp_g")
    rows = np.asarray(g_fun(w, [])).ravel()[tr.rows["tension"]]
    xc = tr.unpack(w)["xc"]  # (3, d, N)
    expected = 9.81 * np.cos(xc[0]) + xc[2] * xc[1] ** 2
    assert np.allclose(rows, expected.T.ravel(), rtol=1e-12)


def test_free_durations_are_solved_and_resimulate():
    """Two arcs at the speed bounds with free durations summing to T: the NLP finds the
    switch, and DOP853 through the returned switch reproduces its gain."""
    problem = Problem(Pendulum(length=3.0), Limits(min_tension=-np.inf, max_angle=np.inf),
                      Horizon(duration=4.0))
    grid = Grid((20, 20), (2.0, 2.0), (-0.4, 0.8), free_durations=True)
    tr = Transcription(declare(problem), Collocation("radau", 5, 8), grid,
                       {"mumps_scaling": 0}, store_end_states=True)
    run = tr.solve(simulated_guess(tr, grid.fixed_speeds, durations=np.array(grid.durations)))
    values = tr.unpack(run.w)
    assert run.success and values["durations"].sum() == pytest.approx(4.0, rel=1e-12)
    assert values["durations"][0] != pytest.approx(2.0, abs=1e-3)  # it moved the switch
    check = simulate_piecewise_constant(values["t"], values["u"],
                                        problem.pendulum.initial_state, rtol=1e-12)
    resimulated = angular_energy(check.theta[-1], check.omega[-1], check.r[-1]) / \
        problem.pendulum.initial_energy
    assert run.gain == pytest.approx(resimulated, rel=1e-8)
