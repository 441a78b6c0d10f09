"""Pure encode/decode of every message of the drive protocol (see PROTOCOL.md).

Stdlib only: each payload layout is one precompiled :class:`struct.Struct`, so a
tick's frames cost about a microsecond to build (cantools, about 30x slower, is
kept for tests and tools). All multi-byte fields are little-endian.

Two levels:

* message level: one frozen dataclass per message in integer wire units
  (``Command``, ``Feedback``, ...), ``encode(msg) -> Frame`` and
  ``decode(arbitration_id, data) -> message``. Decoding arbitrary bytes raises
  only :class:`~firmware_bridge.errors.DecodeError`.
* physical level: :class:`CommandEncoder` turns cable tensions in N into current
  setpoints in mA through :class:`DriveScaling`, clamps (or refuses) anything
  outside the configured tension limits, replaces NaN/inf by zero tension and
  flags the frame, and builds a whole tick's frames in one call
  (:meth:`CommandEncoder.build_tick`).
"""

from __future__ import annotations

import enum
import math
import struct
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal, TypeAlias

from firmware_bridge.errors import DecodeError, EncodeError

# ---------------------------------------------------------------- identifiers
#: Node ids are 1..MAX_NODES; drive index i (0-based) is node i + 1.
MAX_NODES = 8
ID_ESTOP = 0x000
ID_SYNC = 0x080
ID_FEEDBACK_BASE = 0x180
ID_COMMAND_BASE = 0x200
ID_CONFIG_ACK_BASE = 0x580
ID_CONFIG_BASE = 0x600
ID_HEARTBEAT_BASE = 0x700
#: Largest 11-bit (CAN 2.0A) identifier.
MAX_STANDARD_ID = 0x7FF

INT16_MIN, INT16_MAX = -0x8000, 0x7FFF
INT32_MIN, INT32_MAX = -0x8000_0000, 0x7FFF_FFFF
ESTOP_MAGIC = 0xE5


class DriveState(enum.IntEnum):
    """Drive state machine as reported in feedback and heartbeat (2 bits)."""

    DISABLED = 0
    ENABLED = 1
    FAULT = 2
    ESTOP = 3


class CommandFlag(enum.IntFlag):
    """Bits of a command's flag byte (bits 4..7 are reserved, sent as 0)."""

    ENABLE = 0x01  # power stage on, follow the setpoint
    SYNC = 0x02  # after this frame every drive applies its setpoint and latches its encoder
    CLAMPED = 0x04  # the host clamped this setpoint to its tension limits
    INVALID = 0x08  # the host replaced a NaN/inf setpoint by zero
    BRAKE = 0x10  # close the holding brake (the drive keeps its setpoint while it closes)


COMMAND_RESERVED_MASK = 0xE0
# plain-int copies for the 1 kHz path (IntFlag arithmetic costs microseconds a call)
_F_ENABLE, _F_SYNC, _F_CLAMPED, _F_INVALID = 0x01, 0x02, 0x04, 0x08
_F_BRAKE = 0x10


class Fault(enum.IntFlag):
    """Fault bits of a drive (bits 4..7 of the feedback status byte, shifted down)."""

    WATCHDOG = 0x1  # no command within the watchdog timeout: setpoint forced to zero
    OVERCURRENT = 0x2  # measured current beyond the configured limit
    ENCODER = 0x4  # encoder count jumped by more than physically possible
    DRIVER = 0x8  # power stage / internal fault


_STATES = tuple(DriveState(i) for i in range(4))
_FAULTS = tuple(Fault(i) for i in range(16))

STATUS_STATE_MASK = 0x03
STATUS_LIMITED = 0x04  # the drive clamped the setpoint to its current limit
STATUS_BRAKED = 0x08  # the drive's holding brake is closed (its drum is locked)
#: no status bit is reserved any more (bit 3 became BRAKED); kept for readers of the mask
STATUS_RESERVED_MASK = 0x00
STATUS_FAULT_SHIFT = 4


