"""The real-time clock: deadlines, skipping, fallbacks (outcomes only, never timing)."""

from __future__ import annotations

import gc

import pytest

import hal.rt as rt
from hal.rt import RealTimeClock
from tests.hal._fake_time import FakeTime


def test_waits_to_absolute_deadlines(fake_time: FakeTime) -> None:
    clk = RealTimeClock(1e-3, rt=False)
    clk.start()
    t0 = fake_time.t
    for k in range(1, 6):
        assert clk.wait_next(k) == k
        assert fake_time.t - t0 >= k * 1e-3
        assert fake_time.t - t0 < k * 1e-3 + 1e-5
    clk.stop()
    assert clk.overruns == 0 and clk.stats()["cycles"] == 5


def test_missed_periods_are_skipped_and_counted(fake_time: FakeTime) -> None:
    clk = RealTimeClock(1e-3, rt=False)
    clk.start()
    clk.wait_next(1)
    fake_time.t += 3.5e-3  # a 3.5 ms stall after cycle 1
    k = clk.wait_next(2)
    # one overrun (as ros2_control reports one per occurrence) that skipped periods 2..4
    assert k == 5 and clk.overruns == 1 and clk.missed_periods == 3
    st = clk.stats()
    assert st["overrun_fraction"] == pytest.approx(1 / 2)  # of the 2 cycles run
    assert st["missed_fraction"] == pytest.approx(3 / 5)  # of the 5 periods elapsed
    clk.stop()


def test_gc_disabled_in_the_loop_and_restored(fake_time: FakeTime) -> None:
    gc.enable()
    clk = RealTimeClock(1e-3, rt=False)
    clk.start()
    assert not gc.isenabled()
    clk.stop()
    clk.stop()
    assert gc.isenabled()


def test_refused_rt_settings_fall_back_with_one_warning_each(fake_time, monkeypatch) -> None:  # noqa: ANN001
    def refuse(*a: object) -> None:
        raise PermissionError(1, "Operation not permitted")

    class NoLock:
        def mlockall(self, flags: int) -> int:
            return -1  # as with RLIMIT_MEMLOCK too small (errno left as it is)

        def munlockall(self) -> int:
            return 0

    monkeypatch.setattr(rt.os, "sched_setscheduler", refuse)
    monkeypatch.setattr(rt.os, "sched_setaffinity", refuse)
    monkeypatch.setattr(rt, "_libc", NoLock)
    clk = RealTimeClock(1e-3, rt=True, cpu=1)
    clk.start()
    clk.stop()
    s = clk.stats()
    assert s["rt_sched_fifo"] is False and s["rt_affinity"] is False and s["rt_mlockall"] is False
    assert sum("SCHED_FIFO" in w for w in s["rt_warnings"]) == 1
    assert sum("affinity" in w for w in s["rt_warnings"]) == 1
    assert sum("mlockall" in w for w in s["rt_warnings"]) == 1


@pytest.mark.parametrize("kw,msg", [({"period_s": 0.0}, "period_s"),
                                    ({"period_s": 1e-3, "spin_s": 2e-3}, "spin_s"),
                                    ({"period_s": 1e-3, "priority": 120}, "priority")])
def test_bad_settings_are_refused(kw, msg) -> None:  # noqa: ANN001
    with pytest.raises(ValueError, match=msg):
        RealTimeClock(**kw)


def test_rebase_makes_now_cycle_0_without_an_overrun(fake_time: FakeTime) -> None:
    clk = RealTimeClock(1e-3, rt=False)
    clk.start()
    fake_time.t += 0.05  # the drives' enable handshake, between start() and cycle 0
    clk.rebase()
    assert clk.wait_next(1) == 1
    assert clk.overruns == 0 and clk.missed_periods == 0 and clk.stats()["cycles"] == 1
    assert clk.now() == pytest.approx(1e-3, abs=1e-5)
    clk.stop()


def test_host_work_is_the_time_from_each_wake_up_to_the_next_wait(fake_time: FakeTime) -> None:
    clk = RealTimeClock(1e-3, rt=False)
    clk.start()
    clk.rebase()
    for k, work in enumerate((2e-4, 1e-4, 3e-4, 1e-4), start=1):
        fake_time.t += work  # the cycle's work
        clk.wait_next(k)
    st = clk.stats()
    clk.stop()
    assert st["host_work_p50_us"] == pytest.approx(150.0, abs=1.0)
    assert st["host_work_max_us"] == pytest.approx(300.0, abs=1.0)
    assert st["host_work_p50_us"] <= st["host_work_p99_us"] <= st["host_work_max_us"]


def test_idle_left_is_the_sleep_a_helper_thread_may_use(fake_time: FakeTime) -> None:
    clk = RealTimeClock(1e-3, rt=False, spin_s=2e-4)
    seen: list[float] = []
    clk.start()
    assert clk.idle_left_s() <= 0  # running, not waiting

    def sleep(s: float) -> None:  # what a writer thread would see during the wait
        seen.append(clk.idle_left_s())
        fake_time.t += s

    rt.time.sleep = sleep  # type: ignore[assignment]  (the fixture restores it)
    fake_time.t += 3e-4
    clk.wait_next(1)
    assert seen and seen[0] == pytest.approx(1e-3 - 3e-4 - 2e-4, abs=1e-5)
    assert clk.idle_left_s() <= 0
    clk.stop()


def test_the_switch_interval_is_short_during_the_run_and_restored() -> None:
    import sys

    before = sys.getswitchinterval()
    clk = RealTimeClock(1e-3, rt=False)
    clk.start()
    assert sys.getswitchinterval() <= 1e-4
    clk.stop()
    assert sys.getswitchinterval() == before


def test_waits_for_a_device_are_kept_out_of_the_host_work(fake_time: FakeTime) -> None:
    """A read blocked on the drives' feedback (reported with add_wait) is host_wait, not
    host_work; host_busy is both; the log's cycle_work_s is the work so far."""
    clk = RealTimeClock(1e-3, rt=False)
    clk.start()
    clk.rebase()
    seen: list[float] = []
    for k, (work, wait) in enumerate(((1e-4, 0.0), (1e-4, 3e-4), (1e-4, 0.0)), start=1):
        fake_time.t += wait  # blocked in a read: the simulated firmware runs meanwhile
        clk.add_wait(wait)
        fake_time.t += work  # the host's own work
        seen.append(clk.cycle_work_s())
        clk.wait_next(k)
    st = clk.stats()
    clk.stop()
    assert st["host_work_max_us"] == pytest.approx(100.0, abs=1.0)  # the wait excluded
    assert st["host_wait_max_us"] == pytest.approx(300.0, abs=1.0)
    assert st["host_wait_p50_us"] == pytest.approx(0.0, abs=1e-6)
    assert st["host_wait_cycles"] == 1
    assert st["host_busy_max_us"] == pytest.approx(400.0, abs=1.0)  # wall: work + wait
    assert seen == pytest.approx([1e-4] * 3, abs=1e-6)
    # CPU time of the loop thread over the same spans (fake time does not move it)
    assert 0.0 <= st["host_cpu_p50_us"] <= st["host_cpu_max_us"]


def test_host_figures_are_nan_before_any_cycle() -> None:
    clk = RealTimeClock(1e-3, rt=False)
    st = clk.stats()
    for name in ("host_work", "host_wait", "host_busy", "host_cpu"):
        assert all(st[f"{name}_{q}_us"] != st[f"{name}_{q}_us"] for q in ("p50", "p99", "max"))
    assert st["host_wait_cycles"] == 0
