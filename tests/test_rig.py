"""The rig's losses (damping b, drag k) and a winch of finite acceleration in the models,
against references that share no code with them: the analytic under-damped oscillator, a
DOP853 integration of the equations written out here, and the energy balance."""

import math

import casadi as ca
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from models.checks import InputError
from models.dynamics import (
    angular_energy,
    pendulum_rhs,
    power_balance,
    rhs_scalar,
    winch_rhs,
)
from models.fastsim import LAW_CONSTANT, simulate_batch, simulate_constant_speed
from models.heuristic import simulate_heuristic, simulate_heuristic_reference
from models.reference import simulate_piecewise_constant, simulate_reference

G = 9.81
B, K = 0.03, 0.02  # damping 1/s, drag 1/m: strong enough to matter over seconds


def _independent(x0, t_end, speed, accel=0.0, b=B, k=K, samples=None):
    """theta'' = (-2 r' theta' - g sin theta)/r - b theta' - k r theta' |theta'|,
    r' = speed + accel t, integrated here by DOP853 with the length as a 4th state."""

    def rhs(t, y):
        theta, omega, r, u = y
        alpha = (-2.0 * u * omega - G * math.sin(theta)) / r - b * omega \
            - k * r * omega * abs(omega)
        return [omega, alpha, u, accel]

    y0 = [*x0, speed]
    return solve_ivp(rhs, (0.0, t_end), y0, method="DOP853", rtol=1e-13, atol=1e-13,
                     t_eval=samples, dense_output=True)


@pytest.mark.parametrize("tool", ["fast", "reference"])
def test_small_angle_free_decay_is_the_underdamped_oscillator(tool):
    b, r, theta0, t_end = 0.05, 2.0, 0.01, 20.0
    samples = np.linspace(0.0, t_end, 2001)
    if tool == "fast":
        run = simulate_constant_speed([theta0, 0.0, r], t_end, 0.0, small_angle=True,
                                      record_every=10, damping=b)
    else:
        run = simulate_reference([theta0, 0.0, r], (0.0, t_end), 0.0, small_angle=True,
                                 t_eval=samples, damping=b)
    omega_d = math.sqrt(G / r - b**2 / 4)
    exact = theta0 * np.exp(-b * run.t / 2) * (
        np.cos(omega_d * run.t) + b / (2 * omega_d) * np.sin(omega_d * run.t))
    assert run.success
    assert np.max(np.abs(run.theta - exact)) / theta0 < 1e-9
    assert np.max(np.abs(run.theta[-200:])) < 0.65 * theta0  # e^(-b t / 2) < 0.64 there


def test_symbolic_and_scalar_rhs_match_the_written_out_equations():
    rng = np.random.default_rng(21)
    f, fw = pendulum_rhs(damping=B, drag=K), winch_rhs(damping=B, drag=K)
    for _ in range(20):
        theta, omega, r, u, a = rng.uniform([-2, -3, 0.5, -1, -20], [2, 3, 5, 1, 20])
        alpha = (-2 * u * omega - G * math.sin(theta)) / r - B * omega \
            - K * r * omega * abs(omega)
        expected = [omega, alpha, u]
        np.testing.assert_allclose(f([theta, omega, r], u).full().ravel(), expected, rtol=1e-14)
        np.testing.assert_allclose(rhs_scalar([theta, omega, r], u, damping=B, drag=K),
                                   expected, rtol=1e-14)
        np.testing.assert_allclose(fw([theta, omega, r, u], a).full().ravel(), [*expected, a],
                                   rtol=1e-14)


def test_numba_kernel_matches_independent_dop853_at_finite_angle():
    x0, t_end, speed = [1.2, 0.0, 1.5], 10.0, 0.05
    batch = simulate_batch(x0, t_end, LAW_CONSTANT, [speed], dt=1e-3, record_every=100,
                           damping=B, drag=K)
    reference = _independent(x0, t_end, speed, samples=batch.t)
    assert reference.success
    for row, name in enumerate(("theta", "omega", "r")):
        np.testing.assert_allclose(getattr(batch, name)[0], reference.y[row], rtol=0,
                                   atol=1e-8)


