"""Command-line subcommands. Each module exposes ``add_parser(subparsers)``,
``check(args)`` (every check that can be made before any work, raising
:class:`models.checks.InputError`) and ``run(args) -> int``; :mod:`ocp.cli` registers every
name in ``SUBCOMMANDS``, importing only the module of the command being run."""

HELP = {
    "paper": "reproduce the paper's figures 2-8 (uniform lengthening, impulses)",
    "solve": "solve one optimal-forcing problem, verify it, compare it",
    "mathieu": "Mathieu/Hill small-angle stability charts",
    "sweep": "solve the optimal-forcing problem over a product of parameter values",
    "poe": "Poe's scythe at full scale: days-long descent, three forcings",
    "all": "the whole study into results/ (the default)",
}
"""One line per subcommand, for ``run_ocp.py --help``."""

SUBCOMMANDS = tuple(HELP)
