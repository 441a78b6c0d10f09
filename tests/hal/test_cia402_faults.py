"""Every injected fault on the cia402 backend, simulated CiA 402 drives in lockstep.

The safe stop must begin within 2 control periods of the injection (simulated time),
leave the drives in switch on disabled or quick stop active, never apply a tension
outside the limits at the drums (the plant records what the drives applied), and leave
a readable log. Through the CLI, each kind exits 3 with the reason in summary.json.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from hal.cia402_codec import PowerState
from paradapt.cli import EXIT_FAULT, main
from tests.hal._cia402 import run402
from tests.hal._hw import fault_time

DT = 1e-3
T_INJ = 0.5
SAFE = (PowerState.SWITCH_ON_DISABLED, PowerState.QUICK_STOP_ACTIVE)

# kind -> (words of the fault reason, detection latency bound after the injection, s)
CASES = {
    "drop-feedback": ("stale encoder feedback", 5 * DT),
    "corrupt-frame": ("stale encoder feedback", 5 * DT),
    "bus-off": ("CAN bus-off", 1 * DT),
    "drive-fault": ("drive 1 (node 1): EMCY 0x2310 (continuous over-current (motor side))", 1 * DT),
    "kill-firmware": ("stale encoder feedback", 5 * DT),
    "encoder-jump": ("encoder 1 jumped", 2 * DT),
    "camera-dropout": ("stale camera", 0.05 + 0.011),
    "nan-measurement": ("non-finite camera measurement", 0.011),
    "estop": ("emergency stop", 1 * DT),
}


@pytest.mark.parametrize("kind", list(CASES))
def test_injected_fault_ends_in_safe_stop(tmp_path: Path, kind: str) -> None:
    words, latency = CASES[kind]
    s, log, rig = run402(tmp_path, {"interface": "virtual", "lockstep": True,
                                    "inject": [f"{kind}@{T_INJ}"], "keep_history": True})
    assert len(s["faults"]) == 1, s["faults"]
    fault = s["faults"][0]
    assert words in fault, fault
    t_fault = fault_time(fault)
    assert T_INJ - 1e-9 <= t_fault <= T_INJ + latency + 1e-9
    n_stop = json.loads((tmp_path / "run.json").read_text())["safe_stop_cycles"]
    assert n_stop == (0 if kind == "estop" else 2)
    assert len(log["t_s"]) == round(t_fault / DT) + n_stop
    for i in (1, 2, 3):
        u = log[f"u{i}_n"]
        assert np.all(np.isfinite(u)) and np.all((u >= 0.0) & (u <= 80.0))
    plant = rig.info["plant"]
    cfg = rig.info["config"]
    assert plant.applied_max_n <= cfg.tension_max_n
    assert plant.applied_min_nonzero_n >= cfg.tension_min_n
    for _, u in plant.history:
        assert all(v == 0.0 or cfg.tension_min_n - 1e-9 <= v <= cfg.tension_max_n for v in u)
    states = rig.info["firmware"]["states"]
    if kind == "kill-firmware":
        # drives whose communication died ignore the host's stop; their own RPDO timeout
        # (0x1400:05 = the watchdog) takes the torque off once it has run out (lockstep
        # time ends with the run: move the drives' clock on by hand)
        sim = rig.info["firmware"]["closed_sim"]
        wd = cfg.watchdog_timeout_s
        sim.advance(T_INJ + wd + 2 * DT - sim.time_s)
        assert sim.states() == [PowerState.FAULT] * 3, sim.states()
        assert [d.error_code for d in sim.drives] == [0x8250] * 3  # RPDO timeout
        assert not any(plant.history[-1][1])
        return
    if kind == "drive-fault":
        assert states[0] is PowerState.FAULT and all(st in SAFE for st in states[1:]), states
    else:
        assert all(st in SAFE for st in states), states
    # every drive's torque off within 2 control periods of the fault (simulated time)
    t_zero = next(t for t, u in plant.history if t >= t_fault - 1e-9 and not any(u))
    assert t_zero <= t_fault + (0.0 if kind == "estop" else 2 * DT) + 1e-9
    assert not any(plant.history[-1][1])


@pytest.mark.parametrize("kind", list(CASES))
def test_injected_fault_exits_3_with_the_reason(tmp_path: Path, kind: str) -> None:
    status = main(["run", "--backend", "cia402", "--interface", "virtual", "--lockstep",
                   "--duration", "0.8", "--inject", f"{kind}@0.4", "--out", str(tmp_path),
                   "--no-plots", "--quiet"])
    assert status == EXIT_FAULT
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert len(summary["faults"]) == 1 and CASES[kind][0] in summary["faults"][0]
    fw = json.loads((tmp_path / "run.json").read_text())["firmware"]
    assert fw["applied_max_n"] <= 80.0
    if kind not in ("kill-firmware", "drive-fault"):
        assert set(fw["states"]) <= {st.value for st in SAFE}, fw["states"]


def test_heartbeat_loss_is_a_fault_when_nothing_else_notices(tmp_path: Path) -> None:
    """With the encoder staleness limit out of the way, a silent node is caught by its
    missing heartbeat (1.5 x 0x1017 = 150 ms) and missing TPDOs."""
    s, _, rig = run402(tmp_path, {"interface": "virtual", "lockstep": True,
                                  "inject": ["kill-firmware@0.3"]},
                       overrides=["safety.encoder_stale_cycles=1000"])
    assert len(s["faults"]) == 1
    assert "drive 1 (node 1) lost: no heartbeat for" in s["faults"][0]
    assert "limit 1.5 x 100 ms) and no TPDO" in s["faults"][0]
    assert 0.3 < fault_time(s["faults"][0]) <= 0.3 + 0.25


def test_no_injection_runs_clean_and_tracks_like_the_can_backend(tmp_path: Path) -> None:
    s, log, rig = run402(tmp_path, {"interface": "virtual", "lockstep": True}, duration_s=2.0)
    assert s["faults"] == []
    assert len(log["t_s"]) == 2000
    assert max(s["rms_error"]) < 0.03
    assert s["bus"]["errors"] == 0 and s["bus"]["frames_received"] > 2000 * 3
    assert all(st is PowerState.SWITCH_ON_DISABLED for st in rig.info["firmware"]["states"])


def test_lockstep_cia402_is_deterministic_for_a_seed(tmp_path: Path) -> None:
    run402(tmp_path / "a", {"interface": "virtual", "lockstep": True}, duration_s=0.3)
    run402(tmp_path / "b", {"interface": "virtual", "lockstep": True}, duration_s=0.3)
    assert (tmp_path / "a" / "log.csv").read_bytes() == (tmp_path / "b" / "log.csv").read_bytes()


def test_garbage_bytes_is_refused_on_cia402() -> None:
    from tests.hal._cia402 import open402

    with pytest.raises(ValueError, match="garbage-bytes.*does not apply to the cia402 backend"):
        open402({"interface": "virtual", "inject": ["garbage-bytes@0.1"]})
