"""The impulse heuristic: fast kernel against the adaptive reference, the scheduling rule
measured independently from recorded data, and the paper's claims (figs. 7-8)."""

import math

import numpy as np
import pandas as pd
import pytest

from models.checks import InputError
from models.dynamics import amplitude_from_energy, angular_energy
from models.heuristic import energy_map, simulate_heuristic, simulate_heuristic_reference
from models.paper import PaperSetup, impulse_runs

X0 = [1.0, 0.0, 10.0]
DT = 1e-3
PULL, LET = 0.4, 0.8


@pytest.mark.parametrize("pair", [(0.05, 0.95), (0.95, 0.05), (1.0, 1.0), (0.0, 0.0)])
def test_fast_equals_adaptive_with_the_same_start_grid(pair):
    fast = simulate_heuristic(X0, 60.0, *pair)
    adaptive = simulate_heuristic_reference(X0, 60.0, *pair, start_grid=DT)
    assert fast.success and adaptive.success
    np.testing.assert_allclose(fast.t, adaptive.t, atol=1e-12)
    assert np.max(np.abs(fast.theta - adaptive.theta)) < 1e-8
    assert np.max(np.abs(fast.r - adaptive.r)) < 1e-9
    np.testing.assert_allclose(fast.t_turn, adaptive.t_turn, atol=1e-8)


@pytest.mark.parametrize("pair", [(0.05, 0.95), (0.95, 0.05)])
def test_fast_differs_from_exact_starts_only_by_the_start_quantisation(pair):
    exact = simulate_heuristic_reference(X0, 60.0, *pair, t_eval=np.arange(6001) * 1e-2)
    errors = {}
    for dt in (1e-3, 1e-4):
        every = int(round(1e-2 / dt))
        fast = simulate_heuristic(X0, 60.0, *pair, dt=dt, record_every=every)
        errors[dt] = np.max(np.abs(fast.theta - exact.theta))
        # a start late by < dt shifts r by less than one step of both speeds
        assert np.max(np.abs(fast.r - exact.r)) < (PULL + LET) * dt
    assert errors[1e-3] < 1e-3  # measured: 1.5e-4 rad over 60 s
    assert errors[1e-3] / errors[1e-4] > 5  # first order in dt: it is the quantisation


def _sign_changes(t, y):
    """Times where y changes sign, by linear interpolation between samples."""
    k = np.flatnonzero((y[:-1] * y[1:] < 0) | ((y[1:] == 0) & (y[:-1] != 0)))
    return t[k] + (t[k + 1] - t[k]) * y[k] / (y[k] - y[k + 1])


def _requested_starts(events, bottoms, phase, r0, g, t_end):
    """Start times the rule asks for: one per quarter, capped at the quarter's end."""
    starts = np.concatenate([[0.0], events])
    durations = np.concatenate([[0.5 * math.pi * math.sqrt(r0 / g)], np.diff(starts)])
    ends = np.concatenate([events, [np.inf]])
    upswing = np.concatenate([[False], np.isin(events, bottoms)])
    offsets = np.where(upswing, phase, 1.0 - phase) * durations
    requested = np.minimum(starts + offsets, ends)
    return requested[requested < t_end]


def _impulse_starts(t, u, speed, sign):
    """Start times of the impulses of one kind from the recorded speed (multiplicity kept)."""
    count = np.where(sign * u > 0, np.rint(np.abs(u) / speed), 0).astype(int)
    rises = np.diff(np.concatenate([[0], count]))
    return np.repeat(t, np.clip(rises, 0, None))


@pytest.mark.parametrize("pair", [(0.3, 0.7), (1.0, 0.5), (0.0, 0.5)])
def test_impulses_start_at_the_requested_phases_within_one_step(pair):
    duration = 40.0
    run = simulate_heuristic(X0, duration, *pair)
    # pulls never overlap lets for these pairs: u takes only these values
    assert set(np.round(np.unique(run.u), 12)) <= {0.0, -PULL, -2 * PULL, LET}
    bottoms = _sign_changes(run.t, run.theta)
    turns = _sign_changes(run.t, run.omega)
    events = np.sort(np.concatenate([bottoms, turns]))
    horizon = duration - 1.0
    for phase, speed, sign in ((pair[0], PULL, -1), (pair[1], LET, +1)):
        requested = _requested_starts(events, bottoms, phase, X0[2], 9.81, horizon)
        started = _impulse_starts(run.t, run.u, speed, sign)
        started = started[started < horizon + DT]
        assert started.size == requested.size >= events[events < horizon].size
        lateness = started - requested
        assert np.all(lateness > -1e-7) and np.all(lateness < DT + 1e-7)


def test_pending_impulse_fires_at_the_end_of_its_quarter():
    # with p_pull = 1 the upswing's pull is still pending at the turning point (the quarter
    # is longer than predicted) and starts together with the downswing's pull (phase 1)
    run = simulate_heuristic(X0, 20.0, 1.0, 0.5)
    turns = _sign_changes(run.t, run.omega)
    double = run.t[np.flatnonzero(np.isclose(run.u, -2 * PULL))]
    assert turns.size >= 4
    for t_turn in turns[1::2]:  # turning points that end an upswing
        near = double[(double >= t_turn) & (double < t_turn + 0.1 + DT)]
        assert near.size > 0 and near[0] - t_turn < DT + 1e-7


