"""Links that carry the protocol's frames: CAN (python-can) and serial (pyserial).

Both share one small surface, built for the 1 kHz loop:

* ``send_batch(frames) -> int``: sends a tick's frames in order; a failed send is
  counted and the rest of that batch dropped (never retried later: a late setpoint
  is worse than none, the drive's watchdog covers the gap).
* ``poll() -> list[Message]``: non-blocking; returns every decoded message waiting.
  Undecodable frames, error frames and CRC errors are counted in :attr:`Link.stats`;
  nothing on this path raises for bad input or a failing transport.
* ``poll_feedback(until) -> (feedback, messages)``: the same, for the 1 kHz cycle:
  feedback frames as plain tuples (one struct unpack each, no message object), the
  rest decoded; ``until=(node, seq)`` stops after that node's feedback of that tick,
  leaving later frames queued, so a cycle whose feedback is in needs no read that
  finds the queue empty.
* ``health()`` / ``check()``: the link's condition as a value, or as an exception
  (:class:`~firmware_bridge.errors.BusOffError`, :class:`~firmware_bridge.errors.LinkError`).
* ``wait_for(predicate, timeout_s)``: blocking helper with a deadline for
  configuration handshakes and tests (not for the loop); raises LinkTimeout.

Open them with :meth:`CanLink.open` / :meth:`SerialLink.open` (or :func:`open_link`):
the message set's load is checked against the bitrate **before** the transport is
touched.
"""

from __future__ import annotations

import enum
import errno
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from types import TracebackType
from typing import Any, Protocol

import can
import serial

from firmware_bridge import busload, codec, framing
from firmware_bridge.codec import Frame, Message
from firmware_bridge.errors import BusOffError, DecodeError, LinkError, LinkTimeout

# SocketCAN error-frame layout (linux/can/error.h): class bits in the identifier,
# controller status in data[1].
CAN_ERR_TX_TIMEOUT = 0x001
CAN_ERR_CRTL = 0x004
CAN_ERR_PROT = 0x008
CAN_ERR_ACK = 0x020
CAN_ERR_BUSOFF = 0x040
CAN_ERR_BUSERROR = 0x080
CAN_ERR_RESTARTED = 0x100
CAN_ERR_CRTL_RX_WARNING = 0x04
CAN_ERR_CRTL_TX_WARNING = 0x08
CAN_ERR_CRTL_RX_PASSIVE = 0x10
CAN_ERR_CRTL_TX_PASSIVE = 0x20
CAN_ERR_CRTL_ACTIVE = 0x40


class BusState(enum.Enum):
    """Error state of the CAN controller as learnt from error frames."""

    ACTIVE = "active"
    WARNING = "warning"
    PASSIVE = "passive"
    BUS_OFF = "bus-off"


@dataclass
class LinkStats:
    """Monotonic counters of a link.

    Attributes:
        frames_sent, frames_received: protocol frames through the link.
        send_errors: sends that raised (ENOBUFS, controller errors, I/O errors).
        enobufs: of those, ENOBUFS (socketcan's full transmit queue).
        dropped_tx: frames not sent because an earlier frame of their batch failed.
        decode_errors: frames received that are not valid protocol messages.
        error_frames: CAN error frames received.
        bus_off_events: transitions into bus-off.
        crc_errors, framing_errors, overruns: serial stream decoder counters.
    """

    frames_sent: int = 0
    frames_received: int = 0
    send_errors: int = 0
    enobufs: int = 0
    dropped_tx: int = 0
    decode_errors: int = 0
    error_frames: int = 0
    bus_off_events: int = 0
    crc_errors: int = 0
    framing_errors: int = 0
    overruns: int = 0


@dataclass(frozen=True)
class LinkHealth:
    """A link's condition at one instant.

    Attributes:
        ok: the link can carry commands (not lost, not bus-off, not closed).
        bus_state: CAN error state (ACTIVE for serial).
        lost: the transport is gone (device unplugged, firmware process died).
        reason: human-readable cause when not ok, "" otherwise.
    """

    ok: bool
    bus_state: BusState
    lost: bool
    reason: str


