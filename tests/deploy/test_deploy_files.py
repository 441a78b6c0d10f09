"""The files in deploy/: systemd unit, udev rules, CAN setup, RT limits, lab template."""

from __future__ import annotations

import configparser
import math
import os
import re
import shutil
import stat
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from paradapt import doctor
from paradapt.cli import EXIT_INTERRUPTED

REPO = Path(__file__).resolve().parents[2]
DEPLOY = REPO / "deploy"
UNIT = DEPLOY / "systemd" / "paradapt@.service"
DROPIN = DEPLOY / "systemd" / "paradapt@.service.d" / "10-dedicated-core.conf"
RULES = DEPLOY / "udev" / "99-paradapt.rules"
CAN_SETUP = DEPLOY / "can-setup.sh"
LIMITS = DEPLOY / "limits.d" / "99-paradapt-rt.conf"
TEMPLATE = DEPLOY / "kamal-lab.yaml"
PARADAPT_BIN = "/opt/paradapt/venv/bin/paradapt"


def ini(path: Path) -> configparser.ConfigParser:
    parser = configparser.ConfigParser(interpolation=None, strict=True)
    parser.optionxform = str  # type: ignore[assignment,method-assign]
    parser.read_string(path.read_text())
    return parser


# ------------------------------------------------------------------ systemd unit


def _verify(unit_dir: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        ["systemd-analyze", "verify", str(unit_dir / "paradapt@kamal-lab.service")],
        capture_output=True, text=True, timeout=60, check=False,
    )


def _unit_copy(tmp_path: Path, extra: str = "") -> Path:
    """The unit (and its drop-in) in a temp dir, with ExecStart pointing at an existing
    program: verify refuses a unit whose binary is missing, and paradapt is not installed
    under /opt on a build machine."""
    text = UNIT.read_text().replace(PARADAPT_BIN, "/bin/true")
    text = text.replace("\nRestart=no\n", f"\nRestart=no\n{extra}")  # extra goes in [Service]
    (tmp_path / "paradapt@.service").write_text(text)
    dropin = tmp_path / "paradapt@.service.d"
    dropin.mkdir()
    shutil.copy(DROPIN, dropin / DROPIN.name)
    return tmp_path


needs_analyze = pytest.mark.skipif(
    shutil.which("systemd-analyze") is None, reason="systemd-analyze not installed"
)


@needs_analyze
def test_unit_passes_systemd_analyze_verify(tmp_path):
    res = _verify(_unit_copy(tmp_path))
    complaints = [line for line in (res.stdout + res.stderr).splitlines() if str(tmp_path) in line]
    assert res.returncode == 0, res.stderr
    assert complaints == []


@needs_analyze
def test_verify_would_catch_a_broken_unit(tmp_path):
    """Control: the same verify reports an unknown key and a bad signal in our copy."""
    res = _verify(_unit_copy(tmp_path, "KillSignal=SIGNOPE\nLimitRTPRI=95\n"))
    out = res.stdout + res.stderr
    assert "SIGNOPE" in out
    assert "Unknown key 'LimitRTPRI'" in out


def test_unit_allows_rt_and_stops_through_the_safe_stop_path():
    svc = ini(UNIT)["Service"]
    assert int(svc["LimitRTPRIO"]) >= doctor.REQUIRED_RTPRIO
    assert svc["LimitMEMLOCK"] == "infinity"
    assert svc["KillSignal"] == "SIGINT"  # paradapt run's Ctrl-C handler does the safe stop
    assert svc["KillMode"] == "mixed"  # SIGINT to the main process only, SIGKILL to all later
    assert svc["TimeoutStopSec"].endswith("s") and int(svc["TimeoutStopSec"][:-1]) >= 5
    assert str(EXIT_INTERRUPTED) in svc["SuccessExitStatus"].split()
    assert svc["Restart"] == "no"
    assert svc["ExecStart"].startswith(f"{PARADAPT_BIN} run --config /etc/paradapt/%i.yaml")
    assert svc["ExecStartPre"] == f"{PARADAPT_BIN} doctor --config /etc/paradapt/%i.yaml"
    assert set(svc["SupplementaryGroups"].split()) == {"dialout", "video"}


