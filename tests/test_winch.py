"""A winch of finite acceleration through the whole engine: the door, the dispatch of
``ocp.solve``, the OCPResult it returns and what the study writes from it, checked against a
DOP853 integration written out here (the length and the cable speed as states)."""

import math

import numpy as np
import pytest
from scipy.integrate import quad, solve_ivp

from models.checks import InputError
from models.dynamics import angular_energy
from ocp.problem import Collocation, Horizon, Limits, Objective, Pendulum, Problem, config_to_dict

G = 9.81


@pytest.mark.parametrize("value", [-1.0, 0.0, math.nan, -math.inf])
def test_a_bad_max_acceleration_is_refused_naming_the_key(value):
    with pytest.raises(InputError, match="limits.max_acceleration") as caught:
        Limits(max_acceleration=value)
    assert "\n" not in str(caught.value)


def test_what_the_winch_stage_cannot_solve_is_refused_at_the_door():
    with pytest.raises(InputError, match="limits.max_acceleration"):
        Problem(limits=Limits(max_acceleration=10.0), objective=Objective("min_energy"))


def test_the_default_is_the_ideal_winch_and_the_toml_and_sweep_take_the_key():
    from study.config import EXAMPLE_CONFIG, load_config, with_override

    problem, method = load_config(EXAMPLE_CONFIG)
    assert problem.limits.max_acceleration == math.inf and not problem.limits.finite_winch
    config = config_to_dict(problem, method)
    assert config["limits"]["max_acceleration"] == math.inf
    varied = with_override(config, "limits.max_acceleration", 5.0)
    assert varied["limits"]["max_acceleration"] == 5.0
    with pytest.raises(InputError, match="limits.max_acceleration"):
        from ocp.problem import config_from_dict

        config_from_dict(with_override(config, "limits.max_acceleration", 0.0))


def test_winch_travel_is_the_integral_of_the_speed_magnitude():
    from ocp.winch import winch_travel

    rng = np.random.default_rng(4)
    t = np.concatenate([[0.0], np.cumsum(rng.uniform(0.1, 0.5, 12))])
    u, a = rng.uniform(-0.5, 0.8, 12), rng.uniform(-6.0, 6.0, 12)
    expected = sum(quad(lambda s, k=k: abs(u[k] + a[k] * (s - t[k])), t[k], t[k + 1],
                        epsabs=1e-13, limit=200)[0] for k in range(12))
    assert winch_travel(t, u, a) == pytest.approx(expected, rel=1e-10)


def test_the_mesh_holds_each_big_jump_as_a_ramp_centred_on_it():
    from ocp.winch import winch_mesh

    problem = Problem(Pendulum(length=3.0, theta=0.3), horizon=Horizon(duration=4.0))
    t = np.array([0.0, 1.234, 2.0, 2.01, 4.0])
    u = np.array([-0.4, 0.8, 0.8, 0.79])  # one jump of 1.2 m/s, one step of 0.01 m/s
    mesh = winch_mesh(problem, 40, 50.0, (t, u))
    ramp = 1.2 / 50.0
    for end in (1.234 - ramp / 2, 1.234 + ramp / 2):
        assert np.min(np.abs(mesh - end)) < 1e-12
    assert np.min(np.abs(mesh - 2.01)) > 1e-3  # the small step adds no node
    inside = np.diff(mesh)[((mesh[:-1] > 0.2) & (mesh[:-1] < 1.0)) | (mesh[:-1] > 1.5)]
    assert np.allclose(inside, 0.1)  # elsewhere the uniform mesh
    assert np.min(np.abs(mesh - 0.4 / 50.0)) < 1e-12  # the ramp from rest to -0.4 m/s
    assert mesh[0] == 0.0 and mesh[-1] == 4.0 and np.all(np.diff(mesh) > 0.005)


