"""CiA 402 on the wire, without a stack: power states, controlwords, torque scaling, PDO codecs.

Pure functions and small value objects (stdlib only), shared by the ``cia402`` HAL
backend and the simulated CiA 402 drives, and tested by golden values:

* the power state machine of CiA 402 (IEC 61800-7-201) §6: :class:`PowerState`
  decoded from the statusword (0x6041) with the standard masks, and the controlword
  (0x6040) commands of its transitions;
* :class:`TorqueScaling`: target torque in per-mille of the motor rated torque
  (0x6071, 0x6076) ↔ cable tension in N at the drum, through the gear ratio
  (motor revolutions per drum revolution) and the drum radius; rounded inwards and
  clamped at encode time, so no RPDO leaves the limits whatever the host computed;
* :class:`PdoCodec`: the cyclic PDOs as ``struct`` codecs (a tick of 3 RPDOs and 3 TPDOs
  2.5–8 µs, against 145–194 µs for canopen's per-variable ``PdoMap`` machinery on this
  project's VM — ``paradapt bench --only cia402`` measures both), the reason the 1 kHz path
  does not use canopen's PDO objects;
* :func:`emcy_meaning`: an EMCY error code's meaning after CiA 301 (classes) and
  CiA 402 (drive codes);
* :func:`pdo_set_load`: the bus load of the cyclic message set (SYNC + RPDOs + TPDOs +
  heartbeats) with :func:`firmware_bridge.busload.frame_bits`.
"""

from __future__ import annotations

import enum
import math
import struct
from dataclasses import dataclass

from firmware_bridge.busload import frame_bits

#: CiA 402 device type (0x1000): bits 0..15 the profile number 402, bits 16..23 the
#: device type "servo drive" (0x02); the simulated drives report exactly this
DEVICE_TYPE_SERVO = 0x00020192
#: the profile number in the low 16 bits of 0x1000 for any CiA 402 drive
PROFILE_402 = 402
#: mode of operation (0x6060/0x6061): cyclic synchronous torque
MODE_CST = 10


def is_cia402_device_type(device_type: int) -> bool:
    """True when ``device_type`` (object 0x1000) names the CiA 402 drive profile."""
    return (device_type & 0xFFFF) == PROFILE_402


class PowerState(enum.Enum):
    """The states of the CiA 402 power state machine."""

    NOT_READY_TO_SWITCH_ON = "not ready to switch on"
    SWITCH_ON_DISABLED = "switch on disabled"
    READY_TO_SWITCH_ON = "ready to switch on"
    SWITCHED_ON = "switched on"
    OPERATION_ENABLED = "operation enabled"
    QUICK_STOP_ACTIVE = "quick stop active"
    FAULT_REACTION_ACTIVE = "fault reaction active"
    FAULT = "fault"


#: (mask, value, state) of the statusword, in CiA 402's order
_SW_STATES = (
    (0x4F, 0x00, PowerState.NOT_READY_TO_SWITCH_ON),
    (0x4F, 0x40, PowerState.SWITCH_ON_DISABLED),
    (0x6F, 0x21, PowerState.READY_TO_SWITCH_ON),
    (0x6F, 0x23, PowerState.SWITCHED_ON),
    (0x6F, 0x27, PowerState.OPERATION_ENABLED),
    (0x6F, 0x07, PowerState.QUICK_STOP_ACTIVE),
    (0x4F, 0x0F, PowerState.FAULT_REACTION_ACTIVE),
    (0x4F, 0x08, PowerState.FAULT),
)
#: the statusword bits 0..6 of each state (what a drive reports)
STATUSWORD_BITS = {
    PowerState.NOT_READY_TO_SWITCH_ON: 0x00,
    PowerState.SWITCH_ON_DISABLED: 0x40,
    PowerState.READY_TO_SWITCH_ON: 0x21,
    PowerState.SWITCHED_ON: 0x23,
    PowerState.OPERATION_ENABLED: 0x27,
    PowerState.QUICK_STOP_ACTIVE: 0x07,
    PowerState.FAULT_REACTION_ACTIVE: 0x0F,
    PowerState.FAULT: 0x08,
}
SW_FAULT = 0x0008  # statusword bit 3
SW_VOLTAGE_ENABLED = 0x0010  # bit 4
SW_REMOTE = 0x0200  # bit 9
SW_TARGET_REACHED = 0x0400  # bit 10


def power_state(statusword: int) -> PowerState | None:
    """The power state a statusword reports (None for a bit pattern CiA 402 does not define)."""
    for mask, value, state in _SW_STATES:
        if statusword & mask == value:
            return state
    return None


def state_name(statusword: int | None) -> str:
    """'operation enabled (statusword 0x0027)' — for refusals and faults."""
    if statusword is None:
        return "unknown (no statusword)"
    st = power_state(statusword)
    return f"{st.value if st else 'undefined'} (statusword 0x{statusword:04X})"


