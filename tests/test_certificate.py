"""The first-order certificate: costates from the NLP's multipliers against the terminal
condition, an envelope-theorem finite difference and the adjoint of a fixed control; the
sign rule holds at an optimum and fails for a control that is not one."""

import numpy as np
import pytest

from models.dynamics import angular_energy
from ocp.arcs import solve_switching_times
from ocp.certificate import adjoint_costates, certify, certify_control, switching_function
from ocp.collocation import Grid, Transcription
from ocp.declaration import declare
from ocp.guess import phase_locked_guess, simulated_guess
from ocp.layout import STATE_NAMES
from ocp.problem import Collocation, Horizon, Limits, Objective, Pendulum, Problem
from ocp.result import Run

SHORT = Problem(Pendulum(length=3.0, theta=0.2), Limits(max_length=20.0),
                Horizon(duration=10.0))
FREE_END = Problem(SHORT.pendulum, Limits(max_length=20.0, min_descent_rate=-0.2),
                   SHORT.horizon)
"""SHORT with its final length free (r(T) >= 1 m, inactive at the optima)."""


def _optimum(problem):
    dec = declare(problem)
    tr = Transcription(dec, Collocation(intervals=100))
    run = tr.solve(simulated_guess(tr, phase_locked_guess(problem, 100, 0.75)))
    values = tr.unpack(run.w)
    return dec, values, solve_switching_times(dec, values["t"], values["u"], values["x"])


@pytest.fixture(scope="module")
def optimum():
    return _optimum(SHORT)


def _gradient_of_the_gain(x, e0, g=9.81):
    theta, omega, r = x
    return np.array([g * r * np.sin(theta), r**2 * omega,
                     r * omega**2 + g * (1 - np.cos(theta))]) / e0


def test_final_costate_is_the_gradient_of_the_gain_plus_the_final_bound(optimum):
    """Here r(T) ends on its bound r(0): lambda(T) = dE/dx / E(0), but for lambda_r, which
    the bound's multiplier raises (a longer r(T) would free the bound)."""
    _, _, sol = optimum
    lam = sol.transcription.costates(sol.run)[:, -1]
    x = sol.transcription.unpack(sol.run.w)["x"][:, -1]
    gradient = _gradient_of_the_gain(x, SHORT.pendulum.initial_energy)
    assert x[2] == pytest.approx(3.0, abs=1e-6)
    assert lam[:2] == pytest.approx(gradient[:2], rel=1e-6)
    assert lam[2] > gradient[2] + 0.1


def test_final_costate_without_an_active_final_bound():
    problem = FREE_END
    _, _, sol = _optimum(problem)
    x = sol.transcription.unpack(sol.run.w)["x"][:, -1]
    assert x[2] > 1.0 + 1e-3  # inside its bounds [1, 20] m
    lam = sol.transcription.costates(sol.run)[:, -1]
    assert lam == pytest.approx(_gradient_of_the_gain(x, problem.pendulum.initial_energy),
                                rel=1e-6)


def test_initial_costate_is_the_sensitivity_of_the_optimum(optimum):
    """Envelope theorem: lambda_omega(0) = d(E(T)/E0)/d omega(0) at the optimum, E0 held."""
    dec, values, sol = optimum
    lam0 = certify(sol.transcription, sol.run).costates[:, 0]
    step, gains = 1e-6, []
    for sign in (1, -1):
        problem = Problem(Pendulum(length=3.0, theta=0.2, omega=sign * step), SHORT.limits,
                          SHORT.horizon)
        moved = solve_switching_times(declare(problem), values["t"], values["u"],
                                      values["x"])
        gains.append(moved.run.gain * problem.pendulum.initial_energy
                     / SHORT.pendulum.initial_energy)
    assert (gains[0] - gains[1]) / (2 * step) == pytest.approx(lam0[1], rel=1e-3)


def test_the_optimum_obeys_the_sign_rule(optimum):
    _, _, sol = optimum
    cert = certify(sol.transcription, sol.run)
    assert cert.agreement >= 0.99 and cert.max_mismatch < 0.01
    assert cert.checked_fraction > 0.5 and cert.threshold == 0.0
    assert cert.summary()["certified"] is True and cert.summary()["certified_reason"] == ""