def test_dedicated_core_dropin_pins_cpu():
    svc = ini(DROPIN)["Service"]
    assert svc["CPUAffinity"] == svc["AllowedCPUs"] == "3"
    assert "isolcpus=3" in DROPIN.read_text()


def test_limits_file_grants_what_the_unit_grants():
    entries = [line.split() for line in LIMITS.read_text().splitlines()
               if line.strip() and not line.startswith("#")]
    table = {item: value for _domain, _kind, item, value in entries}
    assert {d for d, *_ in entries} == {"@paradapt"}
    assert {k for _, k, *_ in entries} == {"-"}
    assert int(table["rtprio"]) == int(ini(UNIT)["Service"]["LimitRTPRIO"])
    assert table["memlock"] == "unlimited"


# ------------------------------------------------------------------ udev

UDEV_KEYS = {
    "ACTION", "SUBSYSTEM", "KERNEL", "DRIVERS", "ATTRS", "ATTR", "ENV", "SYMLINK", "GROUP",
    "MODE",
}
TOKEN = re.compile(
    r'^(?P<key>[A-Z]+)(\{(?P<attr>[A-Za-z_]+)\})?(?P<op>==|!=|\+=|:=|=)"(?P<v>[^"]*)"$'
)


def _rules() -> list[list[re.Match[str]]]:
    rules = []
    for line in RULES.read_text().splitlines():
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        tokens = [TOKEN.match(t.strip()) for t in line.split(", ")]
        assert all(tokens), f"unparsable token in: {line}"
        rules.append([t for t in tokens if t])
    return rules


def _udevadm_has_verify() -> bool:
    if shutil.which("udevadm") is None:
        return False
    res = subprocess.run(["udevadm", "verify", "--help"], capture_output=True, check=False)
    return res.returncode == 0


@pytest.mark.skipif(not _udevadm_has_verify(), reason="udevadm verify needs systemd >= 254")
def test_udev_rules_pass_udevadm_verify():
    res = subprocess.run(["udevadm", "verify", str(RULES)], capture_output=True, text=True,
                         timeout=60, check=False)
    assert res.returncode == 0, res.stdout + res.stderr


def test_udev_rules_parse_and_name_the_configured_devices():
    rules = _rules()
    assert len(rules) == 4
    for rule in rules:
        for tok in rule:
            assert tok["key"] in UDEV_KEYS, tok.group(0)
            match_key = tok["op"] in ("==", "!=")
            assert match_key or tok["key"] in {"ATTR", "SYMLINK", "GROUP", "MODE", "ENV"}
    template = yaml.safe_load(TEMPLATE.read_text())
    hw, robot = template["hardware"], template["robot"]
    links = {tok["v"]: rule for rule in rules for tok in rule if tok["key"] == "SYMLINK"}
    assert set(links) == {
        os.path.basename(hw["serial"]["port"]),
        os.path.basename(hw["cameras"]["left"]),
        os.path.basename(hw["cameras"]["right"]),
    }

    def value(rule: list[re.Match[str]], key: str, attr: str | None = None) -> str:
        return next(t["v"] for t in rule if t["key"] == key and t["attr"] == attr)

    drives = links["paradapt-drives"]
    assert value(drives, "ATTRS", "serial") == robot["serial_adapter_serial"]
    assert value(links["paradapt-cam-left"], "ENV", "ID_SERIAL_SHORT") == \
        robot["cameras"]["left_serial"]
    assert value(links["paradapt-cam-right"], "ENV", "ID_SERIAL_SHORT") == \
        robot["cameras"]["right_serial"]
    latency = next(r for r in rules if any(t["attr"] == "latency_timer" for t in r))
    assert value(latency, "ATTR", "latency_timer") == str(doctor.WANT_LATENCY_TIMER_MS)
    assert value(latency, "SUBSYSTEM") == "usb-serial"
    assert value(latency, "ATTRS", "serial") == robot["serial_adapter_serial"]


# ------------------------------------------------------------------ CAN setup


def _can_setup(*args: str, env: dict[str, str] | None = None) -> subprocess.CompletedProcess[str]:
    full_env = {**os.environ, "PARADAPT_PYTHON": sys.executable, **(env or {})}
    return subprocess.run(["sh", str(CAN_SETUP), *args], capture_output=True, text=True,
                          timeout=60, env=full_env, check=False)


