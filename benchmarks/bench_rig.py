"""Benchmark (not a test): the optimum on a real rig, against the damping and the winch.

On the default problem (``study/examples/default.toml``), four parts:

**damping**, for each linear damping b in ``DAMPINGS`` (1/s):

- the optimum for that rig, :func:`ocp.solve.solve` end to end (verified by DOP853 on the
  damped dynamics, with the sign rule of its certificate, whose costates come from the
  NLP's multipliers of the damped dynamics);
- the ideal optimum's schedule replayed open loop on the damped rig (what the rig gets if
  nobody re-optimises);
- at ``COMPARE_DAMPINGS``, the paper's impulse heuristic on the damped rig against the OCP
  on identical terms (:func:`study.compare.compare_forcings`: the heuristic's own descent
  and cable travel).

**winch**, for each winch acceleration a_max in ``WINCH_ACCELERATIONS`` (m/s^2):

- the optimum with u a state and a = r'' the control (:mod:`ocp.winch`, N = 400 and the
  ramps' nodes, degree :data:`ocp.winch.WINCH_DEGREE`, started as :func:`ocp.solve.solve`
  starts it, from :func:`ocp.winch.start_problem`'s optimum), once with the exact tension
  ``g cos theta + r omega^2 - a >= 0`` and once with the ideal model's form without ``- a``
  (the form whose limit a_max -> inf is the ideal optimum), each re-simulated by DOP853,
  and its solve time (start and stage) against the ideal solve's;
- the paper's heuristic with trapezoidal impulses (a rate-limited winch,
  :func:`models.heuristic.simulate_heuristic_reference`), with and without damping.

``--accelerations A,B`` solves those a_max only and replaces their rows in
``rig_winch.csv``, so that the table is built in runs of minutes; ``--part tables`` draws
``rig_winch.md`` and ``rig_winch.png`` from the CSV files alone.

**winch-terms**: the heuristic's trapezoids against the winch's OCP on the heuristic's own
descent and stroke (its cable travel as the OCP's budget), at ``SAME_TERMS``
(``rig_winch_same_terms.csv``).

**hill**: the optimum on a damped rig placed on the damped small-angle chart
(``rig_hill.csv``, ``rig_hill.png``).

Writes ``rig_damping.csv``, ``rig_winch.csv``, ``rig_heuristic_winch.csv``,
``rig_damping.png``, ``rig_winch.png`` and ``rig_damping.md`` / ``rig_winch.md`` into
``--out`` (default ``results/bench``) and returns rows for :mod:`benchmarks.run`.

``--part winch-switching`` runs the winch's switching-time stage from its mesh stage at
:data:`SWITCHING_ACCELERATIONS`, with its certificate (``rig_winch_switching.csv``,
:func:`run_winch_switching`).

``--part timing`` times the ideal solve and ``ocp.solve`` with a finite a_max back to
back at N = 400, wall and CPU (``rig_winch_timing.csv``, :func:`run_timing`); BENCH.md
shows it (:func:`benchmarks.report.splice_issue21`).

``--part where-taut`` prints, for the winch's optimum at 10 m/s^2, how long it keeps the
cable taut only because r'' < 0 (:func:`where_taut`).

Usage: ``python -m benchmarks.bench_rig [--part damping|winch|winch-terms|hill|tables|
where-taut|timing|winch-switching|all] [--accelerations A,B] [--out DIR]``.
"""

from __future__ import annotations

import argparse
import logging
import math
import os
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd

from models.heuristic import simulate_heuristic_reference
from ocp.solve import solve
from ocp.verify import verify_control
from study.compare import HEURISTIC_PHASES, compare_forcings
from study.config import EXAMPLE_CONFIG, load_config
from study.io import write_csv, write_text

__all__ = ["run", "run_damping", "run_winch", "run_winch_terms", "run_hill", "run_timing",
           "run_winch_switching",
           "write_winch_tables", "where_taut"]

log = logging.getLogger("benchmarks.bench_rig")

DAMPINGS = (0.0, 0.001, 0.003, 0.01, 0.03)
"""Linear damping b of the issue's table, 1/s."""

