"""Every door, as a hostile user meets it: bad input is exit 2 and one line naming the key,
path or option, before any work (the output folder untouched); valid but unusual input
(numpy numbers, a byte-order mark, a long folder name) is accepted.

The classes: numbers at the door, small values, paths, start-up, animate's inputs, IPOPT
options, sizes. The small angles and the exported control have tests of their own
(test_small_angles.py, test_exported_control.py)."""

import decimal
import hashlib
import json
import math
import os
import re
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from models.checks import InputError
from ocp.problem import Collocation, Horizon, Limits, Pendulum, Problem, config_from_dict
from study.cli import main
from study.config import load_config
from study.folders import ResultFolder

ROOT = Path(__file__).resolve().parents[1]
DEFAULT = ROOT / "study" / "examples" / "default.toml"


def snapshot(folder: Path) -> dict[str, str]:
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def refused(capsys, argv: list[str], match: str) -> str:
    """Run the CLI; assert exit 2 and one stderr line matching ``match``."""
    code = main(argv)
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2, err
    assert len(err) == 1 and re.search(match, err[0]), err
    return err[0]


# --- numbers at the door ------------------------------------------------------------------
API_REFUSALS = [
    (lambda: Pendulum(theta="0.2"), r"pendulum.theta must be a number, got '0.2'"),
    (lambda: Pendulum(length=decimal.Decimal("10")),
     r"pendulum.length must be a number, got Decimal\('10'\)"),
    (lambda: Pendulum(theta=10**400), r"pendulum.theta = an integer of about 401 digits is "
                                      r"beyond the range of a double"),
    (lambda: Pendulum(omega=True), r"pendulum.omega must be a number, got True"),
    (lambda: Pendulum(g=np.bool_(True)), r"pendulum.g must be a number"),
    (lambda: Limits(max_length=np.float32(-np.inf)), r"limits.max_length must be finite"),
    (lambda: Limits(max_descent_rate=np.float32(-np.inf)),
     r"limits.max_descent_rate must not be -inf"),
    (lambda: Limits(stroke="1"), r"limits.stroke must be a number, got '1'"),
    (lambda: Horizon(duration=[60]), r"horizon.duration must be a number, got \[60\]"),
    (lambda: Collocation(intervals=np.float64(40)), r"method.intervals must be an integer"),
    (lambda: Collocation(scheme=["radau"]), r"method.scheme must be one of"),
    (lambda: Problem(pendulum="x"), r"problem.pendulum must be a Pendulum, got str"),
    (lambda: Problem(limits=Horizon()), r"problem.limits must be a Limits, got Horizon"),
    (lambda: config_from_dict({"pendulum": {"theta": 10**400}}),
     r"pendulum.theta = an integer of about 401 digits"),
]


@pytest.mark.parametrize(("build", "match"), API_REFUSALS)
def test_constructors_refuse_wrong_types_naming_the_field(build, match):
    with pytest.raises(InputError, match=match):
        build()


def test_numpy_numbers_are_accepted_and_stored_as_python_numbers():
    pendulum = Pendulum(theta=np.float32(0.25), length=np.int64(10), omega=np.float64(0))
    assert pendulum == Pendulum(theta=float(np.float32(0.25)), length=10.0, omega=0.0)
    assert type(pendulum.length) is float and type(pendulum.theta) is float
    limits = Limits(min_tension=np.float32(-np.inf), max_length=np.float64(np.inf))
    assert limits.min_tension == -np.inf and type(limits.min_tension) is float
    method = Collocation(intervals=np.int64(40), degree=np.int32(3))
    assert method == Collocation(intervals=40, degree=3) and type(method.intervals) is int


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"problem": "x"}, r"problem must be a Problem, got str"),
    ({"problem": Problem(), "method": 40}, r"method must be a Collocation, got int"),
    ({"problem": Problem(), "guesses": {"mine": [0.1, 0.2]}},
     r"guesses\['mine'\] must hold 400 finite cable speeds"),
    ({"problem": Problem(), "progress": "yes"}, r"progress must be True or False"),
    ({"problem": Problem(), "programme": "none"}, r"programme must be a QuarterSwingProgramme"),
])
def test_solve_refuses_wrong_arguments_naming_them(kwargs, match):
    from ocp.solve import solve

    with pytest.raises(InputError, match=match):
        solve(**kwargs)


