"""The command-line driver behind ``python run_ocp.py``: parses, then calls a subcommand.

Bad input surfaces as :class:`models.checks.InputError` and becomes one line on stderr and
exit status 2, never a traceback; so does a result folder another run is using. A solve
that fails is a result, reported with exit 1; so is a result that could not be written
(:class:`study.folders.OutputError`, e.g. a full disk), which leaves the folder as it was.
Ctrl-C exits with 130 and SIGTERM with 143, both after the run has cleaned up (its
staging folder removed, its lock released, its pool workers stopped).

Log lines go through tqdm (``logging_redirect_tqdm``), so they never run into a progress
bar. The command line writes files only, so :func:`main` selects matplotlib's Agg backend;
the library itself never selects one (a notebook keeps its inline backend).
"""

from __future__ import annotations

import argparse
import importlib
import logging
import os
import signal
import sys
import threading
import warnings
from contextlib import contextmanager

from models.checks import InputError, SolveWarning
from models.version import package_version
from study.commands import HELP, SUBCOMMANDS
from study.folders import OutputError

__all__ = ["main", "build_parser", "console", "guarded", "run_command", "Terminated"]

log = logging.getLogger(__name__)

_DOCS = ("The model, the problem, the method and the charts are written out in "
         "docs/MODEL.md; every option and output in README.md.")


class Terminated(KeyboardInterrupt):
    """Raised in the main thread on SIGTERM, so that a run cleans up as on Ctrl-C."""


class _DefaultsFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """Every option's default in ``--help``, except where there is none to show."""

    def _get_help_string(self, action):
        if action.default in (None, False, [], argparse.SUPPRESS) or action.help is None:
            return action.help
        return super()._get_help_string(action)


class _Parser(argparse.ArgumentParser):
    def __init__(self, *args, **kwargs):
        kwargs.setdefault("formatter_class", _DefaultsFormatter)
        super().__init__(*args, **kwargs)

    def error(self, message: str):  # one clean line, exit 2 (argparse's convention)
        self.exit(2, f"error: {message}\n")


def build_parser(command: str | None = None,
                 prog: str = "run_ocp.py") -> argparse.ArgumentParser:
    """The argument parser, one subparser per available subcommand.

    Parameters
    ----------
    command : str, optional
        Build only this subcommand's full parser (importing only its module, so that a
        refusal is quick); the others are listed by name. Default: all of them.
    prog : str
        The program name shown in usage lines and by ``--version``.
    """
    parser = _Parser(
        prog=prog,
        description="poe-ocp: optimal radial forcing of a lengthening pendulum. "
        "With no subcommand, runs the whole study into results/.",
        epilog=_DOCS)
    parser.add_argument("--quiet", action="store_true", help="no progress bars")
    parser.add_argument("--version", action="version", version=f"%(prog)s {package_version()}")
    sub = parser.add_subparsers(dest="command", parser_class=_Parser, metavar="COMMAND",
                                help=", ".join(SUBCOMMANDS) + " (see COMMAND --help)")
    for name in SUBCOMMANDS:
        if command is not None and name != command:
            sub.add_parser(name, help=HELP[name])
            continue
        try:
            module = importlib.import_module(f"study.commands.{name}")
        except ModuleNotFoundError as exc:
            if exc.name != f"study.commands.{name}":
                raise
            continue  # subcommand not built yet
        parsed = module.add_parser(sub)
        parsed.epilog = parsed.epilog or _DOCS
        parsed.add_argument("--quiet", action="store_true", default=argparse.SUPPRESS,
                            help="no progress bars")
        parsed.set_defaults(run=module.run)
    return parser


_TOP_LEVEL_FLAGS = ("--quiet",)


def _with_default_command(argv: list[str]) -> list[str]:
    """No subcommand named (``run_ocp.py``, ``run_ocp.py --out DIR``): the whole study.

    A first word that is not an option is taken as the subcommand, so that a misspelt one
    is refused with the list of choices rather than passed to ``all``."""
    rest = [word for word in argv if word not in _TOP_LEVEL_FLAGS]
    if argv[:1] in (["-h"], ["--help"], ["--version"]) or (rest and not rest[0].startswith("-")):
        return argv
    return ["all", *argv]


def _raise_terminated(number, frame):
    raise Terminated()


@contextmanager
def _sigterm_as_exception():
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGTERM, _raise_terminated)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


_PROJECT_LOGGERS = ("models", "ocp", "study")
"""The loggers whose lines the command line shows: the project's own packages."""


