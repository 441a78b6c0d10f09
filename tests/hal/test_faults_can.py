"""Every injected fault over virtual CAN, in lockstep: safe stop within 2 periods (sim time).

The simulated firmware's plant records the tensions the drives actually applied
(:class:`sim_backend.firmware.robot_plant.RecordingPlant`), so the limits are checked at the
cable, not only in what the host sent.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from firmware_bridge.codec import DriveState
from tests.hal._hw import fault_time, run_hw

DT = 1e-3
T_INJ = 0.5

# kind -> (words of the fault reason, detection latency bound in s after the injection)
CASES = {
    "drop-feedback": ("stale encoder feedback", 5 * DT),
    "corrupt-frame": ("stale encoder feedback", 5 * DT),
    "bus-off": ("CAN bus-off", 1 * DT),
    "drive-fault": ("drive 1 is no longer ENABLED: state FAULT", 2 * DT),
    "kill-firmware": ("stale encoder feedback", 5 * DT),
    "encoder-jump": ("encoder 1 jumped", 2 * DT),
    "camera-dropout": ("stale camera", 0.05 + 0.011),
    "nan-measurement": ("non-finite camera measurement", 0.011),
    "estop": ("emergency stop", 1 * DT),
}


@pytest.mark.parametrize("kind", list(CASES))
def test_injected_fault_ends_in_safe_stop(tmp_path: Path, kind: str) -> None:
    words, latency = CASES[kind]
    s, log, rig, _ = run_hw(tmp_path, "can", {"interface": "virtual", "lockstep": True,
                                              "inject": [f"{kind}@{T_INJ}"],
                                              "keep_history": True})
    assert len(s["faults"]) == 1, s["faults"]
    fault = s["faults"][0]
    assert words in fault
    t_fault = fault_time(fault)
    assert T_INJ - 1e-9 <= t_fault <= T_INJ + latency + 1e-9
    # the log is readable: every cycle before the fault, then the safe stop's ramp (at
    # most 2 periods; none on an emergency stop) with the tensions it sent
    n_stop = json.loads((tmp_path / "run.json").read_text())["safe_stop_cycles"]
    assert n_stop == (0 if kind == "estop" else 2)
    assert len(log["t_s"]) == round(t_fault / DT) + n_stop
    assert np.all(np.isfinite(log["u1_n"]))
    ramp = log["t_s"] >= t_fault - 1e-9
    assert ramp.sum() == n_stop
    for i in (1, 2, 3):
        assert np.all((log[f"u{i}_n"][ramp] >= 2.0) & (log[f"u{i}_n"][ramp] <= 80.0))
    plant = rig.info["plant"]
    cfg = rig.info["config"]
    # at the cable: nothing above the maximum, nothing non-zero below the minimum
    assert plant.applied_max_n <= cfg.tension_max_n
    assert plant.applied_min_nonzero_n >= cfg.tension_min_n
    for _, u in plant.history:
        assert all(v == 0.0 or cfg.tension_min_n <= v <= cfg.tension_max_n for v in u)
    states = rig.info["firmware"]["states"]
    if kind == "kill-firmware":
        # a hung firmware ignores the disable; the host still stopped commanding it
        assert rig.drives.state.value == "finalized"
        return
    assert all(st is not DriveState.ENABLED for st in states)
    if kind == "estop":
        assert all(st is DriveState.ESTOP for st in states)
    # every drive at zero tension within 2 control periods of the fault (sim time)
    t_zero = next(t for t, u in plant.history if t >= t_fault - 1e-9 and not any(u))
    bound = 0.0 if kind == "estop" else 2 * DT
    assert t_zero <= t_fault + bound + 1e-9
    assert not any(plant.history[-1][1])


def test_no_injection_runs_clean_and_tracks(tmp_path: Path) -> None:
    s, log, rig, _ = run_hw(tmp_path, "can", {"interface": "virtual", "lockstep": True},
                            duration_s=2.0)
    assert s["faults"] == []
    assert len(log["t_s"]) == 2000
    assert max(s["rms_error"]) < 0.03
    assert all(st is DriveState.DISABLED for st in rig.info["firmware"]["states"])
    assert math.isfinite(rig.info["plant"].applied_max_n)


def test_lockstep_can_is_deterministic(tmp_path: Path) -> None:
    run_hw(tmp_path / "a", "can", {"interface": "virtual", "lockstep": True}, duration_s=0.3)
    run_hw(tmp_path / "b", "can", {"interface": "virtual", "lockstep": True}, duration_s=0.3)
    assert (tmp_path / "a" / "log.csv").read_bytes() == (tmp_path / "b" / "log.csv").read_bytes()


def test_garbage_bytes_is_refused_on_can() -> None:
    from paradapt.backends import open_hardware_rig
    from tests.hal._hw import built

    b = built("can")
    with pytest.raises(ValueError, match="garbage-bytes.*does not apply to the can transport"):
        open_hardware_rig(b, b.scenario, {"interface": "virtual", "inject": ["garbage-bytes@1"]})
