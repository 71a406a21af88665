"""The loss-scheduled law (ocp.loss_schedule): a design's decay rate is the physics of its
swing, a rig senses the rate of its own losses, its taut guard keeps the cable taut (its
forecast checked by DOP853), and designs that are not the problem's rig are refused. The
designs here are the default optimum's arcs (results/solve) replayed on the nominal rig
with and without damping, so that no solve is needed."""

import dataclasses
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy.integrate import solve_ivp

from models.checks import InputError
from models.closed_loop import Rig, _forecast_turn, replay_arcs, simulate_closed_loop
from ocp.loss_schedule import lossy, policy_from_designs
from ocp.policy import POLICY_COLUMNS
from study.config import EXAMPLE_CONFIG, load_config
from study.schema import SOLUTION_ARCS

ARCS = Path(__file__).resolve().parents[1] / "results" / "solve" / SOLUTION_ARCS
DAMPING = 0.008


@pytest.fixture(scope="module")
def problem():
    return load_config(EXAMPLE_CONFIG)[0]


@pytest.fixture(scope="module")
def policy(problem):
    arcs = list(pd.read_csv(ARCS)[["start", "duration", "u"]].itertuples(index=False,
                                                                          name=None))
    return policy_from_designs(problem, [(problem, arcs), (lossy(problem, DAMPING, 0.0), arcs)],
                               length_margin=0.05)


def test_a_damped_designs_decay_rate_is_half_its_damping(policy):
    # the same 20-s pull-in, damped: the amplitude decays as exp(-b t / 2)
    rates = policy.quarters.groupby("design")["decay_rate"].first()
    assert rates[0] == 0.0
    assert rates[1] == pytest.approx(DAMPING / 2, rel=0.05)
    assert 15.0 < policy.decay_until < 21.0


def test_each_rig_senses_its_own_losses_and_the_nominal_rig_still_pumps(policy):
    rigs = [Rig(noise=1e-3), Rig(noise=1e-3, damping=DAMPING)]
    runs = simulate_closed_loop(rigs, policy.law, 60.0, seeds=[1, 2])
    assert runs[0].stats["decay_rate"] == pytest.approx(0.0, abs=5e-4)
    assert runs[1].stats["decay_rate"] == pytest.approx(DAMPING / 2, abs=5e-4)
    assert runs[0].gain >= 0.95 * policy.optimum_gain
    for run in runs:
        assert replay_arcs(run.arcs, run.rig)["gain"] == pytest.approx(run.gain, rel=1e-6)


def test_frame_names_every_designs_rows(policy):
    frame = policy.to_frame()
    assert tuple(frame.columns) == POLICY_COLUMNS
    assert set(frame["design"]) == {0, 1}
    assert (frame.loc[frame["design"] == 0, "ceiling_gain"] == 0).all()


def test_a_design_of_another_rig_is_refused(problem):
    other = dataclasses.replace(problem, pendulum=dataclasses.replace(problem.pendulum,
                                                                      theta=0.3))
    with pytest.raises(InputError, match=r"designs\[1\]"):
        policy_from_designs(problem, [(problem, [(0.0, 60.0, -0.1)]),
                                      (other, [(0.0, 60.0, -0.1)])])


def _least_tension(arcs, rig) -> float:
    """Least ``g cos theta + r omega^2`` of DOP853 on a realised command (m/s^2): the
    independent check of a taut cable."""
    x, g, least = np.array([rig.theta0, 0.0, rig.length]), rig.g, np.inf
    for start, duration, u0, acc in arcs[["start", "duration", "u", "a"]].itertuples(
            index=False):
        if duration <= 0:
            continue

        def rhs(t, y, start=start, u0=u0, acc=acc):
            u = u0 + acc * (t - start)
            return [y[1], (-2 * u * y[1] - g * np.sin(y[0])) / y[2], u]

        sol = solve_ivp(rhs, (start, start + duration), x, method="DOP853", rtol=1e-10,
                        atol=1e-12, dense_output=True)
        y = sol.sol(np.linspace(start, start + duration, 40))
        least, x = min(least, float(np.min(g * np.cos(y[0]) + y[2] * y[1] ** 2))), sol.y[:, -1]
    return least


@pytest.mark.parametrize("rig, seed", [
    (Rig(noise=1e-3, theta0=0.21), 1), (Rig(noise=1e-3, theta0=0.19), 2),
    (Rig(noise=1e-3, theta0=0.21, delay=0.02, max_acceleration=5.0), 1),
    (Rig(noise=1e-3, theta0=0.19, delay=0.015, max_acceleration=8.0), 4)])
def test_the_taut_guard_keeps_an_overpumped_swing_taut(policy, rig, seed):
    # theta(0) 5 % off either way, with an ideal or a slow, delayed winch (which the law is
    # not told): the law steers onto the optimum's 90-degree turns and, without its guard,
    # overshoots them
    unguarded = dataclasses.replace(policy.law, taut_guard=math.inf)
    loose = simulate_closed_loop([rig], unguarded, 60.0, seeds=[seed])[0]
    held = simulate_closed_loop([rig], policy.law, 60.0, seeds=[seed])[0]
    assert _least_tension(loose.arcs, rig) < 0.0
    assert _least_tension(held.arcs, rig) >= 0.0
    assert held.gain >= 0.9 * loose.gain


@pytest.mark.parametrize("theta, omega", [(0.9, 1.2), (0.3, -1.6)])
def test_the_guards_let_out_forecast_is_the_swings_next_turn(theta, omega):
    # rising (omega > 0) or falling through the bottom first: DOP853 with an event at the
    # turn is the reference
    r, g, pull, let, pulling = 4.0, 9.81, 0.4, 0.8, 0.05

    def rhs(t, y):
        u = -pull if t < pulling else let
        return [y[1], (-2 * u * y[1] - g * np.sin(y[0])) / y[2], u]

    def turn(t, y):
        return y[1] if t > pulling else 1.0
    turn.terminal, turn.direction = True, (-1 if omega > 0 else 1)
    sol = solve_ivp(rhs, (0, 5), [theta, omega, r], method="DOP853", rtol=1e-11, atol=1e-12,
                    events=turn, max_step=pulling)
    expected = abs(sol.y_events[0][0][0])
    assert _forecast_turn(theta, omega, r, g, pull, let, pulling, 5.0) == pytest.approx(
        expected, abs=2e-4)
