"""Parametric-resonance tongues of the exact pendulum at a finite swing amplitude.

The length is prescribed, ``r = L (1 + epsilon cos(Omega t + phi))``, and the angle obeys
the exact nonlinear equation ``r theta'' + 2 r' theta' + g sin theta = 0``. In
``tau = omega0 t`` (``omega0 = sqrt(g/L)``) only ``A``, ``rho = Omega/omega0``, epsilon
and the relative phase phi remain.

Growth per period at amplitude A
--------------------------------
Start the swing at a turning point, ``theta = A, theta' = 0``, at modulation phase phi,
and integrate one modulation period ``2 pi / Omega``. The relative phase is *locked* when
the swing is again at a turning point (``theta'(T) = 0``): it comes back to the same place
in its own cycle at the same phase of the modulation, so the period repeats with a new
amplitude. Its growth per period is ``E(T)/E(0)`` (angular energy at the same length,
``(1 - cos theta(T)) / (1 - cos A)``, so at most ``2 / (1 - cos A)``: a turning point
lies below the top). A point ``(rho, epsilon)`` is inside the tongue at amplitude A when a
locked phase gains energy; the best locked phase gives the shading.

For ``A -> 0`` this is Floquet theory: ``theta'(T) = 0`` from ``(A, 0)`` makes ``(1, 0)``
an eigenvector of the monodromy matrix at that phase, which happens for some phi exactly
when the multipliers are real (inside a Hill tongue, |tr M| > 2), and the gain there is
the multiplier squared. (The gain over one period at the best *unlocked* phase is no
test: it exceeds 1 almost everywhere, the largest singular value of any ``det M = 1``
matrix does.) At finite A the swing is slower, ``omega(A) = omega0 pi / (2 K(sin(A/2)))``,
so the principal tongue leans to ``rho = 2 omega(A)/omega0``, its backbone.

Numerics: ``phases`` modulation phases per point (the dependence on phi is smooth and
periodic, so the two functions of phi, ``theta'(T)`` and ``E(T)/E(0)``, are resampled by
trigonometric (FFT) interpolation onto ``fine`` phases to find the locked ones), each run
``steps`` steps of the sixth-order method of :mod:`models.rk6` per modulation period, all
points in one parallel numba call.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
from numba import njit, prange
from scipy.signal import resample

from models.checks import InputError, check_int_range
from models.floquet import as_finite_array
from models.hill import check_hill_point
from models.rk6 import rk6_pendulum_step
from models.swing import swing_frequency_ratio

__all__ = [
    "PHASES",
    "STEPS",
    "backbone",
    "locked_growth",
    "finite_amplitude_chart",
    "tongue_edges",
    "edge_offset_from_floquet",
]

PHASES = 24
"""Modulation phases integrated per point. Against 96 phases the gain agrees to 1e-5 for
A <= 1.5 and epsilon <= 0.2, and to 1e-2 at the far corner A = 1.5, epsilon = 0.3,
Omega/omega0 = 1.2 (higher harmonics in phi there); the tongue/no-tongue classification
agreed everywhere tested."""
STEPS = 32
"""RK6 steps per modulation period: the gain agrees with 96 steps to 1e-7 (A <= 1.5,
epsilon <= 0.3)."""
_FINE = 256  # interpolated phases searched for the locked ones: gain at a root to ~1e-3
_NODES = (0.0, 1.0 / 3.0, 2.0 / 3.0, 0.5, 1.0)  # distinct nodes of the RK6 stages


@njit(cache=True, fastmath=False)
def _coefficients(eps, rho, k, j, cos_phi, sin_phi, cos_nodes, sin_nodes):
    """``(a, b)`` of ``theta'' = a theta' + b sin theta`` at node j of step k (g = L = 1).

    ``r = 1 + eps cos(rho tau + phi)``, ``r' = -eps rho sin(...)``; the cosine and sine
    come from the tabulated node angles and phi by the addition theorem."""
    c = cos_nodes[k, j] * cos_phi - sin_nodes[k, j] * sin_phi
    s = sin_nodes[k, j] * cos_phi + cos_nodes[k, j] * sin_phi
    inv = 1.0 / (1.0 + eps * c)
    return 2.0 * eps * rho * s * inv, -inv


@njit(cache=True, fastmath=False)
def _one_period(amplitude, rho, eps, cos_phi, sin_phi, cos_nodes, sin_nodes):
    steps = cos_nodes.shape[0]
    h = 2.0 * math.pi / (rho * steps)
    theta, omega = amplitude, 0.0
    for k in range(steps):
        a0, b0 = _coefficients(eps, rho, k, 0, cos_phi, sin_phi, cos_nodes, sin_nodes)
        a1, b1 = _coefficients(eps, rho, k, 1, cos_phi, sin_phi, cos_nodes, sin_nodes)
        a2, b2 = _coefficients(eps, rho, k, 2, cos_phi, sin_phi, cos_nodes, sin_nodes)
        a3, b3 = _coefficients(eps, rho, k, 3, cos_phi, sin_phi, cos_nodes, sin_nodes)
        a4, b4 = _coefficients(eps, rho, k, 4, cos_phi, sin_phi, cos_nodes, sin_nodes)
        theta, omega = rk6_pendulum_step(theta, omega, h, a0, b0, a1, b1, a2, b2, a3, b3,
                                         a4, b4)
    return theta, omega


@njit(cache=True, parallel=True, fastmath=False)
def _periods(amplitude, rho, eps, phases, cos_nodes, sin_nodes, out):
    n_phi = phases.size
    for m in prange(rho.size * n_phi):
        i, j = m // n_phi, m % n_phi
        cos_phi, sin_phi = math.cos(phases[j]), math.sin(phases[j])
        theta, omega = _one_period(amplitude, rho[i], eps[i], cos_phi, sin_phi, cos_nodes,
                                   sin_nodes)
        r0 = 1.0 + eps[i] * cos_phi  # r(T) = r(0)
        out[i, j, 0] = omega
        # E / (g L) in the half-angle form 2 sin^2(theta/2), which does not cancel
        half, half_a = math.sin(0.5 * theta), math.sin(0.5 * amplitude)
        out[i, j, 1] = (0.5 * r0 * omega * omega + 2.0 * half * half) / (2.0 * half_a * half_a)


def _best_locked(values: np.ndarray) -> np.ndarray:
    """Largest interpolated gain at a sign change of theta'(T) over phi; NaN if none."""
    fine = resample(values, _FINE, axis=1)  # trigonometric interpolation over phi
    turn, gain = fine[..., 0], fine[..., 1]
    nxt_turn, nxt_gain = np.roll(turn, -1, axis=1), np.roll(gain, -1, axis=1)
    change = np.sign(turn) * np.sign(nxt_turn) < 0
    with np.errstate(invalid="ignore", divide="ignore"):
        weight = np.where(change, turn / (turn - nxt_turn), 0.0)
    at_root = np.where(change, gain + weight * (nxt_gain - gain), -np.inf)
    best = at_root.max(axis=1)
    return np.where(np.isfinite(best), best, np.nan)


