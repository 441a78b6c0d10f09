"""What the drives can tell is read back and checked: scales, the mode display, the bound
at the drum, the winch's sense (polarity check), homing without cameras, python-can
options.

The simulated CiA 402 drives are made to disagree with the hardware file through the
scenario's ``sim`` section (never the hardware file); runs are in lockstep.
"""

from __future__ import annotations

import json
import math
import struct
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, assume, example, given, settings
from hypothesis import strategies as st

from hal.cia402_codec import PowerState
from hal.config import HardwareConfigError, parse_config
from hal.errors import ConfigureError
from tests.hal._cia402 import open402

LOCK = {"interface": "virtual", "lockstep": True}


def _lab(tmp_path: Path, drives402: list[dict] | None = None, robot_drives: list[dict] | None = None,
         can: dict | None = None, backend: str = "cia402") -> str:
    hw: dict[str, Any] = {"backend": backend}
    if drives402 is not None:
        hw["cia402"] = {"drives": drives402}
    if can is not None:
        hw["can"] = can
    p = tmp_path / "lab.yaml"
    p.write_text(yaml.safe_dump({"hardware": hw, "robot": {
        "model": "kamal", "drives": robot_drives or [{"node_id": i} for i in (1, 2, 3)]}}))
    return str(p)


def _refused_before_enable(opts: dict, overrides: list[str], match: str) -> None:
    b, rig, _ = open402({**LOCK, **opts}, overrides=overrides)
    with pytest.raises(ConfigureError, match=match):
        rig.configure()
    rig.shutdown()
    sim = rig.info["firmware"]["closed_sim"]
    assert all(d.state is PowerState.SWITCH_ON_DISABLED for d in sim.drives)
    assert all(d.applied == 0 for d in sim.drives)


# ----------------------------------------------------------------- scales read back
def test_a_rated_torque_that_disagrees_with_the_file_is_refused_naming_both(tmp_path: Path) -> None:
    # the case of the report: the file says 0.3 N·m, the drive's 0x6076 is 400 mN·m
    cfg = _lab(tmp_path, [{"node_id": 1}, {"node_id": 2, "rated_torque_nm": 0.3}, {"node_id": 3}])
    _refused_before_enable({"config": cfg, "watchdog_s": 0.02},
                           ["sim.cia402_drives={2: {rated_torque_nm: 0.4}}"],
                           r"cia402 node 2 \(drive 2\): rated torque 0x6076 reads 0.4 N·m, "
                           r"hardware.cia402.drives\[1\].rated_torque_nm says 0.3 N·m \(\+33.3 %\); "
                           r"allowed: within 1 %")


def test_a_gear_ratio_that_disagrees_with_the_file_is_refused(tmp_path: Path) -> None:
    # a 10:1 winch in the file, a drive reporting 1:1 (0x6091)
    cfg = _lab(tmp_path, [{"node_id": 1, "gear_ratio": 10.0}, {"node_id": 2}, {"node_id": 3}])
    _refused_before_enable({"config": cfg, "watchdog_s": 0.02},
                           ["sim.cia402_drives={1: {gear_ratio: 1.0}}"],
                           r"cia402 node 1 \(drive 1\): gear ratio 0x6091 reads 1 motor turns per "
                           r"drum turn, hardware.cia402.drives\[0\].gear_ratio says 10 motor turns "
                           r"per drum turn \(-90.0 %\)")


def test_an_encoder_resolution_that_disagrees_with_the_file_is_refused(tmp_path: Path) -> None:
    cfg = _lab(tmp_path, [{"node_id": 1}, {"node_id": 2}, {"node_id": 3, "increments_per_rev": 4096}])
    _refused_before_enable({"config": cfg, "watchdog_s": 0.02},
                           ["sim.cia402_drives={3: {increments_per_rev: 120000}}"],
                           r"cia402 node 3 \(drive 3\): position encoder resolution 0x608F reads "
                           r"120000 increments per motor turn, hardware.cia402.drives\[2\]."
                           r"increments_per_rev says 4096")


