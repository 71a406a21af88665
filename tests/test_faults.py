"""Faults and bad input, through the command line in a subprocess, with the exact promise:

- bad input: exit 2 and one line naming the key, option or path, before any NLP is built
  (CasADi's ``nlpsol`` is booby-trapped in the child) and with nothing written anywhere;
- a failure, an interrupt or a full disk: the result folder is the old result or the new
  one, never a mix (compared file by file);
- concurrent use: refused, naming the pid of the run that holds the folder;
- hangs: a refusal in bounded time, and no process outliving the sweep's driver.

Problems are tiny (T = 4 s, 16 intervals; under a second per solve).
"""

from __future__ import annotations

import hashlib
import http.server
import json
import os
import random
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pandas as pd
import pytest

from study.folders import MARKER

pytestmark = pytest.mark.slow  # end to end: solves, subprocesses, whole commands

REPO = Path(__file__).resolve().parents[1]
CLI = str(REPO / "run_ocp.py")
TINY = "[horizon]\nduration = 4.0\n\n[method]\nintervals = 16\n"

TRIPWIRE = """
import sys
import casadi

def _no_nlp(*args, **kwargs):
    raise SystemExit("TRIPWIRE: an NLP was built before the input was refused")

casadi.nlpsol = _no_nlp
from study.cli import main
sys.exit(main(sys.argv[1:]))
"""


def run_cli(*argv, cwd: Path, env: dict | None = None, timeout: float = 300,
            tripwire: bool = False) -> subprocess.CompletedProcess:
    """``python run_ocp.py ARGV`` in ``cwd`` (the checkout's code), or the same main()
    with ``casadi.nlpsol`` booby-trapped."""
    command = [sys.executable, "-c", TRIPWIRE] if tripwire else [sys.executable, CLI]
    environment = {**os.environ, "PYTHONPATH": str(REPO), **(env or {})}
    return subprocess.run([*command, *map(str, argv)], cwd=cwd, env=environment,
                          capture_output=True, text=True, timeout=timeout, check=False)


def tree(folder: Path) -> dict[str, str]:
    """Every file and folder under ``folder`` (hidden ones included), with a content hash."""
    return {p.relative_to(folder).as_posix(): (hashlib.sha256(p.read_bytes()).hexdigest()
                                               if p.is_file() else "dir")
            for p in sorted(folder.rglob("*"))}


def result(folder: Path) -> dict[str, bytes]:
    """A result folder's files, without the wall times (which differ from run to run)."""
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())
            if p.is_file() and not p.name.endswith("_timing.json")}


def one_line(done: subprocess.CompletedProcess) -> str:
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1, done.stderr
    assert "Traceback" not in done.stderr and "TRIPWIRE" not in done.stderr
    return lines[0]


@pytest.fixture
def workdir(tmp_path) -> Path:
    (tmp_path / "tiny.toml").write_text(TINY)
    return tmp_path


def _config(text: str) -> str:
    return TINY.replace("[method]", text + "\n[method]") if text.startswith("[pendulum]") \
        or text.startswith("[limits]") else text


# --- bad input: one line, exit 2, no NLP, nothing written ---------------------------------

def _file_under(tmp: Path) -> list:
    (tmp / "afile").write_text("not a folder\n")
    return ["solve", "--config", "tiny.toml", "--out", "afile/solve"]


def _file_as_out(tmp: Path) -> list:
    (tmp / "afile").write_text("not a folder\n")
    return ["solve", "--config", "tiny.toml", "--out", "afile"]


def _foreign_folder(tmp: Path) -> list:
    (tmp / "mine").mkdir()
    (tmp / "mine" / "thesis.tex").write_text("precious\n")
    return ["solve", "--config", "tiny.toml", "--out", "mine"]


def _other_commands_result(tmp: Path) -> list:
    (tmp / "charts").mkdir()
    (tmp / "charts" / MARKER).write_text("mathieu\n")
    (tmp / "charts" / "mathieu_config.json").write_text("{}\n")
    return ["solve", "--config", "tiny.toml", "--out", "charts"]


