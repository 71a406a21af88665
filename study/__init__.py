"""The study application on top of the engine (``ocp``) and the physics (``models``): the
command line and its commands, the figures, the report, sweeps and their backends, result
folders and files, the comparison of forcings, Poe's study, charting and configuration files.

Use from Python::

    from study import chart, compare_forcings, load_config

    problem, method = load_config("study/examples/default.toml")
    figure = chart({"my forcing": (t, r)})      # the stability chart with a forcing on it

Dependencies point one way: study -> ocp -> models. The names in ``__all__`` are imported
from their modules on first use, so that ``import study`` stays cheap.
"""

from models.exports import lazy_exports
from models.version import package_version

__version__ = package_version()

_EXPORTS = {
    "study.config": ("load_config", "EXAMPLE_CONFIG"),
    "study.compare": ("compare_forcings", "Comparison"),
    "study.charting": ("chart", "place_forcings"),
}

__all__ = ["__version__", *(name for names in _EXPORTS.values() for name in names)]

__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
