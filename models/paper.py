"""The paper's scenarios (McMillan, Blasing & Whitney 2013, figs. 2-8) as data frames.

Every function simulates with the fast RK4 simulator (:mod:`models.fastsim`, 1 ms step
by default) and returns pandas DataFrames; the figures only read them. The setup (initial
state, step, horizons, grid) lives in one frozen :class:`PaperSetup`.

Choices (the paper gives no numbers for them):
- initial state of figs. 6-8: theta(0) = 1.0 rad, omega(0) = 0, r(0) = 10 m (docs/MODEL.md §2);
- "extended period" run: the same uniform law r = r(0) + 0.1 t over 1000 s (to 110 m);
- fig. 6: the run (p_pull, p_let) = (0.05, 0.95), from t = 0 (an extreme) to the second
  turning point, i.e. one full period of four quarters;
- fig. 7: 300 s (the horizon of fig. 8); the uniform comparison uses the mean lengthening
  rate of the four impulse runs, (r(T) - r(0)) / T averaged over them;
- "a longer impulse or a faster lengthening rate makes it swing all the way around": the
  run (0.05, 0.95) over the same 300 s with 0.2-s impulses, and with both cable speeds
  doubled (:data:`OVER_THE_TOP`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
import pandas as pd

from models.checks import (
    InputError,
    check_angle,
    check_finite,
    check_int_range,
    check_positive,
)
from models.dynamics import G, angular_energy, cartesian
from models.fastsim import simulate_constant_speed
from models.heuristic import energy_map, simulate_heuristic
from models.reference import Trajectory

__all__ = [
    "FIG7_PAIRS",
    "PaperSetup",
    "trajectory_frame",
    "uniform_lengthening",
    "extended_period",
    "impulse_period",
    "impulse_runs",
    "energy_map_grid",
    "OVER_THE_TOP",
    "over_the_top",
]

FIG7_PAIRS = ((0.95, 0.05), (0.75, 0.25), (0.25, 0.75), (0.05, 0.95))
"""(p_pull, p_let) of the four runs of fig. 7: two pull-high, two pull-low."""

OVER_THE_TOP = (("0.2-s impulses", 0.4, 0.8, 0.2), ("doubled speeds", 0.8, 1.6, 0.1))
"""The paper's over-the-top claim: (label, pull speed m/s, let speed m/s, impulse s)."""


@dataclass(frozen=True)
class PaperSetup:
    """Numbers of the paper's scenarios; checked on construction.

    Attributes
    ----------
    theta0, omega0, r0 : float
        Initial state of every scenario: rad, rad/s, m.
    g : float
        Gravity, m/s^2.
    dt : float
        RK4 step, s.
    uniform_speed : float
        Cable speed of the uniform lengthening, m/s.
    uniform_duration, extended_duration, impulse_horizon, map_horizon : float
        Horizons of figs. 2-4, of the extended run, of fig. 7 and of fig. 8, s.
    uniform_every, extended_every, impulse_every : int
        Recording strides (steps) of those runs.
    fig6_pair : tuple of float
        (p_pull, p_let) of the one-period figure.
    grid : int
        Points per phase axis of the energy map.
    """

    theta0: float = 1.0
    omega0: float = 0.0
    r0: float = 10.0
    g: float = G
    dt: float = 1e-3
    uniform_speed: float = 0.1
    uniform_duration: float = 200.0
    extended_duration: float = 1000.0
    impulse_horizon: float = 300.0
    map_horizon: float = 300.0
    uniform_every: int = 10
    extended_every: int = 50
    impulse_every: int = 20
    fig6_pair: tuple[float, float] = (0.05, 0.95)
    grid: int = 21

    def __post_init__(self):
        check_angle("theta0", self.theta0)
        check_finite("omega0", self.omega0)
        check_positive("r0", self.r0)
        check_positive("g", self.g)
        check_positive("dt", self.dt)
        check_finite("uniform_speed", self.uniform_speed)
        for name in ("uniform_duration", "extended_duration", "impulse_horizon",
                     "map_horizon"):
            check_positive(name, getattr(self, name))
        for name in ("uniform_every", "extended_every", "impulse_every"):
            check_int_range(name, getattr(self, name), 1)
        check_int_range("grid", self.grid, 2)

    @property
    def x0(self) -> np.ndarray:
        """Initial state ``[theta, omega, r]``."""
        return np.array([self.theta0, self.omega0, self.r0])

    def caption(self) -> str:
        """One line naming the initial state and the step, for the figures."""
        return (f"θ(0) = {self.theta0:g} rad, ω(0) = {self.omega0:g} rad/s, "
                f"r(0) = {self.r0:g} m, g = {self.g:g} m/s², RK4 dt = {self.dt * 1e3:g} ms")