def test_the_sign_rule_fails_for_a_control_that_is_not_optimal():
    """A phase-locked law switching early (pull in only below phase 0.3) is not the optimum:
    with its own costates (the adjoint of the control held fixed), its strokes sit on the
    wrong side of sigma much of the time -- while the optimum's own control, held fixed
    the same way, passes."""
    t = np.linspace(0, 10, 101)
    dec = declare(FREE_END)
    wrong = certify_control(dec, t, phase_locked_guess(FREE_END, 100, 0.3))
    assert wrong.agreement < 0.8 and wrong.max_mismatch > 0.1
    assert wrong.summary()["certified"] is False
    assert f"{100 * wrong.agreement:.2f} %" in wrong.summary()["certified_reason"]
    _, _, sol = _optimum(FREE_END)
    keep = np.concatenate([[True], np.diff(sol.t) > 0])  # drop zero-length arcs
    right = certify_control(dec, sol.t[keep], sol.u[keep[1:]])
    assert right.agreement >= 0.99


def test_switching_function_is_dH_du():
    """H = lambda . f(x, u) is affine in u with slope lambda_r - 2 omega lambda_omega / r."""
    rng = np.random.default_rng(1)
    lam, (theta, omega, r) = rng.normal(size=(3, 5)), rng.uniform(0.5, 2.0, size=(3, 5))

    def hamiltonian(u):
        return lam[0] * omega + lam[1] * (-2 * u * omega - 9.81 * np.sin(theta)) / r + lam[2] * u
    assert switching_function(lam, omega, r) == pytest.approx(hamiltonian(1.0) - hamiltonian(0.0))
    assert angular_energy(0.0, 0.0, 1.0) == 0.0


FIXED_END = Problem(SHORT.pendulum, Limits(max_length=20.0, min_descent_rate=0.0,
                                           max_descent_rate=0.0), SHORT.horizon)
"""SHORT with r(T) = r(0) exactly (a final state fixed by its bounds)."""


@pytest.mark.parametrize("fixed_end", [False, True])
def test_the_fixed_control_adjoint_takes_the_optimum_s_final_bound_multiplier(optimum,
                                                                            fixed_end):
    """With the NLP's multiplier of the active final-length bound at T, the adjoint of the
    optimum's control held fixed gives the NLP's own costate at T, lambda_r included (the
    bound raises it: test_final_costate_is_the_gradient_of_the_gain_plus_the_final_bound),
    also when the bounds fix r(T) outright; and a second opinion can be had there."""
    dec, _, sol = _optimum(FIXED_END) if fixed_end else optimum
    tr = sol.transcription
    final = sol.run.bound_multipliers[[tr.layout.final_index(n) for n in STATE_NAMES]]
    keep = np.concatenate([[True], np.diff(sol.t) > 0])
    fixed = certify_control(dec, sol.t[keep], sol.u[keep[1:]], final_multipliers=final)
    assert fixed.costates[:, -1] == pytest.approx(tr.costates(sol.run)[:, -1], rel=1e-4)
    lam0 = sol.run.bound_multipliers[:3] / dec.objective_scale
    flipped = certify(tr, sol.run, costates=-tr.costates(sol.run), initial_costate=-lam0,
                      second_opinion=True)
    assert flipped.undetermined_fraction > 0.5
    if not fixed_end:  # without its multiplier the adjoint misses the bound's pull on r
        bare = certify_control(dec, sol.t[keep], sol.u[keep[1:]])
        assert fixed.costates[2, -1] > bare.costates[2, -1] + 0.1