def test_a_difference_within_the_tolerance_runs_on_the_drives_own_value(tmp_path: Path) -> None:
    # 0.5 % apart: accepted, and the host scales by what the drive holds (0x6076)
    cfg = _lab(tmp_path, [{"node_id": 1, "rated_torque_nm": 0.796}, {"node_id": 2}, {"node_id": 3}])
    b, rig, _ = open402({**LOCK, "config": cfg, "watchdog_s": 0.02},
                        overrides=["sim.cia402_drives={1: {rated_torque_nm: 0.8}}"])
    rig.configure()
    try:
        assert rig.info["bus"].scalings[0].rated_torque_nm == pytest.approx(0.8)
    finally:
        rig.shutdown()


@pytest.mark.parametrize(("drive", "match"), [
    ({"gear_ratio": 0.01}, r"gear ratio 0x6091 = 0.01 motor turns per drum turn is implausible; "
                           r"allowed: \[0.1, 1000\]"),
    ({"increments_per_rev": 4}, r"position encoder resolution 0x608F = 4 increments per motor "
                                r"turn is implausible; allowed: \[16, "),
])
def test_implausible_scales_are_refused(tmp_path: Path, drive: dict, match: str) -> None:
    key, value = next(iter(drive.items()))
    cfg = _lab(tmp_path, [{"node_id": 1, **drive}, {"node_id": 2}, {"node_id": 3}])
    _refused_before_enable({"config": cfg, "watchdog_s": 0.02},
                           [f"sim.cia402_drives={{1: {{{key}: {value}}}}}"], match)


def test_a_torque_limit_asked_above_twice_the_rating_is_refused_as_implausible(tmp_path: Path) -> None:
    # 0.8 N·m, 3 cm: 7000 ‰ = 186.7 N at the drum
    cfg = _lab(tmp_path, [{"node_id": 1, "max_torque_permille": 7000}, {"node_id": 2}, {"node_id": 3}])
    _refused_before_enable({"config": cfg, "watchdog_s": 0.02}, [],
                           r"cia402 node 1 \(drive 1\): hardware.cia402.drives\[0\]."
                           r"max_torque_permille=7000 ‰ is 186.7 N at the drum .* more than twice "
                           r"the 80 N rating")


def test_the_mode_display_is_polled_until_it_shows_the_mode(tmp_path: Path) -> None:
    # a drive that shows mode 10 30 ms after the write: accepted (the display is polled)
    b, rig, _ = open402(LOCK, overrides=["sim.cia402_drives={2: {mode_delay_s: 0.03}}"])
    rig.configure()
    rig.shutdown()
    # ... and refused, naming 0x6061, when it takes longer than mode_timeout_s
    p = tmp_path / "lab.yaml"
    p.write_text(yaml.safe_dump({"hardware": {"backend": "cia402", "cia402": {"mode_timeout_s": 0.02}},
                                 "robot": {"model": "kamal", "drives": [{"node_id": i} for i in (1, 2, 3)]}}))
    _refused_before_enable({"config": str(p), "watchdog_s": 0.02},
                           ["sim.cia402_drives={2: {mode_delay_s: 0.5}}"],
                           r"cia402 node 2: mode of operation display 0x6061 = 0 0.02 s after "
                           r"writing 0x6060 = 10")


