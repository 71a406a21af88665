"""The ceiling guesses (ocp.guess.ceiling_guess): replayed by DOP853, the swing is pumped up
to the ceiling and stays near it, and past the ceiling the law only lets out."""

import numpy as np
import pytest

from models.dynamics import angular_energy
from models.reference import simulate_piecewise_constant
from ocp.guess import CEILINGS, ceiling_guess
from ocp.problem import Horizon, Limits, Pendulum, Problem

PROBLEM = Problem(Pendulum(length=3.0, theta=0.4), Limits(pull_speed=0.6, let_speed=0.6),
                  Horizon(40.0))
INTERVALS = 400


@pytest.mark.parametrize(("ceiling", "anywhere"), CEILINGS)
def test_the_swing_rides_its_ceiling_and_the_law_lets_out_only_above_it(ceiling, anywhere):
    u = ceiling_guess(PROBLEM, INTERVALS, ceiling, anywhere)
    lim = PROBLEM.limits
    assert set(np.unique(u)) <= {-lim.pull_speed, 0.0, lim.let_speed}
    t_grid = np.linspace(0.0, PROBLEM.horizon.duration, INTERVALS + 1)
    run = simulate_piecewise_constant(t_grid, u, PROBLEM.pendulum.initial_state,
                                      samples_per_interval=8)
    g = PROBLEM.pendulum.g
    assert abs(run.theta).max() < ceiling + 0.15  # pumped up to the ceiling, not far past
    assert abs(run.theta).max() > ceiling - 0.15  # and reached it
    energy = angular_energy(run.theta, run.omega, run.r, g)
    at_start = energy[::8][:-1]
    above = at_start >= g * run.r[::8][:-1] * (1 - np.cos(ceiling))
    assert above.any() and np.all(u[above] >= 0)  # never pulls in above the ceiling
