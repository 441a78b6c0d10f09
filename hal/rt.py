"""The real-time clock of the fixed-rate loop.

Absolute monotonic deadlines (start + k·period, so errors never accumulate); each
wait sleeps until ``spin_s`` before the deadline and then spins on the clock (a
plain ``time.sleep`` wakes up to a kernel tick late: 4 ms at HZ = 250). When a
deadline has already passed by a whole period, the cycle overran: as in
ros2_control's controller manager (one "Overrun detected! ... missed cycles: N" per
occurrence), the overrun is counted once in ``overruns`` and the periods it missed
are skipped (counted in ``missed_periods``), and :meth:`RealTimeClock.wait_next`
returns the index of the cycle to run.

When permitted, :meth:`RealTimeClock.start` switches the calling thread to
SCHED_FIFO (priority 80 by default, within the 95 that deploy/ grants), locks memory
(mlockall), pins the thread to ``cpu`` and disables the cyclic garbage collector
(collected once before the loop, re-enabled by :meth:`stop`). Each setting that is
not permitted falls back with one warning and is reported by :meth:`stats`.
Because the thread sleeps most of every cycle, RT throttling
(``sched_rt_runtime_us``) never stops it.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import gc
import logging
import os
import sys
import time
from collections.abc import Mapping
from typing import Any

import numpy as np

log = logging.getLogger("paradapt.rt")

MCL_CURRENT = 1
MCL_FUTURE = 2


def _libc() -> ctypes.CDLL:
    """The C library (for mlockall/munlockall, which the os module does not wrap)."""
    return ctypes.CDLL(ctypes.util.find_library("c"), use_errno=True)


class RealTimeClock:
    """Fixed-rate clock; same interface as :class:`hal.loop.LockstepClock`.

    Args:
        period_s: control period, s (> 0).
        rt: try SCHED_FIFO, mlockall and affinity (False: plain timing only).
        cpu: CPU to pin the loop thread to, or None to leave the affinity alone.
        spin_s: how long before each deadline to stop sleeping and spin, s.
        priority: SCHED_FIFO priority (1..99).
        max_cycles: size of the per-cycle lateness record (older cycles are dropped).
    """

    realtime = True

    def __init__(self, period_s: float, rt: bool = True, cpu: int | None = None,
                 spin_s: float = 2e-4, priority: int = 80, max_cycles: int = 3_600_000) -> None:
        if not (period_s > 0):
            raise ValueError(f"period_s={period_s!r} must be > 0 s")
        if not (0 <= spin_s < period_s):
            raise ValueError(f"spin_s={spin_s!r} must be in [0, period_s)")
        if not 1 <= priority <= 99:
            raise ValueError(f"priority={priority} out of range [1, 99]")
        self.period_s = period_s
        self.rt = rt
        self.cpu = cpu
        self.spin_s = spin_s
        self.priority = priority
        n_rec = min(max_cycles, 10_000_000)
        # per-cycle records, float32 (four of them in the memory two float64 took: the
        # arrays are locked in RAM by mlockall)
        #: per cycle, how late the wake-up was, s
        self._late = np.zeros(n_rec, dtype=np.float32)
        #: per cycle, the host's own work, s: wake-up to the next wait less the waits
        #: for a device reported with :meth:`add_wait`
        self._work = np.zeros(n_rec, dtype=np.float32)
        #: per cycle, those waits, s (the simulated firmware runs in them)
        self._wait = np.zeros(n_rec, dtype=np.float32)
        #: per cycle, the loop thread's CPU time from the wake-up to the next wait, s
        self._cpu = np.zeros(n_rec, dtype=np.float32)
        #: the interpreter's switch interval during the run, s (see start)
        self.switch_interval_s = 1e-4
        self._switch_before: float | None = None
        self._reset_counters()
        self._t0 = 0.0
        self._gc_was_enabled = True
        self.applied: dict[str, bool] = {"sched_fifo": False, "mlockall": False,
                                         "affinity": False, "gc_disabled": False}
        self.warnings: list[str] = []
        self._stopped = True
        self._affinity_before: set[int] | None = None
        #: the CPUs the loop thread ran on (read at start)
        self.cpus: list[int] = []

    # set-up ------------------------------------------------------------------------
    def _warn(self, text: str) -> None:
        self.warnings.append(text)
        log.warning("real-time setting not applied: %s", text)

    def _apply_rt(self) -> None:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(self.priority))
            self.applied["sched_fifo"] = True
        except (OSError, AttributeError) as exc:
            self._warn(f"SCHED_FIFO priority {self.priority}: {exc}")
        try:
            libc = _libc()
            if libc.mlockall(MCL_CURRENT | MCL_FUTURE) != 0:
                raise OSError(ctypes.get_errno(), os.strerror(ctypes.get_errno()))
            self.applied["mlockall"] = True
        except (OSError, AttributeError) as exc:
            self._warn(f"mlockall: {exc}")
        if self.cpu is not None:
            try:
                before = os.sched_getaffinity(0)
                if before != {self.cpu}:
                    os.sched_setaffinity(0, {self.cpu})
                    self._affinity_before = before
                self.applied["affinity"] = True
            except (OSError, AttributeError) as exc:
                self._warn(f"CPU affinity {self.cpu}: {exc}")

    def start(self) -> None:
        """Apply the real-time settings and start the clock at the current time
        (idempotent: a started clock is left as it is; :meth:`rebase` moves cycle 0)."""
        if not self._stopped:
            return
        if self.rt:
            self._apply_rt()
        try:
            self.cpus = sorted(os.sched_getaffinity(0))
        except (OSError, AttributeError):
            self.cpus = []
        gc.collect()
        self._gc_was_enabled = gc.isenabled()
        gc.disable()
        self.applied["gc_disabled"] = True
        # a helper thread holding the interpreter lock when the loop wakes (the run
        # log's writer, an in-process simulated firmware) gives it up within this
        # interval, well inside the spin before each deadline (default: 5 ms)
        self._switch_before = sys.getswitchinterval()
        sys.setswitchinterval(min(self._switch_before, self.switch_interval_s))
        self._t0 = time.monotonic()
        self._stopped = False
        self._woke = self._t0
        self._cpu_woke = time.thread_time()

    def rebase(self) -> None:
        """Make now the time of cycle 0 and clear the counters, keeping the RT settings.

        The loop calls it after the drives are enabled: :meth:`start` (mlockall, gc)
        runs before activation, and the time activation takes is not an overrun of
        the control loop."""
        self._t0 = time.monotonic()
        self._reset_counters()
        self._woke = self._t0
        self._cpu_woke = time.thread_time()

    def _reset_counters(self) -> None:
        #: overruns (cycles that ended after the next deadline) and the periods they
        #: made the loop skip
        self.overruns = 0
        self.missed_periods = 0
        self.cycles = 0
        #: how late the last wait returned after its deadline, s
        self.last_late_s = 0.0
        self._n = 0
        self._woke = 0.0
        #: thread CPU time at the wake-up, s (time.thread_time)
        self._cpu_woke = 0.0
        #: waits for a device reported in the current cycle, s (see add_wait)
        self._waited = 0.0
        #: until when (monotonic) the loop sleeps in the current wait; 0 while it runs
        self._idle_until = 0.0

    def stop(self) -> None:
        """Re-enable the garbage collector, leave SCHED_FIFO, unlock memory, give back the
        CPU affinity it changed (idempotent).

        ``applied`` keeps saying what took effect during the run, for :meth:`stats`.
        """
        if self._stopped:
            return
        self._stopped = True
        self._idle_until = 0.0
        if self._switch_before is not None:
            sys.setswitchinterval(self._switch_before)
            self._switch_before = None
        if self.applied["gc_disabled"] and self._gc_was_enabled:
            gc.enable()
        if self.applied["sched_fifo"]:
            try:
                os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
            except OSError:
                pass
        if self.applied["mlockall"]:
            _libc().munlockall()
        if self._affinity_before is not None:
            try:
                os.sched_setaffinity(0, self._affinity_before)
            except OSError:
                pass
            self._affinity_before = None

    # the cycle ---------------------------------------------------------------------
    @property
    def running(self) -> bool:
        """Between :meth:`start` and :meth:`stop`."""
        return not self._stopped

    def now(self) -> float:
        """Seconds since :meth:`start` on the monotonic clock."""
        return time.monotonic() - self._t0

    def wait_next(self, k: int) -> int:
        """Wait for the deadline of cycle k; returns the cycle index to run (≥ k).

        If cycle k's deadline passed more than one period ago, that is one overrun
        (``overruns``); the missed cycles are skipped (``missed_periods``) and the next
        future deadline is waited for.
        """
        period = self.period_s
        deadline = self._t0 + k * period
        now = time.monotonic()
        n = self._n
        if n < len(self._work):
            waited = self._waited
            self._work[n] = now - self._woke - waited
            self._wait[n] = waited
            self._cpu[n] = time.thread_time() - self._cpu_woke
        self._waited = 0.0
        if now > deadline + period:
            missed = int((now - deadline) / period) + 1  # run at the next future deadline
            self.missed_periods += missed
            self.overruns += 1
            k += missed
            deadline = self._t0 + k * period
        remaining = deadline - now - self.spin_s
        if remaining > 0:
            self._idle_until = deadline - self.spin_s
            time.sleep(remaining)
            self._idle_until = 0.0
        mono = time.monotonic
        while True:
            now = mono()
            if now >= deadline:
                break
        self._woke = now
        self._cpu_woke = time.thread_time()
        self.last_late_s = now - deadline
        if self._n < len(self._late):
            self._late[self._n] = self.last_late_s
            self._n += 1
        self.cycles += 1
        return k

    def add_wait(self, seconds: float) -> None:
        """Count ``seconds`` of the current cycle as a wait for a device, not host work.

        The link's blocking reads report here (:class:`hal.backends.common.DriveBus`
        ``wait_sink``): a read that waits for the drives' feedback, during which the
        simulated firmware (or the real drives) work, not the host. The cycle's
        ``host_work`` is its wall time from the wake-up to the next wait less these
        waits; ``host_wait`` records them."""
        self._waited += seconds

    def cycle_work_s(self) -> float:
        """The current cycle's host work so far, s (wall time since the wake-up less the
        waits reported by :meth:`add_wait`)."""
        return time.monotonic() - self._woke - self._waited

    def idle_left_s(self) -> float:
        """How much longer the loop sleeps in its current wait, s (≤ 0 while it runs):
        the time a helper thread on its CPU may use without delaying it."""
        return self._idle_until - time.monotonic()

    def stats(self) -> dict[str, object]:
        """Lateness percentiles (µs), the host's time per cycle, overruns (per cycle run)
        and missed periods (per period of the run), and which RT settings took effect.

        Per cycle, p50 / p99 / max in µs:

        * ``host_work``: the host's own work — wall time from the wake-up to the next
          wait (read, estimate, law, supervisor, write, log) less the waits for a
          device reported with :meth:`add_wait`;
        * ``host_wait``: those waits (blocked in a read for the drives' feedback, while
          the simulated firmware or the drives work); ``host_wait_cycles`` counts the
          cycles that had one;
        * ``host_busy``: work + wait, the wall time from the wake-up to the next wait;
        * ``host_cpu``: the loop thread's CPU time over the same span
          (``time.thread_time``): its own computation, without the time it was blocked
          or preempted.
        """
        n = self._n
        late = self._late[:n].astype(np.float64) * 1e6
        pct = (lambda q: float(np.percentile(late, q))) if len(late) else (lambda q: float("nan"))
        work = self._work[:n].astype(np.float64) * 1e6
        wait = self._wait[:n].astype(np.float64) * 1e6
        cpu = self._cpu[:n].astype(np.float64) * 1e6
        return {
            "cycles": self.cycles,
            # cycle 0 on the machine's monotonic clock (time.monotonic): the run log's
            # t_s is measured from it, so a simulated device's own timed record (its
            # silences from the host) can be set against the log
            "t0_monotonic_s": self._t0,
            "spin_us": self.spin_s * 1e6,
            "overruns": self.overruns,
            "overrun_fraction": self.overruns / max(1, self.cycles),
            "missed_periods": self.missed_periods,
            "missed_fraction": self.missed_periods / max(1, self.cycles + self.missed_periods),
            "late_p50_us": pct(50),
            "late_p99_us": pct(99),
            "late_p999_us": pct(99.9),
            "late_max_us": float(late.max()) if len(late) else float("nan"),
            **_pcts("host_work", work),
            **_pcts("host_wait", wait),
            "host_wait_cycles": int(np.count_nonzero(wait)),
            **_pcts("host_busy", work + wait),
            **_pcts("host_cpu", cpu),
            **{f"rt_{k}": v for k, v in self.applied.items()},
            "rt_priority": self.priority if self.applied["sched_fifo"] else None,
            "cpus": list(self.cpus),
            "rt_warnings": list(self.warnings),
        }


def _pcts(name: str, us: np.ndarray) -> dict[str, float]:
    """``{name}_p50_us``, ``_p99_us``, ``_max_us`` of per-cycle figures in µs (NaN if none)."""
    if not len(us):
        nan = float("nan")
        return {f"{name}_p50_us": nan, f"{name}_p99_us": nan, f"{name}_max_us": nan}
    p50, p99 = np.percentile(us, (50, 99))
    return {f"{name}_p50_us": float(p50), f"{name}_p99_us": float(p99),
            f"{name}_max_us": float(us.max())}


def stat_s(stats: Mapping[str, Any], key_us: str) -> float | None:
    """A figure of :meth:`RealTimeClock.stats` given in µs (``late_p99_us``) in s, None
    when the clock has none (a lockstep clock has no stats)."""
    v = stats.get(key_us)
    return None if v is None else float(v) * 1e-6


#: the kernel's CPU mask for unbound work queues (root may write it)
WORKQUEUE_CPUMASK = "/sys/devices/virtual/workqueue/cpumask"


def route_unbound_workqueues(cpu: int | None, path: str = WORKQUEUE_CPUMASK) -> tuple[str | None, str]:
    """Run the kernel's unbound work items on ``cpu`` for a run (opt-in, lab PC only).

    Returns ``(previous mask, note)``: the mask to give back with
    :func:`restore_unbound_workqueues` (None when nothing was changed) and a one-line
    note of what happened (for run.json). Why: bytes a tty receives (a USB-serial
    adapter, a pty) are handed to the reader by a kernel worker of an *unbound* work
    queue, which the scheduler places on an idle CPU; on a machine whose idle CPUs take
    milliseconds to wake (this project's CI VM: haltpoll, ``guest_halt_poll_ns=0``)
    that hand-over stalled 5–7 ms a few times in every 20 s run over a pty, past the
    host's 3-cycle encoder staleness limit. With the loop and these workers on one CPU
    the stalls went. It is a system-wide setting (root only; without root nothing
    changes), so it is only ever done when ``hardware.loop.route_workqueues`` asks for
    it, held for the run and given back on shutdown, also after Ctrl-C or SIGTERM. A
    host killed with SIGKILL cannot give it back: write the mask that ``run.json`` →
    ``kernel_workqueues`` recorded ("was mask …") back into the file, or use
    ``deploy/route-workqueues.sh`` (a boot-time setting) instead.
    """
    if cpu is None:
        return None, "not routed: no CPU affinity on this platform"
    before = read_unbound_workqueue_mask(path)
    if before is None:
        return None, f"not routed: {path} cannot be read"
    want = format(1 << cpu, "x")
    if before == want:
        return None, f"already on CPU {cpu}"
    try:
        with open(path, "w", encoding="ascii") as f:
            f.write(want)
    except OSError as exc:
        return None, f"not routed ({exc.strerror or exc}): pty hand-overs may stall on an idle CPU"
    return before, f"routed to CPU {cpu} for the run (was mask {before})"


def read_unbound_workqueue_mask(path: str = WORKQUEUE_CPUMASK) -> str | None:
    """The kernel's unbound work-queue CPU mask (hex), or None where it cannot be read."""
    try:
        with open(path, encoding="ascii") as f:
            return f.read().strip()
    except OSError:
        return None


def restore_unbound_workqueues(before: str | None, path: str = WORKQUEUE_CPUMASK) -> None:
    """Give back the mask :func:`route_unbound_workqueues` replaced (no-op for None)."""
    if before is None:
        return
    try:
        with open(path, "w", encoding="ascii") as f:
            f.write(before)
    except OSError:
        pass