def test_run_and_home_refuse_disagreeing_drives_before_enabling(tmp_path: Path,
                                                                monkeypatch: pytest.MonkeyPatch,
                                                                capsys: pytest.CaptureFixture) -> None:
    import paradapt.rig_cia402
    from paradapt.cli import EXIT_USAGE, main

    cfg = _lab(tmp_path, [{"node_id": 1}, {"node_id": 2, "rated_torque_nm": 0.3}, {"node_id": 3}])
    wrong = "sim.cia402_drives={2: {rated_torque_nm: 0.4}}"
    want = ("cia402 node 2 (drive 2): rated torque 0x6076 reads 0.4 N·m, hardware.cia402."
            "drives[1].rated_torque_nm says 0.3 N·m")
    status = main(["run", "--config", cfg, "--interface", "virtual", "--lockstep", "--duration",
                   "0.2", "--set", wrong, "--out", str(tmp_path / "run"), "--no-plots", "--quiet"])
    assert status == EXIT_USAGE
    assert want in capsys.readouterr().err
    real = paradapt.rig_cia402.compose_cia402_rig
    seen: dict = {}

    def lockstep(built, **opts):  # noqa: ANN001, ANN003, ANN202
        seen["rig"] = rig = real(built, **{**opts, "lockstep": True})
        return rig

    monkeypatch.setattr(paradapt.rig_cia402, "compose_cia402_rig", lockstep)
    scn = tmp_path / "scn.yaml"
    from paradapt.scenario import default_file

    data = yaml.safe_load(default_file("kamal").read_text())
    data["sim"] = {"cia402_drives": {2: {"rated_torque_nm": 0.4}}}
    scn.write_text(yaml.safe_dump(data))
    status = main(["home", "--backend", "cia402", "--config", cfg, "--interface", "virtual",
                   "--scenario", str(scn), "--settle", "0.1"])
    assert status == EXIT_USAGE
    assert want in capsys.readouterr().err
    sim = seen["rig"].info["firmware"]["closed_sim"]
    assert all(d.state is PowerState.SWITCH_ON_DISABLED and d.applied == 0 for d in sim.drives)


# --------------------------------------------------------- the bound at the drum
@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(rated=st.sampled_from([0.05, 0.2, 0.3, 0.4, 0.8, 1.5, 4.0]),
       gear=st.sampled_from([1.0, 2.5, 5.0, 10.0, 33.0]),
       radius=st.sampled_from([0.01, 0.02, 0.03, 0.05, 0.1]),
       file_off=st.floats(-0.009, 0.009),
       asked=st.lists(st.one_of(st.floats(-50.0, 400.0), st.just(math.nan), st.just(math.inf)),
                      min_size=3, max_size=3))
# the file 0.9 % below the drive: a host that trusted the file would send 80.7 N
@example(rated=0.8, gear=1.0, radius=0.03, file_off=-0.009, asked=[150.0, math.nan, 80.0])
@example(rated=0.4, gear=10.0, radius=0.05, file_off=-0.009, asked=[400.0, 79.99, -5.0])
def test_no_rpdo_commands_more_than_80_n_at_the_drum(tmp_path_factory: pytest.TempPathFactory,
                                                     rated: float, gear: float, radius: float,
                                                     file_off: float, asked: list[float]) -> None:
    """Whatever the scales (the file within the tolerance of the drive), every RPDO the
    host sends, decoded with the drive's own read-back scaling, is <= 80 N at the drum."""
    tmp = tmp_path_factory.mktemp("bound")
    # 80 N within 0x6071's int16 range and above one per-mille for this motor
    assume(rated * gear / (1000 * radius) * 0x7FFF >= 80.0 and rated * gear / radius / 1000 <= 80.0)
    cfg = _lab(tmp, [{"node_id": i, "rated_torque_nm": round(rated * (1 + file_off), 6),
                      "gear_ratio": gear} for i in (1, 2, 3)],
               robot_drives=[{"node_id": i, "drum_radius_m": radius} for i in (1, 2, 3)])
    sim_keys = ", ".join(f"{i}: {{rated_torque_nm: {rated}, gear_ratio: {gear}}}" for i in (1, 2, 3))
    b, rig, _ = open402({**LOCK, "config": cfg, "watchdog_s": 0.02},
                        overrides=[f"sim.cia402_drives={{{sim_keys}}}"])
    bus = rig.info["bus"]
    sent: list[bytes] = []
    try:
        rig.configure()
        rig.activate()
        raw = bus.bus
        orig = raw.send

        def spy(msg, timeout=None):  # noqa: ANN001, ANN202
            if 0x201 <= msg.arbitration_id <= 0x203:
                sent.append((msg.arbitration_id, bytes(msg.data)))
            return orig(msg, timeout)

        raw.send = spy
        for k in range(3):
            rig.drives.write(0.001 * (k + 1), np.asarray(asked, dtype=float))
            rig.lockstep.advance(0.001)
        sim = rig.info["firmware"]["sim"]
        for node, data in sent:
            d = sim.drives[node - 0x201]
            held = d.node.data_store
            mnm = struct.unpack("<I", held[0x6076][0])[0]
            g = struct.unpack("<I", held[0x6091][1])[0] / struct.unpack("<I", held[0x6091][2])[0]
            _cw, permille = struct.unpack("<Hh", data)
            per_n = mnm / 1000.0 * g / (1000.0 * d.spec.drum_radius_m)
            assert abs(permille) * per_n <= 80.0 + 1e-9, (node, permille, per_n)
            assert min(abs(permille), d.max_torque) * per_n <= 80.0 + 1e-9
        assert len(sent) == 9
    finally:
        rig.shutdown()