def test_casadi_dynamics_matches_independent_dop853_at_finite_angle():
    """CasADi's own integrator (CVODES) on the symbolic right-hand side, speed as a
    parameter, and on the winch form with a constant acceleration."""
    x0, t_end, speed, accel = [1.2, 0.0, 1.5], 4.0, 0.05, 0.02
    f, fw = pendulum_rhs(damping=B, drag=K), winch_rhs(damping=B, drag=K)
    x, p = ca.SX.sym("x", 3), ca.SX.sym("p")
    opts = {"abstol": 1e-13, "reltol": 1e-13, "max_num_steps": 100000}
    speed_run = ca.integrator("F", "cvodes", {"x": x, "p": p, "ode": f(x, p)}, 0.0, t_end, opts)
    xw = ca.SX.sym("xw", 4)
    winch_run = ca.integrator("W", "cvodes", {"x": xw, "p": p, "ode": fw(xw, p)}, 0.0, t_end,
                              opts)
    got = speed_run(x0=x0, p=speed)["xf"].full().ravel()
    got_winch = winch_run(x0=[*x0, speed], p=accel)["xf"].full().ravel()
    np.testing.assert_allclose(got, _independent(x0, t_end, speed).y[:3, -1], atol=1e-8, rtol=0)
    np.testing.assert_allclose(got_winch, _independent(x0, t_end, speed, accel).y[:, -1],
                               atol=1e-8, rtol=0)


def test_piecewise_acceleration_reference_matches_independent_dop853():
    x0, accel = [1.0, 0.3, 1.5], 0.04
    t_grid = np.linspace(0.0, 3.0, 7)
    speeds = 0.02 + accel * t_grid[:-1]  # continuous: u = 0.02 + a t throughout
    run = simulate_piecewise_constant(t_grid, speeds, x0, acceleration=np.full(6, accel),
                                      damping=B, drag=K, rtol=1e-13, atol=1e-13)
    reference = _independent(x0, 3.0, 0.02, accel, samples=t_grid)
    assert run.success
    np.testing.assert_allclose(np.vstack([run.theta, run.omega, run.r, run.u]), reference.y,
                               atol=1e-8, rtol=0)


def _winch_power(t, y, speed, accel):
    theta, omega, r = y[:3]
    return power_balance(theta, omega, r, speed + accel * t, B, K, G)


def test_energy_balance_closes_along_a_damped_winch_trajectory():
    """E(T) - E(0) against the integral of the winch's work minus the losses, with the
    state integrated by the project's right-hand side and the work as a quadrature."""
    x0, t_end, speed, accel = [1.0, 0.0, 2.0], 8.0, -0.1, 0.03

    def rhs(t, y):
        u = speed + accel * t
        return [*rhs_scalar(y[:3], u, G, False, B, K), float(_winch_power(t, y, speed, accel))]

    sol = solve_ivp(rhs, (0.0, t_end), [*x0, 0.0], method="DOP853", rtol=1e-13, atol=1e-13)
    e0, e1 = angular_energy(*x0), angular_energy(*sol.y[:3, -1])
    losses = B * x0[2] ** 2  # a scale: the losses are a large part of the change
    assert abs(e1 - e0) > 0.1 * e0 and losses > 0
    assert abs(e1 - e0 - sol.y[3, -1]) / e0 < 1e-8


def test_energy_balance_closes_on_the_numba_trajectory():
    x0, t_end, speed = [1.0, 0.0, 2.0], 6.0, 0.05
    run = simulate_constant_speed(x0, t_end, speed, record_every=1, damping=B, drag=K)
    power = power_balance(run.theta, run.omega, run.r, run.u, B, K, G)
    h = run.t[1] - run.t[0]
    work = h / 3 * (power[0] + power[-1] + 4 * power[1:-1:2].sum() + 2 * power[2:-1:2].sum())
    change = angular_energy(run.theta[-1], run.omega[-1], run.r[-1]) - angular_energy(*x0)
    assert run.t.size % 2 == 1 and change < 0
    assert abs(change - work) / angular_energy(*x0) < 1e-8


