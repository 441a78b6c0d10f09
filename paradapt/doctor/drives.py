"""Commercial drive checks: the CiA 402 and ODrive nodes answer and agree with the
configuration, and their message sets fit the CAN bitrate (each check silent, no line,
for the other backends)."""

from __future__ import annotations

from paradapt.doctor.config import MAX_BUS_LOAD, DoctorConfig
from paradapt.doctor.facts import SystemFacts
from paradapt.doctor.findings import FAIL, PASS, Finding


def check_cia402_drives(cfg: DoctorConfig, facts: SystemFacts) -> list[Finding]:
    """Each configured CiA 402 node answers an SDO read of 0x1018, its EDS matches the
    identity, mode 10 and the PDO mapping can be set (one line per node)."""
    name = "cia402-drives"
    if cfg.backend != "cia402":
        return []  # no line at all: the other backends' reports stay as they were
    from hal.config import HardwareConfigError

    out = []
    try:
        probed = facts.cia402_probe(cfg.source)
    except HardwareConfigError as exc:  # the validator ``run`` uses, its message
        return [Finding(FAIL, name, str(exc), "fix hardware.cia402 in the --config file "
                        "(paradapt run refuses the same file with this message)")]
    for ok, node, text in probed:
        if ok:
            out.append(Finding(PASS, name, f"node {node}: {text}"))
        elif node == 0:  # the bus itself
            out.append(Finding(FAIL, name, text, "set up the CAN interface first: section 4a "
                               "of deploy/README.md (sudo deploy/can-setup.sh)"))
        else:
            out.append(Finding(FAIL, name, text,
                               "check power, node id and bitrate in the drive's vendor tool; "
                               "the EDS in hardware.cia402.drives[].eds; see deploy/README.md, "
                               "'Commercial CANopen drives'"))
    return out


def check_cia402_bus_load(cfg: DoctorConfig, facts: SystemFacts) -> list[Finding]:
    """SYNC + RPDOs + TPDOs (+ heartbeats) fit the CAN bitrate within the budget."""
    from hal.cia402_codec import max_rate_hz, pdo_set_load

    name = "bus-load"
    load6 = pdo_set_load(cfg.rate_hz, cfg.n_drives, cfg.can.bitrate, tpdo_bytes=6)
    load8 = pdo_set_load(cfg.rate_hz, cfg.n_drives, cfg.can.bitrate, tpdo_bytes=8)
    what = (f"CiA 402 PDO set, {cfg.n_drives} drives at {cfg.rate_hz:g} Hz on {cfg.can.bitrate} "
            f"bit/s: {load6.worst_case:.1%} worst case with 6-byte TPDOs, {load8.worst_case:.1%} "
            f"with torque actual (8 bytes)")
    if load6.worst_case > MAX_BUS_LOAD:
        top = max_rate_hz(cfg.n_drives, cfg.can.bitrate, MAX_BUS_LOAD, tpdo_bytes=6)
        return [Finding(FAIL, name, f"{what} > {MAX_BUS_LOAD:.0%} allowed",
                        f"set hardware.can.bitrate to 1000000, or hardware.rate_hz <= {top:g}")]
    note = "" if load8.worst_case <= MAX_BUS_LOAD else "; torque actual left out of the TPDO"
    return [Finding(PASS, name, f"{what} <= {MAX_BUS_LOAD:.0%}{note}")]


def check_odrive_drives(cfg: DoctorConfig, facts: SystemFacts) -> list[Finding]:
    """Each configured ODrive axis answers Get_Version, has no active error, and its torque
    constant and limits agree with the configuration (one line per axis; nothing armed)."""
    name = "odrive-drives"
    if cfg.backend != "odrive":
        return []  # no line at all: the other backends' reports stay as they were
    out = []
    for ok, node, text in facts.odrive_probe(cfg.source):
        if ok:
            out.append(Finding(PASS, name, f"node {node}: {text}"))
        elif node < 0:  # the bus itself
            out.append(Finding(FAIL, name, text, "set up the CAN interface first: section 4a "
                               "of deploy/README.md (sudo deploy/can-setup.sh)"))
        else:
            out.append(Finding(FAIL, name, text,
                               "check power, axis.config.can.node_id and the bitrate in "
                               "odrivetool; the values named against robot.drives and "
                               "hardware.odrive (docs/hardware/odrive.md)"))
    return out


def check_odrive_bus_load(cfg: DoctorConfig, facts: SystemFacts) -> list[Finding]:
    """Set_Input_Torque + estimates per period, heartbeat, Get_Error and bus V/I fit the CAN
    bitrate within the budget."""
    from hal.odrive_codec import max_rate_hz, message_set_load

    name = "bus-load"
    _hw, ocfg = facts.odrive_config(cfg.source)
    periods = {"heartbeat_period_s": ocfg.heartbeat_period_s,
               "error_period_s": ocfg.error_period_s, "bus_vi_period_s": ocfg.bus_vi_period_s}
    load = message_set_load(cfg.rate_hz, cfg.n_drives, cfg.can.bitrate, **periods)
    what = (f"ODrive CAN Simple set, {cfg.n_drives} axes at {cfg.rate_hz:g} Hz on "
            f"{cfg.can.bitrate} bit/s: {load.worst_case:.1%} worst case, {load.nominal:.1%} nominal")
    if load.worst_case > MAX_BUS_LOAD:
        from hal.odrive_codec import streamable_rate_hz

        top = streamable_rate_hz(max_rate_hz(cfg.n_drives, cfg.can.bitrate, MAX_BUS_LOAD, **periods))
        return [Finding(FAIL, name, f"{what} > {MAX_BUS_LOAD:.0%} allowed",
                        f"set hardware.can.bitrate to 1000000, lengthen hardware.odrive's "
                        f"heartbeat/error periods, or hardware.rate_hz <= {top:.6g} (1000 / n Hz)")]
    return [Finding(PASS, name, f"{what} <= {MAX_BUS_LOAD:.0%}")]
