"""The 1 kHz loop in real time over virtual CAN, the bus load, and the loop's timing.

Runs the default Kamal-ol-molk scenario with ``--backend can --interface virtual``
(the simulated drive firmware on python-can's virtual bus, in its own thread) on the
real-time clock of :mod:`hal.rt` with SCHED_FIFO and mlockall where permitted, and
reports the clock's lateness percentiles and overruns (a cycle whose deadline had
passed by a whole period is skipped and counted, as ros2_control does: ``overruns``
counts the skipped periods, ``overrun_events`` the late cycles that caused them), the tracking
result, and the CAN bus load of the configured message set at 1 kHz and 1 Mbit/s.
The same run's figures for plain SCHED_OTHER (``rt=False``) are the baseline.
"""

from __future__ import annotations

import tempfile
from pathlib import Path
from typing import Any

TOP_LEVEL = False


def _run(duration_s: float, rt: bool, tmp: Path) -> dict[str, Any]:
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


def run(quick: bool = False) -> dict[str, Any]:
    from firmware_bridge.busload import message_set_load

    duration = 2.0 if quick else 10.0
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        rt = _run(duration, True, tmp)
        other = _run(duration, False, tmp)
    load = message_set_load(rate_hz=1000.0, n_drives=3, bitrate=1_000_000)
    c = rt["clock"]
    return {
        "duration_s": duration,
        "overrun_fraction": c.get("overrun_fraction"),
        "overruns": c.get("overruns"),
        "overrun_events": c.get("overrun_events"),
        "overrun_event_fraction": c.get("overrun_event_fraction"),
        "late_p50_us": c.get("late_p50_us"),
        "late_p99_us": c.get("late_p99_us"),
        "late_p999_us": c.get("late_p999_us"),
        "late_max_us": c.get("late_max_us"),
        "rt_applied": {k: v for k, v in c.items() if k.startswith("rt_") and k != "rt_warnings"},
        "faults": rt["faults"],
        "steady_rms_error_m": rt["steady_rms_error_m"],
        "baseline_sched_other": {k: other["clock"].get(k) for k in
                                 ("overrun_fraction", "late_p99_us", "late_p999_us", "late_max_us")},
        "bus_load_nominal": load.nominal,
        "bus_load_worst_case": load.worst_case,
        "bus_frames_per_s": load.frames_per_s,
    }
