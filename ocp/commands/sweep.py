"""``run_ocp.py sweep``: the optimal-forcing problem over a product of parameter values.

Every input is checked before anything is solved or written: each ``--vary`` key and value,
and every case's full configuration (an infeasible case is refused, naming its values).
Cases run on a local process pool (``--workers``, default ``min(cases, cpu count)``; 1
runs them in this process) or on a Dask cluster (``--scheduler``). Finished cases are
cached in ``OUT/cases/`` under a hash of their configuration and the code, so a rerun or
an interrupted sweep solves only what is missing (``--force`` solves everything again).

Outputs in ``OUT``: ``sweep.csv`` (one row per case: the varied keys, then
:data:`ocp.sweep.RESULT_COLUMNS`; the same sweep always gives the same bytes),
``sweep_timing.csv`` (case_id, solve_time_s, cached), ``sweep_config.json`` (base
configuration, varied values, code version), ``cases/<case_id>.json`` (each case's full
summary) and ``gain_vs_<key>.png`` per varied key.

Exit status: 0 when every case succeeded, 1 when any case failed (its row says why), 2 for
bad input (nothing written).
"""

from __future__ import annotations

import argparse
import logging

from ocp.cache import code_version
from ocp.figures.sweep import tradeoff_figures
from ocp.io import prepare_out_dir, save_figure, write_json
from ocp.problem import EXAMPLE_CONFIG, config_to_dict, load_config
from ocp.sweep import expand_cases, make_backend, parse_vary, run_sweep, sweep_record

__all__ = ["add_parser", "run", "figure_name"]

log = logging.getLogger(__name__)


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register the ``sweep`` subcommand."""
    parser = subparsers.add_parser(
        "sweep", help="solve the optimal-forcing problem over a product of parameter values",
        description="Solve the OCP for every combination of the --vary values (in parallel, "
        "cached), and write one row per case to OUT/sweep.csv with trade-off figures. "
        "Exit 0 if every case succeeded, 1 if any failed, 2 on bad input.")
    parser.add_argument("--config", default=str(EXAMPLE_CONFIG),
                        help="base problem TOML (default: the shipped example, %(default)s)")
    parser.add_argument("--vary", action="append", required=True, metavar="KEY=V1,V2,...",
                        help="a configuration key (SECTION.NAME, e.g. limits.stroke) and its "
                        "values; repeat for a product of several keys")
    parser.add_argument("--out", default="results/sweep", help="output folder")
    parser.add_argument("--scheduler", metavar="ADDRESS",
                        help="run on the Dask cluster at this scheduler address "
                        "(needs the 'dask' extra)")
    parser.add_argument("--workers", type=int, metavar="N",
                        help="local worker processes (default: min(cases, cpu count); "
                        "1: serially in this process)")
    parser.add_argument("--force", action="store_true",
                        help="solve every case again, ignoring the cache")
    return parser


def figure_name(key: str) -> str:
    """File name of the trade-off figure of a varied key."""
    return f"gain_vs_{key.replace('.', '_')}.png"


def run(args: argparse.Namespace) -> int:
    """Validate every case, solve what the cache lacks, write the tables; 0, or 1 if a case
    failed."""
    problem, method = load_config(args.config)
    base = config_to_dict(problem, method)
    version = code_version()
    varies = [parse_vary(spec, base) for spec in args.vary]
    cases = expand_cases(base, varies, version)
    backend = make_backend(args.scheduler, args.workers, len(cases), version)
    try:
        out = prepare_out_dir(args.out)
        write_json(out / "sweep_config.json", sweep_record(base, varies, version))
        results, timing = run_sweep(cases, out, backend, version, force=args.force,
                                    progress=not args.quiet)
    finally:
        backend.close()
    for key, figure in tradeoff_figures(results, [key for key, _ in varies]).items():
        save_figure(out / figure_name(key), figure)
    failed = int((~results.success).sum())
    log.info("%d cases (%d from the cache), %d failed; tables in %s", len(results),
             int(timing.cached.sum()), failed, out)
    return 1 if failed else 0
