"""The ODrive "CAN Simple" protocol: message ids, payload layouts, error codes, bus load.

Pure encode/decode (``struct``, no I/O), shared by the ``odrive`` backend
(:mod:`hal.backends.odrive`) and the simulated ODrives (:mod:`sim_backend.odrive_drive`).
The layouts are those of ODrive firmware **0.6.x** (ODrive S1 and Pro; the CAN Simple
documentation of firmware 0.6.x): an 11-bit identifier ``node_id << 5 | cmd_id``
(node 0..62, 63 is the unaddressed node), little-endian payloads.

Messages this project uses (cmd id, direction, payload):

* ``0x00`` Get_Version (RTR → ODrive answers): protocol version, hardware major /
  minor / variant, firmware major / minor / revision, unreleased flag (8 × uint8);
* ``0x01`` Heartbeat (cyclic, ODrive): axis error uint32, axis state uint8, procedure
  result uint8, trajectory done uint8, reserved;
* ``0x02`` Estop (host): no payload; the axis disarms with ESTOP_REQUESTED;
* ``0x03`` Get_Error (RTR or cyclic): active errors uint32, disarm reason uint32;
* ``0x04`` RxSdo (host): opcode uint8 (0 read, 1 write), endpoint id uint16, reserved
  uint8, value (4 bytes, the endpoint's type); ``0x05`` TxSdo (ODrive, the answer to a
  read): reserved uint8, endpoint id uint16, reserved uint8, value;
* ``0x07`` Set_Axis_State (host): requested state uint32;
* ``0x09`` Get_Encoder_Estimates (cyclic): position float32 (turns), velocity float32
  (turns/s);
* ``0x0B`` Set_Controller_Mode (host): control mode uint32, input mode uint32;
* ``0x0E`` Set_Input_Torque (host): torque float32, N·m at the motor;
* ``0x17`` Get_Bus_Voltage_Current (RTR or cyclic): voltage float32 (V), current
  float32 (A);
* ``0x18`` Clear_Errors (host): identify uint8.

Firmware 0.5.x (ODrive v3.6) differs: its heartbeat carries per-subsystem error flags in
bytes 5..7, it has no Get_Version, Get_Error or endpoint messages (0x03..0x05 are the
motor, encoder and sensorless errors) — so the torque constant and limits cannot be read
back over CAN, and the backend refuses it by its (missing) version answer.
"""

from __future__ import annotations

import enum
import math
import struct
from dataclasses import dataclass

import numpy as np

from firmware_bridge.busload import frame_bits

#: the motor rating every limit is checked against, N at the drum (as firmware_bridge.codec)
RATED_TENSION_N = 80.0

CMD_GET_VERSION = 0x00
CMD_HEARTBEAT = 0x01
CMD_ESTOP = 0x02
CMD_GET_ERROR = 0x03
CMD_RX_SDO = 0x04
CMD_TX_SDO = 0x05
CMD_SET_AXIS_STATE = 0x07
CMD_GET_ENCODER_ESTIMATES = 0x09
CMD_SET_CONTROLLER_MODE = 0x0B
CMD_SET_INPUT_TORQUE = 0x0E
CMD_GET_BUS_VOLTAGE_CURRENT = 0x17
CMD_CLEAR_ERRORS = 0x18

#: payload length of each message (DLC)
DLC = {CMD_GET_VERSION: 8, CMD_HEARTBEAT: 8, CMD_ESTOP: 0, CMD_GET_ERROR: 8, CMD_RX_SDO: 8,
       CMD_TX_SDO: 8, CMD_SET_AXIS_STATE: 4, CMD_GET_ENCODER_ESTIMATES: 8,
       CMD_SET_CONTROLLER_MODE: 8, CMD_SET_INPUT_TORQUE: 4, CMD_GET_BUS_VOLTAGE_CURRENT: 8,
       CMD_CLEAR_ERRORS: 1}

MAX_NODE_ID = 62  # 63 (0x3F) is the address of a node without one

SDO_READ = 0
SDO_WRITE = 1


def can_id(node_id: int, cmd: int) -> int:
    """The 11-bit identifier of ``cmd`` for ``node_id``."""
    return (node_id << 5) | cmd


def split_id(arbitration_id: int) -> tuple[int, int]:
    """(node id, cmd id) of an 11-bit identifier."""
    return arbitration_id >> 5, arbitration_id & 0x1F