def _replay(problem, arcs, samples_per_arc=20):
    """The arcs ``u(t) = u + a (t - start)`` integrated by DOP853 with (theta, omega, r, u)
    as the state; returns the end state and the exact tension on dense samples."""
    pend = problem.pendulum
    y = np.array([*pend.initial_state, arcs.u.iloc[0]], float)
    least = np.inf
    for _start, duration, speed, accel in arcs.itertuples(index=False):
        assert abs(y[3] - speed) < 1e-9  # the speed is continuous across every node

        def rhs(t, z, accel=accel):
            theta, omega, r, v = z
            alpha = (-2.0 * v * omega - G * math.sin(theta)) / r - pend.damping * omega
            return [omega, alpha, v, accel]

        run = solve_ivp(rhs, (0.0, duration), y, method="DOP853", rtol=1e-12, atol=1e-12,
                        t_eval=np.linspace(0.0, duration, samples_per_arc))
        tension = G * np.cos(run.y[0]) + run.y[2] * run.y[1] ** 2 - accel
        least = min(least, float(tension.min()))
        y = run.y[:, -1]
    return y, least


@pytest.mark.slow
def test_solve_with_a_finite_winch_returns_a_verified_continuous_result():
    """ocp.solve on an 8-s problem at a_max = 20 m/s^2: r'' within its bound, u continuous
    from rest, the NLP's gain equal to an independent DOP853 replay of the written arcs, the
    exact tension >= 0 on that replay, and a summary with the winch's certificate (the
    switching-time stage's answer kept) or the reason there is none."""
    from ocp.arcs import SwitchingTimes
    from ocp.solve import refine, solve

    a_max = 20.0
    problem = Problem(Pendulum(length=3.0, theta=0.3, damping=0.01),
                      limits=Limits(max_acceleration=a_max), horizon=Horizon(duration=8.0))
    res = solve(problem, Collocation("radau", 3, 40), programme=None,
                switching=SwitchingTimes(winch=True))
    arcs = res.arcs_frame()
    assert list(arcs.columns) == ["start", "duration", "u", "a"]
    assert res.acceleration is not None and arcs.u.iloc[0] == 0.0
    assert np.max(np.abs(arcs.a)) <= a_max * (1 + 1e-9) and np.ptp(arcs.a) > a_max
    end, least = _replay(problem, arcs)
    independent = angular_energy(*end[:3]) / problem.pendulum.initial_energy
    assert res.resimulated_gain == pytest.approx(independent, rel=1e-8)
    assert res.success and res.verified, res.message  # at degree 5 (ocp.winch.WINCH_DEGREE)
    assert res.gain == pytest.approx(independent, rel=1e-6)
    assert res.verification.min_tension >= -1e-6 and least >= -1e-6
    assert res.resimulated_gain > 1.5
    summary = res.summary()
    if res.certificate is None:
        assert summary["certified"] is False and "max_acceleration" in summary["certified_reason"]
    else:
        assert "certificate_plateau_agreement" in summary
        assert summary["certified"] or "a_max sign(lambda_u)" in summary["certified_reason"]
    assert summary["config"]["limits"]["max_acceleration"] == a_max
    labels = [start["label"] for start in summary["starts"]]
    assert summary["degree"] >= 5 and "winch" in labels
    dense = res.sample(0.05)
    assert np.max(np.abs(np.diff(dense.u))) <= a_max * 0.05 * (1 + 1e-9)
    with pytest.raises(InputError, match="max_acceleration"):
        refine(res)


def test_sampling_keeps_the_losses():
    """The dense samples of a damped rig end where the verification's re-simulation ends."""
    from ocp.sampling import sample_control
    from ocp.verify import verify_control

    problem = Problem(Pendulum(length=3.0, theta=0.3, damping=0.05, drag=0.02),
                      horizon=Horizon(duration=5.0))
    t, u = np.array([0.0, 1.3, 2.9, 5.0]), np.array([0.3, -0.2, 0.1])
    dense = sample_control(problem, t, u, 0.1)
    traj = verify_control(problem, t, u).trajectory
    assert dense.theta.iloc[-1] == pytest.approx(traj.theta[-1], abs=1e-7)
    assert dense.r.iloc[-1] == pytest.approx(traj.r[-1], abs=1e-9)


