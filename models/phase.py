"""Where a trajectory is within its swing: the quarter phase of docs/MODEL.md §2–3.

The phase is 0 at the bottom (theta = 0) and 1 at either extreme (omega = 0), mirror
symmetric; from a sampled trajectory it is ``(2/pi) arcsin(|theta| / theta_amp)`` with
``theta_amp`` the extreme of the current half-swing (between two bottom crossings).
"""

from __future__ import annotations

import numpy as np

from models.checks import InputError

__all__ = ["quarter_phase", "arc_phases"]


def quarter_phase(t: np.ndarray, theta: np.ndarray, t_bottom: np.ndarray) -> np.ndarray:
    """Quarter phase in [0, 1] at each sample.

    Parameters
    ----------
    t, theta : ndarray, shape (n,)
        Sample times (s) and angles (rad); sample densely enough to catch each extreme.
    t_bottom : ndarray
        Bottom-crossing times, s (e.g. ``Trajectory.t_bottom``).

    Returns
    -------
    ndarray, shape (n,)
    """
    t = np.asarray(t, dtype=float)
    magnitude = np.abs(np.asarray(theta, dtype=float))
    if t.shape != magnitude.shape:
        raise InputError(f"t and theta must have the same shape, got {t.shape}, {magnitude.shape}")
    half_swing = np.searchsorted(np.asarray(t_bottom, dtype=float), t, side="right")
    extreme = np.zeros(int(half_swing.max()) + 1 if t.size else 1)
    np.maximum.at(extreme, half_swing, magnitude)
    amplitude = extreme[half_swing]
    with np.errstate(invalid="ignore", divide="ignore"):
        ratio = np.where(amplitude > 0, magnitude / amplitude, 0.0)
    return (2 / np.pi) * np.arcsin(np.clip(ratio, 0.0, 1.0))


def arc_phases(phase: np.ndarray, u: np.ndarray) -> tuple[float, float]:
    """|u|-weighted mean phase of the pull-in (u < 0) and let-out (u > 0) arcs.

    Returns NaN for an arc type that never occurs.
    """
    phase = np.asarray(phase, dtype=float)
    u = np.asarray(u, dtype=float)
    pull = np.where(u < 0, -u, 0.0)
    let = np.where(u > 0, u, 0.0)
    mean = [float(np.sum(w * phase) / np.sum(w)) if np.sum(w) > 0 else float("nan")
            for w in (pull, let)]
    return mean[0], mean[1]