# ------------------------------------------------------------------- polarity
def _lockstep_home(monkeypatch: pytest.MonkeyPatch, backend: str) -> None:
    import paradapt.backends
    import paradapt.rig_cia402

    if backend == "cia402":
        real = paradapt.rig_cia402.compose_cia402_rig
        monkeypatch.setattr(paradapt.rig_cia402, "compose_cia402_rig",
                            lambda built, **o: real(built, **{**o, "lockstep": True}))
    else:
        real_can = paradapt.backends.COMPOSERS["can"]
        monkeypatch.setitem(paradapt.backends.COMPOSERS, "can",
                            lambda built, **o: real_can(built, **{**o, "lockstep": True}))


def _scenario_file(tmp_path: Path, sim: dict | None) -> str:
    """The Kamal-ol-molk's scenario with the check on (simulated drives: ``auto`` is off)."""
    from paradapt.scenario import default_file

    data = yaml.safe_load(default_file("kamal").read_text())
    data.setdefault("startup", {})["polarity_check"] = True
    if sim is not None:
        data["sim"] = sim
    p = tmp_path / "scn.yaml"
    p.write_text(yaml.safe_dump(data))
    return str(p)


@pytest.mark.parametrize("backend", ["sim", "can", "cia402"])
def test_run_refuses_a_reversed_drive_before_the_trajectory(tmp_path: Path, backend: str) -> None:
    from paradapt.cli import EXIT_FAULT, EXIT_OK, main

    extra = [] if backend == "sim" else ["--interface", "virtual", "--lockstep"]
    common = ["run", "--backend", backend, *extra, "--duration", "0.3", "--no-plots", "--quiet",
              "--set", "startup.polarity_check=true"]
    assert main([*common, "--out", str(tmp_path / "ok")]) == EXIT_OK
    ok = json.loads((tmp_path / "ok" / "run.json").read_text())["polarity_check"]
    assert ok["fault"] == "" and [s["ok"] for s in ok["steps"]] == [True, True, True]
    for s in ok["steps"]:  # measured within 25 % of the nominal model's prediction
        assert s["measured"] == pytest.approx(s["predicted"], rel=0.25)
    assert main([*common, "--set", "sim.reversed_drives=[2]", "--out", str(tmp_path / "rev")]) == EXIT_FAULT
    summary = json.loads((tmp_path / "rev" / "summary.json").read_text())
    assert len(summary["faults"]) == 1
    # the platform let go at once, the way drive 2 reversed makes it (the model's pattern)
    assert summary["faults"][0].startswith("t=0.000 s: polarity check: drive 2: the platform is "
                                           "not held by the statics efforts")
    assert "as the model predicts when drive 2's effort acts reversed" in summary["faults"][0]
    rows = (tmp_path / "rev" / "log.csv").read_text().splitlines()
    # no cycle of the trajectory ran (the header, at most the safe stop's rows)
    assert json.loads((tmp_path / "rev" / "run.json").read_text())["cycles"] == 0, rows[:3]


