"""The result of an optimal-forcing solve: solver status, arrays, and verification."""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from ocp.problem import Collocation, Problem, config_to_dict
from ocp.verify import Verification

__all__ = ["StartRecord", "OCPResult", "SolveWarning"]


class SolveWarning(RuntimeWarning):
    """Warned when an :class:`OCPResult` is made with ``success`` False."""


@dataclass(frozen=True)
class StartRecord:
    """One IPOPT run of a solve (a multi-start candidate or a mesh-continuation step)."""

    label: str
    intervals: int
    gain: float
    status: str
    iterations: int
    swings: bool = True
    """Angular energy at most 2 g r at every mesh point (the mass never goes round)."""


@dataclass(frozen=True)
class OCPResult:
    """An optimal forcing, as solved and as re-simulated.

    Attributes
    ----------
    success : bool
        IPOPT converged on the reported solve *and* the re-simulation verified it.
    status, message : str
        IPOPT's return status; a sentence on how the result was found and checked.
    t : ndarray, shape (N + 1,)
        Mesh times, s.
    theta, omega, r : ndarray, shape (N + 1,)
        Collocation states at the mesh points (rad, rad/s, m).
    u : ndarray, shape (N,)
        Cable speed, m/s, held on ``[t_k, t_{k+1})``.
    gain : float
        E(T)/E(0) according to the NLP.
    resimulated_gain : float
        E(T)/E(0) of the same u re-simulated by the reference integrator.
    verified : bool
        ``|gain - resimulated_gain| / resimulated_gain <= 1e-4`` and every constraint holds
        on the re-simulated trajectory to 1e-6.
    solve_time_s : float
        Wall time of building every NLP and solving it, all starts and steps included, s.
    iterations : int
        IPOPT iterations, summed over every run.
    strategy : str
        How the reported optimum was found.
    starts : tuple of StartRecord
        Every IPOPT run, in order.
    """

    success: bool
    status: str
    message: str
    problem: Problem
    method: Collocation
    t: np.ndarray
    theta: np.ndarray
    omega: np.ndarray
    r: np.ndarray
    u: np.ndarray
    gain: float
    resimulated_gain: float
    verified: bool
    solve_time_s: float
    iterations: int
    strategy: str
    starts: tuple[StartRecord, ...]
    verification: Verification = field(repr=False)
    decision: np.ndarray = field(repr=False)
    """The NLP's decision vector (see :class:`ocp.collocation.Layout`)."""

    def __post_init__(self) -> None:
        if not self.success:
            warnings.warn(f"optimal-forcing solve not successful: {self.status}: {self.message}",
                          SolveWarning, stacklevel=3)

    @property
    def gain_error(self) -> float:
        """Relative gap between the NLP's and the re-simulated gain."""
        return abs(self.gain - self.resimulated_gain) / abs(self.resimulated_gain)

    def summary(self) -> dict:
        """The scalar results, as written to summary.json."""
        v = self.verification
        return {
            "success": self.success, "status": self.status, "message": self.message,
            "gain": self.gain, "resimulated_gain": self.resimulated_gain,
            "gain_relative_error": self.gain_error, "verified": self.verified,
            "max_constraint_violation": v.max_violation,
            "final_length": float(self.r[-1]), "stroke_used": v.stroke_used,
            "pull_phase": v.pull_phase, "let_phase": v.let_phase,
            "modulation_ratio": v.modulation_ratio,
            "max_amplitude": v.max_amplitude, "over_the_top": v.over_the_top,
            "min_tension": v.min_tension,
            "solve_time_s": self.solve_time_s, "iterations": self.iterations,
            "scheme": self.method.scheme, "degree": self.method.degree,
            "intervals": self.method.intervals, "strategy": self.strategy,
            "starts": [vars(s) for s in self.starts],
            "config": config_to_dict(self.problem, self.method),
        }

    def solution_frame(self) -> pd.DataFrame:
        """Columns t, theta, omega, r, u at the N + 1 mesh points (u empty on the last)."""
        return pd.DataFrame({"t": self.t, "theta": self.theta, "omega": self.omega,
                             "r": self.r, "u": np.append(self.u, np.nan)})

    # -- convenience for interactive use (thin: the figures live in ocp.figures) --

    def to_frame(self) -> pd.DataFrame:
        """The solution as a DataFrame: t (s), theta (rad), omega (rad/s), r (m), u (m/s) at
        the N + 1 mesh points (u holds on ``[t_k, t_{k+1})``, empty on the last row); the
        table written to solution.csv."""
        return self.solution_frame()

    def plot(self, ax=None):
        """Draw the solution and return the matplotlib Figure.

        Parameters
        ----------
        ax : matplotlib Axes, optional
            Without it: a new figure of θ, r and u against t (the solve command's
            solution.png). With it: θ(t) in ``ax``, pull-in arcs shaded blue, let-out red.
        """
        from ocp.figures.ocp import solution_figure, swing_panel

        if ax is None:
            return solution_figure(self.to_frame(), self.summary())
        swing_panel(ax, self.to_frame())
        return ax.figure
