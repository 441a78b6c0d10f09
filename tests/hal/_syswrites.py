"""Watch this process for files opened for writing under system-wide trees (/sys,
/proc/sys): an audit hook (PEP 578) sees every ``open()``, ``io.open`` and ``os.open``
with its mode and flags, whichever module makes the call."""

from __future__ import annotations

import contextlib
import os
import sys
from collections.abc import Iterator

_WRITE_FLAGS = os.O_WRONLY | os.O_RDWR | os.O_APPEND | os.O_CREAT | os.O_TRUNC
_watchers: list[tuple[tuple[str, ...], list[str]]] = []
_installed = False


def _hook(event: str, args: tuple) -> None:
    if event != "open" or not _watchers:
        return
    path, mode, flags = args
    if isinstance(path, bytes):
        path = os.fsdecode(path)
    if not isinstance(path, str):
        return  # an fd
    writing = (isinstance(mode, str) and any(c in mode for c in "wax+")) or (
        isinstance(flags, int) and bool(flags & _WRITE_FLAGS))
    if not writing:
        return
    full = os.path.abspath(path)
    for prefixes, hits in _watchers:
        if full.startswith(prefixes):
            hits.append(full)


@contextlib.contextmanager
def writes_under(*prefixes: str) -> Iterator[list[str]]:
    """Yields the list of paths under ``prefixes`` this process opened for writing while
    inside (the hook stays installed, idle, afterwards: audit hooks cannot be removed)."""
    global _installed
    if not _installed:
        sys.addaudithook(_hook)
        _installed = True
    hits: list[str] = []
    entry = (tuple(prefixes), hits)
    _watchers.append(entry)
    try:
        yield hits
    finally:
        _watchers.remove(entry)


def system_settings() -> dict[str, str]:
    """The work-queue cpumask and the scheduler's sysctls, as text (what a simulation
    could be tempted to tune)."""
    paths = ["/sys/devices/virtual/workqueue/cpumask"]
    kernel = "/proc/sys/kernel"
    if os.path.isdir(kernel):
        paths += [os.path.join(kernel, n) for n in sorted(os.listdir(kernel))
                  if n.startswith("sched")]
    out = {}
    for p in paths:
        try:
            with open(p, encoding="ascii") as f:
                out[p] = f.read()
        except OSError:
            continue
    return out


_SITECUSTOMIZE = '''\
import os, sys
_LOG = os.environ.get("PARADAPT_SYSWRITES_LOG")
_PREFIXES = tuple(os.environ.get("PARADAPT_SYSWRITES_PREFIXES", "/sys/:/proc/sys/").split(":"))
_FLAGS = os.O_WRONLY | os.O_RDWR | os.O_APPEND | os.O_CREAT | os.O_TRUNC
def _paradapt_syswrites(event, args):
    if event != "open":
        return
    path, mode, flags = args
    if isinstance(path, bytes):
        path = os.fsdecode(path)
    if not isinstance(path, str):
        return
    writing = (isinstance(mode, str) and any(c in mode for c in "wax+")) or (
        isinstance(flags, int) and bool(flags & _FLAGS))
    full = os.path.abspath(path)
    if writing and full.startswith(_PREFIXES) and full != _LOG:
        with open(_LOG, "a") as f:
            f.write(f"{os.getpid()} {full}\\n")
if _LOG:
    sys.addaudithook(_paradapt_syswrites)
'''


def watching_env(tmp: str, env: dict[str, str] | None = None,
                 prefixes: tuple[str, ...] = ("/sys/", "/proc/sys/")) -> tuple[dict[str, str], str]:
    """(environment, log path) for a child Python process (and its own children) that
    records every file it opens for writing under /sys or /proc/sys into the log: a
    ``sitecustomize`` on ``PYTHONPATH`` installs the audit hook at start-up."""
    hook_dir = os.path.join(tmp, "syswrites-hook")
    os.makedirs(hook_dir, exist_ok=True)
    with open(os.path.join(hook_dir, "sitecustomize.py"), "w", encoding="ascii") as f:
        f.write(_SITECUSTOMIZE)
    log = os.path.join(tmp, "syswrites.log")
    out = dict(os.environ if env is None else env)
    out["PYTHONPATH"] = os.pathsep.join(p for p in (hook_dir, out.get("PYTHONPATH", "")) if p)
    out["PARADAPT_SYSWRITES_LOG"] = log
    out["PARADAPT_SYSWRITES_PREFIXES"] = ":".join(prefixes)
    return out, log
