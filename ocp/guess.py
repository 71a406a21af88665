"""Initial guesses for the collocation NLP: simulated trajectories of simple cable laws,
and the prolongation of a solution onto a mesh twice as fine.

A guess must fill every collocation state, so each is built by integrating the dynamics
(classical RK4 with sub-steps, on :func:`models.dynamics.rhs_scalar`) under a
piecewise-constant u, sampling the state at the collocation points.
"""

from __future__ import annotations

import numpy as np

from models.dynamics import amplitude_from_energy, angular_energy, rhs_scalar
from ocp.collocation import Layout, Transcription, collocation_coefficients
from ocp.problem import Collocation, Problem

__all__ = ["simulated_guess", "prolong", "restrict", "pumping_guess", "phase_locked_guess",
           "steady_speed"]


def _rk4(x: np.ndarray, u: float, span: float, g: float, substeps: int) -> np.ndarray:
    dt = span / substeps
    for _ in range(substeps):
        k1 = np.array(rhs_scalar(x, u, g))
        k2 = np.array(rhs_scalar(x + 0.5 * dt * k1, u, g))
        k3 = np.array(rhs_scalar(x + 0.5 * dt * k2, u, g))
        k4 = np.array(rhs_scalar(x + dt * k3, u, g))
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return x


def simulated_guess(transcription: Transcription, u: np.ndarray, substeps: int = 4) -> np.ndarray:
    """The decision vector of the trajectory that the piecewise-constant ``u`` produces.

    Parameters
    ----------
    transcription : Transcription
    u : ndarray, shape (N,)
        Cable speed per interval, m/s (clipped into the speed bounds).
    substeps : int
        RK4 steps per interval (the state need only be a good guess, not exact).
    """
    lim = transcription.problem.limits
    u = np.clip(np.asarray(u, dtype=float), -lim.pull_speed, lim.let_speed)
    method, lay, h = transcription.method, transcription.layout, transcription.h
    g = transcription.problem.pendulum.g
    tau, _, _ = collocation_coefficients(method.degree, method.scheme)
    x = np.zeros((3, method.intervals + 1))
    xc = np.zeros((3, method.degree, method.intervals))
    x[:, 0] = transcription.problem.pendulum.initial_state
    for k, speed in enumerate(u):
        for j, point in enumerate(tau[1:]):
            xc[:, j, k] = _rk4(x[:, k], speed, point * h, g, max(1, round(point * substeps)))
        x[:, k + 1] = _rk4(x[:, k], speed, h, g, substeps)
    return lay.pack(x, xc, _split(u, lay))


def _split(u: np.ndarray, lay: Layout) -> np.ndarray:
    if lay.controls == 1:
        return u[None, :]
    return np.vstack([np.maximum(u, 0.0), np.maximum(-u, 0.0)])


def steady_speed(problem: Problem) -> float:
    """The constant cable speed closest to zero that the descent and length bounds allow
    for r(T), m/s."""
    low, high = problem.final_length_bounds
    r0, T = problem.pendulum.length, problem.horizon.duration
    return float(np.clip(0.0, (low - r0) / T, (high - r0) / T))


def pumping_guess(problem: Problem, intervals: int, depth: float,
                  phase: float = 0.0) -> np.ndarray:
    """Cable speed that pumps at twice the small-swing frequency, m/s, shape (N,).

    ``u = v_mean + depth * cos(2 omega0 t + phase)``: with phase 0 and a swing released from
    an extreme at t = 0, this pulls in at the bottoms and lets out at the extremes. ``v_mean``
    is :func:`steady_speed`.
    """
    omega0 = np.sqrt(problem.pendulum.g / problem.pendulum.length)
    v_mean = steady_speed(problem)
    h = problem.horizon.duration / intervals
    t_mid = h * (np.arange(intervals) + 0.5)
    return v_mean + depth * np.cos(2 * omega0 * t_mid + phase)


