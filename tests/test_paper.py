"""The paper's remaining claims, from the models: a longer impulse or faster speeds take the
mass over the top (E = 2 g r is crossed), the paper's own run does not."""

import math

import numpy as np
import pytest

from models.dynamics import angular_energy
from models.paper import OVER_THE_TOP, PaperSetup, over_the_top


@pytest.fixture(scope="module")
def runs():
    baseline = ("paper's impulses", 0.4, 0.8, 0.1)
    return over_the_top(PaperSetup(), (*OVER_THE_TOP, baseline))


def test_longer_impulses_and_faster_speeds_cross_e_equal_2gr(runs):
    frame, summary = runs
    for label, *_ in OVER_THE_TOP:
        row = summary[summary["run"] == label].iloc[0]
        assert row["crossed"] and row["success"] and 0 < row["t_cross"] < 300
        # then the mass goes round: |theta| passes pi, and keeps turning
        assert row["t_cross"] < row["t_first_turn"] < 300
        run = frame[frame["run"] == label]
        assert np.abs(run["theta"]).max() > 4 * math.pi


def test_crossing_is_where_the_energy_reaches_the_top(runs):
    frame, summary = runs
    g = PaperSetup().g
    for label, *_ in OVER_THE_TOP:
        row = summary[summary["run"] == label].iloc[0]
        run = frame[frame["run"] == label]
        ratio = angular_energy(run.theta, run.omega, run.r, g) / (2 * g * run.r)
        before, after = run.t < row["t_cross"] - 0.02, run.t > row["t_cross"] + 0.02
        assert ratio[before].max() < 1.0 < ratio[after].iloc[0]
        # the length there is on the recorded r(t)
        assert row["r_cross"] == pytest.approx(np.interp(row["t_cross"], run.t, run.r),
                                               abs=0.02)


def test_the_papers_run_keeps_swinging(runs):
    _, summary = runs
    row = summary[summary["run"] == "paper's impulses"].iloc[0]
    assert not row["crossed"] and math.isnan(row["t_first_turn"])
    assert row["max_energy_to_top"] < 0.9