class Link:
    """Behaviour shared by CAN and serial links (see the module docstring)."""

    def __init__(self) -> None:
        self.stats = LinkStats()
        self.lost = False
        self.lost_reason = ""
        self.bus_state = BusState.ACTIVE
        self.closed = False
        #: seconds spent blocked in the transport's waiting reads (``recv`` with a
        #: timeout): time in which the peer, not this host, works. Monotonic; the HAL
        #: takes differences to keep waits out of the host's work per cycle.
        self.blocked_s = 0.0

    # -- interface ------------------------------------------------------------
    def send_batch(self, frames: Iterable[Frame]) -> int:
        """Send frames in order; returns how many were sent."""
        raise NotImplementedError

    def _read_frames(self, timeout_s: float) -> list[Frame]:
        """Frames available now (timeout 0) or within ``timeout_s``."""
        raise NotImplementedError

    def _read_raw(self, until: tuple[int, int] | None) -> list[tuple[int, Any]]:
        """``(identifier, payload)`` of the frames waiting now (non-blocking); a link
        may stop after the feedback frame ``until`` names (see :meth:`poll_feedback`)."""
        return [(f.arbitration_id, f.data) for f in self._read_frames(0.0)]

    def close(self) -> None:
        """Release the transport (idempotent)."""
        self.closed = True

    # -- shared ---------------------------------------------------------------
    def send(self, frame: Frame) -> bool:
        """Send one frame (e.g. e-stop, config); True when it went out."""
        return self.send_batch([frame]) == 1

    def _decode(self, frames: list[Frame]) -> list[Message]:
        out: list[Message] = []
        decode = codec.decode
        for f in frames:
            try:
                out.append(decode(f.arbitration_id, f.data))
            except DecodeError:
                self.stats.decode_errors += 1
        self.stats.frames_received += len(out)
        return out

    def poll(self) -> list[Message]:
        """Every decoded message waiting now, without blocking; never raises."""
        if self.closed or self.lost:
            return []
        return self._decode(self._read_frames(0.0))

    def poll_feedback(
        self, until: tuple[int, int] | None = None
    ) -> tuple[list[tuple[int, int, int, int, int]], list[Message]]:
        """What :meth:`poll` returns, split for the 1 kHz cycle (never raises).

        Args:
            until: ``(node, seq)``: stop reading after the feedback of ``node`` that
                echoes ``seq`` (the last drive's answer to the tick just sent); later
                frames stay queued for the next poll. CAN only (a serial read takes
                every byte waiting); None reads everything waiting.

        Returns:
            (feedback, messages): feedback as ``(node, count, current_ma, status,
            seq)`` tuples (:func:`firmware_bridge.codec.unpack_feedback`, the status
            byte raw), in arrival order; every other frame decoded as by :meth:`poll`.
            Invalid frames are counted in ``stats.decode_errors`` as by :meth:`poll`.
        """
        if self.closed or self.lost:
            return [], []
        fb: list[tuple[int, int, int, int, int]] = []
        other: list[Message] = []
        unpack = codec.unpack_feedback
        decode = codec.decode
        lo, hi = _FEEDBACK_LO, _FEEDBACK_HI
        bad = 0
        for ident, data in self._read_raw(until):
            try:
                if lo <= ident <= hi:
                    fb.append((ident - codec.ID_FEEDBACK_BASE, *unpack(data)))
                else:
                    other.append(decode(ident, data))
            except DecodeError:
                bad += 1
        stats = self.stats
        stats.decode_errors += bad
        stats.frames_received += len(fb) + len(other)
        return fb, other

    def recv(self, timeout_s: float) -> list[Message]:
        """Block up to ``timeout_s`` for at least one frame; returns decoded messages."""
        if self.closed or self.lost:
            return []
        return self._decode(self._read_frames(timeout_s))

    def wait_for(
        self, predicate: Callable[[Message], bool], timeout_s: float
    ) -> tuple[Message, list[Message]]:
        """Block until a message satisfies ``predicate`` (deadline ``timeout_s``).

        Returns:
            (the matching message, every message received meanwhile, in order).

        Raises:
            LinkTimeout: nothing matched before the deadline.
            LinkError: the link was lost meanwhile.
        """
        deadline = time.monotonic() + timeout_s
        seen: list[Message] = []
        while True:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                raise LinkTimeout(f"no matching message within {timeout_s} s")
            for msg in self.recv(remaining):
                seen.append(msg)
                if predicate(msg):
                    return msg, seen
            if self.lost:
                raise LinkError(f"link lost while waiting: {self.lost_reason}")

    @property
    def ok(self) -> bool:
        """The link can carry commands: :meth:`health` ``.ok`` without building it."""
        return not (self.closed or self.lost) and self.bus_state is not BusState.BUS_OFF \
            and self.bus_state is not BusState.PASSIVE

    def health(self) -> LinkHealth:
        """The link's condition as a value (for the supervisor)."""
        if self.closed:
            return LinkHealth(False, self.bus_state, self.lost, "link closed")
        if self.lost:
            return LinkHealth(False, self.bus_state, True, self.lost_reason)
        if self.bus_state is BusState.BUS_OFF:
            return LinkHealth(False, self.bus_state, False, "CAN bus-off")
        if self.bus_state is BusState.PASSIVE:
            return LinkHealth(False, self.bus_state, False, "CAN error-passive")
        return LinkHealth(True, self.bus_state, False, "")

    def check(self) -> None:
        """Raise the exception matching :meth:`health` when the link is not ok.

        Raises:
            BusOffError: bus-off or error-passive.
            LinkError: lost or closed.
        """
        h = self.health()
        if h.ok:
            return
        if h.bus_state in (BusState.BUS_OFF, BusState.PASSIVE) and not h.lost:
            raise BusOffError(h.reason)
        raise LinkError(h.reason)

    def _mark_lost(self, reason: str) -> None:
        if not self.lost:
            self.lost = True
            self.lost_reason = reason

    def __enter__(self) -> Link:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()


