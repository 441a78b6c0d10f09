"""Fault injection at the lowest seam: wrappers around a python-can bus and a pyserial port.

Put a wrapper between a link and its transport (``CanLink(FaultyBus(bus))``,
``SerialLink(FaultySerial(port))``) and arm faults from a test or the CLI's
``--inject``; every fault is counted-down (``n`` frames), so runs stay deterministic.
The link above cannot tell an injected fault from a real one.
"""

from __future__ import annotations

import errno
import random
from collections import deque

import can
import serial
from cobs import cobs

from firmware_bridge.links import (
    BusLike,
    PortLike,
    bus_off_error_frame,
    error_passive_frame,
    protocol_error_frame,
)


class FaultyBus:
    """A python-can bus with injectable faults (duck-types the part CanLink uses).

    Faults:
        ``drop_tx(n)`` / ``drop_rx(n)``: the next n frames vanish.
        ``corrupt_rx(n)``: the next n received frames fail the controller's CRC: they
            are replaced by a protocol error frame, as real hardware reports them.
        ``truncate_rx(n)``: the next n frames arrive one byte short (a DecodeError path).
        ``fail_sends(n, code)``: the next n sends raise CanOperationError (ENOBUFS).
        ``inject_bus_off()``, ``inject_error_passive()``, ``inject(msg)``: queue a frame
            to be received next.
        ``inject_garbage(n, seed)``: queue n random standard frames.
    """

    def __init__(self, bus: BusLike) -> None:
        self.bus = bus
        self._inject: deque[can.Message] = deque()
        self._drop_tx = 0
        self._drop_rx = 0
        self._corrupt_rx = 0
        self._truncate_rx = 0
        self._fail_sends = 0
        self._fail_code = errno.ENOBUFS
        #: frames swallowed or altered by the wrapper
        self.dropped = 0
        self.corrupted = 0

    # arming -------------------------------------------------------------------
    def drop_tx(self, n: int = 1) -> None:
        self._drop_tx += n

    def drop_rx(self, n: int = 1) -> None:
        self._drop_rx += n

    def corrupt_rx(self, n: int = 1) -> None:
        self._corrupt_rx += n

    def truncate_rx(self, n: int = 1) -> None:
        self._truncate_rx += n

    def fail_sends(self, n: int = 1, code: int = errno.ENOBUFS) -> None:
        self._fail_sends += n
        self._fail_code = code

    def inject(self, msg: can.Message) -> None:
        self._inject.append(msg)

    def inject_bus_off(self) -> None:
        self.inject(bus_off_error_frame())

    def inject_error_passive(self) -> None:
        self.inject(error_passive_frame())

    def inject_garbage(self, n: int = 5, seed: int = 0) -> None:
        rng = random.Random(seed)
        for _ in range(n):
            data = bytes(rng.randrange(256) for _ in range(rng.randrange(9)))
            self.inject(
                can.Message(arbitration_id=rng.randrange(0x800), data=data, is_extended_id=False)
            )

    # bus surface --------------------------------------------------------------
    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        if self._fail_sends:
            self._fail_sends -= 1
            raise can.CanOperationError(
                f"[Errno {self._fail_code}] {errno.errorcode.get(self._fail_code, '?')} (injected)",
                error_code=self._fail_code,
            )
        if self._drop_tx:
            self._drop_tx -= 1
            self.dropped += 1
            return
        self.bus.send(msg, timeout=timeout)

    def recv(self, timeout: float | None = None) -> can.Message | None:
        if self._inject:
            return self._inject.popleft()
        while True:
            msg = self.bus.recv(timeout=timeout)
            if msg is None or msg.is_error_frame:
                return msg
            if self._drop_rx:
                self._drop_rx -= 1
                self.dropped += 1
                timeout = 0.0
                continue
            if self._corrupt_rx:
                self._corrupt_rx -= 1
                self.corrupted += 1
                return protocol_error_frame()
            if self._truncate_rx and len(msg.data):
                self._truncate_rx -= 1
                self.corrupted += 1
                return can.Message(
                    arbitration_id=msg.arbitration_id,
                    data=bytes(msg.data[:-1]),
                    is_extended_id=msg.is_extended_id,
                )
            return msg

    def shutdown(self) -> None:
        self.bus.shutdown()


def corrupt_crc(encoded: bytes) -> bytes:
    """The same COBS frame (without delimiter) with one CRC bit flipped: a sure CRC error.

    Bytes that are not valid COBS get one bit flipped instead (never creating a 0x00).
    """
    try:
        packet = bytearray(cobs.decode(encoded))
    except cobs.DecodeError:
        packet = bytearray()
    if len(packet) >= 2:
        packet[-1] ^= 0x01
        return cobs.encode(bytes(packet))
    buf = bytearray(encoded)
    if buf:
        buf[-1] = buf[-1] ^ 0x40 or 0x20
    return bytes(buf)


class FaultySerial:
    """A pyserial port with injectable faults (duck-types the part SerialLink uses).

    Faults:
        ``drop_rx_frames(n)``: the next n received frames (up to their 0x00) vanish.
        ``corrupt_rx(n)``: flip one CRC bit in each of the next n complete frames
            received (a sure CRC error, see :func:`corrupt_crc`).
        ``inject_garbage(data)``: bytes delivered before the next real ones.
        ``drop_tx_writes(n)``: the next n writes vanish.
        ``disconnect()``: every later read and write raises SerialException.
    """

    def __init__(self, port: PortLike) -> None:
        self.port = port
        self._garbage = bytearray()
        self._drop_frames = 0
        self._corrupt = 0
        self._drop_writes = 0
        self._gone = False

    @property
    def timeout(self) -> float | None:
        return self.port.timeout

    @timeout.setter
    def timeout(self, value: float | None) -> None:
        self.port.timeout = value

    def drop_rx_frames(self, n: int = 1) -> None:
        self._drop_frames += n

    def corrupt_rx(self, n: int = 1) -> None:
        self._corrupt += n

    def inject_garbage(self, data: bytes) -> None:
        self._garbage += data

    def drop_tx_writes(self, n: int = 1) -> None:
        self._drop_writes += n

    def disconnect(self) -> None:
        self._gone = True

    @property
    def in_waiting(self) -> int:
        if self._gone:
            raise serial.SerialException("device disconnected (injected)")
        return self.port.in_waiting + len(self._garbage)

    def read(self, size: int = 1) -> bytes:
        if self._gone:
            raise serial.SerialException("device disconnected (injected)")
        data = bytes(self._garbage) + self.port.read(max(size - len(self._garbage), 0))
        self._garbage.clear()
        if self._drop_frames and data:
            out = bytearray()
            for part in data.split(b"\x00")[:-1]:
                if self._drop_frames:
                    self._drop_frames -= 1
                    continue
                out += part + b"\x00"
            out += data.split(b"\x00")[-1]
            data = bytes(out)
        if self._corrupt and data:
            parts = data.split(b"\x00")
            for i, part in enumerate(parts[:-1]):  # complete frames only
                if self._corrupt and part:
                    parts[i] = corrupt_crc(part)
                    self._corrupt -= 1
            data = b"\x00".join(parts)
        return data

    def write(self, data: bytes) -> int | None:
        if self._gone:
            raise serial.SerialException("device disconnected (injected)")
        if self._drop_writes:
            self._drop_writes -= 1
            return len(data)
        return self.port.write(data)

    def close(self) -> None:
        self.port.close()
