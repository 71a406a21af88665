"""``run_ocp.py poe``: Poe's scythe at full scale (issue 7).

Writes into ``--out`` (default ``results/poe``):

- ``poe_direct.csv``: ``forcing, t (s), r (m), amplitude (rad), reach (m)`` at the turning
  points of the direct simulation (every k-th, at most ``--rows`` per forcing, and the
  last); ``reach = r sin(min(amplitude, pi/2))`` is how far the scythe sweeps to either side;
- ``poe_slowflow.csv``: the same columns for the slow-flow predictions, plus the
  ``adiabatic`` (action invariant) and ``power_law`` (r^(-3/4)) references;
- ``poe_answers.csv``: per forcing, the amplitude at the prisoner and the over-the-top time,
  direct and predicted, and their largest relative difference;
- ``poe_tables.csv``: the per-swing gain and exponent tables (heuristic, optimum);
- ``poe_descent.png``, ``poe_periodic.png``;
- ``poe_summary.json``: initial state, rates, answers, the heuristic's scaling, the
  over-the-top rule, and every periodic-OCP cell's solver status;
- ``poe_timing.json``: the wall times (of the study's stages and of each periodic-OCP cell).

Exit 0, or 1 if a periodic-OCP cell, a direct run or a slow flow failed (all files are
written all the same, the statuses in the summary). Bad input: exit 2 before any work
(:func:`check`: the options, the swing, the simulation's size and memory, the folder). The
folder is written whole and swapped in (:mod:`study.folders`).
"""

from __future__ import annotations

import argparse
import logging
import math
import time

import numpy as np
import pandas as pd

from models.checks import InputError, check_angle, check_int_range, check_memory, check_positive
from models.dynamics import cartesian
from models.poe import PoeScenario, free_period
from ocp.problem import check_initial_swing
from study.commands import announce_compile, command_parser
from study.folders import ResultFolder, check_out_dir
from study.io import save_figure, split_timings, write_csv, write_json

__all__ = ["add_parser", "check", "run", "scenario_from_args", "MAX_RK4_STEPS"]

log = logging.getLogger(__name__)

SIGNATURE = ("poe_summary.json",)

_MIN_STEPS_PER_PERIOD = 200  # RK4 at fixed step: keep it well resolved

MAX_RK4_STEPS = 10**10
"""Most RK4 steps per forcing of the direct simulation (about 20 minutes on one core; the
default descent is 2.2e8 steps)."""

