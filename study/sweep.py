"""Parameter sweeps of the optimal-forcing problem: the OCP over a product of values.

The engine is a fixed sequence of small steps:

1. *parse* each ``KEY=V1,V2,...`` (:func:`parse_vary`): the key must be a known
   ``SECTION.NAME``, each value must parse as the key's type (float, ``inf`` included, for
   numeric keys; int for ``method.degree`` and ``method.intervals``; str for
   ``method.scheme``);
2. *expand* the product into cases and validate every case's full configuration
   (:func:`expand_cases`) before anything is solved: a case that is not a valid problem
   (an infeasible limit, a negative length) is an :class:`~models.checks.InputError`
   naming the case, never a failed row;
3. *look up* each case in the cache (:mod:`study.cache`), keyed by its full configuration
   and the code version;
4. *run* the rest on a backend (:class:`SerialBackend`, :class:`PoolBackend`,
   :class:`DaskBackend`: one method, ``imap_unordered``), storing each case as it
   finishes and rewriting the tables as cases complete (:func:`run_sweep`). Workers in
   other processes must run the sweep's code version, or their cases fail
   (:func:`check_worker_code`): a result is never cached under code it did not come from.

A case whose solve fails (IPOPT did not converge, the re-simulation did not verify it, or
the solve raised) is a row with ``success`` False and the sweep goes on. Failed solves are
results and are cached; exceptions (and workers that died) are not, so a rerun retries
them.

Two tables are written: ``sweep.csv`` holds only what the configuration and the code
determine (so the same sweep always gives the same bytes, whether solved or cached, on a
pool, serially or on Dask); ``sweep_timing.csv`` holds what varies from run to run (wall
time, whether the row came from the cache).
"""

from __future__ import annotations

import ctypes
import functools
import importlib
import itertools
import logging
import math
import multiprocessing
import os
import signal
import sys
import threading
import time
import warnings
from collections.abc import Callable, Iterable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import pandas as pd
from tqdm.auto import tqdm

from models.checks import InputError, check_int_range
from ocp.problem import Collocation, Problem, config_from_dict, config_to_dict
from ocp.result import SolveWarning
from study.cache import case_key, code_version, load_case, store_case
from study.config import with_override
from study.io import write_csv
from study.schema import SWEEP_NUMBERS, SWEEP_SUMMARY_FIELDS

__all__ = [
    "Case",
    "default_config",
    "Backend",
    "SerialBackend",
    "PoolBackend",
    "DaskBackend",
    "parse_vary",
    "expand_cases",
    "solve_case",
    "check_worker_code",
    "checked_call",
    "case_row",
    "summary_problem",
    "sweep_tables",
    "write_tables",
    "run_sweep",
    "default_workers",
    "make_backend",
    "sweep_record",
    "RESULT_COLUMNS",
    "TIMING_COLUMNS",
    "CSV_INTERVAL_S",
    "REWRITE_GAP",
    "MAX_CASES",
    "PARENT_CHECK_S",
    "WORKERS_PER_CORE",
    "start_worker",
    "probe_scheduler",
]

log = logging.getLogger(__name__)

RESULT_COLUMNS = (*SWEEP_SUMMARY_FIELDS, "case_id")
"""Columns of sweep.csv after the varied keys: all fixed by the configuration and code."""

TIMING_COLUMNS = ("case_id", "solve_time_s", "cached")
"""Columns of sweep_timing.csv: what changes from one run of the same sweep to the next."""

CSV_INTERVAL_S = 1.0
"""Least wall time between two rewrites of the tables while a sweep runs, s."""

REWRITE_GAP = 10.0
"""A rewrite of the tables waits this many times as long as the last one took, so that
rewriting costs the driver at most about a tenth of its time on a big sweep."""

MAX_CASES = 100_000
"""Most cases one sweep may have (the product is refused at the door beyond this)."""

PARENT_CHECK_S = 1.0
"""How often a pool worker checks that the driver is still alive, s."""

WORKERS_PER_CORE = 4
"""Most local workers per core (``--workers``): each holds a few hundred MB."""