@contextmanager
def _stderr_logging(quiet: bool):
    """The project's log lines on stderr for one run, whoever configured logging first.

    ``logging.basicConfig`` does nothing when the root logger already has a handler (pytest,
    a notebook, an embedding program), so the command line attaches its own handler to the
    project's loggers, and stops them propagating while it runs so that a line is not also
    shown by the root's handlers; both are undone afterwards."""
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(logging.Formatter("%(message)s"))
    loggers = [logging.getLogger(name) for name in _PROJECT_LOGGERS]
    saved = [(logger.level, logger.propagate) for logger in loggers]
    for logger in loggers:
        logger.addHandler(handler)
        logger.setLevel(logging.WARNING if quiet else logging.INFO)
        logger.propagate = False
    try:
        yield loggers
    finally:
        for logger, (level, propagate) in zip(loggers, saved, strict=True):
            logger.removeHandler(handler)
            logger.setLevel(level)
            logger.propagate = propagate


def _fail(message: str, code: int) -> int:
    print(message, file=sys.stderr)
    return code


def main(argv: list[str] | None = None, prog: str = "run_ocp.py") -> int:
    """Run the command line; return the process exit status.

    Everything after this module's own (light) imports runs inside the handlers below,
    the imports of matplotlib, tqdm and the command's module included, so that Ctrl-C in
    the first second is ``interrupted`` and exit 130 like Ctrl-C at any later moment."""
    return guarded(lambda: _run(argv, prog))


def guarded(call) -> int:
    """``call()``'s exit status, with the command line's answer to each kind of failure:
    one line on stderr and its exit status (2 bad input, 130 Ctrl-C, 143 SIGTERM, 1 other)."""
    try:
        return int(call() or 0)
    except InputError as exc:
        return _fail(f"error: {exc}", 2)
    except OutputError as exc:
        return _fail(f"error: {exc}", 1)
    except Terminated:
        return _fail("terminated", 143)
    except KeyboardInterrupt:
        return _fail("interrupted", 130)
    except ImportError as exc:
        if not isinstance(exc.__cause__ or exc.__context__, KeyboardInterrupt):
            raise
        # Ctrl-C inside an extension module's initialisation (matplotlib's ft2font) leaves
        # a half-made module whose clean-up at interpreter exit aborts the process: the
        # command line says what happened and leaves without that clean-up
        _fail("interrupted", 130)
        sys.stderr.flush()
        os._exit(130)
    except MemoryError:
        return _fail("error: out of memory (the run was larger than this machine can hold)", 1)
    except OSError as exc:  # the system refused something the checks could not foresee
        return _fail(f"error: {exc}", 1)


def _select_agg() -> None:
    """matplotlib's Agg backend, whatever MPLBACKEND says: the command line writes files
    only, and an unknown MPLBACKEND would make ``import matplotlib`` itself fail."""
    if "matplotlib" not in sys.modules:
        os.environ["MPLBACKEND"] = "agg"
    import matplotlib

    matplotlib.use("Agg")  # chosen before any figure is made


def _run(argv: list[str] | None, prog: str) -> int:
    _select_agg()
    argv = _with_default_command(sys.argv[1:] if argv is None else list(argv))
    named = [word for word in argv if word not in _TOP_LEVEL_FLAGS][:1]
    parser = build_parser(named[0] if named and named[0] in SUBCOMMANDS else "", prog)
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse: --help (0) or a refused argument (2)
        return int(exc.code or 0)
    return run_command(args)


def run_command(args: argparse.Namespace, quiet_log: bool | None = None) -> int:
    """``args.run(args)`` as the command line runs it: SIGTERM as an exception, the
    project's log lines on stderr (warnings only with ``args.quiet``, or ``quiet_log`` if
    given: a part run in the background draws no progress bars but logs as the study
    does), progress bars clear of them, and a failed solve reported by the command."""
    _select_agg()
    from tqdm.contrib.logging import logging_redirect_tqdm

    quiet = getattr(args, "quiet", False) if quiet_log is None else quiet_log
    with (warnings.catch_warnings(), _sigterm_as_exception(),
          _stderr_logging(quiet) as loggers,
          logging_redirect_tqdm(loggers=loggers)):
        # the commands report a failed solve themselves (summary.failed.json, exit 1)
        warnings.simplefilter("ignore", SolveWarning)
        return int(args.run(args) or 0)


def console() -> int:
    """The ``poe-ocp`` console command (pyproject's ``[project.scripts]``): the same command
    line as ``python run_ocp.py``; its wrapper exits with the status returned."""
    return main(prog="poe-ocp")
