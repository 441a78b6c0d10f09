"""``paradapt doctor``: every check passing and failing with the system facts faked."""

from __future__ import annotations

import argparse
import json
import resource
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import pytest

from paradapt import doctor
from paradapt.cli import ConfigError, main
from paradapt.commands import doctor as doctor_cmd
from paradapt.doctor import (
    FAIL,
    PASS,
    SKIP,
    WARN,
    CalibrationInfo,
    CameraProbe,
    CommandResult,
    DoctorConfig,
    Finding,
    SystemFacts,
)

REPO = Path(__file__).resolve().parents[2]
INF = resource.RLIM_INFINITY
ALL_CAPS = "CapEff:\t000001ffffffffff"


@dataclass
class FakeLoad:
    nominal: float
    worst_case: float
    frames_per_s: float = 6030.0
    bits_per_s_nominal: float = 0.0
    bits_per_s_worst: float = 0.0


@dataclass
class FakeSerialLoad:
    to_firmware: float
    from_firmware: float

    @property
    def worst(self) -> float:
        return max(self.to_firmware, self.from_firmware)


def can_link(
    *,
    up: bool = True,
    bitrate: int | None = 1_000_000,
    state: str = "ERROR-ACTIVE",
    restart_ms: int = 100,
    kind: str = "can",
) -> str:
    """``ip -details -json link show can0`` output as iproute2 prints it."""
    info: dict[str, Any] = {"state": state, "restart_ms": restart_ms,
                            "berr_counter": {"tx": 0, "rx": 0}}
    if bitrate is not None:
        info["bittiming"] = {"bitrate": bitrate, "sample_point": "0.875"}
    link = {
        "ifname": "can0",
        "flags": ["NOARP", "UP", "LOWER_UP"] if up else ["NOARP"],
        "operstate": "UP" if up else "DOWN",
        "txqlen": 32,
        "link_type": "can",
        "linkinfo": {"info_kind": kind, "info_data": info},
    }
    return json.dumps([link])


class FakeFacts(SystemFacts):
    """A machine described by dicts: a well set-up lab PC unless a test changes it."""

    def __init__(self) -> None:
        self.files: dict[str, str] = {
            "/sys/kernel/realtime": "1",
            "/proc/self/status": ALL_CAPS,
            "/sys/class/net/can0/type": "280",
            "/sys/bus/usb-serial/devices/ttyUSB0/latency_timer": "1",
            "/sys/devices/system/cpu/cpu0/cpufreq/scaling_governor": "performance",
            "/sys/devices/system/cpu/cpu1/cpufreq/scaling_governor": "performance",
        }
        self.paths: set[str] = {
            "/sys/class/net/can0",
            "/dev/paradapt-drives",
            "/dev/paradapt-cam-left",
            "/dev/paradapt-cam-right",
            "/etc/paradapt/stereo.yaml",
        }
        self.links = {"/dev/paradapt-drives": "/dev/ttyUSB0"}
        self.rw: set[str] = {"/dev/paradapt-drives"}
        self.commands: dict[tuple[str, ...], CommandResult | None] = {
            ("ip", "-details", "-json", "link", "show", "can0"): CommandResult(0, can_link(), "")
        }
        self.rlimits = {"RTPRIO": (95, 95), "MEMLOCK": (INF, INF)}
        self.euid = 1000
        self.kernel = "#1 SMP PREEMPT_RT Debian 6.1.0-rt"
        self.cameras = {
            "/dev/paradapt-cam-left": CameraProbe(True, 1280, 720, 100.0),
            "/dev/paradapt-cam-right": CameraProbe(True, 1280, 720, 100.0),
        }
        self.calibration: CalibrationInfo | Exception = CalibrationInfo(
            {"image_size": (1280, 720)}, doctor.CALIBRATION_SIZE_KEYS
        )
        self.load: FakeLoad | Exception = FakeLoad(0.572, 0.692)
        self.sload: FakeSerialLoad | Exception = FakeSerialLoad(0.21, 0.43)
        self.camera_calls: list[tuple[str, int, int, float]] = []

    def read_file(self, path: str) -> str | None:
        return self.files.get(path)

    def exists(self, path: str) -> bool:
        return path in self.paths

    def realpath(self, path: str) -> str:
        return self.links.get(path, path)

    def access_rw(self, path: str) -> bool:
        return path in self.rw

    def glob(self, pattern: str) -> list[str]:
        assert pattern == "/sys/devices/system/cpu/cpu*/cpufreq/scaling_governor"
        return sorted(p for p in self.files if p.endswith("/cpufreq/scaling_governor"))

    def run_command(self, argv: Sequence[str]) -> CommandResult | None:
        return self.commands.get(tuple(argv))

    def getrlimit(self, name: str) -> tuple[int, int]:
        return self.rlimits[name]

    def geteuid(self) -> int:
        return self.euid

    def kernel_version(self) -> str:
        return self.kernel

    def open_camera(self, device: str, width: int, height: int, fps: float) -> CameraProbe:
        self.camera_calls.append((device, width, height, fps))
        return self.cameras.get(device, CameraProbe(False, error="no such camera"))

    def load_calibration(self, path: str) -> CalibrationInfo:
        if isinstance(self.calibration, Exception):
            raise self.calibration
        return self.calibration

    def message_set_load(self, rate_hz: float, n_drives: int, bitrate: int) -> Any:
        self.load_args = (rate_hz, n_drives, bitrate)
        if isinstance(self.load, Exception):
            raise self.load
        return self.load

    def serial_link_load(self, rate_hz: float, n_drives: int, baudrate: int) -> Any:
        self.sload_args = (rate_hz, n_drives, baudrate)
        if isinstance(self.sload, Exception):
            raise self.sload
        return self.sload