def _cases_is_a_file(tmp: Path) -> list:
    (tmp / "sw").mkdir()
    (tmp / "sw" / "cases").write_text("not the cache\n")
    return ["sweep", "--config", "tiny.toml", "--vary", "limits.stroke=1,2", "--out", "sw"]


def _non_utf8_toml(tmp: Path) -> list:
    (tmp / "latin1.toml").write_bytes("[pendulum]\n# longueur \xe0 10 m\nlength = 10.0\n"
                                      .encode("latin-1"))
    return ["solve", "--config", "latin1.toml", "--out", "o"]


def _non_utf8_forcings(tmp: Path) -> list:
    (tmp / "f.csv").write_bytes(b"label,omega_ratio,epsilon\nd\xe9j\xe0,2.0,0.1\n")
    return ["mathieu", "--forcings", "f.csv", "--resolution", "10", "--out", "o"]


def _toml(text: str, *extra: str):
    def setup(tmp: Path) -> list:
        (tmp / "case.toml").write_text(_config(text))
        return ["solve", "--config", "case.toml", "--out", "o", *extra]
    return setup


def _argv(*argv: str):
    return lambda tmp: list(argv)


REFUSALS = [
    # (id, setup(tmp) -> argv, text the one line must contain)
    ("toml-not-utf8", _non_utf8_toml, "latin1.toml: not UTF-8 text (byte 0xe0"),
    ("forcings-not-utf8", _non_utf8_forcings, "--forcings 'f.csv': not UTF-8 text"),
    ("omega-overflows", _toml("[pendulum]\nomega = 1e300"),
     "pendulum.omega = 1e+300 rad/s"),
    ("length-overflows", _toml("[pendulum]\nlength = 1e200\n[limits]\nmax_length = inf"),
     "E(0) = r^2 omega^2/2 + g r (1 - cos theta) overflows"),
    ("theta-tiny", _toml("[pendulum]\ntheta = 1e-300"),
     "pendulum.theta = 1e-300 rad, pendulum.omega = 0.0 rad/s, pendulum.length = 10.0 m, "
     "pendulum.g = 9.81 m/s^2: the initial angular energy E(0) is 0 to double precision"),
    ("theta-pi-taut", _toml("[pendulum]\ntheta = 3.141592653589793"),
     "cable tension g cos(theta) + r omega^2 = -9.81 m/s^2 is below limits.min_tension"),
    ("cable-fixed", _toml("[limits]\nmin_length = 10.0\nmax_length = 10.0"),
     "limits.min_length = limits.max_length = 10.0: the cable cannot move"),
    ("intervals-too-few", _toml("[method]\nintervals = 2"),
     "method.intervals must be an integer >= 8, got 2"),
    ("intervals-huge", _toml("[method]\nintervals = 10000000"),
     "method.intervals = 10000000 at method.degree = 3 makes an NLP of up to 140,000,003"),
    ("horizon-of-years", _toml("[horizon]\nduration = 1e9\n[method]\nintervals = 400"),
     "method.intervals = 400 is too coarse for horizon.duration = 1000000000.0 s"),
    ("refine-too-big", _toml("[method]\nintervals = 10000", "--refine"),
     "--refine solves on 2 x method.intervals = 20000"),
    ("ipopt-unknown", _argv("solve", "--config", "tiny.toml", "--out", "o", "--ipopt",
                            "max_iters=5"),
     "--ipopt max_iters: IPOPT has no such option (did you mean max_iter"),
    ("ipopt-type", _argv("solve", "--config", "tiny.toml", "--out", "o", "--ipopt",
                         "max_iter=2.5"), "--ipopt max_iter must be an integer, got 2.5"),
    ("ipopt-range", _argv("solve", "--config", "tiny.toml", "--out", "o", "--ipopt",
                          "tol=-1"), "--ipopt tol must satisfy 0 < tol, got -1"),
    ("ipopt-value", _argv("solve", "--config", "tiny.toml", "--out", "o", "--ipopt",
                          "mu_strategy=fastest"),
     "--ipopt mu_strategy: 'fastest' is not one of 'monotone', 'adaptive'"),
    ("ipopt-solver-not-loadable", _argv("solve", "--config", "tiny.toml", "--out", "o",
                                        "--ipopt", "linear_solver=custom"),
     "--ipopt linear_solver: 'custom' is one of IPOPT's linear solvers, but this IPOPT build "
     "cannot load it"),
    ("ipopt-print-level", _argv("solve", "--config", "tiny.toml", "--out", "o", "--ipopt",
                                "print_level=12"), "--ipopt print_level = 12: at most 5"),
    ("out-under-a-file", _file_under, "--out 'afile/solve': "),
    ("out-is-a-file", _file_as_out, "--out must be a folder, but 'afile' is a file"),
    ("out-holds-other-files", _foreign_folder,
     "--out 'mine' holds files that are not a solve result (e.g. 'thesis.tex')"),
    ("out-holds-another-result", _other_commands_result,
     "--out 'charts' holds a mathieu result, not a solve result"),
    ("sweep-cases-is-a-file", _cases_is_a_file,
     "--out 'sw': 'cases' in it must be a folder"),
    ("sweep-bad-case", _argv("sweep", "--config", "tiny.toml", "--vary",
                             "method.intervals=2,100", "--out", "sw"),
     "case method.intervals=2: method.intervals must be an integer >= 8, got 2"),
    ("paper-grid-memory", _argv("paper", "--grid", "100000", "--out", "p"),
     "--grid = 100000: the 100000 x 100000 energy map would need about"),
    ("study-resolution", _argv("all", "--resolution", "5000", "--out", "results"),
     "--resolution must be an integer in [2, 4000], got 5000"),
    ("poe-years", _argv("poe", "--days", "1e6", "--out", "p"),
     "--days 1000000.0 at --dt 0.001 s is 8.64e+13 RK4 steps per forcing"),
    ("unknown-command", _argv("bogus", "--out", "o"),
     "argument COMMAND: invalid choice: 'bogus' (choose from 'paper', 'solve', 'mathieu', "
     "'sweep', 'poe', 'animate', 'demo', 'robust', 'all')"),
    ("animate-no-solution", _argv("animate", "--solution", "nothing", "--out", "a"),
     "--solution: no solution.csv in 'nothing' (run `solve` first)"),
    ("animate-frames", _argv("animate", "--frames", "1", "--out", "a"),
     "--frames must be an integer in [2, 2000], got 1"),
    ("study-animate-without-solve", _argv("all", "--skip", "solve", "--out", "results"),
     "--solution: no solution.csv in 'results/solve' (run `solve` first)"),
]


