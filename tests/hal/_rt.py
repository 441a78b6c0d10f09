"""What a real-time test may assert: what holds at any speed of the machine.

A run on the real-time clock shares a loaded machine with everything else; a stall of
the VM (40–150 ms seen on CI) can end it early in a correct safe stop (stale encoder
feedback, a stale camera, a drive watchdog). Such a run did not test what the test is
about, so it is *skipped*, and only when all three hold:

- the fault is one a stall can cause (:data:`STALL_REASONS`, :data:`DRIFT_REASONS`);
- a stall was measured just *before* the fault (:data:`STALL_WINDOW_S`,
  :data:`DRIFT_WINDOW_S`), in the run's own log: a gap between logged cycles or a late
  wake-up; or by the simulated drives themselves: a silence from the host they timed
  (``firmware.rx_gaps`` against the loop's ``t0_monotonic_s``), in which they latched no
  encoder sample, their watchdog may have let go, and their plant then caught up the
  whole silence at once;
- that stall is long enough to explain *that* fault under the limits the run used: the
  limit the fault message states (``limit 3`` cycles of staleness, ``limit 25 ms`` of
  camera age), the drive watchdog for a watchdog trip, :data:`DRIFT_MIN_S` for a drift.

Any other fault, or a stall stop without such a stall, fails the test. A loop too slow to
sleep is not a stall: it is the loop's own problem and fails. Timing figures are measured
in ``benchmarks/`` (``paradapt bench``), never asserted.
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from hal.runlog import read_log

#: reasons a stall of the whole machine can produce (the supervisor's and the drives')
STALL_REASONS = ("stale encoder feedback", "stale camera", "WATCHDOG",
                 "EMCY 0x8250 (RPDO timeout)", "lost: no heartbeat")
#: what a long stall leads to besides: the simulated platform (a free body: the cables
#: are forces, not constraints) drifts under the held tensions for as long, and the
#: controller's saturated answer after it accelerates it further (0.25 kg under up to
#: 80 N: a 16 ms stall was once followed by a 30 mm encoder step in 2 ms), so a correct
#: stop may also be an implausible encoder step, the workspace or the tracking-error limit
DRIFT_REASONS = ("jumped", "workspace exit", "tracking error")
#: the smallest measured stall after which a drift stop is correct, s
DRIFT_MIN_S = 0.010
#: the simulated drives' watchdog on the real-time clock unless the test set another, s
#: (hal.backends.SIM_REALTIME_WATCHDOG_S)
WATCHDOG_S = 0.25


def fault_time_s(fault: str) -> float | None:
    """The time a supervisor fault names (``t=0.123 s: ...``), or None."""
    m = re.match(r"t=([0-9.eE+-]+) s:", fault)
    return float(m.group(1)) if m else None


#: how long before its fault a stall must have ended to explain it, s: a stall stop comes
#: within a few cycles of the stall (the staleness limits are cycles, the watchdog is
#: measured from the last command); a drift stop may build up over a longer time
STALL_WINDOW_S = 0.05
DRIFT_WINDOW_S = 0.5


def stall_before_s(out: Path, t_fault: float | None, period_s: float = 1e-3,
                   window_s: float = math.inf) -> tuple[float, float]:
    """(longest stall, when it ended) measured in the run's log in the ``window_s`` before
    ``t_fault``, s: a gap between logged cycles beyond one period, a late wake-up
    (``late_us``), or a stretch over which the simulated plant's truth did not move."""
    log = read_log(out / "log.csv")
    t = np.asarray(log["t_s"], dtype=float)
    hi = t_fault + period_s if t_fault is not None else np.inf
    lo = t_fault - window_s if t_fault is not None else -np.inf
    worst, at = 0.0, float("nan")
    if len(t) > 1:
        gaps = np.diff(t) - period_s
        ends = t[1:]
        keep = (ends <= hi) & (ends >= lo)
        if keep.any():
            i = int(np.argmax(np.where(keep, gaps, -np.inf)))
            worst, at = float(gaps[i]), float(ends[i])
    if "late_us" in log and len(log["late_us"]):
        late = np.asarray(log["late_us"], dtype=float) * 1e-6
        keep = (t <= hi) & (t >= lo)
        if keep.any():
            i = int(np.nanargmax(np.where(keep, late, -np.inf)))
            if late[i] > worst:
                worst, at = float(late[i]), float(t[i])
    # the simulated drives' thread not run: their plant stands still (its truth, logged to
    # 9 digits, repeats exactly while the host's cycles go on and the reference moves) and
    # then catches up in one step when the thread runs again
    true_cols = [c for c in ("x_true_m", "y_true_m", "z_true_m") if c in log]
    ref_cols = [c for c in ("x_d_m", "y_d_m", "z_d_m") if c in log]
    if true_cols and ref_cols and len(t) > 1:
        truth = np.column_stack([np.asarray(log[c], dtype=float) for c in true_cols])
        ref = np.column_stack([np.asarray(log[c], dtype=float) for c in ref_cols])
        same = np.all(truth[1:] == truth[:-1], axis=1)
        start = None
        for j, frozen in enumerate(same):
            if frozen and start is None:
                start = j
            if (not frozen or j == len(same) - 1) and start is not None:
                end = j if not frozen else j + 1
                length = float(t[end] - t[start]) - period_s
                moved = bool(np.any(ref[end] != ref[start]))
                if moved and lo <= t[end] <= hi and length > worst:
                    worst, at = length, float(t[end])
                start = None
    return worst, at