COMPARE_DAMPINGS = (0.01,)
"""Dampings at which the heuristic is compared with the OCP on identical terms (two more
OCP solves each; the ideal model's comparison is the solve command's, results/solve)."""

WINCH_ACCELERATIONS = (1.0, 2.0, 5.0, 10.0, 20.0, 50.0, math.inf)
"""Winch accelerations of the issue's table, m/s^2 (inf: the speed jumps)."""

OUT = Path(__file__).resolve().parent.parent / "results" / "bench"


def _with_damping(problem, damping: float):
    return replace(problem, pendulum=replace(problem.pendulum, damping=damping))


def _damping_row(problem, method, ideal, damping: float, compare: bool) -> dict:
    rig = _with_damping(problem, damping)
    started = time.perf_counter()
    best = solve(rig, method)
    wall = time.perf_counter() - started
    replay = verify_control(rig, ideal.t, ideal.u)
    row = {"damping": damping, "gain": best.resimulated_gain, "nlp_gain": best.gain,
           "status": best.status, "verified": best.verified,
           "min_tension": best.verification.min_tension,
           "max_violation": best.verification.max_violation,
           "certificate_agreement": best.certificate.agreement if best.certificate else
           float("nan"), "arcs": len(best.arcs), "solve_s": wall,
           "ideal_schedule_replayed": replay.gain}
    if compare:
        table = compare_forcings(rig, method).table.set_index("forcing")
        row.update(heuristic=table.loc["heuristic", "gain"],
                   ocp_same_terms_budget=table.loc["ocp_stroke_budget", "gain"],
                   ocp_same_terms_free=table.loc["ocp_free", "gain"],
                   same_terms_verified=bool(table.loc["ocp_stroke_budget", "verified"]
                                            and table.loc["ocp_free", "verified"]))
    return row


def _winch_rows(problem, dampings, accelerations) -> list[dict]:
    pend, lim, T = problem.pendulum, problem.limits, problem.horizon.duration
    rows = []
    for damping in dampings:
        for a_max in accelerations:
            run = simulate_heuristic_reference(
                pend.initial_state, T, *HEURISTIC_PHASES, g=pend.g, pull_speed=lim.pull_speed,
                let_speed=lim.let_speed, damping=damping, max_acceleration=a_max,
                t_eval=np.linspace(0.0, T, int(round(T / 1e-3)) + 1))
            energy = 0.5 * run.r**2 * run.omega**2 + pend.g * run.r * (1 - np.cos(run.theta))
            rows.append({"damping": damping, "max_acceleration": a_max,
                         "heuristic_gain": float(energy[-1] / pend.initial_energy),
                         "min_exact_tension": _least_tension(run, pend.g, a_max),
                         "success": run.success})
    return rows


def _least_tension(run, g: float, a_max: float) -> float:
    """Smallest ``g cos theta + r omega^2 - r''`` on the 1-ms samples, m/s^2; NaN for
    jumps of u (inf: the impulse of r'' is unbounded). ``r''`` is piecewise constant, so
    of the differences on either side of a sample one is exact (the other may straddle a
    corner of the trapezoid); the larger is taken."""
    if math.isinf(a_max):
        return float("nan")
    slope = np.diff(run.u) / np.diff(run.t)
    r_ddot = np.maximum(np.append(slope, slope[-1]), np.insert(slope, 0, slope[0]))
    return float(np.min(g * np.cos(run.theta) + run.r * run.omega**2 - r_ddot))


WINCH_FORMS = (("exact", True), ("without_a", False))
"""The tension bound of the winch's NLP: the rig's exact ``g cos theta + r omega^2 - a``, and
the ideal model's form without ``- a`` (what the ideal optimum bounds; the limit a_max -> inf
of the exact form is not the ideal optimum, since with r'' bounded a pull-in that
decelerates the cable tightens it)."""


