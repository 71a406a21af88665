"""The compiled DOP853 (:mod:`models.dop853`) against scipy's own run of the same method
(:func:`models.reference.simulate_piecewise_constant`), against energy conservation, and at
the door."""

import numpy as np
import pytest

from models.checks import InputError
from models.dop853 import simulate_piecewise_constant_fast
from models.dynamics import G, angular_energy
from models.reference import simulate_piecewise_constant


def _random_control(seed, pieces, duration, speed, accel=0.0):
    """A mesh with uneven pieces (one of zero length) and speeds in [-speed, speed]."""
    rng = np.random.default_rng(seed)
    inner = np.sort(rng.uniform(0.0, duration, pieces - 1))
    inner[pieces // 2] = inner[pieces // 2 - 1]  # a collapsed arc
    t_grid = np.concatenate([[0.0], inner, [duration]])
    u = rng.uniform(-speed, speed, pieces)
    acceleration = rng.uniform(-accel, accel, pieces) if accel else None
    return t_grid, u, acceleration


CASES = {
    "default pendulum": dict(seed=1, x0=(0.2, 0.0, 10.0), duration=40.0, speed=0.3),
    "short cable, large swing": dict(seed=2, x0=(1.2, 0.0, 2.0), duration=15.0, speed=0.1),
    "damping and drag": dict(seed=3, x0=(0.2, 0.0, 10.0), duration=40.0, speed=0.3,
                             damping=0.02, drag=0.05),
    "winch acceleration": dict(seed=4, x0=(0.2, 0.1, 10.0), duration=40.0, speed=0.2,
                               accel=0.05),
}


@pytest.mark.parametrize("name", CASES)
def test_agrees_with_scipy_dop853(name):
    case = dict(CASES[name])
    t_grid, u, acceleration = _random_control(case.pop("seed"), 24, case.pop("duration"),
                                              case.pop("speed"), case.pop("accel", 0.0))
    x0 = case.pop("x0")
    kwargs = dict(samples_per_interval=3, acceleration=acceleration, **case)
    scipy_run = simulate_piecewise_constant(t_grid, u, x0, **kwargs)
    fast = simulate_piecewise_constant_fast(t_grid, u, x0, **kwargs)
    assert scipy_run.success and fast.success
    np.testing.assert_array_equal(fast.t, scipy_run.t)
    np.testing.assert_allclose(fast.u, scipy_run.u, rtol=0, atol=1e-14)
    for key in ("theta", "omega", "r"):
        np.testing.assert_allclose(getattr(fast, key), getattr(scipy_run, key), rtol=0,
                                   atol=1e-10, err_msg=key)
    assert fast.gain() == pytest.approx(scipy_run.gain(), rel=1e-11)
    for key in ("t_turn", "t_bottom"):
        ours, theirs = getattr(fast, key), getattr(scipy_run, key)
        assert ours.size == theirs.size > 3, key
        np.testing.assert_allclose(ours, theirs, rtol=0, atol=1e-9, err_msg=key)
    np.testing.assert_allclose(fast.x_turn, scipy_run.x_turn, rtol=0, atol=1e-10)
    # scipy's steps, not just another DOP853: rounding apart (a different BLAS kernel),
    # the runs agree to ~1e-14; the same method with SAFETY 0.8 instead of 0.9 differs by
    # 5e-12 to 9e-10 in these states, and a root found to 1e-10 s instead of 4 EPS would
    # move the events by that much
    for key in ("theta", "omega", "r"):
        np.testing.assert_allclose(getattr(fast, key), getattr(scipy_run, key), rtol=0,
                                   atol=1e-12, err_msg=key)
    for key in ("t_turn", "t_bottom"):
        np.testing.assert_allclose(getattr(fast, key), getattr(scipy_run, key), rtol=0,
                                   atol=1e-12, err_msg=key)


def test_fixed_length_keeps_the_angular_energy():
    """u = 0 without losses: E = r^2 omega^2 / 2 + g r (1 - cos theta) is constant."""
    t_grid = np.linspace(0.0, 100.0, 21)
    fast = simulate_piecewise_constant_fast(t_grid, np.zeros(20), (0.2, 0.0, 10.0),
                                            samples_per_interval=5)
    energy = angular_energy(fast.theta, fast.omega, fast.r, G)
    assert fast.success and fast.t.size == 101
    assert np.max(np.abs(energy / energy[0] - 1.0)) < 1e-10
    # half-periods of the 0.2-rad swing: turning points evenly spaced
    assert np.ptp(np.diff(fast.t_turn)) < 1e-8


def test_an_underflowing_step_is_reported_as_the_reference_reports_it():
    """Pulling a 1-m cable in at 1 m/s: r reaches 0 at t = 1.5 s in the third piece."""
    t_grid, u = np.array([0.0, 0.5, 0.5, 2.0, 3.0]), np.array([0.1, 0.3, -1.0, 0.2])
    scipy_run = simulate_piecewise_constant(t_grid, u, (0.2, 0.0, 1.0), samples_per_interval=3)
    fast = simulate_piecewise_constant_fast(t_grid, u, (0.2, 0.0, 1.0), samples_per_interval=3)
    assert not fast.success and not scipy_run.success
    assert fast.message == scipy_run.message
    assert fast.message.startswith("interval 2:")
    np.testing.assert_array_equal(fast.t, scipy_run.t)  # up to the failed piece
    np.testing.assert_allclose(fast.r, scipy_run.r, rtol=0, atol=1e-12)


BAD = {
    "u too short": dict(u=np.zeros(2)),
    "u not finite": dict(u=np.array([0.1, np.nan, 0.0])),
    "state not finite": dict(x0=(np.nan, 0.0, 10.0)),
    "no cable": dict(x0=(0.2, 0.0, 0.0)),
    "acceleration not finite": dict(acceleration=np.array([0.0, np.inf, 0.0])),
    "negative damping": dict(damping=-0.1),
}


@pytest.mark.parametrize("name", BAD)
def test_bad_input_is_refused_as_the_reference_refuses_it(name):
    kwargs = dict(t_grid=np.linspace(0.0, 3.0, 4), u=np.zeros(3), x0=(0.2, 0.0, 10.0))
    kwargs.update(BAD[name])
    with pytest.raises(InputError) as theirs:
        simulate_piecewise_constant(**kwargs)
    with pytest.raises(InputError) as ours:
        simulate_piecewise_constant_fast(**kwargs)
    assert str(ours.value) == str(theirs.value)


@pytest.mark.parametrize("kwargs", [dict(samples_per_interval=0), dict(atol=np.ones(2)),
                                    dict(atol=-1e-12)])
def test_bad_sampling_or_tolerance_is_refused(kwargs):
    with pytest.raises(InputError, match="samples_per_interval|atol"):
        simulate_piecewise_constant_fast(np.linspace(0.0, 3.0, 4), np.zeros(3),
                                         (0.2, 0.0, 10.0), **kwargs)