@dataclass(frozen=True)
class Case:
    """One point of a sweep.

    Attributes
    ----------
    values : tuple of (str, value)
        The varied keys and this case's values, in ``--vary`` order.
    config : dict
        The full configuration, every key spelled out (:func:`ocp.problem.config_to_dict`).
    case_id : str
        Cache key: hash of ``config`` and the code version (:func:`study.cache.case_key`).
    """

    values: tuple[tuple[str, Any], ...]
    config: dict
    case_id: str

    @property
    def label(self) -> str:
        """``key=value, ...`` of the varied keys."""
        return ", ".join(f"{key}={value}" for key, value in self.values)


# --- 1. parsing -------------------------------------------------------------------------


def default_config() -> dict:
    """The full default configuration (every key, its default value)."""
    return config_to_dict(Problem(), Collocation())


def _parse_value(key: str, text: str, kind: type) -> Any:
    try:
        return kind(text)
    except ValueError:
        noun = {float: "a number", int: "an integer"}[kind]
        raise InputError(f"--vary {key}: {text!r} is not {noun}") from None


def parse_vary(spec: str, base: dict | None = None) -> tuple[str, tuple]:
    """Parse one ``--vary KEY=V1,V2,...``.

    Parameters
    ----------
    spec : str
        ``SECTION.NAME=V1,V2,...``.
    base : dict, optional
        Configuration the key is checked against (default: :func:`default_config`).

    Returns
    -------
    key : str
    values : tuple
        The values, parsed to the key's type (float, int or str).

    Raises
    ------
    InputError
        Unknown key, a value that does not parse, an empty or repeated value.
    """
    defaults = default_config()
    base = defaults if base is None else base
    key, equals, listed = spec.partition("=")
    key = key.strip()
    if not equals or not key:
        raise InputError(f"--vary {spec!r}: expected KEY=V1,V2,... (e.g. limits.stroke=1,2,4)")
    try:
        with_override(base, key, None)  # rejects an unknown SECTION.NAME
    except InputError as exc:
        raise InputError(f"--vary {key}: {exc}") from None
    section, _, name = key.partition(".")
    kind = type(defaults[section][name])
    texts = [text.strip() for text in listed.split(",")]
    if "" in texts:
        raise InputError(f"--vary {key}: empty value in {listed!r}")
    values = tuple(texts if kind is str else (_parse_value(key, t, kind) for t in texts))
    for text, value in zip(texts, values, strict=True):
        if values.count(value) > 1:
            raise InputError(f"--vary {key}: value {text!r} is given more than once")
    return key, values


# --- 2. expansion -----------------------------------------------------------------------


def _build_case(base: dict, values: tuple[tuple[str, Any], ...], version: str) -> Case:
    config = base
    for key, value in values:
        config = with_override(config, key, value)
    full = config_to_dict(*config_from_dict(config))
    return Case(values, full, case_key(full, version))


def expand_cases(base: dict, varies: Sequence[tuple[str, Sequence]],
                 version: str) -> list[Case]:
    """Every combination of the varied values, each validated as a full configuration.

    Parameters
    ----------
    base : dict
        The base configuration (nested, as in the TOML).
    varies : sequence of (key, values)
        From :func:`parse_vary`; the first key varies slowest.
    version : str
        :func:`study.cache.code_version`.

    Raises
    ------
    InputError
        A key given twice, more than ``MAX_CASES`` cases, or a case that is not a valid
        problem (its keys and values named, with how many other cases are refused too).
        Nothing has been solved.
    """
    keys = [key for key, _ in varies]
    for key in keys:
        if keys.count(key) > 1:
            raise InputError(f"--vary {key}: the key is given more than once")
    count = math.prod(len(values) for _, values in varies)
    if count > MAX_CASES:
        raise InputError(f"--vary: {count} cases, more than the {MAX_CASES} one sweep may "
                         f"have; split the sweep")
    cases, errors = [], []
    for combination in itertools.product(*(values for _, values in varies)):
        values = tuple(zip(keys, combination, strict=True))
        try:
            cases.append(_build_case(base, values, version))
        except InputError as exc:
            errors.append(f"case {', '.join(f'{k}={v}' for k, v in values)}: {exc}")
    if errors:
        more = f" (and {len(errors) - 1} more invalid cases)" if len(errors) > 1 else ""
        raise InputError(errors[0] + more)
    return cases


