"""The command line: the default command, and bad input refused before any work starts
with one line naming the value, the output folder left byte-for-byte as it was."""

import hashlib
import re
from pathlib import Path

import pytest

from study.cli import _with_default_command, main

ROOT = Path(__file__).resolve().parents[1]


def snapshot(folder: Path) -> dict[str, str]:
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.fixture
def results(tmp_path):
    folder = tmp_path / "results"
    (folder / "solve").mkdir(parents=True)
    (folder / "solve" / "solution.csv").write_text("t,theta\n0,0.2\n")
    (folder / "solve" / "summary.json").write_text('{"success": true}\n')
    (folder / "REPORT.md").write_text("# an earlier report\n")
    return folder


def write_toml(tmp_path, text: str) -> Path:
    path = tmp_path / "case.toml"
    path.write_text(text)
    return path


def test_no_subcommand_runs_the_whole_study():
    assert _with_default_command([]) == ["all"]
    assert _with_default_command(["--out", "x"]) == ["all", "--out", "x"]
    assert _with_default_command(["--quiet", "paper"]) == ["--quiet", "paper"]
    # an option's value that names a subcommand is not the subcommand
    assert _with_default_command(["--skip", "poe"]) == ["all", "--skip", "poe"]


def test_help_exits_zero(capsys):
    assert main(["--help"]) == 0
    assert "solve" in capsys.readouterr().out


@pytest.mark.parametrize("argv, match", [
    (["--grid", "1"], r"--grid must be an integer >= 2, got 1"),
    (["--resolution", "0"], r"--resolution must be an integer >= 2, got 0"),
    (["--bogus"], r"unrecognized arguments: --bogus"),
])
def test_whole_study_refuses_bad_input(results, capsys, argv, match):
    before = snapshot(results)
    assert main([*argv, "--out", str(results)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and re.search(match, err[0]), err
    assert snapshot(results) == before


@pytest.mark.parametrize("toml, match", [
    ("[pendulum]\nlenght = 3.0\n", r"unknown key in \[pendulum\]: lenght"),
    ("[pendulum]\nlength = 'long'\n", r"pendulum.length must be a number, got 'long'"),
    ("[pendulum]\nlength = -2.0\n", r"pendulum.length must be positive, got -2.0"),
    ("[pendulum]\ntheta = nan\n", r"pendulum.theta must be a finite number, got nan"),
    ("[pendulum]\ntheta = 3.2\n", r"pendulum.theta must lie in \(-pi, pi\] rad, got 3.2"),
    ("[limits]\nmin_length = 20.0\n", r"pendulum.length = 10.0 lies outside"),
    ("[limits]\nmin_descent_rate = 1.0\n", r"limits.min_descent_rate = 1.0 exceeds"),
    ("[limits]\nmin_descent_rate = 0.05\nstroke = 1.0\n", r"limits.stroke = 1.0 m is less"),
    ("[horizon]\nduration = -5.0\n", r"horizon.duration must be positive, got -5.0"),
    ("[method]\nscheme = 'euler'\n", r"method.scheme must be one of"),
    ("[limits]\nmax_angle = -1.0\n", r"limits.max_angle must be positive, got -1.0"),
    ("[limits]\nmax_angle = nan\n", r"limits.max_angle must be a number, got nan"),
    ("[limits]\nmin_tension = nan\n", r"limits.min_tension must be a number, got nan"),
    ("[pendulum]\ntheta = 1.0\n[limits]\nmax_angle = 0.5\n",
     r"\|pendulum.theta\| = 1.0 rad, beyond limits.max_angle = 0.5"),
    ("[pendulum]\ntheta = 2.0\n", r"tension .* = -4.08.* is below limits.min_tension = 0.0"),
    ("[pendulum]\ntheta = 0.0\nomega = 0.5\n[limits]\nmin_tension = 12.5\n",
     r"tension .* = 12.31 m/s\^2 is below limits.min_tension = 12.5"),
])
def test_solve_refuses_bad_config(tmp_path, results, capsys, toml, match):
    before = snapshot(results)
    code = main(["solve", "--config", str(write_toml(tmp_path, toml)),
                 "--out", str(results / "solve")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert len(err) == 1 and re.search(match, err[0]), err
    assert snapshot(results) == before


def test_out_that_is_a_file_is_refused(tmp_path, capsys):
    target = tmp_path / "taken"
    target.write_text("not a folder")
    assert main(["solve", "--out", str(target)]) == 2
    assert "--out must be a folder" in capsys.readouterr().err
    assert target.read_text() == "not a folder"


def test_failed_solve_exits_one_and_keeps_the_previous_result(tmp_path, results, capsys):
    config = write_toml(tmp_path, "[horizon]\nduration = 10.0\n[method]\nintervals = 40\n")
    before = snapshot(results)
    code = main(["solve", "--config", str(config), "--out", str(results / "solve"),
                 "--ipopt", "max_iter=2", "--quiet"])
    after = snapshot(results)
    assert code == 1
    assert "solve failed: Maximum_Iterations_Exceeded" in capsys.readouterr().err
    failed = (results / "solve" / "summary.failed.json").read_text()
    assert '"success": false' in failed and "Maximum_Iterations_Exceeded" in failed
    del after["solve/summary.failed.json"], after["solve/.poe-ocp-result"]
    assert after == before  # the previous result, byte for byte, and nothing else


def test_every_figure_the_committed_report_links_exists():
    report = ROOT / "results" / "REPORT.md"
    if not report.is_file():
        pytest.skip("results/ not generated in this checkout")
    links = re.findall(r"\]\(([^)]+)\)", report.read_text())
    assert links
    missing = [link for link in links if not (report.parent / link).is_file()]
    assert not missing
