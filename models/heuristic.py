"""The paper's impulse heuristic (docs/MODEL.md §2): one pull-in and one let-out impulse per
quarter.

Rule, with the clarifications this implementation makes:

1. Phase convention: a number in [0, 1], 0 at the bottom (theta = 0), 1 at an extreme
   (omega = 0), mirror-symmetric. A quarter-oscillation runs from one event (bottom
   crossing or turning point, located during the integration) to the next. An upswing
   quarter starts at a bottom crossing, a downswing quarter at a turning point.
2. The first quarter starts at t = 0 from the given state. It is a downswing when the
   mass is at an extreme (omega(0) = 0, theta(0) != 0) or moving towards the bottom
   (theta omega < 0), an upswing otherwise. Its duration is predicted as the
   small-angle value Q = pi/2 sqrt(r(0)/g).
3. Every later quarter's duration Q is predicted as the measured duration of the previous
   quarter: the time between the last two events (for the first event: its time, t = 0
   being the start of the first quarter).
4. In an upswing quarter starting at the bottom crossing t_b, the pull-in impulse
   (u = -pull_speed, default 0.4 m/s, for impulse_duration, default 0.1 s) is scheduled at
   t_b + p_pull Q and the let-out impulse (u = +let_speed, default 0.8 m/s) at
   t_b + p_let Q. In a downswing quarter starting at the turning point t_e they are
   scheduled at t_e + (1 - p_pull) Q and t_e + (1 - p_let) Q.
5. Fixed-step simulator: an impulse starts at the first step boundary at or after its
   scheduled time and lasts round(impulse_duration / dt) steps, so u is constant over
   every RK4 step and the start is late by less than one step.
6. An impulse still pending when its quarter ends (the next event comes first) fires at
   that event (fixed step: at the first step boundary after it). Every quarter thus gets
   exactly one pull and one let: net lengthening 4 (0.08 - 0.04) = 0.16 m per cycle.
7. Overlapping impulses add their speeds.
8. On a rig (docs/MODEL.md §1) the swing is damped (``damping`` b, 1/s; ``drag`` k, 1/m)
   and the winch may have a finite acceleration ``max_acceleration`` (m/s^2, reference
   implementation only). The rule's speed is then the winch's command, which the cable
   follows at its greatest acceleration (a slew-rate limit): an impulse of speed U and
   duration D becomes a trapezoid, a ramp of U / a_max, a plateau at U and a ramp back
   from the command's end, so its travel U D is kept. When D < U / a_max the ramp is cut
   at a_max D (a triangle, with less travel); overlapping impulses are followed as their
   sum, never faster than a_max.

Three implementations: :func:`simulate_heuristic` uses the fast fixed-step kernel of
:mod:`models.fastsim` (RK4 at dt); :func:`energy_map` by default the kernel of
:mod:`models.fastmap` (the same law and start grid, sixth-order steps of up to 50 ms that
never straddle a switch; ``method="rk4"`` is the 1-ms RK4 path);
:func:`simulate_heuristic_reference` integrates
segment by segment between switches with scipy's DOP853 (the integrator of
:mod:`models.reference`), with events located exactly by root finding and impulses
started at their exact scheduled times (or, with ``start_grid``, at the same step
boundaries as the fast simulator, which isolates the integration error from the
quantisation of the starts).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pandas as pd
from scipy.integrate import solve_ivp

from models.checks import (
    InputError,
    check_angle,
    check_finite,
    check_phase,
    check_positive,
    whole_steps,
)
from models.dynamics import G, angular_energy, check_losses, rhs_scalar
from models.fastmap import final_states
from models.fastsim import LAW_IMPULSE, simulate_batch
from models.reference import Trajectory

__all__ = [
    "simulate_heuristic",
    "energy_map",
    "simulate_heuristic_reference",
    "impulse_law_row",
]


def impulse_law_row(
    p_pull: float,
    p_let: float,
    *,
    pull_speed: float = 0.4,
    let_speed: float = 0.8,
    impulse_duration: float = 0.1,
    dt: float = 1e-3,
) -> np.ndarray:
    """Parameter row of ``models.fastsim.LAW_IMPULSE`` after checking every value.

    Returns
    -------
    ndarray, shape (5,)
        ``[p_pull, p_let, pull_speed (m/s), let_speed (m/s), impulse steps]``.
    """
    row = [check_phase("p_pull", p_pull), check_phase("p_let", p_let),
           check_positive("pull_speed", pull_speed), check_positive("let_speed", let_speed)]
    duration = check_positive("impulse_duration", impulse_duration)
    dt = check_positive("dt", dt)
    steps = whole_steps("impulse_duration", duration, dt)
    return np.array([*row, float(steps)])


def simulate_heuristic(
    x0,
    duration: float,
    p_pull: float = 0.05,
    p_let: float = 0.95,
    *,
    g: float = G,
    pull_speed: float = 0.4,
    let_speed: float = 0.8,
    impulse_duration: float = 0.1,
    dt: float = 1e-3,
    record_every: int = 1,
    damping: float = 0.0,
    drag: float = 0.0,
) -> Trajectory:
    """Run the impulse heuristic with the fast RK4 simulator.

    The pendulum's arguments ``x0``, ``duration``, ``g``, ``dt``, ``record_every``,
    ``damping`` and ``drag`` are those of :func:`models.fastsim.simulate_constant_speed`.

    Parameters
    ----------
    p_pull, p_let : float
        Phases in [0, 1] at which the pull-in and the let-out impulses start.
    pull_speed, let_speed : float
        Cable speeds of the impulses, m/s (pull-in at ``-pull_speed``).
    impulse_duration : float
        Duration of each impulse, s (a multiple of ``dt``).

    Returns
    -------
    Trajectory
        ``u[k]`` is the mean speed over ``[t_k, t_k + dt record_every)`` (exactly the
        step's speed with ``record_every = 1``); events in ``t_bottom``, ``t_turn``.
    """
    row = impulse_law_row(p_pull, p_let, pull_speed=pull_speed, let_speed=let_speed,
                          impulse_duration=impulse_duration, dt=dt)
    if isinstance(record_every, bool) or not isinstance(record_every, int) or record_every < 1:
        raise InputError(f"record_every must be an integer >= 1, got {record_every!r}")
    batch = simulate_batch(x0, duration, LAW_IMPULSE, row, g=g, dt=dt,
                           record_every=record_every, damping=damping, drag=drag)
    return batch.trajectory(0)


def energy_map(
    p_pull,
    p_let,
    x0,
    duration: float = 300.0,
    *,
    g: float = G,
    pull_speed: float = 0.4,
    let_speed: float = 0.8,
    impulse_duration: float = 0.1,
    dt: float = 1e-3,
    method: str = "aligned",
    max_step: float = 0.05,
    damping: float = 0.0,
    drag: float = 0.0,
) -> pd.DataFrame:
    """Energy gain ``E(T)/E(0)`` of the heuristic over a grid of phases (paper fig. 8).

    Parameters
    ----------
    p_pull, p_let : array_like, 1-D
        Phases of the pull-in and of the let-out impulse; the map covers their outer
        product, all in one parallel kernel call.
    x0 : array_like, shape (3,)
        Initial ``[theta (rad), omega (rad/s), r (m)]``, the same for every cell.
    duration : float
        Horizon T, s.
    g, pull_speed, let_speed, impulse_duration
        As in :func:`simulate_heuristic`.
    dt : float
        Start grid of the impulses, s (rule 5), and the RK4 step of ``method="rk4"``.
    method : {"aligned", "rk4"}
        ``aligned``: :func:`models.fastmap.final_states`, sixth-order steps of at most
        ``max_step`` aligned with the switches; ``rk4``: the fixed-step RK4 kernel of
        :func:`models.fastsim.simulate_batch` at ``dt`` (the reference path). Both start
        the impulses on the same ticks; their 41 x 41 maps of 300 s agree to 4.2e-10
        (:mod:`models.fastmap`).
    max_step : float
        Longest step of ``aligned``, s; a multiple of ``dt``.
    damping, drag : float
        The rig's linear damping b (1/s) and quadratic drag k (1/m), >= 0; a rig with
        losses runs on ``method="rk4"`` (the aligned sixth-order kernel is the ideal
        model's).

    Returns
    -------
    pandas.DataFrame
        Columns ``p_pull, p_let, energy_ratio`` (angular energy of
        :func:`models.dynamics.angular_energy` at T over its value at 0), one row per
        cell, ``p_pull`` varying slowest.
    """
    pulls = np.asarray(p_pull, dtype=float)
    lets = np.asarray(p_let, dtype=float)
    if pulls.ndim != 1 or lets.ndim != 1 or pulls.size == 0 or lets.size == 0:
        raise InputError(f"p_pull and p_let must be non-empty 1-D arrays, "
                         f"got shapes {pulls.shape}, {lets.shape}")
    grid_pull, grid_let = (a.ravel() for a in np.meshgrid(pulls, lets, indexing="ij"))
    rows = np.array([impulse_law_row(a, b, pull_speed=pull_speed, let_speed=let_speed,
                                     impulse_duration=impulse_duration, dt=dt)
                     for a, b in zip(grid_pull, grid_let, strict=True)])
    state = np.asarray(x0, dtype=float)
    if state.shape != (3,):
        raise InputError(f"x0 must be one state [theta, omega, r], got shape {state.shape}")
    energy0 = angular_energy(*state, g)
    if not energy0 > 0:
        raise InputError(f"x0={state.tolist()!r} has no angular energy: the ratio is undefined")
    damping, drag = check_losses(damping, drag)
    if (damping or drag) and method != "rk4":
        raise InputError(f"method={method!r} integrates the ideal model only; damping="
                         f"{damping!r} and drag={drag!r} need method='rk4'")
    states = np.tile(state, (rows.shape[0], 1))
    final, failed = _final_states(states, duration, rows, g, dt, method, max_step,
                                  damping, drag)
    theta, omega, r = final.T
    ratio = angular_energy(theta, omega, r, g) / energy0
    ratio = np.where(failed, np.nan, ratio)
    return pd.DataFrame({"p_pull": grid_pull, "p_let": grid_let, "energy_ratio": ratio})


def _final_states(states, duration, rows, g, dt, method, max_step, damping, drag):
    if method == "rk4":
        batch = simulate_batch(states, duration, LAW_IMPULSE, rows, g=g, dt=dt,
                               record_every=0, event_capacity=0, damping=damping, drag=drag)
        return batch.final, batch.law_failed
    if method != "aligned":
        raise InputError(f"method must be 'aligned' or 'rk4', got {method!r}")
    ticks = whole_steps("max_step", check_positive("max_step", max_step), dt)
    return final_states(states, duration, LAW_IMPULSE, rows, g=g, dt=dt, max_ticks=ticks)


# ----------------------------------------------------------- adaptive reference version
@dataclass
class _Impulse:
    start: float  # s
    end: float  # s
    speed: float  # m/s, added to the cable speed while active
    quarter: int


@dataclass
class _Schedule:
    """Working state of the reference heuristic (local to one run)."""

    row: np.ndarray
    duration: float
    start_grid: float | None
    quarter: int = 0
    last_event: float = 0.0
    impulses: list[_Impulse] = field(default_factory=list)

    def snap(self, t: float) -> float:
        """First allowed start time at or after ``t``, s."""
        return t if self.start_grid is None else math.ceil(t / self.start_grid) * self.start_grid

    def plan_quarter(self, t_start: float, upswing: bool, quarter_duration: float) -> None:
        p_pull, p_let, pull_speed, let_speed, _ = self.row
        for phase, speed in ((p_pull, -pull_speed), (p_let, let_speed)):
            offset = phase if upswing else 1.0 - phase
            start = self.snap(t_start + offset * quarter_duration)
            self.impulses.append(_Impulse(start, start + self.duration, speed, self.quarter))

    def on_event(self, t_event: float, bottom: bool) -> None:
        """Fire what is still pending in the ending quarter, then plan the next one."""
        for impulse in self.impulses:
            if impulse.quarter == self.quarter and impulse.start > t_event:
                impulse.start = self.snap(t_event)
                impulse.end = impulse.start + self.duration
        measured = t_event - self.last_event
        self.last_event = t_event
        self.quarter += 1
        self.plan_quarter(t_event, upswing=bottom, quarter_duration=measured)

    def speed_and_next_switch(self, t: float, t_end: float) -> tuple[float, float]:
        """Cable speed on ``[t, next switch)`` and the next switch time, s."""
        self.impulses = [imp for imp in self.impulses if imp.end > t]
        speed = sum(imp.speed for imp in self.impulses if imp.start <= t)
        switches = [imp.start for imp in self.impulses if imp.start > t]
        switches += [imp.end for imp in self.impulses if imp.start <= t]
        return speed, min([t_end, *switches])


def _next_crossing_directions(theta: float, omega: float) -> list[float]:
    # direction of the next theta = 0 and the next omega = 0 crossing
    bottom = -math.copysign(1.0, theta) if theta != 0 else -math.copysign(1.0, omega)
    turn = -math.copysign(1.0, omega) if omega != 0 else math.copysign(1.0, theta)
    return [bottom, turn]


def _segment(x, t0, t1, motion, directions, samples, rig, rtol, atol):
    """DOP853 from t0 to t1 at cable speed ``u0 + a (t - t0)``, ``motion = (u0, a)``,
    stopping at the next bottom or turning point; ``rig = (g, damping, drag)``."""
    speed, accel = motion
    g, damping, drag = rig

    def bottom(t, y):
        return y[0]

    def turn(t, y):
        return y[1]

    for event, direction in zip((bottom, turn), directions, strict=True):
        event.terminal, event.direction = True, direction
    # the samples in [t0, t1), then t1 itself for the end state
    inside = np.append(samples[(samples >= t0) & (samples < t1)], t1)
    if accel == 0.0:
        def rhs(t, y):
            return rhs_scalar(y, speed, g, False, damping, drag)
    else:
        def rhs(t, y):
            return rhs_scalar(y, speed + accel * (t - t0), g, False, damping, drag)
    return solve_ivp(rhs, (t0, t1), x, method="DOP853", t_eval=inside, rtol=rtol,
                     atol=atol, events=(bottom, turn))


def simulate_heuristic_reference(
    x0,
    duration: float,
    p_pull: float = 0.05,
    p_let: float = 0.95,
    *,
    g: float = G,
    pull_speed: float = 0.4,
    let_speed: float = 0.8,
    impulse_duration: float = 0.1,
    start_grid: float | None = None,
    t_eval: np.ndarray | None = None,
    rtol: float = 1e-12,
    atol: float = 1e-12,
    damping: float = 0.0,
    drag: float = 0.0,
    max_acceleration: float = math.inf,
) -> Trajectory:
    """The impulse heuristic integrated adaptively (DOP853), segment by segment.

    Parameters
    ----------
    x0, duration, p_pull, p_let, g, pull_speed, let_speed, impulse_duration
        As in :func:`simulate_heuristic`.
    start_grid : float, optional
        If given (s), impulses start at the first multiple of it at or after their
        scheduled time, as in the fixed-step simulator with ``dt = start_grid``; default:
        exactly at the scheduled time (and exactly at the event for a pending impulse).
    t_eval : ndarray, optional
        Output times, s; default: every 1 ms.
    rtol, atol : float
        Tolerances of DOP853.
    damping, drag : float
        The rig's linear damping b (1/s) and quadratic drag k (1/m), >= 0.
    max_acceleration : float
        The winch's greatest acceleration a_max, m/s^2 (> 0; inf: the speed jumps). A
        finite one turns each impulse into a trapezoid (rule 8).

    Returns
    -------
    Trajectory
        ``u`` at a sample is the speed in force just after it.
    """
    x = np.asarray(x0, dtype=float)
    if x.shape != (3,):
        raise InputError(f"x0 must be [theta, omega, r], got shape {x.shape}")
    theta0, omega0, r0 = x.tolist()
    check_angle("theta(0)", theta0)
    check_finite("omega(0)", omega0)
    check_positive("r(0)", r0)
    duration = check_positive("duration", duration)
    # dt=impulse_duration: checks the values only (the reference has no step)
    row = impulse_law_row(p_pull, p_let, pull_speed=pull_speed, let_speed=let_speed,
                          impulse_duration=impulse_duration, dt=impulse_duration)
    grid = None if start_grid is None else check_positive("start_grid", start_grid)
    damping, drag = check_losses(damping, drag)
    a_max = check_positive("max_acceleration", max_acceleration, allow_inf=True)
    samples = (np.linspace(0.0, duration, int(round(duration / 1e-3)) + 1) if t_eval is None
               else np.asarray(t_eval, dtype=float))
    schedule = _Schedule(row, float(impulse_duration), grid)
    at_extreme = x[1] == 0 and x[0] != 0
    schedule.plan_quarter(0.0, upswing=not (x[0] * x[1] < 0 or at_extreme),
                          quarter_duration=0.5 * math.pi * math.sqrt(x[2] / g))
    return _integrate_schedule(x, duration, schedule, samples, (g, damping, drag), a_max,
                               rtol, atol)


def _winch_motion(speed: float, command: float, t: float, t_next: float, a_max: float):
    """The cable's ``(u0, a)`` from t on and the time its ramp ends (or ``t_next``): it
    moves towards the command at ``a_max`` and holds it once reached."""
    gap = command - speed
    if gap == 0.0 or math.isinf(a_max):
        return (command, 0.0), t_next
    return (speed, math.copysign(a_max, gap)), min(t_next, t + abs(gap) / a_max)


def _integrate_schedule(x, duration, schedule, samples, rig, a_max, rtol, atol) -> Trajectory:
    directions = _next_crossing_directions(x[0], x[1])
    t, events = 0.0, ([], [])
    out_t, out_x, out_u = [], [], []
    cable = 0.0  # the cable's speed, m/s (the winch starts at rest)
    while t < duration:
        command, t_switch = schedule.speed_and_next_switch(t, duration)
        (speed, accel), t_next = _winch_motion(cable, command, t, t_switch, a_max)
        if not t_next > t:  # a ramp shorter than t's resolution: the command is reached
            cable = command
            continue
        sol = _segment(x, t, t_next, (speed, accel), directions, samples, rig, rtol, atol)
        if not sol.success:
            return _trajectory(out_t, out_x, out_u, events, False, str(sol.message))
        reached = sol.status == 0
        sampled = np.asarray(sol.t, dtype=float)  # an event before any sample gives []
        states = np.asarray(sol.y, dtype=float).reshape(3, sampled.size)
        kept = sampled.size - 1 if reached else sampled.size  # t1 starts the next segment
        out_t.append(sampled[:kept])
        out_x.append(states[:, :kept])
        out_u.append(speed + accel * (sampled[:kept] - t))
        if not reached:  # a terminal event: a quarter ends
            kind = 0 if sol.t_events[0].size else 1
            t_event = float(sol.t_events[kind][0])
            cable = speed + accel * (t_event - t)
            t, x = t_event, sol.y_events[kind][0]
            events[kind].append(t)
            directions[kind] = -directions[kind]
            schedule.on_event(t, bottom=kind == 0)
        else:
            ramp_done = accel != 0.0 and t_next < t_switch
            cable = command if (accel == 0.0 or ramp_done) else speed + accel * (t_next - t)
            t, x = t_next, states[:, -1]
    if samples.size and np.isclose(samples[-1], duration):
        out_t.append(np.array([duration]))
        out_x.append(x[:, None])
        out_u.append(np.array([cable]))
    return _trajectory(out_t, out_x, out_u, events, True, "integration successful")


def _trajectory(out_t, out_x, out_u, events, success, message) -> Trajectory:
    y = np.concatenate(out_x, axis=1) if out_x else np.zeros((3, 0))
    return Trajectory(
        t=np.concatenate(out_t) if out_t else np.zeros(0), theta=y[0], omega=y[1], r=y[2],
        u=np.concatenate(out_u) if out_u else np.zeros(0),
        t_bottom=np.array(events[0]), t_turn=np.array(events[1]),
        success=success, message=message,
    )
