"""The suite's one collection rule: tests that share a module-scoped fixture run on one
worker.

Under ``pytest -n auto`` (pytest-xdist, ``--dist loadgroup`` in pyproject.toml) tests are
otherwise dealt to the workers one by one, so a module's expensive fixture (a solve, a whole
command) would be built once on each worker. The group names the module; tests that use no
module-scoped fixture are still dealt one by one.
"""

import os
import subprocess
import sys
import warnings
from pathlib import Path

import pytest


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    for item in items:
        info = getattr(item, "_fixtureinfo", None)
        if info is None:
            continue
        shares = any(defs and defs[-1].scope == "module"
                     for defs in info.name2fixturedefs.values())
        if shares:
            item.add_marker(pytest.mark.xdist_group(item.module.__name__))


def pytest_sessionstart(session: pytest.Session) -> None:
    """Compile the numba kernels once, before the workers start (the controller runs no
    test under xdist).

    On a fresh clone the kernels' cache is empty: each worker, and each command a test
    runs in a subprocess before some process has written the cache, would otherwise
    compile the same kernels again (measured: the quick tier took 58 s with an empty cache
    against 33 s with a warm one). The compiles take about 40 s of CPU, so they run on two
    cores: :data:`FIRST_CORE` here, :data:`SECOND_CORE` in a second process (numba writes
    each cache file to a temporary name and renames it, so the two may overlap)."""
    if hasattr(session.config, "workerinput"):
        return
    others = subprocess.Popen(
        [sys.executable, "-c", "import conftest; conftest.warm(conftest.SECOND_CORE)"],
        cwd=Path(__file__).parent, env={**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)},
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    warm(FIRST_CORE)
    _, err = others.communicate()
    if others.returncode != 0:
        warnings.warn(f"kernel warm-up in a second process failed: {err[-500:]}",
                      stacklevel=1)


def warm(warm_ups) -> None:
    """Run each warm-up; one that fails only costs its compile time later, so it warns."""
    for warm_up in warm_ups:
        try:
            warm_up()
        except Exception as error:
            warnings.warn(f"kernel warm-up {warm_up.__name__} failed: {error}", stacklevel=1)


def _warm_solve_and_heuristic() -> None:
    from ocp import Collocation, Horizon, Problem
    from study.compare import compare_forcings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        compare_forcings(Problem(horizon=Horizon(duration=8.0)), Collocation(intervals=40))


def _warm_energy_map() -> None:
    from models.heuristic import energy_map

    energy_map([0.05, 0.1], [0.9, 0.95], (0.2, 0.0, 10.0), 2.0)


def _warm_closed_loop() -> None:
    from models.closed_loop import ImpulseLaw, Rig, simulate_closed_loop

    simulate_closed_loop([Rig()], ImpulseLaw(), 2.0)


def _warm_poe() -> None:
    from models.poe import PoeScenario, simulate_poe

    simulate_poe(PoeScenario(start_length=1.0, end_length=1.01, days=1e-3, theta0=0.05),
                 ("uniform", "heuristic"))


def _warm_dop853() -> None:
    from models.dop853 import simulate_piecewise_constant_fast

    simulate_piecewise_constant_fast([0.0, 1.0], [0.1], (0.2, 0.0, 10.0))


def _warm_programme() -> None:
    from ocp import Horizon, Problem
    from ocp.global_search import plan_forcing

    plan_forcing(Problem(horizon=Horizon(duration=8.0)))


FIRST_CORE = (_warm_programme, _warm_poe, _warm_solve_and_heuristic)
"""The warm-ups of this process. The solve's re-simulations need the compiled DOP853, which
the second process compiles first (17.7 s cold): the programme (12.4 s) and Poe's
simulators come before the solve, so that it finds DOP853 in the cache rather than
compiling it a second time."""

SECOND_CORE = (_warm_dop853, _warm_energy_map, _warm_closed_loop)
"""The warm-ups of the second process (about as long as this one's)."""


@pytest.fixture
def refused_at_door(capsys):
    """A check that a command refused its input before any work: exit status 2 and one
    line on stderr that names the fault, with no traceback. Returns that line."""
    def check(status: int, named: str) -> str:
        err = capsys.readouterr().err
        assert status == 2, err
        assert err.count("\n") == 1 and named in err and "Traceback" not in err, err
        return err
    return check
