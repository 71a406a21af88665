"""Independent pieces of a solve on both cores: forked worker processes, never threads.

Two CasADi solvers in threads of one process crash it, so the pieces run in processes
forked from the caller (:func:`in_forks`): each inherits the caller's memory, the NLPs it
built included, so nothing is built again and only the answers are pickled back. An IPOPT
run depends only on its NLP and its start, not on what the same NLP solved before
(measured on the 40-swing horizon sweep's coarse NLP: every start's iterations and gain
bit-identical in three different orders), so the pieces give what they give one after the
other.

The workers take the pieces from the first, one each at a time, and the caller, once it
asks for the values, from the last (:class:`_TwoEnded`): neither waits on a share fixed
in advance. A solve that already runs inside a worker process (the study's sweep runs one
solve per core) keeps to its own core: the pieces then run one after the other, in the
caller.
"""

from __future__ import annotations

import multiprocessing
import os
import threading
import time
import warnings
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from typing import Any

__all__ = ["in_forks", "workers", "idle_cores", "others_running", "WORKERS"]

WORKERS = 2
"""Processes at most, the caller included (the machine the study is measured on has two
cores): :func:`workers` forks one fewer."""

_TASKS: Sequence[Callable[[], Any]] = ()
"""The tasks of the pool a worker was forked for (set in the worker only)."""


def idle_cores() -> int:
    """Cores not taken by other work: the cores less the threads running now outside this
    process (Linux's ``/proc``), else less the 1-minute load average beyond this process's
    own (rounded to the nearest). The count now, not the average, because a
    minute's average lags: two test workers started on a quiet machine would see it low
    for a minute and fork onto each other's cores."""
    cores = os.cpu_count() or 1
    return max(1, cores - others_running())


SAMPLES = 3
"""Counts of the threads running now, 5 ms apart, of which :func:`others_running` takes
the least: a thread counted once may be a passing one, or one of this process's own
(numba's, spinning after a parallel loop) that stopped between the two readings.
Measured: one of three 40-swing solves in a row found the machine busy from a single
reading and solved serially, 14.5 s against 8.6 s."""


def others_running() -> int:
    """Threads running or ready to run, on the machine, outside this process (whose own
    threads, numba's and OpenBLAS's, spin for a while after a parallel loop): the least
    of :data:`SAMPLES` counts."""
    counts = []
    for sample in range(SAMPLES):
        if sample:
            time.sleep(0.005)
        counts.append(_others_now())
    return min(counts)


def _others_now() -> int:
    try:
        own = _own_running()
        with open("/proc/loadavg") as loadavg:
            running = int(loadavg.read().split()[3].split("/")[0])
        return max(0, running - max(1, own, _own_running()))
    except (OSError, IndexError, ValueError):
        return max(0, round(os.getloadavg()[0] - 1.0))


def _own_running() -> int:
    """This process's threads running or ready to run (state R in /proc/self/task)."""
    count = 0
    for task in os.listdir("/proc/self/task"):
        try:
            with open(f"/proc/self/task/{task}/stat") as stat:
                count += stat.read().rsplit(")", 1)[1].split()[0] == "R"
        except (OSError, IndexError):
            continue
    return count


def workers(tasks: int) -> int:
    """How many processes to fork for ``tasks`` independent pieces, beside the caller: one
    fewer than :data:`WORKERS` and than the idle cores (:func:`idle_cores`), since the
    caller keeps a core for its own work and then takes up the pieces not yet started; 0
    (the caller alone) inside a worker process, where the cores are already taken, or where
    fork is not available. On a busy machine (the test suite on every core, two solves side
    by side) forked pieces would only queue for the same cores."""
    if multiprocessing.parent_process() is not None or \
            "fork" not in multiprocessing.get_all_start_methods():
        return 0
    return max(0, min(WORKERS, idle_cores(), tasks + 1) - 1)


def _adopt(tasks: Sequence[Callable[[], Any]]) -> None:
    global _TASKS
    _TASKS = tasks


def _run(index: int) -> Any:
    return _TASKS[index]()