TOML_REFUSALS = [
    ("[pendulum]\ntheta = 1" + "0" * 400 + "\n",
     r"pendulum.theta = an integer of about 401 digits is beyond the range of a double"),
    ("[pendulum]\ntheta = 1" + "0" * 5000 + "\n", r"case.toml: a value cannot be read"),
    ("[pendulum]\nlength = 'ten'\n", r"pendulum.length must be a number, got 'ten'"),
    ("[limits]\nstroke = 0.0\n", r"limits.stroke = 0.0 \(no cable travel allowed\): the "
                                 r"cable cannot move"),
    ("[horizon]\nduration = 5e-324\n", r"horizon.duration = 5e-324 s is shorter than 1e-06 s"),
]


@pytest.mark.parametrize(("toml", "match"), TOML_REFUSALS)
def test_solve_refuses_bad_numbers_in_the_toml(tmp_path, capsys, toml, match):
    config = tmp_path / "case.toml"
    config.write_text(toml)
    refused(capsys, ["solve", "--config", str(config), "--out", str(tmp_path / "out")], match)
    assert not (tmp_path / "out").exists()


OPTION_REFUSALS = [
    ("paper", ["--grid", "1"], "grid must be an integer >= 2, got 1"),
    ("paper", ["--r0", "-1"], "r0 must be positive, got -1.0"),
    ("paper", ["--r0", "0"], "r0 must be positive, got 0.0"),
    ("paper", ["--theta0", "4"], "theta0 must lie in (-pi, pi] rad, got 4.0"),
    ("paper", ["--theta0", "nan"], "theta0 must be a finite number"),
    ("poe", ["--start-length", "-1"], "--start-length must be positive, got -1.0"),
    ("poe", ["--end-length", "1"], "--end-length must exceed --start-length = 1.0 m, got 1.0"),
    ("poe", ["--end-length", "0.5"],
     "--end-length must exceed --start-length = 1.0 m, got 0.5"),
    ("poe", ["--theta", "4"], "--theta must lie in (-pi, pi] rad, got 4.0"),
    ("poe", ["--theta", "-3.1416"], "--theta must lie in (-pi, pi] rad, got -3.1416"),
    ("poe", ["--theta", "nan"], "--theta must be a finite number, got nan"),
    ("poe", ["--theta", "0"], "--theta must not be 0"),
    ("poe", ["--days", "nan"], "--days must be a number, got nan"),
    ("poe", ["--days", "0"], "--days must be positive, got 0.0"),
    ("poe", ["--dt", "0.5"], "--dt must be at most"),
    ("robust", ["--rigs", "1"], "--rigs"),
    ("robust", ["--rigs", "5", "--subset", "5"], "--subset"),
    ("robust", ["--seed", "-1"], "--seed"),
]
"""A command's option out of its range: (command, options, what the one line names)."""


@pytest.mark.parametrize(("command", "argv", "named"), OPTION_REFUSALS)
def test_a_bad_option_is_one_line_exit_2_and_nothing_written(command, argv, named, tmp_path,
                                                              refused_at_door):
    refused_at_door(main([command, "--quiet", "--out", str(tmp_path / "out"), *argv]), named)
    assert not (tmp_path / "out").exists()  # refused before any work


# --- paths --------------------------------------------------------------------------------
def _fifo(tmp: Path) -> str:
    path = tmp / "pipe.toml"
    os.mkfifo(path)
    return str(path)


@pytest.mark.parametrize(("config", "match"), [
    (lambda tmp: "", r"--config: an empty path \(''\)"),
    (lambda tmp: "/dev/zero", r"--config: '/dev/zero' is not a regular file"),
    (lambda tmp: "/dev/stdin", r"--config: '/dev/stdin' is not a regular file"),
    (_fifo, r"pipe.toml' is not a regular file"),
    (lambda tmp: str(tmp), r"is a folder, not a TOML file"),
    (lambda tmp: str(tmp / "missing.toml"), r"--config: no such file"),
])
def test_config_that_is_not_a_regular_file_is_refused(tmp_path, capsys, config, match):
    given = config(tmp_path)
    if given == "/dev/stdin" and not os.path.exists("/dev/stdin"):
        pytest.skip("no /dev/stdin")
    # stdin is a pipe here, never a regular file: the refusal must not read it
    refused(capsys, ["solve", "--config", given, "--out", str(tmp_path / "out")], match)


