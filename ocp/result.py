"""The result of an optimal-forcing solve: solver status, arrays, and verification."""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field, fields

import numpy as np
import pandas as pd

from models.checks import SolveWarning
from ocp.problem import Collocation, Problem, config_to_dict
from ocp.verify import Verification, gain_gap

__all__ = ["Run", "LandscapeRow", "SolvedForcing", "OCPResult", "SolveWarning", "warn_if_failed"]


@dataclass(frozen=True)
class Run:
    """One IPOPT run: a start of the search, a mesh-continuation step or the polish.

    Attributes
    ----------
    label : str
        Which start or step it was.
    stage : str
        ``"mesh"`` (collocation on a uniform mesh) or ``"arcs"`` (switching times).
    intervals : int
        Intervals of its grid.
    gain : float
        The NLP's E(T)/E(0) at the returned point.
    status : str
        IPOPT's return status.
    success : bool
        IPOPT converged.
    iterations : int
    swings : bool
        Angular energy at most 2 g r at every node (the mass never goes round).
    objective_value : float
        The NLP's objective in its own unit: the gain (``max_energy``, ``min_energy``),
        the cable travel in m (``min_stroke``) or the horizon in s (``min_time``).
    w : ndarray
        The decision vector returned (see :class:`ocp.collocation.Layout`).
    multipliers : dict of str to ndarray
        Constraint multipliers, by row name (CasADi's sign convention).
    bound_multipliers : ndarray
        Multipliers of the variable bounds.
    """

    label: str
    stage: str
    intervals: int
    gain: float
    status: str
    success: bool
    iterations: int
    swings: bool = True
    objective_value: float = float("nan")
    w: np.ndarray = field(default=None, repr=False, compare=False)
    multipliers: dict = field(default_factory=dict, repr=False, compare=False)
    bound_multipliers: np.ndarray = field(default=None, repr=False, compare=False)

    def record(self) -> dict:
        """The scalars, as written to summary.json: every field shown in the repr."""
        return {f.name: getattr(self, f.name) for f in fields(self) if f.repr}


@dataclass(frozen=True)
class LandscapeRow:
    """One start of the search, as it ended (a row of landscape.csv).

    Attributes
    ----------
    label : str
        The start's name (as :attr:`Run.label`).
    coarse_gain : float
        E(T)/E(0) of its solve on the coarsest mesh (NaN if it was not solved there).
    final_gain : float
        E(T)/E(0) on the final mesh, or of its switching times when they were solved
        straight from this start (NaN if it was not carried on).
    regime : str
        ``"swinging"``, ``"over the top"`` or ``"failed"`` (IPOPT did not converge) on the
        last mesh it reached.
    iterations : int
        IPOPT iterations over all its runs.
    reported : bool
        The reported optimum came from this start.
    coarse_objective, final_objective : float
        The objective on each mesh in its own unit (the gain again under ``max_energy``
        and ``min_energy``; the cable travel, m, under ``min_stroke``; T, s, under
        ``min_time``).
    """

    label: str
    coarse_gain: float
    final_gain: float
    regime: str
    iterations: int
    reported: bool = False
    coarse_objective: float = float("nan")
    final_objective: float = float("nan")


@dataclass(frozen=True)
class SolvedForcing:
    """What every solved forcing holds: the solver's word, the trajectory on its mesh, and
    the gain as solved and as re-simulated (:class:`OCPResult`,
    :class:`ocp.periodic.PeriodicResult`).

    Attributes
    ----------
    success : bool
    status, message : str
    problem, method
        The problem solved and its transcription.
    t, theta, omega, r, u : ndarray
        Mesh times (s), states at the nodes (rad, rad/s, m), cable speed per interval (m/s).
    gain, resimulated_gain : float
        E(T)/E(0) of the NLP and of the reference re-simulation.
    """

    success: bool
    status: str
    message: str
    problem: object
    method: Collocation
    t: np.ndarray
    theta: np.ndarray
    omega: np.ndarray
    r: np.ndarray
    u: np.ndarray
    gain: float
    resimulated_gain: float


