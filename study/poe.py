"""Poe's scythe at full scale: the table-driven parts that need the periodic OCP.

One call, :func:`run_poe`, does the whole study in this order (each step timed):

1. the periodic OCP table (:func:`ocp.periodic.periodic_table`) on the heuristic's terms, over
   amplitudes and descents per swing spanning the scenario;
2. the heuristic's per-swing gain table (:func:`models.slowflow.heuristic_gain_table`);
3. the direct simulation of the whole descent under the three forcings, in one parallel
   kernel call (:func:`models.poe.simulate_poe`), after a short warm-up run that loads or
   compiles the kernel (timed on its own);
4. the slow-flow prediction of each forcing (:func:`models.slowflow.slow_flow`): uniform
   lengthening from the adiabatic invariant, the heuristic and the optimum from their
   tables;
5. the answers: the amplitude when the scythe reaches the prisoner (r = end length) and the
   time it first swings over the top, direct and predicted, and their agreement; and, from
   the slow flow, the smallest release angle that would throw it over the top before it
   reaches the prisoner.

Agreement: the optimum's slow flow uses the OCP table's gains on its mesh (N = 160), whose
pull and let arcs are quantised to the mesh, while the direct run plays the extracted arcs
at their exact widths (the N -> infinity limit). Measured at A = 1 rad, descent 4e-5: the
exponent of the exact arcs is 2.9717 against 2.9684 on the mesh (+0.11 %), which over the
full descent (ln 10 in ln r) makes the slow flow's final amplitude 0.5 % low. The heuristic
and uniform lengthening have no such gap (their gains are re-simulated exactly).
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, replace

import numpy as np
import pandas as pd
from tqdm.auto import tqdm

from models.poe import FORCINGS, PoeRun, PoeScenario, simulate_poe
from models.slowflow import (
    GainTable,
    SlowFlow,
    adiabatic_amplitude,
    critical_amplitude,
    heuristic_gain_table,
    power_law_amplitude,
    slow_flow,
    uniform_exponent,
)
from ocp.periodic import PERIODIC_METHOD, PeriodicTable, heuristic_control, periodic_table
from ocp.problem import Collocation

__all__ = ["TABLE_AMPLITUDES", "HEURISTIC_SCALING", "OVER_THE_TOP_RULE", "PoeStudy",
           "table_grid", "taut_amplitudes", "run_poe", "agreement", "study_summary"]

TABLE_AMPLITUDES = (0.02, 0.5, 1.0, 1.5, 2.0, 2.5)
"""Amplitudes of the gain tables, rad; below the first the exponent is held (its
small-amplitude limit is reached to O(A^2)), above the last too (reported when visited).
The optimum's periodic OCP keeps a taut cable, so its table stops at the largest amplitude
a taut cable allows (:func:`taut_amplitudes`)."""

_SECONDS_PER_HOUR = 3600.0


def taut_amplitudes(amplitudes, min_tension: float = 0.0) -> np.ndarray:
    """The amplitudes (rad) at which the swing's extremes keep the cable tension
    ``g cos A >= min_tension`` (units of g), closed by the largest such amplitude."""
    largest = math.acos(max(-1.0, min(1.0, min_tension)))
    amps = np.asarray(amplitudes, dtype=float)
    return np.unique(np.append(amps[amps < largest], largest)) if amps.max() > largest \
        else amps


def table_grid(scenario: PoeScenario, amplitudes=TABLE_AMPLITUDES,
               n_descents: int = 5) -> tuple[np.ndarray, np.ndarray]:
    """Amplitudes and descents per swing spanning the scenario: descents log-spaced from
    the smallest (smallest amplitude at the end length) to the largest (largest amplitude
    at the start length)."""
    amps = np.asarray(amplitudes, dtype=float)
    low = float(scenario.descent_per_swing(amps.min(), scenario.end_length))
    high = float(scenario.descent_per_swing(amps.max(), scenario.start_length))
    return amps, np.geomspace(low, high, n_descents)


@dataclass(frozen=True)
class PoeStudy:
    """Everything :func:`run_poe` computed."""

    scenario: PoeScenario
    runs: dict[str, PoeRun]
    flows: dict[str, SlowFlow]
    periodic: PeriodicTable
    heuristic_table: GainTable
    timings: dict[str, float]
    critical_angles: dict[str, float]
    """Per forcing, the smallest release angle (rad) that the slow flow throws over the top
    before the end length (NaN: none does)."""

    @property
    def success(self) -> bool:
        """Every direct run, slow flow and periodic OCP cell succeeded."""
        return (self.periodic.success and all(run.success for run in self.runs.values())
                and all(flow.success for flow in self.flows.values()))

    def direct_frame(self, max_rows: int = 2000) -> pd.DataFrame:
        """Columns forcing, t (s), r (m), amplitude (rad): every k-th turning point of each
        run (k chosen for at most ``max_rows`` rows per forcing), and always the last."""
        parts = []
        for name, run in self.runs.items():
            step = max(1, math.ceil(run.t.size / max_rows))
            keep = np.unique(np.append(np.arange(0, run.t.size, step), run.t.size - 1))
            parts.append(pd.DataFrame({"forcing": name, "t": run.t[keep], "r": run.r[keep],
                                       "amplitude": run.amplitude[keep]}))
        return pd.concat(parts, ignore_index=True)

    def agreement_frame(self, max_rows: int = 2000) -> pd.DataFrame:
        """Columns forcing, t (s), r (m), relative_difference: ``A_direct / A_slow(r) - 1`` at
        the turning points of :meth:`direct_frame` (the slow flow interpolated in r)."""
        direct = self.direct_frame(max_rows)
        parts = []
        for name, rows in direct.groupby("forcing", sort=False):
            flow = self.flows[name]
            inside = rows[(rows["r"] >= flow.r[0]) & (rows["r"] <= flow.r[-1])]
            predicted = np.interp(inside["r"], flow.r, flow.amplitude)
            parts.append(pd.DataFrame({"forcing": name, "t": inside["t"], "r": inside["r"],
                                       "relative_difference": inside["amplitude"] / predicted
                                       - 1.0}))
        return pd.concat(parts, ignore_index=True)

    def slowflow_frame(self) -> pd.DataFrame:
        """Columns forcing, t (s), r (m), amplitude (rad) of each slow-flow prediction, and
        ``adiabatic`` (the action invariant) and ``power_law`` (r^(-3/4)) for reference."""
        parts = [pd.DataFrame({"forcing": name, "t": f.t, "r": f.r, "amplitude": f.amplitude})
                 for name, f in self.flows.items()]
        s, r = self.scenario, self.flows["uniform"].r
        t = (r - s.start_length) / s.rate
        for label, law in (("adiabatic", adiabatic_amplitude), ("power_law",
                                                                 power_law_amplitude)):
            parts.append(pd.DataFrame({"forcing": label, "t": t, "r": r,
                                       "amplitude": law(r, s.start_length, s.theta0)}))
        return pd.concat(parts, ignore_index=True)

    def exponent_frame(self) -> pd.DataFrame:
        """Columns forcing, amplitude, descent, exponent, gain of both gain tables."""
        parts = []
        for table in (self.heuristic_table, self.periodic.gain_table()):
            amps, descs = np.meshgrid(table.amplitudes, table.descents, indexing="ij")
            parts.append(pd.DataFrame({"forcing": table.label, "amplitude": amps.ravel(),
                                       "descent": descs.ravel(),
                                       "exponent": table.exponent().ravel(),
                                       "gain": np.asarray(table.gain).ravel()}))
        return pd.concat(parts, ignore_index=True)

    def swing_frame(self, amplitude: float = 1.0) -> pd.DataFrame:
        """One optimal swing (the cell nearest ``amplitude``, largest descent) and the
        heuristic on the same mesh: columns t, theta, u_optimal, u_heuristic (dimensionless;
        u holds on ``[t_k, t_k+1)``, the last row repeats the last value)."""
        nearest = int(np.argmin(np.abs(self.periodic.amplitudes - amplitude)))
        res = self.periodic.results[(nearest + 1) * self.periodic.descents.size - 1]
        heuristic = heuristic_control(res.problem, res.t, self.scenario.p_pull,
                                      self.scenario.p_let, self.periodic.impulse_fraction)
        return pd.DataFrame({"t": res.t, "theta": res.theta,
                             "u_optimal": np.append(res.u, res.u[-1]),
                             "u_heuristic": np.append(heuristic, heuristic[-1])})

    def answers(self) -> dict[str, dict]:
        """Per forcing: amplitude at the prisoner and over-the-top time, direct and predicted."""
        out = {}
        for name in self.runs:
            run, flow = self.runs[name], self.flows[name]
            reached = not math.isfinite(run.t_over)
            out[name] = {
                "amplitude_at_prisoner_rad": run.amplitude_end if reached else math.nan,
                "over_the_top": not reached,
                "over_the_top_time_h": run.t_over / _SECONDS_PER_HOUR,
                "over_the_top_length_m": run.r_over,
                "last_turn_time_h": float(run.t[-1]) / _SECONDS_PER_HOUR,
                "turning_points": int(run.t.size),
                "slowflow_amplitude_at_prisoner_rad": flow.amplitude_end,
                "slowflow_over_the_top_time_h": flow.t_over / _SECONDS_PER_HOUR,
                "slowflow_max_relative_error": agreement(run, flow),
                "slowflow_beyond_table": flow.beyond_table,
                "slowflow_critical_release_angle_rad": self.critical_angles[name],
                "status": run.status,
                "direct_message": run.message,
            }
        return out


def agreement(run: PoeRun, flow: SlowFlow) -> float:
    """Largest relative amplitude difference ``|A_direct / A_slow(r) - 1|`` over the
    direct run's turning points (the slow flow interpolated at their lengths, within the
    range both cover); NaN if they share no range."""
    inside = (run.r >= flow.r[0]) & (run.r <= flow.r[-1]) & np.isfinite(run.amplitude)
    if not np.any(inside) or flow.r.size < 2:
        return math.nan
    predicted = np.interp(run.r[inside], flow.r, flow.amplitude)
    return float(np.max(np.abs(run.amplitude[inside] / predicted - 1.0)))


def _warm_up(scenario: PoeScenario, arc_table) -> float:
    """Run one simulated minute at the scenario's rate: numba compiles or loads the kernel."""
    minute = 60.0
    short = replace(scenario, days=minute / 86400.0,
                    end_length=scenario.start_length + scenario.rate * minute)
    started = time.perf_counter()
    simulate_poe(short, FORCINGS, arc_table)
    return time.perf_counter() - started


