"""Link checks: the CAN interface (present, up, bitrate, state), the serial port (present,
accessible, FTDI latency timer) and the message set's load on the configured link."""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from typing import Any

from paradapt.doctor.config import MAX_BUS_LOAD, WANT_LATENCY_TIMER_MS, DoctorConfig
from paradapt.doctor.drives import check_cia402_bus_load, check_odrive_bus_load
from paradapt.doctor.facts import SystemFacts
from paradapt.doctor.findings import FAIL, PASS, SKIP, WARN, Finding


def check_can(cfg: DoctorConfig, facts: SystemFacts) -> list[Finding]:
    """The CAN interface is present, up, at the configured bitrate and not bus-off."""
    name = "can-interface"
    if cfg.backend not in ("can", "cia402", "odrive"):
        return [Finding(SKIP, name, f"not used (hardware.backend = {cfg.backend})")]
    ch = cfg.can.channel
    setup = f"sudo deploy/can-setup.sh {ch} {cfg.can.bitrate}"
    if cfg.can.interface != "socketcan":
        return [
            Finding(
                WARN,
                name,
                f"interface {cfg.can.interface!r} is not SocketCAN: the doctor cannot check it",
                "check the adapter with its vendor tool",
            )
        ]
    if not facts.exists(f"/sys/class/net/{ch}"):
        return [
            Finding(
                FAIL,
                name,
                f"{ch} not present (/sys/class/net/{ch} missing)",
                "plug in the CAN adapter and check `dmesg` for its driver (gs_usb, peak_usb, "
                f"kvaser_usb); then {setup}",
            )
        ]
    ntype = facts.read_file(f"/sys/class/net/{ch}/type")
    if ntype is not None and ntype != "280":
        return [
            Finding(
                FAIL,
                name,
                f"{ch} is not a CAN device (ARPHRD type {ntype}, want 280)",
                "set hardware.can.channel to the CAN interface (`ip -br link`)",
            )
        ]
    res = facts.run_command(["ip", "-details", "-json", "link", "show", ch])
    if res is None:
        return [
            Finding(
                WARN,
                name,
                f"{ch} present; `ip` not installed, so bitrate and state are unchecked",
                "sudo apt-get install iproute2",
            )
        ]
    if res.returncode != 0:
        return [
            Finding(
                FAIL, name, f"`ip link show {ch}` failed: {res.stderr.strip()}", setup
            )
        ]
    link = json.loads(res.stdout)[0]
    out: list[Finding] = [Finding(PASS, name, f"{ch} present (txqueuelen {link.get('txqlen')})")]
    flags = link.get("flags", [])
    operstate = link.get("operstate", "?")
    if "UP" not in flags:
        out.append(Finding(FAIL, "can-up", f"{ch} is down (operstate {operstate})", setup))
    else:
        out.append(Finding(PASS, "can-up", f"{ch} up (operstate {operstate})"))
    info = (link.get("linkinfo") or {}).get("info_data") or {}
    kind = (link.get("linkinfo") or {}).get("info_kind", "?")
    bitrate = (info.get("bittiming") or {}).get("bitrate")
    if kind == "vcan":
        out.append(Finding(WARN, "can-bitrate", f"{ch} is a virtual vcan: no bitrate", ""))
    elif bitrate is None:
        out.append(
            Finding(FAIL, "can-bitrate", f"{ch}: no bit timing set (kind {kind})", setup)
        )
    elif int(bitrate) != cfg.can.bitrate:
        out.append(
            Finding(
                FAIL,
                "can-bitrate",
                f"{ch} at {bitrate} bit/s, configured {cfg.can.bitrate} bit/s",
                setup,
            )
        )
    else:
        out.append(Finding(PASS, "can-bitrate", f"{ch} at {bitrate} bit/s"))
    if kind != "vcan":
        out.append(_can_state(ch, info, setup))
    return out


def _can_state(ch: str, info: Mapping[str, Any], setup: str) -> Finding:
    state = str(info.get("state", "?"))
    restart_ms = info.get("restart_ms", 0)
    berr = info.get("berr_counter") or {}
    counters = f"tx errors {berr.get('tx', '?')}, rx errors {berr.get('rx', '?')}"
    if state == "BUS-OFF":
        return Finding(
            FAIL,
            "can-state",
            f"{ch} BUS-OFF ({counters})",
            "check termination (120 Ω at both ends), wiring and that every node uses the "
            f"same bitrate; then `sudo ip link set {ch} type can restart`",
        )
    if state == "STOPPED":
        return Finding(WARN, "can-state", f"{ch} controller STOPPED (interface down)", setup)
    if state in ("ERROR-PASSIVE", "ERROR-WARNING"):
        return Finding(
            WARN, "can-state", f"{ch} {state} ({counters})", "check termination and wiring"
        )
    if not restart_ms:
        return Finding(
            WARN,
            "can-state",
            f"{ch} {state}, but restart-ms 0: a bus-off would need a manual restart",
            setup,
        )
    return Finding(PASS, "can-state", f"{ch} {state}, restart-ms {restart_ms}")