def _winch_row(problem, method, ideal, ideal_wall: float, start, start_wall: float,
               a_max: float, form: str, exact: bool) -> dict:
    from ocp.winch import solve_winch

    log.info("bench_rig: winch a_max %g, tension %s", a_max, form)
    res = solve_winch(problem, a_max, method, start=(start.t, start.u), exact_tension=exact)
    return {"max_acceleration": a_max, "tension_form": form, "gain": res.resimulated_gain,
            "nlp_gain": res.gain, "gain_gap": res.gain_error, "status": res.status,
            "verified": res.verified,
            "below_ideal": 1.0 - res.resimulated_gain / ideal.resimulated_gain,
            "min_tension": res.min_tension,
            "min_tension_without_a": res.min_tension_without_acceleration,
            "max_violation": res.max_violation, "intervals": res.t.size - 1,
            "degree": method.degree, "iterations": res.iterations,
            "solve_s": res.solve_time_s, "start_s": start_wall, "ideal_s": ideal_wall,
            "time_ratio": (start_wall + res.solve_time_s) / ideal_wall,
            "stage": f"ocp.winch mesh stage, tension {form}"}


def _ideal_row(ideal, ideal_wall: float) -> dict:
    return {"max_acceleration": math.inf, "tension_form": "ideal", "gain": ideal.resimulated_gain,
            "nlp_gain": ideal.gain, "gain_gap": ideal.gain_error, "status": ideal.status,
            "verified": ideal.verified, "below_ideal": 0.0,
            "min_tension": float("nan"), "min_tension_without_a": ideal.verification.min_tension,
            "max_violation": ideal.verification.max_violation, "intervals": ideal.t.size - 1,
            "degree": ideal.method.degree, "iterations": ideal.iterations,
            "solve_s": ideal_wall, "start_s": 0.0, "ideal_s": ideal_wall, "time_ratio": 1.0,
            "stage": "ideal: ocp.solve (four stages), tension without r''"}


def _winch_solves(problem, method, ideal, ideal_wall: float, accelerations) -> list[dict]:
    """One row per a_max and tension form (the ideal optimum's row for inf); the winch's
    stage at :data:`ocp.winch.WINCH_DEGREE`, started as :func:`ocp.solve.solve` starts it
    (:func:`ocp.winch.start_problem`'s optimum); ``time_ratio`` is that start's and the
    stage's time over the ideal solve's, what ``ocp.solve`` spends with a finite a_max."""
    from ocp.winch import WINCH_DEGREE, start_problem

    winch_method = replace(method, degree=max(method.degree, WINCH_DEGREE))
    started = time.perf_counter()
    start = solve(start_problem(problem), method)
    start_wall = time.perf_counter() - started
    rows = []
    for a_max in accelerations:
        if math.isinf(a_max):
            rows.append(_ideal_row(ideal, ideal_wall))
            continue
        rows += [_winch_row(problem, winch_method, ideal, ideal_wall, start, start_wall,
                            a_max, form, exact) for form, exact in WINCH_FORMS]
    return rows


