"""The exported control is the control: solution_arcs.csv, read back and re-simulated by
an integrator of this test's own (scipy's Radau on its own right-hand side, not the
project's DOP853 path), reproduces the reported gain to 1e-7 and every constraint to 1e-6,
on a bang-bang optimum and on one with an interior arc (a stroke budget)."""

import math

import numpy as np
import pandas as pd
import pytest
from scipy.integrate import solve_ivp

from ocp.problem import Collocation, Horizon, Limits, Pendulum, Problem
from study.io import write_csv

pytestmark = pytest.mark.slow  # two solves of a few seconds each

PROBLEMS = {
    "bang-bang": Problem(Pendulum(theta=0.2), Limits(), Horizon(10.0)),
    "interior arc": Problem(Pendulum(theta=0.2), Limits(stroke=1.5), Horizon(10.0)),
}


def _replay(problem: Problem, arcs: pd.DataFrame):
    """Integrate the arcs one by one (Radau, tight tolerances); samples of each arc."""
    g = problem.pendulum.g

    def rhs(t, y, u):
        theta, omega, r = y
        return [omega, (-2 * u * omega - g * math.sin(theta)) / r, u]

    starts = arcs["start"].to_numpy()
    ends = np.append(starts[1:], starts[-1] + arcs["duration"].to_numpy()[-1])
    y, samples = np.array(problem.pendulum.initial_state, dtype=float), []
    for t0, t1, u in zip(starts, ends, arcs["u"].to_numpy(), strict=True):
        if t1 <= t0:
            continue
        sol = solve_ivp(rhs, (t0, t1), y, method="Radau", args=(u,), rtol=1e-12,
                        atol=1e-14, t_eval=np.linspace(t0, t1, 50))
        assert sol.success, sol.message
        y = sol.y[:, -1]
        samples.append((sol.y, u))
    return y, samples, ends[-1]


@pytest.mark.parametrize("kind", list(PROBLEMS))
def test_solution_arcs_replay_to_the_reported_gain_and_constraints(tmp_path, kind):
    from ocp.solve import solve

    problem = PROBLEMS[kind]
    result = solve(problem, Collocation(intervals=40))
    assert result.success, result.message
    lim, g = problem.limits, problem.pendulum.g
    low, high = -lim.pull_speed, lim.let_speed
    if kind == "interior arc":  # the case the file used to get wrong: a u inside the bounds
        inside = [a for a in result.arcs if low + 1e-6 < a.u < high - 1e-6 and a.u != 0]
        assert inside, result.arcs
    write_csv(tmp_path / "solution_arcs.csv", result.arcs_frame())
    arcs = pd.read_csv(tmp_path / "solution_arcs.csv")
    assert list(arcs.columns[:3]) == ["start", "duration", "u"]
    (theta, omega, r), samples, end = _replay(problem, arcs)
    energy = 2 * g * r * math.sin(theta / 2) ** 2 + 0.5 * r**2 * omega**2
    assert energy / problem.pendulum.initial_energy == pytest.approx(result.gain, rel=1e-7)
    assert end == pytest.approx(problem.horizon.duration, abs=1e-9)
    u = arcs["u"].to_numpy()
    assert np.all(u >= low - 1e-6) and np.all(u <= high + 1e-6)
    assert float(np.sum(np.abs(u) * arcs["duration"].to_numpy())) <= lim.stroke + 1e-6
    r0, T = problem.pendulum.length, problem.horizon.duration
    assert lim.min_descent_rate - 1e-6 <= (r - r0) / T <= lim.max_descent_rate + 1e-6
    for y, _ in samples:
        th, om, rr = y
        assert np.all(rr >= lim.min_length - 1e-6) and np.all(rr <= lim.max_length + 1e-6)
        assert np.all(g * np.cos(th) + rr * om**2 >= lim.min_tension - 1e-6)
        assert np.all(np.abs(th) <= lim.max_angle + 1e-6)