class AxisState(enum.IntEnum):
    """``ODrive.Axis.AxisState`` (firmware 0.6.x)."""

    UNDEFINED = 0
    IDLE = 1
    STARTUP_SEQUENCE = 2
    FULL_CALIBRATION_SEQUENCE = 3
    MOTOR_CALIBRATION = 4
    ENCODER_INDEX_SEARCH = 6
    ENCODER_OFFSET_CALIBRATION = 7
    CLOSED_LOOP_CONTROL = 8
    LOCKIN_SPIN = 9
    ENCODER_DIR_FIND = 10
    HOMING = 11
    ENCODER_HALL_POLARITY_CALIBRATION = 12
    ENCODER_HALL_PHASE_CALIBRATION = 13
    ANTICOGGING_CALIBRATION = 14


def axis_state_name(value: int | None) -> str:
    """'CLOSED_LOOP_CONTROL (8)', or the number when unknown."""
    if value is None:
        return "unknown (no heartbeat)"
    try:
        return f"{AxisState(value).name} ({value})"
    except ValueError:
        return f"state {value}"


class ControlMode(enum.IntEnum):
    """``ODrive.Controller.ControlMode``."""

    VOLTAGE_CONTROL = 0
    TORQUE_CONTROL = 1
    VELOCITY_CONTROL = 2
    POSITION_CONTROL = 3


class InputMode(enum.IntEnum):
    """``ODrive.Controller.InputMode`` (only PASSTHROUGH is used: the loop's torque as is)."""

    INACTIVE = 0
    PASSTHROUGH = 1
    VEL_RAMP = 2
    POS_FILTER = 3
    MIX_CHANNELS = 4
    TRAP_TRAJ = 5
    TORQUE_RAMP = 6
    MIRROR = 7
    TUNING = 8


#: ``ODrive.Error`` bits (firmware 0.6.x): the heartbeat's axis error, Get_Error's active
#: errors and disarm reason
ODRIVE_ERRORS: dict[int, str] = {
    0x00000001: "INITIALIZING",
    0x00000002: "SYSTEM_LEVEL",
    0x00000004: "TIMING_ERROR",
    0x00000008: "MISSING_ESTIMATE",
    0x00000010: "BAD_CONFIG",
    0x00000020: "DRV_FAULT",
    0x00000040: "MISSING_INPUT",
    0x00000100: "DC_BUS_OVER_VOLTAGE",
    0x00000200: "DC_BUS_UNDER_VOLTAGE",
    0x00000400: "DC_BUS_OVER_CURRENT",
    0x00000800: "DC_BUS_OVER_REGEN_CURRENT",
    0x00001000: "CURRENT_LIMIT_VIOLATION",
    0x00002000: "MOTOR_OVER_TEMP",
    0x00004000: "INVERTER_OVER_TEMP",
    0x00008000: "VELOCITY_LIMIT_VIOLATION",
    0x00010000: "POSITION_LIMIT_VIOLATION",
    0x01000000: "WATCHDOG_TIMER_EXPIRED",
    0x02000000: "ESTOP_REQUESTED",
    0x04000000: "SPINOUT_DETECTED",
    0x08000000: "BRAKE_RESISTOR_DISARMED",
    0x10000000: "THERMISTOR_DISCONNECTED",
    0x40000000: "CALIBRATION_ERROR",
}
ERR_WATCHDOG_TIMER_EXPIRED = 0x01000000
ERR_ESTOP_REQUESTED = 0x02000000
ERR_DRV_FAULT = 0x00000020
ERR_DC_BUS_OVER_CURRENT = 0x00000400


def error_text(bits: int) -> str:
    """'0x01000000 (WATCHDOG_TIMER_EXPIRED)' — every set bit named; 'none' for 0."""
    if not bits:
        return "none"
    names = [name for bit, name in ODRIVE_ERRORS.items() if bits & bit]
    rest = bits & ~sum(b for b in ODRIVE_ERRORS if bits & b)
    if rest:
        names.append(f"unknown 0x{rest:X}")
    return f"0x{bits:08X} ({' | '.join(names)})"


# --------------------------------------------------------------------------- payloads
_U32 = struct.Struct("<I")
_F32 = struct.Struct("<f")
_II = struct.Struct("<II")
_FF = struct.Struct("<ff")
_HEARTBEAT = struct.Struct("<IBBBx")
_SDO = struct.Struct("<BHB4s")
_VERSION = struct.Struct("<8B")


def torque_payload(torque_nm: float) -> bytes:
    """Set_Input_Torque: float32 N·m at the motor."""
    return _F32.pack(torque_nm)


def decode_torque(data: bytes) -> float:
    """The torque of a Set_Input_Torque payload, N·m."""
    return float(_F32.unpack_from(data)[0])


def axis_state_payload(state: int) -> bytes:
    return _U32.pack(int(state))


def controller_mode_payload(control_mode: int, input_mode: int) -> bytes:
    return _II.pack(int(control_mode), int(input_mode))


