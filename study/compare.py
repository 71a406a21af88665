"""The optimum against the paper's heuristic and uniform lengthening, on identical terms.

The terms are set by the impulse heuristic run on the problem's pendulum, with impulses
at the problem's speed bounds: its net descent over the horizon becomes an equality bound
for every forcing, and its cable travel the OCP's stroke budget. The heuristic's own speed
history is not piecewise constant on the OCP's mesh, so it is also averaged over each mesh
interval: that *grid-feasible heuristic* has the same descent and no more travel, so it is
a feasible point of the budgeted OCP, which must therefore do at least as well (docs/MODEL.md §3).

A damping problem (``objective.kind = "min_energy"``) is compared on the same terms with
the paper's reverse heuristic (its phases swapped: pull in near the extremes, let out near
the bottom), and its optima are the least E(T)/E(0): the decay factors side by side.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import pandas as pd

from models.checks import InputError, whole_steps
from models.heuristic import simulate_heuristic
from models.reference import Trajectory, simulate_reference
from ocp.guess import grid_average
from ocp.problem import Collocation, Problem
from ocp.result import OCPResult
from ocp.solve import solve
from ocp.verify import energy_gain, forcing_statistics, largest_amplitude, verify_control
from study.schema import FORCING_LABELS

__all__ = ["Comparison", "compare_forcings", "comparison_obstacle", "comparison_terms",
           "grid_average", "heuristic_phases", "forcing_key", "HEURISTIC_PHASES",
           "REVERSE_PHASES", "DAMPING_KEYS", "HEURISTIC_DT"]

HEURISTIC_PHASES = (0.05, 0.95)
"""(p_pull, p_let) of the paper's best impulse timing."""

REVERSE_PHASES = (0.95, 0.05)
"""(p_pull, p_let) of the paper's reverse heuristic, which damps the swing: the phases
swapped, so the pull-in comes near the extremes and the let-out near the bottom."""

DAMPING_KEYS = {"heuristic": "reverse_heuristic", "heuristic_grid": "reverse_heuristic_grid",
                "ocp_stroke_budget": "ocp_min_energy_stroke_budget",
                "ocp_free": "ocp_min_energy_free"}
"""The forcings' keys in a damping problem's comparison (``objective.kind = "min_energy"``)."""

COMPARED_KINDS = ("max_energy", "min_energy")
"""The objectives a heuristic is compared with (the others have no fixed horizon to share,
or a target instead of a gain)."""


def heuristic_phases(problem: Problem) -> tuple[float, float]:
    """The heuristic's (p_pull, p_let) for the problem's objective: the paper's pumping
    timing, or its reverse for damping."""
    return REVERSE_PHASES if problem.objective.kind == "min_energy" else HEURISTIC_PHASES


def forcing_key(problem: Problem, key: str) -> str:
    """A forcing's key in the comparison of ``problem`` (see :data:`DAMPING_KEYS`)."""
    return DAMPING_KEYS.get(key, key) if problem.objective.kind == "min_energy" else key

HEURISTIC_DT = 1e-3
"""RK4 step of the heuristic's run, s (the paper's)."""

COLUMNS = ["forcing", "label", "gain", "descent_m", "stroke_m", "pull_phase", "let_phase",
           "modulation_ratio", "max_amplitude", "success", "status", "verified"]
"""Columns of the comparison table: deterministic, so the same configuration always gives
the same CSV (solve times go to :attr:`Comparison.solve_times`)."""


@dataclass(frozen=True)
class Comparison:
    """Outcome of :func:`compare_forcings`.

    Attributes
    ----------
    table : DataFrame
        One row per forcing, columns ``COLUMNS``; ``gain`` is always the re-simulated
        E(T)/E(0).
    trajectories : DataFrame
        Long format: forcing, t (s), theta (rad), r (m), u (m/s).
    budgeted, free : OCPResult
        The OCP with the heuristic's stroke as budget, and without a budget.
    """

    table: pd.DataFrame
    trajectories: pd.DataFrame
    budgeted: OCPResult
    free: OCPResult

    @property
    def solve_times(self) -> dict[str, float]:
        """Wall time of each OCP solve of the comparison, s."""
        return {"ocp_stroke_budget": self.budgeted.solve_time_s,
                "ocp_free": self.free.solve_time_s}


def _row(forcing, label, traj: Trajectory, gain, stroke, g: float,
         ocp: OCPResult | None = None):
    pull, let, ratio = forcing_statistics(traj)
    return {"forcing": forcing, "label": label, "gain": gain,
            "descent_m": float(traj.r[-1] - traj.r[0]), "stroke_m": stroke,
            "pull_phase": pull, "let_phase": let, "modulation_ratio": ratio,
            "max_amplitude": largest_amplitude(traj, g),
            "success": True if ocp is None else ocp.success,
            "status": "simulated" if ocp is None else ocp.status,
            "verified": True if ocp is None else ocp.verified}


