"""SIGINT, SIGTERM and SIGHUP from the command's first line on (stdlib only, imported first).

Python turns SIGINT into ``KeyboardInterrupt`` but leaves SIGTERM and SIGHUP deadly:
a ``kill`` during the imports, the checks or the opening of a bus would end the
process with no safe stop and no word. :func:`handling` (entered by
:func:`paradapt.cli.main` before anything else) makes both raise :class:`Signalled`, a
``KeyboardInterrupt``, until :func:`hal.loop.terminate_gracefully` takes over for the run
itself. Wherever such an exception lands, the command ends the same way: what had been
opened is closed, a run directory that exists gets a summary with the reason, and the
exit status is 128 + the signal (130, 143, 129).

Before the interpreter runs the first line of ``paradapt`` (0.05–0.1 s after the
process starts on a loaded 2-core machine) no Python program can handle a signal:
SIGTERM and SIGHUP end the process at once (a shell reports 128 + the signal) and
SIGINT makes CPython's own start-up print a traceback; either way nothing was created.
A launcher that must not lose such a signal starts ``paradapt`` with SIGINT, SIGTERM and
SIGHUP blocked: :func:`handling` unblocks them once its handlers are in place, and a
signal that came meanwhile is then handled like any other (the tests start it so).
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator

#: the signals that end a command gracefully
GRACEFUL = tuple(getattr(signal, n) for n in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, n))


class Signalled(KeyboardInterrupt):
    """SIGTERM or SIGHUP outside the run's own handlers (same attributes as
    :class:`hal.loop.Terminated`)."""

    def __init__(self, signum: int) -> None:
        super().__init__(signum)
        self.signum = signum
        self.signame = signal.Signals(signum).name


def signum_of(exc: BaseException) -> int:
    """The signal behind a ``KeyboardInterrupt`` (SIGINT when it carries none)."""
    num = getattr(exc, "signum", None)
    return int(num) if isinstance(num, int) else int(signal.SIGINT)


def describe(exc: BaseException) -> str:
    """'interrupted (Ctrl-C)' or 'terminated (SIGTERM)', as the loop words its faults."""
    num = signum_of(exc)
    if num == signal.SIGINT:
        return "interrupted (Ctrl-C)"
    return f"terminated ({signal.Signals(num).name})"


@contextlib.contextmanager
def handling() -> Iterator[None]:
    """SIGTERM/SIGHUP raise :class:`Signalled` while inside (main thread only); the old
    handlers come back on exit (so ``main(argv)`` in a test leaves its process as it was)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def raise_signalled(signum: int, _frame: object) -> None:
        raise Signalled(signum)

    old = {}
    for sig in GRACEFUL:
        if sig == signal.SIGINT:
            continue  # Python's own handler raises KeyboardInterrupt
        old[sig] = signal.signal(sig, raise_signalled)
    # a launcher may start paradapt with these signals blocked, so that none is lost to the
    # interpreter's own start-up: one that came meanwhile is delivered here, to the handler
    signal.pthread_sigmask(signal.SIG_UNBLOCK, GRACEFUL)
    try:
        yield
    finally:
        for sig, handler in old.items():
            signal.signal(sig, handler)


@contextlib.contextmanager
def deferred() -> Iterator[list[int]]:
    """Hold SIGINT/SIGTERM/SIGHUP while writing what must be complete (a summary, a clean
    shutdown); yields the list of the signals that came meanwhile."""
    got: list[int] = []
    if threading.current_thread() is not threading.main_thread():
        yield got
        return
    old = {sig: signal.signal(sig, lambda signum, _f: got.append(signum)) for sig in GRACEFUL}
    try:
        yield got
    finally:
        for sig, handler in old.items():
            signal.signal(sig, handler)


def raise_pending(got: list[int]) -> None:
    """Raise, as the handlers would have, the first of the signals ``deferred`` held."""
    if got:
        raise KeyboardInterrupt() if got[0] == signal.SIGINT else Signalled(got[0])


@contextlib.contextmanager
def held() -> Iterator[None]:
    """Hold the signals over a block that must not be cut (the imports: numpy turns a
    KeyboardInterrupt inside its C-extension import into an ImportError), then raise the
    first one that came."""
    with deferred() as got:
        yield
    raise_pending(got)
