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
- ``poe_summary.json``: initial state, rates, answers, timings, the heuristic's scaling, the
  over-the-top rule, and every periodic-OCP cell's solver status.

Exit 0, or 1 if a periodic-OCP cell, a direct run or a slow flow failed (all files are
written all the same, the statuses in the summary). Bad input: exit 2 before any work.
"""

from __future__ import annotations

import argparse
import logging
import math
import time

import numpy as np
import pandas as pd

from models.checks import InputError, check_angle, check_int_range, check_positive
from models.dynamics import cartesian
from models.poe import PoeScenario, free_period
from ocp.figures.poe import descent_figure, periodic_figure
from ocp.io import prepare_out_dir, save_figure, write_csv, write_json
from ocp.poe import run_poe, study_summary

__all__ = ["add_parser", "run", "scenario_from_args"]

log = logging.getLogger(__name__)

_MIN_STEPS_PER_PERIOD = 200  # RK4 at fixed step: keep it well resolved


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register the ``poe`` subcommand."""
    parser = subparsers.add_parser(
        "poe", help="Poe's scythe at full scale: days-long descent, three forcings",
        description="The cable lengthens from --start-length to --end-length over --days "
        "from a swing released at --theta, under uniform lengthening, the paper's impulse "
        "heuristic scaled to the slow descent, and the per-swing optimum of a periodic OCP; "
        "direct simulation of the whole descent against a slow-flow prediction.")
    parser.add_argument("--out", default="results/poe", help="output folder")
    parser.add_argument("--days", type=float, default=2.5, help="duration of the descent, d")
    parser.add_argument("--theta", type=float, default=0.05, help="initial angle, rad")
    parser.add_argument("--start-length", type=float, default=1.0, help="initial length, m")
    parser.add_argument("--end-length", type=float, default=10.0,
                        help="length at the prisoner, m")
    parser.add_argument("--dt", type=float, default=1e-3, help="RK4 step, s")
    parser.add_argument("--rows", type=int, default=2000,
                        help="at most this many rows per forcing in poe_direct.csv")
    parser.add_argument("--descents", type=int, default=5,
                        help="descents per swing in the gain tables (>= 2)")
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
    return PoeScenario(start_length=start, end_length=end, days=days, theta0=theta, dt=dt)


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
    started = time.perf_counter()
    scenario = scenario_from_args(args)
    out = prepare_out_dir(args.out)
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
        direct, slowflow, study.agreement_frame(args.rows), answers,
        caption))
    save_figure(out / "poe_periodic.png", periodic_figure(study.exponent_frame(),
                                                          study.swing_frame(), caption))
    summary["timings_s"]["total_s"] = time.perf_counter() - started
    write_json(out / "poe_summary.json", summary)
    for name, answer in answers.items():
        log.info("poe: %-9s %s", name, answer["direct_message"])
    if not study.success:
        log.warning("poe: a periodic-OCP cell, a direct run or a slow flow failed (see "
                    "poe_summary.json)")
        return 1
    log.info("poe: done in %.1f s", summary["timings_s"]["total_s"])
    return 0