def prolong(w: np.ndarray, coarse_method: Collocation, fine_method: Collocation,
            controls: int) -> np.ndarray:
    """Carry a solution onto a mesh with ``refine`` times as many intervals, exactly.

    ``w`` is a decision vector on ``coarse_method``'s mesh with ``controls`` control rows
    (see :class:`ocp.collocation.Layout`). Each coarse interval's state polynomial is
    evaluated at the fine mesh and collocation
    points inside it; u keeps its value on every sub-interval, so the fine guess represents
    the same control.
    """
    refine, rest = divmod(fine_method.intervals, coarse_method.intervals)
    if rest:
        raise ValueError("the fine mesh must refine the coarse one by a whole factor")
    values = Layout.for_method(coarse_method, controls).unpack(w)
    tau_c, _, _ = collocation_coefficients(coarse_method.degree, coarse_method.scheme)
    tau_f, _, _ = collocation_coefficients(fine_method.degree, fine_method.scheme)
    # fine points inside one coarse interval, in the coarse interval's unit time
    starts = np.arange(refine) / refine
    fine_points = (starts[:, None] + tau_f[None, :] / refine).ravel()
    basis = _lagrange_matrix(tau_c, fine_points)  # (len(fine_points), d_c + 1)
    nodes = np.concatenate([values["x"][:, :-1, None], values["xc"].transpose(0, 2, 1)],
                           axis=2)  # (3, N, d_c + 1)
    samples = np.einsum("knr,pr->knp", nodes, basis).reshape(3, -1, refine, tau_f.size)
    n_fine, d_fine = fine_method.intervals, fine_method.degree
    x = np.concatenate([samples[:, :, :, 0].reshape(3, n_fine), values["x"][:, -1:]], axis=1)
    xc = samples[:, :, :, 1:].reshape(3, n_fine, d_fine).transpose(0, 2, 1)
    u_split = np.repeat(values["u_split"], refine, axis=1)
    return Layout.for_method(fine_method, controls).pack(x, xc, u_split)


def restrict(u: np.ndarray, intervals: int) -> np.ndarray:
    """Average a fine-mesh control onto a mesh with fewer intervals (a whole factor): the
    opposite direction of :func:`prolong`, for controls only, m/s."""
    return np.asarray(u, dtype=float).reshape(intervals, -1).mean(axis=1)


def _lagrange_matrix(nodes: np.ndarray, points: np.ndarray) -> np.ndarray:
    """``B[p, r]``: the Lagrange basis polynomial of node r evaluated at ``points[p]``."""
    basis = np.ones((points.size, nodes.size))
    for r, node in enumerate(nodes):
        for s, other in enumerate(nodes):
            if s != r:
                basis[:, r] *= (points - other) / (node - other)
    return basis


def phase_locked_guess(problem: Problem, intervals: int, pull_below: float,
                       let_above: float | None = None, coast: float = 0.0,
                       substeps: int = 4, return_below: float | None = None) -> np.ndarray:
    """Cable speed of a phase-locked feedback law, simulated in closed loop, m/s, shape (N,).

    On each interval, from the swing's quarter phase at its start (0 at the bottom, 1 at the
    extremes, from the amplitude that the angular energy implies): pull in at full speed
    below ``pull_below``, let out at full speed above ``let_above`` (default: the same
    phase), and move at ``coast`` m/s in between. Unlike a fixed-frequency pumping guess it
    stays in step with the swing as the amplitude and the length change.

    With ``return_below``, the law shortens the cable and then lengthens it back: once the
    length still missing to the lowest allowed r(T) needs the rest of the horizon at the
    mean speed of a law switching at ``return_below``, it switches there for good. (In a
    small swing the quarter phase runs uniformly in time, so a law switching at s moves the
    cable at ``let_speed (1 - s) - pull_speed s`` on average; larger swings let out faster
    than that, so r(T) ends at or somewhat above the bound.) Shorter swings are faster and pump
    more often, so this is the shape of the best optima found without a stroke budget.
    """
    let_above = pull_below if let_above is None else let_above
    lim, g = problem.limits, problem.pendulum.g
    T = problem.horizon.duration
    h = T / intervals
    r_final = problem.final_length_bounds[0]
    if return_below is not None:
        return_speed = lim.let_speed * (1 - return_below) - lim.pull_speed * return_below
    x = np.array(problem.pendulum.initial_state, dtype=float)
    u = np.zeros(intervals)
    for k in range(intervals):
        if (return_below is not None and return_speed > 0
                and r_final - x[2] > return_speed * (T - (k + 2) * h)):
            pull_below = let_above = return_below
        phase = _quarter_phase_of_state(x, g)
        u[k] = (-lim.pull_speed if phase < pull_below
                else lim.let_speed if phase > let_above else coast)
        x = _rk4(x, u[k], h, g, substeps)
    return u


def _quarter_phase_of_state(x: np.ndarray, g: float) -> float:
    theta, omega, r = x
    amplitude = float(amplitude_from_energy(angular_energy(theta, omega, r, g), r, g))
    if not np.isfinite(amplitude):  # over the top: no extremes, call it mid-quarter
        return 0.5
    ratio = min(abs(theta) / amplitude, 1.0) if amplitude > 0 else 0.0
    return float((2 / np.pi) * np.arcsin(ratio))
