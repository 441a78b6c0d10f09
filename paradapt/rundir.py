"""Run directories that two runs cannot share: checked before, locked while in use.

A run's outputs (log.csv, summary.json, ...) go to one directory, which the run owns
for its whole life:

* :func:`check_out` (before anything is created) refuses an ``--out`` that is a file,
  lies under a file, cannot be written, or is a directory that is not empty — unless
  ``overwrite``, which empties it once the lock is held;
* :func:`claim` creates the directory and takes an exclusive ``fcntl.flock`` on the lock
  file :data:`LOCK_NAME` inside it; a second run into the same directory is refused
  naming the holder's pid. The kernel drops a flock when its holder dies, so a run
  killed by SIGKILL leaves no lock that blocks the next run: its lock file is found
  unlocked, removed, and the next run says so;
* a default name (``runs/<timestamp><suffix>``) is made unique by an atomic ``mkdir``:
  runs started in the same second get ``-2``, ``-3``, ...;
* :meth:`RunDir.release` drops the lock and removes the lock file;
  :meth:`RunDir.discard` (a run refused after the claim, e.g. hardware that cannot be
  opened) also removes whatever it created, so a refusal leaves nothing behind.

Errors are :class:`RunDirError` (a ``ConfigError``: the CLI exits 2).
"""

from __future__ import annotations

import datetime as _dt
import errno
import fcntl
import os
import shutil
from dataclasses import dataclass, field
from pathlib import Path

from paradapt.cli import ConfigError

#: the lock file inside a run directory; it holds the pid of the run that owns it
LOCK_NAME = ".paradapt.lock"
#: default parent of the run directories
DEFAULT_PARENT = Path("runs")


class RunDirError(ConfigError):
    """The output directory cannot be used; the message says why and what to do."""


def _entries(path: Path) -> list[str]:
    return sorted(p.name for p in path.iterdir() if p.name != LOCK_NAME)


def check_out(path: Path, overwrite: bool = False, flag: str = "--out") -> None:
    """Refuse an output directory that cannot be used, before anything is created.

    Raises:
        RunDirError: ``path`` is a file, lies under a file, is not writable, or is a
            non-empty directory and ``overwrite`` is false.
    """
    if path.exists() or path.is_symlink():
        if not path.is_dir():
            raise RunDirError(f"{flag} {str(path)!r} is a file, not a directory; give a "
                              "directory (it is created when missing)")
        if not os.access(path, os.W_OK | os.X_OK):
            raise RunDirError(f"{flag} {str(path)!r}: the directory is not writable")
        _probe(path, flag)
        _refuse_if_locked(path, flag)  # a run in progress is named, whatever else is there
        entries = _entries(path)
        if entries and not overwrite:
            shown = ", ".join(entries[:5]) + (", ..." if len(entries) > 5 else "")
            raise RunDirError(f"{flag} {str(path)!r} is not empty ({len(entries)} entries: "
                              f"{shown}); give an empty or new directory, or --overwrite to "
                              "empty it first")
        return
    parent = path.parent
    while not parent.exists():
        if parent == parent.parent:
            break
        parent = parent.parent
    if not parent.is_dir():
        raise RunDirError(f"{flag} {str(path)!r}: {str(parent)!r} is a file, so the directory "
                          "cannot be created under it")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise RunDirError(f"{flag} {str(path)!r}: cannot create it, {str(parent)!r} is not "
                          "writable")
    _probe(path, flag)


def _probe(path: Path, flag: str) -> None:
    """:func:`paradapt.inputs.check_output_dir`'s probe (a file made and removed in the
    nearest existing directory): ``os.access`` says yes to root where creating a file
    still fails (``/proc``, some read-only mounts)."""
    from paradapt.inputs import InputError, check_output_dir

    try:
        check_output_dir(path, flag)
    except InputError as exc:
        raise RunDirError(str(exc)) from None