class Controlword(enum.IntEnum):
    """Controlword (0x6040) commands of the power state machine (bits 0..3, 7)."""

    SHUTDOWN = 0x0006  # -> ready to switch on (transitions 2, 6, 8)
    SWITCH_ON = 0x0007  # -> switched on (3)
    DISABLE_VOLTAGE = 0x0000  # -> switch on disabled (7, 9, 10, 12)
    QUICK_STOP = 0x0002  # -> quick stop active (11) / switch on disabled (7, 10)
    DISABLE_OPERATION = 0x0007  # -> switched on (5)
    ENABLE_OPERATION = 0x000F  # -> operation enabled (4, 16)
    FAULT_RESET = 0x0080  # rising edge: fault -> switch on disabled (15)


#: the walk of activation: (command, state it must reach)
ENABLE_WALK = (
    (Controlword.SHUTDOWN, PowerState.READY_TO_SWITCH_ON),
    (Controlword.SWITCH_ON, PowerState.SWITCHED_ON),
    (Controlword.ENABLE_OPERATION, PowerState.OPERATION_ENABLED),
)


def next_state(state: PowerState, controlword: int, prev_controlword: int = 0) -> PowerState:
    """The state the drive moves to on ``controlword`` (CiA 402 transitions 2–16).

    The drive side of the machine (the simulated drives use it). Fault reaction and
    fault (13, 14) are entered by the drive itself, not by the controlword; a fault
    reset needs a rising edge of bit 7.
    """
    cw = controlword
    S = PowerState
    if state is S.FAULT:
        if cw & 0x80 and not prev_controlword & 0x80:
            return S.SWITCH_ON_DISABLED  # 15
        return state
    if state in (S.FAULT_REACTION_ACTIVE, S.NOT_READY_TO_SWITCH_ON):
        return state
    disable_voltage = not cw & 0x02
    quick_stop = (cw & 0x06) == 0x02
    shutdown = (cw & 0x87) == 0x06
    switch_on = (cw & 0x8F) == 0x07
    enable_op = (cw & 0x8F) == 0x0F
    if state is S.SWITCH_ON_DISABLED:
        return S.READY_TO_SWITCH_ON if shutdown else state  # 2
    if state is S.READY_TO_SWITCH_ON:
        if disable_voltage or quick_stop:
            return S.SWITCH_ON_DISABLED  # 7
        if switch_on:
            return S.SWITCHED_ON  # 3
        if enable_op:
            return S.OPERATION_ENABLED  # 3 + 4 (drives may take both at once)
        return state
    if state is S.SWITCHED_ON:
        if disable_voltage or quick_stop:
            return S.SWITCH_ON_DISABLED  # 10
        if shutdown:
            return S.READY_TO_SWITCH_ON  # 6
        if enable_op:
            return S.OPERATION_ENABLED  # 4
        return state
    if state is S.OPERATION_ENABLED:
        if disable_voltage:
            return S.SWITCH_ON_DISABLED  # 9
        if quick_stop:
            return S.QUICK_STOP_ACTIVE  # 11
        if shutdown:
            return S.READY_TO_SWITCH_ON  # 8
        if switch_on:
            return S.SWITCHED_ON  # 5
        return state
    if state is S.QUICK_STOP_ACTIVE:
        if disable_voltage:
            return S.SWITCH_ON_DISABLED  # 12
        if enable_op:
            return S.OPERATION_ENABLED  # 16
        return state
    return state


@dataclass(frozen=True)
class TorqueScaling:
    """Target torque (per-mille of the rated torque) ↔ cable tension at the drum (N).

    tension = torque_motor · gear_ratio / drum_radius, torque_motor = ‰/1000 · rated.

    Args:
        rated_torque_nm: motor rated torque (0x6076, given there in mN·m), N·m.
        gear_ratio: motor revolutions per drum revolution (0x6091:1 / 0x6091:2), ≥ 1
            for a reduction.
        drum_radius_m: cable drum radius, m.
    """

    rated_torque_nm: float
    gear_ratio: float
    drum_radius_m: float

    def __post_init__(self) -> None:
        for name in ("rated_torque_nm", "gear_ratio", "drum_radius_m"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name}={v!r} must be finite and > 0")

    @property
    def newton_per_permille(self) -> float:
        """Cable tension of one per-mille of rated torque, N."""
        return self.rated_torque_nm * self.gear_ratio / (1000.0 * self.drum_radius_m)

    def tension_n(self, permille: int) -> float:
        """Cable tension of a torque in per-mille, N."""
        return permille * self.newton_per_permille

    def permille_floor(self, tension_n: float) -> int:
        """The largest per-mille whose tension is ≤ ``tension_n`` (inward for a maximum)."""
        x = tension_n / self.newton_per_permille
        p = math.floor(x + 1e-9 * abs(x))  # relative: binary noise, never a whole ‰
        while self.tension_n(p) > tension_n + 1e-9 * abs(tension_n):
            p -= 1  # (underflow of x)
        return p

    def permille_ceil(self, tension_n: float) -> int:
        """The smallest per-mille whose tension is ≥ ``tension_n`` (inward for a minimum)."""
        x = tension_n / self.newton_per_permille
        p = math.ceil(x - 1e-9 * abs(x))
        while self.tension_n(p) < tension_n - 1e-9 * abs(tension_n):
            p += 1  # (underflow of x: a denormal minimum is still above 0 ‰)
        return p