def _check(amplitude, omega_ratio, epsilon, phases, steps):
    a = float(as_finite_array("amplitude", amplitude))
    if not 0 < a < math.pi:
        raise InputError(f"amplitude must lie in (0, pi) rad, got {amplitude!r}")
    rho, eps = check_hill_point(omega_ratio, epsilon)
    check_int_range("phases", phases, 4)
    check_int_range("steps", steps, 4)
    return a, *np.broadcast_arrays(rho, eps)


def locked_growth(amplitude: float, omega_ratio, epsilon, *, phases: int = PHASES,
                  steps: int = STEPS) -> np.ndarray:
    """Energy gain per modulation period of a swing of amplitude A at its best locked phase.

    Parameters
    ----------
    amplitude : float
        Swing amplitude A at the start of the period, rad, in (0, pi).
    omega_ratio : array_like
        ``Omega / omega0`` (dimensionless), > 0.
    epsilon : array_like
        Relative modulation depth, in [0, 1); broadcast with ``omega_ratio``.
    phases, steps : int
        Modulation phases per point and RK6 steps per period (see the module docstring).

    Returns
    -------
    ndarray, broadcast shape of the inputs
        ``E(T)/E(0)`` at the locked relative phase of largest gain (> 1: inside the
        tongue at this amplitude); NaN where no relative phase locks.
    """
    a, rho, eps = _check(amplitude, omega_ratio, epsilon, phases, steps)
    grid = 2.0 * np.pi * np.arange(phases) / phases
    nodes = 2.0 * np.pi * (np.arange(steps)[:, None] + np.array(_NODES)[None, :]) / steps
    out = np.empty((rho.size, phases, 2))
    _periods(a, np.ascontiguousarray(rho, dtype=float).ravel(),
             np.ascontiguousarray(eps, dtype=float).ravel(), grid,
             np.ascontiguousarray(np.cos(nodes)), np.ascontiguousarray(np.sin(nodes)), out)
    return _best_locked(out).reshape(rho.shape)


def backbone(amplitude) -> np.ndarray:
    """``2 omega(A) / omega0 = pi / K(sin^2(A/2))``: where the principal tongue leans."""
    return 2.0 * swing_frequency_ratio(amplitude)