def _plot_damping(frame: pd.DataFrame, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    b = frame.damping.to_numpy()
    x = np.where(b > 0, b, 3e-4)  # b = 0 drawn at the left edge of the log axis
    ax.loglog(x, frame.gain, "o-", label="optimum for the rig (verified)")
    ax.loglog(x, frame.ideal_schedule_replayed, "s--", label="ideal optimum replayed")
    if "heuristic" in frame:
        ax.loglog(x, frame.heuristic, "^:", label="heuristic (paper's phases)")
        ax.loglog(x, frame.ocp_same_terms_budget, "v-.", label="OCP on the heuristic's terms")
    ax.set_xlabel("damping b, 1/s (b = 0 drawn at 3e-4)")
    ax.set_ylabel("E(T)/E(0)")
    ax.set_title("Default problem on a damped rig", fontsize=10)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _plot_winch(frame: pd.DataFrame, heuristic: pd.DataFrame, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (left, right) = plt.subplots(1, 2, figsize=(10, 4))
    ideal = frame[frame.tension_form == "ideal"]
    for form, label, style in (("exact", "exact tension g cos θ + r ω² − a ≥ 0", "o-"),
                               ("without_a", "ideal model's form g cos θ + r ω² ≥ 0", "s--")):
        part = frame[frame.tension_form == form].sort_values("max_acceleration")
        if len(part):
            left.semilogx(part.max_acceleration, part.gain, style, label=label)
    if len(ideal):
        best = float(ideal.gain.iloc[0])
        left.axhline(best, color="k", lw=0.8, label=f"ideal optimum {best:.6g}")
        left.axhspan(0.995 * best, best, color="0.85", label="within 0.5 % below it")
    left.set_xlabel("winch acceleration a_max, m/s^2")
    left.set_ylabel("E(T)/E(0), re-simulated")
    left.legend(fontsize=7)
    for damping, part in heuristic.groupby("damping"):
        a = part.max_acceleration.to_numpy()
        right.semilogx(np.where(np.isinf(a), 200.0, a), part.heuristic_gain, "o-",
                       label=f"heuristic, b = {damping:g} 1/s")
    right.set_xlabel("winch acceleration a_max, m/s^2 (inf drawn at 200)")
    right.set_ylabel("E(T)/E(0), trapezoidal impulses")
    right.legend(fontsize=8)
    fig.suptitle("Default problem with a winch of finite acceleration", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _markdown(title: str, tables: list[tuple[str, pd.DataFrame]], command: str) -> str:
    lines = [f"# {title}", "", f"Generated by `{command}` (benchmarks/bench_rig.py).", ""]
    for heading, frame in tables:
        lines += [f"## {heading}", "", "| " + " | ".join(map(str, frame.columns)) + " |",
                  "|" + "---|" * len(frame.columns)]
        lines += ["| " + " | ".join(_cell(v) for v in row) + " |"
                  for row in frame.itertuples(index=False)]
        lines.append("")
    return "\n".join(lines)


def _cell(value) -> str:
    if isinstance(value, float):
        return f"{value:.6g}"
    return str(value)


def run_damping(out: Path) -> list[dict]:
    """The damping part: tables, figure, and rows with the benchmark columns."""
    problem, method = load_config(EXAMPLE_CONFIG)
    ideal = solve(problem, method)
    rows = []
    for damping in DAMPINGS:
        log.info("bench_rig: damping %g", damping)
        rows.append(_damping_row(problem, method, ideal, damping,
                                 compare=damping in COMPARE_DAMPINGS))
    frame = pd.DataFrame(rows)
    write_csv(out / "rig_damping.csv", frame)
    _plot_damping(frame, out / "rig_damping.png")
    write_text(out / "rig_damping.md", _markdown(
        "The default problem on a damped rig", [("Gain against the damping b", frame)],
        "python -m benchmarks.bench_rig --part damping"))
    return [{"case": "rig_damping", "tool": "poe-ocp solve, damped rig", "size": 400,
             "wall_s": r["solve_s"], "iterations": r["arcs"],
             "result": f"b={r['damping']:g} gain={r['gain']:.6g} verified={r['verified']} "
                       f"agreement={r['certificate_agreement']:.3g}",
             "result_check": _tension_check(r["min_tension"])} for r in rows]


SAME_TERMS = ((10.0, 0.0), (10.0, 0.003))
"""(a_max m/s^2, damping 1/s) at which the heuristic's trapezoids meet the winch's OCP on
the heuristic's own descent (``--part winch-terms``)."""


def run_winch(out: Path, accelerations=WINCH_ACCELERATIONS) -> list[dict]:
    """The winch part for ``accelerations``: their rows replace those in rig_winch.csv
    (so that the table can be built in runs of a few minutes each), then the tables and the
    figure are drawn from the files; returns this run's rows with the benchmark columns."""
    problem, method = load_config(EXAMPLE_CONFIG)
    started = time.perf_counter()
    ideal = solve(problem, method)
    ideal_wall = time.perf_counter() - started
    fresh = pd.DataFrame(_winch_solves(problem, method, ideal, ideal_wall, accelerations))
    path = out / "rig_winch.csv"
    if path.is_file():
        old = pd.read_csv(path)
        old = old[~old.max_acceleration.isin(fresh.max_acceleration)]
        fresh_all = pd.concat([old, fresh], ignore_index=True)
    else:
        fresh_all = fresh
    write_csv(path, fresh_all.sort_values(["max_acceleration", "tension_form"],
                                          ignore_index=True))
    heuristic = pd.DataFrame(_winch_rows(problem, (0.0, 0.003), WINCH_ACCELERATIONS))
    write_csv(out / "rig_heuristic_winch.csv", heuristic)
    write_winch_tables(out)
    return [{"case": "rig_winch", "tool": r["stage"], "size": 400, "wall_s": r["solve_s"],
             "iterations": r["iterations"],
             "result": f"a_max={r['max_acceleration']:g} gain={r['gain']:.6g} "
                       f"below_ideal={r['below_ideal']:.4f} verified={r['verified']} "
                       f"time_ratio={r['time_ratio']:.2f}",
             "result_check": _tension_check(r["min_tension"] if r["tension_form"] == "exact"
                                            else r["min_tension_without_a"])}
            for r in fresh.to_dict("records")]


def run_winch_terms(out: Path) -> pd.DataFrame:
    """The heuristic with trapezoidal impulses against the winch's OCP on its terms: for
    each of :data:`SAME_TERMS`, :func:`ocp.solve.solve` (the winch's dispatch: the ideal
    start, then :mod:`ocp.winch`'s stage, exact tension) on the same rig (a_max and
    damping) with the heuristic's own descent ``r(T) - r(0)`` as its final length and the
    heuristic's cable travel ``∫|u| dt`` as its stroke budget."""
    problem, method = load_config(EXAMPLE_CONFIG)
    pend, lim, T = problem.pendulum, problem.limits, problem.horizon.duration
    rows = []
    for a_max, damping in SAME_TERMS:
        run = simulate_heuristic_reference(
            pend.initial_state, T, *HEURISTIC_PHASES, g=pend.g, pull_speed=lim.pull_speed,
            let_speed=lim.let_speed, damping=damping, max_acceleration=a_max,
            t_eval=np.linspace(0.0, T, int(round(T / 1e-3)) + 1))
        energy = 0.5 * run.r**2 * run.omega**2 + pend.g * run.r * (1 - np.cos(run.theta))
        rate = float(run.r[-1] - run.r[0]) / T
        stroke = float(np.trapezoid(np.abs(run.u), run.t))
        rig = replace(_with_damping(problem, damping),
                      limits=replace(lim, min_descent_rate=rate, max_descent_rate=rate,
                                     stroke=stroke, max_acceleration=a_max))
        log.info("bench_rig: same terms a_max %g, b %g", a_max, damping)
        started = time.perf_counter()
        res = solve(rig, method)
        rows.append({"max_acceleration": a_max, "damping": damping,
                     "heuristic_gain": float(energy[-1] / pend.initial_energy),
                     "heuristic_min_exact_tension": _least_tension(run, pend.g, a_max),
                     "heuristic_stroke": stroke, "descent_rate": rate,
                     "ocp_gain": res.resimulated_gain, "ocp_verified": res.verified,
                     "ocp_gain_gap": res.gain_error,
                     "ocp_min_exact_tension": res.verification.min_tension,
                     "ocp_stroke": res.verification.stroke_used,
                     "ocp_final_length": float(res.verification.trajectory.r[-1]),
                     "heuristic_final_length": float(run.r[-1]),
                     "ocp_status": res.status, "solve_s": time.perf_counter() - started})
    frame = pd.DataFrame(rows)
    write_csv(out / "rig_winch_same_terms.csv", frame)
    write_winch_tables(out)
    return frame


TIMED_ACCELERATIONS = (5.0, 10.0, 20.0, 50.0)
"""a_max (m/s^2) of ``--part timing``."""


SWITCHING_ACCELERATIONS = (5.0, 10.0, 50.0)
"""a_max (m/s^2) of ``--part winch-switching``."""


def run_winch_switching(out: Path, accelerations=SWITCHING_ACCELERATIONS) -> pd.DataFrame:
    """The winch's switching-time stage against its mesh stage on the default problem: for
    each a_max, the mesh stage as :func:`ocp.winch.winch_optimum` runs it (from
    :func:`ocp.winch.start_problem`'s optimum), then :func:`ocp.winch_arcs.
    solve_winch_switching` from it and its certificate; both gains the DOP853
    re-simulation's, the stage's CPU time (``time.process_time``); writes
    rig_winch_switching.csv."""
    from ocp.winch import WINCH_DEGREE, solve_winch, start_problem
    from ocp.winch_arcs import solve_winch_switching
    from ocp.winch_certificate import certify_winch

    problem, method = load_config(EXAMPLE_CONFIG)
    winch_method = replace(method, degree=max(method.degree, WINCH_DEGREE))
    rows = []
    for a_max in accelerations:
        rig = replace(problem, limits=replace(problem.limits, max_acceleration=a_max))
        ideal = solve(start_problem(rig), method)
        mesh = solve_winch(rig, a_max, winch_method, start=(ideal.t, ideal.u))
        cpu = time.process_time()
        stage = solve_winch_switching(rig, a_max, mesh.t, mesh.a, mesh.x)
        cpu = time.process_time() - cpu
        found, m = stage.result, stage.multipliers
        cert = certify_winch(rig, found.t, found.u, found.a, m["final"], m["times"],
                             m["jumps"], m["rows"])
        rows.append({"max_acceleration": a_max, "mesh_gain": mesh.resimulated_gain,
                     "mesh_verified": mesh.verified, "stage_gain": found.resimulated_gain,
                     "stage_nlp_gain": found.gain, "stage_verified": found.verified,
                     "kept": found.verified and found.resimulated_gain >= mesh.resimulated_gain,
                     "arcs": found.a.size, "iterations": found.iterations, "stage_cpu_s": cpu,
                     "min_tension": found.min_tension, **cert.summary()})
        log.info("bench_rig: winch switching a_max %g: %s", a_max, rows[-1])
    frame = pd.DataFrame(rows)
    write_csv(out / "rig_winch_switching.csv", frame)
    return frame


def _timed_solve(problem, method) -> tuple:
    wall, cpu = time.perf_counter(), time.process_time()
    res = solve(problem, method)
    return res, time.perf_counter() - wall, time.process_time() - cpu


def run_timing(out: Path, accelerations=TIMED_ACCELERATIONS) -> pd.DataFrame:
    """For each a_max, the ideal solve and :func:`ocp.solve.solve` with that a_max (its
    ideal start and the winch's stage) back to back, so that both run under the same load:
    wall and CPU time (``time.process_time``, which the other jobs of a shared machine do
    not inflate), and their ratios; writes rig_winch_timing.csv. A short
    solve first warms the compiled kernels."""
    problem, method = load_config(EXAMPLE_CONFIG)
    solve(replace(problem, horizon=replace(problem.horizon, duration=10.0)),
          replace(method, intervals=60))
    rows = []
    for a_max in accelerations:
        load = os.getloadavg()[0]
        ideal, ideal_wall, ideal_cpu = _timed_solve(problem, method)
        rig = replace(problem, limits=replace(problem.limits, max_acceleration=a_max))
        winch, wall, cpu = _timed_solve(rig, method)
        rows.append({"max_acceleration": a_max, "intervals": method.intervals,
                     "ideal_gain": ideal.resimulated_gain, "ideal_wall_s": ideal_wall,
                     "ideal_cpu_s": ideal_cpu, "winch_gain": winch.resimulated_gain,
                     "winch_verified": winch.verified, "winch_wall_s": wall,
                     "winch_cpu_s": cpu, "wall_ratio": wall / ideal_wall,
                     "cpu_ratio": cpu / ideal_cpu, "load": load})
        log.info("bench_rig: timing a_max %g: %s", a_max, rows[-1])
    frame = pd.DataFrame(rows)
    write_csv(out / "rig_winch_timing.csv", frame)
    return frame


def write_winch_tables(out: Path) -> None:
    """rig_winch.md and rig_winch.png from the CSV files of the winch part (no physics)."""
    frame = pd.read_csv(out / "rig_winch.csv")
    heuristic = pd.read_csv(out / "rig_heuristic_winch.csv")
    tables = [("OCP gain against a_max (exact tension, and the ideal model's form without "
               "- a)", frame), ("The heuristic with trapezoidal impulses", heuristic)]
    terms = out / "rig_winch_same_terms.csv"
    if terms.is_file():
        tables.append(("The heuristic against the winch's OCP on its descent and its stroke",
                       pd.read_csv(terms)))
    _plot_winch(frame, heuristic, out / "rig_winch.png")
    write_text(out / "rig_winch.md", _markdown(
        "The default problem with a winch of finite acceleration", tables,
        "python -m benchmarks.bench_rig --part winch [--accelerations A,B] and "
        "--part winch-terms"))


HILL_DAMPINGS = (0.01,)
"""Dampings b (1/s) whose optimum is placed on the damped Hill chart (``--part hill``)."""

HILL_MIN_RATIO = 1.2
"""Lowest Omega/omega0 searched for the damped optimum's modulation: below it lies the
slow drift of its length (measured at b = 0.01 1/s: the search from 0.5 ends on 0.5, the
edge), above it the pumping at about twice the swing's frequency (tongue 1, tip at 2)."""


def run_hill(out: Path) -> pd.DataFrame:
    """The damped optimum's forcing on the damped chart: for each b of
    :data:`HILL_DAMPINGS`, the optimum for that rig, its dominant modulation (Ω/ω0, ε) at
    its mean length, the chart's damping ratio ``zeta = b / (2 ω0)``, and whether the
    point lies in a tongue of the damped and of the undamped chart; writes rig_hill.csv
    and rig_hill.png (:func:`study.charting.chart` with ``zeta``)."""
    import matplotlib

    matplotlib.use("Agg")
    from models.hill import hill_is_stable, hill_multipliers
    from models.swing import place_forcing_at_swing
    from study.charting import chart

    problem, method = load_config(EXAMPLE_CONFIG)
    g, rows, figure = problem.pendulum.g, [], None
    for damping in HILL_DAMPINGS:
        best = solve(_with_damping(problem, damping), method)
        dense = best.sample(0.01)
        t, r = dense.t.to_numpy(), dense.r.to_numpy()
        # above the slow drift of the length (pull in, then let out): the pumping harmonic
        at = place_forcing_at_swing(t, dense.theta.to_numpy(), r, g=g, min_ratio=HILL_MIN_RATIO)
        mean_length = float(np.mean(r))
        zeta = damping / (2.0 * math.sqrt(g / mean_length))
        lam = hill_multipliers(at.omega_ratio, at.epsilon, zeta=zeta)
        rows.append({"damping": damping, "gain": best.resimulated_gain,
                     "verified": best.verified, "mean_length": mean_length, "zeta": zeta,
                     "omega_ratio": at.omega_ratio, "epsilon": at.epsilon,
                     "omega_ratio_swing": at.omega_ratio / at.swing_ratio,
                     "unstable_damped": not bool(hill_is_stable(at.omega_ratio, at.epsilon,
                                                                zeta=zeta)),
                     "unstable_undamped": not bool(hill_is_stable(at.omega_ratio, at.epsilon)),
                     "growth_per_period": float(np.abs(lam).max())})
        # with the lifted tip of tongue 1 (first order: 3 eps > 4 zeta at Omega = 2 omega0,
        # Landau & Lifshitz §27) as a reference marker, so that the zoom shows the lift
        placed = pd.DataFrame({"label": [f"optimum, b = {damping:g} 1/s",
                                         "damped tip, first order ε = 4ζ/3"],
                               "omega_ratio": [at.omega_ratio, 2.0],
                               "epsilon": [at.epsilon, 4.0 * zeta / 3.0],
                               "amplitude": [at.amplitude, math.nan],
                               "swing_ratio": [at.swing_ratio, math.nan]})
        figure = chart(placed, length=mean_length, g=g, zeta=zeta)
        figure.suptitle(f"Damped chart: ζ = {zeta:.3g} (b = {damping:g} 1/s at the mean "
                        f"length {mean_length:.3g} m), shaded where |tr M| > 1 + det M; "
                        f"curves: the undamped tongues", fontsize=10)
    frame = pd.DataFrame(rows)
    write_csv(out / "rig_hill.csv", frame)
    figure.savefig(out / "rig_hill.png", dpi=120)
    return frame


def where_taut(a_max: float = 10.0) -> dict:
    """Where the winch's optimum keeps the cable taut only through r'': on the default
    problem at ``a_max``, the least ``g cos theta + r omega^2`` (the ideal model's tension)
    on its re-simulation, how long it is negative, and the largest a = r'' there."""
    from ocp.winch import WINCH_DEGREE, solve_winch, start_problem

    problem, method = load_config(EXAMPLE_CONFIG)
    start = solve(start_problem(problem), method)
    res = solve_winch(problem, a_max, replace(method, degree=max(method.degree, WINCH_DEGREE)),
                      start=(start.t, start.u))
    traj, g = res.trajectory, problem.pendulum.g
    without = g * np.cos(traj.theta) + traj.r * traj.omega**2
    which = np.clip(np.searchsorted(res.t, traj.t, side="right") - 1, 0, res.a.size - 1)
    below = without < 0
    return {"max_acceleration": a_max, "gain": res.resimulated_gain,
            "least_g_cos_plus_r_omega2": float(without.min()),
            "seconds_below_zero": float(below.mean() * problem.horizon.duration),
            "largest_a_there": float(res.a[which[below]].max()) if below.any() else math.nan,
            "max_abs_theta": float(np.abs(traj.theta).max())}


def _tension_check(least: float) -> str:
    verdict = "PASS" if least >= -1e-6 else "FAIL"
    return f"min_tension={least:.2g} ({verdict} >= -1e-6)"


QUICK_ACCELERATIONS = (50.0, math.inf)
"""a_max of a ``--quick`` run of :mod:`benchmarks.run` (the winch part only)."""


def run(quick: bool = False, out: Path | None = None, part: str = "all") -> list[dict]:
    """Every part (or one), written into ``out`` (default ``results/bench``), with the
    benchmark rows of the damping and winch parts; ``quick`` (from :mod:`benchmarks.run`):
    the winch part at :data:`QUICK_ACCELERATIONS` only, into ``results/bench/quick``."""
    out = Path(out or (OUT / "quick" if quick else OUT))
    out.mkdir(parents=True, exist_ok=True)
    if quick:
        return run_winch(out, QUICK_ACCELERATIONS)
    rows = run_damping(out) if part in ("all", "damping") else []
    rows += run_winch(out) if part in ("all", "winch") else []
    if part == "all":
        run_winch_terms(out)
        run_hill(out)
    return rows


def main() -> None:
    """Command line: ``--part`` and ``--out``."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--part", choices=("all", "damping", "winch", "winch-terms", "hill",
                                           "where-taut", "tables", "timing",
                                           "winch-switching"), default="all")
    parser.add_argument("--accelerations", default=None,
                        help="comma-separated a_max (m/s^2, inf allowed) of --part winch")
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    if args.part == "where-taut":
        print(where_taut())
        return
    out = Path(args.out or OUT)
    if args.part == "timing":
        out.mkdir(parents=True, exist_ok=True)
        print(run_timing(out).to_string())
        return
    if args.part == "tables":
        write_winch_tables(out)
        return
    if args.part == "winch-terms":
        print(run_winch_terms(out).to_string())
        return
    if args.part == "hill":
        print(run_hill(out).to_string())
        return
    if args.part == "winch-switching":
        out.mkdir(parents=True, exist_ok=True)
        print(run_winch_switching(out).to_string())
        return
    if args.part == "winch" and args.accelerations:
        out.mkdir(parents=True, exist_ok=True)
        picked = tuple(float(v) for v in args.accelerations.split(","))
        for row in run_winch(out, picked):
            print(row["result"], row["result_check"])
        return
    for row in run(out=args.out, part=args.part):
        print(row["result"], row["result_check"])


if __name__ == "__main__":
    main()