INT16_MAX = 0x7FFF


class TorqueEncoder:
    """Tension (N) → target torque (‰) for one drive: rounded, clamped, never outside.

    The encode-time limiter behind the supervisor, as :class:`firmware_bridge.codec.
    CommandEncoder` is for paradapt's own firmware: the limits in per-mille are the
    tension limits rounded inwards, a finite setpoint is rounded to the nearest
    per-mille and clamped into ``[min_permille, max_permille]``, and a NaN/inf setpoint
    becomes ``min_permille`` (the lowest allowed tension, which keeps the cable taut;
    zero could be below ``tension_min_n``) and is counted in ``invalid_count``.

    Raises:
        ValueError: limits outside (0, 80 N] or beyond the int16 torque range.
    """

    def __init__(self, scaling: TorqueScaling, tension_min_n: float, tension_max_n: float,
                 rated_tension_n: float = 80.0) -> None:
        if not (math.isfinite(tension_max_n) and 0 < tension_max_n <= rated_tension_n):
            raise ValueError(f"tension_max_n={tension_max_n!r} N outside (0, {rated_tension_n:g}] N")
        if not (math.isfinite(tension_min_n) and 0 <= tension_min_n <= tension_max_n):
            raise ValueError(f"tension_min_n={tension_min_n!r} N outside [0, {tension_max_n:g}] N")
        self.scaling = scaling
        self.max_permille = scaling.permille_floor(tension_max_n)
        self.min_permille = min(scaling.permille_ceil(tension_min_n), self.max_permille)
        if self.max_permille > INT16_MAX:
            raise ValueError(f"tension_max_n={tension_max_n:g} N is {self.max_permille} ‰ of the "
                             f"rated torque, beyond the int16 range of 0x6071 [0, {INT16_MAX}]")
        if self.max_permille < 1:
            raise ValueError(f"tension_max_n={tension_max_n:g} N is below one per-mille of the "
                             f"rated torque ({scaling.newton_per_permille:g} N)")
        self._inv = 1.0 / scaling.newton_per_permille
        self.clamped_count = 0
        self.invalid_count = 0

    def permille(self, tension_n: float) -> int:
        """The target torque for ``tension_n``, ‰, inside the limits (see class doc)."""
        t = tension_n
        if not (t == t and -1e300 < t < 1e300):  # NaN, ±inf (fast: no function call)
            self.invalid_count += 1
            return self.min_permille
        p = round(t * self._inv)
        if p > self.max_permille:
            self.clamped_count += 1
            return self.max_permille
        if p < self.min_permille:
            self.clamped_count += 1
            return self.min_permille
        return p


class PdoCodec:
    """``struct`` codecs of the cyclic PDOs of the backend's mapping.

    RPDO1: controlword (u16) + target torque (i16), 4 bytes.
    TPDO1: statusword (u16) + position actual value (i32) [+ torque actual value (i16)],
    6 or 8 bytes.
    """

    RPDO = struct.Struct("<Hh")
    TPDO6 = struct.Struct("<Hi")
    TPDO8 = struct.Struct("<Hih")

    @classmethod
    def rpdo(cls, controlword: int, torque_permille: int) -> bytes:
        return cls.RPDO.pack(controlword, torque_permille)

    @classmethod
    def tpdo(cls, data: bytes) -> tuple[int, int, int | None]:
        """(statusword, position, torque actual or None) of a 6- or 8-byte TPDO.

        Raises:
            struct.error: another length.
        """
        if len(data) == 8:
            return cls.TPDO8.unpack(data)  # type: ignore[return-value]
        sw, pos = cls.TPDO6.unpack(data)
        return sw, pos, None


#: the mapping entries (index, subindex, bits) of the backend's PDOs
RPDO_MAP = ((0x6040, 0, 16), (0x6071, 0, 16))
TPDO_MAP_BASE = ((0x6041, 0, 16), (0x6064, 0, 32))
TORQUE_ACTUAL = (0x6077, 0, 16)


def map_entry(index: int, subindex: int, bits: int) -> int:
    """The u32 value of a PDO mapping entry (CiA 301 §7.5.2.36)."""
    return index << 16 | subindex << 8 | bits


