"""results/REPORT.md, written from the files the study commands left in results/.

Everything here reads result tables and JSON summaries; nothing is recomputed. A part that
was not run (or failed) is reported as such.
"""

from __future__ import annotations

import json
import math
import platform
from pathlib import Path

import numpy as np
import pandas as pd

from ocp.winch import CERTIFICATE_NOTE as WINCH_NOTE
from study import schema
from study.schema import COMPARISON, FAILED_SUMMARY, LANDSCAPE, REPORT_TITLE, SUMMARY

__all__ = ["build_report"]


def _load_json(path: Path) -> dict | None:
    """A tracked summary (its wall times, in the untracked ``*_timing.json``, stay out of
    the report)."""
    if not path.is_file():
        return None
    return _numbers(json.loads(path.read_text()))


def _part_json(root: Path, part: str, name: str) -> tuple[Path, dict | None]:
    """A part's folder and its tracked summary ``name`` (None when the part did not run)."""
    folder = root / part
    return folder, _load_json(folder / name)


def _part_section(root: Path, part: str, name: str, title: str, body) -> list[str]:
    """A part's section: its title, then ``body(folder, summary, root)`` (lines) from the
    part's folder and tracked summary ``name``, or "Not run." when there is none."""
    folder, summary = _part_json(root, part, name)
    return _not_run(title) if summary is None else [title, "", *body(folder, summary, root)]


def _not_run(title: str) -> list[str]:
    """The section of a part that did not run."""
    return [title, "", "Not run.", ""]


def _numbers(value):
    """JSON's stand-ins for non-finite floats ("nan", "inf", "-inf") back as floats."""
    if isinstance(value, dict):
        return {key: _numbers(item) for key, item in value.items()}
    if isinstance(value, list):
        return [_numbers(item) for item in value]
    return float(value) if value in ("nan", "inf", "-inf") else value


PAPER_FIGURES = {
    "uniform_lengthening": "Figs. 2-4: uniform lengthening, θ(t) and r(t)",
    "uniform_horizontal": "Figs. 2-4: uniform lengthening, the horizontal motion",
    "extended_period": "Figs. 2-4: uniform lengthening over an extended period",
    "extended_path": "Fig. 4 for the extended period: the path of the mass",
    "impulse_period": "Fig. 6: one period of the impulse heuristic",
    "impulse_runs": "Fig. 7: four impulse timings against uniform lengthening",
    "energy_map": "Fig. 8: the energy gain over the impulse phases",
    "over_the_top": "Over the top: the heuristic with longer impulses or faster speeds",
}
"""The paper's figures in the paper's order (figure stem -> caption)."""

SOLVE_FIGURES = {"solution": "The optimum (exact switching times)",
                 "certificate": "The first-order certificate: σ(t) over u(t), thresholds ±μ",
                 "landscape": "The landscape: every start's local optimum, the reported one "
                              "marked",
                 "comparison": "Forcings on identical terms"}
CHART_FIGURES = {"mathieu_chart": "The canonical Mathieu chart (q, a)",
                 "hill_chart": "The pendulum's chart (Ω/ω0, ε): exact and first order",
                 "hill_chart_forcings": "The studied forcings on the pendulum's chart",
                 "finite_amplitude_chart": "The exact pendulum's tongues at finite amplitude"}
POE_FIGURES = {"poe_descent": "The descent: amplitude and reach",
               "poe_periodic": "The per-swing optimum"}


def _figures(folder: Path, root: Path, order: dict[str, str] | None = None) -> list[str]:
    """The folder's PNGs: those named in ``order`` first, in that order and with those
    captions, then any others alphabetically."""
    order = order or {}
    found = {png.stem: png for png in folder.glob("*.png")}
    stems = [s for s in order if s in found] + sorted(s for s in found if s not in order)
    return [f"![{order.get(stem, stem.replace('_', ' '))}]"
            f"({found[stem].relative_to(root).as_posix()})" for stem in stems]


def _table(frame: pd.DataFrame, floatfmt: str = ".4g") -> str:
    header = "| " + " | ".join(frame.columns) + " |"
    rule = "|" + "---|" * len(frame.columns)
    rows = ["| " + " | ".join(_cell(v, floatfmt) for v in row) + " |"
            for row in frame.itertuples(index=False)]
    return "\n".join([header, rule, *rows])


