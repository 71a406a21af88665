"""The swing's own frequency at finite amplitude, and a forcing placed against it.

A pendulum of length L swinging with amplitude A has the exact period
``4 K(k) / omega0``, ``k = sin(A/2)``, ``omega0 = sqrt(g/L)`` (``K`` the complete elliptic
integral of the first kind): at 1-2 rad its frequency is 6-25 % below omega0, so a forcing
phase-locked to a large swing sits well below ``Omega/omega0 = 2`` on the small-angle
chart, and near ``Omega/omega(A) = 2`` on the swing's own axis.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.special import ellipk

from models.checks import InputError, check_positive
from models.dynamics import G
from models.hill import place_forcing
from models.spectrum import swing_frequency

__all__ = [
    "swing_frequency_ratio",
    "HalfSwings",
    "half_swings",
    "SwingPlacement",
    "place_forcing_at_swing",
]


def swing_frequency_ratio(amplitude) -> np.ndarray:
    """``omega(A) / omega0 = pi / (2 K(sin^2(A/2)))`` for amplitudes ``A`` in [0, pi), rad.

    Notes
    -----
    The period of the simple pendulum is ``4 K(k) / omega0`` with modulus ``k = sin(A/2)``
    (scipy's ``ellipk`` takes the parameter ``m = k^2``); Abramowitz & Stegun (1964),
    17.3; Landau & Lifshitz, *Mechanics*, §11, problem 1. Small A: ``1 - A^2/16``.
    """
    a = np.asarray(amplitude, dtype=float)
    bad = ~np.isfinite(a) | (a < 0) | (a >= np.pi)
    if bad.any():
        raise InputError(f"amplitude must lie in [0, pi) rad, got {float(a[bad].flat[0])!r}")
    return np.pi / (2.0 * ellipk(np.sin(a / 2.0) ** 2))


@dataclass(frozen=True)
class HalfSwings:
    """Every complete half swing (bottom crossing to bottom crossing) of a sampled run.

    Attributes
    ----------
    t_bottom : ndarray, shape (n + 1,)
        Bottom crossings, s (linear interpolation between samples).
    amplitude : ndarray, shape (n,)
        ``|theta|`` at the extreme of each half swing, rad (parabola through the three
        samples around the largest one).
    length : ndarray, shape (n,)
        Cable length at that extreme, m.
    """

    t_bottom: np.ndarray
    amplitude: np.ndarray
    length: np.ndarray


def _peak(t, y, i):
    """Vertex of the parabola through samples i - 1, i, i + 1 (uniform or not)."""
    if i == 0 or i == y.size - 1:
        return y[i]
    coef = np.polyfit(t[i - 1:i + 2] - t[i], y[i - 1:i + 2], 2)
    if coef[0] >= 0:
        return y[i]
    return float(np.polyval(coef, -coef[1] / (2 * coef[0])))


def half_swings(t, theta, r) -> HalfSwings:
    """Bottom crossings, amplitudes and lengths of the half swings of ``theta(t)``.

    Parameters
    ----------
    t, theta, r : ndarray, shape (m,)
        Sample times (s), angle (rad) and cable length (m) of a run that swings (no full
        turn); a few tens of samples per period suffice.
    """
    t, theta, r = (np.asarray(v, dtype=float) for v in (t, theta, r))
    if t.ndim != 1 or not t.shape == theta.shape == r.shape:
        raise InputError(f"t, theta and r must be 1-D of equal length, got {t.shape}, "
                         f"{theta.shape}, {r.shape}")
    cross = np.flatnonzero(np.sign(theta[:-1]) * np.sign(theta[1:]) < 0)
    if cross.size < 3:
        raise InputError("need at least three bottom crossings to measure the half swings")
    t_bottom = t[cross] - theta[cross] * (t[cross + 1] - t[cross]) / (theta[cross + 1]
                                                                       - theta[cross])
    amplitude, length = [], []
    for lo, hi in zip(cross[:-1] + 1, cross[1:] + 1, strict=True):
        i = lo + int(np.argmax(np.abs(theta[lo:hi])))
        amplitude.append(abs(_peak(t, np.abs(theta), i)))
        length.append(r[i])
    return HalfSwings(t_bottom, np.array(amplitude), np.array(length))


@dataclass(frozen=True)
class SwingPlacement:
    """A forcing on the small-angle chart and against its swing's own frequency.

    Attributes
    ----------
    omega_ratio, epsilon : float
        ``Omega/omega0`` and depth of the dominant modulation of r(t)
        (:func:`models.hill.place_forcing`; omega0 at the mean length).
    amplitude : float
        Time-weighted mean amplitude of the half swings, rad.
    swing_ratio : float
        ``omega(A)/omega0``: the mean swing frequency from the exact period of each half
        swing, ``pi n / sum_i 2 K(k_i) sqrt(r_i/g)``, over omega0.
    measured_swing_ratio : float
        The same from the bottom crossings, ``pi / mean spacing``, over omega0 (a check).
    """

    omega_ratio: float
    epsilon: float
    amplitude: float
    swing_ratio: float
    measured_swing_ratio: float

    @property
    def omega_ratio_swing(self) -> float:
        """``Omega / omega(A)``: the forcing against the swing's own frequency."""
        return self.omega_ratio / self.swing_ratio


def place_forcing_at_swing(t, theta, r, *, g: float = G,
                           min_ratio: float = 0.5) -> SwingPlacement:
    """Place a forcing at ``Omega/omega0`` and at ``Omega/omega(A)``, A from its swing.

    Parameters
    ----------
    t, theta, r : ndarray, shape (m,)
        Sampled run: s, rad, m.
    g : float
        Gravity, m/s^2.
    min_ratio : float
        As in :func:`models.hill.place_forcing`.

    Returns
    -------
    SwingPlacement
    """
    g = check_positive("g", g)
    swings = half_swings(t, theta, r)
    omega0 = float(np.sqrt(g / np.mean(np.asarray(r, dtype=float))))
    omega_ratio, epsilon = place_forcing(t, r, omega0, g=g, min_ratio=min_ratio)
    half_periods = np.pi / (swing_frequency_ratio(swings.amplitude)
                            * np.sqrt(g / swings.length))
    spacing = np.diff(swings.t_bottom)
    return SwingPlacement(
        omega_ratio=float(omega_ratio), epsilon=float(epsilon),
        amplitude=float(np.sum(swings.amplitude * spacing) / np.sum(spacing)),
        swing_ratio=float(np.pi * half_periods.size / np.sum(half_periods) / omega0),
        measured_swing_ratio=float(swing_frequency(swings.t_bottom) / omega0))
