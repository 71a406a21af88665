"""The public Python API: the names, the version, the README's example and the examples/
scripts, the result's frame and plot, and no matplotlib backend chosen at import."""

import os
import re
import subprocess
import sys
from pathlib import Path

import matplotlib
import numpy as np
import pytest
from PIL import Image

import models
import ocp
import study
from models.reference import simulate_piecewise_constant
from study.cli import console, main

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

ROOT = Path(__file__).resolve().parents[1]
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())


def _run(argv: list[str], cwd: Path, backend: str = "Agg") -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(ROOT), "MPLBACKEND": backend}
    return subprocess.run([sys.executable, *argv], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=300)


def readme_example() -> str:
    text = (ROOT / "README.md").read_text()
    section = text[text.index("## Use from Python"):]
    return re.search(r"```python\n(.*?)```", section, re.S).group(1)


def test_the_issue_names_import_from_ocp():
    from ocp import (  # noqa: F401
        Collocation,
        Horizon,
        Limits,
        OCPResult,
        Pendulum,
        Problem,
        refine,
        solve,
    )


def test_solve_is_the_function_and_its_module_stays_reachable():
    import importlib
    import inspect

    assert inspect.isfunction(ocp.solve) and inspect.isfunction(ocp.refine)
    module = importlib.import_module("ocp.solve")
    assert inspect.ismodule(module) and module.solve is ocp.solve


@pytest.mark.parametrize("package", [ocp, models, study])
def test_every_public_name_resolves(package):
    assert package.__all__ and len(set(package.__all__)) == len(package.__all__)
    missing = [name for name in package.__all__ if not hasattr(package, name)]
    assert not missing


@pytest.mark.parametrize("package", [ocp, models, study])
def test_version_is_the_one_in_pyproject(package):
    assert package.__version__ == PYPROJECT["project"]["version"]


def test_version_on_the_command_line(capsys):
    assert main(["--version"]) == 0
    assert capsys.readouterr().out.split() == ["run_ocp.py", PYPROJECT["project"]["version"]]


def test_console_command_is_declared_and_prints_the_version(monkeypatch, capsys):
    module, _, name = PYPROJECT["project"]["scripts"]["poe-ocp"].partition(":")
    assert (module, name) == ("study.cli", "console")
    monkeypatch.setattr(sys, "argv", ["poe-ocp", "--version"])
    assert console() == 0
    assert capsys.readouterr().out.split() == ["poe-ocp", PYPROJECT["project"]["version"]]


@pytest.mark.slow
def test_importing_every_module_leaves_the_backend_alone(tmp_path):
    """With a non-Agg backend chosen by the user (svg here), importing every module of both
    packages, building the parser and making a figure must leave it as it was."""
    names = sorted(".".join(p.relative_to(ROOT).with_suffix("").parts)
                   for package in ("models", "ocp", "study")
                   for p in ROOT.glob(f"{package}/**/*.py") if p.stem != "__init__")
    assert "study.figures.charts" in names and "study.commands.animate" in names
    packages = ["ocp", "models", "study", "study.figures", "study.commands"]
    script = ("import importlib, matplotlib\n"
              f"for name in {names!r} + {packages!r}:\n"
              "    importlib.import_module(name)\n"
              "import study.cli\nstudy.cli.build_parser()\n"
              "from study.figures.sweep import tradeoff_figure\n"
              "print(matplotlib.get_backend())\n")
    done = _run(["-c", script], tmp_path, backend="svg")
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip().splitlines()[-1] == "svg"
    assert matplotlib.get_backend()  # and this process kept its own


def test_readme_example_is_the_example_script():
    script = (ROOT / "examples" / "solve_in_python.py").read_text()
    assert readme_example().strip() in script
    assert 10 <= len(readme_example().strip().splitlines()) <= 15


@pytest.mark.slow
def test_readme_example_runs(tmp_path):
    (tmp_path / "example.py").write_text(readme_example())
    done = _run(["example.py"], tmp_path)
    assert done.returncode == 0, done.stderr
    gain = float(re.search(r"E\(T\)/E\(0\) = ([0-9.]+)", done.stdout).group(1))
    assert gain > 1.0  # pumping within a 4 m cable budget gains energy
    assert "theta" in done.stdout and "omega" in done.stdout  # the DataFrame's head
    with Image.open(tmp_path / "optimum.png") as image:
        assert image.format == "PNG" and image.size[0] > 300