def check_serial(cfg: DoctorConfig, facts: SystemFacts) -> list[Finding]:
    """The drives' serial port exists, is accessible, and its FTDI latency timer is 1 ms."""
    name = "serial-port"
    if cfg.backend != "serial":
        return [Finding(SKIP, name, f"not used (hardware.backend = {cfg.backend})")]
    port = cfg.serial.port
    if not facts.exists(port):
        return [
            Finding(
                FAIL,
                name,
                f"{port} not present",
                "plug in the USB-serial adapter; install deploy/udev/99-paradapt.rules with "
                "its serial number (udevadm info -a -n /dev/ttyUSB0 | grep serial) and run "
                "sudo udevadm control --reload && sudo udevadm trigger",
            )
        ]
    tty = os.path.basename(facts.realpath(port))
    out: list[Finding] = []
    if not facts.access_rw(port):
        out.append(
            Finding(
                FAIL,
                name,
                f"{port} -> /dev/{tty} present but not readable and writable by this user",
                "sudo usermod -aG dialout $USER (log in again), or run as the service user",
            )
        )
    else:
        out.append(Finding(PASS, name, f"{port} -> /dev/{tty}"))
    latency = facts.read_file(f"/sys/bus/usb-serial/devices/{tty}/latency_timer")
    lname = "serial-latency"
    if latency is None:
        out.append(
            Finding(
                WARN,
                lname,
                f"/dev/{tty} has no latency_timer (not an FTDI usb-serial adapter)",
                "check the adapter's own receive latency; FTDI adapters are known to work",
            )
        )
    elif latency.isdigit() and int(latency) <= WANT_LATENCY_TIMER_MS:
        out.append(Finding(PASS, lname, f"latency_timer {latency} ms"))
    else:
        out.append(
            Finding(
                FAIL,
                lname,
                f"latency_timer {latency} ms, want {WANT_LATENCY_TIMER_MS} ms: each reply "
                "waits that long in the adapter",
                "install deploy/udev/99-paradapt.rules (sets it at plug-in), or now: echo 1 | "
                f"sudo tee /sys/bus/usb-serial/devices/{tty}/latency_timer",
            )
        )
    return out


def check_bus_load(cfg: DoctorConfig, facts: SystemFacts) -> list[Finding]:
    """The configured message set fits the CAN bitrate or serial baud rate with margin."""
    name = "bus-load"
    if cfg.backend == "sim":
        return [Finding(SKIP, name, "not used (hardware.backend = sim)")]
    if cfg.backend == "cia402":  # the CANopen PDO set (check_cia402_bus_load)
        return check_cia402_bus_load(cfg, facts)
    if cfg.backend == "odrive":  # the CAN Simple set (check_odrive_bus_load)
        return check_odrive_bus_load(cfg, facts)
    reinstall = "reinstall paradapt (pip install -e .): firmware_bridge.busload is missing"
    # one verdict for both links: the load (and its description) differs, the rule does not
    try:
        if cfg.backend == "serial":
            sload = facts.serial_link_load(cfg.rate_hz, cfg.n_drives, cfg.serial.baudrate)
            what = (
                f"{cfg.n_drives} drives at {cfg.rate_hz:g} Hz on {cfg.serial.baudrate} baud: "
                f"{sload.to_firmware:.0%} to the drives, {sload.from_firmware:.0%} back"
            )
            worst, knob = float(sload.worst), "hardware.serial.baudrate"
        else:
            load = facts.message_set_load(cfg.rate_hz, cfg.n_drives, cfg.can.bitrate)
            what = (
                f"{cfg.n_drives} drives at {cfg.rate_hz:g} Hz on {cfg.can.bitrate} bit/s: "
                f"{load.nominal:.0%} nominal, {load.worst_case:.0%} worst case, "
                f"{load.frames_per_s:g} frames/s"
            )
            worst, knob = float(load.worst_case), "hardware.can.bitrate"
    except ImportError as exc:
        return [Finding(FAIL, name, f"bus-load model unavailable ({exc})", reinstall)]
    if worst > MAX_BUS_LOAD:
        return [
            Finding(
                FAIL,
                name,
                f"{what} > {MAX_BUS_LOAD:.0%} allowed",
                f"set {knob} to 1000000 (drives and adapter), or lower hardware.rate_hz",
            )
        ]
    return [Finding(PASS, name, f"{what} <= {MAX_BUS_LOAD:.0%}")]
