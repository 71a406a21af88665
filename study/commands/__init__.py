"""Command-line subcommands. Each module exposes ``add_parser(subparsers)``,
``check(args)`` (every check that can be made before any work, raising
:class:`models.checks.InputError`) and ``run(args) -> int``; :mod:`study.cli` registers every
name in ``SUBCOMMANDS``, importing only the module of the command being run."""

HELP = {
    "paper": "reproduce the paper's figures 2-8 (uniform lengthening, impulses)",
    "solve": "solve one optimal-forcing problem, verify it, compare it",
    "mathieu": "Mathieu/Hill stability charts, small-angle and at finite amplitude",
    "sweep": "solve the optimal-forcing problem over a product of parameter values",
    "poe": "Poe's scythe at full scale: days-long descent, three forcings",
    "animate": "animate a solved optimum beside the heuristic (GIF)",
    "robust": "a feedback law from the optimum, played on rigs that are not the model",
    "all": "the whole study into results/ (the default)",
}
"""One line per subcommand, for ``run_ocp.py --help``."""

SUBCOMMANDS = tuple(HELP)


def announce_compile(modules: tuple[str, ...]) -> None:
    """Log, before numba compiles the simulation kernels of ``modules`` (on a first run, or
    after their source changed), that it is about to: it takes a while and is silent.

    Commands call it after their cheap checks, just before the first simulation."""
    import logging

    from models.fastsim import uncached_kernels

    missing = uncached_kernels(modules)
    if missing:
        logging.getLogger(__name__).info(
            "compiling kernels (first run only, cached afterwards): %d simulation kernels "
            "of %s", len(missing), ", ".join(modules))
