"""Result folders: one run's output, written whole and swapped in, never a mix of two runs.

A command's ``--out DIR`` goes through four steps:

1. *the door* (:func:`check_out_dir`, before any work): DIR must be a folder or not exist,
   under a folder this process can write in, and hold nothing but an earlier result of the
   same command (DIR is replaced as a whole, so a folder of other files is refused rather
   than wiped); another run must not be using it;
2. *the lock* (:class:`FolderLock`): ``.DIR.lock`` beside DIR, held with ``flock`` for the
   whole run (the kernel drops it when the process dies, even by SIGKILL); a second run
   refuses with ``DIR is in use by pid N``;
3. *staging*: the run writes every file into a fresh sibling ``.DIR.staging-*``, which is
   discarded if the run fails, is interrupted or fills the disk (DIR is then untouched);
4. *the swap* (:meth:`ResultFolder.publish`): the staging folder and DIR are exchanged in
   one atomic ``renameat2(RENAME_EXCHANGE)`` (Linux), or, where the file system lacks it,
   by two renames that a later run undoes if it finds the first done and not the second.
   SIGINT and SIGTERM are held back for the swap's duration; the previous result is
   deleted only after the swap.

The folder is therefore at every moment either the previous result or the new one. A
``carry`` subfolder (the sweep's cache, ``cases/``) lives in DIR itself and is hard-linked
into each new result as it is swapped in, so that it survives an interrupted run. Every
result folder holds a marker file, :data:`MARKER`, naming the command that wrote it.
"""

from __future__ import annotations

import ctypes
import errno
import functools
import os
import shutil
import tempfile
import time
from collections.abc import Iterable
from pathlib import Path

from models.checks import InputError, format_bytes
from study.io import signals_deferred as _signals_deferred

try:
    import fcntl
except ImportError:  # pragma: no cover - not POSIX: no locking
    fcntl = None

__all__ = ["ResultFolder", "FolderLock", "FolderBusy", "OutputError", "check_out_dir",
           "lock_holder", "MARKER"]

MARKER = ".poe-ocp-result"
"""File in every result folder; its one line names the command that wrote the folder."""

_SPACE_ERRORS = (errno.ENOSPC, errno.EDQUOT)


class FolderBusy(InputError):
    """Another run holds the result folder's lock."""

    @classmethod
    def held_by(cls, given: str, pid: int) -> FolderBusy:
        """The refusal naming the folder and the pid holding it (-1: not known)."""
        who = f"pid {pid}" if pid > 0 else "another process"
        return cls(f"{given} is in use by {who} (another run is writing it); wait for it to "
                   f"finish or choose another --out")


class OutputError(RuntimeError):
    """Writing a result failed after the work was done (a full disk, a folder that became
    read-only); the result folder was left as it was."""


# --- the door -----------------------------------------------------------------------------


def _lock_path(target: Path) -> Path:
    return target.parent / f".{target.name}.lock"


def _absolute(out: str | Path) -> Path:
    # a symlinked DIR is replaced where it points, not turned into a folder
    return Path(os.path.realpath(out))


def lock_holder(out: str | Path) -> int | None:
    """The pid of the run holding ``out``'s lock, or None if it is free."""
    path = _lock_path(_absolute(out))
    if fcntl is None:
        return None
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return None
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
        except BlockingIOError:
            return _read_pid(fd)
        return None
    finally:
        os.close(fd)


def _read_pid(fd: int) -> int:
    for _ in range(20):  # the holder writes its pid just after taking the lock
        os.lseek(fd, 0, os.SEEK_SET)
        text = os.read(fd, 32).decode(errors="replace").strip()
        if text.isdigit():
            return int(text)
        time.sleep(0.01)
    return -1


def check_out_dir(out: str | Path, command: str, *, signature: Iterable[str] = (),
                  folders: Iterable[str] = ()) -> Path:
    """Refuse an ``--out`` that cannot become ``command``'s result folder; nothing is written.

    Parameters
    ----------
    out : path
        The folder, as given.
    command : str
        The command whose result it is to hold (as written in :data:`MARKER`).
    signature : iterable of str
        Files that identify an earlier result of ``command`` written before markers existed.
    folders : iterable of str
        Subfolders kept from run to run (``carry``); they must be folders.

    Returns
    -------
    Path
        The folder's absolute path.

    Raises
    ------
    InputError
        A file in the way, a folder that cannot be written, a folder holding other files,
        or (:class:`FolderBusy`) a folder another run is using.
    """
    given = str(out)
    target = _absolute(out)
    if target.exists() and not target.is_dir():
        raise InputError(f"--out must be a folder, but {given!r} is a file")
    ancestor = target.parent
    while not ancestor.exists():
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise InputError(f"--out {given!r}: {str(ancestor)!r} is a file, not a folder")
    if not os.access(ancestor, os.W_OK | os.X_OK):
        raise InputError(f"--out {given!r}: cannot write in {str(ancestor)!r} (read-only or "
                         f"permission denied)")
    if target.is_dir():
        _check_contents(given, target, command, tuple(signature), tuple(folders))
    holder = lock_holder(target)
    if holder is not None:
        raise FolderBusy.held_by(given, holder)
    return target


