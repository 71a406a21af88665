"""``run_ocp.py`` with no subcommand (or ``all``): the whole study into results/.

The paper's scenarios, the default OCP with its comparison and mesh refinement, an
animation of the optimum beside the heuristic (``animate``, after ``solve``), the stability
charts with every studied forcing placed on them (at Omega/omega0 and at the swing's own
frequency) and the finite-amplitude tongues, a trade-off sweep over stroke budget and
descent rate, Poe's full-scale descent, and results/REPORT.md.

Every part's checks (:func:`check` of each command: its options, its configuration, its
output folder) run before the first part starts, so that bad input is refused before any
work. The study folder is locked for the whole run; each part writes its own folder whole
(:mod:`study.folders`).
"""

from __future__ import annotations

import argparse
import importlib
import logging
import tempfile
import time
from pathlib import Path

import pandas as pd

from models.checks import InputError, check_int_range
from study.commands import HELP, announce_compile
from study.config import EXAMPLE_CONFIG
from study.folders import FolderBusy, FolderLock, lock_holder
from study.io import prepare_out_dir, write_csv, write_text

__all__ = ["add_parser", "check", "run", "PARTS"]

log = logging.getLogger(__name__)

PARTS = ("paper", "solve", "animate", "mathieu", "sweep", "poe")

DEFAULT_SWEEP = (("limits.stroke", "2,4,8,16,inf"), ("limits.min_descent_rate", "0,0.02"))
"""The trade-off sweep of the default study: the default problem over stroke budgets (m)
and minimum descent rates (m/s)."""


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register the ``all`` subcommand (the default)."""
    parser = subparsers.add_parser(
        "all", help=HELP["all"],
        description="Run every part of the study and write results/REPORT.md.")
    parser.add_argument("--out", default="results", help="output folder")
    parser.add_argument("--grid", type=int, default=21, help="energy-map phases per axis")
    parser.add_argument("--resolution", type=int, default=200, help="chart points per axis")
    parser.add_argument("--skip", action="append", default=[], choices=PARTS,
                        help="leave a part out (repeatable)")
    parser.add_argument("--force", action="store_true",
                        help="solve everything again, the sweep's cached cases included")
    return parser


def _forcings(out: Path) -> pd.DataFrame:
    """Each studied forcing at its dominant modulation frequency and depth, with its
    swing's amplitude and own frequency (:func:`models.swing.place_forcing_at_swing`)."""
    from models.checks import InputError
    from models.hill import place_forcing
    from models.swing import place_forcing_at_swing

    curves = []
    table = out / "solve" / "comparison_trajectories.csv"
    if table.is_file():
        frame = pd.read_csv(table)
        names = {"heuristic": "heuristic (0.05, 0.95), 60 s", "ocp_stroke_budget":
                 "OCP, heuristic's stroke budget", "ocp_free": "OCP, no stroke budget"}
        curves += [(label, frame[frame.forcing == forcing]) for forcing, label in names.items()]
    runs = out / "paper" / "impulses.csv"
    if runs.is_file():
        frame = pd.read_csv(runs)
        curves.append(("paper heuristic (0.05, 0.95), 300 s",
                       frame[(frame.p_pull == 0.05) & (frame.p_let == 0.95)]))
    rows = []
    for label, curve in curves:
        if len(curve) <= 8:
            continue
        t, theta, r = curve.t.to_numpy(), curve.theta.to_numpy(), curve.r.to_numpy()
        try:
            placed = place_forcing_at_swing(t, theta, r)
        except InputError:  # too few half swings (e.g. over the top): small-angle only
            rows.append((label, *place_forcing(t, r), *[float("nan")] * 3))
            continue
        rows.append((label, placed.omega_ratio, placed.epsilon, placed.amplitude,
                     placed.swing_ratio, placed.measured_swing_ratio))
    return pd.DataFrame(rows, columns=["label", "omega_ratio", "epsilon", "amplitude",
                                       "swing_ratio", "measured_swing_ratio"])


