"""The command-line driver behind ``python run_ocp.py``: parses, then calls a subcommand.

Bad input surfaces as :class:`models.checks.InputError` and becomes one line on stderr and
exit status 2, never a traceback. A solve that fails is a result, reported with exit 1.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import sys
import warnings

from models.checks import InputError
from ocp.commands import SUBCOMMANDS
from ocp.result import SolveWarning

__all__ = ["main", "build_parser"]


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one clean line, exit 2 (argparse's convention)
        self.exit(2, f"error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    """The full argument parser, one subparser per available subcommand."""
    parser = _Parser(
        prog="run_ocp.py",
        description="poe-ocp: optimal radial forcing of a lengthening pendulum. "
        "With no subcommand, runs the whole study into results/.",
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bars")
    sub = parser.add_subparsers(dest="command", parser_class=_Parser, metavar="COMMAND")
    for name in SUBCOMMANDS:
        try:
            module = importlib.import_module(f"ocp.commands.{name}")
        except ModuleNotFoundError as exc:
            if exc.name != f"ocp.commands.{name}":
                raise
            continue  # subcommand not built yet
        command = module.add_parser(sub)
        command.add_argument("--quiet", action="store_true", default=argparse.SUPPRESS,
                             help="no progress bars")
        command.set_defaults(run=module.run)
    return parser


_TOP_LEVEL_FLAGS = ("--quiet",)


def _with_default_command(argv: list[str]) -> list[str]:
    """No subcommand named (``run_ocp.py``, ``run_ocp.py --out DIR``): the whole study."""
    rest = [word for word in argv if word not in _TOP_LEVEL_FLAGS]
    if argv[:1] in (["-h"], ["--help"]) or (rest and rest[0] in SUBCOMMANDS):
        return argv
    return ["all", *argv]


def main(argv: list[str] | None = None) -> int:
    """Run the command line; return the process exit status."""
    parser = build_parser()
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