def _cell(value, floatfmt: str) -> str:
    if isinstance(value, float):
        return "–" if pd.isna(value) else format(value, floatfmt)
    return str(value)


PAPER_TITLE = "## 1. The paper's scenarios (McMillan, Blasing & Whitney 2013, figs. 2–8)"


def _paper_lines(folder: Path, config: dict, root: Path) -> list[str]:
    setup = config["setup"]
    lines = [f"Fixed-step RK4, dt = {setup['dt'] * 1e3:g} ms; θ(0) = {setup['theta0']:g} rad, "
             f"ω(0) = {setup['omega0']:g} rad/s, r(0) = {setup['r0']:g} m. Uniform lengthening "
             f"r = r(0) + {setup['uniform_speed']:g} t m over {setup['uniform_duration']:g} s; "
             f"energy map E({setup['map_horizon']:g} s)/E(0) on a {setup['grid']} × "
             f"{setup['grid']} grid of (p_pull, p_let)"
             + (f" ({config['energy_map_integrator']})" if "energy_map_integrator" in config
                else "") + ".", ""]
    energy = folder / "energy_map.csv"
    if energy.is_file():
        grid = pd.read_csv(energy)
        best = grid.loc[grid.energy_ratio.idxmax()]
        lines.append(f"- Energy map peak: E(T)/E(0) = {best.energy_ratio:.4g} at p_pull = "
                     f"{best.p_pull:g}, p_let = {best.p_let:g}.")
        pick = grid.set_index(["p_pull", "p_let"]).energy_ratio
        if (0.05, 0.95) in pick.index and (0.95, 0.05) in pick.index:
            lines.append(f"- (0.05, 0.95) against (0.95, 0.05): {pick[(0.05, 0.95)]:.4g} "
                         f"against {pick[(0.95, 0.05)]:.4g}, a factor "
                         f"{pick[(0.05, 0.95)] / pick[(0.95, 0.05)]:.3g}.")
    lines += [""]
    return lines + _over_the_top_lines(folder) + _figures(folder, root, PAPER_FIGURES) + [""]


def _over_the_top_lines(folder: Path) -> list[str]:
    table = folder / "over_the_top_summary.csv"
    if not table.is_file():
        return []
    frame = pd.read_csv(table)
    columns = ["run", "pull_speed", "let_speed", "impulse_duration", "crossed", "t_cross",
               "r_cross", "t_first_turn"]
    return ["The paper's claim that a longer impulse or a faster lengthening rate takes the "
            "mass all the way round: the run (0.05, 0.95) over the same horizon with 0.2-s "
            "impulses, and with both cable speeds doubled. t_cross and r_cross (s, m): where "
            "E/(2 g r) first exceeds 1; t_first_turn: the first |θ| > π.", "",
            _table(frame[columns]), ""]



def _certified_line(summary: dict) -> str:
    """Whether the certificate met its threshold, and why not when it did not."""
    if summary.get("certified", False):
        return "- Certified: yes (the agreement meets the certificate's threshold)."
    reason = summary.get("certified_reason") or "no certificate was computed"
    return f"- **Not certified** (`certified: false`): {reason}."

def _sureness_line(summary: dict) -> str:
    """How many distinct optima the multi-start saw, and how far the second best lies."""
    count = summary.get("landscape_distinct_optima", 0)
    gap = summary.get("landscape_second_best_gap", float("nan"))
    second = (f"; the second best lies {100 * gap:.2f} % below the best"
              if np.isfinite(gap) else "")
    return (f"- The multi-start converged to {count} distinct local optima on the coarsest "
            f"mesh{second} (`landscape_distinct_optima`, `landscape_second_best_gap`).")