def _max_slope(run):
    return np.max(np.abs(np.diff(run.u) / np.diff(run.t)))


def test_heuristic_trapezoids_respect_the_winch_and_keep_the_travel():
    x0, t_end = [0.3, 0.0, 1.0], 3.0
    ideal = simulate_heuristic_reference(x0, t_end, damping=B)
    winch = simulate_heuristic_reference(x0, t_end, damping=B, max_acceleration=20.0)
    assert winch.success and ideal.success
    assert _max_slope(winch) <= 20.0 * (1 + 1e-6)
    assert np.isclose(winch.u.max(), ideal.u.max())  # the plateau of two overlapping lets
    assert winch.u.min() >= ideal.u.min() - 1e-12
    # the first impulse is alone: the let-out at 0.05 Q of the first (downswing) quarter,
    # 0.8 m/s for 0.1 s, as the trapezoid ramp / plateau / ramp, with its travel U D kept
    start = 0.05 * 0.5 * math.pi * math.sqrt(1.0 / G)
    alone = winch.t < 0.45
    rise, fall = 20.0 * (winch.t - start), 0.8 - 20.0 * (winch.t - start - 0.1)
    trapezoid = np.clip(np.minimum(rise, fall), 0.0, 0.8)
    np.testing.assert_allclose(winch.u[alone], trapezoid[alone], atol=1e-12)
    quiet = alone & (winch.t > start + 0.1 + 0.8 / 20.0)
    np.testing.assert_allclose(winch.r[quiet], 1.08, atol=1e-12)
    np.testing.assert_allclose(ideal.r[quiet], 1.08, atol=1e-12)
    stiff = simulate_heuristic_reference(x0, t_end, damping=B, max_acceleration=1e5)
    assert abs(stiff.theta[-1] - ideal.theta[-1]) < 1e-3


def test_fast_and_reference_heuristic_agree_with_losses():
    x0, t_end = [0.3, 0.0, 1.0], 5.0
    fast = simulate_heuristic(x0, t_end, record_every=1000, damping=B, drag=K)
    reference = simulate_heuristic_reference(x0, t_end, start_grid=1e-3, damping=B, drag=K,
                                             t_eval=fast.t)
    np.testing.assert_allclose(fast.theta, reference.theta, atol=1e-6)
    free = simulate_heuristic_reference(x0, t_end, start_grid=1e-3, t_eval=fast.t)
    assert np.max(np.abs(free.theta - reference.theta)) > 1e-3  # the losses do act


@pytest.mark.parametrize(("key", "value"), [("damping", -0.1), ("drag", math.nan),
                                            ("damping", math.inf)])
def test_bad_losses_are_refused_with_one_line(key, value):
    with pytest.raises(InputError, match=key) as caught:
        simulate_batch([0.1, 0.0, 1.0], 1.0, LAW_CONSTANT, [0.0], **{key: value})
    assert "\n" not in str(caught.value)
    with pytest.raises(InputError, match=key):
        pendulum_rhs(**{key: value})


@pytest.mark.parametrize("value", [0.0, -1.0, math.nan])
def test_bad_winch_acceleration_is_refused(value):
    with pytest.raises(InputError, match="max_acceleration"):
        simulate_heuristic_reference([0.3, 0.0, 1.0], 1.0, max_acceleration=value)


# ------------------------------------------------------------------ the rig in the engine
def test_bad_rig_keys_are_refused_at_the_door():
    from ocp.problem import Pendulum, config_from_dict
    from study.sweep import expand_cases, parse_vary

    for key, value in (("damping", -0.01), ("drag", math.nan), ("damping", math.inf)):
        with pytest.raises(InputError, match=f"pendulum.{key}") as caught:
            Pendulum(**{key: value})
        assert "\n" not in str(caught.value)
        with pytest.raises(InputError, match=f"pendulum.{key}"):
            config_from_dict({"pendulum": {key: value}})
    key, values = parse_vary("pendulum.damping=0.001,-0.002")
    with pytest.raises(InputError, match="pendulum.damping"):
        expand_cases({}, [(key, values)], "test")


