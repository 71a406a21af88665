"""Pin an optimum: a regression test on its gain and its phases, to copy into your tests.

Put your problem in PROBLEM and METHOD, solve it once, check the optimum (its figure, its
certificate), and write the numbers you trust into PINNED. From then on

    pytest test_pin_optimum.py

fails when a change of the code, of a dependency or of the problem moves the optimum: its
re-simulated E(T)/E(0) by more than GAIN_RTOL, or where it pulls in or lets out within
the swing by more than PHASE_ATOL (phase 0 at the bottom, 1 at an extreme; docs/MODEL.md
§2). The numbers below are this small problem's (8 s on 40 intervals, a few seconds).
"""

import pytest

import ocp

PROBLEM = ocp.Problem(ocp.Pendulum(length=10.0, theta=0.2),   # r(0) = 10 m, θ(0) = 0.2 rad
                      ocp.Limits(stroke=2.0),                 # ∫|u| dt ≤ 2 m
                      ocp.Horizon(duration=8.0))              # T = 8 s
METHOD = ocp.Collocation(intervals=40)

PINNED = {"resimulated_gain": 1.3135139, "pull_phase": 0.1675, "let_phase": 0.9096,
          "modulation_ratio": 1.818}
"""The optimum as first solved and checked: E(T)/E(0) re-simulated by DOP853, the
mean phases of the pull-in and let-out arcs (weighted by |u| dt), the cycles of r per swing."""
GAIN_RTOL = 1e-5
"""Relative change of the gain that fails the test (the verification itself holds the NLP
and the re-simulation to 1e-6)."""
PHASE_ATOL = 0.01
"""Change of a phase, or of the modulation ratio, that fails the test."""


@pytest.fixture(scope="module")
def optimum():
    return ocp.solve(PROBLEM, METHOD)


def test_the_optimum_is_solved_and_verified(optimum):
    assert optimum.success, optimum.message
    assert optimum.verified  # NLP and DOP853 agree, every constraint holds


def test_the_gain_is_pinned(optimum):
    assert optimum.resimulated_gain == pytest.approx(PINNED["resimulated_gain"], rel=GAIN_RTOL)


@pytest.mark.parametrize("name", ["pull_phase", "let_phase", "modulation_ratio"])
def test_the_phases_are_pinned(optimum, name):
    assert getattr(optimum, name) == pytest.approx(PINNED[name], abs=PHASE_ATOL)