class ConfigKey(enum.IntEnum):
    """Configuration keys (the value is uint16 in the unit the name says)."""

    WATCHDOG_TIMEOUT_MS = 1
    CURRENT_LIMIT_MA = 2
    CLEAR_FAULTS = 3  # value ignored; clears fault and e-stop latches
    HEARTBEAT_PERIOD_MS = 4


class ConfigResult(enum.IntEnum):
    """Outcome carried by a configuration acknowledgement."""

    OK = 0
    UNKNOWN_KEY = 1
    OUT_OF_RANGE = 2
    REFUSED_ENABLED = 3  # configuration is only accepted while the drive is disabled


#: Accepted ranges of the configuration values, inclusive (firmware answers OUT_OF_RANGE).
CONFIG_RANGES: dict[ConfigKey, tuple[int, int]] = {
    ConfigKey.WATCHDOG_TIMEOUT_MS: (2, 1000),
    ConfigKey.CURRENT_LIMIT_MA: (0, INT16_MAX),
    ConfigKey.CLEAR_FAULTS: (0, 0xFFFF),
    ConfigKey.HEARTBEAT_PERIOD_MS: (10, 10_000),
}

# ------------------------------------------------------------------- layouts
_COMMAND = struct.Struct("<BBh")  # flags, seq, current_ma
_FEEDBACK = struct.Struct("<ihBB")  # count, current_ma, status, seq echo
_HEARTBEAT = struct.Struct("<BB")  # state, counter
_ESTOP = struct.Struct("<BB")  # magic, reason
_SYNC = struct.Struct("<B")  # seq
_CONFIG = struct.Struct("<BBH")  # key, reserved, value
_CONFIG_ACK = struct.Struct("<BBH")  # key, result, value in effect

COMMAND_DLC = _COMMAND.size
FEEDBACK_DLC = _FEEDBACK.size
HEARTBEAT_DLC = _HEARTBEAT.size
ESTOP_DLC = _ESTOP.size
SYNC_DLC = _SYNC.size
CONFIG_DLC = _CONFIG.size
CONFIG_ACK_DLC = _CONFIG_ACK.size
#: byte of the feedback payload that echoes the command's sequence counter
FEEDBACK_SEQ_BYTE = 7
#: identifiers of the feedback frames of nodes 1..MAX_NODES
FEEDBACK_IDS = range(ID_FEEDBACK_BASE + 1, ID_FEEDBACK_BASE + MAX_NODES + 1)


@dataclass(frozen=True, slots=True)
class Frame:
    """One frame as it goes on the wire: 11-bit identifier and 0..8 payload bytes."""

    arbitration_id: int
    data: bytes


# ------------------------------------------------------------------ messages
@dataclass(frozen=True, slots=True)
class Command:
    """Host → drive setpoint, sent every tick (resets the drive's watchdog).

    Attributes:
        node: 1..8.
        current_ma: motor current setpoint, mA (int16).
        seq: tick sequence counter, 0..255, echoed in feedback.
        enable: power stage on.
        sync: this frame is the tick's SYNC point (see PROTOCOL.md).
        clamped, invalid: the host's encode-time limiter changed the setpoint.
        brake: close the drive's holding brake (see PROTOCOL.md, "Holding brake").
    """

    node: int
    current_ma: int
    seq: int
    enable: bool = True
    sync: bool = False
    clamped: bool = False
    invalid: bool = False
    brake: bool = False


@dataclass(frozen=True, slots=True)
class Feedback:
    """Drive → host reply after each SYNC.

    Attributes:
        node: 1..8.
        count: encoder count latched at SYNC, int32 (wraps; see :class:`Unwrapper`).
        current_ma: measured motor current, mA (int16).
        state: drive state machine.
        limited: the drive clamped the setpoint to its current limit.
        faults: active fault bits.
        seq: sequence counter of the last command the drive applied.
        braked: the drive's holding brake is closed.
    """

    node: int
    count: int
    current_ma: int
    state: DriveState
    limited: bool
    faults: Fault
    seq: int
    braked: bool = False


