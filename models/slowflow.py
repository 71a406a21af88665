"""Slow flow of Poe's descent: the swing's energy over days from per-swing gains.

The descent per swing is tiny (a few 1e-5 of the length), so the swing changes little from
one swing to the next and the amplitude follows a slow flow. With the dimensionless angular
energy ``eps = E / (g r) = 1 - cos A`` and ``delta`` the lengthening per swing in units of r,
one swing maps ``eps -> G eps / (1 + delta)`` and ``ln r -> ln r + ln(1 + delta)``, where
``G(A, delta) = E(T)/E(0)`` is the forcing's per-swing energy gain. Hence::

    d ln(eps) / d ln(r) = kappa(A, delta) = ln G / ln(1 + delta) - 1,

with ``delta = v P(A, r) / r`` for a mean lengthening rate v and the swing period P. The
forcings' gains come from tables over (A, delta) (:class:`GainTable`): the heuristic's from
one-swing re-simulations (:func:`heuristic_gain_table`), the optimum's from the periodic OCP
(:mod:`ocp.periodic`). Uniform lengthening needs no table: its slow flow is the adiabatic
invariant, the action ``J = ∮ p dtheta = sqrt(g) r^(3/2) j(A)`` with
``j(A) = 16 [E(k) - (1 - k^2) K(k)]``, ``k = sin(A/2)`` (Landau & Lifshitz, Mechanics, §49,
and §11 for the elliptic form), whose small-amplitude limit ``j = pi A^2 (1 + O(A^2))``
gives ``theta_amp ∝ r^(-3/4)`` (docs/MODEL.md §2).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp
from scipy.interpolate import RectBivariateSpline
from scipy.special import ellipe, ellipk

from models.checks import InputError, check_angle, check_positive
from models.dynamics import G, angular_energy
from models.poe import PAPER_IMPULSE_FRACTION, free_period
from models.reference import simulate_piecewise_constant

_BISECTIONS = 60  # halvings of (0, pi): below double-precision spacing near pi

__all__ = [
    "GainTable",
    "SlowFlow",
    "action",
    "adiabatic_amplitude",
    "power_law_amplitude",
    "heuristic_swing_control",
    "swing_gain",
    "heuristic_gain_table",
    "uniform_exponent",
    "slow_flow",
    "critical_amplitude",
]


def action(amplitude) -> np.ndarray:
    """Dimensionless action ``j(A) = ∮ sqrt(2 (cos theta - cos A)) dtheta``.

    The pendulum's action is ``J = sqrt(g) r^(3/2) j(A)`` (J/kg s).

    Notes
    -----
    ``j = 16 [E(m) - (1 - m) K(m)]`` with ``m = sin^2(A/2)`` (scipy's parameter convention;
    Landau & Lifshitz, Mechanics, §11 problem 1 and §49).
    """
    m = np.sin(0.5 * np.asarray(amplitude, dtype=float)) ** 2
    with np.errstate(invalid="ignore"):  # (1 - m) K(m) -> 0 at the separatrix m = 1
        tail = np.where(m < 1.0, (1.0 - m) * ellipk(m), 0.0)
    return 16.0 * (ellipe(m) - tail)


def adiabatic_amplitude(length, start_length: float, start_amplitude: float) -> np.ndarray:
    """Amplitude under slow lengthening from the action invariant ``r^(3/2) j(A) = const``.

    Parameters
    ----------
    length : array_like
        Cable lengths, m (any order).
    start_length : float
        Length at which the amplitude is ``start_amplitude``, m.
    start_amplitude : float
        Amplitude there, rad, in (0, pi).

    Returns
    -------
    ndarray
        Amplitude, rad; NaN where the invariant asks for a swing beyond the separatrix.

    Notes
    -----
    Landau & Lifshitz, Mechanics, §49 (adiabatic invariants).
    """
    check_positive("start_length", start_length)
    a0 = abs(check_angle("start_amplitude", start_amplitude))
    lengths = np.atleast_1d(np.asarray(length, dtype=float))
    target = action(a0) * (start_length / lengths) ** 1.5
    # j(A) increases on (0, pi): vectorised bisection to double precision
    low, high = np.zeros_like(target), np.full_like(target, math.pi)
    for _ in range(_BISECTIONS):
        mid = 0.5 * (low + high)
        below = action(mid) < target
        low, high = np.where(below, mid, low), np.where(below, high, mid)
    out = np.where((target > 0) & (target < action(math.pi)), 0.5 * (low + high), math.nan)
    return out if np.ndim(length) else float(out[0])


def power_law_amplitude(length, start_length: float, start_amplitude: float) -> np.ndarray:
    """The small-amplitude adiabatic law ``theta_amp = A0 (r / r0)^(-3/4)``, rad
    (docs/MODEL.md §2)."""
    return abs(start_amplitude) * (np.asarray(length, dtype=float) / start_length) ** -0.75


# ------------------------------------------------------------------ one-swing gains
def heuristic_swing_control(amplitude: float, descent: float, p_pull: float = 0.05,
                            p_let: float = 0.95,
                            impulse_fraction: float = PAPER_IMPULSE_FRACTION,
                            ) -> tuple[np.ndarray, np.ndarray]:
    """The scaled heuristic of :mod:`models.poe` over one swing, dimensionless, exactly.

    The swing starts at an extreme (a downswing quarter) and lasts the free period
    ``T = 4 K``; each quarter lasts ``Q = T/4`` and carries a pull-in impulse of speed
    ``descent / (impulse_fraction T)`` and a let-out impulse of twice that speed, each of
    duration ``impulse_fraction Q``, at the paper's phases. The impulses of the quarter
    before the window that reach into it are included and those reaching past its end
    dropped, so the window is one period of the periodic law.

    Returns
    -------
    t_grid : ndarray, shape (M + 1,)
        Switch times, units of sqrt(r/g).
    u : ndarray, shape (M,)
        Cable speed on each piece, units of sqrt(g r).
    """
    period = float(free_period(amplitude, 1.0, 1.0))
    quarter, span = period / 4.0, impulse_fraction * period / 4.0
    pull = descent / (impulse_fraction * period)
    arcs = []
    for j in range(-1, 4):  # quarter -1 is the upswing that ends at t = 0
        upswing = j % 2 == 1
        for phase, speed in ((p_pull, -pull), (p_let, 2.0 * pull)):
            start = (j + (phase if upswing else 1.0 - phase)) * quarter
            arcs.append((start, start + span, speed))
    edges = np.unique(np.clip([0.0, period, *[a for arc in arcs for a in arc[:2]]],
                              0.0, period))
    mids = 0.5 * (edges[:-1] + edges[1:])
    u = np.array([sum(v for a, b, v in arcs if a <= m < b) for m in mids])
    return edges, u


def swing_gain(t_grid: np.ndarray, u: np.ndarray, amplitude: float,
               rtol: float = 1e-11) -> float:
    """``E(T)/E(0)`` of one dimensionless swing from the extreme ``(A, 0, 1)`` under a
    piecewise-constant cable speed, re-simulated with the reference integrator (DOP853)."""
    traj = simulate_piecewise_constant(t_grid, u, (amplitude, 0.0, 1.0), g=1.0, rtol=rtol)
    if not traj.success:
        raise RuntimeError(f"one-swing simulation failed: {traj.message}")
    return float(angular_energy(traj.theta[-1], traj.omega[-1], traj.r[-1], 1.0)
                 / angular_energy(amplitude, 0.0, 1.0, 1.0))


@dataclass(frozen=True)
class GainTable:
    """Per-swing energy gain of a forcing over (amplitude, descent per swing).

    Attributes
    ----------
    amplitudes : ndarray, shape (nA,)
        rad, increasing, in (0, pi).
    descents : ndarray, shape (nD,)
        Lengthening per swing in units of r, increasing, > 0.
    gain : ndarray, shape (nA, nD)
        ``E(T)/E(0)`` over one swing.
    label : str
        The forcing, as the tables and legends name it.
    """

    amplitudes: np.ndarray
    descents: np.ndarray
    gain: np.ndarray
    label: str = ""

    def __post_init__(self) -> None:
        a, d, g = (np.asarray(v, dtype=float) for v in (self.amplitudes, self.descents,
                                                        self.gain))
        if a.ndim != 1 or d.ndim != 1 or g.shape != (a.size, d.size) or a.size < 2:
            raise InputError(f"GainTable: need >= 2 amplitudes and gain of shape (nA, nD), "
                             f"got {a.shape}, {d.shape}, {g.shape}")
        if not (np.all(np.diff(a) > 0) and np.all(d > 0) and np.all(np.diff(d) > 0)):
            raise InputError("GainTable: amplitudes and descents must increase, descents > 0")
        if not np.all(np.isfinite(g) & (g > 0)):
            raise InputError("GainTable: every gain must be finite and positive")

    def exponent(self) -> np.ndarray:
        """``kappa = ln G / ln(1 + delta) - 1 = d ln(eps) / d ln(r)``, shape (nA, nD)."""
        return np.log(self.gain) / np.log1p(self.descents)[None, :] - 1.0

    def interpolant(self) -> Callable[[float, float], float]:
        """``kappa(A, delta)``: a spline in A and ln(delta) (cubic where the grid allows),
        evaluated with A and delta clamped into the table."""
        a, d = np.asarray(self.amplitudes), np.log(np.asarray(self.descents))
        spline = RectBivariateSpline(a, d, self.exponent(), kx=min(3, a.size - 1),
                                     ky=min(3, d.size - 1))

        def kappa(amplitude: float, descent: float) -> float:
            x = min(max(amplitude, a[0]), a[-1])
            y = min(max(math.log(descent), d[0]), d[-1])
            return float(spline(x, y)[0, 0])

        return kappa


def heuristic_gain_table(amplitudes, descents, p_pull: float = 0.05, p_let: float = 0.95,
                         impulse_fraction: float = PAPER_IMPULSE_FRACTION) -> GainTable:
    """The scaled heuristic's per-swing gain, one reference re-simulation per cell."""
    amps = np.asarray(amplitudes, dtype=float)
    descs = np.asarray(descents, dtype=float)
    gain = np.array([[swing_gain(*heuristic_swing_control(a, d, p_pull, p_let,
                                                          impulse_fraction), a)
                      for d in descs] for a in amps])
    return GainTable(amps, descs, gain, "heuristic")


