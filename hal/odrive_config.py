"""The ``hardware.odrive`` section of a lab YAML: what the ``odrive`` backend needs per axis.

Kept apart from :mod:`hal.config` (which keeps the section raw in
``HardwareConfig.odrive``), as the CiA 402 keys are (:mod:`hal.cia402_config`). Drum
radius, torque constant at the drum, current limit and home length stay in
``robot.drives[i]``; everything about the ODrive is here::

    hardware:
      backend: odrive
      can: {interface: socketcan, channel: can0, bitrate: 1000000}
      odrive:
        firmware: "0.6"            # major.minor Get_Version must report (the endpoint
                                   # ids below belong to that firmware)
        heartbeat_period_s: 0.1    # axis.config.can.heartbeat_msg_rate_ms; lost after 1.5x
        error_period_s: 0          # cyclic Get_Error (active errors, disarm reason); 0: off
        bus_vi_period_s: 1.0       # cyclic Get_Bus_Voltage_Current; 0: off
        step_timeout_s: 1.0        # each step of the state walk (IDLE -> CLOSED_LOOP_CONTROL)
        sdo_timeout_s: 0.1         # one endpoint read (RxSdo -> TxSdo)
        endpoints:                 # endpoint ids from the firmware's flat_endpoints.json
          axis0.config.motor.torque_constant: 123
          ...                      # every name of ENDPOINT_NAMES
        drives:
          - node_id: 0             # axis.config.can.node_id, 0..62
            gear_ratio: 1.0        # motor turns per drum turn

Why these defaults: at 1 kHz three axes' Set_Input_Torque and encoder estimates alone load
a 1 Mbit/s bus 69.0 % worst case (:func:`hal.odrive_codec.message_set_load`), so the
heartbeat stays at the ODrive's own 100 ms, Get_Error is off (the heartbeat carries the
axis error; the disarm reason is requested once when a fault is seen) and the bus
voltage comes once a second: 69.4 %, within the 70 % budget. An axis that disarms is
therefore seen within one heartbeat period (<= 100 ms); with fewer axes or a lower
rate, a shorter heartbeat fits (``paradapt bench --only odrive``).

The endpoint ids differ between firmware releases (they are generated with each
build's ``flat_endpoints.json``). The backend does not guess them: on a real bus
(any interface but ``virtual``) every name must be given; without ``endpoints`` the
ids of the simulated ODrive (:data:`SIM_ENDPOINTS`) are used, which only it knows.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from hal.config import HardwareConfigError
from hal.odrive_codec import MAX_NODE_ID

#: the endpoints the backend reads or writes, name → value type
ENDPOINT_NAMES: dict[str, str] = {
    "axis0.config.motor.torque_constant": "float",  # N·m/A at the motor
    "axis0.config.motor.current_soft_max": "float",  # A
    "axis0.config.torque_soft_max": "float",  # N·m at the motor
    "axis0.config.watchdog_timeout": "float",  # s
    "axis0.config.enable_watchdog": "bool",
    "axis0.config.can.heartbeat_msg_rate_ms": "uint32",
    "axis0.config.can.encoder_msg_rate_ms": "uint32",
    "axis0.config.can.error_msg_rate_ms": "uint32",
    "axis0.config.can.bus_voltage_msg_rate_ms": "uint32",
    "axis0.controller.config.control_mode": "uint8",
    "axis0.controller.config.input_mode": "uint8",
}
#: ids the *simulated* ODrive answers to (not any firmware's: see the module docstring)
SIM_ENDPOINTS: dict[str, int] = {name: 0x100 + i for i, name in enumerate(ENDPOINT_NAMES)}

_KEYS = {"firmware", "heartbeat_period_s", "error_period_s", "bus_vi_period_s", "step_timeout_s",
         "sdo_timeout_s", "endpoints", "drives"}
_DRIVE_KEYS = {"node_id", "gear_ratio"}


@dataclass(frozen=True)
class OdriveAxisConfig:
    """One ODrive axis (one drum).

    Attributes:
        node_id: CAN Simple node id, 0..62.
        gear_ratio: motor turns per drum turn (> 0; 1: direct drive).
    """

    node_id: int
    gear_ratio: float = 1.0


@dataclass(frozen=True)
class OdriveConfig:
    """The ``hardware.odrive`` section, validated (see the module docstring for the keys)."""

    drives: tuple[OdriveAxisConfig, ...]
    firmware: str = "0.6"
    heartbeat_period_s: float = 0.1
    error_period_s: float = 0.0
    bus_vi_period_s: float = 1.0
    step_timeout_s: float = 1.0
    sdo_timeout_s: float = 0.1
    endpoints: dict[str, int] = field(default_factory=lambda: dict(SIM_ENDPOINTS))
    endpoints_given: bool = False

    @property
    def firmware_major_minor(self) -> tuple[int, int]:
        major, minor = self.firmware.split(".")
        return int(major), int(minor)


def _err(key: str, value: object, allowed: str) -> HardwareConfigError:
    return HardwareConfigError(f"hardware.odrive.{key}={value!r}; allowed: {allowed}")


def _period(sec: Mapping[str, Any], key: str, default: float, lo: float, hi: float,
            zero_ok: bool = False) -> float:
    v = sec.get(key, default)
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise _err(key, v, f"a number of seconds in [{lo:g}, {hi:g}]" + (" or 0 (off)" if zero_ok else ""))
    v = float(v)
    if zero_ok and v == 0.0:
        return 0.0
    if not lo <= v <= hi:
        raise _err(key, v, f"[{lo:g}, {hi:g}] s" + (" or 0 (off)" if zero_ok else ""))
    if abs(v * 1000 - round(v * 1000)) > 1e-9:
        raise _err(key, v, "whole milliseconds (the ODrive's *_msg_rate_ms)")
    return v


def parse_odrive(section: Mapping[str, Any] | None, n_drives: int) -> OdriveConfig:
    """The validated ``hardware.odrive`` section for ``n_drives`` axes (defaults: node ids
    0..n-1, gear 1, the simulated ODrive's endpoint ids).

    Raises:
        HardwareConfigError: unknown key, bad value (named, with the allowed range).
    """
    sec = dict(section or {})
    unknown = sorted(set(sec) - _KEYS)
    if unknown:
        raise HardwareConfigError(f"hardware.odrive: unknown key(s) {unknown}; allowed: "
                                  f"{', '.join(sorted(_KEYS))}")
    fw = str(sec.get("firmware", "0.6"))
    parts = fw.split(".")
    if len(parts) != 2 or not all(p.isdigit() for p in parts):
        raise _err("firmware", fw, "'MAJOR.MINOR', e.g. '0.6'")
    if (int(parts[0]), int(parts[1])) < (0, 6):
        raise _err("firmware", fw, ">= 0.6 (firmware 0.5 has no endpoint access over CAN, so the "
                   "torque constant and limits cannot be read back)")
    hb = _period(sec, "heartbeat_period_s", 0.1, 0.001, 1.0)
    er = _period(sec, "error_period_s", 0.0, 0.001, 1.0, zero_ok=True)
    vi = _period(sec, "bus_vi_period_s", 1.0, 0.001, 10.0, zero_ok=True)
    step = sec.get("step_timeout_s", 1.0)
    if isinstance(step, bool) or not isinstance(step, int | float) or not 0.01 <= step <= 30:
        raise _err("step_timeout_s", step, "[0.01, 30] s")
    sdo = sec.get("sdo_timeout_s", 0.1)
    if isinstance(sdo, bool) or not isinstance(sdo, int | float) or not 0.001 <= sdo <= 5:
        raise _err("sdo_timeout_s", sdo, "[0.001, 5] s")
    eps_raw = sec.get("endpoints")
    endpoints = dict(SIM_ENDPOINTS)
    given = eps_raw is not None
    if given:
        if not isinstance(eps_raw, Mapping):
            raise _err("endpoints", eps_raw, "a mapping endpoint name -> id")
        bad = sorted(set(eps_raw) - set(ENDPOINT_NAMES))
        missing = sorted(set(ENDPOINT_NAMES) - set(eps_raw))
        if bad:
            raise HardwareConfigError(f"hardware.odrive.endpoints: unknown name(s) {bad}; allowed: "
                                      f"{', '.join(ENDPOINT_NAMES)}")
        if missing:
            raise HardwareConfigError(f"hardware.odrive.endpoints: missing {missing} (every name "
                                      "is needed; take the ids from flat_endpoints.json of the "
                                      "installed firmware)")
        for name, ep in eps_raw.items():
            if isinstance(ep, bool) or not isinstance(ep, int) or not 0 < ep <= 0xFFFF:
                raise _err(f"endpoints.{name}", ep, "an endpoint id 1..65535")
        endpoints = {str(k): int(v) for k, v in eps_raw.items()}
    drives_raw = sec.get("drives")
    if drives_raw is None:
        drives_raw = [{"node_id": i} for i in range(n_drives)]
    if not isinstance(drives_raw, list) or len(drives_raw) != n_drives:
        raise _err("drives", drives_raw, f"a list of {n_drives} axes (one per robot.drives entry)")
    drives = []
    for i, d in enumerate(drives_raw):
        if not isinstance(d, Mapping):
            raise _err(f"drives[{i}]", d, "a mapping")
        unknown = sorted(set(d) - _DRIVE_KEYS)
        if unknown:
            raise HardwareConfigError(f"hardware.odrive.drives[{i}]: unknown key(s) {unknown}; "
                                      f"allowed: {', '.join(sorted(_DRIVE_KEYS))}")
        nid = d.get("node_id", i)
        if isinstance(nid, bool) or not isinstance(nid, int) or not 0 <= nid <= MAX_NODE_ID:
            raise _err(f"drives[{i}].node_id", nid, f"0..{MAX_NODE_ID}")
        gear = d.get("gear_ratio", 1.0)
        if isinstance(gear, bool) or not isinstance(gear, int | float) or not 0.01 <= gear <= 1000:
            raise _err(f"drives[{i}].gear_ratio", gear, "[0.01, 1000] motor turns per drum turn")
        drives.append(OdriveAxisConfig(int(nid), float(gear)))
    ids = [d.node_id for d in drives]
    if len(set(ids)) != len(ids):
        raise _err("drives[].node_id", ids, "distinct node ids")
    return OdriveConfig(tuple(drives), fw, hb, er, vi, float(step), float(sdo), endpoints, given)