# ---------------------------------------------------------------------- CAN
class BusLike(Protocol):
    """What CanLink needs of a python-can bus (a fault wrapper may stand in)."""

    def send(self, msg: can.Message, timeout: float | None = None) -> None: ...

    def recv(self, timeout: float | None = None) -> can.Message | None: ...

    def shutdown(self) -> None: ...


class _Message(can.Message):
    """A ``can.Message`` that copies itself cheaply.

    python-can's ``virtual`` bus deep-copies every frame it carries, once per
    receiver; through ``copy.deepcopy`` that costs ~15 µs a frame, a third of a 1 kHz
    tick for six frames. The fields are immutable but the payload, so copying it
    directly gives the same independent message.
    """

    __slots__ = ()

    def __deepcopy__(self, memo: dict[int, object] | None) -> _Message:
        # slot by slot, without Message.__init__'s argument handling (half the cost)
        new = _new_message(_Message)
        new.timestamp = self.timestamp
        new.arbitration_id = self.arbitration_id
        new.is_extended_id = self.is_extended_id
        new.is_remote_frame = self.is_remote_frame
        new.is_error_frame = self.is_error_frame
        new.channel = self.channel
        new.dlc = self.dlc
        new.data = bytearray(self.data)
        new.is_fd = self.is_fd
        new.is_rx = self.is_rx
        new.bitrate_switch = self.bitrate_switch
        new.error_state_indicator = self.error_state_indicator
        return new


_new_message = can.Message.__new__
_FEEDBACK_LO, _FEEDBACK_HI = codec.FEEDBACK_IDS[0], codec.FEEDBACK_IDS[-1]


def can_message(frame: Frame) -> can.Message:
    """The python-can message for a protocol frame: always an 11-bit (2.0A) identifier."""
    return _Message(
        arbitration_id=frame.arbitration_id,
        data=frame.data,
        is_extended_id=False,
        check=False,
    )