CAN = DoctorConfig()
SERIAL = replace(DoctorConfig(), backend="serial")
SIM = replace(DoctorConfig(), backend="sim")


def only(findings: list[Finding]) -> Finding:
    assert len(findings) == 1, findings
    return findings[0]


def by_check(findings: list[Finding]) -> dict[str, Finding]:
    return {f.check: f for f in findings}


# ------------------------------------------------------------------ whole report


def test_well_set_up_machine_passes_every_check_and_exits_zero(capsys):
    facts = FakeFacts()
    findings = doctor.run_checks(CAN, facts)
    statuses = {f.check: f.status for f in findings}
    assert statuses == {
        "rt-priority": PASS,
        "memlock": PASS,
        "kernel-preemption": PASS,
        "cpu-governor": PASS,
        "can-interface": PASS,
        "can-up": PASS,
        "can-bitrate": PASS,
        "can-state": PASS,
        "serial-port": SKIP,
        "camera-left": PASS,
        "camera-right": PASS,
        "calibration": PASS,
        "bus-load": PASS,
    }
    assert not doctor.failed(findings)
    status = doctor_cmd.handle(argparse.Namespace(config=None), facts)
    out = capsys.readouterr().out
    assert status == 0
    assert out.splitlines()[-1] == "0 failed, 0 warnings, 13 lines"


def test_one_failure_makes_exit_status_one(capsys):
    facts = FakeFacts()
    facts.rlimits["MEMLOCK"] = (8 << 20, 8 << 20)
    assert doctor_cmd.handle(argparse.Namespace(config=None), facts) == 1
    out = capsys.readouterr().out
    assert "FAIL memlock: RLIMIT_MEMLOCK 8192 KiB" in out
    assert "1 failed, 0 warnings" in out


def test_a_check_that_raises_becomes_a_fail_line_and_the_rest_still_run():
    def broken(cfg: DoctorConfig, facts: SystemFacts) -> list[Finding]:
        raise KeyError("linkinfo")

    checks = (("broken", broken), ("memlock", doctor.check_memlock))
    findings = doctor.run_checks(CAN, FakeFacts(), checks)
    assert findings[0].status == FAIL
    assert findings[0].check == "broken"
    assert "KeyError" in findings[0].finding and "linkinfo" in findings[0].finding
    assert findings[1] == Finding(PASS, "memlock", "RLIMIT_MEMLOCK unlimited")


def test_garbage_from_ip_becomes_a_fail_line_not_an_exception():
    facts = FakeFacts()
    facts.commands[("ip", "-details", "-json", "link", "show", "can0")] = CommandResult(
        0, "{not json", ""
    )
    f = by_check(doctor.run_checks(CAN, facts))["can-interface"]
    assert f.status == FAIL and "JSONDecodeError" in f.finding