# ------------------------------------------------------------------------- slow flow
def uniform_exponent(amplitude: float, descent: float = 0.0) -> float:
    """``kappa`` of uniform lengthening in the adiabatic limit (any descent per swing).

    From ``r^(3/2) j(A) = const`` and ``dj/dA = sin(A) T(A)`` (``dJ/dE`` is the period):
    ``kappa = -(3/2) j(A) / ((1 - cos A) T(A))`` with ``T = 4 K(sin^2(A/2))``, which tends to
    -3/2 (``theta_amp ∝ r^(-3/4)``) for small A. ``descent`` is accepted for the signature of
    a gain-table exponent and ignored.
    """
    if amplitude < 1e-4:  # the limit, to avoid 0/0 (relative error O(A^2) < 1e-8)
        return -1.5
    eps = 2.0 * math.sin(0.5 * amplitude) ** 2  # 1 - cos A, without its cancellation
    return float(-1.5 * action(amplitude) / (eps * free_period(amplitude, 1.0, 1.0)))


@dataclass(frozen=True)
class SlowFlow:
    """A slow-flow prediction.

    Attributes
    ----------
    label : str
        The forcing it predicts, as the tables and legends name it.
    t, r, amplitude : ndarray
        Time (s), length (m) and amplitude (rad) at the output lengths.
    t_over, r_over : float
        When and where the swing reaches the separatrix ``E = 2 g r`` (NaN if it does not).
    amplitude_end : float
        Amplitude at the end length, rad (NaN if over the top before).
    success : bool
    status : str
        ``"reached"`` (the end length), ``"over_the_top"`` or ``"failed"``.
    message : str
    evaluations : int
        Right-hand-side evaluations.
    beyond_table : bool
        The amplitude left the range of the gain table (the exponent was held there).
    """

    label: str
    t: np.ndarray
    r: np.ndarray
    amplitude: np.ndarray
    t_over: float
    r_over: float
    amplitude_end: float
    success: bool
    status: str
    message: str
    evaluations: int
    beyond_table: bool = False


