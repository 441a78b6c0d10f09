"""The ``hardware.cia402`` section of a lab YAML: what the ``cia402`` backend needs per drive.

Kept apart from :mod:`hal.config` (which keeps the section raw in
``HardwareConfig.cia402``) so the CiA 402 keys are one block with their own checks.
Drum radius and home length stay in ``robot.drives[i]`` (they belong to the robot,
not the drive); everything about the CANopen drive is here::

    hardware:
      backend: cia402
      can: {interface: socketcan, channel: can0, bitrate: 1000000}
      cia402:
        sync_cob_id: 0x80          # the host's SYNC (0x1005 of every drive)
        heartbeat_period_s: 0.1    # 0x1017 producer time; lost after 1.5x
        step_timeout_s: 0.5        # each step of the power state machine walk
        sdo_timeout_s: 0.3         # one SDO request
        fault_reset: false         # reset a drive found in FAULT at activation
        torque_actual: auto        # 0x6077 in the TPDO: auto (if the bus has room), true, false
        scale_tolerance: 0.01      # a drive's 0x6076/0x6091/0x608F may differ from this
                                   # file (and its vendor EDS) by this fraction, no more
        mode_timeout_s: 0.1        # how long 0x6061 may take to show mode 10
        drives:
          - node_id: 1             # CANopen node id 1..127
            eds: vendor.eds        # its EDS or DCF (default: the shipped generic one)
            rated_torque_nm: null  # checked against 0x6076 (null: 0x6076 as read, or
                                   # torque_constant_nm_per_a x rated_current_a / 0x6075)
            gear_ratio: null       # motor turns per drum turn; checked against 0x6091
            increments_per_rev: null  # per motor turn; checked against 0x608F
            max_torque_permille: null # 0x6072; null: from robot.tension_max_n

Every value is checked before anything opens; an error names the key, the value and
what is allowed (SI units: N·m, s).
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass
from importlib import resources
from typing import Any

from hal.config import HardwareConfigError

#: the generic CiA 402 servo drive dictionary the project ships (package data)
GENERIC_EDS = "paradapt-cia402-generic.eds"


def generic_eds_path() -> str:
    """Path of the shipped generic CiA 402 EDS (``hal/eds/``)."""
    return str(resources.files("hal").joinpath("eds", GENERIC_EDS))


_KEYS = {"sync_cob_id", "heartbeat_period_s", "step_timeout_s", "sdo_timeout_s", "fault_reset",
         "torque_actual", "drives", "scale_tolerance", "mode_timeout_s"}
_DRIVE_KEYS = {"node_id", "eds", "rated_torque_nm", "torque_constant_nm_per_a", "rated_current_a",
               "gear_ratio", "increments_per_rev", "max_torque_permille"}


@dataclass(frozen=True)
class Cia402DriveConfig:
    """One CANopen drive.

    Attributes:
        node_id: CANopen node id, 1..127.
        eds: path of its EDS/DCF ('' = the shipped generic one).
        rated_torque_nm: motor rated torque, N·m (None: read 0x6076, mN·m, or from
            the torque constant).
        torque_constant_nm_per_a: the motor's torque constant, N·m/A; with it (and no
            rated torque) rated torque = k_t × rated current (``rated_current_a``, else
            0x6075 in mA) — for drives whose 0x6076 is not set.
        rated_current_a: motor rated current, A (None: read 0x6075).
        gear_ratio: motor revolutions per drum revolution (None: read 0x6091).
        increments_per_rev: encoder increments per motor revolution (None: 0x608F).
        max_torque_permille: the drive's torque limit 0x6072, ‰ (None: the limit of
            ``robot.tension_max_n``, rounded down).
    """

    node_id: int
    eds: str = ""
    rated_torque_nm: float | None = None
    torque_constant_nm_per_a: float | None = None
    rated_current_a: float | None = None
    gear_ratio: float | None = None
    increments_per_rev: int | None = None
    max_torque_permille: int | None = None

    @property
    def eds_path(self) -> str:
        return self.eds or generic_eds_path()


@dataclass(frozen=True)
class Cia402Config:
    """The validated ``hardware.cia402`` section (defaults: the simulated drives')."""

    drives: tuple[Cia402DriveConfig, ...]
    sync_cob_id: int = 0x80
    heartbeat_period_s: float = 0.1
    step_timeout_s: float = 0.5
    sdo_timeout_s: float = 0.3
    fault_reset: bool = False
    torque_actual: str = "auto"
    #: largest relative difference allowed between a scale the drive reports (0x6076,
    #: 0x6091, 0x608F) and the same scale in this file or in the drive's vendor EDS
    scale_tolerance: float = 0.01
    #: how long the mode display 0x6061 may take to show the mode written to 0x6060, s
    mode_timeout_s: float = 0.1


def _err(key: str, value: object, allowed: str) -> HardwareConfigError:
    return HardwareConfigError(f"hardware.cia402.{key}={value!r}; allowed: {allowed}")


def _int(sec: Mapping[str, Any], key: str, where: str, lo: int, hi: int, default: int | None) -> Any:
    v = sec.get(key, default)
    if v is None:
        return None
    if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
        raise _err(f"{where}{key}", v, f"an integer in [{lo}, {hi}]")
    return v


def _num(sec: Mapping[str, Any], key: str, where: str, lo: float, hi: float,
         default: float | None) -> Any:
    v = sec.get(key, default)
    if v is None:
        return None
    if isinstance(v, bool) or not isinstance(v, int | float) or not lo < float(v) <= hi:
        raise _err(f"{where}{key}", v, f"a number in ({lo:g}, {hi:g}]")
    return float(v)


def parse_cia402(raw: Mapping[str, Any] | None, n_drives: int) -> Cia402Config:
    """Validate the ``hardware.cia402`` mapping for a robot with ``n_drives`` actuators.

    Raises:
        HardwareConfigError: unknown key, bad value, wrong drive count, duplicate node id,
            missing EDS file.
    """
    raw = raw or {}
    if not isinstance(raw, Mapping):
        raise HardwareConfigError(f"hardware.cia402={raw!r}; allowed: a mapping")
    unknown = sorted(set(raw) - _KEYS)
    if unknown:
        raise HardwareConfigError(f"unknown key(s) {['hardware.cia402.' + k for k in unknown]}; "
                                  f"allowed: {sorted(_KEYS)}")
    sync = _int(raw, "sync_cob_id", "", 0x01, 0x7FF, 0x80)
    hb = _num(raw, "heartbeat_period_s", "", 0.0, 65.535, 0.1)
    if hb < 0.001:
        raise _err("heartbeat_period_s", hb, "[0.001, 65.535] s (0x1017 is in ms)")
    step = _num(raw, "step_timeout_s", "", 0.0, 10.0, 0.5)
    sdo = _num(raw, "sdo_timeout_s", "", 0.0, 10.0, 0.3)
    reset = raw.get("fault_reset", False)
    if not isinstance(reset, bool):
        raise _err("fault_reset", reset, "true or false")
    tq = raw.get("torque_actual", "auto")
    tq = {True: "true", False: "false"}.get(tq, tq) if isinstance(tq, bool) else tq
    if tq not in ("auto", "true", "false"):
        raise _err("torque_actual", tq, "auto, true, false")
    tol = _num(raw, "scale_tolerance", "", 0.0, 0.1, 0.01)
    mode_to = _num(raw, "mode_timeout_s", "", 0.0, 10.0, 0.1)
    drives_raw = raw.get("drives")
    if drives_raw is None:
        drives_raw = [{"node_id": i + 1} for i in range(n_drives)]
    if not isinstance(drives_raw, list) or len(drives_raw) != n_drives:
        raise _err("drives", drives_raw, f"a list of {n_drives} drives (one per entry of "
                   "robot.drives)")
    drives = []
    seen: set[int] = set()
    for i, d in enumerate(drives_raw):
        where = f"drives[{i}]."
        if not isinstance(d, Mapping):
            raise _err(f"drives[{i}]", d, "a mapping")
        bad = sorted(set(d) - _DRIVE_KEYS)
        if bad:
            raise HardwareConfigError(f"unknown key(s) {[f'hardware.cia402.{where}{k}' for k in bad]}"
                                      f"; allowed: {sorted(_DRIVE_KEYS)}")
        node = _int(d, "node_id", where, 1, 127, i + 1)
        if node in seen:
            raise _err(f"{where}node_id", node, "a node id no other drive uses")
        seen.add(node)
        if sync == 0x80 + node or sync in (0x180 + node, 0x200 + node, 0x580 + node,
                                           0x600 + node, 0x700 + node):
            raise _err("sync_cob_id", sync, f"an id not used by node {node}'s services")
        eds = d.get("eds", "") or ""
        if not isinstance(eds, str):
            raise _err(f"{where}eds", eds, "a path to the drive's EDS or DCF file")
        if eds and not os.path.isfile(eds):
            raise _err(f"{where}eds", eds, "an existing EDS/DCF file (the drive vendor's; "
                       "empty for the shipped generic CiA 402 drive)")
        drives.append(Cia402DriveConfig(
            node_id=node, eds=eds,
            rated_torque_nm=_num(d, "rated_torque_nm", where, 0.0, 1000.0, None),
            torque_constant_nm_per_a=_num(d, "torque_constant_nm_per_a", where, 0.0, 100.0, None),
            rated_current_a=_num(d, "rated_current_a", where, 0.0, 1000.0, None),
            gear_ratio=_num(d, "gear_ratio", where, 0.0, 10_000.0, None),
            increments_per_rev=_int(d, "increments_per_rev", where, 1, 1 << 30, None),
            max_torque_permille=_int(d, "max_torque_permille", where, 1, 0xFFFF, None)))
    return Cia402Config(drives=tuple(drives), sync_cob_id=sync, heartbeat_period_s=hb,
                        step_timeout_s=step, sdo_timeout_s=sdo, fault_reset=reset,
                        torque_actual=tq, scale_tolerance=tol, mode_timeout_s=mode_to)
