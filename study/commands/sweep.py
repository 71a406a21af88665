"""``run_ocp.py sweep``: the optimal-forcing problem over a product of parameter values.

Every input is checked before anything is solved or written (:func:`check`): each
``--vary`` key and value, every case's full configuration (an infeasible case is refused,
naming its values), the workers and the output folder. Cases run on a local process pool
(``--workers``, default ``min(cases, cpu count)``; 1 runs them in this process) or on a
Dask cluster (``--scheduler``, whose handshake must answer within 10 s). Finished cases
are cached in ``OUT/cases/`` under a hash of their configuration and the code, so a rerun
or an interrupted sweep solves only what is missing (``--force`` solves everything again).

Outputs in ``OUT``: ``sweep.csv`` (one row per case: the varied keys, then
:data:`study.sweep.RESULT_COLUMNS`; the same sweep always gives the same bytes),
``sweep_timing.csv`` (case_id, solve_time_s, cached), ``sweep_config.json`` (base
configuration, varied values, code version), ``cases/<case_id>.json`` (each case's full
summary) and ``gain_vs_<key>.png`` per varied key. The folder is swapped in whole
(:mod:`study.folders`) each time the tables are rewritten as cases finish: it always holds
whole rows of finished cases of one sweep, with ``cases/`` carried from one to the next.

Exit status: 0 when every case succeeded, 1 when any case failed (its row says why), 2 for
bad input (nothing written).
"""

from __future__ import annotations

import argparse
import logging
from dataclasses import dataclass

from ocp.problem import config_to_dict
from study.cache import code_version
from study.commands import command_parser
from study.config import EXAMPLE_CONFIG, load_config
from study.folders import ResultFolder, check_out_dir
from study.io import save_figure, write_json
from study.sweep import (
    MAX_SWEEP_HOURS,
    Case,
    check_size,
    default_workers,
    expand_cases,
    make_backend,
    parse_vary,
    run_sweep,
    sweep_record,
    write_tables,
)

__all__ = ["add_parser", "check", "run", "figure_name", "SweepPlan"]

log = logging.getLogger(__name__)

SIGNATURE = ("sweep_config.json", "sweep.csv")
CACHE = "cases"


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register the ``sweep`` subcommand."""
    parser = command_parser(
        subparsers, "sweep",
        "Solve the OCP for every combination of the --vary values (in parallel, "
        "cached), and write one row per case to OUT/sweep.csv with trade-off figures. "
        "Exit 0 if every case succeeded, 1 if any failed, 2 on bad input.",
        config="base problem TOML (default: the shipped example "
                        "study/examples/default.toml)")
    parser.add_argument("--vary", action="append", required=True, metavar="KEY=V1,V2,...",
                        help="a configuration key (SECTION.NAME, e.g. limits.stroke) and its "
                        "values; repeat for a product of several keys")
    parser.add_argument("--scheduler", metavar="ADDRESS",
                        help="run on the Dask cluster at this scheduler address "
                        "(needs the 'dask' extra)")
    parser.add_argument("--workers", type=int, metavar="N",
                        help="local worker processes (default: min(cases, cpu count); "
                        "1: serially in this process)")
    parser.add_argument("--force", action="store_true",
                        help="solve every case again, ignoring the cache")
    parser.add_argument("--yes", action="store_true",
                        help=f"run a sweep estimated to take more than {MAX_SWEEP_HOURS:g} h "
                        "(refused otherwise)")
    return parser


def figure_name(key: str) -> str:
    """File name of the trade-off figure of a varied key."""
    return f"gain_vs_{key.replace('.', '_')}.png"


@dataclass(frozen=True)
class SweepPlan:
    """What :func:`check` found: every case, validated, and the sweep's record."""

    cases: list[Case]
    varies: list[tuple[str, tuple]]
    record: dict
    version: str


def check(args: argparse.Namespace) -> SweepPlan:
    """Every check before anything is solved or written (the Dask scheduler, if any, is
    reached in :func:`run`)."""
    problem, method = load_config(args.config or str(EXAMPLE_CONFIG))
    base = config_to_dict(problem, method)
    version = code_version()
    varies = [parse_vary(spec, base) for spec in args.vary]
    cases = expand_cases(base, varies, version)
    if args.scheduler is None:
        make_backend(None, args.workers, len(cases), version)  # checks --workers
    elif args.workers is not None:
        make_backend(args.scheduler, args.workers, len(cases), version)  # refuses the pair
    check_out_dir(args.out, "sweep", signature=SIGNATURE, folders=(CACHE,))
    workers = args.workers or (1 if args.scheduler else default_workers(len(cases)))
    check_size(cases, args.out, workers, force=args.force, yes=getattr(args, "yes", False))
    return SweepPlan(cases, varies, sweep_record(base, varies, version), version)


def run(args: argparse.Namespace) -> int:
    """Validate every case, solve what the cache lacks, write the tables; 0, or 1 if a case
    failed."""
    from study.figures.sweep import tradeoff_figures

    plan = check(args)
    backend = make_backend(args.scheduler, args.workers, len(plan.cases), plan.version)
    try:
        with ResultFolder(args.out, "sweep", signature=SIGNATURE, carry=(CACHE,)) as folder:

            def publish(results, timing) -> None:
                write_json(folder.path / "sweep_config.json", plan.record)
                write_tables(folder.path, results, timing)
                folder.publish()

            results, timing = run_sweep(plan.cases, folder.target, backend, plan.version,
                                        force=args.force, progress=not args.quiet,
                                        publish=publish)
            write_json(folder.path / "sweep_config.json", plan.record)
            write_tables(folder.path, results, timing)
            for key, figure in tradeoff_figures(results, [k for k, _ in plan.varies]).items():
                save_figure(folder.path / figure_name(key), figure)
    finally:
        backend.close()
    failed = int((~results.success).sum())
    log.info("%d cases (%d from the cache), %d failed; tables in %s", len(results),
             int(timing.cached.sum()), failed, args.out)
    return 1 if failed else 0