def _solve_section(root: Path) -> list[str]:
    folder, summary = _part_json(root, "solve", SUMMARY)
    failed = _load_json(folder / FAILED_SUMMARY)
    title = "## 2. Optimal forcing (direct collocation, CasADi + IPOPT)"
    if summary is None and failed is None:
        return _not_run(title)
    lines = [title, ""]
    if failed is not None:
        lines += [f"**The last solve failed** (`summary.failed.json`): status "
                  f"`{failed['status']}`: {failed['message']}"
                  + (" The result below is the previous one." if summary else ""), ""]
    if summary is None:
        return lines
    if not summary["success"]:
        return lines + [f"**The solve failed**: status `{summary['status']}`: "
                        f"{summary['message']}", ""]
    config = summary["config"]
    lim = config["limits"]
    arcs = summary.get("arcs", [])
    lines += [
        f"Default problem (`study/examples/default.toml`): maximise E(T)/E(0) over "
        f"T = {config['horizon']['duration']:g} s from θ(0) = {config['pendulum']['theta']:g} "
        f"rad, r(0) = {config['pendulum']['length']:g} m, with {-lim['pull_speed']:g} ≤ u ≤ "
        f"{lim['let_speed']:g} m/s, {lim['min_length']:g} ≤ r ≤ {lim['max_length']:g} m, "
        f"r(T) ≥ r(0) + {lim['min_descent_rate']:g} T, **a taut cable** "
        f"(g cos θ + r ω² ≥ {lim['min_tension']:g} m/s²) and **no full turn** "
        f"(|θ| ≤ {lim['max_angle']:.4g} rad). Mesh stage on {summary['intervals']} "
        f"intervals ({summary['scheme']} degree {summary['degree']}), then exact switching "
        "times (docs/MODEL.md §3):", "",
        f"- E(T)/E(0) = **{summary['resimulated_gain']:.6g}** re-simulated by DOP853 at the "
        f"exact switches (NLP: {summary['gain']:.8g}; relative gap "
        f"{summary['gain_relative_error']:.1e}; verified: {summary['verified']}); the "
        f"solution the switching times started from: {summary['gain_mesh']:.6g} "
        f"({summary['resimulated_gain'] / summary['gain_mesh'] - 1:+.2%} from the exact "
        "switches).",
        f"- {len(arcs)} arcs (`solve/solution_arcs.csv`): "
        + _arc_summary(arcs, lim) + ".",
        f"- Constraint margins on the dense re-simulation (turning points included): "
        f"smallest cable tension {summary['min_tension']:.2g} m/s² (bound "
        f"{lim['min_tension']:g}), largest |θ| {summary['max_abs_theta']:.4f} rad (bound "
        f"{lim['max_angle']:.4g}), largest violation of any constraint "
        f"{summary['max_constraint_violation']:.1e}; over the top: {summary['over_the_top']}.",
        f"- First-order certificate: u agrees with the sign rule of the switching function on "
        f"{100 * summary.get('certificate_agreement', float('nan')):.2f} % of the checked time "
        f"({100 * summary.get('certificate_checked_fraction', float('nan')):.0f} % of the "
        f"horizon: arcs with no active path constraint), largest mismatch "
        f"{summary.get('certificate_max_mismatch', float('nan')):.2g} of max |σ|.",
        _certified_line(summary),
        _sureness_line(summary),
        f"- Optimum phase: pull-in {summary['pull_phase']:.3f}, let-out "
        f"{summary['let_phase']:.3f} (0 = bottom, 1 = extreme); r(t) modulated at "
        f"{summary['modulation_ratio']:.3f} × the swing frequency.",
        f"- Found by: {summary['strategy']}; {summary['iterations']} IPOPT iterations "
        f"(wall times in the untracked solve_timing.json).",
    ]
    refinement = summary.get("refinement")
    if refinement:
        lines.append(f"- Every arc's sub-mesh twice as fine ({refinement['sub_intervals']} "
                     f"sub-intervals): E(T)/E(0) = {refinement['resimulated_gain']:.8g} "
                     f"({refinement['relative_change']:+.1e}, status {refinement['status']}).")
    lines += _landscape_lines(folder)
    comparison = folder / COMPARISON
    if summary.get("comparison_skipped"):
        lines += ["", f"The comparison with the heuristic was skipped: "
                  f"{summary['comparison_skipped']}."]
    elif comparison.is_file():
        table = pd.read_csv(comparison)
        columns = ["label", "gain", "descent_m", "stroke_m", "pull_phase", "let_phase",
                   "modulation_ratio", "verified"]
        lines += ["", "On identical terms (same pendulum, horizon, speed bounds and descent; "
                  "the budgeted OCP gets the heuristic's cable travel). `gain` is E(T)/E(0), "
                  "re-simulated:", "", _table(table[columns])]
    config = (root / "solve" / "config.toml")
    if config.is_file():
        lines += ["", "Configuration:", "", "```toml", config.read_text().strip(), "```"]
    gif = root / "animate" / "swing.gif"
    if gif.is_file():
        lines += ["", "The optimum (left) and the paper's heuristic (right) swinging, drawn to "
                  "scale (`run_ocp.py animate`; blue: pulling in, red: letting out):", "",
                  f"![the optimum and the heuristic swinging]"
                  f"({gif.relative_to(root).as_posix()})"]
    return lines + [""] + _figures(folder, root, SOLVE_FIGURES) + [""]