# --- 3. one case, on a worker ------------------------------------------------------------


def _error_summary(status: str, message: str) -> dict:
    failed = {name: math.nan if kind is float else False
              for name, kind in SWEEP_SUMMARY_FIELDS.items()}
    return {**failed, "status": status, "message": message, "solve_time_s": math.nan,
            "exception": f"{status}: {message}"}


def solve_case(config: dict) -> dict:
    """Solve one case; never raises for a failed solve (run on a worker).

    Parameters
    ----------
    config : dict
        A full, valid configuration.

    Returns
    -------
    dict
        :meth:`ocp.result.OCPResult.summary` (plain values, picklable); if the solve
        raised, the exception's type as ``status``, its text as ``message``, NaN numbers
        and an ``exception`` entry (such summaries are not cached).
    """
    try:
        problem, method = config_from_dict(config)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", SolveWarning)  # the failure is in the summary
            # the module, looked up when called (a test may stand in for its solver);
            # the package attribute ocp.solve is the function itself
            return importlib.import_module("ocp.solve").solve(problem, method).summary()
    except Exception as exc:  # any failure inside the solve becomes a failed row
        return _error_summary(type(exc).__name__, str(exc).replace("\n", " "))


def _die_with(parent: int) -> None:
    """End this worker process as soon as ``parent`` (the sweep's driver) is gone, even if
    the driver was killed by SIGKILL and could not stop its pool: on Linux the kernel sends
    SIGKILL (``PR_SET_PDEATHSIG``); everywhere, a thread checks the parent once a second."""
    if sys.platform.startswith("linux"):
        try:
            ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
        except (AttributeError, OSError):
            pass

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(PARENT_CHECK_S)
        os._exit(1)

    threading.Thread(target=watch, name="parent-watch", daemon=True).start()
    if os.getppid() != parent:  # the parent died before the checks were in place
        os._exit(1)


def start_worker(version: str, parent: int) -> None:
    """Pool initializer: die with the driver (:func:`_die_with`), leave Ctrl-C to the
    driver (which stops the pool), then check the code."""
    _die_with(parent)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    check_worker_code(version)


def check_worker_code(version: str) -> None:
    """Raise unless the source on this worker's disk is at ``version`` (pool initializer:
    a new worker has just imported that source, and runs it for the rest of its life)."""
    found = code_version()
    if found != version:
        raise RuntimeError(f"this worker's models/ and ocp/ are at code version {found[:12]}, "
                           f"the sweep's at {version[:12]}: the source changed as the pool "
                           f"started; run the sweep again")


def checked_call(func: Callable[[dict], dict], version: str, config: dict) -> dict:
    """``func(config)`` if this worker's source is at ``version``, else an error summary
    (for workers that may run another checkout, e.g. on a cluster)."""
    try:
        check_worker_code(version)
    except RuntimeError as exc:
        return _error_summary("CodeVersionMismatch", str(exc))
    return func(config)


# --- 4. backends ----------------------------------------------------------------------


class Backend(Protocol):
    """Where cases run. One method: call ``func`` on each item, yield as they finish.

    A backend whose workers are other processes makes sure they run the sweep's code
    version (:func:`check_worker_code`); the serial one runs the code this process
    imported.
    """

    name: str

    def imap_unordered(self, func: Callable[[Any], dict],
                       items: Sequence) -> Iterator[tuple[int, dict]]:
        """Yield ``(index into items, func(item))`` in order of completion; a worker that
        fails outside ``func`` yields an error summary (see :func:`solve_case`)."""
        ...  # pragma: no cover

    def close(self) -> None:
        """Release what the backend holds (a connection); it cannot be used after."""
        ...  # pragma: no cover


def _outcome(future) -> dict:
    """A finished future's summary, or an error summary if the worker itself failed."""
    try:
        return future.result()
    except Exception as exc:  # a dead worker, a pickling error, a cancelled task
        return _error_summary(f"worker failed: {type(exc).__name__}",
                              f"{exc} (a worker died or failed to start; see its log)")


