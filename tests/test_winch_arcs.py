"""The winch's switching-time stage (ocp.winch_arcs) and its certificate
(ocp.winch_certificate), on small problems (4 s, 40 mesh intervals)."""

import math
from types import SimpleNamespace

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from models.dynamics import angular_energy, winch_rhs_scalar
from ocp.problem import Collocation, Horizon, Limits, Pendulum, Problem
from ocp.winch import solve_winch, winch_optimum
from ocp.winch_arcs import solve_winch_switching, winch_pieces
from ocp.winch_certificate import certify_winch, winch_costates

A_MAX = 2.0

# speed bounds out of reach (|u| <= a_max T < 5 m/s), no tension bound, the final length
# free above min_length: the optimum is bang-bang, a = +-a_max throughout
BANG = Problem(Pendulum(length=3.0, theta=0.3),
               limits=Limits(pull_speed=5.0, let_speed=5.0, max_acceleration=A_MAX,
                             min_tension=-math.inf, min_descent_rate=-10.0, min_length=0.5,
                             max_length=20.0),
               horizon=Horizon(duration=4.0))


@pytest.fixture(scope="module")
def bang():
    mesh = solve_winch(BANG, A_MAX, Collocation("radau", 5, 40))
    return mesh, solve_winch_switching(BANG, A_MAX, mesh.t, mesh.a, mesh.x)


def test_pieces_split_a_switch_inside_an_interval():
    """An interval between -a_max and +a_max whose a is their mix is split where the mix
    keeps its change of speed; an interval at no level between two equal levels stays free."""
    t = np.array([0.0, 1.0, 2.0, 3.0, 4.0, 5.0])
    a = np.array([-2.0, 1.0, 2.0, 0.5, 2.0])
    pieces = winch_pieces(t, a, 2.0)
    assert [p.a for p in pieces[:2]] == [-2.0, 2.0]
    assert pieces[1].start == pytest.approx(1.25)  # 0.25 s at -2 and 0.75 s at +2 make +1
    assert math.isnan(pieces[2].a) and pieces[2].duration == 1.0 and pieces[3].a == 2.0


def test_stage_is_verified_and_not_worse_than_the_mesh(bang):
    mesh, stage = bang
    assert stage.result.verified, stage.result.status
    assert stage.result.resimulated_gain >= mesh.resimulated_gain
    assert all(abs(abs(p.a) - A_MAX) <= 1e-9 for p in stage.pieces)  # bang-bang


def test_winch_optimum_keeps_the_mesh_when_the_stage_loses(monkeypatch):
    """A switching-time answer below the mesh stage's verified gain is not reported."""
    import ocp.winch_arcs as winch_arcs

    problem = Problem(Pendulum(length=3.0, theta=0.3),
                      limits=Limits(max_acceleration=5.0), horizon=Horizon(duration=3.0))
    method = Collocation("radau", 5, 30)
    mesh = solve_winch(problem, 5.0, method)

    def worse(*args, **kwargs):
        lost = SimpleNamespace(**{**vars(mesh.verification)})
        result = SimpleNamespace(verified=True, resimulated_gain=0.5 * mesh.resimulated_gain,
                                 gain=0.5 * mesh.gain, solve_time_s=0.0, a=mesh.a,
                                 status="Solve_Succeeded", success=True, iterations=1,
                                 verification=lost)
        return SimpleNamespace(result=result, multipliers={})

    monkeypatch.setattr(winch_arcs, "solve_winch_switching", worse)
    ideal = SimpleNamespace(t=mesh.t, u=np.zeros(mesh.a.size), resimulated_gain=1.0,
                            problem=problem, solve_time_s=0.0, iterations=0, starts=(),
                            landscape=None)
    res = winch_optimum(problem, method, ideal)
    assert res.resimulated_gain == pytest.approx(mesh.resimulated_gain, rel=1e-12)
    assert res.certificate is None and "not kept" in res.certificate_note


def _gain_from(problem, t, a, start, x):
    """E(T)/E(0) from state x at time ``start`` on the arcs (t, a), by DOP853."""
    k = int(np.searchsorted(t, start, side="right") - 1)
    ends = [start, *t[k + 1:]]
    for q, (t0, t1) in enumerate(zip(ends[:-1], ends[1:], strict=True)):
        sol = solve_ivp(lambda _, y, acc=a[k + q]: winch_rhs_scalar(y, acc), (t0, t1), x,
                        method="DOP853", rtol=1e-12, atol=1e-13)
        x = sol.y[:, -1]
    return angular_energy(*x[:3]) / problem.pendulum.initial_energy


def test_costates_are_the_gains_sensitivities(bang):
    """lambda on an arc (no constraint active after it but the final one) equals the
    finite difference of the gain in each state, re-simulated by DOP853."""
    r = bang[1].result
    final = bang[1].multipliers["final"]
    times, states, lam = winch_costates(BANG, r.t, r.a, final)
    k, j = r.a.size - 1, 8  # the last arc: lambda(T) is dE/dx / E(0) and no jump after
    step = 1e-6
    for i in range(4):
        e = np.eye(4)[i] * step
        fd = (_gain_from(BANG, r.t, r.a, times[k, j], states[:, k, j] + e)
              - _gain_from(BANG, r.t, r.a, times[k, j], states[:, k, j] - e)) / (2 * step)
        assert lam[i, k, j] == pytest.approx(fd, rel=1e-5, abs=1e-6)


def test_certificate_agrees_on_the_bang_bang_optimum(bang):
    r, m = bang[1].result, bang[1].multipliers
    cert = certify_winch(BANG, r.t, r.u, r.a, m["final"], m["times"], m["jumps"], m["rows"])
    assert cert.certified, cert.reason
    assert cert.agreement >= 0.99 and cert.checked_fraction > 0.9


def test_certificate_refuses_a_moved_switch(bang):
    """The first switch 0.3 s late (the speeds re-integrated): the rule fails on it."""
    r, m = bang[1].result, bang[1].multipliers
    t = r.t.copy()
    t[1] += 0.3
    u = np.concatenate([[0.0], np.cumsum(r.a * np.diff(t))])
    cert = certify_winch(BANG, t, u, r.a, m["final"], m["times"], m["jumps"], m["rows"])
    assert not cert.certified and cert.agreement < 0.9
    assert "a_max sign(lambda_u)" in cert.reason
