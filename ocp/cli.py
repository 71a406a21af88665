"""The command-line driver behind ``python run_ocp.py``: parses, then calls a subcommand.

Bad input surfaces as :class:`models.checks.InputError` and becomes one line on stderr and
exit status 2, never a traceback. A solve that fails is a result, reported with exit 1.
The command line writes files only, so :func:`main` selects matplotlib's Agg backend; the
library itself never selects one (a notebook keeps its inline backend).
"""

from __future__ import annotations

import argparse
import importlib
import logging
import sys
import warnings

from models.checks import InputError
from models.version import package_version
from ocp.commands import SUBCOMMANDS
from ocp.result import SolveWarning

__all__ = ["main", "build_parser", "console"]


_DOCS = ("The model, the problem, the method and the charts are written out in "
         "docs/MODEL.md; every option and output in README.md.")


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one clean line, exit 2 (argparse's convention)
        self.exit(2, f"error: {message}\n")


def build_parser(prog: str = "run_ocp.py") -> argparse.ArgumentParser:
    """The full argument parser, one subparser per available subcommand."""
    parser = _Parser(
        prog=prog,
        description="poe-ocp: optimal radial forcing of a lengthening pendulum. "
        "With no subcommand, runs the whole study into results/.",
        epilog=_DOCS,
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bars")
    parser.add_argument("--version", action="version", version=f"%(prog)s {package_version()}")
    sub = parser.add_subparsers(dest="command", parser_class=_Parser, metavar="COMMAND")
    for name in SUBCOMMANDS:
        try:
            module = importlib.import_module(f"ocp.commands.{name}")
        except ModuleNotFoundError as exc:
            if exc.name != f"ocp.commands.{name}":
                raise
            continue  # subcommand not built yet
        command = module.add_parser(sub)
        command.epilog = command.epilog or _DOCS
        command.add_argument("--quiet", action="store_true", default=argparse.SUPPRESS,
                             help="no progress bars")
        command.set_defaults(run=module.run)
    return parser


_TOP_LEVEL_FLAGS = ("--quiet",)


def _with_default_command(argv: list[str]) -> list[str]:
    """No subcommand named (``run_ocp.py``, ``run_ocp.py --out DIR``): the whole study."""
    rest = [word for word in argv if word not in _TOP_LEVEL_FLAGS]
    if argv[:1] in (["-h"], ["--help"], ["--version"]) or (rest and rest[0] in SUBCOMMANDS):
        return argv
    return ["all", *argv]


def main(argv: list[str] | None = None, prog: str = "run_ocp.py") -> int:
    """Run the command line; return the process exit status."""
    import matplotlib

    matplotlib.use("Agg")  # files only; chosen before any figure is made
    parser = build_parser(prog)
    argv = _with_default_command(sys.argv[1:] if argv is None else list(argv))
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse: --help (0) or a refused argument (2)
        return int(exc.code or 0)
    logging.basicConfig(level=logging.WARNING if getattr(args, "quiet", False) else logging.INFO,
                        format="%(message)s")
    # the commands report a failed solve themselves (summary.json, exit 1)
    warnings.simplefilter("ignore", SolveWarning)
    try:
        return int(args.run(args) or 0)
    except InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


def console() -> int:
    """The ``poe-ocp`` console command (pyproject's ``[project.scripts]``): the same command
    line as ``python run_ocp.py``; its wrapper exits with the status returned."""
    return main(prog="poe-ocp")
