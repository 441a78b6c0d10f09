"""Where the host's work in a 1 kHz cycle goes, over virtual CAN in real time.

The default scenario for 5 s with ``--backend can --interface virtual`` on the real-time
clock (as ``benchmarks/loop.py``), each step of the cycle timed with ``perf_counter``:
encoder read (drain the bus, decode, home), tracker read (the simulated camera),
estimator, law, supervisor's limit, drives' write (encode, send) and the log row, p50 /
p99 in µs, beside the whole cycle's ``host_work`` / ``host_wait`` / ``host_busy`` /
``host_cpu`` of the clock (:meth:`hal.rt.RealTimeClock.stats`) and a pure-Python
reference time of the same run. The timers themselves add ~1 µs a step; the encoder
read's figure includes its waits for late feedback (``host_wait``).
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
    b.supervisor.limit = _timed(b.supervisor.limit, rec["supervisor_limit"])  # type: ignore[method-assign]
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
    return {"duration_s": duration, "pure_python_reference_s": ref,
            "load_average": [round(v, 2) for v in os.getloadavg()],
            "faults": s["faults"], "steps": steps,
            **{k: v for k, v in st.items() if k.startswith("host_")}}