def test_line_format():
    assert Finding(PASS, "memlock", "ok", "ignored").line() == "PASS memlock: ok"
    assert Finding(FAIL, "x", "bad", "do y").line() == "FAIL x: bad -> fix: do y"
    assert Finding(WARN, "x", "meh", "do z").line() == "WARN x: meh -> fix: do z"
    assert Finding(SKIP, "x", "not used").line() == "SKIP x: not used"


# ------------------------------------------------------------------ rt limits


@pytest.mark.parametrize(
    ("soft", "status"), [(95, PASS), (80, PASS), (INF, PASS), (10, WARN), (0, FAIL)]
)
def test_rt_priority_from_rlimit(soft, status):
    facts = FakeFacts()
    facts.rlimits["RTPRIO"] = (soft, soft)
    f = only(doctor.check_rt_priority(CAN, facts))
    assert f.status == status
    if status != PASS:
        assert "99-paradapt-rt.conf" in f.fix


def test_rt_priority_root_needs_cap_sys_nice():
    facts = FakeFacts()
    facts.euid = 0
    facts.rlimits["RTPRIO"] = (0, 0)  # root with the capability ignores the limit
    assert only(doctor.check_rt_priority(CAN, facts)).status == PASS
    facts.files["/proc/self/status"] = "CapEff:\t000001ffff7fffff"  # bit 23 cleared
    f = only(doctor.check_rt_priority(CAN, facts))
    assert f.status == FAIL
    assert "CAP_SYS_NICE" in f.finding and "--cap-add SYS_NICE" in f.fix


def test_memlock():
    facts = FakeFacts()
    assert only(doctor.check_memlock(CAN, facts)).status == PASS
    facts.rlimits["MEMLOCK"] = (65536, 65536)
    f = only(doctor.check_memlock(CAN, facts))
    assert f.status == FAIL and "64 KiB" in f.finding and "LimitMEMLOCK=infinity" in f.fix
    facts.euid = 0
    assert only(doctor.check_memlock(CAN, facts)).status == PASS
    facts.files["/proc/self/status"] = "CapEff:\t000001ffffffbfff"  # bit 14 cleared
    f = only(doctor.check_memlock(CAN, facts))
    assert f.status == FAIL and "CAP_IPC_LOCK" in f.finding


# ------------------------------------------------------------------ kernel


@pytest.mark.parametrize(
    ("realtime", "uname", "debugfs", "cmdline", "status", "word"),
    [
        ("1", "#1 SMP", None, None, PASS, "/sys/kernel/realtime"),
        (None, "#1 SMP PREEMPT_RT Debian", None, None, PASS, "uname"),
        (None, "#1 SMP PREEMPT_DYNAMIC", "none voluntary (full) lazy", None, WARN, "full"),
        (None, "#1 SMP PREEMPT_DYNAMIC", "none (voluntary) full", None, FAIL, "voluntary"),
        (None, "#1 SMP PREEMPT_DYNAMIC", None, "quiet preempt=none", FAIL, "none"),
        (None, "#1 SMP PREEMPT_DYNAMIC", None, "quiet preempt=full", WARN, "full"),
        (None, "#1 SMP PREEMPT_DYNAMIC", None, "quiet", WARN, "mode unknown"),
        (None, "#1 SMP PREEMPT Tue", None, None, WARN, "PREEMPT"),
        (None, "#1 SMP Debian", None, None, FAIL, "no kernel preemption"),
    ],
)
def test_preemption(realtime, uname, debugfs, cmdline, status, word):
    facts = FakeFacts()
    facts.files.pop("/sys/kernel/realtime")
    for path, text in (
        ("/sys/kernel/realtime", realtime),
        ("/sys/kernel/debug/sched/preempt", debugfs),
        ("/proc/cmdline", cmdline),
    ):
        if text is not None:
            facts.files[path] = text
    facts.kernel = uname
    f = only(doctor.check_preemption(CAN, facts))
    assert f.status == status
    assert word in f.finding
    if status == FAIL:
        assert "PREEMPT_RT kernel" in f.fix


# ------------------------------------------------------------------ governor


