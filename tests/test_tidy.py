"""A tidy run: defaults in every ``--help``, the choices for an unknown command, log lines
that never run into a progress bar, the numba compile announced, a progress bar over the
Poe descent that does not change it, ``all --force`` reaching the sweep's cache, and the
same files from the same run twice."""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from models.poe import FORCINGS, PoeScenario, simulate_poe
from study.cli import build_parser, main
from study.commands import SUBCOMMANDS

pytestmark = pytest.mark.slow  # end to end: solves, subprocesses, whole commands

REPO = Path(__file__).resolve().parents[1]


def _options(command: str) -> list[argparse.Action]:
    """The options of ``command``'s parser."""
    parser = build_parser(command)
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return sub.choices[command]._actions


@pytest.mark.parametrize("command", SUBCOMMANDS)
def test_every_help_shows_every_default(command, capsys):
    assert main([command, "--help"]) == 0
    text = " ".join(capsys.readouterr().out.split())  # argparse wraps lines
    shown = [a for a in _options(command)
             if a.default not in (None, False, [], argparse.SUPPRESS) and a.help is not None]
    assert shown, "no option with a default?"
    for action in shown:
        assert f"(default: {action.default})" in text, (action.dest, text)
    assert "SPEC" not in text and "../" not in text  # help names only files in the repo


def test_top_level_help_lists_every_command(capsys):
    assert main(["--help"]) == 0
    text = capsys.readouterr().out
    assert all(re.search(rf"^\s+{name}\s", text, flags=re.M) for name in SUBCOMMANDS)


@pytest.mark.parametrize("argv", [["bogus"], ["--quiet", "solv"], ["sweeep", "--vary", "x"]])
def test_an_unknown_command_lists_the_choices(argv, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert f"invalid choice: '{[w for w in argv if not w.startswith('-')][0]}' (choose from " \
           "'paper', 'solve', 'mathieu', 'sweep', 'poe', 'animate', 'demo', 'robust', 'all')" in err


def test_the_study_with_force_solves_the_sweep_again():
    from study.commands.all import _part_values, part_arguments

    parser = build_parser("all")
    forced = parser.parse_args(["all", "--force"])
    sweep = part_arguments("sweep", **_part_values("sweep", forced, Path("r")))
    assert forced.force and sweep.force and sweep.out == str(Path("r") / "sweep")
    plain = parser.parse_args(["all"])
    assert not part_arguments("sweep", **_part_values("sweep", plain, Path("r"))).force


def test_a_part_is_refused_an_option_it_does_not_define():
    """The study's parts are composed by calling them: a value a part's own parser does not
    define fails when ``all`` builds the part's arguments, before any work."""
    from study.commands.all import part_arguments

    assert part_arguments("paper", grid=5, quiet=True).grid == 5
    with pytest.raises(TypeError, match="the paper part has no option resolution"):
        part_arguments("paper", resolution=5)


def test_log_lines_never_run_into_a_progress_bar(tmp_path):
    """``paper`` logs a line after each of its stages while its bar over the stages is on
    screen: each line must start a line of its own (tqdm clears the bar first)."""
    done = subprocess.run([sys.executable, str(REPO / "run_ocp.py"), "paper", "--grid", "2",
                           "--out", str(tmp_path / "paper")], cwd=tmp_path,
                          env={**os.environ, "PYTHONPATH": str(REPO)}, capture_output=True,
                          text=True, timeout=300, check=False)
    assert done.returncode == 0, done.stderr
    assert "it/s" in done.stderr or "s/it" in done.stderr  # the bar was drawn
    logged = [line for line in done.stderr.split("\n") if "done in" in line]
    assert len(logged) == 4  # uniform lengthening, impulse runs, over the top, energy map
    for line in logged:
        last = line.split("\r")[-1]  # what the terminal shows once the line is written
        assert re.fullmatch(r"(\x1b\[A)?\s*paper: .* done in [0-9.]+ s\s*", last), repr(line)


def test_the_first_compile_is_announced_before_it_starts(tmp_path):
    """With an empty numba cache, ``paper`` says it is compiling when numba starts to (its
    own lines about the run may come first); the run is stopped once it has said so (the
    compile itself takes a while)."""
    env = {**os.environ, "PYTHONPATH": str(REPO), "NUMBA_CACHE_DIR": str(tmp_path / "nb")}
    child = subprocess.Popen([sys.executable, str(REPO / "run_ocp.py"), "paper",
                              "--grid", "2", "--out", str(tmp_path / "paper")], cwd=tmp_path,
                             env={**env, "PYTHONUNBUFFERED": "1"}, stderr=subprocess.PIPE,
                             text=True)
    lines = []
    try:
        while len(lines) < 5 and not lines[-1:] == [""]:
            lines.append(child.stderr.readline())
            if lines[-1].startswith("compiling kernels (first run only, cached afterwards)"):
                break
    finally:
        child.kill()
        child.wait()
    assert lines[-1].startswith("compiling kernels (first run only, cached afterwards)"), lines
    assert not any("done in" in line for line in lines), lines  # before any work finished
    warm = subprocess.run([sys.executable, "-c", "from models.fastsim import "
                           "uncached_kernels as u; print(len(u(('models.fastsim',))))"],
                          env={**os.environ, "PYTHONPATH": str(REPO)}, capture_output=True,
                          text=True, check=True)
    cold = subprocess.run([sys.executable, "-c", "from models.fastsim import "
                           "uncached_kernels as u; print(len(u(('models.fastsim',))))"],
                          env=env, capture_output=True, text=True, check=True)
    assert int(cold.stdout) > int(warm.stdout)  # an empty cache has nothing compiled


def test_the_poe_progress_reports_the_descent_and_does_not_change_it(monkeypatch):
    import models.poe

    monkeypatch.setattr(models.poe, "PROGRESS_INTERVAL_S", 0.01)
    scenario = PoeScenario(start_length=1.0, end_length=1.5, days=1.0 / 24.0, theta0=0.05)
    quiet, _ = simulate_poe(scenario, ("uniform", "heuristic"))
    fractions = []
    started = time.perf_counter()
    shown, _ = simulate_poe(scenario, ("uniform", "heuristic"), progress=fractions.append)
    assert time.perf_counter() - started < 60
    assert fractions[-1] == 1.0 and fractions == sorted(fractions)
    assert all(0.0 <= f <= 1.0 for f in fractions) and len(fractions) >= 2
    for name in ("uniform", "heuristic"):
        assert np.array_equal(shown[name].amplitude, quiet[name].amplitude)
        assert shown[name].t_end == quiet[name].t_end and name in FORCINGS


def test_the_same_run_twice_writes_the_same_tracked_files(tmp_path):
    """Two ``mathieu`` runs: every file but the untracked timings byte-identical."""
    argv = ["mathieu", "--quiet", "--resolution", "24", "--tongues", "2", "--amplitudes", "0.5",
            "--amplitude-grid", "21", "7"]
    folders = [tmp_path / "a", tmp_path / "b"]
    for folder in folders:
        assert main([*argv, "--out", str(folder)]) == 0
    files = [{p.name: p.read_bytes() for p in folder.iterdir()} for folder in folders]
    timings = [files[0].pop("mathieu_timing.json"), files[1].pop("mathieu_timing.json")]
    assert files[0] == files[1] and len(files[0]) >= 7
    assert b"chart_seconds" in timings[0] and b"chart_seconds" not in files[0][
        "mathieu_config.json"]
