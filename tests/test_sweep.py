"""The ``sweep`` subcommand and its engine (study.sweep, study.cache, study.figures.sweep).

Every problem here is tiny (T = 4 s, 16 intervals: a fraction of a second per solve).
The code version is fixed per test session (see ``version``): other work in the same
checkout must not turn a cache hit into a miss half-way through a test.
"""

import importlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

import study.commands.sweep as sweep_command
import study.sweep as sweep
from models.checks import InputError
from ocp.problem import config_from_dict, config_to_dict
from study.cache import case_key, code_version, load_case, store_case
from study.cli import main
from study.figures.sweep import tradeoff_figure

pytestmark = pytest.mark.slow  # end to end: solves, subprocesses, whole commands

REPO = Path(__file__).resolve().parents[1]
TINY = {"horizon": {"duration": 4.0}, "method": {"intervals": 16}}
TINY_TOML = "[horizon]\nduration = 4.0\n\n[method]\nintervals = 16\n"
STROKES = "limits.stroke=1,2"
RATES = "limits.min_descent_rate=0,0.01"

strategy = importlib.import_module("ocp.solve")  # the module (ocp.solve is the function)


@pytest.fixture(scope="session")
def session_version() -> str:
    return code_version()


@pytest.fixture
def version(session_version, monkeypatch) -> str:
    """The code version, computed once and used by driver and in-process workers alike."""
    monkeypatch.setattr(sweep_command, "code_version", lambda: session_version)
    monkeypatch.setattr(sweep, "code_version", lambda: session_version)
    return session_version


@pytest.fixture
def tiny_toml(tmp_path) -> Path:
    path = tmp_path / "tiny.toml"
    path.write_text(TINY_TOML)
    return path


@pytest.fixture
def solves(monkeypatch) -> list:
    """Count the solves made in this process (the serial backend's)."""
    calls, real = [], strategy.solve

    def counting(problem, method=None, **kwargs):
        calls.append(problem.limits)
        return real(problem, method, **kwargs)

    monkeypatch.setattr(strategy, "solve", counting)
    return calls


def _sweep(tiny_toml, out, *extra, varies=(STROKES, RATES)) -> int:
    argv = ["sweep", "--quiet", "--config", str(tiny_toml), "--out", str(out)]
    for spec in varies:
        argv += ["--vary", spec]
    return main([*argv, *extra])


def _snapshot(folder: Path) -> dict:
    return {p.relative_to(folder).as_posix(): (p.read_bytes(), p.stat().st_mtime_ns)
            for p in sorted(folder.rglob("*")) if p.is_file()}


# --- parsing and expansion ---------------------------------------------------------------


@pytest.mark.parametrize("spec, key, values", [
    ("limits.stroke=1, 2,inf", "limits.stroke", (1.0, 2.0, float("inf"))),
    ("method.intervals=20,40", "method.intervals", (20, 40)),
    ("method.scheme=radau,legendre", "method.scheme", ("radau", "legendre")),
    ("pendulum.theta=-0.1,0.3", "pendulum.theta", (-0.1, 0.3)),
])
def test_parse_vary_gives_the_keys_type(spec, key, values):
    parsed_key, parsed = sweep.parse_vary(spec)
    assert parsed_key == key and parsed == values
    assert [type(v) for v in parsed] == [type(v) for v in values]


def test_expansion_is_the_product_first_key_slowest():
    strokes, rates = (1.0, 2.0, 4.0, 8.0), (0.0, 0.01, 0.02)
    base = config_to_dict(*config_from_dict(TINY))
    cases = sweep.expand_cases(base, [("limits.stroke", strokes),
                                      ("limits.min_descent_rate", rates)], "v")
    assert [c.values for c in cases] == [(("limits.stroke", s), ("limits.min_descent_rate", r))
                                         for s in strokes for r in rates]
    for case in cases:
        limits = dict(case.config["limits"], stroke=base["limits"]["stroke"],
                      min_descent_rate=base["limits"]["min_descent_rate"])
        assert {**case.config, "limits": limits} == base  # nothing else moved
        assert case.config["limits"]["stroke"] == case.values[0][1]
    assert len({c.case_id for c in cases}) == len(strokes) * len(rates)