def test_net_lengthening_is_016_m_per_cycle():
    run = simulate_heuristic(X0, 60.0, 0.3, 0.7)
    quiet = np.flatnonzero(run.u == 0)
    events = np.sort(np.concatenate([run.t_bottom, run.t_turn]))
    # after each quarter's two impulses are over, r has grown by 0.04 m per quarter
    for j, t_event in enumerate(events[:-1]):
        k = quiet[np.searchsorted(run.t[quiet], t_event)]
        assert run.r[k] == pytest.approx(X0[2] + 0.04 * (j + 1), abs=1e-9)


def test_energy_map_peaks_near_pull_low_let_high():
    phases = np.linspace(0.0, 1.0, 5)
    frame = energy_map(phases, phases, X0, 100.0)
    assert len(frame) == 25 and frame["energy_ratio"].notna().all()
    best = frame.loc[frame["energy_ratio"].idxmax()]
    assert best["p_pull"] <= 0.25 and best["p_let"] >= 0.75
    worst = frame.loc[frame["energy_ratio"].idxmin()]
    assert worst["p_pull"] >= 0.75 and worst["p_let"] <= 0.25
    # one cell of the batched 1-ms RK4 map equals a separate run; the default (aligned
    # sixth-order) map differs from both only by the integration error
    single = simulate_heuristic(X0, 100.0, 0.25, 0.75, record_every=100)
    ratio = (angular_energy(single.theta[-1], single.omega[-1], single.r[-1])
             / angular_energy(*X0))
    rk4 = energy_map([0.25], [0.75], X0, 100.0, method="rk4")["energy_ratio"]
    assert float(rk4.iloc[0]) == pytest.approx(ratio, rel=1e-12)
    cell = frame[(frame["p_pull"] == 0.25) & (frame["p_let"] == 0.75)]["energy_ratio"]
    assert float(cell.iloc[0]) == pytest.approx(ratio, rel=1e-9)


def test_paper_claims_of_fig7():
    setup = PaperSetup(impulse_horizon=100.0)
    runs, uniform = impulse_runs(setup)
    final = runs.groupby(["p_pull", "p_let"]).last()
    energy = angular_energy(final["theta"], final["omega"], final["r"]) / angular_energy(*X0)
    assert energy[(0.05, 0.95)] > 3 * energy[(0.95, 0.05)]  # measured 6x at 100 s
    amplitude = pd.Series(amplitude_from_energy(energy * angular_energy(*X0), final["r"]),
                          index=final.index)
    last = uniform.iloc[-1]
    uniform_amplitude = amplitude_from_energy(
        angular_energy(last["theta"], last["omega"], last["r"]), last["r"])
    for pull_high in [(0.95, 0.05), (0.75, 0.25)]:
        assert amplitude[pull_high] < uniform_amplitude
    for pull_low in [(0.25, 0.75), (0.05, 0.95)]:
        assert amplitude[pull_low] > uniform_amplitude
    assert 0 < uniform.attrs["rate"] < 0.16 / (2 * math.pi * math.sqrt(X0[2] / 9.81))


@pytest.mark.parametrize("kwargs, match", [
    ({"p_pull": 1.5}, r"p_pull must lie in \[0, 1\], got 1.5"),
    ({"p_let": float("nan")}, "p_let must be a finite number"),
    ({"pull_speed": -0.4}, "pull_speed must be positive"),
    ({"x0": [1.0, 0.0, -10.0]}, r"r\(0\) must be positive, got -10.0"),
])
def test_heuristic_refuses_bad_input(kwargs, match):
    args = {"x0": X0, "duration": 1.0, **kwargs}
    with pytest.raises(InputError, match=match):
        simulate_heuristic(**args)
    with pytest.raises(InputError, match=match):
        simulate_heuristic_reference(**args)


def test_fast_heuristic_needs_whole_steps_per_impulse():
    with pytest.raises(InputError, match="impulse_duration must be a positive multiple of dt"):
        simulate_heuristic(X0, 1.0, impulse_duration=0.1005)


def test_a_heuristic_run_has_its_gain_as_its_own_resimulation_gives_it():
    """trajectory.gain() of a 20-s heuristic run (RK4, dt = 1 ms) against DOP853 at rtol
    1e-11 through the same cable speeds, restarted at every jump of u, and against the
    energy computed by hand from the last and first samples."""
    from models.reference import simulate_piecewise_constant

    x0 = [0.2, 0.0, 10.0]
    run = simulate_heuristic(x0, 20.0, 0.05, 0.95)
    jumps = np.flatnonzero(np.diff(run.u[:-1]) != 0) + 1
    nodes = np.concatenate([[0], jumps, [run.t.size - 1]])
    check = simulate_piecewise_constant(run.t[nodes], run.u[nodes[:-1]], x0, rtol=1e-11)
    assert run.u.min() < 0 < run.u.max()  # both impulses fired
    assert run.gain() == pytest.approx(check.gain(), rel=1e-8)
    by_hand = (angular_energy(run.theta[-1], run.omega[-1], run.r[-1], 9.81)
               / angular_energy(0.2, 0.0, 10.0, 9.81))
    assert run.gain() == pytest.approx(by_hand, rel=1e-12) and run.gain() > 1.05