def _refuse_if_locked(path: Path, flag: str) -> None:
    """Refuse a directory whose lock another run holds (a test-and-release: takes nothing)."""
    lock = path / LOCK_NAME
    try:
        fd = os.open(lock, os.O_RDONLY | os.O_CLOEXEC)
    except OSError:
        return
    try:
        fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
    except OSError as exc:
        if exc.errno in (errno.EWOULDBLOCK, errno.EAGAIN):
            raise RunDirError(f"{flag} {str(path)!r} is in use by {_holder(lock, fd)} (lock "
                              f"file {str(lock)!r}); wait for it to end or give another "
                              "directory") from None
    finally:
        os.close(fd)


def check_output_file(path: str | None, flag: str) -> None:
    """Refuse an output file (``--json``, ``--markdown``, ``--plot``, ...) that cannot be
    written, before any work is done: a directory, a missing parent directory, a parent
    that is a file, or a read-only location.

    Raises:
        RunDirError: naming the flag and the path.
    """
    if path is None:
        return
    if not str(path).strip():
        raise RunDirError(f"{flag}: the file name is empty")
    p = Path(path)
    if p.is_dir():
        raise RunDirError(f"{flag} {str(p)!r} is a directory; give a file name")
    parent = p.parent
    if not parent.exists():
        raise RunDirError(f"{flag} {str(p)!r}: the directory {str(parent)!r} does not exist")
    if not parent.is_dir():
        raise RunDirError(f"{flag} {str(p)!r}: {str(parent)!r} is not a directory")
    if p.exists() and not os.access(p, os.W_OK):
        raise RunDirError(f"{flag} {str(p)!r}: the file is not writable")
    if not p.exists() and not os.access(parent, os.W_OK | os.X_OK):
        raise RunDirError(f"{flag} {str(p)!r}: the directory {str(parent)!r} is not writable")
    from paradapt.inputs import InputError
    from paradapt.inputs import check_output_file as _check

    try:  # a FIFO or socket at the path; the write probe (see _probe)
        _check(p, flag)
    except InputError as exc:
        raise RunDirError(str(exc)) from None


def default_path(suffix: str = "", parent: Path = DEFAULT_PARENT) -> Path:
    """``runs/<YYYYmmdd-HHMMSS><suffix>`` (made unique by :func:`claim`)."""
    return parent / f"{_dt.datetime.now().strftime('%Y%m%d-%H%M%S')}{suffix}"


@dataclass
class RunDir:
    """A claimed run directory: the lock is held until :meth:`release`."""

    path: Path
    fd: int
    #: directories this claim created (innermost first), removed by :meth:`discard`
    created: list[Path] = field(default_factory=list)
    #: what the claim did that the user should know (a stale lock removed, emptied)
    notes: list[str] = field(default_factory=list)

    @property
    def lock_path(self) -> Path:
        return self.path / LOCK_NAME

    def release(self) -> None:
        """Remove the lock file and drop the lock (idempotent)."""
        if self.fd < 0:
            return
        try:
            self.lock_path.unlink(missing_ok=True)
        except OSError:
            pass  # a run directory that became read-only keeps its lock file, unlocked
        os.close(self.fd)
        self.fd = -1

    def discard(self) -> None:
        """Release, then remove what this claim created (for a run refused after it)."""
        self.release()
        if self.created:
            shutil.rmtree(self.path, ignore_errors=True)
            for d in self.created[1:]:  # parents it made, if nothing else went there
                try:
                    d.rmdir()
                except OSError:
                    break
        elif self.path.is_dir():
            # the directory existed (empty, or emptied by --overwrite): empty it again
            for p in self.path.iterdir():
                if p.is_dir() and not p.is_symlink():
                    shutil.rmtree(p, ignore_errors=True)
                else:
                    p.unlink(missing_ok=True)


def _mkdirs(path: Path) -> list[Path]:
    """Create ``path`` and its missing parents; the ones created, outermost first."""
    missing = []
    p = path
    while not p.exists():
        missing.append(p)
        if p == p.parent:
            break
        p = p.parent
    made = []
    for d in reversed(missing):
        try:
            d.mkdir()
            made.append(d)
        except FileExistsError:
            pass  # another run made it meanwhile: the lock decides
    return made


