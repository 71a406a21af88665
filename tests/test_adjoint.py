"""The costates of a control held fixed, propagated along DOP853 (ocp/adjoint.py): the
swing's Jacobian against CasADi's, and the propagated switching function against DOP853
central differences of the gain in one interval's speed (an independent reference)."""

import casadi as ca
import numpy as np
import pytest

from models.dynamics import angular_energy, pendulum_rhs
from models.reference import simulate_piecewise_constant
from ocp.adjoint import propagated_costates, swing_jacobian, transition_matrices
from ocp.certificate import switching_function
from ocp.declaration import declare
from ocp.guess import phase_locked_guess
from ocp.problem import Horizon, Limits, Objective, Pendulum, Problem


@pytest.mark.parametrize("losses", [(0.0, 0.0), (0.02, 0.01)])
def test_swing_jacobian_is_casadi_s(losses):
    damping, drag = losses
    x, u = ca.SX.sym("x", 3), ca.SX.sym("u")
    jacobian = ca.Function("j", [x, u], [ca.jacobian(pendulum_rhs(9.81, damping=damping,
                                                                  drag=drag)(x, u), x)])
    for state, speed in (((0.3, -0.7, 4.0), 0.8), ((-1.1, 0.4, 1.5), -0.4)):
        assert swing_jacobian(np.array(state), speed, 9.81, damping, drag) == pytest.approx(
            np.asarray(jacobian(state, speed)), abs=1e-12)


def _gain(problem, t, u):
    pend = problem.pendulum
    traj = simulate_piecewise_constant(t, u, pend.initial_state, g=pend.g, rtol=1e-13,
                                       damping=pend.damping, drag=pend.drag)
    return angular_energy(traj.theta[-1], traj.omega[-1], traj.r[-1], pend.g) \
        / pend.initial_energy


@pytest.mark.parametrize("pendulum", [Pendulum(length=3.0, theta=0.2),
                                      Pendulum(length=3.0, theta=0.2, damping=0.02,
                                               drag=0.01)])
def test_propagated_switching_function_is_the_gain_s_derivative_in_the_speed(pendulum):
    """Along a phase-locked control (not an optimum, nothing active), lambda(T) = -dE/dx /
    E(0) at DOP853's own final state (least energy) propagated back gives sigma, whose
    interval mean times the interval's length is minus the derivative of E(T)/E(0) in that
    interval's speed."""
    problem = Problem(pendulum, Limits(max_length=20.0, min_descent_rate=-0.2),
                      Horizon(10.0), Objective("min_energy"))
    t = np.linspace(0.0, 10.0, 201)
    u = phase_locked_guess(problem, 200, 0.3)
    transitions, (theta, omega, r) = transition_matrices(declare(problem), t, u, rtol=1e-12)
    g, e0 = pendulum.g, pendulum.initial_energy
    terminal = -np.array([g * r * np.sin(theta), r**2 * omega,
                          2 * g * np.sin(theta / 2) ** 2 + r * omega**2]) / e0
    lam = propagated_costates(transitions, terminal)
    states = simulate_piecewise_constant(t, u, pendulum.initial_state, g=g, rtol=1e-13,
                                         damping=pendulum.damping, drag=pendulum.drag)
    sigma = switching_function(lam, states.omega, states.r)
    step = 1e-6
    for k in (15, 85, 155):
        up, down = u.copy(), u.copy()
        up[k] += step
        down[k] -= step
        slope = (_gain(problem, t, up) - _gain(problem, t, down)) / (2 * step)
        # the trapezoid of sigma's end values: ∫ sigma dt over the 0.05-s interval, to h^2
        assert -slope / (t[k + 1] - t[k]) == pytest.approx(0.5 * (sigma[k] + sigma[k + 1]),
                                                           rel=5e-3)