@dataclass(frozen=True, slots=True)
class Heartbeat:
    """Drive → host liveness message (default every 100 ms)."""

    node: int
    state: DriveState
    counter: int


@dataclass(frozen=True, slots=True)
class EStop:
    """Broadcast emergency stop: every drive disables at once and latches ESTOP."""

    reason: int = 0


@dataclass(frozen=True, slots=True)
class Sync:
    """Stand-alone SYNC frame (same effect as a command with the SYNC flag)."""

    seq: int


@dataclass(frozen=True, slots=True)
class Config:
    """Host → drive configuration write; answered by :class:`ConfigAck`."""

    node: int
    key: int
    value: int


@dataclass(frozen=True, slots=True)
class ConfigAck:
    """Drive → host answer to a :class:`Config` with the value now in effect."""

    node: int
    key: int
    result: ConfigResult
    value: int


Message: TypeAlias = Command | Feedback | Heartbeat | EStop | Sync | Config | ConfigAck


# ------------------------------------------------------------------- helpers
def _check_node(node: int) -> None:
    if not 1 <= node <= MAX_NODES:
        raise EncodeError(f"node {node!r} outside [1, {MAX_NODES}]")


def _check_int(name: str, value: int, lo: int, hi: int) -> None:
    if not isinstance(value, int) or not lo <= value <= hi:
        raise EncodeError(f"{name} {value!r} outside [{lo}, {hi}]")


def _node_of(arbitration_id: int, base: int) -> int:
    node = arbitration_id - base
    if not 1 <= node <= MAX_NODES:
        raise DecodeError(f"id 0x{arbitration_id:03x}: node {node} outside [1, {MAX_NODES}]")
    return node


def _check_dlc(name: str, data: bytes, dlc: int) -> None:
    if len(data) != dlc:
        raise DecodeError(f"{name}: {len(data)} bytes, expected {dlc}")


# -------------------------------------------------------------------- encode
def encode_command(cmd: Command, *, limit_ma: int = INT16_MAX) -> bytes:
    """4-byte command payload. Refuses a setpoint with ``|current_ma| > limit_ma``.

    Raises:
        EncodeError: a field outside its range (the message names value and range).
    """
    _check_node(cmd.node)
    _check_int("seq", cmd.seq, 0, 255)
    _check_int("limit_ma", limit_ma, 0, INT16_MAX)
    _check_int("current_ma", cmd.current_ma, -limit_ma, limit_ma)
    flags = (
        (_F_ENABLE if cmd.enable else 0)
        | (_F_SYNC if cmd.sync else 0)
        | (_F_CLAMPED if cmd.clamped else 0)
        | (_F_INVALID if cmd.invalid else 0)
        | (_F_BRAKE if cmd.brake else 0)
    )
    return _COMMAND.pack(flags, cmd.seq, cmd.current_ma)


def encode_feedback(fb: Feedback) -> bytes:
    """8-byte feedback payload."""
    _check_node(fb.node)
    _check_int("count", fb.count, INT32_MIN, INT32_MAX)
    _check_int("current_ma", fb.current_ma, INT16_MIN, INT16_MAX)
    _check_int("seq", fb.seq, 0, 255)
    _check_int("faults", int(fb.faults), 0, 0xF)
    status = (
        int(DriveState(fb.state))
        | (STATUS_LIMITED if fb.limited else 0)
        | (STATUS_BRAKED if fb.braked else 0)
        | (int(fb.faults) << STATUS_FAULT_SHIFT)
    )
    return _FEEDBACK.pack(fb.count, fb.current_ma, status, fb.seq)


