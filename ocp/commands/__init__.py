"""Command-line subcommands. Each module exposes ``add_parser(subparsers)`` and
``run(args) -> int``; :mod:`ocp.cli` registers every name in ``SUBCOMMANDS``."""

SUBCOMMANDS = ("paper", "solve", "mathieu", "sweep", "poe", "animate", "all")
