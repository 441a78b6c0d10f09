"""The life cycle shared by the simulated devices that sit on a python-can bus.

:class:`~sim_backend.firmware.virtual_can.VirtualCanFirmware` (the project's own drive
firmware), :class:`~sim_backend.cia402_drive.SimCia402Drives` (CiA 402 drives) and the
simulated ODrives each own a bus and, in real time, one background thread that answers
it. Starting, stopping and closing that
thread is the same for both and lives here: ``start`` is idempotent, ``stop`` joins the
thread (5 s at most: the thread wakes at least every few ms to see the stop event),
``close`` stops and shuts the bus down once, and the device is a context manager. The
thread's SCHED_FIFO priority (:func:`raise_priority`) and its idle wake-up
(:data:`IDLE_WAKE_S`) are shared here too.
"""

from __future__ import annotations

import os
import threading
from typing import Any

import can

#: how often a real-time device thread wakes on its own when no frame comes, s (well
#: below the 20 ms default watchdog, so a silent host is still caught within a few ms)
IDLE_WAKE_S = 0.004


def raise_priority(pid: int = 0, priority: int = 70) -> bool:
    """SCHED_FIFO ``priority`` for thread/process ``pid`` (0: the calling thread) when
    permitted; True if it took effect. The simulated firmware answers within a period
    on a loaded machine only with it (the callers give it the loop's priority)."""
    try:
        os.sched_setscheduler(pid, os.SCHED_FIFO, os.sched_param(priority))
    except (OSError, AttributeError):
        return False
    return True


class BusThreadDevice:
    """Base of a simulated device owning ``self.bus`` and at most one answering thread."""

    bus: can.BusABC

    def __init__(self) -> None:
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self.closed = False

    def _start_thread(self, name: str, *args: Any) -> None:
        """Run ``self._run(*args)`` in a daemon thread, unless one already runs."""
        if self._thread is not None:
            return
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, args=args, name=name, daemon=True)
        self._thread.start()

    def _run(self, *args: Any) -> None:  # pragma: no cover - each device defines its own
        raise NotImplementedError

    def stop(self) -> None:
        """Stop the background thread (no-op when not running)."""
        if self._thread is not None:
            self._stop.set()
            self._thread.join(timeout=5.0)
            self._thread = None

    def close(self) -> None:
        """Stop and shut the bus down (idempotent)."""
        if self.closed:
            return
        self.stop()
        self.closed = True
        self.bus.shutdown()

    def __enter__(self) -> BusThreadDevice:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