def test_the_report_reads_the_rig_tables_without_recomputing(tmp_path):
    """REPORT.md's rig section is the bench CSVs' rows, and says so when they are absent."""
    import pandas as pd

    from study.report import build_report

    assert "Not run (`python -m benchmarks.bench_rig`)" in build_report(tmp_path)
    bench = tmp_path / "bench"
    bench.mkdir()
    pd.DataFrame({"max_acceleration": [50.0, math.inf], "tension_form": ["without_a", "ideal"],
                  "gain": [78.4622, 78.6398], "below_ideal": [0.00226, 0.0],
                  "verified": [True, True], "min_tension": [-42.4, math.nan],
                  "min_tension_without_a": [0.017, -1.9e-8]}).to_csv(bench / "rig_winch.csv",
                                                                     index=False)
    text = build_report(tmp_path)
    assert "| 50 | without_a | 78.4622 | 0.00226 | True |" in text
    assert "| inf | ideal | 78.6398 |" in text


def test_a_stroke_budget_bounds_the_exact_cable_travel_of_the_winch():
    """solve_winch under a stroke budget of half the travel it uses without one: the exact
    travel of the result (an independent quadrature of |u + a (t - start)|) is within the
    budget, the budget binds, and the gain is below the free one (a 3-s problem, 15
    intervals)."""
    from ocp.winch import solve_winch

    pendulum, horizon = Pendulum(length=3.0, theta=0.3), Horizon(duration=3.0)
    method = Collocation("radau", 3, 15)
    free = solve_winch(Problem(pendulum, limits=Limits(max_acceleration=10.0),
                               horizon=horizon), 10.0, method)
    budget = 0.5 * free.verification.stroke_used
    res = solve_winch(Problem(pendulum, limits=Limits(max_acceleration=10.0, stroke=budget),
                              horizon=horizon), 10.0, method)
    t, u, a = res.t, res.u, res.a
    travel = sum(quad(lambda s, k=k: abs(u[k] + a[k] * (s - t[k])), t[k], t[k + 1],
                      epsabs=1e-13)[0] for k in range(a.size))
    assert res.success and free.success
    assert travel <= budget * (1 + 1e-7) and travel >= 0.9 * budget
    assert res.violations["stroke"] <= 1e-7
    assert res.resimulated_gain < free.resimulated_gain



@pytest.mark.parametrize("scheme", ["radau", "legendre"])
@pytest.mark.parametrize("stroke", [math.inf, 2.0])
def test_the_scattered_derivatives_are_casadis_own(scheme, stroke):
    """The winch NLP's Jacobian and Lagrangian Hessian, assembled from each interval's SX
    blocks, against CasADi's automatic MX derivatives of the same rows and objective at a
    random point and random multipliers (Radau's shared end states and Legendre's stored
    ones; with and without the stroke budget's rows)."""
    import casadi as ca

    from ocp.winch import _WinchNLP, winch_guess

    problem = Problem(Pendulum(length=3.0, theta=0.3), horizon=Horizon(duration=2.0),
                      limits=Limits(max_acceleration=10.0, stroke=stroke))
    nlp = _WinchNLP(problem, Collocation(scheme, 3, 8), 10.0, np.linspace(0.0, 2.0, 9))
    jac_g, hess = nlp.solver.get_function("nlp_jac_g"), nlp.solver.get_function("nlp_hess_l")
    w = ca.MX.sym("w", nlp.size)
    rows = jac_g(w, [])[0]
    rng = np.random.default_rng(7)
    mesh = np.linspace(0.0, 2.0, 9)
    x, a = winch_guess(problem, mesh, rng.uniform(-0.4, 0.8, 8), 10.0)
    point = nlp.pack(x, a, np.diff(mesh)) + rng.normal(scale=0.05, size=nlp.size)
    lam_g, lam_f = rng.normal(size=rows.numel()), 0.7
    lagrangian = -lam_f * nlp.gain(w) + ca.dot(ca.DM(lam_g), rows)
    expected_jac = ca.Function("j", [w], [ca.jacobian(rows, w)])(point)
    expected_hess = ca.Function("h", [w], [ca.triu(ca.hessian(lagrangian, w)[0])])(point)
    got_jac, got_hess = jac_g(point, [])[1], hess(point, [], lam_f, lam_g)
    assert got_jac.sparsity() == expected_jac.sparsity()
    assert got_hess.sparsity() == expected_hess.sparsity()
    assert np.allclose(got_jac.full(), expected_jac.full(), rtol=1e-12, atol=1e-12)
    assert np.allclose(got_hess.full(), expected_hess.full(), rtol=1e-12, atol=1e-11)