class CanLink(Link):
    """The protocol over a python-can bus (socketcan, virtual, pcan, …).

    Bus-off and error-passive are learnt from error frames in the SocketCAN layout
    (CAN_ERR_BUSOFF in the identifier, CAN_ERR_CRTL with RX/TX_PASSIVE in data[1]);
    CAN_ERR_RESTARTED or CRTL_ACTIVE returns to ACTIVE, ``stats.bus_off_events``
    keeps the history. The link uses no Notifier: ``poll`` reads the bus directly.

    Args:
        bus: an open bus (the link shuts it down on close when ``owns_bus``).
    """

    def __init__(self, bus: BusLike, *, owns_bus: bool = True) -> None:
        super().__init__()
        self.bus = bus
        self._owns_bus = owns_bus
        self.load: busload.BusLoad | None = None
        #: one message per identifier sent, refilled for each frame: python-can's
        #: ``send`` copies (virtual bus) or packs (socketcan) it before returning, so
        #: the 1 kHz path builds no message object
        self._tx: dict[int, can.Message] = {}

    @classmethod
    def open(
        cls,
        interface: str = "virtual",
        channel: str = "paradapt",
        bitrate: int = 1_000_000,
        *,
        rate_hz: float = 1000.0,
        n_drives: int = 3,
        max_load: float = busload.MAX_LOAD,
        **bus_kwargs: Any,
    ) -> CanLink:
        """Check the load, then open ``can.Bus(interface=..., channel=..., bitrate=...)``.

        Raises:
            ValueError: the message set does not fit ``bitrate`` (nothing was opened).
            LinkError: python-can could not open the bus.
        """
        load = busload.check_can_fits(rate_hz, n_drives, bitrate, max_load)
        kwargs = dict(bus_kwargs)
        if interface != "virtual":
            kwargs["bitrate"] = bitrate
        try:
            bus = can.Bus(interface=interface, channel=channel, **kwargs)
        except (can.CanError, OSError, ImportError, ValueError) as exc:
            raise LinkError(
                f"cannot open CAN interface {interface!r} channel {channel!r}: {exc}"
            ) from exc
        link = cls(bus)
        link.load = load
        return link

    def send_batch(self, frames: Iterable[Frame]) -> int:
        """Send in order; on the first failure count it and drop the rest of the batch."""
        batch = list(frames)
        if self.closed:
            self.stats.dropped_tx += len(batch)
            return 0
        sent = 0
        send = self.bus.send
        tx = self._tx
        for frame in batch:
            msg = tx.get(frame.arbitration_id)
            if msg is None:
                msg = tx[frame.arbitration_id] = can_message(frame)
            else:
                data = frame.data
                msg.data = bytearray(data)
                msg.dlc = len(data)
            try:
                send(msg, timeout=0.0)
            except (can.CanError, OSError) as exc:
                self.stats.send_errors += 1
                code = getattr(exc, "error_code", None) or getattr(exc, "errno", None)
                if code == errno.ENOBUFS:
                    self.stats.enobufs += 1
                self.stats.dropped_tx += len(batch) - sent - 1
                break
            sent += 1
        self.stats.frames_sent += sent
        return sent

    def _read_frames(self, timeout_s: float) -> list[Frame]:
        out: list[Frame] = []
        timeout = timeout_s
        while len(out) < 4096:
            try:
                if timeout > 0:
                    t0 = time.perf_counter()
                    try:
                        msg = self.bus.recv(timeout=timeout)
                    finally:
                        self.blocked_s += time.perf_counter() - t0
                else:
                    msg = self.bus.recv(timeout=timeout)
            except (can.CanError, OSError) as exc:
                self._mark_lost(f"CAN receive failed: {exc}")
                break
            if msg is None:
                break
            timeout = 0.0  # after the first frame, only what is already waiting
            if msg.is_error_frame:
                self._on_error_frame(msg)
                continue
            if msg.is_extended_id or msg.is_remote_frame:
                self.stats.decode_errors += 1
                continue
            out.append(Frame(msg.arbitration_id, bytes(msg.data)))
        return out

    def _read_raw(self, until: tuple[int, int] | None) -> list[tuple[int, Any]]:
        """The frames waiting now as ``(identifier, payload)``; with ``until`` stops
        after the feedback frame it names (:meth:`Link.poll_feedback`)."""
        out: list[tuple[int, Any]] = []
        recv = self.bus.recv
        stop_id, stop_seq = (-1, -1) if until is None else (
            codec.ID_FEEDBACK_BASE + until[0], until[1])
        seq_byte = codec.FEEDBACK_SEQ_BYTE
        while len(out) < 4096:
            try:
                msg = recv(timeout=0.0)
            except (can.CanError, OSError) as exc:
                self._mark_lost(f"CAN receive failed: {exc}")
                break
            if msg is None:
                break
            if msg.is_error_frame:
                self._on_error_frame(msg)
                continue
            if msg.is_extended_id or msg.is_remote_frame:
                self.stats.decode_errors += 1
                continue
            ident, data = msg.arbitration_id, msg.data
            out.append((ident, data))
            if ident == stop_id and len(data) > seq_byte and data[seq_byte] == stop_seq:
                break
        return out

    def _on_error_frame(self, msg: can.Message) -> None:
        self.stats.error_frames += 1
        cls_bits = msg.arbitration_id
        ctrl = msg.data[1] if len(msg.data) > 1 else 0
        if cls_bits & CAN_ERR_BUSOFF:
            if self.bus_state is not BusState.BUS_OFF:
                self.stats.bus_off_events += 1
            self.bus_state = BusState.BUS_OFF
        elif cls_bits & CAN_ERR_RESTARTED:
            self.bus_state = BusState.ACTIVE
        elif cls_bits & CAN_ERR_CRTL:
            if ctrl & (CAN_ERR_CRTL_RX_PASSIVE | CAN_ERR_CRTL_TX_PASSIVE):
                if self.bus_state is not BusState.BUS_OFF:
                    self.bus_state = BusState.PASSIVE
            elif ctrl & (CAN_ERR_CRTL_RX_WARNING | CAN_ERR_CRTL_TX_WARNING):
                if self.bus_state is BusState.ACTIVE:
                    self.bus_state = BusState.WARNING
            elif ctrl & CAN_ERR_CRTL_ACTIVE and self.bus_state is not BusState.BUS_OFF:
                self.bus_state = BusState.ACTIVE

    def close(self) -> None:
        """Shut the bus down if this link owns it (idempotent)."""
        if self.closed:
            return
        self.closed = True
        if self._owns_bus:
            try:
                self.bus.shutdown()
            except (can.CanError, OSError):
                pass