def finite_amplitude_chart(amplitudes, omega_range=(1.2, 2.6), epsilon_range=(0.0, 0.3),
                           resolution=(141, 31), *, phases: int = PHASES,
                           steps: int = STEPS) -> pd.DataFrame:
    """The locked growth per period on a ``(Omega/omega0, epsilon)`` grid, per amplitude.

    Parameters
    ----------
    amplitudes : sequence of float
        Swing amplitudes A, rad.
    omega_range, epsilon_range : (float, float)
        Grid ranges of ``Omega/omega0`` and epsilon.
    resolution : (int, int)
        Grid points along ``Omega/omega0`` and along epsilon.

    Returns
    -------
    pandas.DataFrame
        Columns ``amplitude, omega_ratio, epsilon, growth`` (growth as in
        :func:`locked_growth`), one row per amplitude and grid point.
    """
    n_rho = check_int_range("resolution (Omega/omega0)", resolution[0], 2)
    n_eps = check_int_range("resolution (epsilon)", resolution[1], 2)
    rho, eps = np.meshgrid(np.linspace(*omega_range, n_rho), np.linspace(*epsilon_range, n_eps))
    frames = [pd.DataFrame({"amplitude": float(a), "omega_ratio": rho.ravel(),
                            "epsilon": eps.ravel(),
                            "growth": locked_growth(a, rho, eps, phases=phases,
                                                    steps=steps).ravel()})
              for a in amplitudes]
    return pd.concat(frames, ignore_index=True)


def tongue_edges(amplitude: float, epsilon: float, omega_range=(1.0, 2.6), *,
                 scan: int = 321, rounds: int = 3) -> tuple[float, float]:
    """Edges ``Omega/omega0`` of the principal tongue at amplitude A and depth epsilon.

    The region of gain > 1 around the largest gain on a ``scan``-point grid of
    ``omega_range``; each edge's bracket is then cut 16-fold ``rounds`` times by a
    17-point grid (both edges in one kernel call per round), to ``spacing / 16**rounds``.
    Its midpoint at small epsilon is the measured backbone (compare :func:`backbone`).
    """
    rho = np.linspace(*omega_range, check_int_range("scan", scan, 3))
    gain = locked_growth(amplitude, rho, epsilon)
    inside = gain > 1.0
    if not inside.any():
        raise InputError(f"no tongue at amplitude {amplitude!r}, epsilon {epsilon!r} in "
                         f"omega_ratio {omega_range}")
    lo, hi = _edges(inside, int(np.nanargmax(np.where(inside, gain, np.nan))))
    if lo == 0 or hi == rho.size - 1:
        raise InputError(f"the tongue at amplitude {amplitude!r} runs out of omega_ratio "
                         f"{omega_range}")
    brackets = np.array([[rho[lo - 1], rho[lo]], [rho[hi + 1], rho[hi]]])  # (outside, inside)
    for _ in range(check_int_range("rounds", rounds, 0)):
        grids = np.linspace(brackets[:, 0], brackets[:, 1], 17, axis=1)
        within = locked_growth(amplitude, grids, epsilon) > 1.0
        for k in range(2):  # the first point inside along each grid, from the outside
            first = int(np.argmax(within[k])) if within[k].any() else 16
            brackets[k] = grids[k, max(first - 1, 0)], grids[k, first]
    left, right = brackets.mean(axis=1)
    return float(left), float(right)


def _edges(inside: np.ndarray, column: int) -> tuple[int, int]:
    """First and last column of the run of True through ``column`` (-1, -1 if False)."""
    if not inside[column]:
        return -1, -1
    lo, hi = column, column
    while lo > 0 and inside[lo - 1]:
        lo -= 1
    while hi < inside.size - 1 and inside[hi + 1]:
        hi += 1
    return lo, hi


def edge_offset_from_floquet(chart: pd.DataFrame) -> int:
    """Largest offset, in grid cells, of the principal-tongue edges from the Floquet ones.

    Parameters
    ----------
    chart : pandas.DataFrame
        One amplitude of :func:`finite_amplitude_chart` (columns ``omega_ratio, epsilon,
        growth`` on a full grid).

    Returns
    -------
    int
        Over every row ``epsilon > 0``, the largest difference between the edges of the
        region gain > 1 and of the small-angle region ``|tr M| > 2``
        (:func:`models.hill.hill_trace` on the same grid), both taken as the run of
        points through the column nearest ``Omega/omega0 = 2`` (the unit is one column).
        For ``A -> 0`` it should be at most 1.
    """
    from models.hill import hill_trace

    grid = chart.pivot_table(index="epsilon", columns="omega_ratio", values="growth",
                             aggfunc="first", dropna=False)
    rho, eps = grid.columns.to_numpy(), grid.index.to_numpy()
    inside = np.nan_to_num(grid.to_numpy(), nan=0.0) > 1.0
    floquet = np.abs(hill_trace(*np.meshgrid(rho, eps))) > 2.0
    centre = int(np.argmin(np.abs(rho - 2.0)))
    offsets = [max(abs(a - b) for a, b in zip(_edges(inside[i], centre),
                                                _edges(floquet[i], centre), strict=True))
               for i in np.flatnonzero(eps > 0)]
    return int(max(offsets, default=0))