DAMPING_COMMAND = ("python run_ocp.py solve --config study/examples/damping.toml "
                   "--out results/damping")
"""How the damping result that :func:`_damping_section` reads is made."""


def _phases_reversed(damping: dict, pumping: dict | None) -> str:
    """The damping optimum's pull and let phases against the pumping optimum's, in words."""
    if pumping is None or not pumping.get("success"):
        return "no pumping optimum (`solve/`) to compare the phases with"
    reversed_ = (damping["pull_phase"] > damping["let_phase"]) and (
        pumping["pull_phase"] < pumping["let_phase"])
    return (f"pumping pulls in at {pumping['pull_phase']:.3f} and lets out at "
            f"{pumping['let_phase']:.3f}, damping pulls in at {damping['pull_phase']:.3f} "
            f"and lets out at {damping['let_phase']:.3f}: "
            + ("**reversed**" if reversed_ else "**not reversed**"))


def _damping_section(root: Path) -> list[str]:
    """Damping: the least-energy optimum beside the paper's reverse heuristic."""
    folder, summary = _part_json(root, "damping", SUMMARY)
    lines = ["## 2b. Damping a swing (objective.kind = \"min_energy\")", ""]
    if summary is None:
        failed = _load_json(folder / FAILED_SUMMARY)
        if failed is not None:
            return lines + [f"**The damping solve failed**: status `{failed['status']}`: "
                            f"{failed['message']}", ""]
        return lines + [f"Not run (`{DAMPING_COMMAND}`).", ""]
    pumping = _load_json(root / "solve" / SUMMARY)
    lines += [
        f"The default pendulum with the least E(T)/E(0) as objective (`{DAMPING_COMMAND}`): "
        f"E(T)/E(0) = **{summary['resimulated_gain']:.6g}** re-simulated by DOP853 "
        f"(verified: {summary['verified']}; status `{summary['status']}`; largest "
        f"constraint violation {summary['max_constraint_violation']:.1e}); certificate "
        f"agreement {100 * summary.get('certificate_agreement', float('nan')):.2f} %"
        + ("." if summary.get("certified", True) else
           f"; **not certified**: {summary.get('certified_reason', '')}."),
        f"- Phases (0 = bottom, 1 = extreme): {_phases_reversed(summary, pumping)}.",
    ]
    comparison = folder / COMPARISON
    if comparison.is_file():
        table = pd.read_csv(comparison).set_index("forcing")
        if {"reverse_heuristic", "ocp_min_energy_stroke_budget"} <= set(table.index):
            heuristic = table.loc["reverse_heuristic"]
            optimum = table.loc["ocp_min_energy_stroke_budget"]
            verdict = "beats" if optimum.gain < heuristic.gain else "does **not** beat"
            lines += [
                f"- Under the reverse heuristic's stroke budget ({heuristic.stroke_m:.4g} m) "
                f"and descent ({heuristic.descent_m:.4g} m): the least-energy optimum's decay "
                f"factor E(T)/E(0) = **{optimum.gain:.6g}** (verified: {optimum.verified}) "
                f"{verdict} the reverse heuristic's **{heuristic.gain:.6g}**; phases: optimum "
                f"pull {optimum.pull_phase:.3f} / let {optimum.let_phase:.3f}, reverse "
                f"heuristic pull {heuristic.pull_phase:.3f} / let {heuristic.let_phase:.3f}.",
                "", _table(table.reset_index()[["label", "gain", "descent_m", "stroke_m",
                                                "pull_phase", "let_phase", "verified"]])]
    elif summary.get("comparison_skipped"):
        lines += [f"- The comparison was skipped: {summary['comparison_skipped']}."]
    return lines + [""] + _figures(folder, root, SOLVE_FIGURES) + [""]


