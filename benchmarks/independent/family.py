"""The seeded problems of the family the search is run on (issue 20's ranges): cable
2-12 m, theta(0) 0.05-1.0 rad, horizons 20-150 s, asymmetric speed bounds, minimum and
maximum descent rates, active length bounds and stroke budgets of 2-20 m. Each problem is
drawn from its own regime by numpy's generator seeded with its number, so the list is
reproducible and was not tuned by hand."""

from __future__ import annotations

import math

import numpy as np

from .problem import Case

__all__ = ["default_case", "family"]


def default_case() -> Case:
    """study/examples/default.toml: r0 10 m, theta0 0.2, pull 0.4, let 0.8, T 60 s."""
    return Case("default", seed=0)


def _draw(number: int) -> Case:
    rng = np.random.default_rng(1000 + number)

    def u(a, b):
        return float(round(rng.uniform(a, b), 3))

    regime = number % 6
    base = dict(length=u(2, 12), theta=u(0.05, 1.0), duration=u(20, 80),
                pull=u(0.2, 0.8), let=u(0.2, 0.8), seed=number)
    if regime == 0:     # a short cable, equal speeds, a minimum descent
        speed = u(0.3, 0.8)
        base.update(length=u(2, 4), pull=speed, let=speed, min_rate=u(0.01, 0.05))
    elif regime == 1:   # a long horizon, a small release angle, a tight budget
        base.update(theta=u(0.05, 0.2), duration=u(100, 150), length=u(8, 12),
                    stroke=u(2, 6))
    elif regime == 2:   # a stroke budget, let-out three times as fast as pull-in
        pull = u(0.15, 0.3)
        base.update(pull=pull, let=3 * pull, stroke=u(6, 20))
    elif regime == 3:   # a maximum descent rate and active length bounds
        r0 = base["length"]
        base.update(max_rate=u(0.0, 0.05), min_length=round(0.6 * r0, 3),
                    max_length=round(1.3 * r0, 3))
    elif regime == 4:   # a large release angle, pull-in faster than let-out
        base.update(theta=u(0.6, 1.0), pull=u(0.6, 1.0), let=u(0.2, 0.4))
    else:               # a minimum descent rate with a budget
        base.update(min_rate=u(0.0, 0.05), stroke=u(2, 20))
    return Case(f"p{number:02d}", **base)


def family(count: int = 12) -> list[Case]:
    """``count`` seeded problems, regimes in turn."""
    return [_draw(i) for i in range(1, count + 1)]


if __name__ == "__main__":
    for c in [default_case(), *family()]:
        print(c.name, c.length, c.theta, c.duration, c.pull, c.let, c.min_rate,
              c.max_rate, c.min_length, c.max_length, c.stroke,
              round(c.duration / (2 * math.pi * math.sqrt(c.length / c.g)), 1))
