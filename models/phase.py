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


def arc_phases(t: np.ndarray, phase: np.ndarray, u: np.ndarray) -> tuple[float, float]:
    """Mean quarter phase of the pull-in (u < 0) and let-out (u > 0) arcs, weighted by
    |u| dt: ``∫ |u| phase dt / ∫ |u| dt`` over each, by the trapezoidal rule on the samples.

    Weighting by time, not by sample, matters for unevenly sampled trajectories: a
    switching-time solution is sampled as often on an arc of 1e-7 s as on one of 2 s, and
    counted by sample such an arc would move the mean phase by a few hundredths.

    Parameters
    ----------
    t : ndarray, shape (n,)
        Sample times, s, non-decreasing.
    phase, u : ndarray, shape (n,)
        Quarter phase (:func:`quarter_phase`) and cable speed (m/s) at the samples.

    Returns
    -------
    pull_phase, let_phase : float
        NaN for an arc type that never occurs.
    """
    t = np.asarray(t, dtype=float)
    phase = np.asarray(phase, dtype=float)
    u = np.asarray(u, dtype=float)
    if not t.shape == phase.shape == u.shape:
        raise InputError(f"t, phase and u must have the same shape, got {t.shape}, "
                         f"{phase.shape}, {u.shape}")
    means = []
    for weight in (np.where(u < 0, -u, 0.0), np.where(u > 0, u, 0.0)):
        total = _trapezoid(weight, t)
        means.append(_trapezoid(weight * phase, t) / total if total > 0 else float("nan"))
    return means[0], means[1]


def _trapezoid(y: np.ndarray, t: np.ndarray) -> float:
    return float(0.5 * np.sum((y[1:] + y[:-1]) * np.diff(t)))