@dataclass(frozen=True)
class Heartbeat:
    """Decoded heartbeat."""

    axis_error: int
    axis_state: int
    procedure_result: int
    trajectory_done: bool


def heartbeat_payload(axis_error: int, axis_state: int, procedure_result: int = 0,
                      trajectory_done: bool = False) -> bytes:
    return _HEARTBEAT.pack(axis_error & 0xFFFFFFFF, axis_state, procedure_result,
                           1 if trajectory_done else 0)


def decode_heartbeat(data: bytes) -> Heartbeat:
    err, st, proc, done = _HEARTBEAT.unpack_from(data)
    return Heartbeat(err, st, proc, bool(done))


def estimates_payload(pos_turns: float, vel_turns_s: float) -> bytes:
    return _FF.pack(pos_turns, vel_turns_s)


def decode_estimates(data: bytes) -> tuple[float, float]:
    """(position turns, velocity turns/s)."""
    p, v = _FF.unpack_from(data)
    return float(p), float(v)


def error_payload(active_errors: int, disarm_reason: int) -> bytes:
    return _II.pack(active_errors & 0xFFFFFFFF, disarm_reason & 0xFFFFFFFF)


def decode_error(data: bytes) -> tuple[int, int]:
    """(active errors, disarm reason)."""
    a, d = _II.unpack_from(data)
    return int(a), int(d)


def bus_vi_payload(voltage_v: float, current_a: float) -> bytes:
    return _FF.pack(voltage_v, current_a)


def decode_bus_vi(data: bytes) -> tuple[float, float]:
    v, i = _FF.unpack_from(data)
    return float(v), float(i)


@dataclass(frozen=True)
class Version:
    """Decoded Get_Version answer."""

    protocol: int
    hw: tuple[int, int, int]
    fw: tuple[int, int, int]
    unreleased: bool

    @property
    def fw_text(self) -> str:
        return ".".join(str(v) for v in self.fw) + ("-dev" if self.unreleased else "")


def version_payload(fw: tuple[int, int, int], hw: tuple[int, int, int] = (4, 4, 58),
                    protocol: int = 2, unreleased: bool = False) -> bytes:
    return _VERSION.pack(protocol, *hw, *fw, 1 if unreleased else 0)


def decode_version(data: bytes) -> Version:
    b = _VERSION.unpack_from(data)
    return Version(b[0], (b[1], b[2], b[3]), (b[4], b[5], b[6]), bool(b[7]))


#: endpoint value types: name → struct format of the 4-byte value field (padded)
ENDPOINT_TYPES = {"float": "<f", "uint32": "<I", "int32": "<i", "uint16": "<H", "uint8": "<B",
                  "bool": "<B"}


def pack_value(kind: str, value: float | int | bool) -> bytes:
    """An endpoint value as the 4-byte field (little-endian, zero padded)."""
    fmt = ENDPOINT_TYPES[kind]
    v: float | int = float(value) if kind == "float" else int(value)
    return struct.pack(fmt, v).ljust(4, b"\0")


def unpack_value(kind: str, raw: bytes) -> float | int:
    fmt = ENDPOINT_TYPES[kind]
    v = struct.unpack_from(fmt, raw.ljust(4, b"\0"))[0]
    return float(v) if kind == "float" else int(v)


def sdo_payload(opcode: int, endpoint_id: int, value: bytes = b"\0\0\0\0") -> bytes:
    """RxSdo: opcode, endpoint id, reserved, value."""
    return _SDO.pack(opcode, endpoint_id, 0, value.ljust(4, b"\0")[:4])


def decode_sdo(data: bytes) -> tuple[int, int, bytes]:
    """(opcode or reserved byte, endpoint id, 4 value bytes) of an RxSdo / TxSdo payload."""
    op, ep, _r, val = _SDO.unpack_from(bytes(data).ljust(8, b"\0"))
    return int(op), int(ep), bytes(val)


