"""The odrive backend over simulated ODrives (CAN Simple, firmware 0.6 layouts) on virtual CAN.

Closed loop against the sim backend, lockstep determinism, every injected fault kind
(exit 3, reason named, axes idle), the configure refusals (torque constant, limits,
firmware, errors, the state walk), the wire limit of Set_Input_Torque (a property test
decoding the bytes sent), the bus-load refusal, doctor and home.
"""

from __future__ import annotations

import json
import math
import struct
import uuid
from pathlib import Path
from typing import Any

import can
import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hal import odrive_codec as oc
from hal.backends.odrive import OdriveBus
from hal.config import HardwareConfigError, parse_config
from hal.errors import ConfigureError
from hal.odrive_config import parse_odrive
from paradapt.cli import EXIT_FAULT, EXIT_OK, EXIT_USAGE, main
from tests.hal._hw import built, fault_time, run_hw
from tests.hal._rt import check_realtime_run

DT = 1e-3
T_INJ = 0.5
VIRTUAL = {"interface": "virtual", "lockstep": True}


# ------------------------------------------------------------------ codec, golden bytes
def test_ids_and_payload_layouts() -> None:
    assert oc.can_id(3, oc.CMD_SET_INPUT_TORQUE) == 0x06E
    assert oc.split_id(0x069) == (3, oc.CMD_GET_ENCODER_ESTIMATES)
    assert oc.torque_payload(0.5) == bytes.fromhex("0000003f")
    assert oc.heartbeat_payload(0x01000000, 8) == bytes.fromhex("0000000108000000")
    assert oc.decode_heartbeat(bytes.fromhex("2000000001000000")) == oc.Heartbeat(0x20, 1, 0, False)
    assert oc.controller_mode_payload(1, 1) == bytes.fromhex("0100000001000000")
    assert oc.axis_state_payload(8) == bytes.fromhex("08000000")
    assert oc.sdo_payload(oc.SDO_READ, 0x0123) == bytes.fromhex("0023010000000000")
    assert oc.decode_sdo(bytes.fromhex("0023010000002041")) == (0, 0x123, bytes.fromhex("00002041"))
    assert oc.unpack_value("float", bytes.fromhex("00002041")) == 10.0
    assert oc.decode_version(oc.version_payload((0, 6, 10))).fw == (0, 6, 10)
    assert oc.error_text(0x01000020) == "0x01000020 (DRV_FAULT | WATCHDOG_TIMER_EXPIRED)"


def test_bus_load_of_the_message_set() -> None:
    # 3 x 1000 x (95 + 135) + 3 x 10 x 135 (heartbeat) + 3 x 1 x 135 (bus V/I), worst case
    load = oc.message_set_load(1000.0, 3, 1_000_000)
    assert load.worst_case == pytest.approx(694_455 / 1e6)
    assert oc.max_rate_hz(3, 1_000_000, 0.7) == 1008.0
    fast = oc.message_set_load(1000.0, 3, 1_000_000, heartbeat_period_s=0.01, error_period_s=0.01)
    assert fast.worst_case > 0.7


def test_bench_reports_the_bus_load() -> None:
    from benchmarks.odrive import bus_figures

    fig = bus_figures()
    assert fig["axes"] == 3 and fig["rate_hz"] == 1000.0
    assert fig["defaults"]["worst_case"] == pytest.approx(0.6945, abs=1e-4)
    assert fig["defaults"]["fits_70pct"] is True
    assert fig["heartbeat_and_errors_10ms"]["fits_70pct"] is False
    assert fig["heartbeat_and_errors_10ms"]["max_rate_hz_at_70pct"] == 896.0


def test_bus_load_refused_before_anything_opens(tmp_path: Path) -> None:
    b = built("odrive")
    from paradapt.backends import open_hardware_rig

    with pytest.raises(HardwareConfigError,
                       match=r"bus .* worst case; allowed: <= 70 % \(<= 500 Hz .* within it: 500 Hz"):
        open_hardware_rig(b, b.scenario, {**VIRTUAL, "bitrate": 500_000})


# --------------------------------------------------------------- closed loop, determinism
@pytest.mark.slow
def test_default_experiment_matches_the_sim_backend(tmp_path: Path) -> None:
    from paradapt.experiment import build, run_built
    from paradapt.scenario import load_scenario

    sim = run_built(build(load_scenario()), tmp_path / "sim")
    s, _, _, _ = run_hw(tmp_path / "odrive", "odrive", VIRTUAL, duration_s=20.0)
    assert s["faults"] == []
    for a, r in zip(s["steady_rms_error"], sim["steady_rms_error"], strict=True):
        assert a <= 1.5 * r, (s["steady_rms_error"], sim["steady_rms_error"])