def _independent_gain(problem, t, u):
    """E(T)/E(0) of the piecewise-constant control re-simulated by the equations of this
    module's own DOP853 (no project integrator)."""
    pend = problem.pendulum
    x = np.array(pend.initial_state, float)
    for t0, t1, speed in zip(t[:-1], t[1:], u, strict=True):
        if t1 > t0:
            run = _independent(x, t1 - t0, speed, b=pend.damping, k=pend.drag)
            x = run.y[:3, -1]
    return angular_energy(*x) / pend.initial_energy


@pytest.mark.slow
def test_a_damped_optimum_is_verified_certified_and_below_the_ideal_one():
    """A 12-s problem with b = 0.05 1/s and k = 0.01 1/m: the NLP's gain agrees with the
    DOP853 re-simulation and with an independent one, the sign rule holds (its costates
    carry the loss terms through the NLP's multipliers), and the losses cost gain."""
    from ocp.problem import Collocation, Horizon, Pendulum, Problem
    from ocp.solve import solve

    ideal = Problem(Pendulum(length=3.0, theta=0.3), horizon=Horizon(duration=12.0))
    lossy = Problem(Pendulum(length=3.0, theta=0.3, damping=0.05, drag=0.01),
                    horizon=Horizon(duration=12.0))
    method = Collocation("radau", 3, 120)
    best, free = solve(lossy, method), solve(ideal, method)
    assert best.verified and best.success, best.message
    assert best.certificate.agreement >= 0.99
    assert best.resimulated_gain == pytest.approx(
        _independent_gain(lossy, best.t, best.u), rel=1e-7)
    assert best.resimulated_gain < free.resimulated_gain
    # replaying the ideal optimum on the lossy rig does worse than optimising for it
    replay = _independent_gain(lossy, free.t, free.u)
    assert replay < best.resimulated_gain
    config = best.summary()["config"]["pendulum"]
    assert (config["damping"], config["drag"]) == (0.05, 0.01)


# ----------------------------------------------------------- the winch's mesh stage
@pytest.mark.parametrize("value", [0.0, -5.0, math.nan])
def test_the_winch_stage_refuses_a_bad_acceleration(value):
    from ocp.problem import Problem
    from ocp.winch import solve_winch

    with pytest.raises(InputError, match="limits.max_acceleration"):
        solve_winch(Problem(), value)


def _independent_winch_gain(problem, t, u, a):
    """E(T)/E(0) of arcs of constant acceleration, by this module's own DOP853."""
    pend = problem.pendulum
    x = np.array(pend.initial_state, float)
    for t0, t1, speed, accel in zip(t[:-1], t[1:], u[:-1], a, strict=True):
        run = _independent(x, t1 - t0, speed, accel, b=pend.damping, k=pend.drag)
        x = run.y[:3, -1]
        assert abs(run.y[3, -1] - u[list(t).index(t1)]) < 1e-9  # u continuous
    return angular_energy(*x) / pend.initial_energy


@pytest.mark.slow
def test_the_winch_optimum_keeps_its_acceleration_and_a_taut_cable():
    from ocp.problem import Collocation, Horizon, Pendulum, Problem
    from ocp.winch import solve_winch

    problem = Problem(Pendulum(length=3.0, theta=0.3, damping=0.01),
                      horizon=Horizon(duration=8.0))
    method = Collocation("radau", 3, 60)
    slow, fast = solve_winch(problem, 2.0, method), solve_winch(problem, 20.0, method)
    for res, a_max in ((slow, 2.0), (fast, 20.0)):
        assert res.success, res.status
        assert res.u[0] == 0.0 and np.max(np.abs(res.a)) <= a_max * (1 + 1e-9)
        assert res.min_tension >= -1e-6  # exact, with -a, on the dense re-simulation
        assert res.resimulated_gain == pytest.approx(res.gain, rel=1e-4)
        assert res.resimulated_gain == pytest.approx(
            _independent_winch_gain(problem, res.t, res.u, res.a), rel=1e-8)
    assert fast.resimulated_gain > slow.resimulated_gain > 1.0