def trajectory_frame(trajectory: Trajectory) -> pd.DataFrame:
    """Columns ``t, theta, omega, r, u, x, y`` (s, rad, rad/s, m, m/s, m, m).

    ``attrs['success']`` and ``attrs['message']`` carry the simulator's status.
    """
    x, y = cartesian(trajectory.theta, trajectory.r)
    frame = pd.DataFrame({"t": trajectory.t, "theta": trajectory.theta,
                          "omega": trajectory.omega, "r": trajectory.r, "u": trajectory.u,
                          "x": x, "y": y})
    frame.attrs.update(success=bool(trajectory.success), message=trajectory.message)
    return frame


def _uniform(setup: PaperSetup, duration: float, every: int) -> pd.DataFrame:
    if setup.r0 + setup.uniform_speed * duration <= 0:
        raise InputError(f"uniform_speed={setup.uniform_speed!r} shortens the cable to "
                         f"zero before {duration!r} s")
    trajectory = simulate_constant_speed(setup.x0, duration, setup.uniform_speed, g=setup.g,
                                         dt=setup.dt, record_every=every)
    return trajectory_frame(trajectory)


def uniform_lengthening(setup: PaperSetup) -> pd.DataFrame:
    """Figs. 2-4: ``r = r0 + uniform_speed t`` over ``uniform_duration``; see
    :func:`trajectory_frame` for the columns."""
    return _uniform(setup, setup.uniform_duration, setup.uniform_every)


def extended_period(setup: PaperSetup) -> pd.DataFrame:
    """The same uniform law over ``extended_duration``; columns of :func:`trajectory_frame`."""
    return _uniform(setup, setup.extended_duration, setup.extended_every)


def impulse_period(setup: PaperSetup) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Fig. 6: one full period of the run ``fig6_pair``, recorded every step.

    Returns
    -------
    period : pandas.DataFrame
        Columns of :func:`trajectory_frame` from t = 0 to the second turning point.
    events : pandas.DataFrame
        Columns ``kind`` ('bottom' or 'turn') and ``t`` (s) of the events in that period.
    """
    p_pull, p_let = setup.fig6_pair
    guess = 2.0 * math.pi * math.sqrt(setup.r0 / setup.g)  # small-angle period, s
    horizon = setup.dt * math.ceil(2.0 * guess / setup.dt)
    trajectory = simulate_heuristic(setup.x0, horizon, p_pull, p_let, g=setup.g, dt=setup.dt)
    if trajectory.t_turn.size < 2:
        raise InputError(f"no full period within {horizon:.3g} s for fig6_pair={setup.fig6_pair}")
    t_end = trajectory.t_turn[1]
    frame = trajectory_frame(trajectory)
    period = frame[frame["t"] <= t_end + setup.dt].reset_index(drop=True)
    period.attrs.update(frame.attrs)
    kinds = ["bottom"] * trajectory.t_bottom.size + ["turn"] * trajectory.t_turn.size
    events = pd.DataFrame({"kind": kinds,
                           "t": np.concatenate([trajectory.t_bottom, trajectory.t_turn])})
    events = events[events["t"] <= t_end].sort_values("t").reset_index(drop=True)
    return period, events


def impulse_runs(setup: PaperSetup, pairs=FIG7_PAIRS) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Fig. 7: impulse runs over ``impulse_horizon``, and uniform lengthening at their mean rate.

    Returns
    -------
    runs : pandas.DataFrame
        Long format: ``p_pull, p_let, t, theta, omega, r, u`` every ``impulse_every`` steps.
    uniform : pandas.DataFrame
        Columns of :func:`trajectory_frame` for ``r = r0 + rate t`` with ``rate`` the mean
        of ``(r(T) - r(0)) / T`` over the runs (stored in ``uniform.attrs['rate']``, m/s).
    """
    frames, failures = [], []
    for p_pull, p_let in pairs:
        trajectory = simulate_heuristic(setup.x0, setup.impulse_horizon, p_pull, p_let,
                                        g=setup.g, dt=setup.dt,
                                        record_every=setup.impulse_every)
        frame = trajectory_frame(trajectory).drop(columns=["x", "y"])
        if not trajectory.success:
            failures.append(f"({p_pull}, {p_let}): {trajectory.message}")
        frame.insert(0, "p_let", p_let)
        frame.insert(0, "p_pull", p_pull)
        frames.append(frame)
    runs = pd.concat(frames, ignore_index=True)
    runs.attrs.update(success=not failures, message="; ".join(failures) or "ok")
    final_r = runs.groupby(["p_pull", "p_let"])["r"].last()
    rate = float(np.mean((final_r - setup.r0) / setup.impulse_horizon))
    uniform_setup = replace(setup, uniform_speed=rate)
    uniform = _uniform(uniform_setup, setup.impulse_horizon, setup.impulse_every)
    uniform.attrs["rate"] = rate
    return runs, uniform


