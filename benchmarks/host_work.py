"""Where the host's work in a 1 kHz cycle goes, over virtual CAN in real time.

The default scenario for 5 s with ``--backend can --interface virtual`` on the real-time
clock (as ``benchmarks/loop.py``), each step of the cycle timed with ``perf_counter``:
encoder read (drain the bus, decode, home), tracker read (the simulated camera),
estimator, law, supervisor's limit, drives' write (encode, send) and the log row, p50 /
p99 in µs, beside the whole cycle's ``host_work`` / ``host_wait`` / ``host_busy`` /
``host_cpu`` of the clock (:meth:`hal.rt.RealTimeClock.stats`) and a pure-Python
reference time of the same run. The timers themselves add ~1 µs a step; the encoder
read's figure includes its waits for late feedback (``host_wait``).

Baselines from the same run: ``warm`` (:func:`warm_cycle`, the same cycle in lockstep,
no sleeps between cycles) with ``realtime_over_warm`` = host_work p50 / warm cycle p50,
and ``python_in_the_loop`` (:func:`python_in_the_loop`: a fixed Python workload back to
back and once a cycle at 1 kHz), what the machine itself adds.
"""

from __future__ import annotations

import os
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

TOP_LEVEL = False


def _timed(fn: Callable[..., Any], out: list[float]) -> Callable[..., Any]:
    pc = time.perf_counter

    def wrapper(*a: Any, **k: Any) -> Any:
        t0 = pc()
        r = fn(*a, **k)
        out.append(pc() - t0)
        return r

    return wrapper


def warm_cycle(duration_s: float) -> dict[str, float]:
    """The same host cycle *warm*: the default CAN run in lockstep (the simulated
    firmware advanced inside the clock's wait, untimed), each cycle timed from the end of
    one wait to the start of the next — what the host's code costs without the 1 kHz
    loop's sleeps between cycles. Also the encoder read and the drives' write alone, p50
    µs. The log is written inline every 250 rows in lockstep: the p99 shows those blocks."""
    from paradapt.backends import open_hardware_rig
    from paradapt.experiment import build, run_built
    from paradapt.scenario import load_scenario

    b = build(load_scenario(backend="can", duration_s=duration_s))
    rig, clock = open_hardware_rig(b, b.scenario, {"interface": "virtual", "lockstep": True})
    pc = time.perf_counter
    cycles: list[float] = []
    reads: list[float] = []
    writes: list[float] = []
    last = [0.0]
    wait = clock.wait_next

    def wait_next(k: int) -> Any:
        t0 = pc()
        if last[0]:
            cycles.append(t0 - last[0])
        r = wait(k)
        last[0] = pc()
        return r

    clock.wait_next = wait_next  # type: ignore[method-assign]
    rig.encoders.read = _timed(rig.encoders.read, reads)  # type: ignore[method-assign]
    rig.drives.write = _timed(rig.drives.write, writes)  # type: ignore[method-assign]
    with tempfile.TemporaryDirectory() as d:
        run_built(b, Path(d), rig=rig, clock=clock)

    def p50(v: list[float]) -> float:
        return float(np.percentile(np.asarray(v[10:]) * 1e6, 50))

    return {"cycle_p50_us": p50(cycles),
            "cycle_p99_us": float(np.percentile(np.asarray(cycles[10:]) * 1e6, 99)),
            "encoders_read_p50_us": p50(reads), "drives_write_p50_us": p50(writes)}