# --------------------------------------------------------------------------- torque
class TorqueEncoder:
    """Tension at the drum (N) → Set_Input_Torque (N·m at the motor), limited.

    ``torque = tension · r / gear``, the tension first clamped to ``[tension_min_n,
    tension_max_n]`` (never above :data:`RATED_TENSION_N`); NaN → the minimum. The float32
    rounding of the payload is rounded *inwards* (towards zero torque) so that the torque
    on the wire never exceeds the limit by a rounding step.

    Args:
        drum_radius_m: drum radius, m (> 0).
        gear_ratio: motor turns per drum turn (>= 1 for a reduction; > 0).
        tension_min_n, tension_max_n: limits, N.
    """

    def __init__(self, drum_radius_m: float, gear_ratio: float, tension_min_n: float,
                 tension_max_n: float) -> None:
        if not (drum_radius_m > 0 and gear_ratio > 0):
            raise ValueError(f"drum_radius_m={drum_radius_m!r} and gear_ratio={gear_ratio!r}; "
                             "allowed: > 0")
        if not 0 <= tension_min_n <= tension_max_n <= RATED_TENSION_N:
            raise ValueError(f"tension limits [{tension_min_n!r}, {tension_max_n!r}] N; allowed: "
                             f"0 <= min <= max <= {RATED_TENSION_N:g}")
        self.r = float(drum_radius_m)
        self.gear = float(gear_ratio)
        self.lo = float(tension_min_n)
        self.hi = float(tension_max_n)
        self.nm_per_n = self.r / self.gear

    def torque_nm(self, tension_n: float) -> float:
        """The motor torque sent for ``tension_n`` (clamped), N·m, as float32 rounds it."""
        t = tension_n
        if not t >= self.lo:  # NaN too
            t = self.lo
        elif t > self.hi:
            t = self.hi
        tq = t * self.nm_per_n
        f = np.float32(tq)
        if float(f) > tq:  # float32 rounded up: one step towards zero torque
            f = np.nextafter(f, np.float32(0.0))
        return float(f)

    def payload(self, tension_n: float) -> bytes:
        return _F32.pack(self.torque_nm(tension_n))

    def tension_n(self, torque_nm: float) -> float:
        """Tension at the drum a motor torque makes, N."""
        return torque_nm / self.nm_per_n


# --------------------------------------------------------------------------- bus load
@dataclass(frozen=True)
class OdriveLoad:
    """Load of the ODrive message set on a CAN bus (worst case with bit stuffing)."""

    nominal: float
    worst_case: float
    frames_per_s: float
    per_message: dict[str, float]  # message name → bit/s worst case


def message_set_load(rate_hz: float, n_axes: int, bitrate: float, *,
                     heartbeat_period_s: float = 0.1, error_period_s: float = 0.0,
                     bus_vi_period_s: float = 1.0) -> OdriveLoad:
    """The cyclic set: per axis, one Set_Input_Torque (4 bytes) and one encoder estimate
    (8 bytes) per period, a heartbeat (8), a Get_Error (8) and a bus voltage/current (8)
    at their own periods (0: not sent).

    Raises:
        ValueError: a rate, count, bitrate or period out of range.
    """
    if not (math.isfinite(rate_hz) and rate_hz > 0):
        raise ValueError(f"rate_hz {rate_hz!r}; allowed: finite > 0")
    if not 1 <= n_axes <= MAX_NODE_ID + 1:
        raise ValueError(f"n_axes {n_axes!r}; allowed: 1..{MAX_NODE_ID + 1}")
    if not (math.isfinite(bitrate) and bitrate > 0):
        raise ValueError(f"bitrate {bitrate!r}; allowed: finite > 0")
    msgs = {"Set_Input_Torque": (rate_hz, 4), "Get_Encoder_Estimates": (rate_hz, 8)}
    for name, period in (("Heartbeat", heartbeat_period_s), ("Get_Error", error_period_s),
                         ("Get_Bus_Voltage_Current", bus_vi_period_s)):
        if period < 0 or not math.isfinite(period):
            raise ValueError(f"{name} period {period!r} s; allowed: >= 0 (0: off)")
        if period > 0:
            msgs[name] = (1.0 / period, 8)
    nominal = worst = frames = 0.0
    per: dict[str, float] = {}
    for name, (hz, nbytes) in msgs.items():
        per[name] = n_axes * hz * frame_bits(nbytes, worst_case=True)
        worst += per[name]
        nominal += n_axes * hz * frame_bits(nbytes)
        frames += n_axes * hz
    return OdriveLoad(nominal / bitrate, worst / bitrate, frames, per)


def streamable_rate_hz(rate_hz: float) -> float:
    """The highest rate <= ``rate_hz`` the ODrive can stream estimates at (1000 / n Hz)."""
    if rate_hz < 1.0:
        return 0.0
    return 1000.0 / math.ceil(1000.0 / min(rate_hz, 1000.0) - 1e-9)


def max_rate_hz(n_axes: int, bitrate: float, budget: float = 0.7, **periods: float) -> float:
    """The highest loop rate (1 Hz steps) whose worst-case load stays within ``budget``."""
    lo, hi = 1, 100_000
    if message_set_load(lo, n_axes, bitrate, **periods).worst_case > budget:
        return 0.0
    while lo < hi:
        mid = (lo + hi + 1) // 2
        if message_set_load(mid, n_axes, bitrate, **periods).worst_case <= budget:
            lo = mid
        else:
            hi = mid - 1
    return float(lo)