@pytest.mark.slow
@pytest.mark.parametrize("script, writes", [("solve_in_python.py", "optimum.png"),
                                            ("chart_with_forcings.py", "chart.png")])
def test_example_scripts_run(tmp_path, script, writes):
    done = _run([str(ROOT / "examples" / script)], tmp_path)
    assert done.returncode == 0, done.stderr
    with Image.open(tmp_path / writes) as image:
        assert image.format == "PNG"


@pytest.fixture(scope="module")
def small_result():
    problem = ocp.Problem(ocp.Pendulum(length=10.0, theta=0.2), ocp.Limits(stroke=2.0),
                          ocp.Horizon(duration=8.0))
    return ocp.solve(problem, ocp.Collocation(intervals=40))


def test_to_frame_is_the_solution_and_matches_an_independent_integration(small_result):
    frame = small_result.to_frame()
    assert list(frame.columns) == ["t", "theta", "omega", "r", "u"]
    assert len(frame) == small_result.u.size + 1 and np.isnan(frame.u.iloc[-1])
    again = simulate_piecewise_constant(frame.t.to_numpy(), frame.u.to_numpy()[:-1],
                                        small_result.problem.pendulum.initial_state)
    assert np.allclose(again.theta, frame.theta, atol=1e-4)
    assert np.allclose(again.omega, frame.omega, atol=1e-4)
    assert np.allclose(again.r, frame.r, atol=1e-8)


def test_plot_returns_a_figure_or_draws_into_the_given_axes(small_result):
    import matplotlib.pyplot as plt

    figure = small_result.plot()
    assert isinstance(figure, matplotlib.figure.Figure) and len(figure.axes) == 3
    fig, ax = plt.subplots()
    assert small_result.plot(ax=ax) is fig
    theta = ax.get_lines()[-1].get_ydata()
    assert np.allclose(theta, small_result.theta)
    plt.close("all")


def test_chart_places_a_known_modulation_at_its_frequency_and_depth():
    """r = L(1 + 0.05 cos 2 ω0 t) sits at Ω/ω0 = 2, ε = 0.05 on the chart."""
    omega0 = np.sqrt(9.81 / 10.0)
    t = np.linspace(0.0, 60.0, 6001)
    r = 10.0 * (1.0 + 0.05 * np.cos(2.0 * omega0 * t))
    placed = study.place_forcings({"pumping": (t, r)})
    assert placed.omega_ratio.iloc[0] == pytest.approx(2.0, rel=0.01)
    assert placed.epsilon.iloc[0] == pytest.approx(0.05, rel=0.02)
    figure = study.chart({"pumping": (t, r)}, length=10.0, resolution=30, tongues=1)
    assert len(figure.axes) >= 2  # the chart and the zoom around the forcing
    import matplotlib.pyplot as plt

    plt.close("all")


def test_importing_the_packages_and_the_cli_loads_no_solver(tmp_path):
    """The public names are imported on first use: ``import ocp, models, study.cli`` (what
    every command-line refusal pays for) loads neither CasADi nor numba nor python-control,
    and the first use of a name brings its module in."""
    script = ("import sys, ocp, models, study.cli\n"
              "heavy = ('casadi', 'numba', 'control', 'ocp.solve', 'models.charts')\n"
              "print(sorted(m for m in heavy if m in sys.modules))\n"
              "ocp.Problem, models.hill_chart\n"
              "print(sorted(m for m in heavy if m in sys.modules))\n")
    done = _run(["-c", script], tmp_path)
    assert done.returncode == 0, done.stderr
    before, after = done.stdout.strip().splitlines()
    assert before == "[]"
    assert "models.charts" in after and "numba" in after


def test_the_sweep_reads_fields_the_summary_writes(small_result):
    """study.schema lists the summary fields a sweep keeps; each is one the engine's
    summary() writes, of the type the schema says."""
    from study.schema import SWEEP_SUMMARY_FIELDS

    summary = small_result.summary()
    for name, kind in SWEEP_SUMMARY_FIELDS.items():
        assert name in summary, name
        assert isinstance(summary[name], (int, float) if kind is float else kind), name