@pytest.mark.slow
def test_real_time_run_over_virtual_can(tmp_path: Path) -> None:
    """Real time on a shared machine: what holds at any speed (no timing, no RMS ratio):
    no fault, the tensions applied within the limits, the axes IDLE, the log complete."""
    out = tmp_path / "rt"
    status = main(["run", "--config", str(_generous(tmp_path)), "--duration", "3",
                   "--no-plots", "--quiet", "--out", str(out)])
    # a stop after a machine stall measured just before it skips (tests/hal/_rt.py); any
    # other fault fails
    s = check_realtime_run(out)
    assert status == EXIT_OK, s["faults"]
    run = json.loads((out / "run.json").read_text())
    fw, clock = run["firmware"], run["loop"]
    assert fw["states"] == ["IDLE"] * 3
    assert 0.0 < fw["applied_min_nonzero_n"] and fw["applied_max_n"] <= 80.0
    log = np.loadtxt(out / "log.csv", delimiter=",", skiprows=1)
    # every period ran and was logged, or was missed (a machine stall) and counted
    assert len(log) == s["loop"]["cycles"]
    assert clock["cycles"] + clock["missed_periods"] == 3000, clock


def test_lockstep_is_deterministic_for_a_seed(tmp_path: Path) -> None:
    from paradapt.experiment import LINK_SUMMARY_KEYS, SUMMARY_KEYS

    s1, _, _, _ = run_hw(tmp_path / "a", "odrive", VIRTUAL)
    s2, _, _, _ = run_hw(tmp_path / "b", "odrive", VIRTUAL)
    assert s1["faults"] == [] and s1["loop"]["cycles"] == 1000
    assert list(s1) == list(SUMMARY_KEYS) + list(LINK_SUMMARY_KEYS)  # as every link backend
    assert (tmp_path / "a" / "log.csv").read_bytes() == (tmp_path / "b" / "log.csv").read_bytes()
    s3, _, _, _ = run_hw(tmp_path / "c", "odrive", VIRTUAL, overrides=["seed=1"])
    assert (tmp_path / "a" / "log.csv").read_bytes() != (tmp_path / "c" / "log.csv").read_bytes()
    assert s1["steady_rms_error"] == s2["steady_rms_error"]
    assert s3["faults"] == []


# ----------------------------------------------------------------------- injected faults
CASES = {
    "drop-feedback": ("stale encoder feedback", 5 * DT),
    "corrupt-frame": ("stale encoder feedback", 5 * DT),
    "bus-off": ("CAN bus-off", 1 * DT),
    # at 1 kHz for 3 axes the heartbeat is 100 ms (bus load): the supervisor's tracking
    # check may see the unpowered cable first; the named reason is tested at 500 Hz below
    "drive-fault": ("", 0.1 + DT),
    "kill-firmware": ("stale encoder feedback", 5 * DT),
    "encoder-jump": ("encoder 1 jumped", 2 * DT),
    "camera-dropout": ("stale camera", 0.05 + 0.011),
    "nan-measurement": ("non-finite camera measurement", 0.011),
    "estop": ("emergency stop", 1 * DT),
}


@pytest.mark.parametrize("kind", list(CASES))
def test_injected_fault_exits_3_with_the_axes_idle(tmp_path: Path, kind: str) -> None:
    words, latency = CASES[kind]
    out = tmp_path / "run"
    status = main(["run", "--backend", "odrive", "--interface", "virtual", "--lockstep",
                   "--duration", "1", "--no-plots", "--quiet", "--out", str(out),
                   "--inject", f"{kind}@{T_INJ}"])
    assert status == EXIT_FAULT
    s = json.loads((out / "summary.json").read_text())
    assert len(s["faults"]) == 1, s["faults"]
    assert words in s["faults"][0], s["faults"]
    t_fault = fault_time(s["faults"][0])
    assert T_INJ - 1e-9 <= t_fault <= T_INJ + latency + 1e-9
    log = np.loadtxt(out / "log.csv", delimiter=",", skiprows=1)
    assert np.all((log[:, 9:12] >= 0.0) & (log[:, 9:12] <= 80.0))  # u1..u3
    fw = json.loads((out / "run.json").read_text())["firmware"]
    assert fw["applied_max_n"] <= 80.0
    if kind == "kill-firmware":
        # communication dead: the host's IDLE request is not heard; the ODrive's own
        # watchdog disarms the axes (checked on the rig below)
        assert fw["states"] == ["CLOSED_LOOP_CONTROL"] * 3
    else:
        assert fw["states"] == ["IDLE"] * 3, fw["states"]
    if kind == "estop":
        assert all("ESTOP_REQUESTED" in f for f in fw["faults"]) and len(fw["faults"]) == 3


