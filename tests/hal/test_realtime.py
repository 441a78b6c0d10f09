"""The default 20 s experiment in real time over virtual CAN and over the pty serial
link (issue 3, item 1).

Real time on a shared machine: the tests assert the outcome, never timing: no fault,
and the steady-state RMS within 2x of the lockstep sim. The one allowance: when the
machine itself stalled the loop for 10 ms or more during the run (a gap between logged
cycles, or for serial a silence the firmware process saw), the plant drifted under held
tensions for that long and the adaptation recovers over seconds (a 71 ms stall of this
VM cost 11 mm once; a 79 ms one at t = 12 s still left 6x at the end), which says
nothing about this code: the RMS comparison is then skipped with the stall named, and
the no-fault assertion still holds.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from hal.backends import open_hardware_rig
from hal.runlog import read_log
from paradapt.experiment import build, run_built
from paradapt.scenario import load_scenario

STALL_S = 0.010


def _longest_stall(out: Path) -> float:
    """The longest gap between logged cycles, or silence the serial firmware process
    saw from the host while enabled, s."""
    t = read_log(out / "log.csv")["t_s"]
    gap = float(np.diff(t).max()) if len(t) > 1 else 0.0
    fw = json.loads((out / "run.json").read_text()).get("firmware", {})
    return max(gap, float(fw.get("rx_gap_max_ms", 0.0)) * 1e-3)


def _check_tracking(s: dict, sim: dict, out: Path) -> None:
    assert s["faults"] == []
    ratio = [a / r for a, r in zip(s["steady_rms_error"], sim["steady_rms_error"], strict=True)]
    if max(ratio) <= 2.0:
        return
    gap = _longest_stall(out)
    if gap >= STALL_S:
        pytest.skip(f"the machine stalled the loop {gap * 1e3:.0f} ms during the run "
                    f"(RMS {ratio[0]:.2f}x / {ratio[1]:.2f}x lockstep, not comparable)")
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
    _check_tracking(s, sim, tmp_path / "can")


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
    _check_tracking(s, sim, tmp_path / "serial")
