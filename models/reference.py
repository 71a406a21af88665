"""Reference simulator: scipy's adaptive DOP853 at tight tolerances, with event location.

This is the independent integrator against which the fast fixed-step simulator and every
optimal-control solution are checked. Events: bottom crossings (theta = 0) and turning
points (omega = 0), located by scipy's root finding on the dense output.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from scipy.integrate import solve_ivp

from models.checks import InputError, check_finite, check_positive
from models.dynamics import G, amplitude_from_energy, angular_energy, check_losses, rhs_scalar

__all__ = ["Trajectory", "simulate_reference", "simulate_piecewise_constant"]

CableSpeed = Callable[[float, np.ndarray], float]


@dataclass(frozen=True)
class Trajectory:
    """A simulated trajectory, sampled at ``t``.

    Attributes
    ----------
    t : ndarray, shape (n,)
        Sample times, s.
    theta, omega, r, u : ndarray, shape (n,)
        Angle (rad), angular velocity (rad/s), cable length (m) and cable speed (m/s).
    t_bottom, t_turn : ndarray
        Times of bottom crossings (theta = 0) and turning points (omega = 0), s.
    x_turn : ndarray, shape (3, len(t_turn))
        The state ``[theta, omega, r]`` at each turning point (where the cable tension and
        ``|theta|`` have their extremes between jumps of u).
    success : bool
    message : str
    """

    t: np.ndarray
    theta: np.ndarray
    omega: np.ndarray
    r: np.ndarray
    u: np.ndarray
    t_bottom: np.ndarray
    t_turn: np.ndarray
    success: bool = True
    message: str = ""
    x_turn: np.ndarray = field(default_factory=lambda: np.empty((3, 0)))

    def gain(self, g: float = G) -> float:
        """E(t_end)/E(t_0): the angular energy ``r^2 omega^2 / 2 + g r (1 - cos theta)``
        (per unit mass) at the last sample over that at the first."""
        first, last = (angular_energy(self.theta[k], self.omega[k], self.r[k], g)
                       for k in (0, -1))
        return float(last / first)


def _bottom(t, x, *args):
    return x[0]


def _turn(t, x, *args):
    return x[1]


def _check_state(x0) -> np.ndarray:
    x0 = np.asarray(x0, dtype=float)
    if x0.shape != (3,):
        raise InputError(f"x0 must be [theta, omega, r], got shape {x0.shape}")
    theta, omega, r = x0.tolist()  # plain floats, so messages read "-2.0"
    check_finite("theta(0)", theta)
    check_finite("omega(0)", omega)
    check_positive("r(0)", r)
    return x0


def simulate_reference(
    x0,
    t_span: tuple[float, float],
    cable_speed: float | CableSpeed = 0.0,
    *,
    g: float = G,
    small_angle: bool = False,
    t_eval: np.ndarray | None = None,
    rtol: float = 1e-12,
    atol: float = 1e-12,
    damping: float = 0.0,
    drag: float = 0.0,
) -> Trajectory:
    """Integrate the pendulum with a smooth cable-speed law ``u(t, x)``.

    Parameters
    ----------
    x0 : array_like, shape (3,)
        Initial ``[theta (rad), omega (rad/s), r (m)]``.
    t_span : (float, float)
        Start and end time, s.
    cable_speed : float or callable
        Constant cable speed r' (m/s), or ``u(t, x)``. A discontinuous law should go
        through :func:`simulate_piecewise_constant` instead, which restarts at each jump.
    g : float
        Gravity, m/s^2.
    small_angle : bool
        Integrate the linearised model (``sin theta -> theta``).
    t_eval : ndarray, optional
        Output times, s; default: the solver's own steps.
    rtol, atol : float
        Tolerances of DOP853.
    damping, drag : float
        Linear damping b (1/s) and quadratic drag k (1/m), >= 0; 0 is the ideal model.

    Returns
    -------
    Trajectory
    """
    x0 = _check_state(x0)
    damping, drag = check_losses(damping, drag)
    if callable(cable_speed):
        law = cable_speed
    else:
        speed = check_finite("cable_speed", cable_speed)

        def law(t, x):
            return speed

    def rhs(t, x):
        return rhs_scalar(x, law(t, x), g, small_angle, damping, drag)

    sol = solve_ivp(
        rhs, t_span, x0, method="DOP853", t_eval=t_eval, rtol=rtol, atol=atol,
        events=(_bottom, _turn),
    )
    u = np.array([law(t, x) for t, x in zip(sol.t, sol.y.T, strict=True)])
    return Trajectory(
        t=sol.t, theta=sol.y[0], omega=sol.y[1], r=sol.y[2], u=u,
        t_bottom=sol.t_events[0], t_turn=sol.t_events[1],
        success=bool(sol.success), message=str(sol.message),
    )


def _swing_atol(x: np.ndarray, g: float) -> np.ndarray:
    """Absolute tolerances ``(theta, omega, r)`` at the scale of the initial swing."""
    theta, omega, r = (float(v) for v in x)
    amplitude = float(amplitude_from_energy(angular_energy(theta, omega, r, g), r, g))
    scale = min(1.0, amplitude) if amplitude > 0 else 1.0  # NaN (over the top): 1
    return 1e-12 * np.array([scale, scale * math.sqrt(g / r), 1.0])


def simulate_piecewise_constant(
    t_grid: np.ndarray,
    u: np.ndarray,
    x0,
    *,
    g: float = G,
    rtol: float = 1e-11,
    atol: float | None = None,
    samples_per_interval: int = 1,
    acceleration: np.ndarray | None = None,
    damping: float = 0.0,
    drag: float = 0.0,
) -> Trajectory:
    """Integrate a piecewise-constant cable speed (or acceleration), restarting the solver
    at every switch.

    Parameters
    ----------
    t_grid : ndarray, shape (N + 1,)
        Mesh times, s; ``u[k]`` holds on ``[t_grid[k], t_grid[k + 1])``.
    u : ndarray, shape (N,)
        Cable speed on each interval, m/s (with ``acceleration``: its value at the
        interval's start).
    x0 : array_like, shape (3,)
        Initial state.
    rtol, atol : float
        DOP853's tolerances. The default ``atol`` is 1e-12 scaled, for theta and omega, by
        the initial swing's amplitude when it is below 1 rad (and by ``sqrt(g / r(0))`` for
        omega): a fixed 1e-12 rad would be a relative error of 1e-3 on a 1e-9 rad swing.
    samples_per_interval : int
        Output points per interval (1: the mesh points only).
    acceleration : ndarray, shape (N,), optional
        Cable acceleration ``r''`` on each interval, m/s^2, for a winch with a finite
        acceleration: ``u(t) = u[k] + acceleration[k] (t - t_grid[k])`` there. Default:
        zero (the speed jumps between intervals).
    damping, drag : float
        Linear damping b (1/s) and quadratic drag k (1/m), >= 0.

    Returns
    -------
    Trajectory
        Sampled at the mesh (refined ``samples_per_interval`` times); ``u`` at a sample is
        the speed just after it (the last sample: the speed at the end).
    """
    t_grid, u, accel, x, atol, damping, drag = _piecewise_inputs(
        t_grid, u, x0, g, atol, acceleration, damping, drag)
    m = samples_per_interval
    times, states, speeds = [t_grid[:1]], [x[:, None]], [u[:1]]
    bottoms, turns, turn_states = [], [], []
    ok, message = True, "integration successful"
    for k, speed in enumerate(u):
        t0, t1 = t_grid[k], t_grid[k + 1]
        if not t1 > t0:  # an arc of zero duration (switching-time solutions have them)
            continue
        # strictly increasing, as solve_ivp needs: on an interval a few ulps of t long
        # (a collapsed arc) the samples would repeat
        sample = np.unique(np.linspace(t0, t1, m + 1)[1:])
        sol = solve_ivp(
            _interval_rhs(speed, accel[k], t0, g, damping, drag), (t0, t1), x,
            method="DOP853", t_eval=sample, rtol=rtol, atol=atol, events=(_bottom, _turn),
        )
        if not sol.success:
            ok, message = False, f"interval {k}: {sol.message}"
            break
        x = sol.y[:, -1]
        times.append(sol.t)
        states.append(sol.y)
        speeds.append(speed + accel[k] * (sol.t - t0))
        if accel[k] == 0.0:  # the speed jumps at t1: the end sample holds the next one
            speeds[-1][-1] = u[min(k + 1, u.size - 1)]
        bottoms.append(sol.t_events[0])
        turns.append(sol.t_events[1])
        turn_states.append(sol.y_events[1].reshape(-1, 3))
    y = np.concatenate(states, axis=1)
    t_turn, x_turn = _unique_events(turns, turn_states)
    return Trajectory(
        t=np.concatenate(times), theta=y[0], omega=y[1], r=y[2], u=np.concatenate(speeds),
        t_bottom=_unique_events(bottoms), t_turn=t_turn, success=ok, message=message,
        x_turn=x_turn,
    )


def _piecewise_inputs(t_grid, u, x0, g, atol, acceleration, damping, drag):
    """The checked arguments of :func:`simulate_piecewise_constant`: ``(t_grid, u, accel,
    x0, atol, damping, drag)`` as floats and arrays, ``atol`` defaulted to the swing's."""
    t_grid = np.asarray(t_grid, dtype=float)
    u = np.asarray(u, dtype=float)
    if t_grid.ndim != 1 or u.shape != (t_grid.size - 1,):
        raise InputError(f"u must have one value per interval: {u.shape} vs {t_grid.size - 1}")
    if not np.all(np.isfinite(u)):
        raise InputError("u must be finite")
    accel = np.zeros_like(u) if acceleration is None else np.asarray(acceleration, float)
    if accel.shape != u.shape or not np.all(np.isfinite(accel)):
        raise InputError(f"acceleration must be finite with one value per interval, "
                         f"got shape {accel.shape}")
    damping, drag = check_losses(damping, drag)
    x = _check_state(x0)
    if atol is None:
        atol = _swing_atol(x, g)
    return t_grid, u, accel, x, atol, damping, drag


def _interval_rhs(speed, accel, t0, g, damping, drag):
    """``x' = f(x, u(t))`` on one interval, ``u(t) = speed + accel (t - t0)``."""
    if accel == 0.0:  # the ideal model's interval: u constant, no time arithmetic
        return lambda t, y: rhs_scalar(y, speed, g, False, damping, drag)
    return lambda t, y: rhs_scalar(y, speed + accel * (t - t0), g, False, damping, drag)


def _unique_events(chunks: list[np.ndarray], states: list[np.ndarray] | None = None):
    """Event times in order, each once (an event exactly on a mesh point is reported by
    both neighbouring intervals); with ``states``, also the states there, shape (3, n)."""
    events = np.concatenate(chunks) if chunks else np.empty(0)
    order = np.argsort(events, kind="stable")
    events = events[order]
    keep = np.concatenate([[True], np.diff(events) > 1e-9]) if events.size else \
        np.zeros(0, dtype=bool)
    if states is None:
        return events[keep]
    rows = np.concatenate(states, axis=0) if states else np.empty((0, 3))
    return events[keep], rows[order][keep].T
