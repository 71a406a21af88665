"""``run_ocp.py robust``: a law designed on the model, played on rigs that are not (issue 22).

Solves the configuration's optimum, builds the feedback law from it
(:func:`ocp.policy.policy_from_result`), draws ``--rigs`` rigs around the nominal one
(:mod:`study.robust`), plays ``open_loop``, ``feedback`` and ``heuristic`` on every rig in
closed loop (:mod:`models.closed_loop`), solves each rig's own optimum for rigs 1 to
``--subset`` (and uses the nominal optimum for rig 0) and plays it as ``reoptimised``, and
replays every realised command with DOP853.

Writes into ``--out`` (default ``results/robust``):

- ``robust.csv``: one row per rig and law: ``rig, law, theta0, length, g, damping, drag,
  noise, delay, max_acceleration, gain, verified``, then ``reference_gain`` (the rig's own
  optimum, where solved), ``ratio``, ``replay_gain``, ``replay_error``, ``bounds_held``
  (speed and acceleration), ``length_held``,
  ``min_tension`` (``g cos θ + r ω²``, m/s²), ``min_tension_exact`` (``- r''`` included),
  ``min_length``, ``max_length``, ``max_abs_acceleration``, ``solve_status``;
- ``robust_arcs.csv``: ``rig, law, start, duration, u, a`` for every run: ``r'' = a`` on an
  arc and ``u`` the speed at its start, so that anyone can re-simulate it on that rig;
- ``robust_summary.json``: per law, median and 10th percentile of gain / the rig's own
  optimum on the subset, the nominal gain, counts of verified and slack runs;
- ``policy.csv``: the feedback law's table (:meth:`ocp.policy.FeedbackPolicy.to_frame`);
- ``robust.png``; ``robust_timing.json`` (wall times, untracked);
- ``cases/<key>.json``: every solve (nominal, designs, re-optimised rigs), keyed on the
  rig's full problem, the method and the code version (:mod:`study.cache`), so that a
  rerun on unchanged code solves nothing again (``--force``: solve all, cache unused).

Exit 0, or 1 if a solve failed or a gain did not re-simulate to 1e-6 within the speed and
acceleration bounds.
Bad input: exit 2 before any work.
"""

from __future__ import annotations

import argparse
import logging
import math
import time

from models.checks import InputError, check_int_range
from study import schema
from study.commands import announce_compile, command_parser
from study.config import EXAMPLE_CONFIG, load_config
from study.folders import ResultFolder, check_out_dir
from study.io import save_figure, split_timings, write_csv, write_json

__all__ = ["add_parser", "check", "run", "SIGNATURE"]

log = logging.getLogger(__name__)

SIGNATURE = (schema.ROBUST_SUMMARY,)

CACHE = "cases"
"""Subfolder of ``--out`` holding every solve of the study, keyed on the rig's problem, the
method and the code (:func:`study.robust.cached_solve`), carried from run to run."""

MIN_SUBSET = 20
"""The issue's smallest re-optimised subset; fewer are refused unless ``--subset`` says so."""


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register the ``robust`` subcommand."""
    parser = command_parser(
        subparsers, "robust",
        "Play the optimum's schedule, the feedback law built from it, the "
        "paper's heuristic and each rig's own optimum on rigs drawn around the nominal one "
        "(release angle, length, g, damping, drag, sensor noise, delay, winch acceleration), "
        "in closed loop, and replay every realised command with DOP853.",
        config="problem TOML (default: study/examples/default.toml)")
    parser.add_argument("--rigs", type=int, default=200, help="rigs drawn (rig 0 nominal)")
    parser.add_argument("--seed", type=int, default=2013, help="seed of the rigs and noise")
    parser.add_argument("--subset", type=int, default=24,
                        help="rigs 1..SUBSET get their own optimum solved (losses included)")
    parser.add_argument("--force", action="store_true",
                        help="solve every optimum again, ignoring (and not filling) the "
                             "cache in OUT/cases/")
    return parser


def check(args: argparse.Namespace):
    """Every check before any work: configuration, counts, output folder."""
    problem, method = load_config(args.config or EXAMPLE_CONFIG)
    rigs = check_int_range("--rigs", args.rigs, 2, 100_000)
    check_int_range("--seed", args.seed, 0)
    subset = check_int_range("--subset", args.subset, 1, rigs - 1)
    if problem.pendulum.omega != 0.0:
        raise InputError(f"pendulum.omega must be 0 for a rig released at rest, got "
                         f"{problem.pendulum.omega!r}")
    if subset < MIN_SUBSET:
        log.warning("robust: --subset %d is below the issue's %d re-optimised rigs", subset,
                    MIN_SUBSET)
    check_out_dir(args.out, "robust", signature=SIGNATURE)
    return problem, method


def run(args: argparse.Namespace) -> int:
    """Run the study; 0 if every solve succeeded and every gain re-simulated."""
    from study.figures.robust import robust_figure
    from study.robust import run_study

    started = time.perf_counter()
    problem, method = check(args)
    announce_compile(("models.closed_loop",))
    with ResultFolder(args.out, "robust", signature=SIGNATURE, carry=(CACHE,)) as folder:
        out = folder.path
        study = run_study(problem, method, args.rigs, args.seed, args.subset,
                          progress=not args.quiet,
                          cache=None if args.force else folder.target / CACHE)
        write_csv(out / schema.ROBUST, study.frame)
        write_csv(out / schema.ROBUST_ARCS, study.arcs)
        write_csv(out / schema.ROBUST_POLICY, study.policy.to_frame())
        caption = (f"{args.rigs} rigs (seed {args.seed}), {args.subset} re-optimised; "
                   f"θ(0) {problem.pendulum.theta:g} rad ±10 %, r(0) {problem.pendulum.length:g}"
                   f" m ±5 cm, g ±0.5 %, b 0-0.01 1/s, k 0-0.01 1/m, noise 1 mrad, "
                   f"delay 0-20 ms, a_max 5 m/s² to inf; T = {problem.horizon.duration:g} s")
        save_figure(out / schema.ROBUST_FIGURE, robust_figure(study.frame, caption))
        summary = dict(study.summary)
        summary["timings_s"] = {**study.timings, "total_s": time.perf_counter() - started}
        stable, timing = split_timings(summary)
        write_json(out / schema.ROBUST_SUMMARY, stable)
        write_json(out / schema.ROBUST_TIMING, timing)
    law = study.summary["laws"]["feedback"]
    log.info("robust: feedback median %.3f, 10th percentile %.3f of each rig's optimum "
             "(%d rigs); nominal %.4g", law["median_ratio"], law["p10_ratio"],
             law["subset_rigs"], law["nominal_gain"])
    if not study.success:
        log.warning("robust: a solve failed or a gain did not re-simulate (robust.csv)")
        return 1
    return 0 if math.isfinite(law["median_ratio"]) else 1