IP_1M = [
    "ip link set can0 down",
    "ip link set can0 type can bitrate 1000000 restart-ms 100",
    "ip link set can0 txqueuelen 32",
    "ip link set can0 up",
]


def test_can_setup_is_executable_posix_sh():
    assert CAN_SETUP.stat().st_mode & stat.S_IXUSR
    assert CAN_SETUP.read_text().startswith("#!/bin/sh\n")
    assert subprocess.run(["sh", "-n", str(CAN_SETUP)], check=False).returncode == 0


def test_can_setup_accepts_1mbit():
    res = _can_setup("--dry-run")
    assert res.returncode == 0, res.stderr
    assert res.stdout.splitlines() == IP_1M


def test_can_setup_refuses_500k_before_touching_the_interface():
    res = _can_setup("--dry-run", "can0", "500000")
    assert res.returncode == 1
    assert res.stdout == ""
    assert "refused" in res.stderr and "can0 left untouched" in res.stderr
    # not a dry run either: refused before the (absent) interface or root are looked at
    res = _can_setup("paradapt-absent0", "500000")
    assert res.returncode == 1 and "not present" not in res.stderr


@pytest.fixture
def fake_busload(tmp_path: Path):
    """A stand-in for the script's Python: records its argv and exits as told, so the
    script's handling of the bus-load verdict is tested apart from the real model."""
    fake = tmp_path / "fake-python"
    fake.write_text('#!/bin/sh\necho "$@" > "$FAKE_ARGV"\nexit "$FAKE_EXIT"\n')
    fake.chmod(0o755)

    def run(exit_code: int, *args: str) -> tuple[subprocess.CompletedProcess[str], str]:
        argv_file = tmp_path / "argv"
        env = {"PARADAPT_PYTHON": str(fake), "FAKE_ARGV": str(argv_file),
               "FAKE_EXIT": str(exit_code)}
        res = _can_setup(*args, env=env)
        return res, argv_file.read_text().strip() if argv_file.exists() else ""

    return run


def test_can_setup_passes_the_message_set_to_the_model(fake_busload):
    res, argv = fake_busload(0, "--dry-run", "--rate-hz", "500", "--drives", "2",
                             "--restart-ms", "50", "--txqueuelen", "16", "can1", "800000")
    assert res.returncode == 0, res.stderr
    assert argv == "-m firmware_bridge.busload --bitrate 800000 --rate-hz 500 --drives 2"
    assert res.stdout.splitlines() == [
        "ip link set can1 down",
        "ip link set can1 type can bitrate 800000 restart-ms 50",
        "ip link set can1 txqueuelen 16",
        "ip link set can1 up",
    ]


def test_can_setup_obeys_the_model_verdict(fake_busload):
    res, _ = fake_busload(1, "--dry-run")
    assert res.returncode == 1 and res.stdout == ""
    res, _ = fake_busload(2, "--dry-run")
    assert res.returncode == 2 and "bus-load model failed (exit 2)" in res.stderr
    assert res.stdout == ""


def test_can_setup_real_run_needs_the_interface(fake_busload):
    res, _ = fake_busload(0, "paradapt-absent0")
    assert res.returncode == 2
    assert "paradapt-absent0 not present" in res.stderr


@pytest.mark.parametrize(
    ("args", "text"),
    [
        (("can0", "500k"), "bitrate '500k' must be an integer in [10000, 1000000] bit/s"),
        (("can0", "2000000"), "bitrate '2000000' must be an integer in [10000, 1000000]"),
        (("--drives", "9"), "--drives '9' must be an integer in [1, 8]"),
        (("--rate-hz", "0"), "--rate-hz '0' must be an integer in [1, 10000] Hz"),
        (("can0;reboot",), "interface name 'can0;reboot' must be"),
        (("--bogus",), "unknown option --bogus"),
        (("a", "1000000", "c"), "too many arguments: c"),
    ],
)
def test_can_setup_bad_usage_exits_2(args, text):
    res = _can_setup("--dry-run", *args)
    assert res.returncode == 2
    assert text in res.stderr
    assert res.stdout == ""