def _part_argv(part: str, args: argparse.Namespace, out: Path,
               forcings: Path | None = None) -> list[str]:
    quiet = ["--quiet"] if args.quiet else []
    if part == "paper":
        return ["paper", "--out", str(out / "paper"), "--grid", str(args.grid), *quiet]
    if part == "solve":
        return ["solve", "--config", str(EXAMPLE_CONFIG), "--out", str(out / "solve"),
                "--refine", *quiet]
    if part == "animate":
        return ["animate", "--solution", str(out / "solve"), "--out", str(out / "animate"),
                *quiet]
    if part == "mathieu":
        argv = ["mathieu", "--out", str(out / "mathieu"), "--resolution", str(args.resolution)]
        return argv + (["--forcings", str(forcings)] if forcings else []) + quiet
    if part == "sweep":
        varied = [arg for key, values in DEFAULT_SWEEP for arg in ("--vary", f"{key}={values}")]
        force = ["--force"] if args.force else []
        return ["sweep", "--config", str(EXAMPLE_CONFIG), *varied, "--out", str(out / "sweep"),
                *force, *quiet]
    return ["poe", "--out", str(out / "poe"), *quiet]


def check(args: argparse.Namespace) -> list[str]:
    """Every part's checks, before any part runs; returns the parts to run."""
    from study.cli import build_parser

    check_int_range("--grid", args.grid, 2)
    check_int_range("--resolution", args.resolution, 2)
    if Path(args.out).exists() and not Path(args.out).is_dir():
        raise InputError(f"--out must be a folder, but {args.out!r} is a file")
    holder = lock_holder(args.out)
    if holder is not None:
        raise FolderBusy.held_by(args.out, holder)
    parts = [p for p in PARTS if p not in args.skip]
    missing = [p for p in parts if importlib.util.find_spec(f"study.commands.{p}") is None]
    if missing:
        raise InputError(f"part(s) not available in this version: {', '.join(missing)}")
    parser = build_parser()
    for part in parts:
        part_args = parser.parse_args(_part_argv(part, args, Path(args.out)))
        module = importlib.import_module(f"study.commands.{part}")
        if part == "animate" and "solve" in parts:  # the solve part writes what it reads
            module.check(part_args, solution_pending=True)
        else:
            module.check(part_args)
    return parts


def run(args: argparse.Namespace) -> int:
    """Run every part of the study into ``--out`` and write REPORT.md.

    Returns 0, or the worst status of a part (the study goes on past a failed part)."""
    from models.fastsim import KERNEL_MODULES
    from study.announce import announce_study
    from study.cli import build_parser
    from study.report import build_report

    parts = check(args)
    log.info(announce_study(parts, args))
    announce_compile(KERNEL_MODULES)
    out = prepare_out_dir(args.out)
    parser = build_parser()
    started, status, codes = time.perf_counter(), 0, {}
    with FolderLock(out), tempfile.TemporaryDirectory(prefix="poe-ocp-study-") as scratch:
        for part in parts:
            if part == "animate" and codes.get("solve", 0):
                log.warning("== animate == skipped: the solve part failed, so its folder "
                            "holds the previous optimum")
                continue
            log.info("== %s ==", part)
            forcings = None
            if part == "mathieu":
                table = _forcings(out)
                if len(table):
                    forcings = write_csv(Path(scratch) / "forcings.csv", table)
            part_args = parser.parse_args(_part_argv(part, args, out, forcings))
            code = codes[part] = int(part_args.run(part_args) or 0)
            if code:
                log.error("part %s exited with status %d; the study goes on", part, code)
                status = max(status, code)
        wall = time.perf_counter() - started
        write_text(out / "REPORT.md", build_report(out, wall))
    log.info("wrote %s in %.0f s", out / "REPORT.md", wall)
    return status