@pytest.mark.parametrize("setup, named", [pytest.param(s, n, id=i) for i, s, n in REFUSALS])
def test_bad_input_is_one_line_exit_2_before_any_nlp_and_nothing_written(workdir, setup,
                                                                        named):
    argv = setup(workdir)
    before = tree(workdir)
    done = run_cli(*argv, "--quiet", cwd=workdir, tripwire=True)
    assert done.returncode == 2, done.stderr
    line = one_line(done)
    assert line.startswith("error: ") and named in line, line
    assert tree(workdir) == before  # nothing written: no folder, no lock, no staging


def test_a_read_only_folder_is_refused_at_the_door(workdir):
    """``--out`` inside a read-only folder (a read-only bind mount: root ignores modes)."""
    (workdir / "ro").mkdir()
    ro = workdir / "ro"
    script = (f"mount --bind {ro} {ro} && mount -o remount,bind,ro {ro} && "
              f"exec {sys.executable} -c '{TRIPWIRE}' solve --config tiny.toml "
              f"--out ro/solve --quiet")
    done = _in_mount_namespace(script, workdir)
    assert done.returncode == 2, done.stderr
    line = one_line(done)
    assert "--out 'ro/solve': cannot write in" in line and "read-only" in line
    assert not any((workdir / "ro").iterdir())