def test_a_byte_order_mark_is_accepted(tmp_path):
    config = tmp_path / "bom.toml"
    config.write_bytes(b"\xef\xbb\xbf[pendulum]\ntheta = 0.3\n")
    problem, _ = load_config(config)
    assert problem.pendulum.theta == 0.3


def test_out_refusals(tmp_path, capsys):
    refused(capsys, ["solve", "--out", ""], r"--out: an empty path \(''\)")
    loop_a, loop_b = tmp_path / "a", tmp_path / "b"
    loop_a.symlink_to(loop_b)
    loop_b.symlink_to(loop_a)
    refused(capsys, ["solve", "--out", str(loop_a)], r"a loop of symbolic links")
    refused(capsys, ["solve", "--out", str(tmp_path / ("x" * 300))], r"name is too long")


def test_a_lock_that_cannot_be_created_is_one_line(tmp_path, capsys):
    (tmp_path / ".out.lock").mkdir()  # the lock's path is taken by a folder
    refused(capsys, ["solve", "--config", str(DEFAULT), "--out", str(tmp_path / "out")],
            r"--out '.*out': cannot create its lock .*\.out\.lock")
    assert not (tmp_path / "out").exists()


def test_a_250_character_folder_name_works(tmp_path):
    target = tmp_path / ("r" * 250)
    for run in range(2):  # a first result, then a second one swapped in for it
        with ResultFolder(target, "solve") as folder:
            (folder.path / "summary.json").write_text(f'{{"run": {run}}}\n')
    assert json.loads((target / "summary.json").read_text()) == {"run": 1}
    assert sorted(p.name for p in tmp_path.iterdir()) == [target.name]


def test_all_never_overwrites_a_report_it_did_not_write(tmp_path, capsys):
    (tmp_path / "REPORT.md").write_text("# my own notes\n")
    before = snapshot(tmp_path)
    refused(capsys, ["all", "--out", str(tmp_path)],
            r"holds a REPORT.md that the study did not write")
    assert snapshot(tmp_path) == before


# --- start-up -----------------------------------------------------------------------------
def _cli(args: list[str], env: dict | None = None, **kwargs) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, *args], cwd=ROOT, capture_output=True, text=True,
                          timeout=120, env={**os.environ, "PYTHONPATH": str(ROOT),
                                            **(env or {})}, **kwargs)


def test_an_unknown_mplbackend_does_not_matter(tmp_path):
    done = _cli(["run_ocp.py", "solve", "--config", str(tmp_path / "none.toml"),
                 "--out", str(tmp_path / "out")], env={"MPLBACKEND": "nonsense"})
    assert done.returncode == 2 and done.stderr.strip().splitlines() == [
        f"error: --config: no such file {str(tmp_path / 'none.toml')!r}"]


def test_ctrl_c_during_the_imports_is_one_line_and_130():
    # KeyboardInterrupt raised by the import of study.cli itself, as Ctrl-C there would
    code = ("import builtins, runpy, sys\n"
            "real = builtins.__import__\n"
            "def hook(name, *a, **k):\n"
            "    if name == 'study.cli':\n"
            "        raise KeyboardInterrupt\n"
            "    return real(name, *a, **k)\n"
            "builtins.__import__ = hook\n"
            "sys.argv = ['run_ocp.py']\n"
            "runpy.run_path('run_ocp.py', run_name='__main__')\n")
    done = _cli(["-c", code])
    assert done.returncode == 130 and done.stderr.strip() == "interrupted", done.stderr


def test_ctrl_c_while_the_command_module_imports_is_one_line_and_130(monkeypatch, capsys):
    import study.cli

    def interrupted():
        raise KeyboardInterrupt

    monkeypatch.setattr(study.cli, "_select_agg", interrupted)
    assert main(["solve"]) == 130
    assert capsys.readouterr().err.strip() == "interrupted"