def encode_heartbeat(hb: Heartbeat) -> bytes:
    """2-byte heartbeat payload."""
    _check_node(hb.node)
    _check_int("counter", hb.counter, 0, 255)
    return _HEARTBEAT.pack(int(DriveState(hb.state)), hb.counter)


def encode_estop(es: EStop) -> bytes:
    """2-byte emergency-stop payload (magic byte, reason code)."""
    _check_int("reason", es.reason, 0, 255)
    return _ESTOP.pack(ESTOP_MAGIC, es.reason)


def encode_sync(sy: Sync) -> bytes:
    """1-byte SYNC payload."""
    _check_int("seq", sy.seq, 0, 255)
    return _SYNC.pack(sy.seq)


def encode_config(cfg: Config) -> bytes:
    """4-byte configuration payload (key, 0, uint16 value)."""
    _check_node(cfg.node)
    _check_int("key", cfg.key, 0, 255)
    _check_int("value", cfg.value, 0, 0xFFFF)
    return _CONFIG.pack(cfg.key, 0, cfg.value)


def encode_config_ack(ack: ConfigAck) -> bytes:
    """4-byte configuration acknowledgement payload."""
    _check_node(ack.node)
    _check_int("key", ack.key, 0, 255)
    _check_int("value", ack.value, 0, 0xFFFF)
    return _CONFIG_ACK.pack(ack.key, int(ConfigResult(ack.result)), ack.value)


def encode(msg: Message) -> Frame:
    """The frame (identifier + payload) carrying ``msg``.

    Raises:
        EncodeError: a field outside its range, or not a protocol message.
    """
    if isinstance(msg, Command):
        return Frame(ID_COMMAND_BASE + msg.node, encode_command(msg))
    if isinstance(msg, Feedback):
        return Frame(ID_FEEDBACK_BASE + msg.node, encode_feedback(msg))
    if isinstance(msg, Heartbeat):
        return Frame(ID_HEARTBEAT_BASE + msg.node, encode_heartbeat(msg))
    if isinstance(msg, EStop):
        return Frame(ID_ESTOP, encode_estop(msg))
    if isinstance(msg, Sync):
        return Frame(ID_SYNC, encode_sync(msg))
    if isinstance(msg, Config):
        return Frame(ID_CONFIG_BASE + msg.node, encode_config(msg))
    if isinstance(msg, ConfigAck):
        return Frame(ID_CONFIG_ACK_BASE + msg.node, encode_config_ack(msg))
    raise EncodeError(f"not a protocol message: {type(msg).__name__}")


# -------------------------------------------------------------------- decode
def decode_command(data: bytes, node: int) -> Command:
    """Command from its 4-byte payload (reserved flag bits must be zero)."""
    _check_dlc("command", data, COMMAND_DLC)
    flags, seq, current = _COMMAND.unpack(data)
    if flags & COMMAND_RESERVED_MASK:
        raise DecodeError(f"command: reserved flag bits set (0x{flags:02x})")
    return Command(
        node=node,
        current_ma=current,
        seq=seq,
        enable=bool(flags & _F_ENABLE),
        sync=bool(flags & _F_SYNC),
        clamped=bool(flags & _F_CLAMPED),
        invalid=bool(flags & _F_INVALID),
        brake=bool(flags & _F_BRAKE),
    )


def unpack_feedback(data: bytes | bytearray) -> tuple[int, int, int, int]:
    """``(count, current_ma, status, seq)`` of an 8-byte feedback payload, the status
    byte raw (state in bits 0–1, LIMITED bit 2, BRAKED bit 3, faults in bits 4–7).

    The 1 kHz path's decoder: one struct unpack, no message object; the same checks
    as :func:`decode_feedback`, which builds the :class:`Feedback` from it.

    Raises:
        DecodeError: wrong length or the reserved status bit set.
    """
    if len(data) != FEEDBACK_DLC:
        raise DecodeError(f"feedback: {len(data)} bytes, expected {FEEDBACK_DLC}")
    return _FEEDBACK_UNPACK(data)  # type: ignore[return-value]