def test_governor_fails_naming_each_slow_cpu():
    facts = FakeFacts()
    assert only(doctor.check_governor(CAN, facts)).finding == "performance on all 2 CPUs"
    facts.files["/sys/devices/system/cpu/cpu1/cpufreq/scaling_governor"] = "powersave"
    f = only(doctor.check_governor(CAN, facts))
    assert f.status == FAIL
    assert f.finding.startswith("cpu1=powersave:")
    assert "cpupower frequency-set -g performance" in f.fix


def test_governor_without_cpufreq_warns():
    facts = FakeFacts()
    for cpu in ("cpu0", "cpu1"):
        facts.files.pop(f"/sys/devices/system/cpu/{cpu}/cpufreq/scaling_governor")
    assert only(doctor.check_governor(CAN, facts)).status == WARN


# ------------------------------------------------------------------ CAN

IP = ("ip", "-details", "-json", "link", "show", "can0")


def test_can_all_good():
    findings = by_check(doctor.check_can(CAN, FakeFacts()))
    assert [f.status for f in findings.values()] == [PASS] * 4
    assert findings["can-bitrate"].finding == "can0 at 1000000 bit/s"
    assert findings["can-state"].finding == "can0 ERROR-ACTIVE, restart-ms 100"


def test_can_absent():
    facts = FakeFacts()
    facts.paths.discard("/sys/class/net/can0")
    f = only(doctor.check_can(CAN, facts))
    assert f.status == FAIL
    assert f.finding == "can0 not present (/sys/class/net/can0 missing)"
    assert "deploy/can-setup.sh can0 1000000" in f.fix


def test_can_channel_that_is_not_can():
    facts = FakeFacts()
    facts.files["/sys/class/net/can0/type"] = "1"
    f = only(doctor.check_can(CAN, facts))
    assert f.status == FAIL and "ARPHRD type 1, want 280" in f.finding


@pytest.mark.parametrize(
    ("link", "check", "status", "text"),
    [
        (can_link(up=False), "can-up", FAIL, "can0 is down (operstate DOWN)"),
        (can_link(bitrate=500_000), "can-bitrate", FAIL,
         "can0 at 500000 bit/s, configured 1000000 bit/s"),
        (can_link(bitrate=None), "can-bitrate", FAIL, "can0: no bit timing set (kind can)"),
        (can_link(state="BUS-OFF"), "can-state", FAIL, "can0 BUS-OFF (tx errors 0, rx errors 0)"),
        (can_link(state="ERROR-PASSIVE"), "can-state", WARN, "can0 ERROR-PASSIVE"),
        (can_link(restart_ms=0), "can-state", WARN, "restart-ms 0"),
        (can_link(state="ERROR-WARNING"), "can-state", WARN, "can0 ERROR-WARNING"),
        (can_link(kind="vcan", bitrate=None), "can-bitrate", WARN, "virtual vcan"),
    ],
)
def test_can_link_faults(link, check, status, text):
    facts = FakeFacts()
    facts.commands[IP] = CommandResult(0, link, "")
    findings = by_check(doctor.check_can(CAN, facts))
    assert findings[check].status == status
    assert text in findings[check].finding
    others = [f.status for name, f in findings.items() if name != check]
    assert set(others) == {PASS}


def test_can_down_reports_stopped_controller():
    facts = FakeFacts()
    facts.commands[IP] = CommandResult(0, can_link(up=False, state="STOPPED"), "")
    findings = by_check(doctor.check_can(CAN, facts))
    assert findings["can-up"].status == FAIL
    assert findings["can-state"] == Finding(
        WARN, "can-state", "can0 controller STOPPED (interface down)",
        "sudo deploy/can-setup.sh can0 1000000",
    )


def test_can_ip_missing_or_failing():
    facts = FakeFacts()
    facts.commands[IP] = None
    assert only(doctor.check_can(CAN, facts)).status == WARN
    facts.commands[IP] = CommandResult(1, "", 'Device "can0" does not exist.\n')
    f = only(doctor.check_can(CAN, facts))
    assert f.status == FAIL and 'Device "can0" does not exist.' in f.finding


