"""The study layer: the optimal-control problem, its transcription, solving, verification,
comparisons, and the figures and command-line subcommands built on top of models/.

Use from Python::

    from ocp import Problem, Pendulum, Limits, Horizon, Collocation, solve

    problem = Problem(Pendulum(length=10.0, theta=0.2), Limits(stroke=4.0), Horizon(20.0))
    result = solve(problem, Collocation(intervals=100))
    frame = result.to_frame()        # t, theta, omega, r, u
    figure = result.plot()

The names below are the public interface. Importing ``ocp`` never selects a matplotlib
backend (the command line alone chooses Agg). The maths is in docs/MODEL.md.

``ocp.solve`` is the function; the module that defines it (and the solve strategy's
constants) is reached with ``from ocp.solve import ...`` or
``importlib.import_module("ocp.solve")``, since ``import ocp.solve`` binds the package
attribute, which is the function.
"""

from models.version import package_version
from ocp.charting import chart, place_forcings
from ocp.compare import Comparison, compare_forcings
from ocp.problem import (
    Collocation,
    Horizon,
    Limits,
    Pendulum,
    Problem,
    config_from_dict,
    config_to_dict,
    load_config,
)
from ocp.result import OCPResult, SolveWarning, StartRecord
from ocp.solve import refine, solve
from ocp.verify import Verification, verify_control

__version__ = package_version()

__all__ = [
    "__version__",
    "Problem", "Pendulum", "Limits", "Horizon", "Collocation",
    "load_config", "config_from_dict", "config_to_dict",
    "solve", "refine", "OCPResult", "StartRecord", "SolveWarning",
    "verify_control", "Verification", "compare_forcings", "Comparison",
    "chart", "place_forcings",
]
