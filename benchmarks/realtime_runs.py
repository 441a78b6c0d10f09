"""The default 20 s experiment in real time over both transports: overruns and the host's
own work per cycle.

``paradapt run --backend can --interface virtual`` (simulated firmware on python-can's
virtual bus, in-process, its own thread) and ``paradapt run --backend serial --port sim``
(simulated firmware in its own process on a socketpair), with the default settings,
against the lockstep sim run of the same scenario and seed: faults, steady-state RMS
and its ratio to lockstep, the clock's figures and, for serial, the firmware process's
longest silence from the host. Both runs are also tests (tests/hal/test_realtime.py,
asserting the outcome, never timing).
"""

from __future__ import annotations

import tempfile
from pathlib import Path
from typing import Any

TOP_LEVEL = False


def run(quick: bool = False) -> dict[str, Any]:
    import os

    from benchmarks._reference import pure_python_reference_s
    from paradapt.backends import open_hardware_rig
    from paradapt.experiment import build, run_built
    from paradapt.scenario import load_scenario

    duration = 5.0 if quick else 20.0
    out: dict[str, Any] = {"duration_s": duration,
                           "pure_python_reference_s": pure_python_reference_s(),
                           "load_average": [round(v, 2) for v in os.getloadavg()]}
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        ref = run_built(build(load_scenario(duration_s=duration)), tmp / "sim")
        out["lockstep_steady_rms_error_m"] = ref["steady_rms_error"]
        for backend, opts in (("can", {"interface": "virtual"}), ("serial", {"port": "sim"})):
            b = build(load_scenario(duration_s=duration, backend=backend))
            rig, clock = open_hardware_rig(b, b.scenario, opts)
            s = run_built(b, tmp / backend, rig=rig, clock=clock)
            out[backend] = {
                "faults": s["faults"],
                "steady_rms_error_m": s["steady_rms_error"],
                "ratio_to_lockstep": [a / r for a, r in zip(s["steady_rms_error"],
                                                            ref["steady_rms_error"], strict=True)],
                "loop": {k: v for k, v in clock.stats().items()
                         if k.startswith(("cycles", "late", "over", "missed", "host_"))}
                if hasattr(clock, "stats") else {},
            }
            fw = rig.info.get("firmware")
            st = fw.get("stats") if isinstance(fw, dict) else None
            if isinstance(st, dict) and "rx_gap_max_ms" in st:
                # the firmware process's own view: its longest silence from the host
                # while the drives were enabled (a transport or scheduling stall)
                out[backend]["firmware_rx_gap_max_ms"] = st["rx_gap_max_ms"]
                out[backend]["firmware_rx_gaps_over_3_periods"] = st["rx_gaps_over_3_periods"]
    return out