def _holder(lock: Path, fd: int) -> str:
    """Who holds the lock: the pid in the file, else the kernel's /proc/locks entry."""
    try:
        pid = os.pread(fd, 32, 0).decode("ascii", "replace").strip()
    except OSError:
        pid = ""
    if not pid:
        try:
            ino = os.fstat(fd).st_ino
            for line in Path("/proc/locks").read_text().splitlines():
                parts = line.split()
                if len(parts) > 5 and parts[1] == "FLOCK" and parts[5].endswith(f":{ino}"):
                    pid = parts[4]
                    break
        except OSError:
            pass
    return f"pid {pid}" if pid else "another run (pid not yet written)"


def _lock(path: Path, flag: str) -> tuple[int, list[str]]:
    """Take the directory's lock (non-blocking); returns (fd, notes)."""
    lock = path / LOCK_NAME
    notes: list[str] = []
    for _ in range(10):
        stale = lock.exists()
        fd = os.open(lock, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            who = _holder(lock, fd)
            os.close(fd)
            if exc.errno in (errno.EWOULDBLOCK, errno.EAGAIN):
                raise RunDirError(f"{flag} {str(path)!r} is in use by {who} (lock file "
                                  f"{str(lock)!r}); wait for it to end or give another "
                                  "directory") from None
            raise RunDirError(f"{flag} {str(path)!r}: cannot lock it ({exc.strerror})") from None
        # the holder before us may have removed the file after we opened it: the lock
        # must be on the file that is at the path now
        try:
            same = os.stat(lock).st_ino == os.fstat(fd).st_ino
        except FileNotFoundError:
            same = False
        if not same:
            os.close(fd)
            continue
        if stale and os.fstat(fd).st_size:
            old = os.pread(fd, 32, 0).decode("ascii", "replace").strip()
            notes.append(f"removed the stale lock of a run that did not end cleanly (pid {old})")
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        return fd, notes
    raise RunDirError(f"{flag} {str(path)!r}: its lock file keeps being replaced; is another "
                      "program using the directory?")


def claim(path: Path | None, overwrite: bool = False, suffix: str = "",
          flag: str = "--out") -> RunDir:
    """Create (or reuse an empty) run directory and lock it for this run.

    Args:
        path: the ``--out`` directory, or None for a unique default under ``runs/``.
        overwrite: empty a non-empty directory (after the lock is held).
        suffix: appended to a default name (``-kamal-theorem1``).

    Raises:
        RunDirError: the directory is unusable, not empty (without ``overwrite``), or
            locked by another run (the message names its pid).
    """
    if path is None:
        base = default_path(suffix)
        check_out(base.parent, overwrite=True, flag="the runs directory")  # may hold runs
        created_parents = _mkdirs(base.parent)
        for i in range(1, 10_000):
            cand = base if i == 1 else base.with_name(f"{base.name}-{i}")
            try:
                cand.mkdir()
            except FileExistsError:
                continue
            fd, notes = _lock(cand, flag)
            return RunDir(cand, fd, [cand, *reversed(created_parents)], notes)
        raise RunDirError(f"cannot find a free run directory name under {str(base.parent)!r}")
    check_out(path, overwrite, flag)
    try:
        created = _mkdirs(path)
    except OSError as exc:
        raise RunDirError(f"{flag} {str(path)!r}: cannot create the directory "
                          f"({exc.strerror})") from None
    # refused here, the directory is left alone: the run holding it may have made it
    fd, notes = _lock(path, flag)
    rd = RunDir(path, fd, list(reversed(created)), notes)  # innermost (path) first
    entries = _entries(path)
    if entries:
        if not overwrite:
            # another run filled it between the check and the lock
            rd.release()
            raise RunDirError(f"{flag} {str(path)!r} is not empty ({len(entries)} entries); "
                              "give an empty or new directory, or --overwrite")
        for name in entries:
            p = path / name
            if p.is_dir() and not p.is_symlink():
                shutil.rmtree(p)
            else:
                p.unlink()
        rd.notes.append(f"--overwrite: emptied {str(path)!r} ({len(entries)} entries)")
    return rd
