"""The host's work per cycle leaves out the time a read waits for the drives' feedback.

A fake link whose feedback arrives only in a blocking read, after a delay of fake time
(the simulated firmware answering late): the real-time clock's ``host_work`` excludes
that wait, ``host_wait`` holds it, ``host_busy`` is both (no timing measured: the time
is the test's own).
"""

from __future__ import annotations

from pathlib import Path

import pytest

from firmware_bridge import codec
from firmware_bridge.codec import DriveState, Fault, Feedback, Frame
from firmware_bridge.links import Link
from hal.backends.common import DriveBus, LinkEncoders
from hal.config import parse_config
from hal.rt import RealTimeClock
from tests.hal._fake_time import FakeTime


class LateLink(Link):
    """Answers each tick with feedback that a non-blocking poll does not see when
    ``late`` is set: it comes in the first blocking read, ``delay_s`` later."""

    def __init__(self, fake_time: FakeTime, delay_s: float) -> None:
        super().__init__()
        self.ft = fake_time
        self.delay_s = delay_s
        self.late = True
        self.pending: list[Frame] = []

    def send_batch(self, frames) -> int:  # noqa: ANN001
        frames = list(frames)
        seq = frames[-1].data[1]  # command payload: flags, seq, current
        self.pending = [codec.encode(Feedback(i + 1, 1000 + i, 0, DriveState.ENABLED, False,
                                              Fault(0), seq)) for i in range(len(frames))]
        return len(frames)

    def _read_frames(self, timeout_s: float) -> list[Frame]:
        if timeout_s <= 0 and self.late:
            return []
        if timeout_s > 0:
            self.ft.t += self.delay_s  # blocked while the drives answer
            self.blocked_s += self.delay_s
        out, self.pending = self.pending, []
        return out


def _rig(fake_time: FakeTime, delay_s: float) -> tuple[DriveBus, LinkEncoders, LateLink]:
    link = LateLink(fake_time, delay_s)
    bus = DriveBus(lambda: link, parse_config({}), "can")
    enc = LinkEncoders(bus, [1.0, 1.0, 1.0])
    enc.feedback_wait_s = 3e-4
    enc.configure()
    return bus, enc, link


def test_a_read_waiting_for_late_feedback_is_host_wait_not_host_work(fake_time: FakeTime) -> None:
    bus, enc, link = _rig(fake_time, delay_s=2e-4)
    clk = RealTimeClock(1e-3, rt=False)
    bus.wait_sink = clk.add_wait
    clk.start()
    clk.rebase()
    statuses = []
    for k in range(1, 5):
        link.late = k % 2 == 1  # cycles 1 and 3 wait, 2 and 4 find their feedback in
        bus.send_tick((k - 1) * 1e-3, [10.0] * 3, True)
        fake_time.t += 5e-5  # the host's work before the read
        statuses.append(enc.read(k * 1e-3)[0].value)
        fake_time.t += 5e-5  # and after it
        clk.wait_next(k)
    st = clk.stats()
    clk.stop()
    assert statuses == ["ok"] * 4  # every read got the tick's feedback
    assert enc.waits == 2
    assert st["host_wait_cycles"] == 2
    assert st["host_wait_max_us"] == pytest.approx(200.0, abs=1.0)
    assert st["host_work_max_us"] == pytest.approx(100.0, abs=1.0)  # the wait left out
    assert st["host_busy_max_us"] == pytest.approx(300.0, abs=1.0)
    enc.shutdown()


def test_feedback_that_never_comes_is_waited_for_once_and_reported(fake_time: FakeTime) -> None:
    """A drive that does not answer: the read waits out feedback_wait_s, says STALE,
    and the whole bounded wait is host_wait."""
    bus, enc, link = _rig(fake_time, delay_s=0.0)
    waits: list[float] = []
    bus.wait_sink = waits.append
    bus.send_tick(0.0, [10.0] * 3, True)
    link.pending = []  # the answer is lost

    def blocked_read(timeout_s: float) -> list[Frame]:
        if timeout_s > 0:
            fake_time.t += timeout_s
            link.blocked_s += timeout_s
        return []

    link._read_frames = blocked_read  # type: ignore[method-assign]
    status, _ = enc.read(1e-3)
    assert status.value == "stale"
    assert len(waits) == 1 and waits[0] == pytest.approx(3e-4, abs=1e-6)
    enc.shutdown()


