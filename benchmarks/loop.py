"""The 1 kHz loop in real time over virtual CAN, against the bare clock in the same run.

Runs the default Kamal-ol-molk scenario for 10 s with ``--backend can --interface
virtual`` (the simulated drive firmware on python-can's virtual bus, in its own thread
fed by the bus, on the loop's CPU just below the loop's priority:
:func:`hal.backends.sim_firmware_cpu`) on the real-time clock of :mod:`hal.rt` with
SCHED_FIFO and mlockall where permitted. Reported:

* ``host_work_p50_us`` / ``host_work_p99_us`` / ``host_work_max_us``: per cycle, the
  host's own work: wall time from the wake-up to the next wait (read, estimate, law,
  supervisor, write, log) less the time a read was blocked waiting for the drives'
  feedback (the simulated firmware runs while the loop sleeps, and in those waits);
* ``host_wait_*``: those waits (``host_wait_cycles``: how many cycles had one),
  ``host_busy_*``: work + wait (the wall time from the wake-up to the next wait),
  ``host_cpu_*``: the loop thread's CPU time over the same span
  (:meth:`hal.rt.RealTimeClock.stats`);
* ``overruns``: cycles whose work ended after the next deadline, one per occurrence
  as ros2_control's controller manager reports them ("Overrun detected! ... missed
  cycles: N"); ``overrun_fraction`` = overruns / cycles run;
* ``missed_periods``: the periods those overruns skipped (a 5 ms stall of the
  machine is one overrun and 5 missed periods); ``missed_fraction`` of all periods;
* lateness of the wake-up after each deadline, s: p50, p99, p99.9, max.

Baselines from the same run: ``floor_bare_loop``, the same clock with the same
settings doing no work at all for as long (what the machine itself costs: on a VM,
stalls of the virtual CPU; other real-time work on the same CPU; half of it just
before the loop's run and half just after, pooled, each half under ``before`` /
``after``, percentiles the worse half's), with
``overrun_ratio_to_bare_clock`` = the loop's overrun fraction / the bare clock's (an
overrun-free bare clock counts as one overrun, so the ratio stays finite);
``baseline_sched_other``, the CAN run without SCHED_FIFO/mlockall;
``floor_can_io``, the same clock whose cycle does only a cycle's CAN traffic through the
project's :class:`firmware_bridge.links.CanLink` on python-can's virtual bus — read the
three feedback frames, send the three commands — answered by an echo thread placed as
the simulated firmware is (the loop's CPU, one priority below): what python-can and the
machine cost before any estimation, law or log, with ``host_work_p99_over_io_floor``; and
``pure_python_reference_s`` (:mod:`benchmarks._reference`) with the load average, to
compare machines.
"""

from __future__ import annotations

import tempfile
from pathlib import Path
from typing import Any

TOP_LEVEL = False


def _figures(st: dict[str, Any]) -> dict[str, Any]:
    from hal.rt import stat_s

    return {
        "cycles": st.get("cycles"),
        "overruns": st.get("overruns"),
        "overrun_fraction": st.get("overrun_fraction"),
        "missed_periods": st.get("missed_periods"),
        "missed_fraction": st.get("missed_fraction"),
        "late_p50_s": stat_s(st, "late_p50_us"),
        "late_p99_s": stat_s(st, "late_p99_us"),
        "late_p999_s": stat_s(st, "late_p999_us"),
        "late_max_s": stat_s(st, "late_max_us"),
        **{f"{name}_{q}_us": st.get(f"{name}_{q}_us")
           for name in ("host_work", "host_wait", "host_busy", "host_cpu")
           for q in ("p50", "p99", "max")},
        "host_wait_cycles": st.get("host_wait_cycles"),
    }


def _can_run(duration_s: float, rt: bool, tmp: Path) -> dict[str, Any]:
    from paradapt.backends import open_for_scenario
    from paradapt.experiment import build, run_built
    from paradapt.scenario import load_scenario

    scn = load_scenario(duration_s=duration_s, backend="can")
    b = build(scn)
    rig, clock = open_for_scenario(b, scn, {"interface": "virtual", "rt": rt})
    summary = run_built(b, tmp / ("rt" if rt else "other"), rig=rig, clock=clock)
    st = clock.stats() if hasattr(clock, "stats") else {}
    return {"clock": st, "faults": summary["faults"],
            "steady_rms_error_m": summary["steady_rms_error"]}


def bare_loop(duration_s: float, rate_hz: float = 1000.0, rt: bool = True,
              cpu: int | None = None) -> dict[str, Any]:
    """The real-time clock doing nothing for ``duration_s``: the machine's own floor."""
    from hal.rt import RealTimeClock

    clock = RealTimeClock(1.0 / rate_hz, rt=rt, cpu=cpu)
    n = int(round(duration_s * rate_hz))
    clock.start()
    try:
        k = 0
        while k < n:
            k = clock.wait_next(k) + 1
    finally:
        clock.stop()
    return clock.stats()