def test_case_key_depends_on_the_full_configuration_and_the_code_only():
    spelled = config_to_dict(*config_from_dict(TINY))
    implicit = config_to_dict(*config_from_dict({"horizon": {"duration": 4.0},
                                                 "method": {"intervals": 16, "degree": 3}}))
    assert case_key(spelled, "v1") == case_key(implicit, "v1")
    assert case_key(spelled, "v1") != case_key(spelled, "v2")
    moved = config_to_dict(*config_from_dict({**TINY, "limits": {"stroke": 3.0}}))
    assert case_key(moved, "v1") != case_key(spelled, "v1")


def test_code_version_follows_the_source_files(tmp_path):
    package = tmp_path / "pkg"
    (package / "__pycache__").mkdir(parents=True)
    (package / "a.py").write_text("x = 1\n")
    first = code_version((package,))
    (package / "__pycache__" / "b.py").write_text("ignored\n")
    (package / "notes.txt").write_text("not source\n")
    assert code_version((package,)) == first
    (package / "a.py").write_text("x = 2\n")
    assert code_version((package,)) != first
    (package / "a.py").write_text("x = 1\n")
    assert code_version((package,)) == first
    (package / "a.py").rename(package / "c.py")
    assert code_version((package,)) != first


def test_a_cache_file_for_another_configuration_is_ignored(tmp_path):
    config = config_to_dict(*config_from_dict(TINY))
    store_case(tmp_path, "k", config, "v", {"success": True})
    assert load_case(tmp_path, "k", config, "v") == {"success": True}
    assert load_case(tmp_path, "k", config, "other code") is None
    other = config_to_dict(*config_from_dict({**TINY, "limits": {"stroke": 3.0}}))
    assert load_case(tmp_path, "k", other, "v") is None
    (tmp_path / "k.json").write_text("{truncated")
    assert load_case(tmp_path, "k", config, "v") is None


# --- bad input: refused at the door -------------------------------------------------------


BAD_INPUT = [
    # (argv, text the single error line must contain)
    (["--vary", "limits.strok=1,2"], "--vary limits.strok: unknown key in [limits]: strok"),
    (["--vary", "limit.stroke=1"], "unknown key 'limit.stroke'"),
    (["--vary", "limits.stroke=1,abc"], "--vary limits.stroke: 'abc' is not a number"),
    (["--vary", "method.intervals=40.5"], "--vary method.intervals: '40.5' is not an integer"),
    (["--vary", "method.scheme=radau,gauss"],
     "case method.scheme=gauss: method.scheme must be one of 'radau', 'legendre', got 'gauss'"),
    (["--vary", "pendulum.length=5,-1"],
     "case pendulum.length=-1.0: pendulum.length must be positive, got -1.0"),
    (["--vary", "horizon.duration=8,inf"],
     "case horizon.duration=inf: horizon.duration must be finite, got inf"),
    (["--vary", "limits.min_descent_rate=0,1,2"],
     "case limits.min_descent_rate=1.0: infeasible limits: limits.min_descent_rate = 1.0 "
     "exceeds limits.let_speed = 0.8 (and 1 more invalid cases)"),
    (["--vary", "limits.stroke=1,1.0"], "--vary limits.stroke: value '1' is given more than"),
    (["--vary", "limits.stroke=1,,2"], "--vary limits.stroke: empty value in '1,,2'"),
    (["--vary", "limits.stroke"], "--vary 'limits.stroke': expected KEY=V1,V2,..."),
    (["--vary", "limits.stroke=1", "--vary", "limits.stroke=2"],
     "--vary limits.stroke: the key is given more than once"),
    (["--vary", "limits.stroke=1", "--workers", "0"], "--workers must be an integer in [1, "),
    (["--vary", "limits.stroke=1", "--workers", "2", "--scheduler", "tcp://127.0.0.1:9"],
     "--workers applies to the local pool"),
    (["--vary", "limits.stroke=1", "--config", "no/such.toml"], "no such file 'no/such.toml'"),
    (["--vary", "limits.stroke=" + ",".join(map(str, range(1, 1001))),
      "--vary", "limits.pull_speed=" + ",".join(str(0.1 + k / 1000) for k in range(101))],
     "--vary: 101000 cases, more than the 100000 one sweep may have"),
]


@pytest.mark.parametrize("argv, named", BAD_INPUT)
def test_bad_input_is_one_line_exit_2_and_leaves_the_output_unchanged(
        argv, named, tiny_toml, tmp_path, refused_at_door):
    out = tmp_path / "out"
    (out / "cases").mkdir(parents=True)
    (out / "sweep.csv").write_text("an earlier sweep\n")
    (out / "cases" / "abc.json").write_text("{}\n")
    before = _snapshot(out)
    refused_at_door(main(["sweep", "--quiet", "--config", str(tiny_toml), "--out", str(out),
                          *argv]), named)
    assert _snapshot(out) == before