def _in_mount_namespace(script: str, cwd: Path) -> subprocess.CompletedProcess:
    """Run a shell script in a private mount namespace (skip where that is not allowed)."""
    if shutil.which("unshare") is None:
        pytest.skip("no unshare(1)")
    probe = subprocess.run(["unshare", "-m", "--propagation", "private", "true"],
                           capture_output=True, check=False)
    if probe.returncode != 0:
        pytest.skip("mount namespaces are not permitted here")
    environment = {**os.environ, "PYTHONPATH": str(REPO)}
    return subprocess.run(["unshare", "-m", "--propagation", "private", "sh", "-c", script],
                          cwd=cwd, env=environment, capture_output=True, text=True,
                          timeout=300, check=False)


# --- a part that cannot run is skipped, with a note -----------------------------------------

@pytest.mark.parametrize("config, note", [
    (TINY.replace("[method]", "[limits]\nlet_speed = 0.0\n\n[method]"),
     "the impulse heuristic needs limits.let_speed > 0, got 0.0"),
    (TINY.replace("duration = 4.0", "duration = 4.0005"),
     "horizon.duration = 4.0005 s is not a whole number of steps"),
], ids=["no-let-out-speed", "horizon-not-whole-steps"])
def test_a_comparison_that_cannot_run_is_skipped_with_a_note(workdir, config, note):
    from study.report import build_report

    (workdir / "case.toml").write_text(config)
    done = run_cli("solve", "--config", "case.toml", "--out", "solve", "--quiet", cwd=workdir)
    assert done.returncode == 0, done.stderr
    assert note in one_line(done)
    summary = json.loads((workdir / "solve" / "summary.json").read_text())
    assert summary["success"] and note in summary["comparison_skipped"]
    assert not (workdir / "solve" / "comparison.csv").exists()
    report = build_report(workdir)
    assert "The comparison with the heuristic was skipped: " in report and note in report


# --- the result folder: the old result or the new one, never a mix ------------------------

@pytest.fixture(scope="module")
def good(tmp_path_factory) -> Path:
    """A good result of the tiny problem."""
    root = tmp_path_factory.mktemp("good")
    (root / "tiny.toml").write_text(TINY)
    done = run_cli("solve", "--config", "tiny.toml", "--out", "solve", "--quiet", cwd=root)
    assert done.returncode == 0, done.stderr
    return root / "solve"


def test_a_failed_solve_keeps_the_good_result_and_reports_beside_it(workdir, good):
    shutil.copytree(good, workdir / "solve")
    before = tree(workdir / "solve")
    done = run_cli("solve", "--config", "tiny.toml", "--out", "solve", "--ipopt",
                   "max_iter=1", "--quiet", cwd=workdir)
    assert done.returncode == 1
    line = one_line(done)
    assert "solve failed: Maximum_Iterations_Exceeded" in line and "summary.failed.json" in line
    after = tree(workdir / "solve")
    failed = json.loads((workdir / "solve" / "summary.failed.json").read_text())
    assert not failed["success"] and failed["status"] == "Maximum_Iterations_Exceeded"
    del after["summary.failed.json"]
    assert after == before
    # the next good run replaces the whole folder, the failure note included
    done = run_cli("solve", "--config", "tiny.toml", "--out", "solve", "--quiet", cwd=workdir)
    assert done.returncode == 0 and result(workdir / "solve") == result(good)


def test_a_folder_where_summary_json_should_be_is_replaced_with_the_result(workdir, good):
    shutil.copytree(good, workdir / "solve")
    (workdir / "solve" / "summary.json").unlink()
    (workdir / "solve" / "summary.json").mkdir()
    (workdir / "solve" / "summary.json" / "stray.txt").write_text("x\n")
    done = run_cli("solve", "--config", "tiny.toml", "--out", "solve", "--quiet", cwd=workdir)
    assert done.returncode == 0, done.stderr
    assert result(workdir / "solve") == result(good)
    assert sorted(p.name for p in workdir.iterdir()) == ["solve", "tiny.toml"]  # no leftovers