def slow_flow(kappa, start_length: float, end_length: float, rate: float,
              start_amplitude: float, *, g: float = G, samples: int = 400,
              label: str = "", rtol: float = 1e-9,
              amplitude_range: tuple[float, float] | None = None) -> SlowFlow:
    """Integrate ``d ln(eps)/d ln(r) = kappa(A, delta)`` from ``start_length`` to
    ``end_length`` at the mean rate ``rate`` (m/s), with ``delta = rate P(A, r) / r``.

    Parameters
    ----------
    kappa : callable ``(amplitude, descent) -> float``
        Exponent of the forcing (:meth:`GainTable.interpolant`, or :func:`uniform_exponent`).
    start_length, end_length : float
        m.
    rate : float
        Mean lengthening rate, m/s (> 0).
    start_amplitude : float
        rad.
    samples : int
        Output lengths, evenly spaced in r.
    label : str
        The forcing, as the tables and legends name it.
    rtol : float
        Relative tolerance of the integration (RK45).
    amplitude_range : (float, float), optional
        Amplitudes covered by ``kappa``'s table, rad, to report ``beyond_table``.

    Returns
    -------
    SlowFlow
    """
    check_positive("start_length", start_length)
    if not end_length > start_length:
        raise InputError(f"end_length must exceed start_length, got {end_length!r}")
    check_positive("rate", rate)
    a0 = abs(check_angle("start_amplitude", start_amplitude))
    calls = [0]

    def rhs(s, y):
        calls[0] += 1
        eps = min(math.exp(y[0]), 2.0)
        amplitude = 2.0 * math.asin(math.sqrt(0.5 * eps))  # arccos(1 - eps), eps <= 2
        r = math.exp(s)
        descent = rate * float(free_period(amplitude, r, g)) / r
        return [kappa(amplitude, descent)]

    def top(s, y):
        return y[0] - math.log(2.0)

    top.terminal, top.direction = True, 1.0
    grid = np.linspace(start_length, end_length, samples)
    sol = solve_ivp(rhs, (math.log(start_length), math.log(end_length)),
                    [math.log(2.0 * math.sin(0.5 * a0) ** 2)], t_eval=np.log(grid), events=top,
                    rtol=rtol, atol=1e-12)
    r = np.exp(sol.t)
    amplitude = 2.0 * np.arcsin(np.sqrt(0.5 * np.minimum(np.exp(sol.y[0]), 2.0)))
    over = sol.status == 1
    r_over = float(np.exp(sol.t_events[0][0])) if over else math.nan
    return SlowFlow(
        label=label, t=(r - start_length) / rate, r=r, amplitude=amplitude,
        t_over=(r_over - start_length) / rate, r_over=r_over,
        amplitude_end=math.nan if over else float(amplitude[-1]),
        success=sol.status >= 0,
        status="failed" if sol.status < 0 else "over_the_top" if over else "reached",
        message=str(sol.message), evaluations=calls[0],
        beyond_table=bool(amplitude_range is not None and amplitude.size and (
            amplitude.max() > amplitude_range[1] or amplitude.min() < amplitude_range[0])),
    )


def critical_amplitude(kappa, start_length: float, end_length: float, rate: float, *,
                       g: float = G, tolerance: float = 1e-6) -> float:
    """Smallest initial amplitude (rad) whose slow flow reaches the separatrix
    ``E = 2 g r`` before ``end_length``, by bisection on the outcome of :func:`slow_flow`.

    Returns NaN if even a swing released just below the top does not get there (the forcing
    loses energy) and 0 if every swing does.
    """
    def over(a0: float) -> bool:
        return slow_flow(kappa, start_length, end_length, rate, a0, g=g,
                         samples=2).status == "over_the_top"

    low, high = tolerance, math.pi - tolerance
    if not over(high):
        return math.nan
    if over(low):
        return 0.0
    while high - low > tolerance:
        mid = 0.5 * (low + high)
        low, high = (low, mid) if over(mid) else (mid, high)
    return 0.5 * (low + high)