CHARTS_TITLE = "## 4. Stability charts (Mathieu and Hill, Floquet multipliers; finite amplitude)"


def _charts_lines(folder: Path, config: dict, root: Path) -> list[str]:
    lines = [f"Resolution {config.get('resolution')} per axis; largest tongue-boundary error "
             f"against scipy's characteristic values: "
             f"{config.get('max_boundary_error_vs_scipy', 'n/a')}.", ""]
    placed = folder / "forcings_placed.csv"
    if placed.is_file():
        frame = pd.read_csv(placed)
        columns = [c for c in ("label", "omega_ratio", "epsilon", "stable",
                               "growth_per_period", "amplitude", "swing_ratio",
                               "omega_ratio_swing", "stable_swing", "growth_per_period_swing")
                   if c in frame.columns]
        lines += ["Forcings placed at their dominant modulation (spectrum of the detrended "
                  "r(t)); ω0 = √(g/L) at each run's mean length. The chart is small-angle: a "
                  "large swing is slower than ω0, so pumping locked to it sits below "
                  "Ω/ω0 = 2. `amplitude` is the mean amplitude of the run's half swings (rad), "
                  "`swing_ratio` = ω(A)/ω0 its mean frequency from the exact period "
                  "4K(sin(A/2))/ω0 of each half swing, and `omega_ratio_swing` = Ω/ω(A) places "
                  "the forcing against the swing's own frequency (the arrows on the chart), "
                  "with the Hill chart's verdict there.", "", _table(frame[columns]), ""]
    return (lines + _finite_amplitude_lines(folder, config)
            + _figures(folder, root, CHART_FIGURES) + [""])


def _finite_amplitude_lines(folder: Path, config: dict) -> list[str]:
    table = folder / "finite_amplitude_backbone.csv"
    if not table.is_file():
        return []
    frame = pd.read_csv(table)
    return ["Finite amplitude (exact nonlinear pendulum, r = L(1 + ε cos Ωt)): a swing of "
            "amplitude A is started at a turning point at every relative phase; a phase is "
            "locked when the swing is at a turning point again after one modulation period, "
            "and the tongue at amplitude A is where a locked phase gains energy. Grid "
            f"{config.get('amplitude_grid')}. "
            f"Smallest amplitude {config.get('small_amplitude')} rad against the Floquet "
            f"chart: tongue edges within {config.get('small_amplitude_edge_offset_cells')} "
            "grid cell(s). The tongue's centre at ε = "
            f"{_cell(float(frame.epsilon.iloc[0]), 'g')} against the backbone "
            "2ω(A)/ω0 = π/K(sin²(A/2)):", "",
            _table(frame[["amplitude", "swing_ratio", "backbone", "left", "right",
                          "measured", "relative_error"]]), ""]


def _arc_summary(arcs: list[dict], limits: dict) -> str:
    """Where the arcs pull in, let out and coast, in words."""
    if not arcs:
        return "none (the switching-time stage did not run or failed)"
    kinds = {"pull-in": -limits["pull_speed"], "let-out": limits["let_speed"], "coasting": 0.0}
    parts = []
    for name, speed in kinds.items():
        chosen = [a for a in arcs if a["u"] == speed and a["duration"] > 0]
        if chosen:
            parts.append(f"{len(chosen)} {name} ({sum(a['duration'] for a in chosen):.1f} s)")
    free = [a for a in arcs if a["u"] not in kinds.values()]
    if free:
        parts.append(f"{len(free)} at interior speeds")
    first = next((a for a in arcs if a["duration"] > 0), arcs[0])
    return (", ".join(parts) + f"; the first arc runs {first['duration']:.2f} s at "
            f"u = {first['u']:g} m/s")