def test_kill_firmware_the_odrive_watchdog_disarms(tmp_path: Path) -> None:
    s, _, rig, _ = run_hw(tmp_path, "odrive", {**VIRTUAL, "inject": ["kill-firmware@0.5"],
                                               "keep_history": True})
    assert "stale encoder feedback" in s["faults"][0]
    sim = rig.info["firmware"]["closed_sim"]
    wd = rig.info["config"].watchdog_timeout_s
    sim.advance(T_INJ + wd + 2 * DT - sim.time_s)
    assert sim.states() == [oc.AxisState.IDLE] * 3
    assert [a.disarm_reason for a in sim.axes] == [oc.ERR_WATCHDOG_TIMER_EXPIRED] * 3
    assert not any(rig.info["plant"].history[-1][1])


def test_heartbeat_loss_is_named_when_nothing_else_notices(tmp_path: Path) -> None:
    s, _, _, _ = run_hw(tmp_path, "odrive", {**VIRTUAL, "inject": ["kill-firmware@0.3"]},
                        overrides=["safety.encoder_stale_cycles=1000"])
    assert len(s["faults"]) == 1
    assert "drive 1 (odrive node 0) lost: no heartbeat for" in s["faults"][0]
    assert fault_time(s["faults"][0]) <= 0.3 + 0.15 + 0.1 + 1e-9  # last beat + 1.5 periods


def _hw_file(tmp_path: Path, rate_hz: float = 1000.0, odrive: dict | None = None,
             drives: list | None = None, **robot: Any) -> Path:
    data = {"hardware": {"backend": "odrive", "rate_hz": rate_hz,
                         "can": {"interface": "virtual", "channel": f"od-{uuid.uuid4().hex[:8]}",
                                 "bitrate": 1_000_000},
                         "odrive": odrive or {}},
            "robot": {"drives": drives or [{"node_id": i + 1} for i in range(3)], **robot}}
    p = tmp_path / "lab.yaml"
    p.write_text(yaml.safe_dump(data))
    return p


def _generous(tmp_path: Path, **robot: Any) -> Path:
    """A hardware file for real-time runs on a shared machine: the simulated ODrives'
    answers and the watchdog may wait for a CPU (timeouts here are not under test)."""
    return _hw_file(tmp_path, odrive={"sdo_timeout_s": 5.0, "step_timeout_s": 5.0},
                    watchdog_timeout_s=1.0, **robot)


def test_drive_fault_named_with_its_disarm_reason_at_500_hz(tmp_path: Path) -> None:
    """With a 10 ms heartbeat (fits at 500 Hz) the ODrive's own reason ends the run."""
    cfg = _hw_file(tmp_path, 500.0, {"heartbeat_period_s": 0.01, "error_period_s": 0.01})
    s, _, rig, _ = run_hw(tmp_path / "run", "odrive", {"config": str(cfg), "lockstep": True,
                                                        "inject": ["drive-fault@0.5"]},
                          overrides=["rate_hz=500"])
    assert len(s["faults"]) == 1, s["faults"]
    f = s["faults"][0]
    assert "drive 1 (odrive node 0): axis error 0x00000020 (DRV_FAULT)" in f
    assert "disarm reason 0x00000020 (DRV_FAULT)" in f
    assert 0.5 <= fault_time(f) <= 0.5 + 0.01 + 2 / 500 + 1e-9
    assert rig.info["firmware"]["states"] == [oc.AxisState.IDLE] * 3