_FEEDBACK_UNPACK = _FEEDBACK.unpack


def decode_feedback(data: bytes, node: int) -> Feedback:
    """Feedback from its 8-byte payload (the reserved status bit must be zero)."""
    count, current, status, seq = unpack_feedback(data)
    return Feedback(
        node=node,
        count=count,
        current_ma=current,
        state=_STATES[status & STATUS_STATE_MASK],
        limited=bool(status & STATUS_LIMITED),
        faults=_FAULTS[status >> STATUS_FAULT_SHIFT],
        seq=seq,
        braked=bool(status & STATUS_BRAKED),
    )


def decode_heartbeat(data: bytes, node: int) -> Heartbeat:
    """Heartbeat from its 2-byte payload."""
    _check_dlc("heartbeat", data, HEARTBEAT_DLC)
    state, counter = _HEARTBEAT.unpack(data)
    if state > DriveState.ESTOP:
        raise DecodeError(f"heartbeat: state {state} outside [0, 3]")
    return Heartbeat(node=node, state=_STATES[state], counter=counter)


def decode_estop(data: bytes) -> EStop:
    """E-stop from its 2-byte payload (drives act on id 0x000 whatever the payload)."""
    _check_dlc("estop", data, ESTOP_DLC)
    magic, reason = _ESTOP.unpack(data)
    if magic != ESTOP_MAGIC:
        raise DecodeError(f"estop: magic 0x{magic:02x}, expected 0x{ESTOP_MAGIC:02x}")
    return EStop(reason=reason)


def decode_sync(data: bytes) -> Sync:
    """SYNC from its 1-byte payload."""
    _check_dlc("sync", data, SYNC_DLC)
    return Sync(seq=data[0])


def decode_config(data: bytes, node: int) -> Config:
    """Configuration write from its 4-byte payload (unknown keys pass through)."""
    _check_dlc("config", data, CONFIG_DLC)
    key, reserved, value = _CONFIG.unpack(data)
    if reserved:
        raise DecodeError(f"config: reserved byte 0x{reserved:02x}, expected 0")
    return Config(node=node, key=key, value=value)


def decode_config_ack(data: bytes, node: int) -> ConfigAck:
    """Configuration acknowledgement from its 4-byte payload."""
    _check_dlc("config ack", data, CONFIG_ACK_DLC)
    key, result, value = _CONFIG_ACK.unpack(data)
    if result > max(ConfigResult):
        raise DecodeError(f"config ack: result {result} outside [0, {max(ConfigResult)}]")
    return ConfigAck(node=node, key=key, result=ConfigResult(result), value=value)


def decode(arbitration_id: int, data: bytes | bytearray | memoryview) -> Message:
    """Decode one frame of the protocol.

    Raises:
        DecodeError: unknown identifier, wrong length or invalid field. Nothing else,
            whatever the input (a non-int id or non-bytes data is a DecodeError too).
    """
    try:
        payload = bytes(data)
        ident = int(arbitration_id)
    except (TypeError, ValueError) as exc:
        raise DecodeError(f"not a frame: {exc}") from None
    if ident == ID_ESTOP:
        return decode_estop(payload)
    if ident == ID_SYNC:
        return decode_sync(payload)
    base = ident & 0x780
    if base == ID_FEEDBACK_BASE:
        return decode_feedback(payload, _node_of(ident, base))
    if base == ID_COMMAND_BASE:
        return decode_command(payload, _node_of(ident, base))
    if base == ID_CONFIG_ACK_BASE:
        return decode_config_ack(payload, _node_of(ident, base))
    if base == ID_CONFIG_BASE:
        return decode_config(payload, _node_of(ident, base))
    if base == ID_HEARTBEAT_BASE:
        return decode_heartbeat(payload, _node_of(ident, base))
    raise DecodeError(f"unknown identifier 0x{ident:x}")


