"""Every fault kind that applies to serial, over the pty to the firmware process (real time).

These runs are real time on a shared machine: they assert the outcome (reason in
``faults``, readable log, tensions the firmware applied within the limits, drives
disabled at the end), never timing. The encoder staleness limit is raised to 50
cycles and the drive watchdog to 1 s so that the host being descheduled for a few ms
does not fault the run before the injection; the injected faults are sized to trip
any limit (drop-feedback drops 100 ticks).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from tests.hal._hw import fault_time, run_hw
from tests.hal._rt import check_realtime_run

T_INJ = 0.3
OVERRIDES = ["safety.encoder_stale_cycles=50"]

CASES = {
    "drop-feedback": "stale encoder feedback",
    "corrupt-frame": "serial CRC/framing error burst",
    "garbage-bytes": "serial CRC/framing error burst",
    "drive-fault": "drive 1 is no longer ENABLED: state FAULT",
    "kill-firmware": "serial link",
    "encoder-jump": "encoder 1",
    "camera-dropout": "stale camera",
    "nan-measurement": "non-finite camera measurement",
    "estop": "emergency stop",
}


@pytest.mark.parametrize("kind", list(CASES))
def test_injected_fault_ends_in_safe_stop_over_pty(tmp_path: Path, kind: str) -> None:
    s, log, rig, _ = run_hw(tmp_path, "serial", {"port": "sim", "watchdog_s": 1.0,
                                                 "inject": [f"{kind}@{T_INJ}"]},
                            duration_s=0.8, overrides=OVERRIDES)
    assert len(s["faults"]) == 1, s["faults"]
    assert fault_time(s["faults"][0]) > 0.0  # no timing: this is a real-time run
    assert len(log["t_s"]) >= 1 and np.all(np.isfinite(log["u2_n"]))
    cfg = rig.info["config"]
    hi, lo_nonzero, calls = rig.info["truth_shm"].applied()
    assert calls > 0
    assert hi <= cfg.tension_max_n and lo_nonzero >= cfg.tension_min_n
    assert rig.drives.state.value == "finalized"
    # the injected reason; a stall stop before it skips only when a stall measured
    # before it explains it (tests/hal/_rt.py), any other reason fails
    check_realtime_run(tmp_path, expected=CASES[kind], watchdog_s=1.0)
    if kind == "kill-firmware":
        assert "stats" not in rig.info["firmware"]  # the process is gone
        return
    states = rig.info["firmware"]["stats"]["states"]
    assert all(st != "ENABLED" for st in states), states
    if kind == "estop":
        assert states == ["ESTOP"] * 3


def test_bus_off_is_refused_on_serial() -> None:
    from paradapt.backends import open_hardware_rig
    from tests.hal._hw import built

    b = built("serial")
    with pytest.raises(ValueError, match="bus-off.*does not apply to the serial transport"):
        open_hardware_rig(b, b.scenario, {"port": "sim", "inject": ["bus-off@0.1"]})
