"""What the doctor checks against: the lab configuration's keys it reads and its thresholds.

The configuration is validated by :mod:`hal.config`, the loader ``paradapt run`` uses,
so that the two accept and refuse the same files; keys a file leaves out take the lab
template's values (``deploy/kamal-lab.yaml``).
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from paradapt.cli import ConfigError

#: SCHED_FIFO priority the loop is expected to ask for; the limits file grants 95.
REQUIRED_RTPRIO = 80
#: Worst-case (full bit stuffing) load the message set may put on the CAN bus or the
#: serial line, as a fraction: the rest of each cycle is the margin for retransmitted
#: frames and jitter. Same budget as ``firmware_bridge.busload.MAX_LOAD`` and the
#: can-setup script: 3 drives at 1 kHz fit 1 Mbit/s (69 % worst case), not 500 kbit/s.
MAX_BUS_LOAD = 0.7
#: FTDI latency timer wanted, ms (the adapter's default, 16 ms, delays every reply).
WANT_LATENCY_TIMER_MS = 1
#: A camera must deliver at least this fraction of the configured frame rate.
FPS_TOLERANCE = 0.95
BACKENDS = ("sim", "can", "serial", "cia402", "odrive")


@dataclass(frozen=True)
class CanConfig:
    """``hardware.can``: python-can interface name, channel and bitrate (bit/s)."""

    interface: str = "socketcan"
    channel: str = "can0"
    bitrate: int = 1_000_000


@dataclass(frozen=True)
class SerialConfig:
    """``hardware.serial``: the drives' serial port and its baud rate (bit/s)."""

    port: str = "/dev/paradapt-drives"
    baudrate: int = 1_000_000


@dataclass(frozen=True)
class CameraConfig:
    """``hardware.cameras``: the two stereo cameras' devices, image size (px) and rate (Hz)."""

    left: str = "/dev/paradapt-cam-left"
    right: str = "/dev/paradapt-cam-right"
    width: int = 1280
    height: int = 720
    fps: float = 100.0


@dataclass(frozen=True)
class DoctorConfig:
    """The keys of the lab configuration the doctor checks against.

    Attributes:
        backend: ``hardware.backend``, one of :data:`BACKENDS`.
        rate_hz: ``hardware.rate_hz``, control-loop rate, Hz.
        can, serial, cameras: the matching ``hardware`` sub-sections.
        calibration: ``hardware.calibration``, path of the stereo calibration
            (OpenCV FileStorage YAML written by ``paradapt calibrate``).
        n_drives: number of entries in ``robot.drives`` (3 for Kamal-ol-molk).
        source: where the configuration came from (file path or "built-in defaults").
    """

    backend: str = "can"
    rate_hz: float = 1000.0
    can: CanConfig = field(default_factory=CanConfig)
    serial: SerialConfig = field(default_factory=SerialConfig)
    cameras: CameraConfig = field(default_factory=CameraConfig)
    calibration: str = "/etc/paradapt/stereo.yaml"
    n_drives: int = 3
    source: str = "built-in defaults"


def _given(data: Mapping[str, Any], *keys: str) -> Any:
    """The value at ``data[k0][k1]...`` of an already validated mapping, or None."""
    node: Any = data
    for k in keys:
        if not isinstance(node, Mapping) or node.get(k) is None:
            return None
        node = node[k]
    return node


def _doctor_view(data: Mapping[str, Any], hw: Any, source: str) -> DoctorConfig:
    """The doctor's view of a configuration validated by :mod:`hal.config`: the values it
    gave, and for keys the file leaves out the lab template's (``deploy/kamal-lab.yaml``)."""
    d = DoctorConfig()

    def pick(default: Any, *keys: str) -> Any:
        value = _given(data, *keys)
        return default if value is None else value

    cams = hw.cameras
    return DoctorConfig(
        backend=hw.backend,
        rate_hz=float(hw.rate_hz),
        can=CanConfig(interface=pick(d.can.interface, "hardware", "can", "interface"),
                      channel=pick(d.can.channel, "hardware", "can", "channel"),
                      bitrate=int(hw.can_bitrate)),
        serial=SerialConfig(port=pick(d.serial.port, "hardware", "serial", "port"),
                            baudrate=int(hw.serial_baudrate)),
        cameras=CameraConfig(left=cams.get("left", d.cameras.left),
                             right=cams.get("right", d.cameras.right),
                             width=int(cams.get("width", d.cameras.width)),
                             height=int(cams.get("height", d.cameras.height)),
                             fps=float(cams.get("fps", d.cameras.fps))),
        calibration=cams.get("calibration", d.calibration),
        n_drives=hw.n_drives,
        source=source,
    )


def _check_message_set(hw: Any) -> None:
    """Refuse, as ``paradapt run`` does, a message set its own transport cannot carry."""
    if hw.backend in ("can", "serial"):
        hw.check_transport(hw.backend)


def parse_config(data: Mapping[str, Any] | None, source: str = "built-in defaults") -> DoctorConfig:
    """Build a :class:`DoctorConfig` from a parsed YAML document.

    The mapping is validated by :func:`hal.config.parse_config`, the loader ``paradapt
    run`` uses, so that the two accept and refuse the same configurations; keys it
    leaves out take the defaults of ``deploy/kamal-lab.yaml``.

    Raises:
        ConfigError: a key is unknown, has the wrong type or is out of range (the message
            names the key, the value and the allowed range).
    """
    from hal.config import HardwareConfigError
    from hal.config import parse_config as parse_hardware

    try:
        hw = parse_hardware(data, source)
        _check_message_set(hw)
    except HardwareConfigError as exc:
        raise ConfigError(str(exc)) from None
    return _doctor_view(data or {}, hw, source)


def load_config(path: str | os.PathLike[str] | None) -> DoctorConfig:
    """Read the lab configuration file; ``None`` gives the built-in defaults.

    The file goes through :func:`hal.config.load_config_data`, the one loader of
    ``paradapt run --config`` and ``home --config``.

    Raises:
        ConfigError: the file is missing, unreadable, not UTF-8 YAML, incomplete, or has
            a bad value.
    """
    if path is None:
        return DoctorConfig()
    from hal.config import HardwareConfigError, load_config_data

    try:
        data, hw = load_config_data(os.fspath(path))
        _check_message_set(hw)
    except HardwareConfigError as exc:
        raise ConfigError(str(exc)) from None
    return _doctor_view(data, hw, str(path))
