"""Dominant modulation of a cable-length history r(t), and the swing frequency.

A forcing is placed on the Mathieu/Hill charts at its dominant modulation frequency and
depth: the largest peak of the spectrum of the linearly detrended r(t) (docs/MODEL.md §4).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from models.checks import InputError

__all__ = ["Modulation", "dominant_modulation", "swing_frequency"]


@dataclass(frozen=True)
class Modulation:
    """Dominant harmonic of a detrended length history.

    Attributes
    ----------
    frequency : float
        Angular frequency Omega of the largest spectral peak, rad/s.
    depth : float
        Relative depth epsilon: amplitude of that harmonic over the mean length.
    mean_length : float
        Time-mean of r(t), m.
    """

    frequency: float
    depth: float
    mean_length: float


def dominant_modulation(t: np.ndarray, r: np.ndarray, oversample: int = 8,
                        min_frequency: float = 0.0) -> Modulation:
    """Largest harmonic of the linearly detrended ``r(t)``.

    Parameters
    ----------
    t : ndarray, shape (n,)
        Sample times, s; resampled linearly onto a uniform grid if not uniform.
    r : ndarray, shape (n,)
        Cable length, m.
    oversample : int
        Zero-padding factor of the FFT (finer frequency grid for the peak).
    min_frequency : float
        Lowest angular frequency searched for the peak, rad/s. A forcing whose mean length
        drifts slowly (shorten, then let out) has most of its detrended variance far below
        the pumping frequency; pass e.g. half the swing frequency to find the pumping.

    Returns
    -------
    Modulation

    Notes
    -----
    A Hann window reduces leakage; the peak amplitude is corrected for the window's
    coherent gain (0.5), and the peak is refined by parabolic interpolation of the
    log-magnitude over the three bins around it.
    """
    t = np.asarray(t, dtype=float)
    r = np.asarray(r, dtype=float)
    if t.ndim != 1 or t.shape != r.shape or t.size < 8:
        raise InputError(f"t and r must be 1-D of equal length >= 8, got {t.shape}, {r.shape}")
    grid = np.linspace(t[0], t[-1], t.size)
    r = np.interp(grid, t, r)
    mean_length = float(np.mean(r))
    trend = np.polyval(np.polyfit(grid, r, 1), grid)
    window = np.hanning(grid.size)
    n_fft = oversample * grid.size
    spectrum = np.abs(np.fft.rfft((r - trend) * window, n=n_fft))
    dt = grid[1] - grid[0]
    frequencies = 2 * np.pi * np.fft.rfftfreq(n_fft, dt)
    spectrum[frequencies < max(min_frequency, frequencies[1])] = 0.0
    k = int(np.argmax(spectrum))
    shift = 0.0
    if 0 < k < spectrum.size - 1 and spectrum[k - 1] > 0 and spectrum[k + 1] > 0:
        a, b, c = np.log(spectrum[k - 1 : k + 2])
        shift = 0.5 * (a - c) / (a - 2 * b + c)
    frequency = 2 * np.pi * (k + shift) / (n_fft * dt)
    amplitude = 2 * spectrum[k] / (0.5 * grid.size)
    return Modulation(float(frequency), float(amplitude / mean_length), mean_length)


def swing_frequency(t_bottom: np.ndarray) -> float:
    """Mean angular frequency of the swing, rad/s, from successive bottom crossings.

    Two bottom crossings per period, so ``omega = pi / mean(spacing)``.
    """
    t_bottom = np.asarray(t_bottom, dtype=float)
    if t_bottom.size < 2:
        raise InputError("need at least two bottom crossings to measure the swing frequency")
    return float(np.pi / np.mean(np.diff(t_bottom)))