def _landscape_lines(folder: Path) -> list[str]:
    path = folder / LANDSCAPE
    if not path.is_file():
        return []
    frame = pd.read_csv(path)
    best = frame.final_gain.max()
    distinct = np.unique(np.round(frame.coarse_gain.dropna(), 3)).size
    reported = frame[frame.reported]
    return ["", f"The landscape (`solve/landscape.csv`): {len(frame)} starts reached "
            f"{distinct} distinct local optima on the coarse mesh, from "
            f"{frame.coarse_gain.min():.4g} to {frame.coarse_gain.max():.4g}; the reported "
            f"one ({reported.label.iloc[0] if len(reported) else '?'}) is "
            f"{best:.6g} on the final mesh:", "",
            _table(frame.sort_values("coarse_gain", ascending=False))]


SWEEP_TITLE = "## 3. Trade-offs: stroke budget and descent rate (`sweep`)"


def _sweep_section(root: Path) -> list[str]:
    folder = root / "sweep"
    table = folder / "sweep.csv"
    if not table.is_file():
        return _not_run(SWEEP_TITLE)
    frame = pd.read_csv(table)
    varied = [c for c in frame.columns if "." in c]
    columns = [*varied, "success", "resimulated_gain", "verified", "pull_phase", "let_phase",
               "max_amplitude"]
    return [SWEEP_TITLE, "",
            "The default problem solved for every combination; E(T)/E(0) re-simulated.", "",
            _table(frame[columns]), ""] + _figures(folder, root) + [""]


POE_TITLE = "## 5. Poe's scythe at full scale (`poe`)"


def _poe_lines(folder: Path, summary: dict, root: Path) -> list[str]:
    scenario = summary["scenario"]
    lines = [f"The cable lengthens from {scenario['start_length']:g} m to "
             f"{scenario['end_length']:g} m over {scenario['days']:g} days from a swing released "
             f"at θ(0) = {scenario['theta0']:g} rad; RK4 at dt = {scenario['dt'] * 1e3:g} ms "
             "for the whole descent, against the slow-flow prediction. Amplitudes in rad, "
             "times in hours:", ""]
    answers = folder / "poe_answers.csv"
    if answers.is_file():
        lines += [_table(pd.read_csv(answers)), ""]
    lines += _poe_taut_lines(summary)
    for key in ("adiabatic_check",):
        if key in summary:
            lines.append(f"- {key.replace('_', ' ')}: " + ", ".join(
                f"{name} {_cell(value, '.4g')}" for name, value in summary[key].items()))
    return lines + [""] + _figures(folder, root, POE_FIGURES) + [""]


def _poe_taut_lines(summary: dict) -> list[str]:
    """Why the optimal forcing can end below the heuristic: the tension at the turning
    points of the final swing, g cos A, against the taut cable the optimum is held to."""
    answers, g = summary.get("answers", {}), summary["scenario"]["g"]
    tabulated = summary.get("tables", {}).get("amplitudes_rad")
    if not {"heuristic", "optimal"} <= answers.keys() or not tabulated:
        return []
    end = {name: float(answers[name]["amplitude_at_prisoner_rad"])
           for name in ("heuristic", "optimal")}
    if not all(math.isfinite(a) for a in end.values()):
        return []
    tension = {name: g * math.cos(a) for name, a in end.items()}
    heuristic = (f"the heuristic ends at A = {end['heuristic']:.4g} rad, where the cable "
                 f"tension per unit mass at the turning points, g cos A, is "
                 f"{tension['heuristic']:.3g} m/s²")
    heuristic += (": a real cable would go slack there (the simulation holds it like a "
                  "rigid rod)" if tension["heuristic"] < 0 else ", a taut cable")
    return [f"Why the optimum ends where it does: {heuristic}. The optimal forcing is the "
            "per-swing optimum under a taut cable (tension ≥ 0), tabulated up to the largest "
            f"amplitude such a cable allows, {max(tabulated):.4g} rad (`poe_tables.csv`); it "
            f"ends at {end['optimal']:.4g} rad (tension {tension['optimal']:.3g} m/s²). "
            "It is optimal among the forcings that keep the cable taut, which the heuristic "
            "does not.", ""]


