"""The per-swing periodic optimal-forcing problem, in dimensionless form: a configuration
of the main OCP's collocation builder (:mod:`ocp.collocation`) with its own declaration.

Units: lengths in units of the cable length at the start of the swing, time in
``sqrt(r/g)``, so ``g = 1`` and the dynamics are :func:`models.dynamics.pendulum_rhs` with
``g = 1``; speeds are then in units of ``sqrt(g r)``.

What "one swing" is
-------------------
From an extreme (``theta = A``, ``omega = 0``, ``r = 1``) to the next same-side extreme, over
a *fixed* duration: the free-swing period ``T = 4 K(sin^2(A/2))`` (complete elliptic
integral, :func:`models.poe.free_period`). The forcing moves the true extreme by O(descent
per swing) (< 1e-3 of the period here); since dE/dt = -u (r omega^2 - g (1 - cos theta)) is
itself of first order in the descent, E(T) differs from E at the true extreme only at
second order. A free final time would add a variable and a constraint for nothing
measurable, and the direct simulation locks its arcs to the measured quarters anyway.
The window starts at an extreme, so an arc around the extremes appears split between its
start and its end (one periodic arc).

The problem
-----------
Maximise ``E(T)/E(0)`` (angular energy, docs/MODEL.md §1) over a piecewise-constant cable
speed on N intervals, subject to ``r(T) - 1 = descent`` (the net descent per swing, an
equality), ``-pull_speed <= u <= let_speed``, a stroke budget ``∫|u| dt <= stroke``
(``u = u+ - u-``, as in :class:`ocp.collocation.Transcription`), and, as in the main
problem, a taut cable (``cos(theta) + r omega^2 >= min_tension``, in units of g) and no
full turn. A taut cable bounds the amplitude at the swing's extremes to pi/2. With the
bounds and the
budget of the scaled impulse heuristic (:meth:`PeriodicProblem.heuristic_terms`) the two
compete on equal terms, and the heuristic (averaged over each interval) is a feasible point.

Expected structure (the limit of small descent, where the problem is a linear programme in
u): ``dE/dt = -u (r omega^2 - g (1 - cos theta))`` (docs/MODEL.md §1, differentiated along
the motion),
so the optimum pulls in at full speed where ``r omega^2 - g (1 - cos theta)`` is largest
(around the bottoms) and lets out at full speed where it is smallest (around the extremes),
with arcs as wide as the budget allows: a bang-off-bang control.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace

import numpy as np
from tqdm.auto import tqdm

from models.checks import InputError, check_nonnegative, check_positive
from models.dynamics import angular_energy
from models.phase import arc_phases, quarter_phase
from models.poe import ArcTable, free_period
from models.reference import simulate_piecewise_constant
from models.slowflow import GainTable, heuristic_swing_control
from ocp.collocation import Transcription
from ocp.declaration import (
    FINAL,
    Constraint,
    Declaration,
    cable_travel,
    path_constraints,
    stroke_constraint,
)
from ocp.guess import simulated_guess
from ocp.problem import Collocation
from ocp.result import SolvedForcing
from ocp.verify import constraint_violations, judge

__all__ = [
    "PERIODIC_METHOD",
    "PeriodicProblem",
    "PeriodicResult",
    "swing_transcription",
    "solve_periodic",
    "heuristic_control",
    "centred_arcs_control",
    "PeriodicTable",
    "periodic_table",
]

SWING_GAIN_TOLERANCE = 1e-4
"""Largest relative gap between a swing's NLP and re-simulated gain (its gain is
1 + O(1e-4); the tests hold the increment itself to 1e-4)."""

LIMIT_MARGIN = 5e-3
"""rad below the taut cable's amplitude limit at which the played-out optimum stops pulling
in (:meth:`PeriodicTable.arc_table`)."""

SWING_CONSTRAINT_TOLERANCE = 1e-6
"""Largest violation of a declared constraint on the re-simulated swing."""
PERIODIC_IPOPT = {"tol": 1e-10, "constr_viol_tol": 1e-10, "max_iter": 500}
"""The per-swing gains are 1 + O(1e-4): tolerances one step tighter than the main OCP's."""