def bus_off_error_frame() -> can.Message:
    """An error frame as SocketCAN reports bus-off (for fault injection and tests)."""
    return can.Message(
        arbitration_id=CAN_ERR_BUSOFF, is_error_frame=True, is_extended_id=False, data=bytes(8)
    )


def error_passive_frame() -> can.Message:
    """An error frame as SocketCAN reports a controller gone error-passive."""
    data = bytes([0, CAN_ERR_CRTL_RX_PASSIVE | CAN_ERR_CRTL_TX_PASSIVE, 0, 0, 0, 0, 0, 0])
    return can.Message(
        arbitration_id=CAN_ERR_CRTL, is_error_frame=True, is_extended_id=False, data=data
    )


def protocol_error_frame() -> can.Message:
    """An error frame for a frame the controller rejected (bad CRC, stuffing, form)."""
    data = bytes([0, 0, 0x08, 0, 0, 0, 0, 0])
    return can.Message(
        arbitration_id=CAN_ERR_PROT | CAN_ERR_BUSERROR,
        is_error_frame=True,
        is_extended_id=False,
        data=data,
    )


# ------------------------------------------------------------------- serial
class PortLike(Protocol):
    """What SerialLink needs of a pyserial port (a fault wrapper may stand in)."""

    timeout: float | None

    @property
    def in_waiting(self) -> int: ...

    def read(self, size: int = 1) -> bytes: ...

    def write(self, data: bytes) -> int | None: ...

    def close(self) -> None: ...


#: bytes asked for by a non-blocking serial read (a tick's feedback is 3 × 13 bytes)
_READ_SIZE = 4096