def python_in_the_loop(n_cycles: int) -> dict[str, float]:
    """A fixed pure-Python workload (2 000 additions) timed back to back and once a
    cycle in a 1 kHz real-time loop on the loop's CPU (SCHED_FIFO where permitted), p50
    µs: how much slower this machine runs the same Python when it sleeps between
    cycles (the VM's idle vCPU, other work between the cycles)."""
    from hal.backends import sim_firmware_cpu
    from hal.config import parse_config
    from hal.rt import RealTimeClock

    def work() -> int:
        acc = 0
        for i in range(2000):
            acc += i
        return acc

    pc = time.perf_counter
    tight = []
    for _ in range(n_cycles):
        t0 = pc()
        work()
        tight.append(pc() - t0)
    clock = RealTimeClock(1e-3, rt=True, cpu=sim_firmware_cpu(parse_config({})))
    looped = []
    clock.start()
    try:
        for k in range(1, n_cycles + 1):
            t0 = pc()
            work()
            looped.append(pc() - t0)
            clock.wait_next(k)
    finally:
        clock.stop()
    a, b = (float(np.percentile(np.asarray(v) * 1e6, 50)) for v in (tight, looped))
    return {"back_to_back_p50_us": a, "in_1khz_loop_p50_us": b, "ratio": b / a}


def run(quick: bool = False) -> dict[str, Any]:
    import hal.loop as loop_mod
    from benchmarks._reference import pure_python_reference_s
    from paradapt.backends import open_hardware_rig
    from paradapt.experiment import build, run_built
    from paradapt.scenario import load_scenario

    duration = 1.0 if quick else 5.0
    ref = pure_python_reference_s()
    b = build(load_scenario(backend="can", duration_s=duration))
    rig, clock = open_hardware_rig(b, b.scenario, {"interface": "virtual"})
    rec: dict[str, list[float]] = {k: [] for k in ("encoders_read", "tracker_read", "estimator",
                                                   "law", "supervisor_limit", "drives_write",
                                                   "log_row")}
    rig.encoders.read = _timed(rig.encoders.read, rec["encoders_read"])  # type: ignore[method-assign]
    rig.tracker.read = _timed(rig.tracker.read, rec["tracker_read"])  # type: ignore[method-assign]
    rig.drives.write = _timed(rig.drives.write, rec["drives_write"])  # type: ignore[method-assign]
    b.law.update = _timed(b.law.update, rec["law"])  # type: ignore[method-assign]
    b.supervisor.clip = _timed(b.supervisor.clip, rec["supervisor_limit"])  # type: ignore[method-assign]
    cls: Any = loop_mod.ControlLoop  # patched for the run, restored after
    orig_init, orig_row = cls.__init__, cls._log_row

    def init(self: Any, *a: Any, **k: Any) -> None:
        orig_init(self, *a, **k)
        self.est.update = _timed(self.est.update, rec["estimator"])

    def row(self: Any, *a: Any) -> None:
        t0 = time.perf_counter()
        orig_row(self, *a)
        rec["log_row"].append(time.perf_counter() - t0)

    cls.__init__ = init
    cls._log_row = row
    try:
        with tempfile.TemporaryDirectory() as d:
            s = run_built(b, Path(d), rig=rig, clock=clock)
    finally:
        cls.__init__ = orig_init
        cls._log_row = orig_row
    st = clock.stats()
    steps = {}
    for k, v in rec.items():
        us = np.asarray(v[10:]) * 1e6
        if len(us):
            steps[k] = {"p50_us": float(np.percentile(us, 50)),
                        "p99_us": float(np.percentile(us, 99))}
    warm = warm_cycle(duration)
    py = python_in_the_loop(500 if quick else 2000)
    work_p50 = st.get("host_work_p50_us")
    return {"duration_s": duration, "pure_python_reference_s": ref,
            "load_average": [round(v, 2) for v in os.getloadavg()],
            "faults": s["faults"], "steps": steps,
            # the same cycle warm (lockstep) and the machine's own slow-down of Python
            # in a 1 kHz loop, both from this run: baselines for host_work
            "warm": warm,
            "realtime_over_warm": (float(work_p50) / warm["cycle_p50_us"]
                                   if isinstance(work_p50, float) else None),
            "python_in_the_loop": py,
            **{k: v for k, v in st.items() if k.startswith("host_")}}
