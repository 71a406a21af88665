"""The calibrated independent search (benchmarks/independent): it imports neither ocp nor
models; its DOP853 check against exact references (energy conservation at fixed length,
the Bessel solution of uniform lengthening); its transcription and polish on a short
problem, checked by its own DOP853 re-simulation."""

from __future__ import annotations

import ast
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.special import jv, yv

from benchmarks.independent.check import check_arcs
from benchmarks.independent.nlp import MeshNLP, arcs_from_mesh, cut_at_turns, polish
from benchmarks.independent.problem import Case
from benchmarks.independent.search import random_start

PACKAGE = Path(__file__).resolve().parents[1] / "benchmarks" / "independent"


def test_the_search_shares_no_code_with_the_project():
    for path in PACKAGE.glob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            names = ([a.name for a in node.names] if isinstance(node, ast.Import) else
                     [node.module or ""] if isinstance(node, ast.ImportFrom) else [])
            for name in names:
                assert name.split(".")[0] not in ("ocp", "models", "study"), (path, name)


def test_check_conserves_energy_at_fixed_length():
    case = Case("fixed", theta=0.7, duration=12.0, stroke=1.0)
    chk = check_arcs(case, np.zeros(3), np.array([4.0, 4.0, 4.0]))
    assert chk.feasible and chk.gain == pytest.approx(1.0, abs=1e-9)
    assert chk.max_angle == pytest.approx(0.7, abs=1e-9)


def test_check_follows_the_bessel_solution_of_uniform_lengthening():
    """Small angle, L = l0 + v t: theta = [A J1(s) + B Y1(s)] / s, s = 2 sqrt(g L) / v."""
    g, l0, v, T, th0 = 9.81, 2.0, 0.1, 10.0, 1e-4
    case = Case("bessel", length=l0, theta=th0, duration=T, let=0.2)
    s0, s1 = 2 * math.sqrt(g * l0) / v, 2 * math.sqrt(g * (l0 + v * T)) / v
    # theta(0) = th0, theta'(0) = 0, i.e. d theta/ds = 0: -[A J2 + B Y2] / s = 0
    m = np.array([[jv(1, s0), yv(1, s0)], [jv(2, s0), yv(2, s0)]]) / s0
    a, b = np.linalg.solve(m, [th0, 0.0])
    theta = (a * jv(1, s1) + b * yv(1, s1)) / s1
    dtheta_ds = -(a * jv(2, s1) + b * yv(2, s1)) / s1
    r = l0 + v * T
    omega = dtheta_ds * g / math.sqrt(g * r)  # ds/dt = g / sqrt(g L)
    e_exact = 0.5 * r**2 * omega**2 + 0.5 * g * r * theta**2
    e0 = 0.5 * g * l0 * th0**2
    chk = check_arcs(case, np.array([v]), np.array([T]))
    assert chk.gain == pytest.approx(e_exact / e0, rel=1e-6)


@pytest.fixture(scope="module")
def short():
    case = Case("short", length=3.0, duration=8.0, max_length=20.0)
    nlp = MeshNLP(case, 60)
    u, x = random_start(case, 60, np.random.default_rng(0), steady=True)
    return case, nlp.solve(u, x)


def test_mesh_optimum_is_what_dop853_finds(short):
    case, sol = short
    assert sol.success and sol.gain > 1.5
    chk = check_arcs(case, sol.u, np.full(60, case.duration / 60))
    assert chk.gain == pytest.approx(sol.gain, rel=1e-4)


def test_polish_improves_on_the_mesh_and_verifies(short):
    case, sol = short
    arcs, free = arcs_from_mesh(case, sol.u, case.duration / 60)
    arcs, free = cut_at_turns(case, arcs, free)
    pol = polish(case, arcs, free)
    chk = check_arcs(case, pol.u, pol.durations)
    assert pol.success and chk.feasible, chk.reason
    assert chk.gain == pytest.approx(pol.gain, rel=1e-6)
    assert chk.gain >= sol.gain * (1 - 1e-6)


def test_starts_keep_the_cable_taut_on_a_large_swing():
    """A large release angle and a short cable (issue 20's p10 regime): every start's
    roll-out rides below the energy ceiling, so the swing never passes the horizontal and
    the cable stays taut at the nodes (g cos theta + r omega^2 >= 0)."""
    case = Case("swing", length=2.95, theta=0.9, pull=0.76, let=0.31, duration=30.0)
    rng = np.random.default_rng(10)
    for i in range(4):
        _, x = random_start(case, 180, rng, steady=(i == 0), ceiling=True)
        tension = case.g * np.cos(x[:, 0]) + x[:, 2] * x[:, 1] ** 2
        assert tension.min() >= 0.0, i
        assert np.abs(x[:, 0]).max() <= math.pi / 2, i


def test_a_stopped_solve_is_ranked_by_what_its_control_does():
    """A mesh solve stopped at IPOPT's iteration limit reports the gain of an infeasible
    iterate; the search ranks it by its control replayed: coasting at a fixed length
    conserves the energy (gain 1), and a swing released above the horizontal slackens
    the cable (g cos theta < 0 at the release), so it is no candidate."""
    from benchmarks.independent.search import MeshSolution, _honest, _usable
    n = 40
    for theta, taut in ((0.5, True), (2.0, False)):
        case = Case("coast", theta=theta, duration=8.0)
        stopped = MeshSolution(False, "Maximum_Iterations_Exceeded", 1500, np.zeros(n),
                               np.zeros((n + 1, 3)), 50.0)
        ranked = _honest(case, stopped)
        assert bool(_usable(ranked)) is taut
        assert ranked.gain == pytest.approx(1.0, abs=1e-6)
