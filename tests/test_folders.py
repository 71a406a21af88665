"""Result folders (study.folders): written whole, swapped in, locked; and the timing split."""

from __future__ import annotations

import errno
import os
import signal

import pytest

import study.folders as folders
from models.checks import InputError
from study.folders import MARKER, FolderBusy, FolderLock, OutputError, ResultFolder
from study.io import merge_timings, split_timings, write_text


def _write(folder: ResultFolder, **files: str) -> None:
    for name, text in files.items():
        write_text(folder.path / name, text)


def _files(path) -> dict[str, str]:
    return {p.name: p.read_text() for p in sorted(path.iterdir()) if p.is_file()}


def _siblings(tmp_path) -> list[str]:
    return sorted(p.name for p in tmp_path.iterdir())


def test_a_run_replaces_the_folder_whole(tmp_path):
    with ResultFolder(tmp_path / "out", "demo") as folder:
        _write(folder, a="1", b="1")
    with ResultFolder(tmp_path / "out", "demo") as folder:
        assert (tmp_path / ".out.lock").exists()
        _write(folder, a="2", c="2")  # b is not written again: it must not survive
    assert _files(tmp_path / "out") == {MARKER: "demo\n", "a": "2", "c": "2"}
    assert _siblings(tmp_path) == ["out"]  # no staging folder, no lock file left


@pytest.mark.parametrize("fault", [RuntimeError("boom"), KeyboardInterrupt()])
def test_a_run_that_fails_or_is_interrupted_leaves_the_folder_as_it_was(tmp_path, fault):
    with ResultFolder(tmp_path / "out", "demo") as folder:
        _write(folder, a="1")
    with pytest.raises(type(fault)), ResultFolder(tmp_path / "out", "demo") as folder:
        _write(folder, a="2", b="2")
        raise fault
    assert _files(tmp_path / "out") == {MARKER: "demo\n", "a": "1"}
    assert _siblings(tmp_path) == ["out"]


def test_a_full_disk_becomes_one_error_naming_the_folder_and_the_free_space(tmp_path):
    with ResultFolder(tmp_path / "out", "demo") as folder:
        _write(folder, a="1")
    with pytest.raises(OutputError, match=r"cannot write the result into .*out: No space left "
                                          r"on device \(.* free on its disk\); .*out is left "
                                          r"as it was"):
        with ResultFolder(tmp_path / "out", "demo") as folder:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
    assert _files(tmp_path / "out") == {MARKER: "demo\n", "a": "1"}


def test_a_second_holder_is_refused_naming_the_pid(tmp_path):
    with FolderLock(tmp_path / "out"):
        with pytest.raises(FolderBusy, match=rf"is in use by pid {os.getpid()} "):
            FolderLock(tmp_path / "out").acquire()
        assert folders.lock_holder(tmp_path / "out") == os.getpid()
    assert folders.lock_holder(tmp_path / "out") is None
    assert not (tmp_path / ".out.lock").exists()


def test_keep_previous_adds_beside_the_old_result_without_touching_it(tmp_path):
    with ResultFolder(tmp_path / "out", "demo") as folder:
        _write(folder, a="1")
    inode = (tmp_path / "out" / "a").stat().st_ino
    with ResultFolder(tmp_path / "out", "demo") as folder:
        folder.keep_previous()
        _write(folder, failed="why")
    assert _files(tmp_path / "out") == {MARKER: "demo\n", "a": "1", "failed": "why"}
    assert (tmp_path / "out" / "a").stat().st_ino == inode  # linked, not copied


def test_publishing_carries_the_cache_and_each_generation_is_whole(tmp_path):
    with ResultFolder(tmp_path / "sw", "demo", carry=("cases",)) as folder:
        (folder.target / "cases" / "k1.json").write_text("{}")
        _write(folder, table="1 row")
        folder.publish()
        assert _files(tmp_path / "sw") == {MARKER: "demo\n", "table": "1 row"}
        inode = (tmp_path / "sw" / "cases" / "k1.json").stat().st_ino
        (folder.target / "cases" / "k2.json").write_text("{}")
        _write(folder, table="2 rows", figure="png")
    assert _files(tmp_path / "sw") == {MARKER: "demo\n", "table": "2 rows", "figure": "png"}
    assert sorted(p.name for p in (tmp_path / "sw" / "cases").iterdir()) == ["k1.json",
                                                                           "k2.json"]
    assert (tmp_path / "sw" / "cases" / "k1.json").stat().st_ino == inode


