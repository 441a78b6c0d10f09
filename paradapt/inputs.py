"""Checks of the paths a user hands in, made before a command creates anything.

Reading is :mod:`hal.yamlfile`'s :func:`~hal.yamlfile.read_bytes` (regular files only,
a size cap per kind). This module holds the output side: every output path a command
will write is checked here first — an existing path of the wrong kind (a directory where
a file is written, a FIFO, a file where a directory is made), a parent that does not
exist or cannot be written (a read-only file system, ``/proc``), and an output that is
one of the command's own input files — so that a refusal leaves nothing behind.

Writability is probed by creating and removing a uniquely named empty file in the
nearest existing directory (``os.access`` says yes to root on most file systems where
creating a file still fails).
"""

from __future__ import annotations

import os
import stat
import tempfile
from collections.abc import Iterable
from pathlib import Path

from hal.yamlfile import YamlFileError, check_regular, clip


class InputError(ValueError):
    """A path a command was given cannot be used; the message names the option and path."""


def _nearest_existing(p: Path) -> Path:
    q = p.absolute()
    while not q.exists() and q != q.parent:
        q = q.parent
    return q


def _probe_writable(d: Path, what: str, target: Path) -> None:
    if not d.is_dir():
        raise InputError(f"{what} {str(target)!r}: {str(d)!r} is a file, so the path cannot be "
                         "created under it")
    try:
        fd, name = tempfile.mkstemp(prefix=".paradapt-probe-", dir=d)
    except OSError as exc:
        raise InputError(f"{what} {str(target)!r}: cannot write in {str(d)!r} "
                         f"({exc.strerror or exc})") from None
    os.close(fd)
    os.unlink(name)


def check_output_file(path: str | Path, what: str, inputs: Iterable[str | Path] = ()) -> None:
    """Refuse an output file path that cannot be written, before anything is written.

    Allowed: a new file in a writable directory (missing parent directories are created
    by the writer only where the command says so: here the nearest existing ancestor is
    probed), an existing regular file (replaced), or a character device such as
    ``/dev/null``. Refused: a directory, a FIFO, a socket, a path under a file, a
    directory that cannot be written, and one of ``inputs``.
    """
    p = Path(path)
    for src in inputs:
        try:
            same = p.exists() and Path(src).exists() and os.path.samefile(p, src)
        except OSError:
            same = False
        if same or p.absolute() == Path(src).absolute():
            raise InputError(f"{what} {clip(str(p))!r} is also an input file; it would be "
                             "overwritten: name another output")
    if p.exists():
        mode = p.stat().st_mode
        if stat.S_ISCHR(mode):
            return
        if not stat.S_ISREG(mode):
            kind = "a directory" if stat.S_ISDIR(mode) else "not a regular file"
            raise InputError(f"{what} {clip(str(p))!r} is {kind}; expected a file to write")
        if not os.access(p, os.W_OK):
            raise InputError(f"{what} {clip(str(p))!r}: cannot be written (permission denied)")
    _probe_writable(_nearest_existing(p.parent), what, p)


def check_output_dir(path: str | Path, what: str) -> None:
    """Refuse an output directory path that cannot be made or written, before anything is.

    An existing directory is probed for writing; a missing one must have a writable
    nearest existing ancestor; a file at the path, or on the way to it, is refused.
    """
    p = Path(path)
    if p.exists():
        if not p.is_dir():
            raise InputError(f"{what} {clip(str(p))!r} is a file; expected a directory")
        _probe_writable(p, what, p)
        return
    _probe_writable(_nearest_existing(p), what, p)


def check_input_file(path: str | Path, what: str) -> None:
    """Refuse ``path`` unless it is an existing regular file (not opened)."""
    try:
        check_regular(path, what)
    except YamlFileError as exc:
        raise InputError(str(exc)) from None
