"""Configure of the cia402 backend against simulated CiA 402 drives (real canopen both sides).

Refusals come before any drive is enabled and name the node and what is wrong; the PDO
mapping the backend wrote is read back by SDO through canopen's own SDO client.
"""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from hal.cia402_codec import PowerState, map_entry
from hal.errors import ConfigureError
from tests.hal._cia402 import open402

#: the robot section every configuration file must have (hal.config.load_config)
ROBOT = {"robot": {"model": "kamal", "drives": [{"node_id": i} for i in (1, 2, 3)]}}

LOCK = {"interface": "virtual", "lockstep": True}


def _configure_refused(opts: dict, match: str) -> None:
    b, rig, _ = open402({**LOCK, **opts})
    with pytest.raises(ConfigureError, match=match):
        rig.configure()
    rig.shutdown()
    sim = rig.info["firmware"]["closed_sim"]
    # nothing was enabled: every drive that exists is still in switch on disabled
    assert all(d.state is PowerState.SWITCH_ON_DISABLED for d in sim.drives)
    assert all(d.applied == 0 for d in sim.drives)


def test_a_node_that_does_not_answer_is_refused_by_name() -> None:
    _configure_refused({"sim_drives": {3: {"absent": True}}},
                       r"cia402 node 3 does not answer: no SDO answer to a read of 0x1000 .*no "
                       r"boot-up after NMT reset communication")


def test_a_device_that_is_not_a_cia402_drive_is_refused() -> None:
    _configure_refused({"sim_drives": {2: {"device_type": 0x000F0191}}},
                       r"cia402 node 2: device type 0x1000 = 0x000F0191 \(profile 401\) is not a "
                       r"CiA 402 drive")


def test_a_drive_refusing_cyclic_synchronous_torque_is_refused_with_the_abort_code() -> None:
    _configure_refused({"sim_drives": {1: {"modes": (1, 3, 4)}}},
                       r"cia402 node 1: setting mode of operation 0x6060 = 10 \(cyclic synchronous "
                       r"torque\) refused: SDO abort 0x06090030")


def test_a_rejected_pdo_mapping_names_the_sdo_abort_code() -> None:
    _configure_refused({"sim_drives": {2: {"unmappable": (0x6064,)}}},
                       r"cia402 node 2 rejected the TPDO1 mapping \(0x6041, 0x6064\): SDO abort "
                       r"0x06040041 \(Object cannot be mapped to the PDO\)")


def _config(tmp_path: Path, drives: list[dict]) -> str:
    p = tmp_path / "lab.yaml"
    p.write_text(yaml.safe_dump({**ROBOT, "hardware": {"backend": "cia402", "cia402": {"drives": drives}}}))
    return str(p)


def test_a_torque_limit_above_80_n_at_the_drum_is_refused(tmp_path: Path) -> None:
    # 0.8 N·m rated, 3 cm drum: 1 ‰ = 0.0267 N; 3100 ‰ = 82.7 N
    cfg = _config(tmp_path, [{"node_id": 1}, {"node_id": 2, "max_torque_permille": 3100},
                             {"node_id": 3}])
    _configure_refused({"config": cfg, "watchdog_s": 0.02},
                       r"cia402 node 2: max torque 0x6072 would be set 3100 ‰ of 0.8 N·m = 82.7 N "
                       r"at the drum .* above the 80 N motor rating; allowed: <= 3000 ‰")


def test_a_drive_that_keeps_a_higher_torque_limit_is_refused_on_read_back() -> None:
    # the drive ignores the write and keeps its factory 0x6072 (3000 ‰ of 1.0 N·m = 100 N)
    _configure_refused({"sim_drives": {3: {"ignore_max_torque": True, "rated_torque_mnm": 1000}}},
                       r"cia402 node 3: max torque 0x6072 reads back 3000 ‰ of 1 N·m = 100.0 N at "
                       r"the drum")