def test_the_loop_benchmark_reports_work_wait_busy_cpu_and_pools_its_floor(
        fake_time: FakeTime) -> None:
    from benchmarks.loop import _figures, overrun_ratio, pooled

    clk = RealTimeClock(1e-3, rt=False)
    clk.start()
    clk.rebase()
    for k in range(1, 4):
        clk.add_wait(1e-4)
        fake_time.t += 2e-4
        clk.wait_next(k)
    st = clk.stats()
    clk.stop()
    figs = _figures(st)
    for name in ("host_work", "host_wait", "host_busy", "host_cpu"):
        for q in ("p50", "p99", "max"):
            assert figs[f"{name}_{q}_us"] == st[f"{name}_{q}_us"]
    assert figs["host_wait_cycles"] == 3
    a = {"cycles": 1000, "overruns": 1, "missed_periods": 2, "late_max_us": 10.0}
    b = {"cycles": 3000, "overruns": 0, "missed_periods": 0, "late_max_us": 30.0}
    floor = pooled(a, b)
    assert (floor["cycles"], floor["overruns"], floor["late_max_us"]) == (4000, 1, 30.0)
    assert overrun_ratio({"overrun_fraction": 2 / 4000}, floor) == pytest.approx(2.0)


def test_the_can_io_floor_runs_a_cycle_of_bus_traffic_and_hands_back_the_cpu() -> None:
    """``loop.floor_can_io``: every cycle runs (the clock skips none it counts), the echo
    thread's feedback reaches the link (at most three frames per cycle sent), and the
    process's CPU affinity is what it was."""
    import os

    from benchmarks.loop import _ratio, can_io_floor

    before = os.sched_getaffinity(0)
    st = can_io_floor(0.05, cpu=max(before))
    assert st["cycles"] + st["missed_periods"] == 50
    assert 0 < st["feedback_frames"] <= 3 * 50
    assert os.sched_getaffinity(0) == before
    assert _ratio(2.0, 4.0) == 0.5 and _ratio(1.0, 0.0) is None and _ratio(None, 1.0) is None


def test_the_loop_floor_stand_ins_replay_the_first_real_result() -> None:
    """``benchmarks/loop_floor``: a stage's stand-in calls the real stage once and then
    hands back that result without calling it again."""
    from benchmarks.loop_floor import _replay

    class Stage:
        calls = 0

        def read(self, t: float) -> tuple[str, float]:
            self.calls += 1
            return ("ok", t)

    s = Stage()
    _replay(s, "read")
    assert s.read(1.0) == ("ok", 1.0)
    assert s.read(2.0) == ("ok", 1.0) and s.read(3.0) == ("ok", 1.0)
    assert s.calls == 1


def test_the_loop_floor_runs_the_default_loop_with_every_stage_stood_in() -> None:
    """The stubbed default run goes through the loop (no stage raises on a replayed value)
    and reports a per-cycle time for both robots' loops."""
    from benchmarks.loop_floor import _per_cycle_s

    for robot in ("kamal", "diamond"):
        per_cycle_s, cycles = _per_cycle_s(robot, 0.05, True)
        assert cycles == 50 and per_cycle_s > 0.0


def test_the_loop_floor_formats_the_logs_own_bytes(tmp_path: Path) -> None:
    """``csv_row_us`` times the formatting of the run's own log.csv: the format and rows it
    uses give back that file's bytes exactly."""
    from benchmarks.loop_floor import _per_cycle_s, log_rows

    log = tmp_path / "log.csv"
    _, cycles = _per_cycle_s("kamal", 0.05, False, keep_log=log)
    assert cycles == 50
    fmt, rows = log_rows(log)
    header, body = log.read_text().split("\n", 1)
    assert len(rows) == 50 and "".join(fmt % r for r in rows) == body