def can_io_floor(duration_s: float, rate_hz: float = 1000.0, cpu: int | None = None,
                 priority: int = 80) -> dict[str, Any]:
    """The real-time clock whose cycle is only the CAN I/O of one control cycle.

    Per cycle: :meth:`CanLink.poll_feedback` (the three drives' answers to the last
    commands) and :meth:`CanLink.send_batch` of three command frames, the last with the
    SYNC flag, as the host's drive bus sends them. An echo thread on the loop's CPU, one
    SCHED_FIFO priority below it (as :func:`hal.backends.sim_firmware_cpu` places the
    simulated firmware), answers each tick's third command with three feedback frames.
    """
    import os
    import threading

    import can

    from firmware_bridge import codec
    from firmware_bridge.links import CanLink, can_message
    from hal.backends import pin_calling_thread, restore_affinity
    from hal.rt import RealTimeClock

    channel = f"paradapt-io-floor-{os.getpid()}"
    link = CanLink.open(interface="virtual", channel=channel)
    echo_bus = can.Bus(interface="virtual", channel=channel)
    stop = threading.Event()
    replies = [can_message(codec.Frame(codec.ID_FEEDBACK_BASE + node, codec.encode_feedback(
        codec.Feedback(node, 1000 * node, 0, codec.DriveState.ENABLED, False,
                       codec.Fault(0), 0)))) for node in (1, 2, 3)]

    def echo() -> None:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(max(1, priority - 1)))
        except (OSError, AttributeError):
            pass  # without RT rights it runs as SCHED_OTHER on the same CPU
        n = 0
        while not stop.is_set():
            msg = echo_bus.recv(timeout=0.05)
            if msg is None:
                continue
            n += 1
            if n % 3 == 0:
                for r in replies:
                    echo_bus.send(r)

    commands = [codec.Frame(codec.ID_COMMAND_BASE + node, codec.encode_command(
        codec.Command(node, 100, 0, True, node == 3, False, False))) for node in (1, 2, 3)]
    before = pin_calling_thread(cpu)
    thread = threading.Thread(target=echo, name="io-floor-echo", daemon=True)
    thread.start()
    clock = RealTimeClock(1.0 / rate_hz, rt=True, cpu=cpu, priority=priority)
    n = int(round(duration_s * rate_hz))
    received = 0
    clock.start()
    try:
        k = 0
        while k < n:
            k = clock.wait_next(k) + 1
            fb, _ = link.poll_feedback()
            received += len(fb)
            link.send_batch(commands)
    finally:
        clock.stop()
        stop.set()
        thread.join(1.0)
        link.close()
        echo_bus.shutdown()
        restore_affinity(before)
    return {**clock.stats(), "feedback_frames": received}


def pooled(a: dict[str, Any], b: dict[str, Any]) -> dict[str, Any]:
    """Two bare-clock runs as one: cycles, overruns and missed periods summed, their
    fractions recomputed; each percentile the worse of the two (max: the worse run)."""
    out: dict[str, Any] = {}
    for k in ("cycles", "overruns", "missed_periods"):
        out[k] = int(a.get(k) or 0) + int(b.get(k) or 0)
    out["overrun_fraction"] = out["overruns"] / max(1, out["cycles"])
    out["missed_fraction"] = out["missed_periods"] / max(1, out["cycles"] + out["missed_periods"])
    for k, v in a.items():
        if k.endswith("_us") and isinstance(v, float):
            out[k] = max(v, float(b.get(k, v)))
    return out


def overrun_ratio(loop: dict[str, Any], floor: dict[str, Any]) -> float:
    """The loop's overrun fraction over the bare clock's (at least one overrun counted for
    the bare clock, so an overrun-free floor gives a finite ratio)."""
    cycles = max(1, int(floor.get("cycles") or 0))
    base = max(int(floor.get("overruns") or 0), 1) / cycles
    return float(loop.get("overrun_fraction") or 0.0) / base


def run(quick: bool = False) -> dict[str, Any]:
    import os

    from benchmarks._reference import pure_python_reference_s
    from hal.backends import sim_firmware_cpu
    from hal.config import parse_config

    duration = 2.0 if quick else 10.0
    ref = pure_python_reference_s()
    load = os.getloadavg() if hasattr(os, "getloadavg") else None
    cpu = sim_firmware_cpu(parse_config({}))
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        # the bare clock for half the time just before the loop and half just after, so
        # a machine whose stalls come and go (other workloads) loads both alike
        before = bare_loop(duration / 2, cpu=cpu)
        rt = _can_run(duration, True, tmp)
        after = bare_loop(duration / 2, cpu=cpu)
        other = _can_run(duration, False, tmp)
        io_floor = can_io_floor(duration / 2, cpu=cpu)
    c = rt["clock"]
    floor = pooled(before, after)
    return {
        "rate_hz": 1000.0,
        "duration_s": duration,
        "pure_python_reference_s": ref,
        "load_average": [round(v, 2) for v in load] if load else None,
        **_figures(c),
        "overrun_ratio_to_bare_clock": overrun_ratio(c, floor),
        "rt_applied": {k: v for k, v in c.items() if k.startswith("rt_") and k != "rt_warnings"},
        "cpus": c.get("cpus"),
        "faults": rt["faults"],
        "steady_rms_error_m": rt["steady_rms_error_m"],
        "floor_bare_loop": {**_figures(floor),
                            "before": _figures(before), "after": _figures(after)},
        "baseline_sched_other": {**_figures(other["clock"]), "faults": other["faults"]},
        "floor_can_io": {**_figures(io_floor), "feedback_frames": io_floor["feedback_frames"]},
        "host_work_p99_over_io_floor": _ratio(c.get("host_work_p99_us"),
                                              io_floor.get("host_work_p99_us")),
    }


def _ratio(a: object, b: object) -> float | None:
    try:
        return float(a) / float(b)  # type: ignore[arg-type]
    except (TypeError, ValueError, ZeroDivisionError):
        return None