@pytest.mark.slow
def test_sigint_soon_after_start_is_one_line_and_130(tmp_path):
    """A real Ctrl-C 0.3 s in (during the imports of numpy, casadi and the command)."""
    import time

    process = subprocess.Popen(
        [sys.executable, "run_ocp.py", "solve", "--out", str(tmp_path / "out")], cwd=ROOT,
        stderr=subprocess.PIPE, text=True, env={**os.environ, "PYTHONPATH": str(ROOT)},
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    time.sleep(0.3)
    process.send_signal(signal.SIGINT)
    err = process.communicate(timeout=120)[1]
    assert process.returncode == 130 and "Traceback" not in err, err



def test_ctrl_c_inside_an_extension_import_is_interrupted_not_an_abort():
    """Ctrl-C while an extension module initialises surfaces as ImportError ("initialization
    failed", from a KeyboardInterrupt): one line and 130, and no abort at exit."""
    code = ("from study.cli import guarded\n"
            "def interrupted_import():\n"
            "    try:\n"
            "        raise KeyboardInterrupt\n"
            "    except KeyboardInterrupt as error:\n"
            "        raise ImportError('initialization failed') from error\n"
            "guarded(interrupted_import)\n"
            "print('still running')\n")
    done = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True,
                          text=True, env={**os.environ, "PYTHONPATH": str(ROOT)}, timeout=60)
    assert (done.returncode, done.stderr, done.stdout) == (130, "interrupted\n", "")

# --- animate's inputs ---------------------------------------------------------------------
SOLUTION = "t,theta,omega,r,u\n0,0.2,0,10,0.8\n1,0.1,-0.1,10.8,-0.4\n2,0.0,-0.2,10.4,\n"


def _solve_folder(tmp: Path, **files: str | bytes) -> Path:
    folder = tmp / "solve"
    folder.mkdir()
    contents = {"solution.csv": SOLUTION, "summary.json": '{"resimulated_gain": 1.5}', **files}
    for name, text in contents.items():
        path = folder / name.replace("_csv", ".csv").replace("_json", ".json")
        path.write_bytes(text if isinstance(text, bytes) else text.encode())
    return folder


@pytest.mark.parametrize(("files", "extra", "match"), [
    ({"summary.json": "{not json"}, [], r"summary.json' is not readable JSON"),
    ({"summary.json": "[1, 2]"}, [], r"summary.json' must hold a JSON object, got list"),
    ({"solution.csv": b"t,theta,omega,r,u\n0,0.2,0,10,0.8\n\xff\xfe,1,1,1,1\n"}, [],
     r"cannot read the optimum .*solution.csv"),
    ({"comparison.csv": "label,gain\nx,1.2\n"}, [], r"comparison.csv' has no column forcing"),
    ({"solution.csv": SOLUTION.replace("0.1,-0.1", "nan,-0.1")}, [],
     r"solution.csv' holds values that are not finite numbers"),
    ({"solution.csv": "t,theta,omega,r,u\n2,0.2,0,10,0.8\n1,0.1,0,10,0.8\n0,0,0,10,\n"}, [],
     r"the time column t of .*solution.csv' is not strictly increasing"),
    ({}, ["--fps", "1e-9"], r"--fps must lie in \[0.01, 100\]"),
])
def test_animate_refuses_bad_inputs_at_the_door(tmp_path, capsys, files, extra, match):
    folder = _solve_folder(tmp_path, **files)
    refused(capsys, ["animate", "--solution", str(folder), "--out", str(tmp_path / "anim"),
                     *extra], match)
    assert not (tmp_path / "anim").exists()


# --- IPOPT options ------------------------------------------------------------------------
@pytest.mark.parametrize(("options", "match"), [
    ({"max_iter": 10**20}, r"ipopt_options max_iter must be an integer in \[-2147483648, "),
    ({"max_iter": 1e20}, r"ipopt_options max_iter must be an integer, got 1e\+20"),
    ({"option_file_name": "/etc/passwd"}, r"ipopt_options option_file_name is not accepted"),
    ({"print_level": 12}, r"ipopt_options print_level = 12: at most 5"),
    ({"bogus_option": 1}, r"ipopt_options bogus_option: IPOPT has no such option"),
])
def test_the_api_checks_ipopt_options_as_the_cli_does(options, match):
    from ocp.solve import solve

    with pytest.raises(InputError, match=match):
        solve(Problem(), ipopt_options=options)


@pytest.mark.parametrize(("option", "match"), [
    ("max_iter=1e20", r"--ipopt max_iter must be an integer, got 1e\+20"),
    ("max_iter=100000000000000000000", r"--ipopt max_iter must be an integer in"),
    ("option_file_name=/etc/passwd", r"--ipopt option_file_name is not accepted"),
])
def test_the_cli_refuses_the_same_ipopt_options(tmp_path, capsys, option, match):
    refused(capsys, ["solve", "--ipopt", option, "--out", str(tmp_path / "out")], match)