def comparison_obstacle(problem: Problem) -> str | None:
    """Why the comparison cannot run for ``problem`` (a valid problem), or None.

    The heuristic needs both cable speeds and a horizon of whole RK4 steps, and the problems
    on its terms must themselves be feasible; this runs the heuristic (milliseconds), no NLP.
    """
    lim, T = problem.limits, problem.horizon.duration
    if lim.finite_winch:
        return (f"limits.max_acceleration = {lim.max_acceleration!r} m/s^2: this comparison "
                f"runs the heuristic with speed jumps (python -m benchmarks.bench_rig --part "
                f"winch-terms compares its trapezoidal impulses with the winch's OCP on the "
                f"heuristic's descent and stroke)")
    if problem.objective.kind not in COMPARED_KINDS:
        return (f"objective.kind = {problem.objective.kind!r} has no heuristic to compare "
                f"with (only {' and '.join(COMPARED_KINDS)} do)")
    for key, speed in (("limits.pull_speed", lim.pull_speed), ("limits.let_speed",
                                                                lim.let_speed)):
        if not speed > 0:
            return f"the impulse heuristic needs {key} > 0, got {speed!r}"
    try:
        whole_steps("horizon.duration", T, HEURISTIC_DT)
    except InputError:
        return (f"the impulse heuristic steps by {HEURISTIC_DT * 1e3:g} ms, and horizon.duration "
                f"= {T!r} s is not a whole number of steps")
    try:
        comparison_terms(problem)
    except InputError as exc:
        return f"the problem on the heuristic's terms is not valid: {exc}"
    return None


def comparison_terms(problem: Problem) -> tuple[Trajectory, Problem, Problem]:
    """The heuristic's run, and the budgeted and free problems on its terms (its net descent
    imposed, and its cable travel as the budgeted one's stroke); the reverse heuristic
    for a damping problem (:func:`heuristic_phases`)."""
    pend, lim, T = problem.pendulum, problem.limits, problem.horizon.duration
    heur = simulate_heuristic(pend.initial_state, T, *heuristic_phases(problem), g=pend.g,
                              pull_speed=lim.pull_speed, let_speed=lim.let_speed,
                              dt=HEURISTIC_DT, damping=pend.damping, drag=pend.drag)
    descent = float(heur.r[-1] - heur.r[0])
    stroke = float(np.sum(np.abs(heur.u[:-1]) * np.diff(heur.t)))
    terms = replace(lim, min_descent_rate=descent / T, max_descent_rate=descent / T)
    budgeted = replace(problem, limits=replace(terms, stroke=stroke))
    free = replace(problem, limits=replace(terms, stroke=float("inf")))
    return heur, budgeted, free


def compare_forcings(problem: Problem, method: Collocation | None = None, *,
                     ipopt_options: dict | None = None, progress: bool = False) -> Comparison:
    """Uniform lengthening, the heuristic (raw and grid-feasible) and two optima.

    Parameters
    ----------
    problem : Problem
        Pendulum, speed bounds, length bounds and horizon; its descent and stroke limits
        are replaced by the heuristic's own (see the module docstring).
    method : Collocation, optional
    ipopt_options : dict, optional
        Extra IPOPT options for both OCP solves.
    progress : bool
        Progress bars for the OCP solves.
    """
    method = method or Collocation()
    pend, T = problem.pendulum, problem.horizon.duration
    heur, budgeted_problem, free_problem = comparison_terms(problem)
    descent = float(heur.r[-1] - heur.r[0])
    stroke = budgeted_problem.limits.stroke
    mesh = np.linspace(0.0, T, method.intervals + 1)
    u_grid = grid_average(heur.t, heur.u, mesh)
    on_grid = verify_control(budgeted_problem, mesh, u_grid)
    uniform = simulate_reference(pend.initial_state, (0.0, T), descent / T, g=pend.g,
                                 t_eval=np.linspace(0.0, T, 20 * method.intervals + 1),
                                 damping=pend.damping, drag=pend.drag)
    guess = {"heuristic on the grid": u_grid}
    budgeted = solve(budgeted_problem, method, guesses=guess, ipopt_options=ipopt_options,
                     progress=progress)
    free = solve(free_problem, method, guesses=guess, ipopt_options=ipopt_options,
                 progress=progress)
    g = pend.g

    def key(name: str) -> str:
        return forcing_key(problem, name)

    rows = [
        _row("uniform", FORCING_LABELS["uniform"], uniform, energy_gain(problem, uniform),
             abs(descent), g),
        _row(key("heuristic"), FORCING_LABELS[key("heuristic")], heur,
             energy_gain(problem, heur), stroke, g),
        _row(key("heuristic_grid"), FORCING_LABELS[key("heuristic_grid")],
             on_grid.trajectory, on_grid.gain, on_grid.stroke_used, g),
        _row(key("ocp_stroke_budget"), FORCING_LABELS[key("ocp_stroke_budget")],
             budgeted.verification.trajectory, budgeted.resimulated_gain,
             budgeted.verification.stroke_used, g, budgeted),
        _row(key("ocp_free"), FORCING_LABELS[key("ocp_free")], free.verification.trajectory,
             free.resimulated_gain, free.verification.stroke_used, g, free),
    ]
    curves = [("uniform", uniform), (key("heuristic"), _thin(heur, 10)),
              (key("heuristic_grid"), on_grid.trajectory),
              (key("ocp_stroke_budget"), budgeted.verification.trajectory),
              (key("ocp_free"), free.verification.trajectory)]
    trajectories = pd.concat(
        [pd.DataFrame({"forcing": name, "t": tr.t, "theta": tr.theta, "r": tr.r, "u": tr.u})
         for name, tr in curves], ignore_index=True)
    return Comparison(pd.DataFrame(rows, columns=COLUMNS), trajectories, budgeted, free)


def _thin(traj: Trajectory, every: int) -> Trajectory:
    """Every ``every``-th sample (u averaged over each block), for plotting."""
    n = (traj.t.size - 1) // every * every
    u = traj.u[:n].reshape(-1, every).mean(axis=1)
    pick = slice(0, n + 1, every)
    return replace(traj, t=traj.t[pick], theta=traj.theta[pick], omega=traj.omega[pick],
                   r=traj.r[pick], u=np.append(u, traj.u[n]))