# ------------------------------------------------------------------- configure refusals
def _refused(tmp_path: Path, sim_drives: dict, cfg: Path | None = None, **opts: Any) -> tuple[str, Any]:
    from paradapt.backends import open_hardware_rig

    b = built("odrive")
    o: dict[str, Any] = {**VIRTUAL, "sim_drives": sim_drives, "keep_history": True, **opts}
    if cfg is not None:
        o["config"] = str(cfg)
        o.pop("interface")
    rig, _ = open_hardware_rig(b, b.scenario, o)
    with pytest.raises(ConfigureError) as info:
        rig.configure()
        rig.activate()
    rig.shutdown()
    return str(info.value), rig


def test_torque_constant_disagreeing_with_the_file_is_refused_naming_both(tmp_path: Path) -> None:
    cfg = _hw_file(tmp_path, drives=[{"node_id": 1, "torque_constant_nm_per_a": 0.35,
                                      "current_limit_a": 6.0}, {"node_id": 2}, {"node_id": 3}])
    text, rig = _refused(tmp_path, {0: {"torque_constant_nm_per_a": 0.3}}, cfg)
    assert "odrive node 0: motor.torque_constant reads 0.3 N·m/A" in text
    assert "torque_constant_nm_per_a is 0.35 N·m/A" in text
    assert rig.info["firmware"]["states"] == [oc.AxisState.IDLE] * 3
    # nothing was ever applied: refused before arming
    assert all(not any(u) for _, u in rig.info["plant"].history)


@pytest.mark.parametrize("override, words", [
    ({"current_soft_max_a": 6.0}, ["motor.current_soft_max reads 6 A", "current_limit_a is 8 A"]),
    ({"current_soft_max_a": 9.0}, ["current_soft_max reads 9 A = 90.0 N at the drum",
                                   "above the 80 N rating; allowed: <= 8 A"]),
    ({"torque_soft_max_nm": 3.0}, ["torque_soft_max reads 3 N·m = 100.0 N at the drum",
                                   "allowed: [2.4, 2.4] N·m"]),
    ({"torque_soft_max_nm": math.inf}, ["torque_soft_max reads inf N·m"]),
    ({"torque_soft_max_nm": 1.2}, ["torque_soft_max reads 1.2 N·m = 40.0 N at the drum, below "
                                   "robot.tension_max_n 80 N"]),
    ({"fw": (0, 5, 6)}, ["firmware 0.5.6, the configuration's endpoint ids are for 0.6"]),
    ({"initial_error": oc.ERR_DRV_FAULT}, ["active errors 0x00000020 (DRV_FAULT)", "--fault-reset"]),
    ({"refuse_closed_loop": True}, ["odrive node 0 did not reach CLOSED_LOOP_CONTROL",
                                    "state IDLE (1)"]),
    ({"present": False}, ["odrive node 0 does not answer: no Get_Version answer"]),
])
def test_axis_refused_with_the_values_named(tmp_path: Path, override: dict, words: list) -> None:
    text, rig = _refused(tmp_path, {0: override})
    for w in words:
        assert w in text, text
    if override.get("present", True):
        assert all(s is oc.AxisState.IDLE for s in rig.info["firmware"]["states"])


def test_fault_reset_clears_a_latched_error_never_silently(tmp_path: Path) -> None:
    s, _, rig, _ = run_hw(tmp_path, "odrive", {**VIRTUAL, "fault_reset": True,
                                               "sim_drives": {1: {"initial_error": oc.ERR_DRV_FAULT}}},
                          duration_s=0.2)
    assert s["faults"] == []
    assert "node 1: errors cleared" in rig.info["bus"].walk_log


def test_real_bus_needs_the_endpoint_ids(tmp_path: Path) -> None:
    from paradapt.rig_odrive import resolve

    with pytest.raises(HardwareConfigError, match="hardware.odrive.endpoints is needed on a real bus"):
        resolve({"interface": "socketcan", "channel": "can0"})
    with pytest.raises(HardwareConfigError, match=r"missing \["):
        parse_odrive({"endpoints": {"axis0.config.motor.torque_constant": 5}}, 3)
    with pytest.raises(HardwareConfigError, match="hardware.rate_hz=400: the ODrive sends"):
        resolve({"interface": "virtual", "config": str(_hw_file(tmp_path, 400.0))})


# ------------------------------------------------- the wire limit: a property over bytes sent
@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(r=st.floats(0.005, 0.2), gear=st.floats(0.5, 50.0), t_max=st.floats(1.0, 80.0),
       setpoints=st.lists(st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                                    st.floats(-1e3, 1e3)), min_size=3, max_size=30))
