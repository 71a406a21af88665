"""``run_ocp.py solve``: one optimal-forcing problem from a TOML file, verified and compared."""

from __future__ import annotations

import argparse
import logging

from models.checks import InputError
from ocp.compare import compare_forcings
from ocp.figures.ocp import comparison_figure, solution_figure
from ocp.io import prepare_out_dir, save_figure, write_csv, write_json
from ocp.problem import EXAMPLE_CONFIG, load_config
from ocp.solve import refine, solve

__all__ = ["add_parser", "run", "refinement_summary"]

log = logging.getLogger(__name__)


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register the ``solve`` subcommand."""
    parser = subparsers.add_parser(
        "solve", help="solve one optimal-forcing problem, verify it, compare it",
        description="Maximise E(T)/E(0) by direct collocation (CasADi + IPOPT), re-simulate "
        "the optimum with an independent integrator, and compare it with the impulse "
        "heuristic and uniform lengthening on identical terms.")
    parser.add_argument("--config", default=str(EXAMPLE_CONFIG),
                        help="problem TOML (default: the shipped example, %(default)s)")
    parser.add_argument("--out", default="results/solve", help="output folder")
    parser.add_argument("--refine", action="store_true",
                        help="solve again on 2N intervals and report the objective's change")
    parser.add_argument("--ipopt", action="append", default=[], metavar="OPTION=VALUE",
                        help="an extra IPOPT option, e.g. max_iter=200 (repeatable)")
    return parser


def parse_ipopt_options(items: list[str]) -> dict:
    """``["max_iter=200", "linear_solver=mumps"]`` -> ``{"max_iter": 200, ...}``."""
    options = {}
    for item in items:
        name, sep, text = item.partition("=")
        if not sep or not name.strip():
            raise InputError(f"--ipopt expects OPTION=VALUE, got {item!r}")
        options[name.strip()] = _number_or_text(text.strip())
    return options


def _number_or_text(text: str):
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text


def refinement_summary(coarse, fine) -> dict:
    """How the optimum moved from N to 2N intervals."""
    return {"intervals": fine.method.intervals, "success": fine.success,
            "status": fine.status, "gain": fine.gain,
            "resimulated_gain": fine.resimulated_gain,
            "relative_change": fine.resimulated_gain / coarse.resimulated_gain - 1,
            "solve_time_s": fine.solve_time_s - coarse.solve_time_s}


def run(args: argparse.Namespace) -> int:
    """Solve, verify, refine if asked, compare, and write the outputs.

    Returns 0, or 1 if the solve failed (then only summary.json is written)."""
    problem, method = load_config(args.config)
    ipopt_options = parse_ipopt_options(args.ipopt)
    out = prepare_out_dir(args.out)
    log.info("solving %s on %d intervals (%s, degree %d)", args.config, method.intervals,
             method.scheme, method.degree)
    result = solve(problem, method, ipopt_options=ipopt_options, progress=not args.quiet)
    summary = result.summary()
    if args.refine and result.success:
        summary["refinement"] = refinement_summary(result, refine(result, ipopt_options))
    if not result.success:
        # only the summary is written: the other files in --out stay as they were
        write_json(out / "summary.json", summary)
        log.error("solve failed: %s: %s", result.status, result.message)
        return 1
    log.info("gain %.6g (re-simulated %.6g) in %.2f s; comparing with the heuristic",
             result.gain, result.resimulated_gain, result.solve_time_s)
    comparison = compare_forcings(problem, method, ipopt_options=ipopt_options,
                                  progress=not args.quiet)
    solution = result.solution_frame()
    write_csv(out / "solution.csv", solution)
    write_csv(out / "comparison.csv", comparison.table)
    write_csv(out / "comparison_trajectories.csv", comparison.trajectories)
    save_figure(out / "solution.png", solution_figure(solution, summary))
    save_figure(out / "comparison.png",
                comparison_figure(comparison.trajectories, comparison.table, summary))
    summary["comparison_solve_time_s"] = comparison.solve_times
    write_json(out / "summary.json", summary)
    return 0