def test_networkd_files_match_the_script_defaults():
    script = CAN_SETUP.read_text()

    def default(name: str) -> int:
        found = re.search(rf"^{name}=(\d+)$", script, re.MULTILINE)
        assert found, name
        return int(found[1])

    network = ini(DEPLOY / "systemd" / "80-paradapt-can.network")
    link = ini(DEPLOY / "systemd" / "80-paradapt-can.link")
    template = yaml.safe_load(TEMPLATE.read_text())["hardware"]["can"]
    assert network["Match"]["Name"] == template["channel"] == "can0"
    assert int(network["CAN"]["BitRate"]) == default("bitrate") == template["bitrate"]
    assert network["CAN"]["RestartSec"] == f"{default('restart_ms')}ms"
    assert link["Match"]["Type"] == "can"
    assert int(link["Link"]["TransmitQueueLength"]) == default("txqueuelen")


# ------------------------------------------------------------------ lab template

MEASURED = (
    "c_m", "d_m", "end_effector_mass_kg", "x_m", "y_m", "drum_radius_m",
    "torque_constant_nm_per_a", "current_limit_a", "home_length_m", "encoder_counts_per_rev",
    "watchdog_timeout_s", "left_serial", "right_serial", "serial_adapter_serial",
)


def test_every_measured_field_is_marked():
    lines = TEMPLATE.read_text().splitlines()
    for key in MEASURED:
        hits = [line for line in lines if re.match(rf"^\s*(- )?{key}:", line)]
        want = 3 if key in ("drum_radius_m", "torque_constant_nm_per_a", "current_limit_a",
                            "home_length_m") else 1
        assert len(hits) == want, key
        assert all("# MEASURE:" in line for line in hits), hits


def test_template_sample_values_are_consistent():
    robot = yaml.safe_load(TEMPLATE.read_text())["robot"]
    c, d = robot["frame"]["c_m"], robot["frame"]["d_m"]
    x, y = robot["home"]["x_m"], robot["home"]["y_m"]
    l1, l3 = math.hypot(x, y - d), math.hypot(x - c, y - d)
    l5, l7 = math.hypot(x - c, y), math.hypot(x, y)
    homes = [drive["home_length_m"] for drive in robot["drives"]]
    assert homes == pytest.approx([l1 + 2 * l3, l1 + 2 * l7, 2 * l5], abs=1e-4)
    assert [drive["node_id"] for drive in robot["drives"]] == [1, 2, 3]
    for drive in robot["drives"]:
        # the current limit produces the rated tension, not more
        tension_n = drive["current_limit_a"] * drive["torque_constant_nm_per_a"] / drive[
            "drum_radius_m"]
        assert tension_n == pytest.approx(robot["tension_max_n"])
    assert 0.002 <= robot["watchdog_timeout_s"] <= 1.0


def test_can_setup_finds_the_python_beside_the_paradapt_command(tmp_path):
    """No PARADAPT_PYTHON: the script follows the `paradapt` symlink to its virtualenv."""
    venv_bin = tmp_path / "venv" / "bin"
    venv_bin.mkdir(parents=True)
    (venv_bin / "paradapt").write_text("#!/bin/sh\n")
    (venv_bin / "python").write_text('#!/bin/sh\necho "$0 $*" > "$FAKE_ARGV"\nexit 0\n')
    for exe in ("paradapt", "python"):
        (venv_bin / exe).chmod(0o755)
    path_bin = tmp_path / "bin"
    path_bin.mkdir()
    (path_bin / "paradapt").symlink_to(venv_bin / "paradapt")
    env = {k: v for k, v in os.environ.items() if k != "PARADAPT_PYTHON"}
    env.update(PATH=f"{path_bin}:/usr/bin:/bin", FAKE_ARGV=str(tmp_path / "argv"))
    res = subprocess.run(["sh", str(CAN_SETUP), "--dry-run"], capture_output=True, text=True,
                         timeout=60, env=env, check=False)
    assert res.returncode == 0, res.stderr
    assert (tmp_path / "argv").read_text().split()[:3] == [
        str(venv_bin / "python"), "-m", "firmware_bridge.busload"]
