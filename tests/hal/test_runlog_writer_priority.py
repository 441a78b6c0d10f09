"""The run log's writer thread runs just below the real-time loop that started it."""

from __future__ import annotations

import os
import threading

import pytest

from hal.runlog import WRITER_PRIORITY_BELOW_LOOP, _below_the_loop


def _in_thread(policy: int, prio: int) -> tuple[int, int] | str:
    """(scheduler, priority) a thread under ``policy``/``prio`` has after the call."""
    out: list[tuple[int, int] | str] = []

    def body() -> None:
        try:
            os.sched_setscheduler(0, policy, os.sched_param(prio))
        except PermissionError:
            out.append("not permitted")
            return
        _below_the_loop()
        out.append((os.sched_getscheduler(0), os.sched_getparam(0).sched_priority))
        os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))

    t = threading.Thread(target=body)
    t.start()
    t.join()
    return out[0]


def test_a_writer_started_by_a_fifo_loop_takes_two_below_it() -> None:
    got = _in_thread(os.SCHED_FIFO, 20)
    if got == "not permitted":
        pytest.skip("SCHED_FIFO is not permitted here")
    assert WRITER_PRIORITY_BELOW_LOOP == 2
    assert got == (os.SCHED_FIFO, 18)


def test_a_writer_started_by_an_ordinary_or_low_fifo_thread_is_ordinary() -> None:
    assert _in_thread(os.SCHED_OTHER, 0) == (os.SCHED_OTHER, 0)
    got = _in_thread(os.SCHED_FIFO, 2)  # 2 - 2 < 1: no real-time priority left below
    if got == "not permitted":
        pytest.skip("SCHED_FIFO is not permitted here")
    assert got == (os.SCHED_OTHER, 0)