_BYTES_PER_TURN = 3 * 3 * 8 * 2  # t, r, amplitude for three forcings, and the tables made


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register the ``poe`` subcommand."""
    parser = command_parser(
        subparsers, "poe",
        "The cable lengthens from --start-length to --end-length over --days "
        "from a swing released at --theta, under uniform lengthening, the paper's impulse "
        "heuristic scaled to the slow descent, and the per-swing optimum of a periodic OCP; "
        "direct simulation of the whole descent against a slow-flow prediction.")
    parser.add_argument("--days", type=float, default=2.5, help="duration of the descent, d")
    parser.add_argument("--theta", type=float, default=0.05, help="initial angle, rad")
    parser.add_argument("--start-length", type=float, default=1.0, help="initial length, m")
    parser.add_argument("--end-length", type=float, default=10.0,
                        help="length at the prisoner, m")
    parser.add_argument("--dt", type=float, default=1e-3, help="RK4 step, s")
    parser.add_argument("--rows", type=int, default=2000,
                        help="at most this many rows per forcing in poe_direct.csv")
    parser.add_argument("--descents", type=int, default=5,
                        help="descents per swing in the gain tables (2 to 20)")
    return parser


def scenario_from_args(args: argparse.Namespace) -> PoeScenario:
    """Check every option (naming it) and build the scenario."""
    start = check_positive("--start-length", args.start_length)
    end = check_positive("--end-length", args.end_length)
    if not end > start:
        raise InputError(f"--end-length must exceed --start-length = {start!r} m, got {end!r}")
    days = check_positive("--days", args.days)
    theta = check_angle("--theta", args.theta)
    if theta == 0.0 or abs(theta) == math.pi:
        raise InputError(f"--theta must not be 0 or pi (no swing to follow), got {theta!r}")
    dt = check_positive("--dt", args.dt)
    period = float(free_period(theta, start))
    if dt > period / _MIN_STEPS_PER_PERIOD:
        raise InputError(f"--dt must be at most 1/{_MIN_STEPS_PER_PERIOD} of the initial "
                         f"period ({period / _MIN_STEPS_PER_PERIOD:.3g} s), got {dt!r}")
    check_int_range("--rows", args.rows, 2)
    check_int_range("--descents", args.descents, 2, 20)
    scenario = PoeScenario(start_length=start, end_length=end, days=days, theta0=theta, dt=dt)
    check_initial_swing(theta, 0.0, start, scenario.g, {
        "theta": "--theta", "omega": "omega(0)", "length": "--start-length", "g": "g"})
    if scenario.n_steps > MAX_RK4_STEPS:
        raise InputError(f"--days {days!r} at --dt {dt!r} s is {scenario.n_steps:.3g} RK4 steps "
                         f"per forcing, more than the {MAX_RK4_STEPS:.0e} this tool runs "
                         f"(hours); shorten the descent or lengthen the step")
    turns = 2.0 * scenario.duration / (2.0 * math.pi * math.sqrt(start / scenario.g))
    check_memory("--days", days, _BYTES_PER_TURN * turns, "the turning points of the descent")
    return scenario


def check(args: argparse.Namespace) -> PoeScenario:
    """Every check before any work: the options and the output folder."""
    scenario = scenario_from_args(args)
    check_out_dir(args.out, "poe", signature=SIGNATURE)
    return scenario


def _answers_frame(answers: dict) -> pd.DataFrame:
    keys = ("amplitude_at_prisoner_rad", "over_the_top", "over_the_top_time_h",
            "over_the_top_length_m", "slowflow_amplitude_at_prisoner_rad",
            "slowflow_over_the_top_time_h", "slowflow_max_relative_error")
    return pd.DataFrame([{"forcing": name, **{k: a[k] for k in keys}}
                         for name, a in answers.items()])


def _direct_frame(study, rows: int) -> pd.DataFrame:
    """The direct runs' turning points with the swing's horizontal reach, m (beyond 90
    degrees the mass passes r from the vertical on its way up)."""
    direct = study.direct_frame(rows)
    reach, _ = cartesian(np.minimum(direct["amplitude"], 0.5 * math.pi), direct["r"])
    return direct.assign(reach=reach)


def run(args: argparse.Namespace) -> int:
    """Run the study, write data, figures and summary; 0 if everything succeeded."""
    from study.figures.poe import descent_figure, periodic_figure
    from study.poe import run_poe, study_summary

    started = time.perf_counter()
    scenario = check(args)
    announce_compile(("models.fastsim", "models.poe"))
    with ResultFolder(args.out, "poe", signature=SIGNATURE) as folder:
        out = folder.path
        log.info("poe: %g -> %g m over %g d (%.3g m/s), theta(0) = %g rad, %d RK4 steps per "
                 "forcing", scenario.start_length, scenario.end_length, scenario.days,
                 scenario.rate, scenario.theta0, scenario.n_steps)
        study = run_poe(scenario, n_descents=args.descents, progress=not args.quiet)
        summary = study_summary(study)
        answers = summary["answers"]
        direct = _direct_frame(study, args.rows)
        write_csv(out / "poe_direct.csv", direct)
        slowflow = study.slowflow_frame()
        write_csv(out / "poe_slowflow.csv", slowflow)
        write_csv(out / "poe_answers.csv", _answers_frame(answers))
        write_csv(out / "poe_tables.csv", study.exponent_frame())
        caption = scenario.caption()
        save_figure(out / "poe_descent.png", descent_figure(
            direct, slowflow, study.agreement_frame(args.rows), answers, caption))
        save_figure(out / "poe_periodic.png", periodic_figure(study.exponent_frame(),
                                                              study.swing_frame(), caption))
        summary["timings_s"]["total_s"] = time.perf_counter() - started
        stable, timing = split_timings(summary)
        write_json(out / "poe_summary.json", stable)
        write_json(out / "poe_timing.json", timing)
    for name, answer in answers.items():
        log.info("poe: %-9s %s", name, answer["direct_message"])
    if not study.success:
        log.warning("poe: a periodic-OCP cell, a direct run or a slow flow failed (see "
                    "poe_summary.json)")
        return 1
    log.info("poe: done in %.1f s", summary["timings_s"]["total_s"])
    return 0