def test_can_other_interface_and_other_backends():
    vendor = replace(CAN, can=replace(CAN.can, interface="pcan"))
    assert only(doctor.check_can(vendor, FakeFacts())).status == WARN
    assert only(doctor.check_can(SERIAL, FakeFacts())).status == SKIP


# ------------------------------------------------------------------ serial


def test_serial_all_good():
    findings = by_check(doctor.check_serial(SERIAL, FakeFacts()))
    assert findings["serial-port"] == Finding(
        PASS, "serial-port", "/dev/paradapt-drives -> /dev/ttyUSB0"
    )
    assert findings["serial-latency"] == Finding(PASS, "serial-latency", "latency_timer 1 ms")


def test_serial_absent():
    facts = FakeFacts()
    facts.paths.discard("/dev/paradapt-drives")
    f = only(doctor.check_serial(SERIAL, facts))
    assert f.status == FAIL and "99-paradapt.rules" in f.fix


def test_serial_default_ftdi_latency_fails_with_the_resolved_tty():
    facts = FakeFacts()
    facts.links["/dev/paradapt-drives"] = "/dev/ttyUSB3"
    facts.files["/sys/bus/usb-serial/devices/ttyUSB3/latency_timer"] = "16"
    f = by_check(doctor.check_serial(SERIAL, facts))["serial-latency"]
    assert f.status == FAIL
    assert f.finding.startswith("latency_timer 16 ms, want 1 ms")
    assert "/sys/bus/usb-serial/devices/ttyUSB3/latency_timer" in f.fix


def test_serial_non_ftdi_warns_and_permission_fails():
    facts = FakeFacts()
    facts.links["/dev/paradapt-drives"] = "/dev/ttyACM0"
    facts.rw.clear()
    findings = by_check(doctor.check_serial(SERIAL, facts))
    assert findings["serial-latency"].status == WARN
    assert findings["serial-port"].status == FAIL
    assert "dialout" in findings["serial-port"].fix


def test_serial_skipped_on_can():
    assert only(doctor.check_serial(CAN, FakeFacts())).status == SKIP


# ------------------------------------------------------------------ cameras


def test_cameras_opened_at_the_configured_mode():
    facts = FakeFacts()
    findings = by_check(doctor.check_cameras(CAN, facts))
    assert findings["camera-left"].status == PASS
    assert findings["camera-right"].status == PASS
    assert facts.camera_calls == [
        ("/dev/paradapt-cam-left", 1280, 720, 100.0),
        ("/dev/paradapt-cam-right", 1280, 720, 100.0),
    ]


@pytest.mark.parametrize(
    ("probe", "status", "text"),
    [
        (CameraProbe(False, error="opened, but delivered no frame"), FAIL, "no frame"),
        (CameraProbe(True, 640, 480, 100.0), FAIL, "delivers 640x480, configured 1280x720"),
        (CameraProbe(True, 1280, 720, 30.0), FAIL, "at 30 Hz, want 1280x720 at 100 Hz"),
        (CameraProbe(True, 1280, 720, 0.0), WARN, "no frame rate"),
        (CameraProbe(True, 1280, 720, 96.0), PASS, "driver reports 96 Hz"),
    ],
)
def test_camera_faults(probe, status, text):
    facts = FakeFacts()
    facts.cameras["/dev/paradapt-cam-right"] = probe
    findings = by_check(doctor.check_cameras(CAN, facts))
    assert findings["camera-left"].status == PASS
    assert findings["camera-right"].status == status
    assert text in findings["camera-right"].finding


def test_camera_absent_is_not_opened():
    facts = FakeFacts()
    facts.paths.discard("/dev/paradapt-cam-left")
    f = by_check(doctor.check_cameras(CAN, facts))["camera-left"]
    assert f.status == FAIL and f.finding == "/dev/paradapt-cam-left not present"
    assert [c[0] for c in facts.camera_calls] == ["/dev/paradapt-cam-right"]


def test_cameras_skipped_on_sim():
    assert only(doctor.check_cameras(SIM, FakeFacts())).status == SKIP


# ------------------------------------------------------------------ calibration


def test_calibration_matches():
    f = only(doctor.check_calibration(CAN, FakeFacts()))
    assert f == Finding(
        PASS, "calibration", "/etc/paradapt/stereo.yaml: image_size = 1280x720 matches the cameras"
    )


