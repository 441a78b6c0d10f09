"""The default 20 s experiment in real time over virtual CAN and over the pty serial
link (issue 3, item 1).

Real time on a shared machine: the tests assert the outcome, never timing: no fault,
and the steady-state RMS within 2x of the lockstep sim. The one allowance: when the
machine itself stalled the loop for 10 ms or more inside (or just before) the
steady-state window, the plant drifted under held tensions for that long (a 71 ms stall
of this VM cost 11 mm there once), which says nothing about this code; the RMS
comparison is then skipped with the stall named, the no-fault assertion still holds.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hal.backends import open_hardware_rig
from hal.runlog import read_log
from paradapt.experiment import build, run_built
from paradapt.scenario import load_scenario

#: steady-state window of the summary (last 5 s) and the settling allowed before it, s
WINDOW_S, SETTLE_S = 5.0, 1.0
STALL_S = 0.010


def _stall_in_window(log_path: Path, duration_s: float) -> float:
    """The longest gap between logged cycles from SETTLE_S before the window on, s."""
    t = read_log(log_path)["t_s"]
    t = t[t >= duration_s - WINDOW_S - SETTLE_S]
    return float(np.diff(t).max()) if len(t) > 1 else 0.0


def _check_tracking(s: dict, sim: dict, log_path: Path) -> None:
    assert s["faults"] == []
    ratio = [a / r for a, r in zip(s["steady_rms_error"], sim["steady_rms_error"], strict=True)]
    if max(ratio) <= 2.0:
        return
    gap = _stall_in_window(log_path, s["duration_s"])
    if gap >= STALL_S:
        pytest.skip(f"the machine stalled the loop {gap * 1e3:.0f} ms in the steady-state "
                    f"window (RMS {ratio[0]:.2f}x / {ratio[1]:.2f}x lockstep, not comparable)")
    raise AssertionError(f"steady RMS {s['steady_rms_error']} is {ratio} x lockstep "
                         f"{sim['steady_rms_error']} with no stall over {gap * 1e3:.1f} ms")


@pytest.mark.slow
def test_default_run_over_virtual_can_in_real_time(tmp_path: Path) -> None:
    sim = run_built(build(load_scenario()), tmp_path / "sim")
    b = build(load_scenario(backend="can"))
    rig, clock = open_hardware_rig(b, b.scenario, {"interface": "virtual"})
    assert clock.realtime and rig.lockstep is None
    s = run_built(b, tmp_path / "can", rig=rig, clock=clock)
    p = rig.info["plant"]
    assert p.applied_max_n <= 80.0 and p.applied_min_nonzero_n >= 0.0
    _check_tracking(s, sim, tmp_path / "can" / "log.csv")


@pytest.mark.slow
def test_default_run_over_the_pty_serial_link_in_real_time(tmp_path: Path) -> None:
    """``paradapt run --backend serial --port sim``: the firmware in its own process
    behind a pseudo-terminal, everything on one CPU (hal/backends/serial.py)."""
    sim = run_built(build(load_scenario()), tmp_path / "sim")
    b = build(load_scenario(backend="serial"))
    rig, clock = open_hardware_rig(b, b.scenario, {"port": "sim"})
    s = run_built(b, tmp_path / "serial", rig=rig, clock=clock)
    assert s["loop"]["cycles"] > 0.95 * b.n_cycles
    assert s["bus"]["errors"] == 0
    _check_tracking(s, sim, tmp_path / "serial" / "log.csv")
