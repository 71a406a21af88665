"""The constant-length small-angle pendulum as a python-control state-space model.

``theta'' + 2 zeta omega0 theta' + omega0^2 theta = w``, ``omega0 = sqrt(g / L)``: the
ε = 0 limit of the Hill equation of :mod:`models.hill`. Its poles give the frequency
``omega0`` that scales the stability charts, and its damping ratio.
"""

from __future__ import annotations

import control
import numpy as np

from models.checks import InputError, check_nonnegative, check_positive
from models.dynamics import G

__all__ = ["constant_length_model", "natural_frequency"]


def constant_length_model(length: float, zeta: float = 0.0, g: float = G) -> control.StateSpace:
    """Linearised pendulum of fixed length with linear damping, as ``control.StateSpace``.

    Parameters
    ----------
    length : float
        Cable length L, m.
    zeta : float
        Damping ratio (dimensionless), >= 0.
    g : float
        Gravity, m/s^2.

    Returns
    -------
    control.StateSpace
        States ``[theta (rad), theta' (rad/s)]``, input ``w`` (an applied angular
        acceleration, rad/s^2), output ``theta``.

    Notes
    -----
    ``A = [[0, 1], [-omega0^2, -2 zeta omega0]]``, the standard second-order system
    (Ogata, *Modern Control Engineering*, 5th ed. (2010), §5-3); ``omega0^2 = g/L`` is
    the small-angle limit of ``r theta'' + 2 r' theta' + g sin theta = 0`` at ``r' = 0``.
    """
    length = check_positive("length", length)
    zeta = check_nonnegative("zeta", zeta)
    g = check_positive("g", g)
    omega0 = np.sqrt(g / length)
    a = [[0.0, 1.0], [-(omega0**2), -2.0 * zeta * omega0]]
    return control.ss(a, [[0.0], [1.0]], [[1.0, 0.0]], [[0.0]])


def natural_frequency(system: control.StateSpace) -> tuple[float, float]:
    """Natural frequency, rad/s, and damping ratio of a second-order model, via ``control.damp``.

    Parameters
    ----------
    system : control.StateSpace
        A two-state model such as :func:`constant_length_model`.

    Returns
    -------
    (float, float)
        ``omega0 = sqrt(p1 p2)`` and ``zeta = -(p1 + p2) / (2 omega0)`` from the poles
        ``p1, p2`` (``control.damp`` gives each pole's ``|p|`` and ``-Re(p)/|p|``).

    Notes
    -----
    The characteristic polynomial is ``s^2 + 2 zeta omega0 s + omega0^2`` (Ogata (2010),
    §5-3), so the product and sum of the poles give both numbers, under- or overdamped.
    """
    if not isinstance(system, control.StateSpace) or system.nstates != 2:
        raise InputError(f"system must be a two-state control.StateSpace, got {system!r}")
    wn, zeta, _ = control.damp(system, doprint=False)
    omega0 = float(np.sqrt(wn[0] * wn[1]))  # product of the poles = omega0^2
    return omega0, float((zeta[0] * wn[0] + zeta[1] * wn[1]) / (2.0 * omega0))