class SerialBackend:
    """Every case in this process, one after the other (``--workers 1``)."""

    name = "serial"

    def imap_unordered(self, func, items):
        """See :class:`Backend`."""
        for index, item in enumerate(items):
            yield index, func(item)

    def close(self) -> None:
        """Nothing to release."""


@dataclass(frozen=True)
class PoolBackend:
    """A local process pool (:class:`concurrent.futures.ProcessPoolExecutor`, spawned
    workers: no state inherited from the driver).

    Each worker imports the code once, as it starts, and checks it is at ``version``
    (:func:`check_worker_code`); if not, the pool breaks and every case it had not done is
    a failed row (not cached). Later edits of the source do not reach running workers.

    Attributes
    ----------
    workers : int
        Most processes; no more are started than there are cases.
    version : str
        The sweep's code version (:func:`study.cache.code_version`).
    """

    workers: int
    version: str
    name = "process pool"

    def imap_unordered(self, func, items):
        """See :class:`Backend`. If the driver is interrupted (Ctrl-C, SIGTERM) the
        workers are killed at once rather than left to finish their cases."""
        context = multiprocessing.get_context("spawn")
        pool = ProcessPoolExecutor(min(self.workers, len(items)), mp_context=context,
                                   initializer=start_worker,
                                   initargs=(self.version, os.getpid()))
        futures = {pool.submit(func, item): index for index, item in enumerate(items)}
        try:
            for future in as_completed(futures):
                yield futures[future], _outcome(future)
        except BaseException:  # an interrupt, or the consumer gave up: no orphans
            _kill_workers(pool)
            raise
        finally:
            pool.shutdown(wait=True, cancel_futures=True)

    def close(self) -> None:
        """Nothing to release: the pool lives only inside :meth:`imap_unordered`."""


def _kill_workers(pool: ProcessPoolExecutor) -> None:
    # the executor has no public way to stop running tasks; its processes are in _processes
    for process in list(getattr(pool, "_processes", {}).values()):
        process.kill()


async def _handshake(address: str, timeout_s: float) -> None:
    """Connect to a Dask scheduler and get an answer to one request."""
    from distributed.comm import connect

    comm = await connect(address, timeout=timeout_s)
    try:
        await comm.write({"op": "identity", "reply": True})
        await comm.read()
    finally:
        await comm.close()


def probe_scheduler(address: str, timeout_s: float) -> None:
    """Raise :class:`~models.checks.InputError` unless a Dask scheduler at ``address``
    answers within ``timeout_s`` seconds in all (connection and handshake): a server that
    accepts and never answers, or that speaks another protocol, is refused in time."""
    import asyncio

    try:
        asyncio.run(asyncio.wait_for(_handshake(address, timeout_s), timeout_s))
    except (asyncio.TimeoutError, TimeoutError):
        raise InputError(f"--scheduler {address!r}: no Dask scheduler answered within "
                         f"{timeout_s:g} s") from None
    except Exception as exc:  # refused, unreachable, or not speaking Dask's protocol
        raise InputError(f"--scheduler {address!r}: not a Dask scheduler "
                         f"({type(exc).__name__}: {exc})") from None


class DaskBackend:
    """A Dask cluster (``dask.distributed``), reached at a scheduler address.

    The workers need this project installed at the sweep's code version: before each
    case a worker checks the source on its disk (:func:`checked_call`) and refuses the
    case if it differs (a failed row, not cached). A long-lived worker keeps the code it
    imported first: restart the cluster's workers after changing the code.
    """

    name = "dask"

    def __init__(self, address: str, version: str, timeout_s: float = 10.0) -> None:
        self.version = version
        try:
            from distributed import Client
        except ImportError:
            raise InputError("--scheduler needs dask.distributed, which is not installed "
                             "(pip install 'poe-ocp[dask]')") from None
        probe_scheduler(address, timeout_s)
        try:
            self.client = Client(address, timeout=f"{timeout_s}s")
        except (OSError, TimeoutError, ValueError) as exc:
            raise InputError(f"--scheduler {address!r}: cannot connect ({exc})") from None

    def imap_unordered(self, func, items):
        """See :class:`Backend`."""
        from distributed import as_completed as dask_completed

        work = functools.partial(checked_call, func, self.version)
        futures = self.client.map(work, list(items), pure=False)
        index = {future.key: i for i, future in enumerate(futures)}
        try:
            for future in dask_completed(futures):
                yield index[future.key], _outcome(future)
        finally:
            self.client.cancel(futures)

    def close(self) -> None:
        """Disconnect from the scheduler (the cluster keeps running)."""
        self.client.close()