def test_out_that_is_a_file_is_refused_and_kept(tiny_toml, tmp_path, capsys):
    out = tmp_path / "taken"
    out.write_bytes(b"someone's file\n")
    assert _sweep(tiny_toml, out, varies=[STROKES]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--out must be a folder" in err and str(out) in err
    assert out.read_bytes() == b"someone's file\n"


@pytest.mark.parametrize("spec, match", [
    ("limits.speed=1", r"--vary limits.speed: unknown key in \[limits\]: speed"),
    ("method.degree=3.5", "--vary method.degree: '3.5' is not an integer"),
    ("pendulum.g=9.81,g", "--vary pendulum.g: 'g' is not a number"),
])
def test_parse_vary_refuses(spec, match):
    with pytest.raises(InputError, match=match):
        sweep.parse_vary(spec)


def test_an_invalid_case_is_refused_before_any_solve(solves):
    base = config_to_dict(*config_from_dict(TINY))
    with pytest.raises(InputError, match=r"case limits.max_length=5.0: infeasible limits: "
                                         r"pendulum.length = 10.0 lies outside"):
        sweep.expand_cases(base, [("limits.max_length", (50.0, 5.0))], "v")
    assert solves == []


def test_without_dask_the_scheduler_option_says_what_to_install(monkeypatch):
    monkeypatch.setitem(sys.modules, "distributed", None)  # import distributed fails
    with pytest.raises(InputError, match=r"--scheduler needs dask.distributed.*poe-ocp\[dask\]"):
        sweep.make_backend("tcp://127.0.0.1:9", None, 2, "v")


# --- running, failing, caching ------------------------------------------------------------


def test_sweep_writes_the_documented_files(tiny_toml, tmp_path, version, solves):
    out = tmp_path / "sw"
    assert _sweep(tiny_toml, out, "--workers", "1") == 0
    results = pd.read_csv(out / "sweep.csv")
    assert list(results.columns) == ["limits.stroke", "limits.min_descent_rate",
                                     *sweep.RESULT_COLUMNS]
    assert results[["limits.stroke", "limits.min_descent_rate"]].values.tolist() == [
        [1, 0], [1, 0.01], [2, 0], [2, 0.01]]
    assert results.success.all() and results.verified.all() and len(solves) == 4
    assert (results.resimulated_gain > 1).all()  # pumping beats doing nothing
    timing = pd.read_csv(out / "sweep_timing.csv")
    assert list(timing.columns) == list(sweep.TIMING_COLUMNS)
    assert (timing.case_id == results.case_id).all() and not timing.cached.any()
    assert (timing.solve_time_s > 0).all()
    record = json.loads((out / "sweep_config.json").read_text())
    assert record["vary"] == {"limits.stroke": [1.0, 2.0], "limits.min_descent_rate": [0, 0.01]}
    assert record["code_version"] == version and record["base_config"]["method"]["intervals"] == 16
    assert sorted(p.stem for p in (out / "cases").glob("*.json")) == sorted(results.case_id)
    for key in ("limits.stroke", "limits.min_descent_rate"):
        assert (out / sweep_command.figure_name(key)).stat().st_size > 10_000


def test_a_failed_case_is_a_row_and_the_sweep_goes_on(tiny_toml, tmp_path, version,
                                                      monkeypatch):
    real = strategy.solve

    def flaky(problem, method=None, **kwargs):
        if problem.limits.stroke == 2.0:
            raise RuntimeError("solver exploded")
        if problem.limits.stroke == 3.0:  # IPOPT stopped long before convergence
            return real(problem, method, ipopt_options={"max_iter": 1})
        return real(problem, method, **kwargs)

    monkeypatch.setattr(strategy, "solve", flaky)
    out = tmp_path / "sw"
    assert _sweep(tiny_toml, out, "--workers", "1", varies=["limits.stroke=1,2,3,4"]) == 1
    rows = pd.read_csv(out / "sweep.csv").set_index("limits.stroke")
    assert rows.success.tolist() == [True, False, False, True]
    assert rows.loc[2.0, "status"] == "RuntimeError" and rows.loc[2.0, "message"] == (
        "solver exploded")
    assert rows.loc[3.0, "status"] == "Maximum_Iterations_Exceeded"
    # a failed solve is a result and is cached; an exception is not (a rerun retries it)
    stored = {p.stem for p in (out / "cases").glob("*.json")}
    assert stored == set(rows.case_id) - {rows.loc[2.0, "case_id"]}


def test_rerun_takes_every_case_from_the_cache_and_force_solves_again(tiny_toml, tmp_path,
                                                                      version, solves):
    out = tmp_path / "sw"
    assert _sweep(tiny_toml, out, "--workers", "1") == 0
    first, files = (out / "sweep.csv").read_bytes(), _snapshot(out / "cases")
    assert len(solves) == 4
    assert _sweep(tiny_toml, out, "--workers", "1") == 0
    assert len(solves) == 4  # nothing solved
    assert pd.read_csv(out / "sweep_timing.csv").cached.all()
    assert (out / "sweep.csv").read_bytes() == first and _snapshot(out / "cases") == files
    assert _sweep(tiny_toml, out, "--workers", "1", "--force") == 0
    assert len(solves) == 8
    assert not pd.read_csv(out / "sweep_timing.csv").cached.any()
    assert (out / "sweep.csv").read_bytes() == first


def test_an_interrupted_sweep_resumes_where_it_stopped(tiny_toml, tmp_path, monkeypatch,
                                                       solves):
    out, strokes = tmp_path / "sw", [0.5, 1, 1.5, 2, 2.5, 3, 3.5, 4]
    argv = [sys.executable, "run_ocp.py", "--quiet", "sweep", "--config", str(tiny_toml),
            "--out", str(out), "--workers", "1",
            "--vary", "limits.stroke=" + ",".join(map(str, strokes))]
    child = subprocess.Popen(argv, cwd=REPO, start_new_session=True,
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 60
        while not _rows(out) and child.poll() is None and time.monotonic() < deadline:
            time.sleep(0.02)
        os.killpg(child.pid, signal.SIGKILL)
    finally:
        child.wait()
    finished = {p.stem: (p.read_bytes(), p.stat().st_mtime_ns)
                for p in (out / "cases").glob("*.json")}
    assert 1 <= len(finished) < len(strokes), "the sweep was not caught half-way"
    killed = pd.read_csv(out / "sweep.csv")  # consistent: finished cases only, whole rows
    assert 1 <= len(killed) and set(killed.case_id) <= set(finished)
    assert killed.success.all()
    # resume with the code version the interrupted run used
    recorded = json.loads((out / "sweep_config.json").read_text())["code_version"]
    monkeypatch.setattr(sweep_command, "code_version", lambda: recorded)
    monkeypatch.setattr(sweep, "code_version", lambda: recorded)
    assert main(argv[3:]) == 0
    assert len(solves) == len(strokes) - len(finished)
    timing = pd.read_csv(out / "sweep_timing.csv").set_index("case_id")
    assert set(timing.index[timing.cached]) == set(finished)
    for stem, (content, mtime) in finished.items():
        path = out / "cases" / f"{stem}.json"
        assert path.read_bytes() == content and path.stat().st_mtime_ns == mtime
    assert len(pd.read_csv(out / "sweep.csv")) == len(strokes)


def _rows(out: Path) -> int:
    try:
        return len(pd.read_csv(out / "sweep.csv"))
    except (FileNotFoundError, pd.errors.EmptyDataError):
        return 0


# --- same configuration, same numbers -------------------------------------------------


def _while_the_code_holds_still(attempt, tmp_path: Path, tries: int = 3) -> tuple:
    """Run ``attempt(folder)`` until the source did not change while it ran; return the
    folder and what ``attempt`` returned.

    Workers in other processes import the code afresh and refuse to run code other than
    the sweep's; others editing this checkout mid-test must not fail the test.
    """
    for n in range(tries):
        before = code_version()
        folder = tmp_path / f"attempt{n}"
        outcome = attempt(folder)
        if code_version() == before:
            return folder, outcome
    pytest.fail(f"the source changed during each of {tries} attempts")


def test_serial_and_pool_runs_give_identical_files(tiny_toml, tmp_path):
    def attempt(folder):
        return (_sweep(tiny_toml, folder / "serial", "--workers", "1"),
                _sweep(tiny_toml, folder / "pool", "--workers", "2"))

    folder, statuses = _while_the_code_holds_still(attempt, tmp_path)
    assert statuses == (0, 0)
    for name in ("sweep.csv", "sweep_config.json"):
        assert (folder / "serial" / name).read_bytes() == (folder / "pool" / name).read_bytes()
    assert _snapshot_bytes(folder / "serial" / "cases") == _snapshot_bytes(folder / "pool"
                                                                           / "cases")
    timing = pd.read_csv(folder / "pool" / "sweep_timing.csv")
    assert not timing.cached.any() and len(timing) == 4


def _snapshot_bytes(folder: Path) -> dict:
    """File name -> content, with each case's wall times taken out."""
    from study.io import split_timings

    stored = {name: json.loads(content) for name, (content, _) in _snapshot(folder).items()}
    for record in stored.values():
        record["result"] = split_timings(record["result"])[0]
    return stored


def test_dask_gives_the_same_numbers_as_the_local_pool(tiny_toml, tmp_path):
    distributed = pytest.importorskip("distributed")

    def attempt(folder):
        pool = _sweep(tiny_toml, folder / "pool", "--workers", "2")
        with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                                      dashboard_address=None) as cluster:
            return pool, _sweep(tiny_toml, folder / "dask", "--scheduler",
                                cluster.scheduler_address)

    folder, statuses = _while_the_code_holds_still(attempt, tmp_path)
    assert statuses == (0, 0)
    assert (folder / "dask" / "sweep.csv").read_bytes() == (folder / "pool" / "sweep.csv"
                                                            ).read_bytes()


def _tiny_cases(version: str) -> list:
    base = config_to_dict(*config_from_dict(TINY))
    return sweep.expand_cases(base, [("limits.stroke", (1.0, 2.0))], version)


def test_pool_workers_at_other_code_give_failed_rows_and_cache_nothing(tmp_path):
    cases = _tiny_cases("not this code")
    results, _ = sweep.run_sweep(cases, tmp_path, sweep.PoolBackend(2, "not this code"),
                                 "not this code")
    assert not results.success.any()
    assert results.status.str.startswith("worker failed").all()
    assert not list((tmp_path / "cases").glob("*.json"))


def test_dask_workers_at_other_code_refuse_their_cases(tmp_path):
    distributed = pytest.importorskip("distributed")
    cases = _tiny_cases("not this code")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster:
        backend = sweep.DaskBackend(cluster.scheduler_address, "not this code")
        try:
            results, _ = sweep.run_sweep(cases, tmp_path, backend, "not this code")
        finally:
            backend.close()
    assert (results.status == "CodeVersionMismatch").all()
    assert results.message.str.contains("the sweep's at not this co").all()
    assert not list((tmp_path / "cases").glob("*.json"))


# --- figures ------------------------------------------------------------------------------


def test_tradeoff_figure_has_one_line_per_other_combination_and_units():
    """Finite budgets are joined into one line per other combination (a failed case left
    out); an infinite budget is no point on the axis but a dashed level at its gain."""
    table = pd.DataFrame({
        "limits.stroke": [1.0, 2.0, float("inf")] * 2,
        "limits.min_descent_rate": [0.0] * 3 + [0.01] * 3,
        "success": [True, True, True, True, False, True],
        "resimulated_gain": [1.1, 1.3, 1.5, 1.05, float("nan"), 1.45],
    })
    fig = tradeoff_figure(table, "limits.stroke", ["limits.min_descent_rate"])
    ax = fig.axes[0]
    assert ax.get_xlabel() == "stroke budget ∫|u| dt (m) [limits.stroke]"
    assert [t.get_text() for t in ax.get_xticklabels()] == ["1", "2"]
    solid = [line for line in ax.get_lines() if line.get_linestyle() == "-"]
    assert [len(line.get_xdata()) for line in solid] == [2, 1]  # the failed case left out
    levels = [line for line in ax.get_lines() if line.get_linestyle() == "--"]
    assert sorted(line.get_ydata()[0] for line in levels) == [1.45, 1.5]
    assert "1 of 6 cases failed" in ax.get_title()
    assert ax.get_xscale() == "linear" and ax.get_yscale() == "linear"


def test_tradeoff_figure_is_logarithmic_where_values_span_decades():
    table = pd.DataFrame({"limits.stroke": [2.0, 4.0, 8.0, 16.0, 32.0],
                          "success": [True] * 5,
                          "resimulated_gain": [1.4, 1.9, 4.0, 26.5, 78.6]})
    ax = tradeoff_figure(table, "limits.stroke", []).axes[0]
    assert ax.get_xscale() == "log" and ax.get_yscale() == "log"
