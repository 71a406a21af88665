"""A rig in closed loop: it senses its swing, a law sets the winch, the winch moves the cable
(numba), and the DOP853 reference that replays the cable command the rig realised.

The rig (docs/MODEL.md §6)
--------------------------
- Dynamics with losses: ``theta'' = (-2 r' theta' - g sin theta)/r - b theta'
  - k r theta' |theta'|`` (pivot friction b, 1/s; air drag k, 1/m).
- Sensing: the angle only, every ``sample_period`` s, with Gaussian noise of standard
  deviation ``noise`` rad. A bottom is sensed when the sampled angle changes side by more
  than three noise deviations (its time interpolated between the two samples around the
  crossing); a turning point when ``|theta|`` has fallen below its running peak by four
  deviations plus a thousandth of the peak (its time that of the peak, its amplitude the
  peak). These are the paper's two events, read from what a rig can read.
- Actuation: a command (a target cable speed) takes effect ``delay`` s after the sample
  that issued it; the winch then changes speed at ``max_acceleration`` (a trapezoid; an
  infinite value jumps). Targets lie in ``{-pull_speed, 0, +let_speed}``, so the speed
  bounds hold by construction, and a law stops the cable before a length bound (braking
  distance included), on the length it knows: the nominal one plus the winch's travel.

The realised command is written as arcs ``(start, u, a)``: on an arc ``r'' = a`` and the
cable speed is ``u + a (t - start)``. The numba kernel integrates ``(theta, omega, r, u)``
by classical RK4 with steps of at most ``max_step`` that never straddle an arc's end, so
:func:`replay_arcs` (DOP853, restarted on every arc) reproduces its final energy to about
1e-8 relative at the default step.

Laws
----
- :class:`ScheduleLaw`: open loop, a timed list of cable speeds (an optimum's arcs).
- :class:`PhaseLaw`: per quarter swing, one switch phase ``s`` looked up at the quarter's
  start from a table over (kind of quarter, time, ln amplitude, ln length); the cable is
  pulled in while the sensed phase ``(2/pi) arcsin(|theta| / A)`` (A the last sensed
  amplitude) is below ``s`` and let out above it, moving on once per quarter (the law of
  :mod:`models.quarter_swing`, played on the sensed state).
- :class:`ImpulseLaw`: the paper's heuristic (:mod:`models.heuristic`) on the sensed events:
  a pull-in and a let-out impulse per quarter at phases timed from the last event with the
  last measured quarter.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np
import pandas as pd
from numba import njit
from scipy.integrate import solve_ivp

from models.checks import InputError, check_finite, check_nonnegative, check_phase, check_positive

__all__ = ["Rig", "ScheduleLaw", "PhaseLaw", "ImpulseLaw", "ClosedLoopRun",
           "simulate_closed_loop", "replay_arcs", "ARC_COLUMNS", "RIG_COLUMNS"]

ARC_COLUMNS = ("start", "duration", "u", "a")
"""Columns of a realised command (s, s, m/s, m/s^2)."""

_LAW_SCHEDULE, _LAW_PHASE, _LAW_IMPULSE = 0, 1, 2
# controller state (one float array per run)
(_SIDE, _PEAK, _T_PEAK, _RISING, _AMP, _KIND, _T_EVENT, _LAST_EVENT, _WINDOW, _SWITCH,
 _TARGET, _PREV_THETA, _PREV_T, _PULL_AT, _LET_AT, _PULL_END, _LET_END, _HIST,
 _QUARTER, _A0, _DECAY, _GUARDED, _T_COMMAND, _RESPONSE) = range(24)
_STATE = 24
_GRID_FIXED = 14  # law grid row: 6 axis entries, 4 law scalars, 2 decay scalars, the taut
# guard and its lead, then the decay curve
_GUARD_SAMPLES = 16  # samples of the guard's angular-rate fit (80 ms at 5 ms)
_GUARD_CONFIRM = 2.0  # samples in a row the guard must see a swing too high (10 ms at 5 ms)
_FORECAST_STEP, _FORECAST_STEPS = 0.01, 300  # the guard's let-out forecast: s, and at most 3 s
_HISTORY = 8192  # samples kept since the last bottom (41 s at 5 ms)
# outputs per run
_OUT_FIELDS = ("theta", "omega", "r", "u", "gain", "min_length", "max_length", "max_speed",
               "min_speed", "max_abs_acceleration", "min_tension", "min_tension_exact",
               "bottoms", "turns", "overflow", "decay_rate")
_NEVER = 1e300


@dataclass(frozen=True)
class Rig:
    """A pendulum rig: its true parameters, its sensor and its winch.

    Attributes
    ----------
    theta0 : float
        Release angle, rad (released at rest).
    length : float
        Cable length at release, m.
    g : float
        Gravity, m/s^2.
    damping, drag : float
        Pivot friction b (1/s) and air drag k (1/m).
    noise : float
        Standard deviation of the sensed angle, rad.
    sample_period : float
        Time between angle samples (and law updates), s.
    delay : float
        Actuation delay from a sample to the winch, s.
    max_acceleration : float
        Winch acceleration bound a_max, m/s^2 (inf: the speed jumps).
    pull_speed, let_speed : float
        Cable speed bounds, m/s (u >= -pull_speed, u <= let_speed).
    min_length, max_length : float
        Cable length bounds, m.
    """

    theta0: float = 0.2
    length: float = 10.0
    g: float = 9.81
    damping: float = 0.0
    drag: float = 0.0
    noise: float = 0.0
    sample_period: float = 0.005
    delay: float = 0.0
    max_acceleration: float = math.inf
    pull_speed: float = 0.4
    let_speed: float = 0.8
    min_length: float = 1.0
    max_length: float = 100.0

    def __post_init__(self) -> None:
        check_finite("theta0", self.theta0)
        if not 0 < abs(self.theta0) < math.pi:
            raise InputError(f"theta0 must lie in (0, pi) in magnitude, got {self.theta0!r}")
        for name in ("length", "g", "sample_period", "pull_speed", "let_speed", "min_length",
                     "max_length"):
            check_positive(name, getattr(self, name))
        for name in ("damping", "drag", "noise", "delay"):
            check_nonnegative(name, getattr(self, name))
        check_positive("max_acceleration", self.max_acceleration, allow_inf=True)
        if not self.min_length <= self.length <= self.max_length:
            raise InputError(f"length must lie in [min_length, max_length] = "
                             f"[{self.min_length!r}, {self.max_length!r}], got {self.length!r}")

    def row(self) -> np.ndarray:
        """The parameters as one float row, in the order of :data:`RIG_COLUMNS`."""
        return np.array([float(getattr(self, name)) for name in RIG_COLUMNS])


RIG_COLUMNS = tuple(f.name for f in fields(Rig))
"""Parameter names of a :class:`Rig`, in the order of :meth:`Rig.row`."""


@dataclass(frozen=True)
class ScheduleLaw:
    """Open loop: cable speed ``speeds[i]`` commanded from ``starts[i]`` (s, m/s)."""

    starts: np.ndarray
    speeds: np.ndarray

    def __post_init__(self) -> None:
        starts, speeds = np.asarray(self.starts, float), np.asarray(self.speeds, float)
        if starts.ndim != 1 or starts.shape != speeds.shape or starts.size == 0:
            raise InputError(f"starts and speeds must be 1-D of one length, got shapes "
                             f"{starts.shape}, {speeds.shape}")
        if not (np.all(np.isfinite(starts)) and np.all(np.isfinite(speeds))
                and np.all(np.diff(starts) >= 0)):
            raise InputError("starts must be finite and non-decreasing, speeds finite")


@dataclass(frozen=True)
class PhaseLaw:
    """Switch phases per quarter swing, tabulated on uniform grids.

    Attributes
    ----------
    table : ndarray, shape (2, n_t, n_a, n_r)
        Switch phase in [0, 1] for a quarter starting at an extreme (index 0, a downswing)
        or at the bottom (1, an upswing), at time ``t``, amplitude ``A`` and length ``r``
        (multilinear in t, ln A, ln r; an axis of one point is constant).
    t_grid, log_amplitude, log_length : tuple of (first, step)
        The uniform grids (s, ln rad, ln m).
    nominal_length : float
        The length the law assumes at release, m (it adds the winch's travel to it).
    nominal_g : float
        Gravity the law assumes, m/s^2 (it predicts the first quarter).
    clock : {"angle", "time"}
        How the phase is sensed: ``(2/pi) arcsin(|theta| / A)`` with A the last sensed
        amplitude, or the time since the quarter's event over the last measured quarter.
    length_margin : float
        The law stops the cable this far inside the length bounds, m (its length is the
        nominal one plus the winch's travel, as wrong as the nominal length is).
    decay_curve : ndarray, shape (n_t,), optional
        ``ln(A / A(0))`` of the design's lossless swing on ``t_grid``. Given, the table's
        fourth axis is the rig's sensed amplitude decay rate ``-(ln(A / A(0)) -
        decay_curve(t)) / t`` (1/s, on ``decay_axis``), updated at every sensed turning
        point up to ``decay_until`` s and then held; ``log_length`` is then unused.
    decay_axis : tuple of (first, step), optional
        The decay-rate grid, 1/s (with ``decay_curve``).
    decay_until : float
        Last time the decay rate is estimated, s.
    taut_guard : float
        Largest turning amplitude the rig lets a swing reach, rad (inf: no guard). On an
        upswing the rig predicts the turning amplitude of the swing from its sensed state,
        ``arccos(cos theta - r omega^2 / (2 g))`` (the fixed-length energy; omega the
        difference of the sensed angle over the last few samples, r the length it knows),
        and lets the cable out for the rest of the quarter once the prediction reaches
        ``taut_guard``: letting out while the swing rises slows it (the ``-2 r' theta'``
        term) and keeps the cable taut.
    guard_lead : float
        The guard's forecast keeps pulling in for the winch's response and this long more
        before it lets out, s. The response is sensed: the longest time, so far, from a
        command to the cable moving at the commanded speed (the winch's encoder), which
        holds the rig's delay and its acceleration ramps, unknown to the law.
    """

    table: np.ndarray
    t_grid: tuple[float, float]
    log_amplitude: tuple[float, float]
    log_length: tuple[float, float]
    nominal_length: float
    nominal_g: float = 9.81
    clock: str = "time"
    length_margin: float = 0.0
    decay_curve: np.ndarray | None = None
    decay_axis: tuple[float, float] | None = None
    decay_until: float = 0.0
    taut_guard: float = math.inf
    guard_lead: float = 0.0

    def __post_init__(self) -> None:
        table = np.asarray(self.table, float)
        check_positive("taut_guard", self.taut_guard, allow_inf=True)
        check_nonnegative("guard_lead", self.guard_lead)
        if self.decay_curve is not None:
            curve = np.asarray(self.decay_curve, float)
            if curve.shape != (table.shape[1],) or not np.all(np.isfinite(curve)):
                raise InputError(f"decay_curve must hold {table.shape[1]} finite values (one "
                                 f"per time of the table), got shape {curve.shape}")
            if self.decay_axis is None or not self.decay_axis[1] > 0:
                raise InputError(f"decay_axis must be (first, step > 0) with a decay_curve, "
                                 f"got {self.decay_axis!r}")
            check_nonnegative("decay_until", self.decay_until)
        if table.ndim != 4 or table.shape[0] != 2 or not np.all((table >= 0) & (table <= 1)):
            raise InputError(f"table must have shape (2, n_t, n_a, n_r) with phases in [0, 1], "
                             f"got shape {table.shape}")
        check_positive("nominal_length", self.nominal_length)
        check_positive("nominal_g", self.nominal_g)
        check_nonnegative("length_margin", self.length_margin)
        if self.clock not in ("angle", "time"):
            raise InputError(f"clock must be 'angle' or 'time', got {self.clock!r}")

    def grid_row(self) -> np.ndarray:
        """``[t first, t step, ln A first, ln A step, x first, x step]``, x the fourth
        axis (ln r, or the decay rate)."""
        fourth = self.log_length if self.decay_curve is None else self.decay_axis
        return np.array([*self.t_grid, *self.log_amplitude, *fourth], float)


@dataclass(frozen=True)
class ImpulseLaw:
    """The paper's heuristic: impulses at phases ``p_pull``, ``p_let`` of ``duration`` s;
    ``nominal_length`` and ``nominal_g`` predict the first quarter; ``length_margin`` as in
    :class:`PhaseLaw`."""

    p_pull: float = 0.05
    p_let: float = 0.95
    duration: float = 0.1
    nominal_length: float = 10.0
    nominal_g: float = 9.81
    length_margin: float = 0.0

    def __post_init__(self) -> None:
        check_phase("p_pull", self.p_pull)
        check_phase("p_let", self.p_let)
        for name in ("duration", "nominal_length", "nominal_g"):
            check_positive(name, getattr(self, name))
        check_nonnegative("length_margin", self.length_margin)


# --------------------------------------------------------------------------- dynamics
@njit(cache=True)
def _rhs(theta, omega, r, u, g, b, k):
    return omega, (-2.0 * u * omega - g * math.sin(theta)) / r - b * omega \
        - k * r * omega * abs(omega)


@njit(cache=True)
def _rk4(theta, omega, r, u, a, h, g, b, k):
    """One RK4 step of (theta, omega, r, u) with r' = u, u' = a (exact for r and u)."""
    half = 0.5 * h
    uh = u + a * half
    k1, l1 = _rhs(theta, omega, r, u, g, b, k)
    k2, l2 = _rhs(theta + half * k1, omega + half * l1, r + half * u + 0.5 * a * half * half,
                  uh, g, b, k)
    k3, l3 = _rhs(theta + half * k2, omega + half * l2, r + half * u + 0.5 * a * half * half,
                  uh, g, b, k)
    k4, l4 = _rhs(theta + h * k3, omega + h * l3, r + h * u + 0.5 * a * h * h, u + a * h,
                  g, b, k)
    return (theta + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4),
            omega + h / 6.0 * (l1 + 2.0 * l2 + 2.0 * l3 + l4),
            r + h * u + 0.5 * a * h * h, u + a * h)


@njit(cache=True)
def _energy(theta, omega, r, g):
    return 0.5 * r * r * omega * omega + g * r * (1.0 - math.cos(theta))


# --------------------------------------------------------------------------- sensing
@njit(cache=True)
def _turn_time(hist, n, level):
    """Midpoint of the first and the last sample at or above ``level`` among the ``n`` (at
    most ``hist.shape[0]``) samples since the last bottom: near an extreme the angle is flat,
    and the midpoint of a level's two crossings locates the turn far better than the peak
    sample does under noise."""
    size = hist.shape[0]
    first, last = -1.0, -1.0
    for m in range(max(0, n - size), n):
        if hist[m % size, 1] >= level:
            if first < 0.0:
                first = hist[m % size, 0]
            last = hist[m % size, 0]
    return 0.5 * (first + last)


@njit(cache=True)
def _sense(st, theta_s, t, noise, hist):
    """Update the event detector with one sample; 0: nothing, 1: a bottom, 2: a turning
    point. The event's estimated time goes to ``st[_T_EVENT]``; ``hist`` keeps the samples
    (t, |theta|) since the last bottom, ``st[_HIST]`` counts them."""
    event = 0
    side = st[_SIDE]
    if theta_s * side < 0.0 and abs(theta_s) > 3.0 * noise:
        lo = abs(st[_PREV_THETA])
        st[_T_EVENT] = st[_PREV_T] + (t - st[_PREV_T]) * lo / (lo + abs(theta_s))
        st[_SIDE] = -side
        st[_PEAK], st[_T_PEAK], st[_RISING], st[_HIST] = abs(theta_s), t, 1.0, 0.0
        event = 1
    else:
        if theta_s * side >= 0.0:
            st[_PREV_THETA], st[_PREV_T] = theta_s, t
        if abs(theta_s) > st[_PEAK]:
            st[_PEAK], st[_T_PEAK] = abs(theta_s), t
        level = st[_PEAK] * (1.0 - 1e-3) - 4.0 * noise
        if st[_RISING] > 0.0 and abs(theta_s) < level:
            st[_RISING] = 0.0
            st[_AMP] = st[_PEAK]
            st[_T_EVENT] = _turn_time(hist, int(st[_HIST]), level)
            event = 2
    if event == 1:
        st[_PREV_THETA], st[_PREV_T] = theta_s, t
    n = int(st[_HIST])
    hist[n % hist.shape[0], 0], hist[n % hist.shape[0], 1] = t, abs(theta_s)
    st[_HIST] = n + 1
    return event


# --------------------------------------------------------------------------- laws
@njit(cache=True)
def _axis(first, step, n, x):
    if n == 1:
        return 0, 0, 0.0
    f = (x - first) / step
    if f <= 0.0:
        return 0, 1, 0.0
    if f >= n - 1:
        return n - 2, n - 1, 1.0
    i = int(f)
    return i, i + 1, f - i


@njit(cache=True)
def _decay_rate(st, grid, n_t):
    """Amplitude decay rate, 1/s, sensed at a turning point: how far ``ln(A / A(0))`` fell
    below the design's own (lossless) swing at that time, per second since release."""
    i0, i1, f = _axis(grid[0], grid[1], n_t, st[_T_EVENT])
    design = (1.0 - f) * grid[_GRID_FIXED + i0] + f * grid[_GRID_FIXED + i1]
    return -(math.log(max(st[_AMP], 1e-12) / max(st[_A0], 1e-12)) - design) / st[_T_EVENT]


@njit(cache=True)
def _lookup(table, kind, grid, t, amplitude, fourth):
    """Multilinear interpolation of ``table[kind]`` at (t, ln A, x): x is ln r, or the
    sensed decay rate when the law has a decay axis (``grid[10]``)."""
    i0, i1, fi = _axis(grid[0], grid[1], table.shape[1], t)
    j0, j1, fj = _axis(grid[2], grid[3], table.shape[2], math.log(max(amplitude, 1e-12)))
    x = fourth if grid[10] > 0.0 else math.log(max(fourth, 1e-12))
    k0, k1, fk = _axis(grid[4], grid[5], table.shape[3], x)
    total = 0.0
    for di in range(2):
        wi = fi if di else 1.0 - fi
        ii = i1 if di else i0
        for dj in range(2):
            wj = fj if dj else 1.0 - fj
            jj = j1 if dj else j0
            for dk in range(2):
                wk = fk if dk else 1.0 - fk
                kk = k1 if dk else k0
                if wi * wj * wk != 0.0:
                    total += wi * wj * wk * table[kind, ii, jj, kk]
    # weights summing to 1 - 1e-16 must not turn "pull in the whole quarter" (1) into a
    # let-out from the predicted end of an upswing to its sensed turning point
    return 1.0 if total > 1.0 - 1e-12 else total


@njit(cache=True)
def _sensed_phase(st, theta_s, t, clock):
    """Quarter phase (0 at the bottom, 1 at an extreme) from the angle and the last sensed
    amplitude (``clock`` 0), or from the time since the quarter's event over the last
    measured quarter (``clock`` 1, the heuristic's timing)."""
    if clock == 0:
        amp = st[_AMP]
        return 2.0 / math.pi * math.asin(min(abs(theta_s) / amp, 1.0)) if amp > 0 else 0.0
    fraction = min(max((t - st[_LAST_EVENT]) / st[_QUARTER], 0.0), 1.0)
    return 1.0 - fraction if st[_KIND] == 0.0 else fraction


@njit(cache=True)
def _forecast_turn(theta, omega, r, g, pull_speed, let_speed, pulling, time_left):
    """Amplitude of the next turn of a swing at ``(theta, omega)`` (theta > 0; omega < 0 on
    its way down, > 0 on its way up) if the cable is pulled in for ``pulling`` s more and
    then let out, rad (its angle at ``time_left`` s if it is still rising then, 0 if it is
    falling): lossless RK4 steps
    of at most ``_FORECAST_STEP`` s (losses would only lower it)."""
    elapsed, omega_before = 0.0, omega
    for _ in range(_FORECAST_STEPS):
        if theta * omega <= 0.0 and theta * omega_before > 0.0:
            return abs(theta)  # omega changed sign while rising: the turn
        if elapsed >= time_left or abs(theta) >= math.pi:
            return abs(theta) if theta * omega > 0.0 else 0.0  # rising at the horizon
        u = -pull_speed if elapsed < pulling else let_speed
        h = min(_FORECAST_STEP, pulling - elapsed) if elapsed < pulling else _FORECAST_STEP
        omega_before = omega
        theta, omega, r, _u = _rk4(theta, omega, r, u, 0.0, h, g, 0.0, 0.0)
        elapsed += h
    return 0.0


@njit(cache=True)
def _turns_too_high(hist, n, t, r_known, grid, n_t, pull_speed, let_speed, response):
    """Whether the swing's next turn reaches the taut guard (``grid[12]``) before the
    horizon even if the cable is let out from the next sample on. theta and omega are the
    mean and the least-squares slope of ``|theta|`` over the last ``_GUARD_SAMPLES`` of the
    ``n`` samples since the bottom in ``hist`` (their mean time lags ``t``: the forecast
    pulls in over the lag, the winch's longest response sensed so far, ``response`` s,
    and the margin ``grid[13]`` first); the
    fixed-length energy ``1 - cos A = 1 - cos theta +
    r omega^2 / (2 g)`` screens out the swings that cannot reach the guard before the
    forecast is run."""
    size, m, guard, g = hist.shape[0], _GUARD_SAMPLES, grid[12], grid[7]
    if n < m or n > size:
        return False
    t_mean, a_mean = 0.0, 0.0
    for j in range(n - m, n):
        t_mean, a_mean = t_mean + hist[j % size, 0] / m, a_mean + hist[j % size, 1] / m
    num, den = 0.0, 0.0
    for j in range(n - m, n):
        dt = hist[j % size, 0] - t_mean
        num, den = num + dt * (hist[j % size, 1] - a_mean), den + dt * dt
    omega = num / den if den > 0.0 else 0.0
    if omega == 0.0 or math.cos(a_mean) - r_known * omega * omega / (2.0 * g) > math.cos(guard):
        return False
    horizon = grid[0] + grid[1] * (n_t - 1)
    return _forecast_turn(a_mean, omega, r_known, g, pull_speed, let_speed,
                          t - t_mean + response + grid[13], horizon - t_mean) >= guard


@njit(cache=True)
def _phase_target(st, event, theta_s, t, r_known, table, grid, pull_speed, let_speed, hist):
    """Target cable speed of :class:`PhaseLaw` after one sample."""
    if event != 0:
        kind = 0 if event == 2 else 1  # a turning point starts a downswing
        st[_KIND], st[_WINDOW], st[_GUARDED] = kind, 0.0, 0.0
        st[_QUARTER] = st[_T_EVENT] - st[_LAST_EVENT]
        st[_LAST_EVENT] = st[_T_EVENT]
        if event == 2 and grid[10] > 0.0 and 0.0 < st[_T_EVENT] <= grid[11]:
            st[_DECAY] = _decay_rate(st, grid, table.shape[1])
        fourth = st[_DECAY] if grid[10] > 0.0 else r_known
        st[_SWITCH] = _lookup(table, kind, grid, st[_T_EVENT], st[_AMP], fourth)
    phase = _sensed_phase(st, theta_s, t, grid[8])
    s = st[_SWITCH]
    if st[_KIND] == 0.0:  # downswing: let out, then pull in once below s
        if st[_WINDOW] == 0.0 and (phase < s or s >= 1.0):  # s = 1: pull in at once
            st[_WINDOW] = 1.0
        pulls = st[_WINDOW] == 1.0
    else:  # upswing: pull in, then let out
        if st[_WINDOW] == 0.0 and phase >= s and s < 1.0:
            st[_WINDOW] = 1.0
        pulls = st[_WINDOW] == 0.0
    if pulls and st[_GUARDED] < _GUARD_CONFIRM and grid[12] < math.pi:
        # the taut guard: this swing would turn too high, on _GUARD_CONFIRM samples in a row
        too_high = _turns_too_high(hist, int(st[_HIST]), t, r_known, grid, table.shape[1],
                                   pull_speed, let_speed, st[_RESPONSE])
        st[_GUARDED] = st[_GUARDED] + 1.0 if too_high else 0.0
    return -pull_speed if pulls and st[_GUARDED] < _GUARD_CONFIRM else let_speed


@njit(cache=True)
def _impulse_target(st, event, t, imp, pull_speed, let_speed):
    """Target cable speed of :class:`ImpulseLaw` after one sample."""
    p_pull, p_let, duration = imp[0], imp[1], imp[2]
    if event != 0:
        for at, end in ((_PULL_AT, _PULL_END), (_LET_AT, _LET_END)):
            if st[at] < _NEVER:  # what the ending quarter still owes fires now
                st[end], st[at] = t + duration, _NEVER
        t_e = st[_T_EVENT]
        quarter = t_e - st[_LAST_EVENT]  # the last quarter, as measured, predicts this one
        st[_LAST_EVENT] = t_e
        _schedule_impulses(st, t_e, quarter, event == 1, p_pull, p_let)
    speed = 0.0
    for at, end, v in ((_PULL_AT, _PULL_END, -pull_speed), (_LET_AT, _LET_END, let_speed)):
        if st[at] <= t:
            st[end], st[at] = t + duration, _NEVER
        if t < st[end]:
            speed += v
    return speed


@njit(cache=True)
def _schedule_impulses(st, t_e, quarter, up, p_pull, p_let):
    """Pull-in and let-out start times of the quarter that starts at ``t_e`` (s)."""
    st[_PULL_AT] = t_e + (p_pull if up else 1.0 - p_pull) * quarter
    st[_LET_AT] = t_e + (p_let if up else 1.0 - p_let) * quarter


@njit(cache=True)
def _guard(target, r_known, rig, margin):
    """Stop the cable where it would run past a length bound (less ``margin``, the law's
    doubt about its length, m) before it can stop (the sample, the delay and the braking
    distance at a_max)."""
    ts, delay, amax = rig[6], rig[7], rig[8]
    rmin, rmax = rig[11] + margin, rig[12] - margin
    speed = abs(target)
    reach = speed * (ts + delay) + (0.5 * speed * speed / amax if amax < math.inf else 0.0)
    if (target < 0.0 and r_known - reach <= rmin) or (target > 0.0 and r_known + reach >= rmax):
        return 0.0
    return target


# --------------------------------------------------------------------------- the loop
@njit(cache=True)
def _init_state(law, rig, table, grid, imp, nominal_length):
    st = np.zeros(_STATE)
    theta0 = rig[0]
    st[_SIDE] = 1.0 if theta0 > 0 else -1.0
    st[_PULL_AT], st[_LET_AT], st[_PULL_END], st[_LET_END] = _NEVER, _NEVER, -1.0, -1.0
    st[_T_COMMAND] = -1.0
    st[_AMP] = st[_PEAK] = st[_A0] = abs(theta0)  # released at rest: the first sample is
    # the extreme
    if law == _LAW_PHASE:  # a downswing first, predicted at the small-angle quarter
        st[_SWITCH] = _lookup(table, 0, grid, 0.0, st[_AMP],
                              0.0 if grid[10] > 0.0 else nominal_length)
        st[_QUARTER] = 0.5 * math.pi * math.sqrt(nominal_length / grid[7])
    elif law == _LAW_IMPULSE:  # a downswing first, predicted at the small-angle quarter
        _schedule_impulses(st, 0.0, 0.5 * math.pi * math.sqrt(imp[3] / imp[4]), False,
                           imp[0], imp[1])
    return st


@njit(cache=True)
def _controller(law, st, sample, theta_s, t, r_known, rig, table, grid, imp, hist):
    """One sample of the law: the target cable speed, m/s."""
    noise, vpull, vlet = rig[5], rig[9], rig[10]
    event = 0
    if sample == 0:
        st[_AMP] = st[_PEAK] = st[_A0] = abs(theta_s)
        st[_PREV_THETA], st[_PREV_T] = theta_s, t
    else:
        event = _sense(st, theta_s, t, noise, hist)
    if law == _LAW_PHASE:
        target = _phase_target(st, event, theta_s, t, r_known, table, grid, vpull, vlet,
                               hist)
    else:
        target = _impulse_target(st, event, t, imp, vpull, vlet)
    margin = imp[5] if law == _LAW_IMPULSE else grid[9]
    return _guard(target, r_known, rig, margin), event


@njit(cache=True)
def _run(rig, law, sched_t, sched_u, table, grid, imp, horizon, max_step, normals, arcs, out):
    """Simulate one rig under one law; the realised arcs go to ``arcs`` (start, u, a),
    the scalars of ``_OUT_FIELDS`` to ``out``; ``normals`` are the sensor's standard normal
    draws, one per sample. Returns the number of arcs."""
    theta, omega, r, v = rig[0], 0.0, rig[1], 0.0
    g, b, k, noise, ts, delay, amax = rig[2], rig[3], rig[4], rig[5], rig[6], rig[7], rig[8]
    nominal_length = imp[3] if law == _LAW_IMPULSE else grid[6]
    st = _init_state(law, rig, table, grid, imp, nominal_length)
    hist = np.zeros((_HISTORY, 2))
    cap = sched_t.size + int(horizon / ts) + 4
    q_t, q_u = np.empty(cap), np.empty(cap)
    head, tail = 0, 0
    if law == _LAW_SCHEDULE:
        for i in range(sched_t.size):
            q_t[tail], q_u[tail] = sched_t[i] + delay, sched_u[i]
            tail += 1
    a, w_target, ramp_end = 0.0, 0.0, _NEVER
    t, sample, n_arcs, overflow = 0.0, 0, 0, 0.0
    min_r, max_r, min_v, max_v, max_a = r, r, 0.0, 0.0, 0.0
    min_tension, min_exact = _NEVER, _NEVER
    events = np.zeros(3)
    while True:
        if law != _LAW_SCHEDULE and sample * ts <= t + 1e-12 and tail < cap:
            theta_s = theta + noise * normals[min(sample, normals.size - 1)]
            if st[_T_COMMAND] >= 0.0 and v == st[_TARGET]:  # the encoder: the winch has
                # reached the last command; the longest such response is the winch's
                st[_RESPONSE] = max(st[_RESPONSE], t - st[_T_COMMAND])
                st[_T_COMMAND] = -1.0
            target, event = _controller(law, st, sample, theta_s, t,
                                        nominal_length + r - rig[1], rig, table, grid, imp,
                                        hist)
            events[event] += 1.0
            if target != st[_TARGET]:
                q_t[tail], q_u[tail] = t + delay, target
                tail += 1
                st[_TARGET], st[_T_COMMAND] = target, t
            sample += 1
        new_arc = False
        while head < tail and q_t[head] <= t + 1e-12:
            w_target, head, new_arc = q_u[head], head + 1, True
        if new_arc:
            if amax == math.inf or w_target == v:
                v, a, ramp_end = w_target, 0.0, _NEVER
            else:
                a = math.copysign(amax, w_target - v)
                ramp_end = t + abs(w_target - v) / amax
        if ramp_end <= t + 1e-12:
            v, a, ramp_end, new_arc = w_target, 0.0, _NEVER, True
        if (new_arc or n_arcs == 0) and n_arcs < arcs.shape[0]:
            if n_arcs > 0 and arcs[n_arcs - 1, 2] == 0.0 and a == 0.0 \
                    and arcs[n_arcs - 1, 1] == v:
                pass  # the same speed goes on: no new arc
            elif n_arcs > 0 and arcs[n_arcs - 1, 0] == t:
                arcs[n_arcs - 1, 1], arcs[n_arcs - 1, 2] = v, a  # replaces an empty arc
            else:
                arcs[n_arcs, 0], arcs[n_arcs, 1], arcs[n_arcs, 2] = t, v, a
                n_arcs += 1
        elif new_arc:
            overflow = 1.0
        min_v, max_v, max_a = min(min_v, v), max(max_v, v), max(max_a, abs(a))
        if t >= horizon - 1e-12:
            break
        t_next = min(horizon, sample * ts) if law != _LAW_SCHEDULE else horizon
        if head < tail:
            t_next = min(t_next, q_t[head])
        t_next = min(t_next, ramp_end)
        n = max(1, int(math.ceil((t_next - t) / max_step - 1e-9)))
        h = (t_next - t) / n
        for _ in range(n):
            theta, omega, r, v = _rk4(theta, omega, r, v, a, h, g, b, k)
            min_r, max_r = min(min_r, r), max(max_r, r)
            taut = g * math.cos(theta) + r * omega * omega
            min_tension, min_exact = min(min_tension, taut), min(min_exact, taut - a)
        t = t_next
    energy0 = _energy(rig[0], 0.0, rig[1], g)
    values = (theta, omega, r, v, _energy(theta, omega, r, g) / energy0, min_r, max_r, max_v,
              min_v, max_a, min_tension, min_exact, events[1], events[2], overflow,
              st[_DECAY])
    for i in range(len(values)):
        out[i] = values[i]
    return n_arcs


@njit(cache=True)
def _run_batch(rows, law, sched_t, sched_u, table, grid, imp, horizon, max_step, normals, arcs,
               counts, outs):
    for i in range(rows.shape[0]):
        counts[i] = _run(rows[i], law, sched_t, sched_u, table, grid, imp, horizon, max_step,
                         normals[i], arcs[i], outs[i])


# --------------------------------------------------------------------------- driver
@dataclass(frozen=True)
class ClosedLoopRun:
    """One rig driven by one law for the horizon.

    Attributes
    ----------
    rig : Rig
        The rig it ran on.
    gain : float
        E(T)/E(0) of the angular energy (the rig's own g).
    final : ndarray, shape (4,)
        ``[theta (rad), omega (rad/s), r (m), u (m/s)]`` at T.
    arcs : pandas.DataFrame
        The realised command, columns :data:`ARC_COLUMNS`.
    stats : dict of str to float
        ``min_length, max_length`` (m), ``max_speed, min_speed`` (m/s),
        ``max_abs_acceleration`` (m/s^2), ``min_tension`` (``g cos theta + r omega^2``, the
        optimum's taut-cable constraint, which leaves the winch's acceleration out) and
        ``min_tension_exact`` (``- r''`` included), both m/s^2 per unit mass at the RK4
        steps, ``bottoms, turns`` (events sensed), ``overflow`` (1: arcs were dropped),
        ``decay_rate`` (the amplitude decay rate a :class:`PhaseLaw` with a decay axis
        sensed, 1/s; 0 otherwise).
    """

    rig: Rig
    gain: float
    final: np.ndarray
    arcs: pd.DataFrame
    stats: dict


def _law_arrays(law, horizon: float):
    empty4 = np.zeros((2, 1, 1, 1))
    grid = np.array([0, 1, 0, 1, 0, 1, 1, 1, 0, 0, 0, 0, math.inf, 0], float)
    sched_t = sched_u = np.zeros(0)
    imp = np.array([0.0, 0.0, 0.1, 1.0, 1.0, 0.0])
    if isinstance(law, ScheduleLaw):
        kind = _LAW_SCHEDULE
        sched_t, sched_u = np.asarray(law.starts, float), np.asarray(law.speeds, float)
    elif isinstance(law, PhaseLaw):
        kind, empty4 = _LAW_PHASE, np.ascontiguousarray(law.table, dtype=float)
        decay = law.decay_curve is not None
        grid = np.concatenate([law.grid_row(), [law.nominal_length, law.nominal_g,
                                                float(law.clock == "time"), law.length_margin,
                                                float(decay), law.decay_until,
                                                min(law.taut_guard, math.pi),
                                                law.guard_lead],
                               np.asarray(law.decay_curve, float) if decay else []])
    elif isinstance(law, ImpulseLaw):
        kind = _LAW_IMPULSE
        imp = np.array([law.p_pull, law.p_let, law.duration, law.nominal_length,
                        law.nominal_g, law.length_margin])
    else:
        raise InputError(f"law must be a ScheduleLaw, PhaseLaw or ImpulseLaw, got "
                         f"{type(law).__name__}")
    return kind, sched_t, sched_u, empty4, grid, imp


def simulate_closed_loop(rigs, law, horizon: float, *, seeds=None, max_step: float = 2e-3,
                         arc_capacity: int = 4000) -> list[ClosedLoopRun]:
    """Drive each rig with the law for ``horizon`` s (one numba call for all rigs).

    Parameters
    ----------
    rigs : sequence of Rig
    law : ScheduleLaw, PhaseLaw or ImpulseLaw
    horizon : float
        Duration, s.
    seeds : sequence of int, optional
        Seed of each rig's angle noise (default 0, 1, 2, ...).
    max_step : float
        Longest RK4 step, s.
    arc_capacity : int
        Arcs kept per rig (``stats["overflow"]`` is 1 where more were realised).

    Returns
    -------
    list of ClosedLoopRun
    """
    rigs = list(rigs)
    if not rigs or not all(isinstance(rig, Rig) for rig in rigs):
        raise InputError("rigs must be a non-empty sequence of Rig")
    horizon = check_positive("horizon", horizon)
    max_step = check_positive("max_step", max_step)
    seeds = np.arange(len(rigs)) if seeds is None else np.asarray(seeds, dtype=np.int64)
    if seeds.shape != (len(rigs),):
        raise InputError(f"seeds must have one entry per rig ({len(rigs)}), got {seeds.shape}")
    kind, sched_t, sched_u, table, grid, imp = _law_arrays(law, horizon)
    rows = np.array([rig.row() for rig in rigs])
    samples = int(math.ceil(horizon / min(rig.sample_period for rig in rigs))) + 2
    normals = np.array([np.random.default_rng(int(seed)).standard_normal(samples)
                        for seed in seeds])
    arcs = np.zeros((len(rigs), arc_capacity, 3))
    counts = np.zeros(len(rigs), dtype=np.int64)
    outs = np.zeros((len(rigs), len(_OUT_FIELDS)))
    _run_batch(rows, kind, sched_t, sched_u, table, grid, imp, horizon, max_step, normals, arcs,
               counts, outs)
    return [_run_result(rig, arcs[i, :counts[i]], outs[i], horizon)
            for i, rig in enumerate(rigs)]


def _run_result(rig: Rig, arcs: np.ndarray, out: np.ndarray, horizon: float) -> ClosedLoopRun:
    starts = arcs[:, 0]
    durations = np.diff(np.append(starts, horizon))
    frame = pd.DataFrame({"start": starts, "duration": durations, "u": arcs[:, 1],
                          "a": arcs[:, 2]})
    stats = dict(zip(_OUT_FIELDS[5:], (float(x) for x in out[5:]), strict=True))
    return ClosedLoopRun(rig, float(out[4]), out[:4].copy(), frame, stats)


# --------------------------------------------------------------------------- reference
def replay_arcs(arcs: pd.DataFrame, rig: Rig, *, rtol: float = 1e-11,
                atol: float = 1e-12) -> dict:
    """Integrate a realised command on a rig with DOP853, restarting on every arc.

    Parameters
    ----------
    arcs : pandas.DataFrame
        Columns ``start, duration, u, a`` (s, s, m/s, m/s^2): ``r'' = a`` on the arc and the
        cable speed is ``u + a (t - start)``; the arcs tile ``[0, T]``.
    rig : Rig
        The rig (its release state, g, damping and drag; the sensor plays no part).
    rtol, atol : float

    Returns
    -------
    dict
        ``gain`` (E(T)/E(0)), ``final`` ([theta, omega, r] at T), ``success``, ``message``,
        ``max_speed``, ``min_speed`` (m/s, at the arcs' ends), ``max_abs_acceleration``,
        ``min_length``, ``max_length`` (m, at the arcs' ends and the solver's steps).
    """
    missing = [c for c in ARC_COLUMNS if c not in arcs.columns]
    if missing:
        raise InputError(f"arcs lack the columns {missing}")
    g, b, k = rig.g, rig.damping, rig.drag

    def rhs(t, y, start, u0, acc):
        theta, omega, r = y
        u = u0 + acc * (t - start)
        return [omega, (-2.0 * u * omega - g * math.sin(theta)) / r - b * omega
                - k * r * omega * abs(omega), u]

    x = np.array([rig.theta0, 0.0, rig.length])
    lengths, speeds = [x[2]], [0.0]
    for start, duration, u0, acc in arcs[list(ARC_COLUMNS)].itertuples(index=False):
        if duration <= 0:
            continue
        sol = solve_ivp(rhs, (start, start + duration), x, method="DOP853", rtol=rtol,
                        atol=atol, args=(start, u0, acc))
        if not sol.success:
            return {"gain": math.nan, "success": False, "message": str(sol.message)}
        x = sol.y[:, -1]
        lengths.extend(sol.y[2])
        speeds.extend([u0, u0 + acc * duration])
    energy0 = rig.g * rig.length * (1.0 - math.cos(rig.theta0))
    energy = 0.5 * x[2] ** 2 * x[1] ** 2 + g * x[2] * (1.0 - math.cos(x[0]))
    return {"gain": float(energy / energy0), "final": x, "success": True,
            "message": "integration successful", "max_speed": float(max(speeds)),
            "min_speed": float(min(speeds)),
            "max_abs_acceleration": float(np.abs(arcs["a"]).max()) if len(arcs) else 0.0,
            "min_length": float(min(lengths)), "max_length": float(max(lengths))}