@pytest.mark.parametrize(
    ("info", "text"),
    [
        ({"image_size": (640, 480)}, "image_size = 640x480, cameras configured 1280x720"),
        ({"image_size": (720, 1280)}, "(stored as height x width?)"),
        ({"left/image_size": (1280, 720), "right/image_size": (1920, 1080)},
         "right/image_size = 1920x1080"),
        ({}, "holds no image size (looked for image_size, left/image_size"),
    ],
)
def test_calibration_mismatch(info, text):
    facts = FakeFacts()
    facts.calibration = CalibrationInfo(info, doctor.CALIBRATION_SIZE_KEYS)
    f = only(doctor.check_calibration(CAN, facts))
    assert f.status == FAIL
    assert text in f.finding
    assert "paradapt calibrate" in f.fix


def test_calibration_absent_or_unreadable():
    facts = FakeFacts()
    facts.calibration = ValueError("cv2.FileStorage cannot parse /etc/paradapt/stereo.yaml")
    f = only(doctor.check_calibration(CAN, facts))
    assert f.status == FAIL and "cannot parse" in f.finding
    facts.paths.discard("/etc/paradapt/stereo.yaml")
    f = only(doctor.check_calibration(CAN, facts))
    assert f.status == FAIL and f.finding == "/etc/paradapt/stereo.yaml not present"


# ------------------------------------------------------------------ bus load (faked)


def test_bus_load_fits_and_passes_the_configured_set():
    facts = FakeFacts()
    cfg = replace(CAN, rate_hz=500.0, n_drives=2)
    f = only(doctor.check_bus_load(cfg, facts))
    assert f.status == PASS
    assert facts.load_args == (500.0, 2, 1_000_000)
    assert "57% nominal, 69% worst case" in f.finding


def test_bus_load_over_budget_fails():
    facts = FakeFacts()
    facts.load = FakeLoad(1.144, 1.385)
    cfg = replace(CAN, can=replace(CAN.can, bitrate=500_000))
    f = only(doctor.check_bus_load(cfg, facts))
    assert f.status == FAIL
    assert "on 500000 bit/s: 114% nominal, 138% worst case" in f.finding
    assert "> 70% allowed" in f.finding
    assert "hardware.can.bitrate" in f.fix


def test_bus_load_model_missing_fails():
    facts = FakeFacts()
    facts.load = ImportError("No module named 'firmware_bridge.busload'")
    f = only(doctor.check_bus_load(CAN, facts))
    assert f.status == FAIL and "No module named" in f.finding


def test_serial_load_checked_on_the_serial_backend():
    facts = FakeFacts()
    assert only(doctor.check_bus_load(SERIAL, facts)).status == PASS
    assert facts.sload_args == (1000.0, 3, 1_000_000)
    facts.sload = FakeSerialLoad(0.37, 3.7)
    f = only(doctor.check_bus_load(SERIAL, facts))
    assert f.status == FAIL and "hardware.serial.baudrate" in f.fix
    assert only(doctor.check_bus_load(SIM, facts)).status == SKIP


# ------------------------------------------------------------------ bus load (real model)


def test_real_bus_load_model_accepts_1mbit_refuses_500k():
    from firmware_bridge import busload

    assert busload.MAX_LOAD == doctor.MAX_BUS_LOAD
    facts = SystemFacts()
    assert only(doctor.check_bus_load(CAN, facts)).status == PASS
    slow = replace(CAN, can=replace(CAN.can, bitrate=500_000))
    assert only(doctor.check_bus_load(slow, facts)).status == FAIL


def test_real_serial_model_refuses_115200():
    facts = SystemFacts()
    assert only(doctor.check_bus_load(SERIAL, facts)).status == PASS
    slow = replace(SERIAL, serial=replace(SERIAL.serial, baudrate=115_200))
    assert only(doctor.check_bus_load(slow, facts)).status == FAIL


# ------------------------------------------------------------------ configuration


def test_template_values_are_the_built_in_defaults():
    cfg = doctor.load_config(REPO / "deploy" / "kamal-lab.yaml")
    assert replace(cfg, source="built-in defaults") == DoctorConfig()