# --- 5. tables and the run ------------------------------------------------------------


def _number(value: Any) -> float:
    return math.nan if value is None else float(value)  # JSON keeps inf/nan as strings


def case_row(case: Case, summary: dict) -> dict:
    """The sweep.csv row of a case: its varied values, then ``RESULT_COLUMNS``."""
    row = dict(case.values)
    for name, kind in SWEEP_SUMMARY_FIELDS.items():
        row[name] = _number(summary.get(name)) if kind is float else \
            kind(summary.get(name, False) if kind is bool else summary[name])
    row["case_id"] = case.case_id
    return {name: row[name] for name in [*dict(case.values), *RESULT_COLUMNS]}


def sweep_tables(cases: Sequence[Case], summaries: dict[int, dict],
                 cached: dict[int, bool]) -> tuple[pd.DataFrame, pd.DataFrame]:
    """sweep.csv and sweep_timing.csv of the finished cases, in case order."""
    done = sorted(summaries)
    keys = [key for key, _ in cases[0].values] if cases else []
    results = pd.DataFrame([case_row(cases[i], summaries[i]) for i in done],
                           columns=[*keys, *RESULT_COLUMNS])
    timing = pd.DataFrame([{"case_id": cases[i].case_id,
                            "solve_time_s": _number(summaries[i].get("solve_time_s")),
                            "cached": cached[i]} for i in done], columns=list(TIMING_COLUMNS))
    return results, timing


def write_tables(out: Path, results: pd.DataFrame, timing: pd.DataFrame) -> None:
    """sweep.csv and sweep_timing.csv into ``out``, each atomically."""
    write_csv(out / "sweep.csv", results)
    write_csv(out / "sweep_timing.csv", timing)


@dataclass
class _Tables:
    """Rewrites the two tables (``publish(results, timing)``): when forced (at the start
    and the end), else on a case's completion if the last such rewrite is old enough:
    ``interval_s``, or ``REWRITE_GAP`` times as long as that rewrite took (big sweeps). The
    first finished case therefore always shows at once."""

    publish: Callable[[pd.DataFrame, pd.DataFrame], None]
    cases: Sequence[Case]
    interval_s: float
    last: float = -math.inf
    cost: float = 0.0

    def write(self, summaries: dict, cached: dict, force: bool = False) -> None:
        started = time.monotonic()
        if not force and started - self.last < max(self.interval_s, REWRITE_GAP * self.cost):
            return
        self.publish(*sweep_tables(self.cases, summaries, cached))
        if not force:
            self.last, self.cost = time.monotonic(), time.monotonic() - started


_SUMMARY_TYPES = {name: kind for name, kind in SWEEP_SUMMARY_FIELDS.items()
                  if kind is not float and name != "over_the_top"}
_SUMMARY_NUMBERS = (*SWEEP_NUMBERS, "solve_time_s")


def summary_problem(summary: dict) -> str | None:
    """Why a stored case summary cannot make a sweep.csv row (a field missing or of the
    wrong type), or None."""
    for name, kind in _SUMMARY_TYPES.items():
        if not isinstance(summary.get(name), kind):
            return f"its {name!r} is {summary.get(name)!r}, not a {kind.__name__}"
    if not isinstance(summary.get("over_the_top", False), bool):
        return f"its 'over_the_top' is {summary['over_the_top']!r}, not a bool"
    for name in _SUMMARY_NUMBERS:
        value = summary.get(name)
        try:
            _number(value)
        except (TypeError, ValueError):
            return f"its {name!r} is {value!r}, not a number"
        if isinstance(value, bool):
            return f"its {name!r} is {value!r}, not a number"
    return None