ROBUST_FIGURES = {"robust": "Each law's gain over each rig's own optimum, and on every rig"}


def _robust_section(root: Path) -> list[str]:
    folder, summary = _part_json(root, "robust", schema.ROBUST_SUMMARY)
    title = "## 6. Feedback: the optimum as a law, on rigs that are not the model (`robust`)"
    if summary is None:
        return [title, "", "Not run (`python run_ocp.py robust`; it solves one optimum per "
                "re-optimised rig, so `all` leaves it out).", ""]
    laws = summary["laws"]
    rows = [{"law": law, "nominal gain": v["nominal_gain"],
             "nominal / optimum": v["nominal_gain"] / summary["nominal_optimum"],
             "median of gain / own optimum": v["median_ratio"],
             "10th percentile": v["p10_ratio"], "worst": v["min_ratio"],
             "median gain, all rigs": v["median_gain"],
             "verified": f"{v['verified']}/{v['all_rigs']}",
             "slack somewhere": v["slack_rigs"],
             "past a length bound": v.get("length_bound_missed", 0)} for law, v in laws.items()]
    lines = [title, "",
             f"{summary['rigs']} rigs (seed {summary['seed']}) around the nominal one: θ(0) "
             "±10 %, r(0) ±5 cm, g ±0.5 %, damping 0-0.01 1/s and drag 0-0.01 1/m, an angle "
             "sensor with 1 mrad of noise every 5 ms, a delay of 0-20 ms, a winch "
             "accelerating at 5 m/s² to inf. Rigs 0 to "
             f"{summary['subset']} have their own optimum solved, losses included "
             "(`reoptimised`: that optimum commanded through the rig's own winch); the "
             "ratios are to those optima (the ideal winch's). Every gain is replayed by "
             f"DOP853 from robust_arcs.csv (tolerance {summary['replay_tolerance']:g}); "
             "'verified' counts the runs whose replay agrees and whose command holds the "
             "speed and acceleration bounds; 'slack' the runs where g cos θ + r ω² < 0 "
             "somewhere; 'past a length bound' the runs that left [r_min, r_max] (an "
             "open-loop schedule through a delayed winch has no guard).", "",
             _table(pd.DataFrame(rows)), ""]
    designs = summary.get("policy", {}).get("designs", [])
    if designs:
        lines += ["`feedback` is designed on the nominal rig's optima with (b, k) = " + ", ".join(
            f"({d['damping']:g}, {d['drag']:g}) (gain {d['gain']:.4g})" for d in designs)
            + "; a rig plays the one whose amplitude decay rate, sensed while the cable is "
            "shortened, is nearest its own (docs/MODEL.md §6).", ""]
    return lines + [""] + _figures(folder, root, ROBUST_FIGURES) + [""]


RIG_FIGURES = {"rig_damping": "Gain against the damping b",
               "rig_winch": "Gain against the winch's acceleration a_max",
               "rig_hill": "The damped forcing on the damped Hill chart"}