# ------------------------------------------------------------ physical units
#: Motor rating on the 3 cm drum: 24.4 kg·cm = 2.393 N·m -> 80 N of cable tension.
RATED_TENSION_N = 80.0


@dataclass(frozen=True, slots=True)
class DriveScaling:
    """Tension ↔ current: ``current_A = tension_N × drum_radius_m / torque_constant_Nm_per_A``.

    Attributes:
        drum_radius_m: cable drum radius, m (for a torque-driven joint use 1.0 and
            pass efforts in N·m).
        torque_constant_nm_per_a: motor torque constant referred to the drum shaft
            (including any gearbox), N·m/A. The default 0.3 N·m/A is a placeholder
            to be replaced by the drive's data sheet value; with it 80 N is 8.0 A
            and one wire unit (1 mA) is 0.01 N.
    """

    drum_radius_m: float = 0.03
    torque_constant_nm_per_a: float = 0.3

    def __post_init__(self) -> None:
        for name in ("drum_radius_m", "torque_constant_nm_per_a"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} {value!r} must be finite and > 0")

    @property
    def ma_per_newton(self) -> float:
        """Wire units (mA) per newton of cable tension."""
        return 1000.0 * self.drum_radius_m / self.torque_constant_nm_per_a

    def current_ma(self, tension_n: float) -> float:
        """Current in mA (unrounded) that produces ``tension_n``."""
        return tension_n * self.ma_per_newton

    def tension_n(self, current_ma: float) -> float:
        """Cable tension in N produced by ``current_ma``."""
        return current_ma / self.ma_per_newton


@dataclass(frozen=True, slots=True)
class EncoderScaling:
    """Counts ↔ cable length: 30 000 ppr × 4 on a 3 cm drum is 1.571 µm per count."""

    ppr: int = 30_000
    quadrature: int = 4
    drum_radius_m: float = 0.03

    def __post_init__(self) -> None:
        if self.ppr <= 0 or self.quadrature not in (1, 2, 4):
            raise ValueError(
                f"ppr {self.ppr!r} must be > 0 and quadrature {self.quadrature!r} one of 1, 2, 4"
            )
        if not (math.isfinite(self.drum_radius_m) and self.drum_radius_m > 0):
            raise ValueError(f"drum_radius_m {self.drum_radius_m!r} must be finite and > 0")

    @property
    def metres_per_count(self) -> float:
        """Cable length per count, m."""
        return 2.0 * math.pi * self.drum_radius_m / (self.ppr * self.quadrature)


class Unwrapper:
    """Turns a wrapping signed counter (int32 by default) into an unbounded integer.

    Each update assumes the counter moved less than half its range since the last one
    (2^31 counts ≈ 3.4 km of cable: never violated at 1 kHz).
    """

    def __init__(self, bits: int = 32) -> None:
        if not 2 <= bits <= 64:
            raise ValueError(f"bits {bits!r} outside [2, 64]")
        self._modulus = 1 << bits
        self._half = 1 << (bits - 1)
        self._last: int | None = None
        self.value = 0

    def reset(self) -> None:
        """Forget history: the next raw count is taken as it is."""
        self._last = None
        self.value = 0

    def update(self, raw: int) -> int:
        """Feed the next raw count; returns the unwrapped count."""
        if self._last is None:
            self.value = raw
        else:
            delta = (raw - self._last + self._half) % self._modulus - self._half
            self.value += delta
        self._last = raw
        return self.value


OutOfRange = Literal["clamp", "refuse"]
SyncMode = Literal["flag", "frame"]