@dataclass(frozen=True, repr=False)
class OCPResult(SolvedForcing):
    """An optimal forcing, as solved and as re-simulated.

    Attributes
    ----------
    success : bool
        IPOPT converged on the reported solve *and* the re-simulation verified it.
    status, message : str
        IPOPT's return status; a sentence on how the result was found and checked.
    t : ndarray, shape (M + 1,)
        Nodes of the reported solution, s: the switching-time stage's sub-meshes, with a
        node at every switch (or the uniform mesh, if that stage failed).
    theta, omega, r : ndarray, shape (M + 1,)
        Collocation states at the nodes (rad, rad/s, m).
    u : ndarray, shape (M,)
        Cable speed, m/s, held on ``[t_k, t_{k+1})`` (with ``acceleration``: the speed at
        ``t_k``).
    gain : float
        E(T)/E(0) according to the NLP.
    resimulated_gain : float
        E(T)/E(0) of the same u re-simulated by the reference integrator.
    verified : bool
        ``gain_gap(gain, resimulated_gain) <= GAIN_TOLERANCE`` (:func:`ocp.verify.gain_gap`:
        relative above E(0), in units of E(0) below it) and every
        constraint holds on the re-simulated trajectory to ``CONSTRAINT_TOLERANCE``.
    solve_time_s : float
        Wall time of the whole solve (search, collocation, switching times, verification), s.
    iterations : int
        IPOPT iterations, summed over every run.
    strategy : str
        How the reported optimum was found.
    starts : tuple of Run
        Every IPOPT run, in order.
    arcs : tuple of ocp.arcs.Arc
        The solution's arcs (u constant on each); empty if the switching-time stage failed.
    gain_mesh : float
        E(T)/E(0) of the solution the switching times started from, re-simulated: the mesh
        stage's solution, or, when they were solved straight from a start (the
        programme's play-out or a coarse optimum), that start.
    certificate : ocp.certificate.Certificate or None
        The first-order sign rule checked on the solution (None without the switching-time
        stage).
    landscape : tuple of LandscapeRow
        Every start of the search.
    stage_times : dict of str to float
        Wall time of each stage, s.
    verification : Verification
    decision : ndarray or None
        The mesh stage's decision vector (see :class:`ocp.collocation.Layout`); None when
        the switching times were solved straight from a start, with no final-mesh NLP.
    objective_value : float
        The reported solve's objective (``problem.objective``) in its own unit: the gain
        E(T)/E(0), the cable travel in m (``min_stroke``) or the horizon found in s
        (``min_time``).
    acceleration : ndarray, shape (M,), or None
        Cable acceleration r'' per interval, m/s^2, when the winch's acceleration is finite
        (``limits.max_acceleration``): ``u(t) = u_k + a_k (t - t_k)``, continuous. None:
        the speed is held on each interval and jumps between them.
    certificate_note : str
        Why no certificate was computed, when ``certificate`` is None.
    """

    problem: Problem
    verified: bool
    solve_time_s: float
    iterations: int
    strategy: str
    starts: tuple[Run, ...]
    arcs: tuple = ()
    gain_mesh: float = float("nan")
    certificate: object = field(default=None, repr=False)
    landscape: tuple[LandscapeRow, ...] = ()
    stage_times: dict = field(default_factory=dict)
    verification: Verification = field(default=None, repr=False)
    decision: np.ndarray = field(default=None, repr=False)
    objective_value: float = float("nan")
    acceleration: np.ndarray = field(default=None, repr=False)
    certificate_note: str = "no certificate was computed"

    @property
    def pull_phase(self) -> float:
        """Mean quarter phase (weighted by |u| dt) of the pull-in arcs on the re-simulated swing
        (0 at the bottom, 1 at an extreme; NaN without a pull-in or a verification)."""
        return self._verified_value("pull_phase")

    @property
    def let_phase(self) -> float:
        """Mean quarter phase (weighted by |u| dt) of the let-out arcs on the re-simulated swing."""
        return self._verified_value("let_phase")

    @property
    def modulation_ratio(self) -> float:
        """Dominant frequency of the re-simulated r(t), in cycles per swing cycle (2 for a
        forcing locked to twice the swing frequency)."""
        return self._verified_value("modulation_ratio")

    def _verified_value(self, name: str) -> float:
        return float("nan") if self.verification is None else float(
            getattr(self.verification, name))

    def __repr__(self) -> str:
        """A few lines: status, gains, phases, arcs, time (the arrays are attributes)."""
        return (f"OCPResult(success={self.success}, status={self.status!r}, "
                f"verified={self.verified},\n"
                f"          gain={self.gain:.6g}, resimulated_gain={self.resimulated_gain:.6g}, "
                f"gain_error={self.gain_error:.2g},\n"
                f"          pull_phase={self.pull_phase:.4g}, let_phase={self.let_phase:.4g}, "
                f"modulation_ratio={self.modulation_ratio:.4g},\n"
                f"          nodes={self.t.size}, arcs={len(self.arcs)}, "
                f"iterations={self.iterations}, solve_time_s={self.solve_time_s:.3g},\n"
                f"          message={self.message!r})")

    def sample(self, dt: float = 0.05) -> pd.DataFrame:
        """The control re-simulated by DOP853 and sampled every ``dt`` s (and at every
        switch): columns t, theta, omega, r, u, for plotting and export
        (:func:`ocp.sampling.sample_control`; the study writes it as solution_dense.csv)."""
        from ocp.sampling import sample_control

        return sample_control(self.problem, self.t, self.u, dt, self.acceleration)

    @property
    def gain_error(self) -> float:
        """Gap between the NLP's and the re-simulated gain (:func:`ocp.verify.gain_gap`)."""
        return gain_gap(self.gain, self.resimulated_gain)

    @property
    def switch_times(self) -> np.ndarray:
        """Times where u jumps, s."""
        return np.array([arc.start for arc in self.arcs[1:]])

    def summary(self) -> dict:
        """The scalars, as written to summary.json (one builder for the whole schema)."""
        v = self.verification
        summary = {
            "success": self.success, "status": self.status, "message": self.message,
            "gain": self.gain, "resimulated_gain": self.resimulated_gain,
            "gain_relative_error": self.gain_error, "verified": self.verified,
            "gain_mesh": self.gain_mesh,
            "max_constraint_violation": v.max_violation,
            "constraint_violations": dict(v.violations),
            "final_length": float(self.r[-1]), "stroke_used": v.stroke_used,
            "pull_phase": v.pull_phase, "let_phase": v.let_phase,
            "modulation_ratio": v.modulation_ratio,
            "max_amplitude": v.max_amplitude, "over_the_top": v.over_the_top,
            "min_tension": v.min_tension, "max_abs_theta": v.max_abs_theta,
            "arcs": [{"start": a.start, "duration": a.duration, "u": a.u, "a": a.a}
                     for a in self.arcs],
            "switch_times": self.switch_times.tolist(),
            "objective": self.problem.objective.summary(),
            "objective_value": self.objective_value,
        }
        if self.problem.objective.kind == "min_time":
            summary["duration"] = float(self.t[-1])
        if self.certificate is not None:
            summary.update(self.certificate.summary())
        else:
            summary.update({"certified": False, "certified_reason": self.certificate_note})
        summary.update(landscape_summary(self.starts, self.problem.objective.merit))
        summary.update({
            "solve_time_s": self.solve_time_s,
            **{f"{stage}_time_s": wall for stage, wall in self.stage_times.items()},
            "iterations": self.iterations, "scheme": self.method.scheme,
            "degree": self.method.degree, "intervals": self.method.intervals,
            "strategy": self.strategy, "starts": [run.record() for run in self.starts],
            "config": config_to_dict(self.problem, self.method),
        })
        return summary

    def solution_frame(self) -> pd.DataFrame:
        """Columns t, theta, omega, r, u at the nodes (u empty on the last)."""
        return pd.DataFrame({"t": self.t, "theta": self.theta, "omega": self.omega,
                             "r": self.r, "u": np.append(self.u, np.nan)})

    def arcs_frame(self) -> pd.DataFrame:
        """Columns start, duration, u, a: the reported control as arcs on which ``u(t) = u +
        a (t - start)`` (a = 0: the speed is constant on the arc), exactly the control the
        verification re-simulated (:func:`ocp.arcs.control_pieces`: an interior arc is
        written as its pieces, not as one mean speed). ``arcs`` keeps the solution's
        structure instead (bang arcs and free arcs)."""
        if self.acceleration is not None:  # a winch: the speed is continuous, r'' per interval
            return pd.DataFrame({"start": self.t[:-1], "duration": np.diff(self.t),
                                 "u": self.u, "a": self.acceleration})
        from ocp.arcs import control_pieces  # here: ocp.arcs imports this module

        pieces = control_pieces(self.t, self.u)
        return pd.DataFrame({"start": [a.start for a in pieces],
                             "duration": [a.duration for a in pieces],
                             "u": [a.u for a in pieces], "a": [a.a for a in pieces]})

    def landscape_frame(self) -> pd.DataFrame:
        """One row per start: label, coarse_gain, final_gain, regime, iterations, reported,
        coarse_objective, final_objective."""
        return pd.DataFrame([vars(row) for row in self.landscape],
                            columns=["label", "coarse_gain", "final_gain", "regime",
                                     "iterations", "reported", "coarse_objective",
                                     "final_objective"])

    def certificate_frame(self) -> pd.DataFrame:
        """Columns t, sigma, u (u of the interval starting at t) and the threshold mu."""
        c = self.certificate
        if c is None:
            return pd.DataFrame(columns=["t", "sigma", "u", "threshold"])
        return pd.DataFrame({"t": c.t, "sigma": c.sigma, "u": self._speed_at(c.t),
                             "threshold": c.threshold})

    def _speed_at(self, times: np.ndarray) -> np.ndarray:
        """u held at each of ``times`` (NaN at and after T): the certificate's nodes are the
        switching-time NLP's, which keep the nodes of arcs too short to report."""
        row = np.searchsorted(self.t, times, side="right") - 1
        return np.where(row < self.u.size, self.u[np.clip(row, 0, self.u.size - 1)], np.nan)

    # -- convenience for interactive use (thin: the figure lives in ocp.plot) --

    def to_frame(self) -> pd.DataFrame:
        """The solution at its nodes as a DataFrame: t (s), theta (rad), omega (rad/s), r (m)
        and u (m/s, held on ``[t_k, t_{k+1})``, empty on the last row); the table written to
        solution.csv.

        The nodes are the transcription's, not an even grid: after the switching-time stage
        every arc has its own sub-mesh (10 sub-intervals per swing period at its shortest
        cable), so the rows are uneven and sit closer on short arcs, with a node at every
        switch; the states are the collocation polynomial's there. For a trajectory on an
        even grid, re-simulated by the reference integrator, use :meth:`sample`."""
        return self.solution_frame()

    def plot(self, ax=None):
        """Draw the solution and return the matplotlib Figure.

        Parameters
        ----------
        ax : matplotlib Axes, optional
            Without it: a new figure of θ, r and u against t (the solve command's
            solution.png). With it: θ(t) in ``ax``, pull-in arcs shaded blue, let-out red.
        """
        from ocp.plot import solution_figure, swing_panel

        if ax is None:
            return solution_figure(self.to_frame(), self.summary(), self.sample())
        swing_panel(ax, self.to_frame())
        return ax.figure