PERIODIC_METHOD = Collocation(scheme="radau", degree=3, intervals=160)
"""Default transcription of one swing: 40 intervals per quarter, so that the arcs of the
heuristic-sized budget (half-width 0.063 of a quarter) span a few intervals. Measured at
A = 1 rad, descent 1e-4: the exponent ln G / ln(1 + descent) - 1 is 2.9602, 2.9697,
2.9685, 2.9715 at N = 80, 120, 160, 320 (0.1 % from 160 to 320), IPOPT 0.13 s per start."""


@dataclass(frozen=True)
class PeriodicProblem:
    """One swing of the periodic forcing, dimensionless.

    Attributes
    ----------
    amplitude : float
        Amplitude A at the start (an extreme), rad, in (0, pi).
    descent : float
        Net lengthening over the swing, ``r(T) - r(0)``, units of r(0); >= 0.
    pull_speed, let_speed : float
        ``-pull_speed <= u <= let_speed``, units of ``sqrt(g r(0))``.
    stroke : float
        Cable travel budget ``∫|u| dt``, units of r(0) (inf: none).
    min_tension : float
        Cable tension ``cos(theta) + r omega^2 >= min_tension`` on every arc, units of g
        (0: a taut cable, so A <= pi/2; -inf: a rigid rod).
    max_angle : float
        ``|theta| <= max_angle``, rad.
    """

    amplitude: float
    descent: float
    pull_speed: float
    let_speed: float
    stroke: float = math.inf
    min_tension: float = 0.0
    max_angle: float = math.pi

    def __post_init__(self) -> None:
        check_positive("amplitude", self.amplitude)
        if not self.amplitude < math.pi:
            raise InputError(f"amplitude must lie in (0, pi) rad, got {self.amplitude!r}")
        check_nonnegative("descent", self.descent)
        check_nonnegative("pull_speed", self.pull_speed)
        check_positive("let_speed", self.let_speed)
        check_nonnegative("stroke", self.stroke, allow_inf=True)
        if math.isnan(self.min_tension) or self.min_tension == math.inf:
            raise InputError(f"min_tension must be a number below +inf, got {self.min_tension!r}")
        check_positive("max_angle", self.max_angle, allow_inf=True)
        if not math.cos(self.amplitude) >= self.min_tension:
            raise InputError(f"amplitude={self.amplitude!r} rad: the tension at the extreme, "
                             f"cos(A) = {math.cos(self.amplitude):.4g} g, is below "
                             f"min_tension={self.min_tension!r} g")
        if self.amplitude > self.max_angle:
            raise InputError(f"amplitude={self.amplitude!r} rad exceeds max_angle="
                             f"{self.max_angle!r} rad")
        if self.descent > self.let_speed * self.duration:
            raise InputError(f"infeasible: descent={self.descent!r} exceeds let_speed * T = "
                             f"{self.let_speed * self.duration:g}")
        if self.stroke < self.descent:
            raise InputError(f"infeasible: stroke={self.stroke!r} is less than the "
                             f"descent={self.descent!r} it must cover")
        if not self.pull_speed * self.duration < 1.0:
            raise InputError(f"pull_speed * T = {self.pull_speed * self.duration:g} would let "
                             "the cable be pulled in to zero length: it must be < 1")

    @property
    def duration(self) -> float:
        """The free-swing period at this amplitude, units of sqrt(r/g)."""
        return float(free_period(self.amplitude, 1.0, 1.0))

    @property
    def initial_state(self) -> tuple[float, float, float]:
        """``(theta, omega, r) = (A, 0, 1)``."""
        return (self.amplitude, 0.0, 1.0)

    @property
    def initial_energy(self) -> float:
        """``E(0) = 1 - cos A``, units of g r."""
        return float(angular_energy(self.amplitude, 0.0, 1.0, 1.0))

    def declaration(self) -> Declaration:
        """The swing as :mod:`ocp.collocation` reads it (dimensionless, g = 1): cable speed,
        the lengths the speed bounds can reach, angle and tension on every arc, the final
        length ``1 + descent`` and the stroke budget. The NLP's controls are in units of the
        larger speed bound, its objective is the gain increment in units of the largest
        possible change of r."""
        T = self.duration
        constraints = path_constraints(1.0, self.pull_speed, self.let_speed,
                                       1.0 - self.pull_speed * T, 1.0 + self.let_speed * T,
                                       self.min_tension, self.max_angle, "r(0)",
                                       "sqrt(g r(0))", "g")
        final = 1.0 + self.descent
        constraints.append(Constraint("final length", FINAL, final, final, "r(0)",
                                      lambda theta, omega, r, u: r, "r"))
        if math.isfinite(self.stroke):
            constraints.append(stroke_constraint(self.stroke, "r(0)"))
        travel = self.stroke if math.isfinite(self.stroke) else (
            (self.pull_speed + self.let_speed) * T)
        return Declaration(1.0, self.initial_state, T, self.initial_energy, tuple(constraints),
                           speed_scale=max(self.pull_speed, self.let_speed),
                           objective_offset=1.0,
                           objective_scale=1.0 / max(travel, self.descent, np.finfo(float).tiny))

    @classmethod
    def heuristic_terms(cls, amplitude: float, descent: float,
                        impulse_fraction: float) -> PeriodicProblem:
        """The bounds and budget of the scaled heuristic of :mod:`models.poe`.

        Per quarter Q = T/4 it pulls in ``descent/4`` and lets out ``descent/2``, each over
        ``impulse_fraction * Q``: speeds ``descent / (impulse_fraction T)`` and twice that,
        cable travel ``3 descent`` per swing.
        """
        check_positive("impulse_fraction", impulse_fraction)
        period = float(free_period(amplitude, 1.0, 1.0))
        pull = check_nonnegative("descent", descent) / (impulse_fraction * period)
        return cls(amplitude, descent, pull, 2.0 * pull, 3.0 * descent)


