"""The solve's pieces on forked workers: values in order, the caller free meanwhile, the
caller alone inside a worker, a broken pool's pieces computed again here; and a solve on
two workers gives what it gives on one."""

import importlib
import multiprocessing
import os
import time

import pytest

from ocp import Collocation, Horizon, Pendulum, Problem, forked

solve_module = importlib.import_module("ocp.solve")  # the module (ocp.solve is the function)


@pytest.fixture
def two_idle_cores(monkeypatch):
    """The pool forked whatever the load (the test suite itself keeps every core busy)."""
    monkeypatch.setattr(forked, "idle_cores", lambda: 2)


def _pid_after(seconds: float):
    def task():
        time.sleep(seconds)
        return os.getpid()
    return task


def test_values_come_in_the_order_given_from_other_processes(two_idle_cores):
    tasks = [_pid_after(0.2 - 0.05 * k) for k in range(4)] + [lambda: "last"]
    values = forked.in_forks(tasks)()
    assert values[-1] == "last"
    assert values[0] != os.getpid()  # the first piece ran in the worker, from the start


def test_a_busy_machine_keeps_the_pieces_here(monkeypatch):
    monkeypatch.setattr(os, "cpu_count", lambda: 2)
    monkeypatch.setattr(forked, "others_running", lambda: 1)
    assert forked.idle_cores() == 1 and forked.workers(8) == 0
    monkeypatch.setattr(forked, "others_running", lambda: 0)  # this process alone
    assert forked.idle_cores() == 2 and forked.workers(8) == 1  # and the caller


def test_the_processes_running_now_are_counted():
    busy = multiprocessing.get_context("fork").Process(target=_spin, args=(1.0,))
    busy.start()
    try:
        time.sleep(0.2)
        assert forked.others_running() >= 1  # the spinning process, at least
    finally:
        busy.join()


def _spin(seconds: float) -> None:
    end = time.perf_counter() + seconds
    while time.perf_counter() < end:
        pass


def test_the_caller_works_while_the_pieces_run(two_idle_cores):
    started = time.perf_counter()
    waited = forked.in_forks([lambda: time.sleep(0.5) or 1, lambda: time.sleep(0.5) or 2])
    time.sleep(0.5)  # the caller's own work, meanwhile
    assert waited() == [1, 2]
    assert time.perf_counter() - started < 1.4  # 0.5 s three times over, side by side


def test_inside_a_worker_the_caller_is_alone(monkeypatch):
    monkeypatch.setattr(forked, "idle_cores", lambda: 2)
    monkeypatch.setattr(multiprocessing, "parent_process", lambda: object())
    assert forked.workers(8) == 0
    assert forked.in_forks([os.getpid])() == [os.getpid()]


def test_a_broken_pool_has_its_pieces_computed_here(two_idle_cores):
    def dies_in_a_worker():
        if multiprocessing.parent_process() is not None:
            os._exit(1)  # a worker killed (as by a crash inside a solver)
        return "here"
    assert forked.in_forks([dies_in_a_worker, dies_in_a_worker])() == ["here", "here"]


@pytest.mark.parametrize("cores", [1, 2])
def test_a_progress_wrapper_sees_every_value(monkeypatch, cores):
    monkeypatch.setattr(forked, "idle_cores", lambda: cores)
    seen = []

    def progress(values):
        for value in values:
            seen.append(value)
            yield value

    assert forked.in_forks([lambda: 1, lambda: 2, lambda: 3])(progress) == [1, 2, 3]
    assert sorted(seen) == [1, 2, 3]  # as they come: the caller's, then the worker's


def test_meanwhile_has_the_values_so_far_while_a_worker_is_busy(two_idle_cores):
    """The caller's share done and the worker still on its first piece: ``meanwhile`` sees
    the values in (not the worker's), and the values returned are all of them, in order."""
    seen = []
    tasks = [lambda: time.sleep(1.0) or "slow", lambda: "second", lambda: "third"]
    values = forked.in_forks(tasks)(meanwhile=seen.append)
    assert values == ["slow", "second", "third"]
    assert len(seen) == 1 and 0 not in seen[0] and seen[0].get(2) == "third"


def test_meanwhile_is_not_called_with_the_caller_alone(monkeypatch):
    monkeypatch.setattr(forked, "idle_cores", lambda: 1)
    seen = []
    values = forked.in_forks([lambda: 1, lambda: 2])(meanwhile=seen.append)
    assert values == [1, 2] and seen == []  # nothing runs elsewhere: nothing to wait for


SHORT = Problem(Pendulum(theta=0.2), horizon=Horizon(10.0))


@pytest.mark.slow
@pytest.mark.parametrize("straight_above", [0, None])  # the straight stage, the mesh stage
def test_a_solve_on_two_workers_is_the_solve_on_one(monkeypatch, two_idle_cores,
                                                     straight_above):
    """The multi-start on forked workers against the same solve with every piece in the
    caller: the same runs, bit for bit (an IPOPT run depends on its NLP and its start)."""
    if straight_above is not None:
        monkeypatch.setattr(solve_module, "STRAIGHT_ABOVE", straight_above)
    method = Collocation(intervals=240)
    assert forked.workers(8) == 1
    two = solve_module.solve(SHORT, method)
    monkeypatch.setattr(forked, "WORKERS", 1)
    one = solve_module.solve(SHORT, method)
    assert [(r.label, r.iterations, r.gain) for r in two.starts] == \
        [(r.label, r.iterations, r.gain) for r in one.starts]
    assert two.resimulated_gain == one.resimulated_gain
    assert ("straight" in two.strategy) == (straight_above is not None)