def firmware_silence_before_s(info: dict[str, Any], t_fault: float | None,
                              period_s: float = 1e-3,
                              window_s: float = math.inf) -> tuple[float, float]:
    """(longest silence, when it ended) of the simulated drives from the host that began
    before ``t_fault`` and ended within ``window_s`` before it, counted up to the fault, s.

    From ``run.json``: the drives' timed silences (``firmware.rx_gaps``, ``[end, ms]`` on
    the monotonic clock) set against the loop's cycle 0 (``loop.t0_monotonic_s``); (0,
    nan) when the run has no such record."""
    fw = info.get("firmware") or {}
    gaps = fw.get("rx_gaps")
    t0 = (info.get("loop") or {}).get("t0_monotonic_s")
    if not isinstance(gaps, list) or not isinstance(t0, int | float):
        return 0.0, float("nan")
    hi = t_fault + period_s if t_fault is not None else math.inf
    lo = t_fault - window_s if t_fault is not None else -math.inf
    worst, at = 0.0, float("nan")
    for end_mono, ms in gaps:
        end = float(end_mono) - float(t0)
        start = end - float(ms) * 1e-3
        if start <= hi and end >= lo:
            part = min(end, hi) - start
            if part > worst:
                worst, at = part, min(end, hi)
    return worst, at


def stall_needed_s(fault: str, period_s: float = 1e-3, watchdog_s: float = WATCHDOG_S) -> float:
    """The shortest stall that explains ``fault`` under the limits the run used, s."""
    if any(r in fault for r in DRIFT_REASONS):
        return DRIFT_MIN_S
    if "stale encoder feedback" in fault:
        m = re.search(r"\(limit (\d+)\)", fault)
        return (int(m.group(1)) if m else 3) * period_s
    if "stale camera" in fault:
        m = re.search(r"\(limit ([0-9.]+) ms\)", fault)
        return float(m.group(1)) * 1e-3 if m else 0.0
    if "lost: no heartbeat" in fault:
        m = re.search(r"\(limit 1\.5 x (\d+) ms\)", fault)
        return 1.5 * float(m.group(1)) * 1e-3 if m else 0.0
    # a watchdog trip or an RPDO timeout: the drive saw no command for its whole timeout
    return watchdog_s


def check_realtime_run(out: Path, expected: str | None = None,
                       watchdog_s: float = WATCHDOG_S) -> dict[str, Any]:
    """Assert the run in ``out`` left a valid record and only correct faults; skip it
    (reason ``machine stall: ...``) when a machine stall measured before its fault
    explains that fault.

    Args:
        out: the run directory (summary.json, run.json, log.csv).
        expected: words of the fault the test provokes (an injection), if any.
        watchdog_s: the drives' watchdog timeout the run used, s.

    Returns:
        The summary.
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
    for fault in s["faults"]:
        if expected is not None and expected in fault:
            continue
        drift = any(r in fault for r in DRIFT_REASONS)
        assert drift or any(r in fault for r in STALL_REASONS), f"wrong fault reason: {fault!r}"
        t_fault = fault_time_s(fault)
        window = DRIFT_WINDOW_S if drift else STALL_WINDOW_S
        stall, at = stall_before_s(out, t_fault, window_s=window)
        need = stall_needed_s(fault, watchdog_s=watchdog_s)
        # the simulated drives' own record: their silences from the host, timed (the
        # host silent, or the drives' thread or process not run — a starved drive latches
        # no encoder sample, and its plant then catches up the whole silence at once
        # under the efforts it held, or falls if its watchdog let go; during the start-up
        # hold the platform's truth may stand still anyway, so only this record shows it)
        # (not a stale camera: the simulated camera is not the drives')
        fw_stall, fw_at = (0.0, float("nan")) if "stale camera" in fault else (
            firmware_silence_before_s(info, t_fault, window_s=window))
        if fw_stall > stall:
            stall, at = fw_stall, fw_at
        assert stall >= need, (f"stall stop {fault!r} without a measured stall of "
                               f"{need * 1e3:.0f} ms before it (longest {stall * 1e3:.2f} ms)")
        pytest.skip(f"machine stall: {stall * 1e3:.1f} ms measured, ending at t={at:.3f} s, "
                    f"before the fault {fault!r} (explains it from {need * 1e3:.0f} ms)")
    return s