class CommandEncoder:
    """Builds a tick's command frames from tensions in N: the encode-time limiter.

    Second line of defence behind the supervisor: no frame it produces carries a
    current outside ``[min_ma, max_ma]`` (the tension limits in wire units, rounded
    inwards), except zero for a NaN/inf input, which is flagged INVALID.

    Args:
        n_drives: drives 1..8 (nodes 1..n_drives).
        tension_min_n, tension_max_n: allowed setpoint range, N; the maximum may not
            exceed ``rated_tension_n``.
        scaling: tension → current conversion.
        rated_tension_n: the drive/motor rating, N (80 N for the 24.4 kg·cm motor).
        out_of_range: ``"clamp"`` (default, flag CLAMPED) or ``"refuse"`` (raise
            EncodeError naming the value and range). NaN/inf always become zero + INVALID.
        sync: ``"flag"`` sets SYNC on the tick's last command (no extra frame; the
            default, it keeps 3 drives at 1 kHz within 70 % of 1 Mbit/s);
            ``"frame"`` appends a stand-alone SYNC frame.

    Raises:
        ValueError: a bad argument (message names the value and allowed range).
    """

    def __init__(
        self,
        n_drives: int = 3,
        *,
        tension_min_n: float = 0.0,
        tension_max_n: float = RATED_TENSION_N,
        scaling: DriveScaling | None = None,
        rated_tension_n: float = RATED_TENSION_N,
        out_of_range: OutOfRange = "clamp",
        sync: SyncMode = "flag",
    ) -> None:
        if not 1 <= n_drives <= MAX_NODES:
            raise ValueError(f"n_drives {n_drives!r} outside [1, {MAX_NODES}]")
        if not (math.isfinite(rated_tension_n) and rated_tension_n > 0):
            raise ValueError(f"rated_tension_n {rated_tension_n!r} must be finite and > 0")
        if not (math.isfinite(tension_max_n) and 0 < tension_max_n <= rated_tension_n):
            raise ValueError(
                f"tension_max_n {tension_max_n!r} N outside (0, {rated_tension_n}] N (the rating)"
            )
        if not (math.isfinite(tension_min_n) and 0 <= tension_min_n <= tension_max_n):
            raise ValueError(f"tension_min_n {tension_min_n!r} N outside [0, {tension_max_n}] N")
        if out_of_range not in ("clamp", "refuse"):
            raise ValueError(f"out_of_range {out_of_range!r} not one of 'clamp', 'refuse'")
        if sync not in ("flag", "frame"):
            raise ValueError(f"sync {sync!r} not one of 'flag', 'frame'")
        self.n_drives = n_drives
        self.scaling = scaling or DriveScaling()
        self.tension_min_n = float(tension_min_n)
        self.tension_max_n = float(tension_max_n)
        self.out_of_range: OutOfRange = out_of_range
        self.sync: SyncMode = sync
        k = self.scaling.ma_per_newton
        # inward rounding with a tolerance for binary noise (80 N × 100 = 8000.000000001)
        self.max_ma = math.floor(self.tension_max_n * k + 1e-6)
        # a range narrower than 1 mA keeps the maximum (the safety side) as the bound
        self.min_ma = min(math.ceil(self.tension_min_n * k - 1e-6), self.max_ma)
        if self.max_ma > INT16_MAX:
            raise ValueError(
                f"tension_max_n {tension_max_n} N is {self.max_ma} mA, beyond the int16 "
                f"wire range [0, {INT16_MAX}] mA; lower it or change the scaling"
            )
        self._k = k
        #: setpoints clamped / replaced as invalid since construction
        self.clamped_count = 0
        self.invalid_count = 0
        self._pack = _COMMAND.pack

    def current_ma(self, drive: int, tension_n: float) -> tuple[int, int]:
        """The wire current for ``tension_n`` on drive ``drive`` (0-based) and its flags.

        Returns:
            (current_ma, flags) with flags a combination of CLAMPED and INVALID.

        Raises:
            EncodeError: ``out_of_range="refuse"`` and the tension is outside the limits.
        """
        try:
            t = float(tension_n)
        except (TypeError, ValueError):
            t = math.nan
        if not math.isfinite(t):
            self.invalid_count += 1
            return 0, _F_INVALID
        flags = 0
        if t < self.tension_min_n or t > self.tension_max_n:
            if self.out_of_range == "refuse":
                raise EncodeError(
                    f"tension {t!r} N for drive {drive} outside "
                    f"[{self.tension_min_n}, {self.tension_max_n}] N"
                )
            flags = _F_CLAMPED
        ma = round(t * self._k) if abs(t) < 1e9 else (self.max_ma if t > 0 else self.min_ma)
        if ma > self.max_ma:
            ma, flags = self.max_ma, _F_CLAMPED
        elif ma < self.min_ma:
            ma, flags = self.min_ma, _F_CLAMPED
        if flags:
            self.clamped_count += 1
        return ma, flags

    def encode(
        self, drive: int, tension_n: float, seq: int, *, enable: bool = True, sync: bool = False,
        brake: bool = False,
    ) -> Frame:
        """One command frame for drive ``drive`` (0-based) with the limiter applied
        (``brake``: with the BRAKE flag, the holding brake commanded closed)."""
        if not 0 <= drive < self.n_drives:
            raise EncodeError(f"drive {drive!r} outside [0, {self.n_drives - 1}]")
        if not 0 <= seq <= 255:
            raise EncodeError(f"seq {seq!r} outside [0, 255]")
        flags = (_F_ENABLE if enable else 0) | (_F_SYNC if sync else 0) | (
            _F_BRAKE if brake else 0)
        # the 1 kHz path: a finite tension inside the limits is converted here at once;
        # anything else (NaN, inf, out of range, not a number) takes current_ma's way
        t = tension_n
        if type(t) is not float:
            try:
                t = float(t)
            except (TypeError, ValueError):
                t = math.nan
        if self.tension_min_n <= t <= self.tension_max_n:  # False for NaN
            ma = round(t * self._k)
            if self.min_ma <= ma <= self.max_ma:
                return Frame(ID_COMMAND_BASE + 1 + drive, self._pack(flags, seq, ma))
        ma, lim = self.current_ma(drive, t)
        return Frame(ID_COMMAND_BASE + 1 + drive, self._pack(flags | lim, seq, ma))

    def build_tick(
        self,
        setpoints_n: Sequence[float],
        seq: int,
        *,
        enable: bool | Sequence[bool] = True,
    ) -> list[Frame]:
        """All frames of one tick, to be sent as one batch, SYNC point last.

        Args:
            setpoints_n: one tension per drive, N (anything: NaN, inf, out of range).
            seq: tick counter; wrapped modulo 256 so a loop may pass its cycle count.
            enable: one flag for all drives or one per drive.

        Raises:
            EncodeError: wrong number of setpoints, or a refused value.
        """
        n = self.n_drives
        if len(setpoints_n) != n:
            raise EncodeError(f"{len(setpoints_n)} setpoints, expected {n} (one per drive)")
        seq &= 0xFF
        enables = [bool(enable)] * n if isinstance(enable, bool) else [bool(e) for e in enable]
        if len(enables) != n:
            raise EncodeError(f"{len(enables)} enable flags, expected {n}")
        last_sync = self.sync == "flag"
        frames = [
            self.encode(i, setpoints_n[i], seq, enable=enables[i], sync=last_sync and i == n - 1)
            for i in range(n)
        ]
        if not last_sync:
            frames.append(Frame(ID_SYNC, _SYNC.pack(seq)))
        return frames

    def disable_tick(self, seq: int) -> list[Frame]:
        """A tick that disables every drive with a zero setpoint (safe-stop final step)."""
        return self.build_tick([0.0] * self.n_drives, seq, enable=False)


def estop_frame(reason: int = 0) -> Frame:
    """The broadcast emergency-stop frame."""
    return encode(EStop(reason))


def config_frame(node: int, key: ConfigKey | int, value: int) -> Frame:
    """A configuration write to ``node`` (see CONFIG_RANGES for allowed values)."""
    return encode(Config(node=node, key=int(key), value=value))