DISTINCT = 1e-3
"""Two local optima are distinct when their objectives differ by more than this fraction."""


def landscape_summary(runs, merit) -> dict:
    """How sure the search is: the distinct local optima its multi-start converged to on the
    coarsest mesh (one per start, its last multi-start run, swinging), and how far below the
    best of them the second best lies (``(best - second) / |best|`` in the objective's
    merit; NaN with fewer than two)."""
    last = {run.label: run for run in runs if run.stage == "multi-start"}
    values = sorted((merit(run.objective_value) for run in last.values()
                     if run.success and run.swings and np.isfinite(run.objective_value)),
                    reverse=True)
    distinct = []
    for value in values:
        if not distinct or distinct[-1] - value > DISTINCT * abs(distinct[-1]):
            distinct.append(value)
    gap = (distinct[0] - distinct[1]) / abs(distinct[0]) if len(distinct) > 1 else math.nan
    return {"landscape_distinct_optima": len(distinct),
            "landscape_second_best_gap": gap}


def warn_if_failed(result: OCPResult) -> OCPResult:
    """Warn (:class:`SolveWarning`) when ``result.success`` is False, and return it: what
    the public solvers do before they hand a result back, as python-control's
    ``OptimalControlResult`` does."""
    if not result.success:
        warnings.warn(f"optimal-forcing solve not successful: {result.status}: "
                      f"{result.message}", SolveWarning, stacklevel=3)
    return result