def _check_contents(given: str, target: Path, command: str, signature: tuple,
                    folders: tuple) -> None:
    for name in folders:
        if (target / name).exists() and not (target / name).is_dir():
            raise InputError(f"--out {given!r}: {name!r} in it must be a folder (the {command}'s "
                             f"cache), but it is a file")
    marker = target / MARKER
    if marker.is_file():
        try:
            written_by = marker.read_text(encoding="utf-8").split()[0]
        except (OSError, UnicodeDecodeError, IndexError):
            written_by = "?"
        if written_by != command:
            raise InputError(f"--out {given!r} holds a {written_by} result, not a {command} "
                             f"result; choose another folder")
        return
    if any((target / name).is_file() for name in signature):
        return  # a result from before the marker existed
    others = sorted(p.name for p in target.iterdir() if p.name not in folders)
    if others:
        raise InputError(f"--out {given!r} holds files that are not a {command} result (e.g. "
                         f"{others[0]!r}); the result folder is replaced as a whole, so choose "
                         f"a new or empty folder")


# --- the lock -----------------------------------------------------------------------------


class FolderLock:
    """An exclusive ``flock`` on ``.DIR.lock`` beside DIR, refused (not waited for) when
    another process holds it. The file is removed on release; a killed holder leaves it
    behind, unlocked, and the next run takes it over."""

    def __init__(self, out: str | Path) -> None:
        self.given = str(out)
        self.path = _lock_path(_absolute(out))
        self._fd: int | None = None

    def acquire(self) -> FolderLock:
        """Take the lock; raise :class:`FolderBusy` if another process holds it."""
        if fcntl is None:  # pragma: no cover
            return self
        self.path.parent.mkdir(parents=True, exist_ok=True)
        while True:
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                pid = _read_pid(fd)
                os.close(fd)
                raise FolderBusy.held_by(self.given, pid) from None
            try:
                same = os.path.samestat(os.fstat(fd), os.stat(self.path))
            except FileNotFoundError:
                same = False
            if same:
                break
            os.close(fd)  # the holder removed the file as we opened it: take the new one
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        self._fd = fd
        return self

    def release(self) -> None:
        """Remove the lock file and drop the lock."""
        if self._fd is None:
            return
        try:
            self.path.unlink()
        except FileNotFoundError:
            pass
        os.close(self._fd)
        self._fd = None

    def __enter__(self) -> FolderLock:
        return self.acquire()

    def __exit__(self, *exc) -> None:
        self.release()


# --- staging and the swap -----------------------------------------------------------------


@functools.lru_cache(maxsize=1)
def _renameat2():
    try:
        func = ctypes.CDLL(None, use_errno=True).renameat2
    except (AttributeError, OSError):
        return None
    func.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p,
                     ctypes.c_uint]
    func.restype = ctypes.c_int
    return func


def _exchange(a: Path, b: Path) -> bool:
    """Swap two paths atomically; False where the system or file system cannot."""
    func = _renameat2()
    if func is None:
        return False
    at_fdcwd, rename_exchange = -100, 2
    if func(at_fdcwd, os.fsencode(a), at_fdcwd, os.fsencode(b), rename_exchange) == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.EINVAL, errno.ENOSYS, errno.ENOTSUP, errno.EOPNOTSUPP, errno.EPERM):
        return False
    raise OSError(err, os.strerror(err), str(b))


def _link(entry: Path, target: Path) -> None:
    """Recreate ``entry`` (a file, a symlink or a folder tree) as ``target`` with hard
    links, or copies where a file system refuses links."""
    if entry.is_symlink():
        os.symlink(os.readlink(entry), target)
    elif entry.is_dir():
        target.mkdir()
        for child in entry.iterdir():
            _link(child, target / child.name)
    else:
        try:
            os.link(entry, target)
        except OSError:
            shutil.copy2(entry, target)