# --- noise --------------------------------------------------------------------------------
KERNELS = """
from numba import njit


@njit(cache=True)
def twice(x):
    return 2.0 * x


@njit(cache=True)
def thrice(x):
    return 3.0 * twice(x) / 2.0
"""

NOTICE = """
import logging, sys
sys.path.insert(0, sys.argv[1])
logging.basicConfig(level=logging.INFO, format="%(message)s")
from study.commands import announce_compile
announce_compile(("kernels",))
announce_compile(("kernels",))
import kernels
print(kernels.twice(1.0) + kernels.thrice(1.0))
"""


@pytest.mark.slow  # two processes that import numba and compile
def test_the_compile_notice_is_once_per_process_and_only_when_it_compiles(tmp_path):
    (tmp_path / "kernels.py").write_text(KERNELS)
    env = {"NUMBA_CACHE_DIR": str(tmp_path / "cache")}
    first, second = (_cli(["-c", NOTICE, str(tmp_path)], env=env) for _ in range(2))
    assert first.returncode == second.returncode == 0, first.stderr + second.stderr
    notices = [line for line in first.stderr.splitlines() if "compiling kernels" in line]
    assert len(notices) == 1, first.stderr  # two kernels compiled, one line
    assert "compiling" not in second.stderr  # loaded from the cache: nothing compiles


# --- sizes --------------------------------------------------------------------------------
@pytest.mark.slow  # expands and checks a hundred cases
def test_a_sweep_past_its_time_limit_is_refused_before_it_starts(tmp_path, capsys):
    from study.sweep import CASE_SECONDS, MAX_SWEEP_HOURS

    config = tmp_path / "fine.toml"
    config.write_text("[method]\nintervals = 8000\n")  # 20 x CASE_SECONDS per case
    cases = math.ceil(MAX_SWEEP_HOURS * 3600 / (20 * CASE_SECONDS)) + 1
    strokes = ",".join(str(10 + k) for k in range(cases))
    argv = ["sweep", "--config", str(config), "--vary", f"limits.stroke={strokes}",
            "--workers", "1", "--out", str(tmp_path / "sweep")]
    refused(capsys, argv, rf"the sweep has {cases} cases to solve, estimated .* h on 1 "
                          rf"worker\(s\) .* more than {MAX_SWEEP_HOURS:g} h; pass --yes")
    assert not (tmp_path / "sweep").exists()


# --- leftovers ----------------------------------------------------------------------------
@pytest.mark.slow  # a real sweep on a pool of two workers, interrupted after its first case
def test_ctrl_c_during_a_sweep_leaves_no_leaked_semaphore(tmp_path):
    import time

    config = tmp_path / "tiny.toml"
    config.write_text("[horizon]\nduration = 4.0\n[method]\nintervals = 16\n")
    out = tmp_path / "sweep"
    process = subprocess.Popen(
        [sys.executable, "run_ocp.py", "--quiet", "sweep", "--config", str(config), "--vary",
         # enough cases that the sweep is still running when its first one is published
         "limits.stroke=" + ",".join(str(k) for k in range(1, 33)), "--workers", "2",
         "--out", str(out)], cwd=ROOT,
        stderr=subprocess.PIPE, text=True, start_new_session=True,
        env={**os.environ, "PYTHONPATH": str(ROOT), "OMP_NUM_THREADS": "1"})
    deadline = time.monotonic() + 240
    while not any((out / "cases").glob("*.json")) and time.monotonic() < deadline:
        time.sleep(0.2)
    os.killpg(process.pid, signal.SIGINT)  # as a terminal's Ctrl-C: the whole group
    err = process.communicate(timeout=120)[1]
    assert process.returncode == 130 and err.strip() == "interrupted", err
    assert "leaked" not in err


def test_an_interrupted_sweep_leaves_no_empty_unmarked_folder(tmp_path):
    target = tmp_path / "sweep"
    with pytest.raises(KeyboardInterrupt):
        with ResultFolder(target, "sweep", carry=("cases",)):
            assert (target / "cases").is_dir()
            raise KeyboardInterrupt
    assert not target.exists() and list(tmp_path.iterdir()) == []
