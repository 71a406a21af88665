"""The mean phases of the pull-in and let-out arcs are time averages: they do not depend on
how a trajectory is sampled."""

import numpy as np
import pytest

from models.phase import arc_phases


def _ramp_and_speeds(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """phase = t / 3; u = -1 on [0, 1), +1 on [1, 3]: the means are exactly 1/6 and 2/3."""
    return t / 3.0, np.where(t < 1.0, -1.0, 1.0)


def test_means_are_the_time_averages_on_an_even_grid():
    t = np.linspace(0.0, 3.0, 30001)
    pull, let = arc_phases(t, *_ramp_and_speeds(t))
    assert pull == pytest.approx(1 / 6, abs=1e-4)
    assert let == pytest.approx(2 / 3, abs=1e-4)


def test_crowded_samples_in_a_short_window_change_nothing():
    even = np.linspace(0.0, 3.0, 3001)
    # a thousand samples inside 1e-7 s of let-out, as a switching-time solution gives an
    # arc of that length as many samples as any other
    crowded = np.sort(np.concatenate([even, 2.5 + np.linspace(0.0, 1e-7, 1000)]))
    on_even = arc_phases(even, *_ramp_and_speeds(even))
    on_crowded = arc_phases(crowded, *_ramp_and_speeds(crowded))
    assert on_crowded == pytest.approx(on_even, abs=1e-9)


def test_an_arc_type_that_never_occurs_is_nan():
    t = np.linspace(0.0, 1.0, 11)
    pull, let = arc_phases(t, t, -np.ones_like(t))
    assert pull == pytest.approx(0.5) and np.isnan(let)
