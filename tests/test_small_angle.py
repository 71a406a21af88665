"""The small-angle limit: for a given u(t) the dynamics are linear in theta and E is
quadratic, so the best gain E(T)/E(0) cannot depend on theta(0) there. The optima the
pipeline reports at three small release angles must agree (within 0.5 %)."""

import pytest

from ocp import Collocation, Horizon, Limits, Pendulum, Problem, solve

ANGLES = (1e-3, 1e-2, 3e-2)


@pytest.mark.slow
def test_small_angle_optima_agree():
    gains = []
    for theta in ANGLES:
        result = solve(Problem(Pendulum(theta=theta), Limits(), Horizon(20.0)),
                       Collocation(intervals=100))
        assert result.success and result.verified, (theta, result.message)
        gains.append(result.resimulated_gain)
    assert max(gains) / min(gains) - 1 <= 0.005, dict(zip(ANGLES, gains, strict=True))