def test_pdo_mapping_and_communication_objects_read_back_by_sdo() -> None:
    b, rig, _ = open402(LOCK)
    rig.configure()
    try:
        bus = rig.info["bus"]
        for node in bus.remote:
            sdo = node.sdo
            assert sdo[0x1600][0].raw == 2
            assert [sdo[0x1600][k].raw for k in (1, 2)] == [map_entry(0x6040, 0, 16),
                                                            map_entry(0x6071, 0, 16)]
            # 3 drives at 1 kHz: 0x6077 does not fit the 70 % budget (74.5 % worst case)
            assert sdo[0x1A00][0].raw == 2
            assert [sdo[0x1A00][k].raw for k in (1, 2)] == [map_entry(0x6041, 0, 32 // 2),
                                                            map_entry(0x6064, 0, 32)]
            assert sdo[0x1400][1].raw == 0x200 + node.id and sdo[0x1800][1].raw == 0x180 + node.id
            assert sdo[0x1400][2].raw == 1 and sdo[0x1800][2].raw == 1  # synchronous
            assert sdo[0x1401][1].raw & 0x80000000 and sdo[0x1801][1].raw & 0x80000000
            assert sdo[0x1400][5].raw == round(1000 * rig.info["config"].watchdog_timeout_s)
            assert sdo[0x1006].raw == 1000  # µs
            assert sdo[0x1005].raw == 0x80
            assert sdo[0x1017].raw == 100  # ms
            assert sdo[0x6061].raw == 10
            assert sdo[0x6072].raw == 3000  # 80 N at the drum
            ident = bus.nodes[node.id - 1].identity
            assert ident["vendor_id"] == 0xBAD and ident["product_code"] == 0x402
    finally:
        rig.shutdown()


def test_torque_actual_is_mapped_where_the_bus_has_room(tmp_path: Path) -> None:
    p = tmp_path / "lab.yaml"
    p.write_text(yaml.safe_dump({**ROBOT, "hardware": {"rate_hz": 500, "backend": "cia402"}}))
    b, rig, _ = open402({**LOCK, "config": str(p)}, overrides=["rate_hz=500"])
    rig.configure()
    try:
        sdo = rig.info["bus"].remote[0].sdo
        assert sdo[0x1A00][0].raw == 3 and sdo[0x1A00][3].raw == map_entry(0x6077, 0, 16)
    finally:
        rig.shutdown()


def test_a_rate_the_pdo_set_cannot_carry_is_refused_before_anything_opens() -> None:
    # worst case 55 + 3 x 95 + 3 x 115 = 685 bit a tick: 137.0 % of 500 kbit/s at 1 kHz,
    # + 3 heartbeats of 65 bit at 10 Hz = 0.39 %; (70 % - 0.39 %) x 500 000 / 685 = 508 Hz
    with pytest.raises(ValueError, match=r"hardware.can.bitrate=500000: SYNC \+ 3 RPDO \+ 3 TPDO "
                       r"\(6 bytes\) at 1000 Hz load the bus 137.4 % worst case; allowed: <= 70 % "
                       r"\(<= 508 Hz at this bitrate\)"):
        open402({**LOCK, "bitrate": 500_000})


def test_unknown_cia402_key_is_named(tmp_path: Path) -> None:
    p = tmp_path / "lab.yaml"
    p.write_text(yaml.safe_dump({**ROBOT, "hardware": {
        "cia402": {"drives": [{"node_id": 1, "gear": 3}] * 3}}}))
    with pytest.raises(ValueError, match=r"hardware.cia402.drives\[0\].gear"):
        open402({**LOCK, "config": str(p)})


def test_a_drive_in_fault_is_not_reset_silently_and_reset_when_asked() -> None:
    for reset in (False, True):
        b, rig, _ = open402({**LOCK, "fault_reset": reset})
        rig.configure()
        sim = rig.info["firmware"]["sim"]
        sim.inject_drive_fault(1, 0x4310)  # node 2 over-temperature before activation
        try:
            if not reset:
                with pytest.raises(ConfigureError, match=r"cia402 node 2 is in fault .* 0x603F = EMCY "
                                   r"0x4310 \(excess temperature \(drive\)\).*fault_reset: true"):
                    rig.activate()
                assert all(d.state is not PowerState.OPERATION_ENABLED for d in sim.drives)
            else:
                rig.activate()
                assert [d.state for d in sim.drives] == [PowerState.OPERATION_ENABLED] * 3
                assert any("fault reset" in w for w in rig.info["bus"].walk_log)
        finally:
            rig.shutdown()


def test_doctor_checks_each_node_and_the_pdo_set(tmp_path: Path) -> None:
    """``paradapt doctor`` for cia402, against simulated drives in real time on a virtual bus
    (node 3 answers with a non-402 device type)."""
    import uuid

    from paradapt import doctor
    from sim_backend.cia402_drive import DriveSpec, SimCia402Drives
    from sim_backend.firmware.spring_plant import SpringCablePlant

    ch = f"doc-{uuid.uuid4().hex[:8]}"
    p = tmp_path / "lab.yaml"
    p.write_text(yaml.safe_dump({**ROBOT, "hardware": {"backend": "cia402",
                                              "can": {"interface": "virtual", "channel": ch}}}))
    specs = [DriveSpec(1), DriveSpec(2), DriveSpec(3, device_type=0x00000191)]
    with SimCia402Drives(SpringCablePlant(), ch, specs) as sim:
        sim.start()
        findings = doctor.run_checks(doctor.load_config(str(p)), doctor.SystemFacts(),
                                     [(n, c) for n, c in doctor.CHECKS
                                      if n in ("cia402-drives", "bus-load")])
        states = sim.states()
    lines = [f.line() for f in findings]
    drives = [f for f in findings if f.check == "cia402-drives"]
    assert [f.status for f in drives] == ["PASS", "PASS", "FAIL"], lines
    assert "node 1: vendor 0x00000BAD product 0x00000402" in drives[0].line()
    assert "mode 10 accepted; PDO mapping set and read back" in drives[0].line()
    assert "node 3: device type 0x1000 = 0x00000191" in drives[2].line()
    load = next(f for f in findings if f.check == "bus-load")
    assert load.status == "PASS" and "68.7% worst case with 6-byte TPDOs" in load.line()
    assert all(st is PowerState.SWITCH_ON_DISABLED for st in states)


def test_the_deploy_template_runs_against_the_simulated_drives(tmp_path: Path) -> None:
    from paradapt.cli import EXIT_OK, main

    template = Path(__file__).resolve().parents[2] / "deploy" / "kamal-lab-cia402.yaml"
    status = main(["run", "--config", str(template), "--interface", "virtual", "--lockstep",
                   "--duration", "0.3", "--out", str(tmp_path), "--no-plots", "--quiet"])
    assert status == EXIT_OK
    import json

    assert json.loads((tmp_path / "summary.json").read_text())["backend"] == "cia402"


def test_home_on_cia402_drives_resets_a_latched_fault(tmp_path: Path,
                                                      monkeypatch: pytest.MonkeyPatch) -> None:
    """``paradapt home`` is where an operator resets a drive's fault (a run refuses it:
    test_a_drive_in_fault_is_not_reset_silently_and_reset_when_asked); lockstep here."""
    import json

    import paradapt.rig_cia402
    from paradapt.cli import EXIT_OK, main

    real = paradapt.rig_cia402.compose_cia402_rig
    seen: dict = {}

    def lockstep(built, **opts):  # noqa: ANN001, ANN003, ANN202
        rig = real(built, **{**opts, "lockstep": True,
                             "sim_drives": {2: {"initial_fault": 0x4310}}})
        seen["rig"] = rig
        return rig

    monkeypatch.setattr(paradapt.rig_cia402, "compose_cia402_rig", lockstep)
    out = tmp_path / "home.json"
    assert main(["home", "--backend", "cia402", "--settle", "0.2", "--out", str(out)]) == EXIT_OK
    res = json.loads(out.read_text())
    assert res["faults"] == [] and len(res["drives"]) == 3 and res["motion_m"] < 1e-3
    walk = seen["rig"].info["bus"].walk_log
    assert any("node 2: fault reset of 0x603F EMCY 0x4310" in w for w in walk), walk


def test_rated_torque_from_the_torque_constant_is_written_to_the_drive(tmp_path: Path) -> None:
    # k_t 0.25 N·m/A x 0x6075 = 2.667 A -> 0x6076 = 667 mN·m; 80 N at 3 cm = 2.4 N·m = 3598 ‰
    cfg = _config(tmp_path, [{"node_id": 1, "torque_constant_nm_per_a": 0.25}, {"node_id": 2},
                             {"node_id": 3}])
    b, rig, _ = open402({**LOCK, "config": cfg, "watchdog_s": 0.02})
    rig.configure()
    try:
        sdo = rig.info["bus"].remote[0].sdo
        assert sdo[0x6076].raw == 667
        assert sdo[0x6072].raw == 3598
        assert rig.info["bus"].scalings[0].rated_torque_nm == pytest.approx(0.667)
    finally:
        rig.shutdown()


def test_a_read_only_object_already_holding_the_value_is_accepted(tmp_path: Path) -> None:
    # a drive whose COB-ID SYNC 0x1005 is fixed at 0x80: fine for SYNC 0x80, refused for 0x090
    b, rig, _ = open402({**LOCK, "sim_drives": {2: {"read_only": (0x1005,)}}})
    rig.configure()
    rig.shutdown()
    p = tmp_path / "lab.yaml"
    p.write_text(yaml.safe_dump({**ROBOT, "hardware": {
        "backend": "cia402", "cia402": {"sync_cob_id": 0x090}}}))
    _configure_refused({"config": str(p), "watchdog_s": 0.02, "sim_drives": {2: {"read_only": (0x1005,)}}},
                       r"cia402 node 2: writing COB-ID SYNC 0x1005 = 0x90: SDO abort 0x06010002 "
                       r"\(Attempt to write a read only object\)")