def test_a_second_opinion_refuses_costates_that_cannot_be_read(optimum):
    """Costates of the wrong sign ask for the opposite speed everywhere: the first check
    fails, the independent estimate (the fixed-control adjoint) disagrees with them on
    nearly every interval, so the sign is undetermined there and the certificate is refused
    for that reason -- not passed on what little is left."""
    dec, _, sol = optimum
    lam = sol.transcription.costates(sol.run)
    lam0 = sol.run.bound_multipliers[:3] / dec.objective_scale
    flipped = certify(sol.transcription, sol.run, costates=-lam, initial_costate=-lam0,
                      second_opinion=True)
    assert flipped.undetermined_fraction > 0.5
    assert flipped.certified is False
    assert "not determined" in flipped.reason
    assert flipped.summary()["certificate_undetermined_fraction"] == \
        flipped.undetermined_fraction
    honest = certify(sol.transcription, sol.run, second_opinion=True)
    assert honest.certified and honest.undetermined_fraction == 0.0


def test_a_second_opinion_does_not_rescue_a_wrong_schedule():
    """A schedule that is not optimal (a phase-locked law switching early), its costates
    estimated on one discretisation (Radau 3, RK4 with 10 steps per interval) and checked
    with a second opinion (Radau 5, 20 steps): both estimates ask for the same speeds
    almost everywhere, so the sign is determined and the rule still fails."""
    t = np.linspace(0, 10, 101)
    dec = declare(FREE_END)
    u = phase_locked_guess(FREE_END, 100, 0.3)
    lengths = np.diff(t)
    grid = Grid((1,) * lengths.size, tuple(lengths), tuple(u))
    tr = Transcription(dec, Collocation("radau", 3, 8), grid, store_end_states=True)
    w = simulated_guess(tr, grid.fixed_speeds, substeps=10)
    lam = adjoint_costates(tr, w)
    run = Run("wrong", "arcs", 100, tr.gain(w), "fixed control", True, 0, w=w,
              bound_multipliers=np.zeros(tr.layout.size))
    wrong = certify(tr, run, costates=lam, initial_costate=lam[:, 0], second_opinion=True)
    assert wrong.undetermined_fraction < 0.05
    assert wrong.agreement < 0.8 and wrong.certified is False
    assert "not determined" not in wrong.reason


DAMPED = Problem(SHORT.pendulum, SHORT.limits, SHORT.horizon, Objective("min_energy"))
"""SHORT damped: the least E(T)/E(0) over 10 s."""


@pytest.fixture(scope="module")
def least_energy():
    dec = declare(DAMPED)
    tr = Transcription(dec, Collocation(intervals=100))
    run = tr.solve(simulated_guess(tr, phase_locked_guess(DAMPED, 100, 0.25)))
    values = tr.unpack(run.w)
    return dec, solve_switching_times(dec, values["t"], values["u"], values["x"])


def test_the_least_energy_optimum_is_certified_by_both_estimates(least_energy):
    """Under min_energy the second opinion (the costates of the control held fixed on its
    DOP853 trajectory) is always asked; at the optimum both ask for the same speeds."""
    _, sol = least_energy
    assert sol.run.success and sol.run.gain < 0.5
    cert = certify(sol.transcription, sol.run, second_opinion=True)
    assert cert.certified, cert.reason
    assert cert.undetermined_fraction == 0.0 and cert.checked_fraction > 0.5


def test_the_least_energy_certificate_refuses_what_is_not_the_optimum(least_energy):
    """The same checks fail away from the optimum: one switch of the optimum moved by 0.2 s
    breaks the rule (its own costates, the control held fixed), and costates of the wrong
    sign are contradicted by the DOP853 estimate nearly everywhere."""
    dec, sol = least_energy
    keep = np.concatenate([[True], np.diff(sol.t) > 0])
    t, u = sol.t[keep], sol.u[keep[1:]]
    assert certify_control(dec, t, u).agreement >= 0.99
    moved = t.copy()
    switches = np.flatnonzero(np.abs(np.diff(u)) > 0) + 1
    moved[switches[switches.size // 2]] += 0.2
    late = certify_control(dec, moved, u)
    assert late.agreement < 0.95 and not late.certified
    lam = sol.transcription.costates(sol.run)
    flipped = certify(sol.transcription, sol.run, costates=-lam,
                      initial_costate=-sol.run.bound_multipliers[:3] / dec.objective_scale,
                      second_opinion=True)
    assert flipped.undetermined_fraction > 0.5 and not flipped.certified