@pytest.mark.parametrize(
    ("data", "text"),
    [
        ({"hardware": {"backend": "ethercat"}},
         "hardware.backend='ethercat' in the hardware configuration; allowed: sim, can, serial"),
        ({"hardware": {"can": {"bitrate": 2_000_000}}},
         "hardware.can.bitrate=2000000 in the hardware configuration; allowed: an integer in "
         "[10000, 1000000]"),
        ({"hardware": {"rate_hz": "fast"}}, "hardware.rate_hz='fast' in the hardware "
         "configuration; allowed: a number in (0, 10000]"),
        ({"hardware": {"cameras": [1, 2]}}, "hardware.cameras=[1, 2] in the hardware "
         "configuration; allowed: a mapping"),
        ({"hardware": {"cameras": {"fps": 0}}}, "hardware.cameras.fps=0 in the hardware "
         "configuration; allowed: [1, 1000]"),
        ({"robot": {"drives": []}}, "robot.drives=[] in the hardware configuration; allowed: "
         "a list of 1 to"),
        ([1, 2], "the top level is a list ([1, 2]); expected a mapping"),
        # what `paradapt run` refuses, the doctor refuses too (one loader, hal.config)
        ({"robot": {"drives": [{"current_limit_a": 9}, {}, {}]}},
         "robot.drives[0].current_limit_a=9.0 A is 90.0 N of cable tension, above the 80 N"),
        ({"hardware": {"cameras": {"width": -1280}}},
         "hardware.cameras.width=-1280 in the hardware configuration; allowed: an integer in "
         "[16, 16384]"),
        ({"robot": {"encoder_counts_per_rev": 3}}, "robot.encoder_counts_per_rev=3 in the "
         "hardware configuration; allowed: an integer in [4, "),
        ({"robot": {"encoder_counts_per_rev": 30_001}}, "a positive multiple of 4"),
        ({"robot": {"end_effector_mass_kg": float("nan")}}, "robot.end_effector_mass_kg=nan"),
        ({"robot": {"model": "delta"}}, "robot.model='delta' in the hardware configuration; "
         "allowed: diamond, kamal"),
        ({"hardware": {"can": {"bitrate": 500_000}}},
         "hardware.can.bitrate: bitrate 500000 bit/s cannot carry 3 drives at 1000 Hz"),
        ({"logging": {"x": 1}}, "unknown key(s) ['logging']"),
    ],
)
def test_bad_configuration_names_key_and_range(data, text):
    with pytest.raises(ConfigError) as info:
        doctor.parse_config(data)
    assert text in str(info.value)


def test_drive_count_read():
    cfg = doctor.parse_config({"robot": {"drives": [{}, {}]}, "hardware": {"backend": "sim"}})
    assert cfg.n_drives == 2 and cfg.backend == "sim"


def test_bad_config_file_exits_2(tmp_path, capsys):
    bad = tmp_path / "lab.yaml"
    bad.write_text("hardware:\n  backend: [unterminated\n")
    assert main(["doctor", "--config", str(bad)]) == 2
    assert "not valid YAML" in capsys.readouterr().err
    assert main(["doctor", "--config", str(tmp_path / "missing.yaml")]) == 2
    assert "cannot read" in capsys.readouterr().err


# ------------------------------------------------------------------ the real seam


def _write_calibration(path: Path, entries: dict[str, Any]) -> None:
    """Write with cv2.FileStorage as the vision helper does (sizes as 1x2 int matrices)."""
    import cv2
    import numpy as np

    def put(key: str, value: Any) -> None:
        if isinstance(value, tuple | list):
            fs.write(key, np.array(value, dtype=np.int32).reshape(1, -1))
        else:
            fs.write(key, value)

    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE)
    for key, value in entries.items():
        if isinstance(value, dict):
            fs.startWriteStruct(key, cv2.FILE_NODE_MAP)
            for k, v in value.items():
                put(k, v)
            fs.endWriteStruct()
        else:
            put(key, value)
    fs.write("K1", np.eye(3))
    fs.release()


