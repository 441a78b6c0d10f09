"""Bad hardware configuration is refused before any bus, port or process is touched,
with a message naming the value and what is allowed; the lab template parses."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from hal.config import HardwareConfigError, load_config, parse_config
from hal.registry import open_rig
from paradapt.backends import open_hardware_rig
from paradapt.cli import main
from tests.hal._hw import built

LAB = Path(__file__).resolve().parents[2] / "deploy" / "kamal-lab.yaml"


@pytest.fixture
def no_transport(monkeypatch: pytest.MonkeyPatch) -> list[str]:
    """Fails the test if python-can, pyserial or the firmware process is touched."""
    touched: list[str] = []
    import can
    import serial

    from sim_backend.firmware import process as firmware_proc

    monkeypatch.setattr(can, "Bus", lambda *a, **k: touched.append("can.Bus"))
    monkeypatch.setattr(serial, "serial_for_url", lambda *a, **k: touched.append("serial"))
    monkeypatch.setattr(firmware_proc, "spawn", lambda *a, **k: touched.append("spawn"))
    return touched


def _lab() -> dict:
    return yaml.safe_load(LAB.read_text())


def test_lab_template_parses_with_its_sample_values() -> None:
    cfg = load_config(LAB)
    assert cfg.n_drives == 3 and cfg.can_bitrate == 1_000_000
    assert [d.home_length_m for d in cfg.drives] == [4.6177, 3.5563, 3.1762]
    assert cfg.tension_min_n == 2.0 and cfg.watchdog_timeout_s == 0.02
    assert cfg.home_x_m == (0.8, 0.82)


def test_loop_section_sets_cpu_and_priority() -> None:
    d = _lab()
    d["hardware"]["loop"] = {"cpu": 0, "priority": 70}
    cfg = parse_config(d)
    assert (cfg.loop_cpu, cfg.loop_priority) == (0, 70)
    assert (parse_config({}).loop_cpu, parse_config({}).loop_priority) == (None, 80)


def test_the_loops_spin_is_chosen_for_who_shares_its_cpu() -> None:
    """hardware.loop.spin_us, else 50 µs when simulated devices run on the loop's CPU
    (what the loop spins they do not get) and 200 µs when it has the CPU to itself."""
    from types import SimpleNamespace

    from hal.backends import HARDWARE_SPIN_S, SHARED_CPU_SPIN_S, clock_for

    def spin(cfg: object, shared: bool) -> float:
        rig = SimpleNamespace(lockstep=None, info={"config": cfg, "sim_shares_loop_cpu": shared})
        return clock_for(rig, 1e-3).spin_s  # type: ignore[arg-type]

    d = _lab()
    assert parse_config(d).loop_spin_us is None
    assert spin(parse_config(d), True) == SHARED_CPU_SPIN_S == 5e-5
    assert spin(parse_config(d), False) == HARDWARE_SPIN_S == 2e-4
    d["hardware"]["loop"] = {"spin_us": 120}
    assert spin(parse_config(d), True) == spin(parse_config(d), False) == pytest.approx(1.2e-4)


def test_unknown_backend_is_refused() -> None:
    with pytest.raises(Exception,
                       match=r"backend='ethercat' unknown; available: can, cia402, odrive, serial, sim"):
        open_rig("ethercat")


@pytest.mark.parametrize(("mutate", "words"), [
    (lambda d: d["hardware"]["can"].update(bitrate=500_000),
     r"hardware.can.bitrate: bitrate 500000 bit/s cannot carry 3 drives at 1000 Hz.*needs >= "),
    (lambda d: d["hardware"]["serial"].update(baudrate=115_200),
     r"hardware.serial.baudrate: baudrate 115200 cannot carry 3 drives"),
    (lambda d: d["robot"].update(tension_max_n=90.0),
     r"robot.tension_max_n=90.0 .* allowed: \(0, 80\]"),
    (lambda d: d["robot"]["drives"][1].update(current_limit_a=12.0),
     r"robot.drives\[1\].current_limit_a=12.0 A is 120.0 N .* above the 80 N drive rating; "
     r"allowed: <= 8 A"),
    (lambda d: d["robot"].update(colour="red"),
     r"unknown key\(s\) \['robot.colour'\]; allowed in robot: "),
    (lambda d: d["hardware"]["can"].update(bitrat=1),
     r"unknown key\(s\) \['hardware.can.bitrat'\]"),
    (lambda d: d["robot"].update(watchdog_timeout_s=5.0),
     r"robot.watchdog_timeout_s=5.0 .* allowed: \[0.002, 1\]"),
    (lambda d: d["robot"]["drives"][0].update(node_id=4),
     r"robot.drives\[0\].node_id=4 .* allowed: an integer in \[1, 1\]"),
    (lambda d: d["hardware"].update(loop={"cpu": 64}),
     r"hardware.loop.cpu=64 .* allowed: an integer in \[0, \d+\]"),
    (lambda d: d["hardware"].update(loop={"priority": 99}),
     r"hardware.loop.priority=99 .* allowed: an integer in \[1, 98\]"),
    (lambda d: d["hardware"].update(loop={"spin_us": 600}),
     r"hardware.loop.spin_us=600 .* allowed: a number of µs in \[0, 500\]"),
    (lambda d: d["hardware"].update(loop={"spin_us": -5}),
     r"hardware.loop.spin_us=-5 .* allowed: a number of µs in \[0, 500\]"),
    (lambda d: d["hardware"].update(loop={"isolcpus": 1}),
     r"unknown key\(s\) \['hardware.loop.isolcpus'\]; allowed in hardware.loop: "),
])
def test_bad_values_are_refused_naming_value_and_range(mutate, words: str) -> None:  # noqa: ANN001
    d = _lab()
    mutate(d)
    with pytest.raises(HardwareConfigError, match=words):
        cfg = parse_config(d)
        cfg.check_transport("can")
        cfg.check_transport("serial")


def test_refused_before_any_hardware_is_touched(tmp_path: Path, no_transport: list[str]) -> None:
    d = _lab()
    d["hardware"]["can"]["bitrate"] = 250_000
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump(d))
    b = built("can")
    with pytest.raises(ValueError, match="bitrate 250000"):
        open_hardware_rig(b, b.scenario, {"interface": "socketcan", "config": str(bad)})
    bs = built("serial")
    with pytest.raises(ValueError, match=r"backend serial needs a port: --port DEVICE\|URL\|sim"):
        open_hardware_rig(bs, bs.scenario, {})
    with pytest.raises(ValueError, match=r"unknown backend option\(s\) \['speed'\]"):
        open_hardware_rig(b, b.scenario, {"interface": "virtual", "speed": 3})
    with pytest.raises(ValueError, match=r"kind 'meteor' unknown; allowed: drop-feedback"):
        open_hardware_rig(b, b.scenario, {"interface": "virtual", "inject": ["meteor@1"]})
    with pytest.raises(ValueError, match="cannot read it"):
        open_hardware_rig(b, b.scenario, {"config": str(tmp_path / "missing.yaml")})
    assert no_transport == []


def test_home_pose_must_match_the_scenario_start(tmp_path: Path) -> None:
    d = _lab()
    d["robot"]["home"]["x_m"] = 1.0
    p = tmp_path / "lab.yaml"
    p.write_text(yaml.safe_dump(d))
    b = built("can")
    with pytest.raises(ValueError, match=r"robot.home=\[1.0, 0.82\] m is 200.0 mm from the scenario"):
        open_hardware_rig(b, b.scenario, {"interface": "virtual", "config": str(p)})


def test_cli_refuses_bad_config_with_exit_2(tmp_path: Path,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    d = _lab()
    d["robot"]["tension_max_n"] = 100.0
    p = tmp_path / "lab.yaml"
    p.write_text(yaml.safe_dump(d))
    status = main(["run", "--backend", "can", "--interface", "virtual", "--config", str(p),
                   "--duration", "0.1", "--out", str(tmp_path / "o"), "--no-plots", "--quiet"])
    err = capsys.readouterr().err
    assert status == 2, err
    assert "robot.tension_max_n=100.0" in err and "allowed: (0, 80]" in err


def test_identified_drive_trains_start_the_friction_estimates(tmp_path: Path,
                                                             capsys: pytest.CaptureFixture[str]) -> None:
    """``robot.drives[i].friction_coulomb_n`` (and the viscous and inertia values) of the
    hardware file start each actuator's friction estimate of a ``*_friction`` law and
    centre its box; given for some drives only, out of range, or also by the scenario,
    they are refused with the key."""
    import json

    d = _lab()
    for drive, fc in zip(d["robot"]["drives"], (1.8, 2.0, 2.2), strict=True):
        drive["friction_coulomb_n"] = fc
        drive["friction_viscous_n_s_per_m"] = 4.5
    p = tmp_path / "lab.yaml"
    p.write_text(yaml.safe_dump(d))
    cfg = load_config(p)
    assert dict(cfg.drives[2].drive_train) == {"friction_coulomb_n": 2.2,
                                                "friction_viscous_n_s_per_m": 4.5}
    out = tmp_path / "run"
    assert main(["run", "--config", str(p), "--interface", "virtual", "--lockstep",
                 "--controller", "theorem1_friction", "--duration", "0.2", "--out", str(out),
                 "--quiet", "--no-plots"]) == 0
    init = json.loads((out / "summary.json").read_text())["friction"]["initial_estimates"]
    assert [init[f"coulomb_{i}"] for i in (1, 2, 3)] == [1.8, 2.0, 2.2]
    assert [init[f"viscous_{i}"] for i in (1, 2, 3)] == [4.5] * 3
    assert main(["run", "--config", str(p), "--interface", "virtual", "--lockstep",
                 "--controller", "theorem1_friction", "--set", "friction.coulomb_nominal=2",
                 "--out", str(tmp_path / "twice"), "--quiet", "--no-plots"]) == 2
    assert ("friction.coulomb_nominal=2 is given by the scenario and by" in capsys.readouterr().err)
    del d["robot"]["drives"][1]["friction_coulomb_n"]
    with pytest.raises(HardwareConfigError, match=r"robot.drives\[1\].friction_coulomb_n is "
                       r"missing while robot.drives\[0\] has it; allowed: friction_coulomb_n on "
                       r"every drive or on none"):
        parse_config(d)
    d["robot"]["drives"][1]["friction_coulomb_n"] = -1.0
    with pytest.raises(HardwareConfigError, match=r"robot.drives\[1\].friction_coulomb_n=-1.0"):
        parse_config(d)