@pytest.mark.parametrize("backend", ["can", "cia402"])
def test_home_refuses_a_reversed_drive(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                       backend: str) -> None:
    from paradapt.cli import EXIT_FAULT, EXIT_OK, main

    _lockstep_home(monkeypatch, backend)
    out = tmp_path / "home.json"
    assert main(["home", "--backend", backend, "--settle", "0.1", "--out", str(out),
                 "--scenario", _scenario_file(tmp_path, None)]) == EXIT_OK
    assert [s["ok"] for s in json.loads(out.read_text())["polarity_check"]["steps"]] == [True] * 3
    status = main(["home", "--backend", backend, "--settle", "0.1", "--out", str(out),
                   "--scenario", _scenario_file(tmp_path, {"reversed_drives": [2]})])
    assert status == EXIT_FAULT
    res = json.loads(out.read_text())
    assert "polarity check: drive 2:" in res["faults"][0] and "drives" not in res


def test_direction_minus_one_on_an_own_protocol_drive_is_caught(tmp_path: Path) -> None:
    """A hardware file that says drive 3 is reversed when it is not: its counts are read
    the other way, and the step moves it the wrong way."""
    from paradapt.cli import EXIT_FAULT, main

    cfg = _lab(tmp_path, backend="can", robot_drives=[{"node_id": 1}, {"node_id": 2},
                                                      {"node_id": 3, "direction": -1}])
    status = main(["run", "--config", cfg, "--interface", "virtual", "--lockstep", "--duration",
                   "0.2", "--set", "startup.polarity_check=true", "--out", str(tmp_path / "r"),
                   "--no-plots", "--quiet"])
    assert status == EXIT_FAULT
    fault = json.loads((tmp_path / "r" / "summary.json").read_text())["faults"][0]
    assert "polarity check: drive 3:" in fault and "the wrong sign" in fault


def test_direction_minus_one_makes_a_reversed_cia402_drive_run(tmp_path: Path) -> None:
    """A winch mounted the other way, declared so: 0x607E reverses the position in the
    drive, the host negates the torque, and the polarity check passes."""
    from paradapt.cli import EXIT_OK, main

    cfg = _lab(tmp_path, robot_drives=[{"node_id": 1}, {"node_id": 2, "direction": -1},
                                       {"node_id": 3}])
    status = main(["run", "--config", cfg, "--interface", "virtual", "--lockstep", "--duration",
                   "0.3", "--set", "sim.reversed_drives=[2]", "--set", "startup.polarity_check=true",
                   "--out", str(tmp_path / "r"), "--no-plots", "--quiet"])
    assert status == EXIT_OK
    pc = json.loads((tmp_path / "r" / "run.json").read_text())["polarity_check"]
    assert pc["fault"] == "" and all(s["ok"] for s in pc["steps"])


def test_the_check_is_on_by_default_for_real_drives_only(tmp_path: Path) -> None:
    from paradapt import polarity
    from paradapt.backends import open_for_scenario
    from paradapt.experiment import build
    from paradapt.scenario import load_scenario

    for backend in ("can", "cia402"):
        cfg = _lab(tmp_path, backend=backend, can={"interface": "socketcan", "channel": "absent0"})
        b = build(load_scenario(backend=backend, duration_s=0.2))
        real, _ = open_for_scenario(b, b.scenario, {"config": cfg, "cameras": False})
        sim, _ = open_for_scenario(b, b.scenario, {"interface": "virtual", "lockstep": True})
        assert polarity.enabled("auto", real) and not polarity.enabled("auto", sim)
        assert polarity.enabled(True, sim) and not polarity.enabled(False, real)
        real.shutdown()
        sim.shutdown()


def test_sim_keys_are_checked() -> None:
    from paradapt.scenario import ScenarioError, load_scenario

    with pytest.raises(ScenarioError, match=r"sim.reversed_drives=\[0\]: allowed: a list of drive "
                                            r"numbers \(1 = the first drive\)"):
        load_scenario(overrides=["sim.reversed_drives=[0]"])
    with pytest.raises(ScenarioError, match=r"unknown scenario key 'sim.cia402_drives.1.torque'"):
        load_scenario(overrides=["sim.cia402_drives={1: {torque: 1}}"])
    with pytest.raises(ScenarioError, match=r"startup.polarity_check='maybe' not allowed"):
        load_scenario(overrides=["startup.polarity_check=maybe"])