def _rig_section(root: Path) -> list[str]:
    """The rig's tables as benchmarks/bench_rig.py wrote them (its CSVs; no wall times)."""
    folder = root / "bench"
    title = "## 6b. A real rig: damping and a winch of finite acceleration"
    damping, winch = folder / "rig_damping.csv", folder / "rig_winch.csv"
    if not (damping.is_file() or winch.is_file()):
        return [title, "", "Not run (`python -m benchmarks.bench_rig`).", ""]
    lines = [title, "", "Written by `python -m benchmarks.bench_rig` (`--part damping`, "
             "`--part winch`, `--part winch-terms`, `--part winch-switching`, `--part hill`) "
             "on the default problem; every gain is the DOP853 re-simulation's.", ""]
    if damping.is_file():
        frame = pd.read_csv(damping)
        lines += ["Linear damping b (1/s): the optimum for the rig (verified, certified by "
                  "the sign rule of the damped costates) and the ideal optimum replayed on "
                  "the damped rig.", "",
                  _table(frame[["damping", "gain", "verified", "certificate_agreement",
                                "ideal_schedule_replayed"]], ".6g"), ""]
    if winch.is_file():
        frame = pd.read_csv(winch)
        lines += ["A winch of acceleration a_max (m/s²), u a state from rest, r'' the "
                  "control: the exact tension g cos θ + r ω² − a ≥ 0 (the rig), and the "
                  "ideal model's form g cos θ + r ω² ≥ 0 (`without_a`), against the ideal "
                  "optimum (inf). The exact form rises above the ideal optimum: a bounded "
                  "r'' < 0 tightens the cable where g cos θ + r ω² < 0 "
                  "(`min_tension_without_a`), which the ideal model's bound forbids.", "",
                  _table(frame[["max_acceleration", "tension_form", "gain", "below_ideal",
                                "verified", "min_tension", "min_tension_without_a"]],
                         ".6g"), "", f"The finite a_max rows are not certified: {WINCH_NOTE}.",
                  ""]
    terms = folder / "rig_winch_same_terms.csv"
    if terms.is_file():
        frame = pd.read_csv(terms)
        matched = "ocp_final_length" in frame  # the OCP had the heuristic's stroke as budget
        lines += ["The paper's heuristic with trapezoidal impulses against the winch's OCP "
                  + ("on its own descent and with its cable travel as the OCP's stroke budget:"
                     if matched else "on its own descent (its stroke is not matched):"), "",
                  _table(frame[["max_acceleration", "damping", "heuristic_gain",
                                "heuristic_min_exact_tension", "heuristic_stroke", "ocp_gain",
                                "ocp_verified", "ocp_min_exact_tension", "ocp_stroke"]],
                         ".6g"), ""]
    stage = folder / "rig_winch_switching.csv"
    if stage.is_file():
        lines += ["The winch's switching-time stage (asked for: `SwitchingTimes(winch=True)`) "
                  "from the mesh stage's answer, and its certificate, the sign rule "
                  "a = a_max sign(λ_u) on the time it applies to (`checked`):", "",
                  _table(pd.read_csv(stage)[[
                      "max_acceleration", "mesh_gain", "stage_gain", "stage_verified", "kept",
                      "arcs", "min_tension", "certified", "certificate_agreement",
                      "certificate_checked_fraction"]], ".6g"), ""]
    hill = folder / "rig_hill.csv"
    if hill.is_file():
        lines += ["The damped optimum's forcing on the damped chart (ζ = b / (2 ω0)):", "",
                  _table(pd.read_csv(hill), ".4g"), ""]
    lines += [f"![{caption}](bench/{stem}.png)" for stem, caption in RIG_FIGURES.items()
              if (folder / f"{stem}.png").is_file()]
    return lines + [""]


def build_report(root: str | Path) -> str:
    """The markdown of results/REPORT.md for the outputs under ``root``.

    It holds no wall time (they live in the untracked ``*_timing.json`` files), so that
    rerunning the study on unchanged code writes it byte for byte again."""
    root = Path(root)
    import casadi
    import numpy

    header = [REPORT_TITLE, "",
              "Written by `python run_ocp.py` (regenerate, never hand-edit). "
              f"Python {platform.python_version()}, numpy {numpy.__version__}, "
              f"casadi {casadi.__version__}, on {platform.machine()}.", ""]
    bench = root / "bench" / "BENCH.md"
    footer = ["## 7. Benchmarks", "",
              "See [bench/BENCH.md](bench/BENCH.md) (`python benchmarks/run.py`)."
              if bench.is_file() else "Not run (`python benchmarks/run.py`).", ""]
    # the paper's figures 2-8 first, then the optimal control, the charts and Poe
    parts = [header,
             _part_section(root, "paper", "paper_config.json", PAPER_TITLE, _paper_lines),
             _solve_section(root), _damping_section(root), _sweep_section(root),
             _part_section(root, "mathieu", "mathieu_config.json", CHARTS_TITLE,
                           _charts_lines),
             _part_section(root, "poe", "poe_summary.json", POE_TITLE, _poe_lines),
             _robust_section(root), _rig_section(root), footer]
    return "\n".join(line for part in parts for line in part)