class ResultFolder:
    """One command's ``--out`` folder, written whole into a staging folder and swapped in.

    Use as a context manager, after the door (:func:`check_out_dir`) and before any work::

        with ResultFolder(args.out, "solve", signature=(SUMMARY,)) as folder:
            write_csv(folder.path / SOLUTION, frame)   # into the staging folder

    On a normal exit the staging folder becomes DIR. On an exception, an interrupt or a
    full disk it is discarded and DIR stays as it was; an ``OSError`` from writing becomes
    an :class:`OutputError` naming DIR (and the free space, for a full disk).

    Attributes
    ----------
    target : Path
        DIR (absolute).
    path : Path
        The staging folder the run writes into (a new one after each :meth:`publish`).
    """

    def __init__(self, out: str | Path, command: str, *, signature: Iterable[str] = (),
                 carry: Iterable[str] = ()) -> None:
        self.given = str(out)
        self.command = command
        self.signature = tuple(signature)
        self.carry = tuple(carry)
        self.target = _absolute(out)
        self.path: Path | None = None
        self._lock = FolderLock(out)

    # -- entering: the door, the lock, leftovers, a staging folder
    def __enter__(self) -> ResultFolder:
        check_out_dir(self.given, self.command, signature=self.signature, folders=self.carry)
        self._lock.acquire()
        try:
            self._recover()
            for name in self.carry:
                (self.target / name).mkdir(parents=True, exist_ok=True)
            with _signals_deferred():  # no staging folder made and then forgotten
                self.path = self._new_staging()
        except OSError as exc:
            self._release()
            raise InputError(f"--out {self.given!r}: cannot write there ({exc.strerror})"
                             + self._free_note(exc)) from None
        except BaseException:
            self._release()
            raise
        return self

    def _leftovers(self) -> list[Path]:
        parent, name = self.target.parent, self.target.name
        return sorted([*parent.glob(f".{name}.staging-*"), *parent.glob(f".{name}.old-*")])

    def _recover(self) -> None:
        """Undo what a killed run left (we hold the lock, so its owner is dead)."""
        for path in self._leftovers():
            if path.name.startswith(f".{self.target.name}.old-") and not self.target.exists():
                os.rename(path, self.target)  # killed between the two renames of a swap
            else:
                shutil.rmtree(path, ignore_errors=True)

    def _new_staging(self) -> Path:
        path = Path(tempfile.mkdtemp(prefix=f".{self.target.name}.staging-{os.getpid()}-",
                                     dir=self.target.parent))
        os.chmod(path, 0o755)  # mkdtemp makes 0700; results are meant to be read
        return path

    # -- what the run can do with its staging folder
    def keep_previous(self) -> None:
        """Fill the staging folder with DIR's present content (hard links), so that the
        run only adds to the previous result (e.g. a failed solve's summary beside it)."""
        if self.target.is_dir():
            for entry in self.target.iterdir():
                if entry.name != MARKER and not (self.path / entry.name).exists():
                    _link(entry, self.path / entry.name)

    def publish(self) -> None:
        """Swap the staging folder in as DIR now and start a new, empty staging folder
        (a sweep publishes its tables as cases finish)."""
        self._commit()
        with _signals_deferred():
            self.path = self._new_staging()

    def _commit(self) -> None:
        staging = self.path
        (staging / MARKER).write_text(f"{self.command}\n", encoding="utf-8")
        for name in self.carry:
            if (self.target / name).is_dir() and not (staging / name).exists():
                _link(self.target / name, staging / name)
        old, swapped = None, False
        try:
            with _signals_deferred():  # an interrupt held back here is raised on leaving
                if not self.target.exists():
                    os.rename(staging, self.target)
                elif _exchange(staging, self.target):
                    old = staging
                else:
                    old = self.target.parent / f".{self.target.name}.old-{os.getpid()}"
                    os.rename(self.target, old)
                    try:
                        os.rename(staging, self.target)
                    except OSError:
                        os.rename(old, self.target)  # put the previous result back
                        raise
                swapped, self.path = True, None
        finally:
            if swapped and old is not None:
                with _signals_deferred():  # an interrupt must not leave half of it behind
                    shutil.rmtree(old, ignore_errors=True)

    # -- leaving
    def __exit__(self, kind, exc, traceback) -> bool:
        error = exc if isinstance(exc, OSError) else None
        try:
            if kind is None:
                self._commit()
        except OSError as commit_error:
            error = commit_error
        finally:
            self._release()
        if error is not None:
            reason = error.strerror or str(error)
            raise OutputError(f"cannot write the result into {self.given}: {reason}"
                              + self._free_note(error)
                              + f"; {self.given} is left as it was") from error
        return False

    def _release(self) -> None:
        """Discard the staging folder, if any, and drop the lock (whatever interrupts)."""
        try:
            if self.path is not None:
                with _signals_deferred():
                    shutil.rmtree(self.path, ignore_errors=True)
        finally:
            self.path = None
            self._lock.release()

    def _free_note(self, error: OSError) -> str:
        if error.errno not in _SPACE_ERRORS:
            return ""
        folder = self.target.parent
        while not folder.exists():
            folder = folder.parent
        return f" ({format_bytes(shutil.disk_usage(folder).free)} free on its disk)"