def test_no_set_input_torque_on_the_wire_exceeds_80_n(r: float, gear: float, t_max: float,
                                                      setpoints: list[float]) -> None:
    cfg = parse_config({"hardware": {"backend": "odrive"}, "robot": {
        "tension_max_n": t_max, "drives": [{"node_id": i + 1, "drum_radius_m": r,
                                            "torque_constant_nm_per_a": 0.3,
                                            "current_limit_a": min(8.0, 80 * r / 0.3)}
                                           for i in range(3)]}})
    ocfg = parse_odrive({"drives": [{"node_id": i, "gear_ratio": gear} for i in range(3)]}, 3)
    channel = f"od-prop-{uuid.uuid4().hex[:8]}"
    listener = can.Bus(interface="virtual", channel=channel)
    bus = OdriveBus(lambda: can.Bus(interface="virtual", channel=channel), cfg, ocfg)
    bus.bus = bus._open_bus()  # noqa: SLF001 - only the cyclic send is under test
    try:
        for k in range(0, len(setpoints), 3):
            chunk = (setpoints[k:k + 3] + [0.0, 0.0])[:3]
            assert bus.send_tick(0.0, chunk) == 3
        seen = 0
        while (msg := listener.recv(0.0)) is not None:
            node, cmd = oc.split_id(msg.arbitration_id)
            assert cmd == oc.CMD_SET_INPUT_TORQUE and len(msg.data) == 4
            (torque,) = struct.unpack("<f", bytes(msg.data))
            tension = torque * gear / r
            assert math.isfinite(tension)
            assert 0.0 <= tension <= min(80.0, t_max) * (1 + 1e-12), (torque, tension)
            seen += 1
        assert seen == 3 * math.ceil(len(setpoints) / 3)
    finally:
        bus.bus.shutdown()
        listener.shutdown()


# ------------------------------------------------------------------------ doctor and home
def test_doctor_probes_each_odrive_axis(tmp_path: Path) -> None:
    from paradapt.doctor import (
        CanConfig,
        DoctorConfig,
        SystemFacts,
        check_odrive_bus_load,
        check_odrive_drives,
    )
    from paradapt.rig_odrive import sim_specs
    from sim_backend.firmware.robot_plant import RecordingPlant
    from sim_backend.odrive_drive import SimOdrives
    from sim_backend.plant import Plant

    path = _hw_file(tmp_path, odrive={"sdo_timeout_s": 5.0},  # a starved simulation answers late
                    drives=[{"node_id": 1}, {"node_id": 2},
                            {"node_id": 3, "torque_constant_nm_per_a": 0.25}])
    from hal.config import load_config

    hw = load_config(path)
    ocfg = parse_odrive(hw.odrive, 3)
    b = built("odrive")
    specs = sim_specs(parse_config({}), ocfg, {})  # ODrives at the defaults: 0.3 N·m/A
    sims = SimOdrives(RecordingPlant(Plant(b.robot, b.true, b.x_home)), hw.can_channel, specs)
    sims.start()
    try:
        cfg = DoctorConfig(backend="odrive", source=str(path))
        lines = check_odrive_drives(cfg, SystemFacts())
    finally:
        sims.close()
    assert [f.status for f in lines] == ["PASS", "PASS", "FAIL"], lines
    assert "node 0: firmware 0.6.10" in lines[0].finding
    assert "torque_constant_nm_per_a is 0.25 N·m/A" in lines[2].finding
    load = check_odrive_bus_load(DoctorConfig(backend="odrive", source=str(path)), SystemFacts())
    assert load[0].status == "PASS" and "69.4% worst case" in load[0].finding
    bad = check_odrive_bus_load(DoctorConfig(backend="odrive", can=CanConfig(bitrate=500_000),
                                             source=str(path)), SystemFacts())
    assert bad[0].status == "FAIL" and "hardware.rate_hz <= 500 (1000 / n Hz)" in bad[0].fix


def test_home_over_odrive(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "home.json"
    assert main(["home", "--config", str(_generous(tmp_path)), "--out", str(out)]) == EXIT_OK
    res = json.loads(out.read_text())
    assert res["motion_m"] < 1e-3 and len(res["drives"]) == 3


def test_cli_refusals_exit_2(tmp_path: Path) -> None:
    assert main(["run", "--backend", "odrive", "--interface", "virtual", "--bitrate", "500000",
                 "--quiet", "--out", str(tmp_path / "x")]) == EXIT_USAGE
    assert not (tmp_path / "x").exists()