def in_forks(tasks: Sequence[Callable[[], Any]]) -> Callable[..., list]:
    """Start the tasks (callables without arguments) on :func:`workers` forked processes
    and return the function that gives their values, in the order given.

    The caller works in between, while the tasks run. Asked for the values, it runs the
    tasks no worker has started yet, one at a time from the last (the workers going on
    from the first), then waits for the others. Each value must pickle. Without a worker (see
    :func:`workers`) every task runs in the caller then; so do all of them when the pool
    broke (a worker killed). The returned function takes ``progress``, a wrapper of the
    iterator of values as they come (e.g. a tqdm bar), and ``meanwhile``, called once with
    the values so far (index -> value) when the caller has run its share and a worker is
    still busy: work that may be wanted once every value is in (its result is the
    caller's to keep; the values returned do not depend on it).
    """
    tasks = list(tasks)
    count = workers(len(tasks))
    if count == 0:
        return lambda progress=_unwrapped, meanwhile=None: list(
            progress(task() for task in tasks))
    with warnings.catch_warnings():
        # the caller's other threads are idle pools (numba's, OpenBLAS's): no lock of
        # theirs is held at the fork, and the workers never use them
        warnings.filterwarnings("ignore", "This process .* is multi-threaded",
                                DeprecationWarning)
        pool = ProcessPoolExecutor(count, mp_context=multiprocessing.get_context("fork"),
                                   initializer=_adopt, initargs=(tasks,))
        queue = _TwoEnded(pool, count, len(tasks))

    def values(progress: Callable = _unwrapped,
               meanwhile: Callable[[dict], Any] | None = None) -> list:
        done: dict[int, Any] = {}

        def arriving():
            while (index := queue.taken()) is not None:
                done[index] = tasks[index]()
                yield done[index]
            if meanwhile is not None:
                for index, future in queue.handed():
                    if index not in done and future is not None and future.done():
                        done[index] = future.result()
                        yield done[index]
                if len(done) < len(tasks):
                    meanwhile(dict(done))
            for index in range(len(tasks)):
                if index not in done:
                    future = queue.futures[index]
                    done[index] = tasks[index]() if future is None else future.result()
                    yield done[index]

        try:
            for _ in progress(arriving()):
                pass
        except BrokenProcessPool:
            return [done[index] if index in done else task()
                    for index, task in enumerate(tasks)]
        finally:
            pool.shutdown(wait=True, cancel_futures=True)
        return [done[index] for index in range(len(tasks))]

    return values


class _TwoEnded:
    """Task indices handed to the workers from the front, one to each free worker (the
    pool itself would reserve one more per worker, which the caller could then not take),
    and taken by the caller from the back. The tasks reach the workers by the fork itself,
    not pickled: only indices and values cross the pipes."""

    def __init__(self, pool: ProcessPoolExecutor, workers: int, tasks: int) -> None:
        self.pool, self.lock = pool, threading.Lock()
        self.front, self.back = 0, tasks  # [front, back): not taken yet
        self.futures: dict[int, Any] = {}  # handed on: index -> Future (None: not sent)
        for _ in range(workers):
            self._hand_on()

    def _hand_on(self, _finished=None) -> None:
        with self.lock:
            if self.front >= self.back:
                return
            index, self.front = self.front, self.front + 1
            try:
                future = self.pool.submit(_run, index)
            except (BrokenProcessPool, RuntimeError):  # a worker died, or shut down
                future = None  # the caller runs it
            self.futures[index] = future
        if future is not None:
            future.add_done_callback(self._hand_on)  # the worker free again: the next

    def handed(self) -> list:
        """The tasks handed to the workers so far, ``(index, Future or None)`` in order (a
        copy: the workers' callbacks add to them meanwhile)."""
        with self.lock:
            return sorted(self.futures.items())

    def taken(self) -> int | None:
        """The last task not taken yet, for the caller (None when every one is)."""
        with self.lock:
            if self.front >= self.back:
                return None
            self.back -= 1
            return self.back


def _unwrapped(values):
    return values