def run_poe(scenario: PoeScenario, *, amplitudes=TABLE_AMPLITUDES, n_descents: int = 5,
            method: Collocation = PERIODIC_METHOD, progress: bool = False,
            min_tension: float = 0.0) -> PoeStudy:
    """The whole full-scale study (see the module docstring for the steps).

    Parameters
    ----------
    scenario : PoeScenario
    amplitudes : sequence of float
        Amplitudes of the gain tables, rad.
    n_descents : int
        Descents per swing in the tables (log-spaced over the scenario's range).
    method : Collocation
        Transcription of the periodic OCP.
    progress : bool
        Progress bars over the periodic-OCP cells and over the direct simulation.
    min_tension : float
        The optimum's cable tension bound, units of g (0: taut, so its swing stays within
        90 degrees; -inf: a rigid rod).

    Returns
    -------
    PoeStudy
    """
    timings: dict[str, float] = {}
    amps, descents = table_grid(scenario, amplitudes, n_descents)
    started = time.perf_counter()
    periodic = periodic_table(taut_amplitudes(amps, min_tension), descents,
                              scenario.impulse_fraction, method, progress=progress,
                              min_tension=min_tension)
    timings["periodic_table_s"] = time.perf_counter() - started
    started = time.perf_counter()
    heuristic = heuristic_gain_table(amps, descents, scenario.p_pull, scenario.p_let,
                                     scenario.impulse_fraction)
    timings["heuristic_table_s"] = time.perf_counter() - started
    arcs = periodic.arc_table()
    timings["kernel_warmup_s"] = _warm_up(scenario, arcs)
    with tqdm(total=1.0, desc="poe descent", disable=not progress, leave=False,
              bar_format="{l_bar}{bar}| {elapsed}<{remaining}") as bar:
        def report(fraction: float) -> None:
            bar.update(fraction - bar.n)

        runs, timings["direct_s"] = simulate_poe(scenario, FORCINGS, arcs,
                                                 progress=report if progress else None)
    started = time.perf_counter()
    kappas = {"uniform": uniform_exponent, "heuristic": heuristic.interpolant(),
              "optimal": periodic.gain_table().interpolant()}
    spans = {"heuristic": (float(amps[0]), float(amps[-1])),
             "optimal": (float(periodic.amplitudes[0]), float(periodic.amplitudes[-1]))}
    flows = {name: slow_flow(kappa, scenario.start_length, scenario.end_length, scenario.rate,
                             scenario.theta0, g=scenario.g, label=name,
                             amplitude_range=spans.get(name))
             for name, kappa in kappas.items()}
    timings["slowflow_s"] = time.perf_counter() - started
    started = time.perf_counter()
    critical = {name: critical_amplitude(kappa, scenario.start_length, scenario.end_length,
                                         scenario.rate, g=scenario.g)
                for name, kappa in kappas.items()}
    timings["critical_angle_s"] = time.perf_counter() - started
    return PoeStudy(scenario, runs, flows, periodic, heuristic, timings, critical)