class SerialLink(Link):
    """The protocol over a byte stream: COBS frames with CRC-16 (see framing.py).

    A read that finds the device gone (a pty whose firmware process died, an
    unplugged adapter) marks the link lost: ``health().lost`` and ``check()`` raising
    LinkError. The port is used non-blocking (timeout 0).

    Args:
        port: an open pyserial port (closed by the link when ``owns_port``).
    """

    #: Baud rate for 3 drives at 1 kHz (115 200 cannot carry them; see busload).
    DEFAULT_BAUDRATE = 1_000_000

    def __init__(self, port: PortLike, *, owns_port: bool = True) -> None:
        super().__init__()
        self.port = port
        self._owns_port = owns_port
        self.decoder = framing.StreamDecoder()
        self.load: busload.SerialLoad | None = None
        self.port.timeout = 0

    @classmethod
    def open(
        cls,
        url: str,
        baudrate: int = DEFAULT_BAUDRATE,
        *,
        rate_hz: float = 1000.0,
        n_drives: int = 3,
        max_load: float = busload.MAX_LOAD,
    ) -> SerialLink:
        """Check the load, then open ``serial.serial_for_url(url, baudrate)`` non-blocking.

        ``url`` is any pyserial URL (``loop://``, ``socket://127.0.0.1:port``) or a device
        / pty path.

        Raises:
            ValueError: the message set does not fit ``baudrate`` (e.g. 115 200 for
                3 drives at 1 kHz), nothing was opened.
            LinkError: the port could not be opened.
        """
        if not url:
            raise ValueError("serial port '' is empty: give a device path or pyserial URL")
        load = busload.check_serial_fits(rate_hz, n_drives, baudrate, max_load)
        try:
            port = serial.serial_for_url(url, baudrate=baudrate, timeout=0, write_timeout=0.1)
        except (serial.SerialException, OSError, ValueError) as exc:
            raise LinkError(f"cannot open serial port {url!r}: {exc}") from exc
        link = cls(port)
        link.load = load
        return link

    def send_batch(self, frames: Iterable[Frame]) -> int:
        """Write the whole batch in one call; on failure count it, mark lost if gone."""
        batch = list(frames)
        if self.closed or self.lost:
            self.stats.dropped_tx += len(batch)
            return 0
        try:
            self.port.write(framing.encode_frames(batch))
        except serial.SerialTimeoutException:
            self.stats.send_errors += 1
            self.stats.dropped_tx += len(batch)
            return 0
        except (serial.SerialException, OSError) as exc:
            self.stats.send_errors += 1
            self.stats.dropped_tx += len(batch)
            self._mark_lost(f"serial write failed: {exc}")
            return 0
        self.stats.frames_sent += len(batch)
        return len(batch)

    def _read_bytes(self, timeout_s: float) -> bytes:
        port = self.port
        try:
            if timeout_s > 0:
                port.timeout = timeout_s
                t0 = time.perf_counter()
                try:
                    first = port.read(1)
                finally:
                    self.blocked_s += time.perf_counter() - t0
                    port.timeout = 0
                if not first:
                    return b""
                return first + port.read(max(port.in_waiting, 0))
            # one read of whatever is waiting (timeout 0: pyserial returns what it has,
            # up to the size; a socket or pty read the same) — not in_waiting first,
            # a second system call; size >= 1 so pyserial's select sees a hung-up pty
            # (it then raises)
            return port.read(_READ_SIZE)
        except (serial.SerialException, OSError, TypeError) as exc:
            self._mark_lost(f"serial device gone: {exc}")
            return b""

    def _read_frames(self, timeout_s: float) -> list[Frame]:
        return [Frame(ident, bytes(data)) for ident, data in self._read_pairs(timeout_s)]

    def _read_raw(self, until: tuple[int, int] | None) -> list[tuple[int, Any]]:
        return self._read_pairs(0.0)  # a byte stream: every byte waiting is taken

    def _read_pairs(self, timeout_s: float) -> list[tuple[int, Any]]:
        data = self._read_bytes(timeout_s)
        if not data:
            return []
        pairs = self.decoder.feed_raw(data)
        s = self.decoder.stats
        self.stats.crc_errors = s.crc_errors
        self.stats.framing_errors = s.framing_errors
        self.stats.overruns = s.overruns
        return pairs

    def close(self) -> None:
        """Close the port if this link owns it (idempotent)."""
        if self.closed:
            return
        self.closed = True
        if self._owns_port:
            try:
                self.port.close()
            except (serial.SerialException, OSError):
                pass


def open_link(
    transport: str,
    *,
    interface: str = "virtual",
    channel: str = "paradapt",
    bitrate: int = 1_000_000,
    port: str = "",
    baudrate: int = SerialLink.DEFAULT_BAUDRATE,
    rate_hz: float = 1000.0,
    n_drives: int = 3,
) -> Link:
    """Open a link by transport name (``"can"`` or ``"serial"``).

    Raises:
        ValueError: unknown transport, missing port, or a rate the message set cannot
            fit (checked before anything is opened).
        LinkError: the transport could not be opened.
    """
    if transport == "can":
        return CanLink.open(interface, channel, bitrate, rate_hz=rate_hz, n_drives=n_drives)
    if transport == "serial":
        if not port:
            raise ValueError("serial transport needs a port (device path or pyserial URL)")
        return SerialLink.open(port, baudrate, rate_hz=rate_hz, n_drives=n_drives)
    raise ValueError(f"transport {transport!r} not one of 'can', 'serial'")