def test_load_calibration_reads_opencv_filestorage(tmp_path):
    facts = SystemFacts()
    mat = tmp_path / "mat.yaml"
    _write_calibration(mat, {"image_size": (1280, 720)})
    assert facts.load_calibration(str(mat)).sizes == {"image_size": (1280, 720)}

    seq = tmp_path / "seq.yaml"
    seq.write_text("%YAML:1.0\n---\nimage_size: [ 1920, 1080 ]\n")
    assert facts.load_calibration(str(seq)).sizes == {"image_size": (1920, 1080)}

    split = tmp_path / "split.yaml"
    _write_calibration(split, {"left": {"image_size": [1280, 720]},
                               "right": {"image_size": [1280, 720]}})
    assert facts.load_calibration(str(split)).sizes == {
        "left/image_size": (1280, 720),
        "right/image_size": (1280, 720),
    }

    wh = tmp_path / "wh.yaml"
    _write_calibration(wh, {"image_width": 640, "image_height": 480})
    assert facts.load_calibration(str(wh)).sizes == {"image_width/image_height": (640, 480)}

    none = tmp_path / "none.yaml"
    _write_calibration(none, {})
    info = facts.load_calibration(str(none))
    assert info.sizes == {} and "image_size" in info.looked_for


def test_load_calibration_of_garbage_is_a_value_error(tmp_path):
    junk = tmp_path / "junk.yaml"
    junk.write_bytes(b"\x00\x01 not: [yaml")
    with pytest.raises(ValueError, match="cv2.FileStorage"):
        SystemFacts().load_calibration(str(junk))


def test_real_facts_report_absence_as_values(tmp_path):
    facts = SystemFacts()
    assert facts.read_file(str(tmp_path / "missing")) is None
    (tmp_path / "f").write_text(" 16\n")
    assert facts.read_file(str(tmp_path / "f")) == "16"
    assert facts.run_command(["paradapt-no-such-program-xyz"]) is None
    res = facts.run_command(["sh", "-c", "echo out; echo err >&2; exit 3"])
    assert res == CommandResult(3, "out\n", "err\n")
    soft, hard = facts.getrlimit("MEMLOCK")
    assert (soft, hard) == resource.getrlimit(resource.RLIMIT_MEMLOCK)
    probe = facts.open_camera(str(tmp_path / "video99"), 1280, 720, 100.0)
    assert probe.opened is False and probe.error


def test_doctor_on_this_machine_prints_every_check_and_fails(capsys):
    """This machine has no CAN interface, no cameras and no calibration file."""
    status = main(["doctor", "--config", str(REPO / "deploy" / "kamal-lab.yaml")])
    out = capsys.readouterr().out
    assert status == 1
    lines = out.splitlines()
    assert lines[0] == f"paradapt doctor: {REPO / 'deploy' / 'kamal-lab.yaml'} (backend can)"
    checks = [line.split(":")[0].split() for line in lines[1:-1]]
    names = [c[1] for c in checks]
    for name in ("rt-priority", "memlock", "kernel-preemption", "cpu-governor",
                 "can-interface", "serial-port", "camera-left", "camera-right",
                 "calibration", "bus-load"):
        assert name in names, out
    assert {c[0] for c in checks} <= {PASS, WARN, FAIL, SKIP}
    for line in lines[1:-1]:
        if line.startswith((FAIL, WARN)):
            assert " -> fix: " in line, line
    assert "FAIL can-interface: can0 not present" in out
    assert "FAIL camera-left: /dev/paradapt-cam-left not present" in out


def test_calibration_written_by_the_vision_helper_is_understood(tmp_path):
    """The file `paradapt calibrate` writes (image_width / image_height) passes or fails."""
    import numpy as np

    from vision import calibration

    calib = calibration.StereoCalibration(
        K1=np.eye(3), D1=np.zeros(5), K2=np.eye(3), D2=np.zeros(5), R=np.eye(3),
        T=np.array([0.2, 0.0, 0.0]), image_size=(1280, 720),
    )
    path = tmp_path / "stereo.yaml"
    calibration.save(path, calib)
    cfg = replace(CAN, calibration=str(path))
    f = only(doctor.check_calibration(cfg, SystemFacts()))
    assert f.status == PASS and "image_width/image_height = 1280x720" in f.finding
    small = replace(cfg, cameras=replace(cfg.cameras, width=640, height=480))
    assert only(doctor.check_calibration(small, SystemFacts())).status == FAIL
