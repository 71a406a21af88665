"""Canonical Mathieu equation: Floquet multipliers against independent references."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.special import mathieu_a, mathieu_b

from models.checks import InputError
from models.floquet import half_period, monodromy_ivp
from models.mathieu import (
    characteristic_value,
    floquet_multipliers,
    is_stable,
    monodromy_matrix,
    monodromy_trace,
)

Q_GRID = np.linspace(0.0, 10.0, 11)
CURVES = [(0, "a")] + [(n, s) for n in (1, 2, 3) for s in ("a", "b")]


def _scipy(n, side, q):
    return (mathieu_a if side == "a" else mathieu_b)(n, q)


@pytest.mark.parametrize(("n", "side"), CURVES)
def test_characteristic_values_match_scipy(n, side):
    ours = characteristic_value(n, side, Q_GRID)
    assert np.max(np.abs(ours - _scipy(n, side, Q_GRID))) < 1e-5


@pytest.mark.parametrize("n", [1, 2, 3])
@pytest.mark.parametrize("q", [0.5, 2.0, 5.0, 10.0])
def test_points_either_side_of_each_boundary_classify(n, q):
    lower, upper = mathieu_b(n, q), mathieu_a(n, q)
    below, above = mathieu_a(n - 1, q), mathieu_b(n + 1, q)  # the stable bands' far edges
    step = min(1e-3, (upper - lower) / 4, (lower - below) / 4, (above - upper) / 4)
    a = np.array([lower - step, lower + step, upper - step, upper + step])
    assert is_stable(a, q).tolist() == [True, False, False, True]


def test_q_zero_stable_iff_a_positive_and_sqrt_a_not_integer():
    a = np.linspace(-3.0, 30.0, 3301)
    root = np.sqrt(np.clip(a, 0, None))
    off_integer = np.abs(root - np.round(root)) > 1e-3
    a, root, off_integer = a[off_integer], root[off_integer], off_integer[off_integer]
    assert np.array_equal(is_stable(a, 0.0), a > 0)
    exact = np.where(a > 0, 2 * np.cos(np.pi * root), 2 * np.cosh(np.pi * np.sqrt(np.abs(a))))
    assert np.allclose(monodromy_trace(a, 0.0), exact, rtol=1e-10, atol=1e-10)


@pytest.mark.parametrize(("a", "q"), [(1.2, 0.5), (3.3, 2.0), (-10.0, 10.0), (25.0, 10.0)])
def test_monodromy_matches_full_period_dop853(a, q):
    reference = monodromy_ivp(lambda t: a - 2 * q * np.cos(2 * t), np.pi)
    ours = monodromy_matrix(a, q)
    assert np.allclose(ours, reference, rtol=1e-8, atol=1e-9 * np.abs(reference).max())
    assert np.linalg.det(ours) == pytest.approx(1.0, abs=1e-9)


def test_magnus_integrator_is_sixth_order():
    a, q = 9.3, 3.0
    exact = monodromy_trace(a, q, steps=2048)
    errors = [abs(monodromy_trace(a, q, steps=s) - exact) for s in (8, 16)]
    assert 40 < errors[0] / errors[1] < 100  # 2^6 = 64


def test_multipliers_shape_product_and_trace():
    a = np.array([[-2.0], [1.5], [5.0]])
    q = np.array([0.0, 0.7, 3.0, 8.0])
    lam = floquet_multipliers(a, q)
    assert lam.shape == (3, 4, 2) and np.iscomplexobj(lam)
    assert np.allclose(lam.prod(axis=-1), 1.0)
    assert np.allclose(lam.sum(axis=-1), monodromy_trace(a, q))
    stable = is_stable(a, q)
    assert np.allclose(np.abs(lam[stable]), 1.0)
    assert np.all(np.abs(lam[~stable][:, 0]) > 1.0)


def test_half_period_wronskian_is_one():
    y1, dy1, y2, dy2 = np.moveaxis(half_period(np.linspace(-5, 20, 9), 4.0, 0.0, -2.0, 0.0), -1, 0)
    assert np.allclose(y1 * dy2 - dy1 * y2, 1.0, atol=1e-12)


@pytest.mark.parametrize(("a", "q", "match"), [(np.nan, 1.0, "a must be finite, got nan"),
                                               (1.0, np.inf, "q must be finite, got inf")])
def test_non_finite_input_is_refused(a, q, match):
    with pytest.raises(InputError, match=match):
        is_stable(a, q)


def test_chart_steps_classify_like_a_converged_integrator():
    q, a = np.meshgrid(np.linspace(0, 10, 80), np.linspace(-15, 30, 80))
    chart, converged = monodromy_trace(a, q), monodromy_trace(a, q, steps=1024)
    assert np.max(np.abs(chart - converged) / np.maximum(1, np.abs(converged))) < 2e-8
    differ = (np.abs(chart) < 2) != (np.abs(converged) < 2)
    assert np.all(np.abs(np.abs(converged[differ]) - 2) < 1e-9)  # only on a boundary