def _cached(cases: Sequence[Case], folder: Path, version: str) -> dict[int, dict]:
    found = ((i, load_case(folder, case.case_id, case.config, version, summary_problem))
             for i, case in enumerate(cases))
    return {i: summary for i, summary in found if summary is not None}


def run_sweep(cases: Sequence[Case], out: str | Path, backend: Backend, version: str, *,
              force: bool = False, progress: bool = False,
              interval_s: float = CSV_INTERVAL_S,
              publish: Callable[[pd.DataFrame, pd.DataFrame], None] | None = None,
              ) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Solve every case not already in ``out/cases``; write the tables as cases finish.

    Parameters
    ----------
    cases : sequence of Case
        From :func:`expand_cases` with the same ``version``.
    out : path
        An existing folder: ``cases/<case_id>.json``, ``sweep.csv`` and ``sweep_timing.csv``
        are written there.
    backend : Backend
    version : str
        :func:`study.cache.code_version`.
    force : bool
        Recompute cached cases too.
    progress : bool
        A progress bar over the cases.
    interval_s : float
        Least time between two rewrites of the tables while the sweep runs, s.
    publish : callable, optional
        ``publish(results, timing)`` writes the tables (the command line publishes them as
        a new whole result folder, :meth:`study.folders.ResultFolder.publish`); default:
        :func:`write_tables` into ``out``.

    Returns
    -------
    results, timing : DataFrame
        The final sweep.csv and sweep_timing.csv.
    """
    folder = Path(out) / "cases"
    summaries = {} if force else _cached(cases, folder, version)
    cached = dict.fromkeys(summaries, True)
    pending = [i for i in range(len(cases)) if i not in summaries]
    log.info("%d cases: %d cached, %d to solve (%s)", len(cases), len(summaries),
             len(pending), backend.name)
    publish = publish or functools.partial(write_tables, Path(out))
    tables = _Tables(publish, cases, interval_s)
    if summaries:  # else the previous tables stay until the first case finishes
        tables.write(summaries, cached, force=True)
    with tqdm(total=len(cases), initial=len(summaries), desc="sweep",
              disable=not progress) as bar:
        if pending:
            for index, summary in backend.imap_unordered(solve_case, [cases[i].config
                                                                      for i in pending]):
                _finish(cases[pending[index]], summary, folder, version)
                summaries[pending[index]], cached[pending[index]] = summary, False
                tables.write(summaries, cached)
                bar.update()
    tables.write(summaries, cached, force=True)
    return sweep_tables(cases, summaries, cached)


def _finish(case: Case, summary: dict, folder: Path, version: str) -> None:
    """Store a finished case (unless it raised) and log a failure."""
    if "exception" not in summary:
        store_case(folder, case.case_id, case.config, version, summary)
    if not summary["success"]:
        log.warning("case %s failed: %s: %s", case.label, summary["status"],
                    summary["message"])


def default_workers(cases: int) -> int:
    """``min(cases, os.cpu_count())``, at least 1."""
    return max(1, min(cases, os.cpu_count() or 1))


def make_backend(scheduler: str | None, workers: int | None, cases: int,
                 version: str) -> Backend:
    """The backend the command line asks for (see ``run_ocp.py sweep --help``).

    Parameters
    ----------
    scheduler : str or None
        Dask scheduler address (``--scheduler``); None for a local backend.
    workers : int or None
        ``--workers``: 1 runs serially in this process; None gives
        :func:`default_workers`.
    cases : int
        Number of cases in the sweep.
    version : str
        The sweep's code version, which workers in other processes must run.
    """
    if scheduler is not None:
        if workers is not None:
            raise InputError("--workers applies to the local pool; with --scheduler the "
                             "cluster's workers run the cases")
        return DaskBackend(scheduler, version)
    workers = default_workers(cases) if workers is None else workers
    check_int_range("--workers", workers, 1, WORKERS_PER_CORE * (os.cpu_count() or 1))
    return SerialBackend() if workers == 1 else PoolBackend(workers, version)


def sweep_record(base: dict, varies: Iterable[tuple[str, Sequence]], version: str) -> dict:
    """sweep_config.json: the base configuration, the varied values, the code version."""
    return {"base_config": base, "vary": {key: list(values) for key, values in varies},
            "code_version": version}
