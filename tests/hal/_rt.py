"""What a real-time test may assert: what holds at any speed of the machine.

A run on the real-time clock shares a loaded machine with everything else; a stall of
the VM (40–150 ms seen on CI) can end it early in a correct safe stop (stale encoder
feedback, a stale camera, a drive watchdog). So a real-time test asserts that the run
completed, left a valid summary, run.json and log, and that every fault it reports is
either the one the test expects or such a stall stop *backed by a stall measured in the
same run* (a gap between logged cycles, a late wake-up, an overrun, or the simulated
firmware's longest silence from the host, serial process or CAN thread). A stall reason without a measured
stall, or any other reason, fails. Timing figures are measured in ``benchmarks/``
(``paradapt bench``), never asserted.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from hal.runlog import read_log

#: reasons a stall of the whole machine can produce (the supervisor's and the drives')
STALL_REASONS = ("stale encoder feedback", "stale camera", "WATCHDOG")
#: the smallest measured stall that can explain a stall stop, s (two 1 kHz periods: the
#: default encoder staleness limit is 3 cycles)
STALL_MIN_S = 0.002
#: what a long stall leads to besides: the simulated platform (a free body: the cables
#: are forces, not constraints) drifts under the held tensions for as long, and the
#: controller's saturated answer after it accelerates it further (0.25 kg under up to
#: 80 N: a 16 ms stall was once followed by a 30 mm encoder step in 2 ms), so a correct
#: stop may also be an implausible encoder step, the workspace or the tracking-error limit
DRIFT_REASONS = ("jumped", "workspace exit", "tracking error")
#: the smallest measured stall after which a drift stop is correct, s
DRIFT_MIN_S = 0.010


def measured_stall_s(out: Path, period_s: float = 1e-3) -> float:
    """The longest stall the run itself measured, s: a gap between logged cycles beyond
    one period, the latest wake-up (``late_us``), the longest cycle (``cycle_us``)
    beyond a period, the serial firmware's longest silence beyond a period, or the
    longest run of cycles in which the loop never slept (late + work ≥ 90 % of the
    period: a simulated firmware below the loop's priority on its CPU got no time to
    answer — the machine too slow for real time then, which a stop must catch)."""
    log = read_log(out / "log.csv")
    worst = 0.0
    t = log["t_s"]
    if len(t) > 1:
        worst = max(worst, float(np.diff(t).max()) - period_s)
    for col, less in (("late_us", 0.0), ("cycle_us", period_s)):
        if col in log and len(log[col]):
            worst = max(worst, float(np.nanmax(log[col])) * 1e-6 - less)
    if "late_us" in log and "cycle_us" in log:
        busy = (log["late_us"] + log["cycle_us"]) * 1e-6 >= 0.9 * period_s
        run = longest = 0
        for b in busy:
            run = run + 1 if b else 0
            longest = max(longest, run)
        worst = max(worst, longest * period_s)
    info = json.loads((out / "run.json").read_text())
    loop = info.get("loop", {})
    if int(loop.get("overruns", 0) or 0) > 0:
        worst = max(worst, period_s * (1 + int(loop.get("missed_periods", 0) or 0)))
    late_max = loop.get("late_max_us")
    if isinstance(late_max, int | float) and math.isfinite(late_max):
        worst = max(worst, late_max * 1e-6)
    gap = info.get("firmware", {}).get("rx_gap_max_ms")
    if isinstance(gap, int | float):
        worst = max(worst, gap * 1e-3 - period_s)
    return worst


def check_realtime_run(out: Path, expected: str | None = None) -> tuple[dict[str, Any], list[str]]:
    """Assert the run in ``out`` left a valid record and only correct faults.

    Args:
        out: the run directory (summary.json, run.json, log.csv).
        expected: words of the fault the test provokes (an injection), if any.

    Returns:
        (summary, stall_faults): the summary, and the faults accepted as stall stops
        (empty when the run was not disturbed).
    """
    s = json.loads((out / "summary.json").read_text())
    info = json.loads((out / "run.json").read_text())
    flushes = info.get("log_sync_flushes")
    assert isinstance(flushes, int) and flushes >= 0, (
        f"run.json must count the log blocks the loop wrote itself: {flushes!r}")
    log = read_log(out / "log.csv")
    assert len(log["t_s"]) >= 1, "the log has no rows"
    assert np.all(np.diff(log["t_s"]) > 0), "log times must increase"
    for name, col in log.items():
        if name.startswith("u") and name.endswith(("_n", "_nm")):
            assert np.all(np.isfinite(col)), f"non-finite command in {name}"
    stalls: list[str] = []
    for fault in s["faults"]:
        if expected is not None and expected in fault:
            continue
        drift = any(r in fault for r in DRIFT_REASONS)
        assert drift or any(r in fault for r in STALL_REASONS), f"wrong fault reason: {fault!r}"
        stall = measured_stall_s(out)
        need = DRIFT_MIN_S if drift else STALL_MIN_S
        assert stall >= need, (f"stall stop {fault!r} without a measured stall of "
                               f"{need * 1e3:.0f} ms (longest {stall * 1e3:.2f} ms)")
        stalls.append(fault)
    return s, stalls