@dataclass(frozen=True)
class PeriodicResult(SolvedForcing):
    """An optimal swing, as solved and as re-simulated (dimensionless units).

    Attributes
    ----------
    success : bool
        IPOPT converged, the re-simulated gain matches the NLP's to
        ``SWING_GAIN_TOLERANCE`` and every constraint holds to
        ``SWING_CONSTRAINT_TOLERANCE`` on the re-simulated swing.
    status, message : str
    t : ndarray, shape (N + 1,)
        Mesh times.
    theta, omega, r : ndarray, shape (N + 1,)
        Collocation states at the mesh points.
    u : ndarray, shape (N,)
        Cable speed per interval.
    gain, resimulated_gain : float
        E(T)/E(0) of the NLP and of the reference re-simulation (DOP853, rtol 1e-11).
    stroke_used : float
        ``∫|u| dt``.
    pull_width, let_width, pull_offset, let_offset : float
        Arcs: half-width at the speed bound and centre relative to the bottom (pull) or the
        extreme (let), fractions of the quarter T/4 (averaged over the swing's two arcs).
    pull_phase, let_phase : float
        Mean quarter phase (weighted by |u| dt) (docs/MODEL.md §3) on the re-simulated trajectory.
    iterations : int
    solve_time_s : float
    """

    problem: PeriodicProblem
    stroke_used: float
    pull_width: float
    let_width: float
    pull_offset: float
    let_offset: float
    pull_phase: float
    let_phase: float
    iterations: int
    solve_time_s: float

    @property
    def gain_error(self) -> float:
        """Relative gap between the NLP's and the re-simulated gain."""
        return abs(self.gain - self.resimulated_gain) / abs(self.resimulated_gain)