# --------------------------------------------------------------------------- EMCY
#: CiA 402 (and common CiA 301) EMCY codes with their meanings
EMCY_CODES = {
    0x0000: "error reset or no error",
    0x1000: "generic error",
    0x2220: "continuous over-current (device input side)",
    0x2310: "continuous over-current (motor side)",
    0x2311: "over-current: motor current limit",
    0x2320: "short circuit / earth leakage (motor side)",
    0x3110: "mains over-voltage",
    0x3120: "mains under-voltage",
    0x3210: "DC link over-voltage",
    0x3220: "DC link under-voltage",
    0x4210: "excess temperature (device)",
    0x4310: "excess temperature (drive)",
    0x5113: "supply low voltage",
    0x5530: "data storage (EEPROM) error",
    0x6100: "internal software error",
    0x6320: "parameter error",
    0x7121: "motor blocked",
    0x7305: "incremental sensor 1 fault",
    0x7500: "communication error",
    0x8110: "CAN overrun (objects lost)",
    0x8120: "CAN in error passive mode",
    0x8130: "life guard error or heartbeat error",
    0x8140: "recovered from bus-off",
    0x8210: "PDO not processed due to length error",
    0x8250: "RPDO timeout",
    0x8400: "velocity speed controller (over-speed)",
    0x8611: "following error",
    0xFF00: "device specific",
}
#: CiA 301 error code classes (high byte / high nibble), for codes not listed above
_EMCY_CLASSES = (
    (0xFF00, 0x1000, "generic error"),
    (0xF000, 0x2000, "current"),
    (0xF000, 0x3000, "voltage"),
    (0xF000, 0x4000, "temperature"),
    (0xFF00, 0x5000, "device hardware"),
    (0xF000, 0x6000, "device software"),
    (0xFF00, 0x7000, "additional modules"),
    (0xF000, 0x7000, "additional modules / motor / sensor"),
    (0xF000, 0x8000, "monitoring"),
    (0xFF00, 0x9000, "external error"),
    (0xFF00, 0xF000, "additional functions"),
    (0xFF00, 0xFF00, "device specific"),
)


def emcy_meaning(code: int) -> str:
    """The meaning of an EMCY / 0x603F error code (CiA 402 code, else its CiA 301 class)."""
    if code in EMCY_CODES:
        return EMCY_CODES[code]
    for mask, value, text in _EMCY_CLASSES:
        if code & mask == value:
            return f"{text} (class 0x{value:04X})"
    return "unknown error code"


def emcy_text(code: int) -> str:
    """'EMCY 0x2310 (continuous over-current (motor side))'."""
    return f"EMCY 0x{code:04X} ({emcy_meaning(code)})"


# ----------------------------------------------------------------------- bus load
@dataclass(frozen=True)
class PdoSetLoad:
    """Bus load of the cyclic CiA 402 message set, as fractions of the bitrate."""

    nominal: float
    worst_case: float
    bits_per_tick_worst: int


def pdo_set_load(rate_hz: float, n_drives: int, bitrate: float, *, tpdo_bytes: int = 8,
                 rpdo_bytes: int = 4, heartbeat_period_s: float = 0.1) -> PdoSetLoad:
    """Load of SYNC (0 bytes) + n RPDOs + n TPDOs per tick + n heartbeats (1 byte).

    Raises:
        ValueError: a non-positive rate or bitrate.
    """
    if not (rate_hz > 0 and bitrate > 0):
        raise ValueError(f"rate_hz={rate_hz!r} and bitrate={bitrate!r} must be > 0")
    def tick(worst: bool) -> int:
        return (frame_bits(0, worst_case=worst) + n_drives * frame_bits(rpdo_bytes, worst_case=worst)
                + n_drives * frame_bits(tpdo_bytes, worst_case=worst))
    hb_hz = n_drives / heartbeat_period_s if heartbeat_period_s > 0 else 0.0
    nominal = (tick(False) * rate_hz + frame_bits(1) * hb_hz) / bitrate
    worst = (tick(True) * rate_hz + frame_bits(1, worst_case=True) * hb_hz) / bitrate
    return PdoSetLoad(nominal, worst, tick(True))


def max_rate_hz(n_drives: int, bitrate: float, budget: float = 0.7, *, tpdo_bytes: int = 8,
                heartbeat_period_s: float = 0.1) -> float:
    """The highest control rate (Hz, whole) whose worst-case load stays ≤ ``budget``."""
    one = pdo_set_load(1.0, n_drives, bitrate, tpdo_bytes=tpdo_bytes,
                       heartbeat_period_s=heartbeat_period_s)
    hb = one.worst_case - one.bits_per_tick_worst / bitrate
    return float(math.floor((budget - hb) * bitrate / one.bits_per_tick_worst))