def test_a_full_disk_is_one_line_naming_the_folder_and_the_free_space(workdir, good):
    """A tmpfs with room for one result and a third of another: the staging folder fills
    it. The folder must be the good result, byte for byte, afterwards."""
    size_kib = sum(p.stat().st_size for p in good.iterdir()) // 1024
    script = (f"mount -t tmpfs -o size={size_kib + size_kib // 3 + 64}k tmpfs disk && "
              f"cp -a {good} disk/solve && "
              f"{sys.executable} {CLI} solve --config tiny.toml --out disk/solve --quiet; "
              f"echo status=$? >&2; cp -a disk/solve after; ls -a disk >&2")
    (workdir / "disk").mkdir()
    done = _in_mount_namespace(script, workdir)
    lines = done.stderr.strip().splitlines()
    assert "status=1" in lines, done.stderr
    error = [line for line in lines if line.startswith("error:")]
    assert len(error) == 1 and "Traceback" not in done.stderr, done.stderr
    assert "cannot write the result into disk/solve: No space left on device" in error[0]
    assert " free on its disk); disk/solve is left as it was" in error[0]
    assert result(workdir / "after") == result(good)
    assert not [line for line in lines if ".staging-" in line or ".lock" in line]


# --- interrupted while writing: 20 times, never a mix --------------------------------------

def slow_writes(delay: float) -> str:
    """Python source that makes every file the CLI writes wait ``delay`` s before its
    rename into place, so that a test can interrupt or race a run while it writes."""
    return f"""
import contextlib, time
import study.io

unhurried = study.io.atomic_path


@contextlib.contextmanager
def slow_atomic_path(target):
    with unhurried(target) as tmp:
        yield tmp
        time.sleep({delay!r})


study.io.atomic_path = slow_atomic_path
"""


HELPER = slow_writes(0.04) + """
import json, signal, sys
from study.cli import main

for line in sys.stdin:
    try:
        signal.signal(signal.SIGINT, signal.default_int_handler)
        try:
            code = main(json.loads(line))
        finally:
            signal.signal(signal.SIGINT, signal.SIG_IGN)
    except KeyboardInterrupt:  # landed outside main's own handler
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        code = 130
    print(json.dumps(code), flush=True)
"""
"""``run_ocp.py``'s main() in one long-lived child, run once per line of argv read from
stdin, with Ctrl-C live only while main() runs: six interrupted runs cost six solves, not
six interpreter starts."""


def test_sigint_at_random_points_while_writing_leaves_the_old_or_the_new_result(tmp_path):
    # a horizon off the heuristic's 1-ms steps skips the comparison: one solve per run,
    # and the same writes into the staging folder to interrupt
    quick = TINY.replace("duration = 4.0", "duration = 4.0005")
    configs = {"a": quick, "b": quick.replace("[method]", "[pendulum]\ntheta = 0.25\n\n[method]")}
    for name, text in configs.items():
        (tmp_path / f"{name}.toml").write_text(text)
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    log = (tmp_path.parent / f"{tmp_path.name}.helper.log").open("w")
    child = subprocess.Popen([sys.executable, "-c", HELPER], cwd=tmp_path, env=env,
                             stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=log,
                             text=True)
    out, rng = tmp_path / "solve", random.Random(13)

    def run(name: str, interrupt_after: float | None = None) -> tuple[int, float]:
        """Run, SIGINT ``interrupt_after`` s into the writes; the code and the time from
        the first file written to the end."""
        child.stdin.write(json.dumps(["solve", "--quiet", "--config", f"{name}.toml",
                                      "--out", str(out)]) + "\n")
        child.stdin.flush()
        deadline = time.monotonic() + 60
        while not any(p.is_file() for p in tmp_path.glob(".solve.staging-*/*")):
            assert time.monotonic() < deadline, "the run never started writing"
            time.sleep(0.005)
        writing = time.monotonic()
        if interrupt_after is not None:
            time.sleep(interrupt_after)
            child.send_signal(signal.SIGINT)
        answer = child.stdout.readline()
        assert answer, "the CLI's process died: " + Path(log.name).read_text()[-3000:]
        return json.loads(answer), time.monotonic() - writing

    try:
        references, phases = {}, []
        for name in configs:  # each configuration's whole result, uninterrupted
            code, phase = run(name)
            assert code == 0
            references[name], phases = result(out), [*phases, phase]
        assert references["a"] != references["b"]
        # six offsets spread evenly over 1.6 times the writes, in random order: about four
        # land inside the writes and two after them, when the runs take as long as the first
        span = 1.6 * max(phases)
        offsets = [span * (k + rng.random()) / 6 for k in range(6)]
        rng.shuffle(offsets)
        current, outcomes = "b", []
        for attempt, offset in enumerate(offsets):
            new = "a" if current == "b" else "b"
            code, _ = run(new, interrupt_after=offset)
            assert code in (0, 130)
            folder = result(out)
            assert folder in (references[current], references[new]), \
                f"attempt {attempt}: the folder is neither the old nor the new result"
            if code == 0:
                assert folder == references[new]
            summary = json.loads(folder["summary.json"])
            solution = pd.read_csv(out / "solution.csv")
            owner = "a" if summary["config"]["pendulum"]["theta"] == 0.2 else "b"
            assert solution.theta.iloc[0] == summary["config"]["pendulum"]["theta"]
            assert folder == references[owner]  # configuration and trajectory agree
            assert sorted(p.name for p in tmp_path.iterdir()) == ["a.toml", "b.toml", "solve"]
            outcomes.append(folder == references[new])
            current = owner
        assert any(outcomes) and not all(outcomes), "the interrupts all landed alike"
    finally:
        child.stdin.close()
        child.wait(timeout=60)
        log.close()