def swing_transcription(problem: PeriodicProblem, method: Collocation = PERIODIC_METHOD,
                        ipopt_options: dict | None = None) -> Transcription:
    """The NLP of one swing on one uniform mesh: :class:`ocp.collocation.Transcription` of
    :meth:`PeriodicProblem.declaration`, end states stored apart (measured with them
    shared, Radau: IPOPT stops at descent 1e-5 with u+ and u- both ~2e-5 of the bound on
    every coasting interval, 0.07 % of the budget unspent and the exponent 0.16 % low;
    stored apart it converges to the small-descent LP limit to 3e-4)."""
    return Transcription(problem.declaration(), method,
                         ipopt_options={**PERIODIC_IPOPT, **(ipopt_options or {})},
                         store_end_states=True)


# ---------------------------------------------------------------------------- guesses
def _on_mesh(mesh: np.ndarray, t_grid: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Average a piecewise-constant control (``u`` on ``t_grid``) over each mesh interval:
    the same net travel, no more stroke, within the same speed bounds."""
    cumulative = np.concatenate([[0.0], np.cumsum(np.diff(t_grid) * u)])
    travel = np.interp(mesh, t_grid, cumulative)
    return np.diff(travel) / np.diff(mesh)


def heuristic_control(problem: PeriodicProblem, mesh: np.ndarray, p_pull: float = 0.05,
                      p_let: float = 0.95, impulse_fraction: float | None = None) -> np.ndarray:
    """The scaled heuristic (:func:`models.slowflow.heuristic_swing_control`) averaged onto
    ``mesh``; with ``impulse_fraction`` from the problem's own pull bound by default."""
    fraction = (problem.descent / (problem.pull_speed * problem.duration)
                if impulse_fraction is None else impulse_fraction)
    t_grid, u = heuristic_swing_control(problem.amplitude, problem.descent, p_pull, p_let,
                                        fraction)
    return _on_mesh(mesh, t_grid, u)


def centred_arcs_control(problem: PeriodicProblem, mesh: np.ndarray) -> np.ndarray:
    """Bang-off-bang at the speed bounds: a pull-in arc centred on each bottom, a let-out
    arc centred on each extreme, with the budget split as the small-descent optimum splits
    it (pull travel ``(S - descent)/2``, let ``(S + descent)/2``), on ``mesh``."""
    p, T = problem, problem.duration
    quarter = T / 4.0
    stroke = p.stroke if math.isfinite(p.stroke) else (p.pull_speed + p.let_speed) * quarter
    pull_travel, let_travel = 0.5 * (stroke - p.descent), 0.5 * (stroke + p.descent)
    half_pull = min(pull_travel / (4.0 * p.pull_speed), quarter) if p.pull_speed > 0 else 0.0
    half_let = min(let_travel / (4.0 * p.let_speed), quarter)
    arcs = [(c - half_pull, c + half_pull, -p.pull_speed) for c in (quarter, 3 * quarter)]
    arcs += [(c - half_let, c + half_let, p.let_speed) for c in (0.0, 2 * quarter, T)]
    edges = np.unique(np.clip([0.0, T, *[a for arc in arcs for a in arc[:2]]], 0.0, T))
    mids = 0.5 * (edges[:-1] + edges[1:])
    u = np.array([sum(v for a, b, v in arcs if a <= m < b) for m in mids])
    return _on_mesh(mesh, edges, u)


# ------------------------------------------------------------------------------ solve
def _arcs(problem: PeriodicProblem, mesh: np.ndarray, u: np.ndarray) -> dict[str, float]:
    """Half-widths (at the speed bound) and centre offsets of the pull-in arcs around the
    bottoms and the let-out arcs around the extremes, fractions of the quarter."""
    quarter = problem.duration / 4.0
    mid, travel = 0.5 * (mesh[:-1] + mesh[1:]), np.diff(mesh) * np.abs(u)
    bottom = np.where(mid < 2 * quarter, quarter, 3 * quarter)
    extreme = 2 * quarter * np.round(mid / (2 * quarter))
    out = {}
    for name, mask, centre, bound in (("pull", u < 0, bottom, problem.pull_speed),
                                      ("let", u > 0, extreme, problem.let_speed)):
        total = float(np.sum(travel[mask]))
        offset = float(np.sum(travel[mask] * (mid - centre)[mask]) / total) if total else 0.0
        out[f"{name}_width"] = total / (4.0 * bound * quarter) if bound > 0 else 0.0
        out[f"{name}_offset"] = offset / quarter
    return out


def solve_periodic(problem: PeriodicProblem, method: Collocation = PERIODIC_METHOD, *,
                   guesses: dict[str, np.ndarray] | None = None,
                   ipopt_options: dict | None = None) -> PeriodicResult:
    """Solve one swing from the centred-arcs guess (and any given), keep the best converged
    run, and re-simulate it with the reference integrator.

    Parameters
    ----------
    problem : PeriodicProblem
    method : Collocation
        Transcription (default :data:`PERIODIC_METHOD`).
    guesses : dict of str to ndarray, optional
        Extra cable-speed guesses on the mesh, shape (N,), units of sqrt(g r) (e.g.
        :func:`heuristic_control`).
    ipopt_options : dict, optional

    Returns
    -------
    PeriodicResult
        ``success`` is False when no start converged or the re-simulation disagrees; the
        arrays then hold the last run, re-simulated all the same.
    """
    started = time.perf_counter()
    tr = swing_transcription(problem, method, ipopt_options)
    mesh = tr.grid.nodes()
    starts = {"centred arcs": centred_arcs_control(problem, mesh), **(guesses or {})}
    runs = [tr.solve(simulated_guess(tr, u), label=label) for label, u in starts.items()]
    converged = [run for run in runs if run.success]
    final = max(converged, key=lambda run: run.gain) if converged else runs[-1]
    values = tr.unpack(final.w)
    x, u = values["x"], values["u"]
    traj = simulate_piecewise_constant(mesh, u, problem.initial_state, g=1.0, rtol=1e-11,
                                       samples_per_interval=4)
    resimulated = float(angular_energy(traj.theta[-1], traj.omega[-1], traj.r[-1], 1.0)
                        / problem.initial_energy)
    verdict = judge(final.success and traj.success, final.status, final.gain, resimulated,
                    constraint_violations(tr.declaration, traj, mesh, u),
                    SWING_GAIN_TOLERANCE, SWING_CONSTRAINT_TOLERANCE)
    pull_phase, let_phase = arc_phases(traj.t, quarter_phase(traj.t, traj.theta,
                                                             traj.t_bottom), traj.u)
    theta, omega, r = x
    return PeriodicResult(
        success=verdict.success, status=final.status,
        message=verdict.message(f"best of {len(runs)} starts (increment {final.gain - 1:.4e})"),
        problem=problem, method=method, t=mesh, theta=theta, omega=omega, r=r, u=u,
        gain=final.gain,
        resimulated_gain=resimulated, stroke_used=cable_travel(mesh, u),
        **_arcs(problem, mesh, u), pull_phase=pull_phase, let_phase=let_phase,
        iterations=sum(run.iterations for run in runs),
        solve_time_s=time.perf_counter() - started,
    )


# ------------------------------------------------------------------------------ table
@dataclass(frozen=True)
class PeriodicTable:
    """The periodic OCP over a grid of amplitudes and descents per swing.

    Attributes
    ----------
    amplitudes : ndarray, shape (nA,)
        rad.
    descents : ndarray, shape (nD,)
        Units of r.
    results : tuple of PeriodicResult
        Row-major (amplitude slowest).
    impulse_fraction : float
        The heuristic's impulse fraction that set the bounds and budget of every cell.
    wall_s : float
        Wall time of the whole table, s.
    """

    amplitudes: np.ndarray
    descents: np.ndarray
    results: tuple[PeriodicResult, ...]
    impulse_fraction: float
    wall_s: float

    @property
    def success(self) -> bool:
        """Every cell converged and was verified."""
        return all(res.success for res in self.results)

    def _grid(self, name: str) -> np.ndarray:
        values = np.array([getattr(res, name) for res in self.results], dtype=float)
        return values.reshape(self.amplitudes.size, self.descents.size)

    def gain_table(self) -> GainTable:
        """The re-simulated per-swing gains as a :class:`models.slowflow.GainTable`."""
        return GainTable(self.amplitudes, self.descents, self._grid("resimulated_gain"),
                         "optimal")

    def arc_table(self) -> ArcTable:
        """The optimal arcs as a :class:`models.poe.ArcTable` for the direct simulation,
        with the amplitude limit of the cells' taut cable (none for a rigid rod), less
        ``LIMIT_MARGIN``: the guard acts on the amplitude measured at the last turning
        point, half a swing late (measured: a swing pumped from 1.3 rad over 30 min passed a
        1e-3 rad margin by 3e-4 rad; at 5e-3 it stays below)."""
        limit = min(math.acos(max(-1.0, min(1.0, res.problem.min_tension))) - LIMIT_MARGIN
                    if math.isfinite(res.problem.min_tension) else math.inf
                    for res in self.results)
        return ArcTable(self.amplitudes, self.descents, self._grid("pull_width"),
                        self._grid("let_width"), self._grid("pull_offset"),
                        self._grid("let_offset"), amplitude_limit=limit)

    def records(self) -> list[dict]:
        """One dict per cell: the grid point, solver status and what the optimum does."""
        keys = ("success", "status", "gain", "resimulated_gain", "gain_error", "stroke_used",
                "pull_width", "let_width", "pull_offset", "let_offset", "pull_phase",
                "let_phase", "iterations", "solve_time_s")
        return [{"amplitude": res.problem.amplitude, "descent": res.problem.descent,
                 **{key: getattr(res, key) for key in keys}} for res in self.results]


def periodic_table(amplitudes, descents, impulse_fraction: float,
                   method: Collocation = PERIODIC_METHOD, *, progress: bool = False,
                   ipopt_options: dict | None = None, min_tension: float = 0.0) -> PeriodicTable:
    """Solve the periodic OCP on the heuristic's terms at every (amplitude, descent).

    Parameters
    ----------
    amplitudes, descents : array_like, 1-D, increasing
        rad; units of r per swing.
    impulse_fraction : float
        Sets the bounds and budget (:meth:`PeriodicProblem.heuristic_terms`).
    method : Collocation
    progress : bool
        Progress bar over the cells.
    ipopt_options : dict, optional
    min_tension : float
        Cable tension bound of every cell, units of g (0: taut; -inf: a rigid rod).
    """
    amps = np.asarray(amplitudes, dtype=float)
    descs = np.asarray(descents, dtype=float)
    for name, grid in (("amplitudes", amps), ("descents", descs)):
        if grid.ndim != 1 or grid.size < 2 or not np.all(np.diff(grid) > 0):
            raise InputError(f"{name} must be an increasing 1-D grid of >= 2 values, "
                             f"got {grid.tolist()!r}")
    started = time.perf_counter()
    cells = [(a, d) for a in amps for d in descs]
    results = tuple(
        solve_periodic(replace(PeriodicProblem.heuristic_terms(a, d, impulse_fraction),
                               min_tension=min_tension), method, ipopt_options=ipopt_options)
        for a, d in tqdm(cells, desc="periodic OCP", disable=not progress, leave=False))
    return PeriodicTable(amps, descs, results, float(impulse_fraction),
                         time.perf_counter() - started)