def test_direction_is_plus_or_minus_one() -> None:
    with pytest.raises(HardwareConfigError, match=r"robot.drives\[1\].direction=2 .* allowed: 1 or -1"):
        parse_config({"robot": {"drives": [{"node_id": 1}, {"node_id": 2, "direction": 2},
                                           {"node_id": 3}]}})


# --------------------------------------------------------- home without cameras
@pytest.mark.parametrize("backend", ["can", "cia402"])
def test_home_needs_no_cameras(tmp_path: Path, backend: str, capsys: pytest.CaptureFixture) -> None:
    """On a real interface ``run`` needs the stereo calibration; ``home`` does not (it
    goes on to open the bus, which is absent here: exit 2, "cannot open")."""
    from paradapt.backends import open_for_scenario
    from paradapt.cli import EXIT_USAGE, main
    from paradapt.experiment import build
    from paradapt.scenario import load_scenario

    cfg = _lab(tmp_path, backend=backend, can={"interface": "socketcan", "channel": "paradapt-absent0"})
    b = build(load_scenario(backend=backend, duration_s=0.2))
    with pytest.raises(HardwareConfigError, match="needs hardware.calibration"):
        open_for_scenario(b, b.scenario, {"config": cfg})
    rig, _clock = open_for_scenario(b, b.scenario, {"config": cfg, "cameras": False})
    assert type(rig.tracker).__name__ == "NoTracker"
    rig.shutdown()
    assert main(["home", "--backend", backend, "--config", cfg, "--settle", "0.1"]) == EXIT_USAGE
    err = capsys.readouterr().err
    assert "cannot open" in err and "calibration" not in err


# -------------------------------------------------------- hardware.can.options
def test_can_options_are_validated() -> None:
    base = {"robot": {"drives": [{"node_id": i} for i in (1, 2, 3)]}}
    ok = parse_config({**base, "hardware": {"can": {"options": {"port": 43113, "fd": False,
                                                                "receive_own_messages": None}}}})
    assert ok.can_options == {"port": 43113, "fd": False, "receive_own_messages": None}
    for opts, match in (([1], r"hardware.can.options=\[1\] .* allowed: a mapping"),
                        ({"port": [1, 2]}, r"hardware.can.options.port=\[1, 2\] .* a scalar"),
                        ({"channel": "x"}, r"hardware.can.options.channel='x' .* its own key "
                                           r"\(hardware.can.channel\)"),
                        ({1: 2}, r"hardware.can.options\[1\]=2 .* \(a string\)")):
        with pytest.raises(HardwareConfigError, match=match):
            parse_config({**base, "hardware": {"can": {"options": opts}}})


@pytest.mark.parametrize("backend", ["can", "cia402"])
def test_can_options_reach_the_python_can_bus(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                              backend: str) -> None:
    import can

    from paradapt.backends import open_for_scenario
    from paradapt.experiment import build
    from paradapt.scenario import load_scenario

    got: dict = {}

    def fake_bus(**kw):  # noqa: ANN003, ANN202
        got.update(kw)
        raise can.CanError("no such device (test)")

    monkeypatch.setattr(can, "Bus", fake_bus)
    cfg = _lab(tmp_path, backend=backend, can={"interface": "udp_multicast", "channel": "239.0.0.1",
                                               "options": {"port": 43113, "hop_limit": 1}})
    b = build(load_scenario(backend=backend, duration_s=0.2))
    rig, _ = open_for_scenario(b, b.scenario, {"config": cfg, "cameras": False})
    with pytest.raises(ConfigureError, match="no such device"):
        rig.configure()
    rig.shutdown()
    assert got["interface"] == "udp_multicast" and got["channel"] == "239.0.0.1"
    assert got["port"] == 43113 and got["hop_limit"] == 1