def study_summary(study: PoeStudy) -> dict:
    """The scalar results written to ``poe_summary.json``."""
    s = study.scenario
    uniform = study.runs["uniform"]
    law = power_law_amplitude(uniform.r, s.start_length, s.theta0)
    action_law = adiabatic_amplitude(uniform.r, s.start_length, s.theta0)
    exponents = {name: table.exponent().tolist() for name, table in
                 (("heuristic", study.heuristic_table), ("optimal", study.periodic.gain_table()))}
    return {
        "success": study.success,
        "scenario": asdict(s),
        "initial_state": {"theta_rad": s.theta0, "omega_rad_per_s": 0.0,
                          "r_m": s.start_length},
        "rates": {"mean_lengthening_m_per_s": s.rate, "duration_s": s.duration,
                  "rk4_steps_per_forcing": s.n_steps,
                  "descent_per_swing_at_start": float(s.descent_per_swing(s.theta0,
                                                                          s.start_length)),
                  "heuristic_pull_speed_m_per_s": s.pull_speed,
                  "heuristic_let_speed_m_per_s": s.let_speed},
        "heuristic_scaling": HEURISTIC_SCALING.format(f=s.impulse_fraction, p=s.p_pull,
                                                      q=s.p_let),
        "over_the_top_rule": OVER_THE_TOP_RULE,
        "answers": study.answers(),
        "adiabatic_check": {
            "uniform_vs_power_law_max_rel_error": float(np.max(np.abs(uniform.amplitude / law
                                                                      - 1))),
            "uniform_vs_action_invariant_max_rel_error": float(np.nanmax(np.abs(
                uniform.amplitude / action_law - 1)))},
        "timings_s": study.timings,
        "tables": {"amplitudes_rad": study.periodic.amplitudes.tolist(),
                   "descents_per_swing": study.periodic.descents.tolist(),
                   "exponent_dlneps_dlnr": exponents,
                   "method": asdict(study.periodic.results[0].method)},
        "periodic_ocp": study.periodic.records(),
    }


HEURISTIC_SCALING = (
    "paper's timing (p_pull={p:g}, p_let={q:g}, one pull and one let impulse per quarter, "
    "quarter predicted from the previous one); both impulse travels scaled by one factor so "
    "that the net lengthening per quarter is the mean rate times the predicted quarter Q "
    "(pull v Q, let 2 v Q: the paper's 1:2 ratio), each impulse lasting the paper's fraction "
    "f = {f:.5f} of the quarter (0.1 s of the small-swing quarter at 10 m); so the speeds are "
    "constant, v/f and 2 v/f, and the cable travel is 3 v per unit time. The optimum gets the "
    "same speed bounds and cable-travel budget per swing.")
OVER_THE_TOP_RULE = (
    "at every bottom crossing the angular energy is compared with 2 g r; the first crossing "
    "at which it is exceeded (or a step with |theta| > pi) is recorded and that forcing's "
    "run stops there (no turning points, no phase to lock to); the slow flow stops where "
    "E = 2 g r.")