def energy_map_grid(setup: PaperSetup) -> pd.DataFrame:
    """Fig. 8: ``E(map_horizon)/E(0)`` on a ``grid x grid`` mesh of [0, 1]^2 phases;
    columns ``p_pull, p_let, energy_ratio``."""
    phases = np.linspace(0.0, 1.0, setup.grid)
    return energy_map(phases, phases, setup.x0, setup.map_horizon, g=setup.g, dt=setup.dt)


def _first_crossing(t: np.ndarray, ratio: np.ndarray, r: np.ndarray) -> tuple[float, float]:
    """Time and length where ``ratio`` first exceeds 1 (linear between samples); NaN if
    it never does."""
    above = np.flatnonzero(ratio > 1.0)
    if above.size == 0:
        return math.nan, math.nan
    i = int(above[0])
    if i == 0:
        return float(t[0]), float(r[0])
    w = (1.0 - ratio[i - 1]) / (ratio[i] - ratio[i - 1])
    return float(t[i - 1] + w * (t[i] - t[i - 1])), float(r[i - 1] + w * (r[i] - r[i - 1]))


def over_the_top(setup: PaperSetup, variants=OVER_THE_TOP) -> tuple[pd.DataFrame, pd.DataFrame]:
    """The heuristic ``fig6_pair`` with longer impulses or faster speeds: does it go round?

    Each variant runs over ``impulse_horizon`` from the setup's initial state, recorded
    every step to find the first time the angular energy reaches the top,
    ``E / (2 g r) > 1`` (linear between steps), and the first full turn (``|theta| > pi``).
    After the turn there are no bottom crossings or turning points left to time the
    impulses by (rule 1 of :mod:`models.heuristic`), so the cable stays put and the mass
    keeps going round.

    Returns
    -------
    runs : pandas.DataFrame
        Long format: ``run, t, theta, omega, r, u, x, y, energy_to_top`` (``E/(2 g r)``)
        every ``impulse_every`` steps; theta is not wrapped.
    summary : pandas.DataFrame
        One row per variant: ``run, pull_speed, let_speed, impulse_duration, crossed,
        t_cross, r_cross`` (s, m; where ``E/(2 g r)`` first exceeds 1), ``t_first_turn``
        (s), ``max_energy_to_top``, ``success``.
    """
    p_pull, p_let = setup.fig6_pair
    frames, rows = [], []
    for label, pull, let, impulse in variants:
        run = simulate_heuristic(setup.x0, setup.impulse_horizon, p_pull, p_let, g=setup.g,
                                 pull_speed=pull, let_speed=let, impulse_duration=impulse,
                                 dt=setup.dt)
        to_top = angular_energy(run.theta, run.omega, run.r, setup.g) / (2 * setup.g * run.r)
        t_cross, r_cross = _first_crossing(run.t, to_top, run.r)
        turned = np.flatnonzero(np.abs(run.theta) > math.pi)
        rows.append({"run": label, "pull_speed": pull, "let_speed": let,
                     "impulse_duration": impulse, "crossed": bool(np.isfinite(t_cross)),
                     "t_cross": t_cross, "r_cross": r_cross,
                     "t_first_turn": float(run.t[turned[0]]) if turned.size else math.nan,
                     "max_energy_to_top": float(np.max(to_top)),
                     "success": bool(run.success)})
        keep = slice(None, None, setup.impulse_every)
        frame = trajectory_frame(run).iloc[keep].assign(energy_to_top=to_top[keep])
        frame.insert(0, "run", label)
        frames.append(frame)
    runs = pd.concat(frames, ignore_index=True)
    summary = pd.DataFrame(rows)
    runs.attrs.update(success=bool(summary["success"].all()),
                      message="ok" if summary["success"].all() else "a run failed")
    return runs, summary
