"""Typed hardware configuration: the ``hardware:`` and ``robot:`` sections of a lab YAML.

The file format is deploy/kamal-lab.yaml's (see deploy/README.md). Everything is
validated before any hardware is touched: an unknown key, a value outside its range,
a bitrate or baud rate the message set cannot fit (:mod:`firmware_bridge.busload`)
and a current limit or tension limit above the drive rating are refused with a
:class:`HardwareConfigError` naming the key, the value and what is allowed.
SI units everywhere (m, N, A, N·m/A, s, Hz, bit/s).
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from firmware_bridge import busload
from firmware_bridge.codec import MAX_NODES, RATED_TENSION_N
from hal.errors import ConfigureError
from hal.yamlfile import YamlFileError, load_file


class HardwareConfigError(ConfigureError, ValueError):
    """A hardware configuration value is unknown or out of range (nothing was opened)."""


_HARDWARE_KEYS = {"backend", "rate_hz", "can", "serial", "cameras", "calibration", "loop"}
_LOOP_KEYS = {"cpu", "priority", "route_workqueues", "spin_us"}
_CAN_KEYS = {"interface", "channel", "bitrate", "options"}
_SERIAL_KEYS = {"port", "baudrate"}
_CAMERA_KEYS = {"left", "right", "width", "height", "fps"}
_ROBOT_KEYS = {"model", "frame", "end_effector_mass_kg", "home", "drives",
               "encoder_counts_per_rev", "tension_min_n", "tension_max_n",
               "watchdog_timeout_s", "cameras", "serial_adapter_serial"}
_DRIVE_KEYS = {"node_id", "drum_radius_m", "torque_constant_nm_per_a", "current_limit_a",
               "home_length_m", "direction", "friction_coulomb_n", "friction_viscous_n_s_per_m",
               "reflected_inertia_kg"}
#: the drive train's identified values a drive may carry (key -> (max, unit)); the laws
#: named *_friction start their estimates there (paradapt/friction.py)
DRIVE_TRAIN_KEYS = {"friction_coulomb_n": (1e4, "N at the cable"),
                    "friction_viscous_n_s_per_m": (1e5, "N·s/m at the cable"),
                    "reflected_inertia_kg": (1e4, "kg at the cable (J/r² of the winch)")}
_TOP_KEYS = {"hardware", "robot"}
_HOME_KEYS = {"x_m", "y_m"}
_ROBOT_CAMERA_KEYS = {"left_serial", "right_serial"}
# --- cia402 backend: hardware.cia402 is kept raw here and typed by hal.cia402_config ---
_HARDWARE_KEYS = _HARDWARE_KEYS | {"cia402"}
# --- odrive backend: hardware.odrive is kept raw here and typed by hal.odrive_config ---
_HARDWARE_KEYS = _HARDWARE_KEYS | {"odrive"}


@dataclass(frozen=True)
class DriveConfig:
    """One motor drive.

    Attributes:
        node_id: protocol node (drive index + 1).
        drum_radius_m: cable drum radius, m.
        torque_constant_nm_per_a: torque constant at the drum, N·m/A.
        current_limit_a: the drive's own current limit, A (its tension ≤ the rating).
        home_length_m: actuator length at the homing pose, m (None: from the model).
        drive_train: the drive train's identified values, by key of
            :data:`DRIVE_TRAIN_KEYS` (``friction_coulomb_n``, ``friction_viscous_n_s_per_m``,
            ``reflected_inertia_kg``; absent: not given): the nominal values the laws named
            ``*_friction`` start from.
        direction: +1 or -1, the sense of this winch: +1 when a positive effort winds
            the cable in and the encoder count grows as the cable pays out (the
            project's convention), -1 for a winch mounted the other way. The host
            applies it (CiA 402: 0x607E where the drive has it; docs/hardware/drive-checks.md).
    """

    node_id: int
    drum_radius_m: float = 0.03
    torque_constant_nm_per_a: float = 0.3
    current_limit_a: float = 8.0
    home_length_m: float | None = None
    direction: int = 1
    drive_train: tuple[tuple[str, float], ...] = ()

    @property
    def current_limit_ma(self) -> int:
        """The current limit in wire units (mA)."""
        return int(round(self.current_limit_a * 1000.0))


@dataclass(frozen=True)
class HardwareConfig:
    """Validated hardware configuration (defaults: the simulated firmware's).

    Attributes:
        backend: "sim" | "can" | "serial".
        rate_hz: control rate, Hz.
        can_interface, can_channel, can_bitrate: python-can bus.
        can_options: further keyword arguments of python-can's ``Bus`` constructor
            (``hardware.can.options``: e.g. ``port`` of ``udp_multicast``, ``index`` of a
            PCAN/Kvaser device); string keys, scalar values.
        serial_port, serial_baudrate: pyserial device path or URL, baud.
        cameras: the camera keys (left, right, width, height, fps) plus calibration.
        drives: one per actuator.
        encoder_counts_per_rev: counts per drum turn (ppr × 4).
        tension_min_n, tension_max_n: tension limits, N (max ≤ 80 N rating).
        watchdog_timeout_s: drive watchdog, s (0.002 … 1.0).
        home_x_m: homing pose, m (None: the scenario's start).
        loop_cpu: CPU the control loop is pinned to (``hardware.loop.cpu``; None: the
            loop keeps the affinity it has, except with a simulated firmware, which
            shares one CPU with the loop — see :func:`hal.backends.sim_firmware_cpu`).
        loop_priority: SCHED_FIFO priority of the loop (``hardware.loop.priority``).
        loop_spin_us: how long before each deadline the loop stops sleeping and spins on
            the clock, µs (``hardware.loop.spin_us``, 0 … half the period; None: 200 µs, or
            :data:`hal.backends.SHARED_CPU_SPIN_S` when simulated devices share the loop's
            CPU — see :func:`hal.backends.clock_for`).
        route_workqueues: route the kernel's unbound work queues (which carry a tty's
            bytes) to the loop's CPU for the run and give the mask back after
            (``hardware.loop.route_workqueues``, default false). It writes the
            system-wide ``/sys/devices/virtual/workqueue/cpumask`` (root only): an
            explicit opt-in for the lab PC's serial adapter, never for a simulation
            (``hal.backends.serial``; ``deploy/route-workqueues.sh`` does it at boot).
    """

    backend: str = "can"
    rate_hz: float = 1000.0
    can_interface: str = "socketcan"
    can_channel: str = "paradapt"
    can_bitrate: int = 1_000_000
    can_options: dict[str, Any] = field(default_factory=dict)
    serial_port: str = ""
    serial_baudrate: int = 1_000_000
    cameras: dict[str, Any] = field(default_factory=dict)
    # --- cia402 backend: the raw ``hardware.cia402`` section; typed and validated by
    # hal.cia402_config.parse_cia402 (the CANopen drive keys live there) ---
    cia402: dict[str, Any] = field(default_factory=dict)
    # --- odrive backend: the raw ``hardware.odrive`` section (hal.odrive_config) ---
    odrive: dict[str, Any] = field(default_factory=dict)
    drives: tuple[DriveConfig, ...] = (DriveConfig(1), DriveConfig(2), DriveConfig(3))
    encoder_counts_per_rev: int = 120_000
    tension_min_n: float = 0.0
    tension_max_n: float = RATED_TENSION_N
    watchdog_timeout_s: float = 0.020
    home_x_m: tuple[float, ...] | None = None
    loop_cpu: int | None = None
    loop_priority: int = 80
    loop_spin_us: float | None = None
    route_workqueues: bool = False
    source: str = ""

    @property
    def n_drives(self) -> int:
        return len(self.drives)

    def check_transport(self, transport: str) -> None:
        """Refuse a rate the message set cannot fit on ``transport`` (before opening it)."""
        try:
            if transport == "can":
                busload.check_can_fits(self.rate_hz, self.n_drives, self.can_bitrate)
            elif transport == "serial":
                busload.check_serial_fits(self.rate_hz, self.n_drives, self.serial_baudrate)
        except ValueError as exc:
            key = "hardware.can.bitrate" if transport == "can" else "hardware.serial.baudrate"
            raise HardwareConfigError(f"{key}: {exc}") from None


def _err(key: str, value: object, allowed: str) -> HardwareConfigError:
    return HardwareConfigError(f"{key}={value!r} in the hardware configuration; allowed: {allowed}")


def _check_keys(section: Mapping[str, Any], allowed: set[str], where: str) -> None:
    if not isinstance(section, Mapping):
        raise _err(where, section, "a mapping")
    unknown = sorted(set(section) - allowed, key=str)
    if unknown:
        raise HardwareConfigError(f"unknown key(s) {[f'{where}.{k}' if where else k for k in unknown]}"
                                  f"; allowed in {where or 'the top level'}: {sorted(allowed)}")


def _num(sec: Mapping[str, Any], key: str, where: str, default: float, lo: float, hi: float,
         *, lo_open: bool = False) -> float:
    value = sec.get(key, default)
    name = f"{where}.{key}"
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise _err(name, value, f"a number in {'(' if lo_open else '['}{lo:g}, {hi:g}]")
    v = float(value)
    ok = math.isfinite(v) and (v > lo if lo_open else v >= lo) and v <= hi
    if not ok:
        raise _err(name, value, f"{'(' if lo_open else '['}{lo:g}, {hi:g}]")
    return v


def _int(sec: Mapping[str, Any], key: str, where: str, default: int, lo: int, hi: int) -> int:
    value = sec.get(key, default)
    if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
        raise _err(f"{where}.{key}", value, f"an integer in [{lo}, {hi}]")
    return value


def _str(sec: Mapping[str, Any], key: str, where: str, default: str) -> str:
    value = sec.get(key, default)
    if not isinstance(value, str):
        raise _err(f"{where}.{key}", value, "a string")
    return value


def parse_config(data: Mapping[str, Any] | None, source: str = "") -> HardwareConfig:
    """Validate a configuration mapping (the parsed YAML).

    Raises:
        HardwareConfigError: unknown key, value outside its range, message set that
            does not fit the configured bitrate, a limit above the drive rating.
    """
    if data is None:
        data = {}
    if not isinstance(data, Mapping):
        raise HardwareConfigError(
            f"{source or 'the hardware configuration'}: the top level is a "
            f"{type(data).__name__} ({_short(data)}); expected a mapping with the sections "
            f"{sorted(_TOP_KEYS)}")
    _check_keys(data, _TOP_KEYS, "")
    hw = data.get("hardware") or {}
    rb = data.get("robot") or {}
    _check_keys(hw, _HARDWARE_KEYS, "hardware")
    _check_keys(rb, _ROBOT_KEYS, "robot")
    backend = _str(hw, "backend", "hardware", "can")
    if backend not in ("sim", "can", "serial", "cia402", "odrive"):
        raise _err("hardware.backend", backend, "sim, can, serial, cia402, odrive")
    rate = _num(hw, "rate_hz", "hardware", 1000.0, 0.0, 10_000.0, lo_open=True)
    can_sec = hw.get("can") or {}
    ser_sec = hw.get("serial") or {}
    cam_sec = hw.get("cameras") or {}
    _check_keys(can_sec, _CAN_KEYS, "hardware.can")
    _check_keys(ser_sec, _SERIAL_KEYS, "hardware.serial")
    _check_keys(cam_sec, _CAMERA_KEYS, "hardware.cameras")
    bitrate = _int(can_sec, "bitrate", "hardware.can", 1_000_000, 10_000, 1_000_000)
    baud = _int(ser_sec, "baudrate", "hardware.serial", 1_000_000, 1200, 20_000_000)
    loop_sec = hw.get("loop") or {}
    _check_keys(loop_sec, _LOOP_KEYS, "hardware.loop")
    n_cpu = os.cpu_count() or 1
    loop_cpu = loop_sec.get("cpu")
    if loop_cpu is not None:
        loop_cpu = _int(loop_sec, "cpu", "hardware.loop", 0, 0, n_cpu - 1)
    # 99 is left to the kernel's own threads (watchdogs, migration)
    loop_prio = _int(loop_sec, "priority", "hardware.loop", 80, 1, 98)
    spin_us = loop_sec.get("spin_us")
    if spin_us is not None:
        half_us = 0.5e6 / rate
        if (isinstance(spin_us, bool) or not isinstance(spin_us, int | float)
                or not 0.0 <= float(spin_us) <= half_us):
            raise _err("hardware.loop.spin_us", spin_us,
                       f"a number of µs in [0, {half_us:g}] (at most half the loop's period)")
        spin_us = float(spin_us)
    route_wq = loop_sec.get("route_workqueues", False)
    if not isinstance(route_wq, bool):
        raise _err("hardware.loop.route_workqueues", route_wq, "true or false")
    cameras = _cameras(cam_sec)
    if "calibration" in hw:
        cameras["calibration"] = _name(hw, "calibration", "hardware", "")

    drives_raw = rb.get("drives")
    if drives_raw is None:
        drives_raw = [{"node_id": i + 1} for i in range(3)]
    if not isinstance(drives_raw, list) or not 1 <= len(drives_raw) <= MAX_NODES:
        raise _err("robot.drives", drives_raw, f"a list of 1 to {MAX_NODES} drives")
    t_max = _num(rb, "tension_max_n", "robot", RATED_TENSION_N, 0.0, RATED_TENSION_N,
                 lo_open=True)
    t_min = _num(rb, "tension_min_n", "robot", 0.0, 0.0, t_max)
    drives = []
    for i, d in enumerate(drives_raw):
        where = f"robot.drives[{i}]"
        _check_keys(d, _DRIVE_KEYS, where)
        node = _int(d, "node_id", where, i + 1, i + 1, i + 1)
        r = _num(d, "drum_radius_m", where, 0.03, 0.0, 1.0, lo_open=True)
        kt = _num(d, "torque_constant_nm_per_a", where, 0.3, 0.0, 100.0, lo_open=True)
        # the drive's own limit may not allow more tension than the motor's rating
        max_a = RATED_TENSION_N * r / kt
        lim = _num(d, "current_limit_a", where, min(8.0, max_a), 0.0, 32.767, lo_open=True)
        if lim > max_a * (1 + 1e-9):
            raise HardwareConfigError(
                f"{where}.current_limit_a={lim!r} A is {lim * kt / r:.1f} N of cable tension, above "
                f"the {RATED_TENSION_N:g} N drive rating; allowed: <= {max_a:.4g} A with "
                f"drum_radius_m={r:g}, torque_constant_nm_per_a={kt:g}")
        home = d.get("home_length_m")
        if home is not None:
            home = _num(d, "home_length_m", where, 0.0, 0.0, 1000.0, lo_open=True)
        direction = d.get("direction", 1)
        if isinstance(direction, bool) or direction not in (1, -1):
            raise _err(f"{where}.direction", direction, "1 or -1 (the winch's sense)")
        train = tuple((key, _num(d, key, where, 0.0, 0.0, hi))
                      for key, (hi, _unit) in DRIVE_TRAIN_KEYS.items() if key in d)
        drives.append(DriveConfig(node, r, kt, lim, home, int(direction), train))
    for key in DRIVE_TRAIN_KEYS:  # a drive-train value for every drive or for none
        given = [i for i, d in enumerate(drives) if key in dict(d.drive_train)]
        if given and len(given) != len(drives):
            missing = next(i for i in range(len(drives)) if i not in given)
            raise HardwareConfigError(
                f"robot.drives[{missing}].{key} is missing while robot.drives[{given[0]}] has "
                f"it; allowed: {key} on every drive or on none")
    cpr = _int(rb, "encoder_counts_per_rev", "robot", 120_000, 4, 1 << 30)
    if cpr % 4:
        raise _err("robot.encoder_counts_per_rev", cpr, "a positive multiple of 4 (pulses per "
                   "revolution × 4 quadrature edges; e.g. 120000 for 30 000 ppr)")
    _robot_description(rb)
    wd = _num(rb, "watchdog_timeout_s", "robot", 0.020, 0.002, 1.0)
    home_sec = rb.get("home")
    home_x: tuple[float, ...] | None = None
    if home_sec is not None:
        _check_keys(home_sec, _HOME_KEYS, "robot.home")
        home_x = (_num(home_sec, "x_m", "robot.home", 0.0, -100.0, 100.0),
                  _num(home_sec, "y_m", "robot.home", 0.0, -100.0, 100.0))
    cfg = HardwareConfig(
        backend=backend, rate_hz=rate,
        can_interface=_name(can_sec, "interface", "hardware.can", "socketcan"),
        can_channel=_name(can_sec, "channel", "hardware.can", "paradapt"), can_bitrate=bitrate,
        can_options=can_options(can_sec.get("options")),
        serial_port=_name(ser_sec, "port", "hardware.serial", ""), serial_baudrate=baud,
        cameras=cameras, drives=tuple(drives), encoder_counts_per_rev=cpr,
        cia402=_cia402_section(hw),
        odrive=_odrive_section(hw),
        tension_min_n=t_min, tension_max_n=t_max, watchdog_timeout_s=wd, home_x_m=home_x,
        loop_cpu=loop_cpu, loop_priority=loop_prio, loop_spin_us=spin_us,
        route_workqueues=route_wq,
        source=source)
    return cfg


#: python-can's own Bus arguments that have their key in hardware.can (not in options)
_CAN_OWN = ("interface", "channel", "bitrate", "bustype", "context", "config_context")


def can_options(raw: Any) -> dict[str, Any]:
    """``hardware.can.options``: extra keyword arguments of python-can's ``can.Bus``.

    Python-can reads its own defaults from ``~/.canrc`` / ``can.ini`` (and ``CAN_*``
    environment variables) only for what the call leaves out; these options are given
    in the call, so they win (docs/hardware/drive-checks.md).

    Raises:
        HardwareConfigError: not a mapping, a key that is not a string (or one with
            its own key: interface, channel, bitrate), a value that is not a scalar.
    """
    if raw is None:
        return {}
    if not isinstance(raw, Mapping):
        raise _err("hardware.can.options", raw, "a mapping of python-can Bus arguments "
                   "(e.g. {port: 43113} for udp_multicast, {index: 1})")
    out: dict[str, Any] = {}
    for key, value in raw.items():
        if not isinstance(key, str) or not key.isidentifier():
            raise _err(f"hardware.can.options[{key!r}]", value, "a key that is a python-can "
                       "Bus argument name (a string)")
        if key in _CAN_OWN:
            raise _err(f"hardware.can.options.{key}", value, f"not {key!r}: it has its own key "
                       f"(hardware.can.{'interface' if key == 'bustype' else key})"
                       if key in ("interface", "channel", "bitrate", "bustype")
                       else "a Bus argument other than python-can's configuration context")
        if value is not None and not isinstance(value, bool | int | float | str):
            raise _err(f"hardware.can.options.{key}", value, "a scalar (number, string, "
                       "true/false or null)")
        if isinstance(value, float) and not math.isfinite(value):
            raise _err(f"hardware.can.options.{key}", value, "a finite number")
        out[key] = value
    return out


def _cia402_section(hw: Mapping[str, Any]) -> dict[str, Any]:
    """``hardware.cia402`` as given (checked by :func:`hal.cia402_config.parse_cia402`)."""
    sec = hw.get("cia402") or {}
    if not isinstance(sec, Mapping):
        raise _err("hardware.cia402", sec, "a mapping")
    return dict(sec)


def _odrive_section(hw: Mapping[str, Any]) -> dict[str, Any]:
    """``hardware.odrive`` as given (checked by :func:`hal.odrive_config.parse_odrive`)."""
    sec = hw.get("odrive") or {}
    if not isinstance(sec, Mapping):
        raise _err("hardware.odrive", sec, "a mapping")
    return dict(sec)


def load_config(path: str | Path) -> HardwareConfig:
    """The validated configuration of a hardware YAML file (see :func:`load_config_data`)."""
    return load_config_data(path)[1]


def load_config_data(path: str | Path) -> tuple[dict[str, Any], HardwareConfig]:
    """Read and validate a hardware YAML file: the one loader of ``paradapt run --config``,
    ``home --config`` and ``doctor --config``.

    The file is read strictly (:mod:`hal.yamlfile`: UTF-8 text, no repeated key, YAML 1.2
    numbers) and must be complete: a ``hardware`` and a ``robot`` section, and
    ``robot.drives`` (a file cut short would otherwise run on default drive values).

    Raises:
        HardwareConfigError: missing, unreadable, binary or non-UTF-8 file, bad YAML, a
            repeated key, an empty or incomplete file, or a bad value; the message starts
            with the file.

    Returns:
        (the parsed mapping, the validated configuration).
    """
    p = Path(path)
    try:
        data = load_file(p, "--config")
    except YamlFileError as exc:
        raise HardwareConfigError(str(exc)) from None
    where = f"--config {str(p)!r}"
    if data is None:
        raise HardwareConfigError(f"{where}: the file is empty; expected the sections "
                                  f"{sorted(_TOP_KEYS)} (see deploy/kamal-lab.yaml)")
    try:
        cfg = parse_config(data, str(p))
    except HardwareConfigError as exc:
        raise HardwareConfigError(f"{where}: {exc}") from None
    missing = [k for k in ("hardware", "robot") if not data.get(k)]
    if not missing and not isinstance(data["robot"].get("drives"), list):
        missing = ["robot.drives"]
    if missing:
        raise HardwareConfigError(
            f"{where}: missing {', '.join(missing)}; a configuration file must give its "
            "hardware section, its robot section and the list robot.drives (is the file "
            "complete? a file cut short would run on default drive values)")
    return dict(data), cfg


_CAMERA_NUM = {"width": (16, 16384), "height": (16, 16384)}


def _cameras(sec: Mapping[str, Any]) -> dict[str, Any]:
    """``hardware.cameras``: device names, image size (px) and frame rate (Hz), typed."""
    out: dict[str, Any] = {}
    for key in ("left", "right"):
        if key in sec:
            out[key] = _name(sec, key, "hardware.cameras", "")
    for key, (lo, hi) in _CAMERA_NUM.items():
        if key in sec:
            out[key] = _int(sec, key, "hardware.cameras", lo, lo, hi)
    if "fps" in sec:
        out["fps"] = _num(sec, "fps", "hardware.cameras", 100.0, 1.0, 1000.0)
    return out


def _name(sec: Mapping[str, Any], key: str, where: str, default: str) -> str:
    """A device, interface or channel name: a non-empty string when given."""
    if key not in sec:
        return default
    value = sec[key]
    if not isinstance(value, str) or not value.strip():
        raise _err(f"{where}.{key}", value, "a non-empty string (a device path, URL or name)")
    return value


def _robot_description(rb: Mapping[str, Any]) -> None:
    """Type the ``robot`` keys the loop does not use itself (model, frame, mass, udev serials),
    so that a typo there is refused instead of read by someone else later."""
    if "model" in rb:
        from control.robots import ROBOTS

        model = rb["model"]
        if not isinstance(model, str) or model not in ROBOTS:
            raise _err("robot.model", model, ", ".join(sorted(ROBOTS)))
    frame = rb.get("frame")
    if frame is not None:
        if not isinstance(frame, Mapping) or not frame:
            raise _err("robot.frame", frame, "a mapping of lengths in m (c_m, d_m)")
        for key in frame:
            if not isinstance(key, str) or not key.endswith("_m"):
                raise _err(f"robot.frame.{key}", frame[key], "keys that are lengths in m, "
                           "named *_m (c_m, d_m)")
            _num(frame, key, "robot.frame", 1.0, 0.0, 100.0, lo_open=True)
    if "end_effector_mass_kg" in rb:
        _num(rb, "end_effector_mass_kg", "robot", 1.0, 0.0, 1000.0, lo_open=True)
    cams = rb.get("cameras")
    if cams is not None:
        _check_keys(cams, _ROBOT_CAMERA_KEYS, "robot.cameras")
        for key in cams:
            _name(cams, key, "robot.cameras", "")
    if "serial_adapter_serial" in rb:
        _name(rb, "serial_adapter_serial", "robot", "")


def _short(value: object) -> str:
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


#: every section of a hardware file and the keys it allows, as the checks above use them
#: (the documentation's key reference is generated from this; ``robot.frame`` takes any
#: ``<name>_m`` length, ``hardware.cia402`` is checked by :mod:`hal.cia402_config`)
SECTIONS: dict[str, set[str]] = {
    "": _TOP_KEYS, "hardware": _HARDWARE_KEYS, "hardware.can": _CAN_KEYS,
    "hardware.serial": _SERIAL_KEYS, "hardware.cameras": _CAMERA_KEYS,
    "hardware.loop": _LOOP_KEYS, "robot": _ROBOT_KEYS, "robot.frame": {"<name>_m"},
    "robot.home": _HOME_KEYS, "robot.drives[]": _DRIVE_KEYS, "robot.cameras": _ROBOT_CAMERA_KEYS,
}
