"""Initial guesses for the collocation NLP: the structured starts of the search (simple
cable laws simulated in closed loop), the decision vector of a simulated control, and the
prolongation of a solution onto a finer mesh.

A guess must fill every collocation state, so each is built by integrating the dynamics
(classical RK4 with sub-steps, on :func:`models.dynamics.rhs_scalar`) under a
piecewise-constant u, sampling the state at the collocation points.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from models.dynamics import rhs_scalar
from models.fastsim import energy_numba, rhs_numba
from ocp.collocation import Transcription
from ocp.declaration import cable_travel
from ocp.problem import Problem

__all__ = ["rk4_hold", "simulated_guess", "prolong", "restrict", "grid_average",
           "pumping_guess", "phase_locked_guess", "steady_speed", "default_guesses",
           "SWITCH_PHASES", "RETURN_SWITCH_PHASES"]


def rk4_hold(x: np.ndarray, u: float, span: float, g: float, substeps: int,
             damping: float = 0.0, drag: float = 0.0) -> np.ndarray:
    """The state (theta rad, omega rad/s, r m) after ``span`` s at constant cable speed
    ``u`` (m/s): ``substeps`` classical RK4 steps of the model's right-hand side, with its
    damping (1/s) and drag (1/m) (a guess's roll-out, not a verification)."""
    return rk4_steps(lambda y: rhs_scalar(y, u, g, False, damping, drag), x, span, substeps)


def rk4_steps(rate, x: np.ndarray, span: float, substeps: int) -> np.ndarray:
    """``substeps`` classical RK4 steps of ``x' = rate(x)`` over ``span`` (a guess's
    roll-out at a fixed control, not a verification)."""
    dt = span / substeps
    for _ in range(substeps):
        k1 = np.array(rate(x))
        k2 = np.array(rate(x + 0.5 * dt * k1))
        k3 = np.array(rate(x + 0.5 * dt * k2))
        k4 = np.array(rate(x + dt * k3))
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return x


def simulated_guess(transcription: Transcription, u: np.ndarray, substeps: int = 4,
                    durations: np.ndarray | None = None) -> np.ndarray:
    """The decision vector of the trajectory that the piecewise-constant ``u`` produces.

    Parameters
    ----------
    transcription : Transcription
    u : ndarray, shape (M,)
        Cable speed per interval, m/s (clipped into the speed bounds; on intervals whose
        speed the grid fixes, the fixed value is used).
    substeps : int
        RK4 steps per interval (the state need only be a good guess, not exact).
    durations : ndarray, optional
        Segment durations, for a grid whose durations are free (default: the grid's).
    """
    dec, grid = transcription.declaration, transcription.grid
    low, high = dec.speed_bounds
    fixed = grid.fixed_speeds
    u = np.where(np.isnan(fixed), np.clip(np.asarray(u, dtype=float), low, high), fixed)
    lengths = np.asarray(grid.interval_lengths(durations), dtype=float)
    fractions = np.asarray(transcription.collocation_fractions, dtype=float)
    steps = np.array([max(1, round(point * substeps)) for point in fractions], dtype=np.int64)
    x, xc = _held_states(np.asarray(dec.initial_state, dtype=float), u, lengths, fractions,
                         steps, substeps, dec.g, dec.damping, dec.drag)
    return transcription.pack(x, xc, u, durations if grid.free_durations else None)


@njit(cache=True)
def _rk4_hold_numba(theta, omega, r, u, span, steps, g, damping, drag):
    """:func:`rk4_hold` in numba: ``steps`` RK4 steps over ``span`` s at cable speed u."""
    dt = span / steps
    for _ in range(steps):
        a1, b1, _ = rhs_numba(theta, omega, r, u, g, False, damping, drag)
        a2, b2, _ = rhs_numba(theta + 0.5 * dt * a1, omega + 0.5 * dt * b1, r + 0.5 * dt * u,
                              u, g, False, damping, drag)
        a3, b3, _ = rhs_numba(theta + 0.5 * dt * a2, omega + 0.5 * dt * b2, r + 0.5 * dt * u,
                              u, g, False, damping, drag)
        a4, b4, _ = rhs_numba(theta + dt * a3, omega + dt * b3, r + dt * u, u, g, False,
                              damping, drag)
        theta = theta + dt / 6 * (a1 + 2 * a2 + 2 * a3 + a4)
        omega = omega + dt / 6 * (b1 + 2 * b2 + 2 * b3 + b4)
        r = r + dt / 6 * (u + 2 * u + 2 * u + u)
    return theta, omega, r


@njit(cache=True)
def _held_states(x0, u, lengths, fractions, steps, substeps, g, damping, drag):
    """States at the nodes (3, N + 1) and collocation points (3, d, N) of a piecewise-
    constant u, each interval and point rolled out from the interval's start node."""
    n, d = u.size, fractions.size
    x = np.zeros((3, n + 1))
    xc = np.zeros((3, d, n))
    x[:, 0] = x0
    for k in range(n):
        theta, omega, r = x[0, k], x[1, k], x[2, k]
        for j in range(d):
            xc[0, j, k], xc[1, j, k], xc[2, j, k] = _rk4_hold_numba(
                theta, omega, r, u[k], fractions[j] * lengths[k], steps[j], g, damping, drag)
        x[0, k + 1], x[1, k + 1], x[2, k + 1] = _rk4_hold_numba(
            theta, omega, r, u[k], lengths[k], substeps, g, damping, drag)
    return x, xc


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


def prolong(w: np.ndarray, coarse: Transcription, fine: Transcription) -> np.ndarray:
    """Carry a solution onto a uniform mesh with a whole multiple of the intervals, exactly.

    Each coarse interval's state polynomial is evaluated at the fine mesh and collocation
    points inside it; u keeps its value on every sub-interval, so the fine guess represents
    the same control.
    """
    refine, rest = divmod(fine.grid.total_intervals, coarse.grid.total_intervals)
    if rest or len(coarse.grid.intervals) != 1 or len(fine.grid.intervals) != 1:
        raise ValueError("the fine mesh must refine the uniform coarse one by a whole factor")
    values = coarse.unpack(w)
    tau_c = np.append(0.0, coarse.collocation_fractions)
    tau_f = np.append(0.0, fine.collocation_fractions)
    # fine points inside one coarse interval, in the coarse interval's unit time
    starts = np.arange(refine) / refine
    fine_points = (starts[:, None] + tau_f[None, :] / refine).ravel()
    basis = _lagrange_matrix(tau_c, fine_points)  # (len(fine_points), d_c + 1)
    nodes = np.concatenate([values["x"][:, :-1, None], values["xc"].transpose(0, 2, 1)],
                           axis=2)  # (3, N, d_c + 1)
    samples = np.einsum("knr,pr->knp", nodes, basis).reshape(3, -1, refine, tau_f.size)
    n_fine, d_fine = fine.grid.total_intervals, fine.method.degree
    x = np.concatenate([samples[:, :, :, 0].reshape(3, n_fine), values["x"][:, -1:]], axis=1)
    xc = samples[:, :, :, 1:].reshape(3, n_fine, d_fine).transpose(0, 2, 1)
    return fine.pack(x, xc, np.repeat(values["u"], refine))


def grid_average(t: np.ndarray, u: np.ndarray, mesh: np.ndarray) -> np.ndarray:
    """Mean of a step function over each interval of ``mesh``, m/s.

    ``u[k]`` holds on ``[t[k], t[k+1])`` (a last extra value is ignored); the integral of a
    step function is piecewise linear, so interpolating it at the mesh nodes is exact: the
    result has the same cable travel between nodes and no more stroke.
    """
    t, u = np.asarray(t, float), np.asarray(u, float)[: len(t) - 1]
    travel = np.concatenate([[0.0], np.cumsum(u * np.diff(t))])
    return np.diff(np.interp(mesh, t, travel)) / np.diff(mesh)


def restrict(u: np.ndarray, intervals: int) -> np.ndarray:
    """Average a fine-mesh control onto a mesh with fewer intervals (a whole factor): the
    opposite direction of :func:`prolong`, for controls only, m/s."""
    return np.asarray(u, dtype=float).reshape(intervals, -1).mean(axis=1)


# ------------------------------------------------------------ the structured starts
PUMP_DEPTHS = (1.0,)
PUMP_PHASES = (0.5,)
SWITCH_PHASES = (0.67, 0.7, 0.75)
"""Switch phases of the phase-locked guesses (pull in below, let out above)."""
RETURN_SWITCH_PHASES = ((0.78, 0.4), (0.78, 0.5))
"""(shorten, return) switch phases of the phase-locked guesses that shorten the cable and
then let it back out to the lowest allowed r(T) (:func:`phase_locked_guess`)."""
CEILINGS = ((1.45, True), (1.55, False))
"""(amplitude ceiling, rad; let out anywhere) of the ceiling guesses (:func:`ceiling_guess`).
With a taut cable the swing cannot pass |θ| = π/2 at its turning points, so optima that
pump hard ride a ceiling just below it: on the benchmark's p18 (a 2.6-m cable, equal
speeds, a minimum descent) the pipeline's other starts end at 80.808136, the ceiling
guess at 1.45 rad at 84.305725. Not under a stroke budget: riding the ceiling spends the
budget on letting out, and on p01 (a 2.6-m budget) the two starts took the reported
optimum from 1.652505 to 1.645806."""


def _travel(u: np.ndarray, h: float) -> float:
    """Cable travel of ``u`` on a uniform mesh of intervals ``h``, m."""
    return cable_travel(h * np.arange(np.size(u) + 1), u)


def _fit_stroke(u: np.ndarray, steady: float, h: float, stroke: float) -> np.ndarray:
    """Shrink the oscillating part of ``u`` until its cable travel fits the budget."""
    if _travel(u, h) <= stroke:
        return u
    low, high = 0.0, 1.0
    for _ in range(40):
        mid = 0.5 * (low + high)
        fits = _travel(steady + mid * (u - steady), h) <= stroke
        low, high = (mid, high) if fits else (low, mid)
    return steady + low * (u - steady)


def default_guesses(problem: Problem, intervals: int) -> dict[str, np.ndarray]:
    """The structured cable-speed guesses on a mesh of ``intervals`` (label -> u, m/s)."""
    lim = problem.limits
    steady = steady_speed(problem)
    h = problem.horizon.duration / intervals
    guesses = {"steady descent": np.full(intervals, steady)}
    for switch in SWITCH_PHASES:
        u = phase_locked_guess(problem, intervals, switch)
        guesses[f"phase-locked switch {switch:g}"] = _fit_stroke(u, steady, h, lim.stroke)
    for switch, back in RETURN_SWITCH_PHASES:
        u = phase_locked_guess(problem, intervals, switch, return_below=back)
        guesses[f"phase-locked switch {switch:g} then {back:g}"] = _fit_stroke(
            u, steady, h, lim.stroke)
    if lim.has_stroke_budget:
        guesses["phase-locked impulses in budget"] = _impulses_in_budget(problem, intervals,
                                                                         steady)
    for ceiling, anywhere in () if lim.has_stroke_budget else CEILINGS:
        where = "anywhere" if anywhere else "where it adds energy"
        guesses[f"ceiling {ceiling:g} rad, let out {where}"] = ceiling_guess(
            problem, intervals, ceiling, anywhere)
    scale = min(lim.pull_speed, lim.let_speed) or max(lim.pull_speed, lim.let_speed)
    if scale > 0:
        for depth in PUMP_DEPTHS:
            for phase in PUMP_PHASES:
                u = np.clip(pumping_guess(problem, intervals, depth * scale, phase),
                            -lim.pull_speed, lim.let_speed)
                guesses[f"pump depth {depth:g} phase {phase:+g}"] = _fit_stroke(
                    u, steady, h, lim.stroke)
    return guesses


def _impulses_in_budget(problem: Problem, intervals: int, steady: float) -> np.ndarray:
    """Phase-locked pull-in around the bottoms and let-out around the extremes, in windows
    of quarter phase [0, w) and (1 - w, 1] with w as wide as the stroke budget allows."""
    h = problem.horizon.duration / intervals
    low, high, best = 0.0, 0.5, np.full(intervals, steady)
    for _ in range(12):
        width = 0.5 * (low + high)
        u = phase_locked_guess(problem, intervals, width, 1 - width, coast=steady)
        if _travel(u, h) <= problem.limits.stroke:
            low, best = width, u
        else:
            high = width
    return best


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
    else:
        return_below, return_speed = math.nan, 0.0
    x0 = np.array(problem.pendulum.initial_state, dtype=float)
    return _phase_locked(x0, intervals, h, T, lim.pull_speed, lim.let_speed, pull_below,
                         let_above, coast, return_below, return_speed, r_final,
                         lim.min_length, lim.max_length, g, substeps)


@njit(cache=True)
def _phase_locked(x0, intervals, h, T, pull_speed, let_speed, pull_below, let_above, coast,
                  return_below, return_speed, r_final, min_length, max_length, g, substeps):
    """The closed loop of :func:`phase_locked_guess` (``return_below`` NaN: no return)."""
    theta, omega, r = x0[0], x0[1], x0[2]
    u = np.zeros(intervals)
    for k in range(intervals):
        if (not math.isnan(return_below) and return_speed > 0
                and r_final - r > return_speed * (T - (k + 2) * h)):
            pull_below = let_above = return_below
        phase = _quarter_phase(theta, omega, r, g)
        u[k] = (-pull_speed if phase < pull_below
                else let_speed if phase > let_above else coast)
        u[k] = _stopped_at_bounds(r, h, u[k], min_length, max_length)
        theta, omega, r = _rk4_hold_numba(theta, omega, r, u[k], h, substeps, g, 0.0, 0.0)
    return u


def ceiling_guess(problem: Problem, intervals: int, ceiling: float, anywhere: bool,
                  substeps: int = 4) -> np.ndarray:
    """Cable speed of a law that pumps up to an amplitude ceiling and then rides it, m/s,
    shape (N,), simulated in closed loop.

    Below the ceiling (the amplitude the angular energy implies, rad) it pumps as the
    phase-locked law switching at quarter phase 0.5 does; at or above it, it stops pulling
    in and lets out at full speed, everywhere (``anywhere``) or only where letting out adds
    angular energy (dE/dt = u (g (1 - cos θ) - r ω²) > 0, near the extremes), holding the
    cable elsewhere. The cable stops at its length bounds.
    """
    lim = problem.limits
    x0 = np.array(problem.pendulum.initial_state, dtype=float)
    return _ceiling_law(x0, intervals, problem.horizon.duration / intervals, lim.pull_speed,
                        lim.let_speed, ceiling, anywhere, lim.min_length, lim.max_length,
                        problem.pendulum.g, substeps)


@njit(cache=True)
def _ceiling_law(x0, intervals, h, pull_speed, let_speed, ceiling, anywhere, min_length,
                 max_length, g, substeps):
    """The closed loop of :func:`ceiling_guess`."""
    theta, omega, r = x0[0], x0[1], x0[2]
    u = np.zeros(intervals)
    for k in range(intervals):
        if energy_numba(theta, omega, r, g) < g * r * (1.0 - math.cos(ceiling)):
            u[k] = -pull_speed if _quarter_phase(theta, omega, r, g) < 0.5 else let_speed
        elif anywhere or g * (1.0 - math.cos(theta)) > r * omega * omega:
            u[k] = let_speed
        u[k] = _stopped_at_bounds(r, h, u[k], min_length, max_length)
        theta, omega, r = _rk4_hold_numba(theta, omega, r, u[k], h, substeps, g, 0.0, 0.0)
    return u


@njit(cache=True)
def _stopped_at_bounds(r, h, u, min_length, max_length):
    """``u``, or 0 where holding it for ``h`` would take the cable past a length bound (a
    guess beyond them could reach r = 0)."""
    if (r + h * u < min_length and u < 0) or (r + h * u > max_length and u > 0):
        return 0.0
    return u


@njit(cache=True)
def _quarter_phase(theta, omega, r, g):
    """Quarter phase, 0 at the bottom and 1 at an extreme, from the amplitude the angular
    energy implies; 0.5 over the top (no extremes)."""
    ratio = energy_numba(theta, omega, r, g) / (2.0 * g * r)
    if not ratio <= 1.0:
        return 0.5
    amplitude = 2.0 * math.asin(math.sqrt(max(ratio, 0.0)))
    if amplitude <= 0.0:
        return 0.0
    return 2.0 / math.pi * math.asin(min(abs(theta) / amplitude, 1.0))