# --- concurrent use: refused, naming the pid -------------------------------------------------

@pytest.mark.parametrize("command", [
    ["solve", "--config", "tiny.toml"],
    ["sweep", "--config", "tiny.toml", "--vary", "limits.stroke=1", "--workers", "1"],
])
def test_a_second_run_into_a_busy_folder_is_refused_naming_the_pid(workdir, command):
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    slow_cli = slow_writes(0.5) + "import sys\nfrom study.cli import main\nsys.exit(main())\n"
    first = subprocess.Popen([sys.executable, "-c", slow_cli, *command, "--out", "busy",
                              "--quiet"],
                             cwd=workdir, env=env, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 60
        while not (workdir / ".busy.lock").exists():
            assert first.poll() is None and time.monotonic() < deadline
            time.sleep(0.01)
        second = run_cli(*command, "--out", "busy", "--quiet", cwd=workdir)
        assert first.poll() is None, "the first run ended before the second was refused"
        assert second.returncode == 2
        assert one_line(second) == (f"error: busy is in use by pid {first.pid} (another run is "
                                    f"writing it); wait for it to finish or choose another "
                                    f"--out")
    finally:
        assert first.wait(timeout=300) == 0, first.stderr.read()
    assert (workdir / "busy" / MARKER).read_text().split()[0] == command[0]
    assert not (workdir / ".busy.lock").exists()


# --- the sweep: a cache entry of the wrong shape, a scheduler that never answers ----------

CORRUPTIONS = [
    lambda record: record.update(result=[1, 2, 3]),
    lambda record: record["result"].update(success="yes"),
    lambda record: record["result"].pop("status"),
    lambda record: record["result"].update(gain={"not": "a number"}),
    lambda record: record.update(config="elsewhere"),
]
"""Valid JSON, wrong shape: a list for the result, a string for a bool, a missing key, a
dict for a number, a string for the configuration."""


def test_cache_entries_of_the_wrong_shape_are_warned_about_and_solved_again(workdir):
    argv = ("sweep", "--config", "tiny.toml", "--vary", "limits.stroke=1,2,3,4,5",
            "--workers", "1", "--out", "sw", "--quiet")
    assert run_cli(*argv, cwd=workdir).returncode == 0
    entries = sorted((workdir / "sw" / "cases").glob("*.json"))
    good_table = (workdir / "sw" / "sweep.csv").read_bytes()
    for entry, corrupt in zip(entries, CORRUPTIONS, strict=True):
        record = json.loads(entry.read_text())
        corrupt(record)
        entry.write_text(json.dumps(record))
    done = run_cli(*argv, cwd=workdir)
    assert done.returncode == 0, done.stderr
    assert "Traceback" not in done.stderr
    for entry in entries:
        assert f"ignoring cache file {entry.resolve()}" in done.stderr
        assert json.loads(entry.read_text())["result"]["success"] is True  # stored again
    assert not pd.read_csv(workdir / "sw" / "sweep_timing.csv").cached.any()
    assert (workdir / "sw" / "sweep.csv").read_bytes() == good_table


def _silent_server() -> tuple[socket.socket, int]:
    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen(8)
    held = []

    def accept_and_say_nothing() -> None:
        try:
            while True:
                held.append(server.accept())
        except OSError:  # closed at the end of the test
            pass

    threading.Thread(target=accept_and_say_nothing, daemon=True).start()
    return server, server.getsockname()[1]


def _http_server() -> tuple[http.server.HTTPServer, int]:
    server = http.server.HTTPServer(("127.0.0.1", 0), http.server.SimpleHTTPRequestHandler)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    return server, server.server_address[1]


def test_a_scheduler_that_does_not_speak_dask_is_refused_in_time(workdir):
    """One server accepts and never answers, the other speaks HTTP: both refused within the
    10 s handshake deadline (the two runs in parallel)."""
    pytest.importorskip("distributed")
    (silent, silent_port), (web, web_port) = _silent_server(), _http_server()
    runs = {}

    def refuse(name: str, port: int) -> None:
        started = time.monotonic()
        done = run_cli("sweep", "--config", "tiny.toml", "--vary", "limits.stroke=1",
                       "--scheduler", f"tcp://127.0.0.1:{port}", "--out", f"sw_{name}",
                       "--quiet", cwd=workdir, timeout=120)
        runs[name] = (done, time.monotonic() - started, port)

    threads = [threading.Thread(target=refuse, args=item) for item in
               (("silent", silent_port), ("http", web_port))]
    try:
        for thread in threads:
            thread.start()
        for thread in threads:
            thread.join()
    finally:
        silent.close()
        web.shutdown()
    for name, (done, elapsed, port) in runs.items():
        assert done.returncode == 2, done.stderr
        line = one_line(done)
        assert line.startswith(f"error: --scheduler 'tcp://127.0.0.1:{port}': ")
        assert ("no Dask scheduler answered within 10 s" in line
                or "not a Dask scheduler" in line), line
        assert elapsed < 60
        assert not (workdir / f"sw_{name}").exists()


# --- no process outlives the sweep's driver --------------------------------------------------

def _session(sid: int) -> list[int]:
    """Processes of session ``sid`` (Linux /proc)."""
    members = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                stat = (entry / "stat").read_text()
            except OSError:
                continue
            fields = stat.rsplit(")", 1)[1].split()
            if int(fields[3]) == sid and fields[0] != "Z":
                members.append(int(entry.name))
    return members


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs Linux /proc")
@pytest.mark.parametrize("how", [signal.SIGKILL, signal.SIGTERM], ids=["SIGKILL", "SIGTERM"])
def test_pool_workers_and_the_resource_tracker_die_with_the_driver(workdir, how):
    driver = subprocess.Popen(
        [sys.executable, CLI, "sweep", "--vary", "limits.stroke=1,2", "--workers", "2",
         "--out", "sw", "--quiet"], cwd=workdir, start_new_session=True,
        env={**os.environ, "PYTHONPATH": str(REPO)}, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 120
        while len(_session(driver.pid)) < 4:  # driver, resource tracker, two workers
            assert driver.poll() is None and time.monotonic() < deadline, "no pool started"
            time.sleep(0.05)
        time.sleep(1.0)  # the workers are solving (the default problem takes seconds)
        os.kill(driver.pid, how)
        driver.wait(timeout=60)
        deadline = time.monotonic() + 15
        while _session(driver.pid) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert _session(driver.pid) == [], "processes outlived the sweep's driver"
    finally:
        for pid in _session(driver.pid):
            os.kill(pid, signal.SIGKILL)
        if driver.poll() is None:
            driver.kill()
    if how == signal.SIGTERM:
        assert driver.returncode == 143 and driver.stderr.read().strip() == "terminated"
        assert sorted(p.name for p in workdir.iterdir()) in (["sw", "tiny.toml"],
                                                              ["tiny.toml"])