def test_without_an_atomic_exchange_a_kill_between_the_renames_is_undone(tmp_path,
                                                                       monkeypatch):
    monkeypatch.setattr(folders, "_exchange", lambda a, b: False)
    with ResultFolder(tmp_path / "out", "demo") as folder:
        _write(folder, a="1")
    with ResultFolder(tmp_path / "out", "demo") as folder:  # the fallback swap works
        _write(folder, a="2")
    assert _files(tmp_path / "out")["a"] == "2"
    # a run killed after moving the old result aside and before moving the new one in
    os.rename(tmp_path / "out", tmp_path / ".out.old-4242")
    (tmp_path / ".out.staging-4242-x").mkdir()
    (tmp_path / ".out.staging-4242-x" / "a").write_text("half")
    with ResultFolder(tmp_path / "out", "demo") as folder:
        assert _files(tmp_path / "out")["a"] == "2"  # the previous result is back
        assert _siblings(tmp_path) == [".out.lock", folder.path.name, "out"]
        raise_nothing = None
    assert raise_nothing is None and _siblings(tmp_path) == ["out"]


def test_an_interrupt_during_the_swap_waits_until_it_is_done(tmp_path, monkeypatch):
    real = folders._exchange

    def interrupted(a, b):
        os.kill(os.getpid(), signal.SIGINT)  # arrives in the middle of the swap
        return real(a, b)

    with ResultFolder(tmp_path / "out", "demo") as folder:
        _write(folder, a="1")
    monkeypatch.setattr(folders, "_exchange", interrupted)
    with pytest.raises(KeyboardInterrupt), ResultFolder(tmp_path / "out", "demo") as folder:
        _write(folder, a="2")
    assert _files(tmp_path / "out")["a"] == "2"  # swapped in whole before the interrupt
    assert _siblings(tmp_path) == ["out"]


def test_a_folder_of_other_files_or_of_another_command_is_refused(tmp_path):
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "notes.txt").write_text("keep me")
    with pytest.raises(InputError, match="holds files that are not a demo result"):
        ResultFolder(tmp_path / "mine", "demo").__enter__()
    with ResultFolder(tmp_path / "res", "other") as folder:
        _write(folder, a="1")
    with pytest.raises(InputError, match="holds a other result, not a demo result"):
        ResultFolder(tmp_path / "res", "demo").__enter__()
    (tmp_path / "old").mkdir()
    (tmp_path / "old" / "summary.json").write_text("{}")  # a result from before markers
    with ResultFolder(tmp_path / "old", "demo", signature=("summary.json",)) as folder:
        _write(folder, summary_json="{}")
    assert (tmp_path / "mine" / "notes.txt").read_text() == "keep me"


def test_timings_split_off_and_merge_back():
    summary = {"gain": 2.0, "solve_time_s": 1.5, "refinement": {"gain": 2.1,
                                                                "solve_time_s": 3.0},
               "starts": [{"label": "a", "solve_time_s": 0.1}, {"label": "b"}],
               "timings_s": {"direct_s": 20.0}, "rates": {"duration_s": 60.0}}
    stable, timings = split_timings(summary)
    assert stable == {"gain": 2.0, "refinement": {"gain": 2.1},
                      "starts": [{"label": "a"}, {"label": "b"}],
                      "rates": {"duration_s": 60.0}}
    assert timings == {"solve_time_s": 1.5, "refinement": {"solve_time_s": 3.0},
                       "starts": [{"solve_time_s": 0.1}, {}], "timings_s": {"direct_s": 20.0}}
    assert merge_timings(stable, timings) == summary
