"""Serial framing: the CAN payloads carried over a byte stream.

One frame on the wire is ``COBS(id_lo id_hi payload crc_hi crc_lo) 0x00``: the 11-bit
identifier as uint16 little-endian, the same payload bytes as on CAN, and the
CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF, no reflection, no final xor;
``binascii.crc_hqx(data, 0xFFFF)``) over id and payload, appended big-endian. COBS
removes every 0x00 from the packet so 0x00 delimits frames: a receiver resynchronises
at the next 0x00 after any garbage.
"""

from __future__ import annotations

import binascii
import struct
from dataclasses import dataclass

from cobs import cobs

from firmware_bridge.codec import MAX_STANDARD_ID, Frame
from firmware_bridge.errors import CrcError, DecodeError, EncodeError

_ID = struct.Struct("<H")
_CRC = struct.Struct(">H")
#: Largest packet before COBS: 2-byte id + 8 payload bytes + 2-byte CRC.
MAX_PACKET = 12
#: Largest COBS-encoded frame without its delimiter.
MAX_ENCODED = MAX_PACKET + 1
DELIMITER = b"\x00"


def crc16(data: bytes) -> int:
    """CRC-16/CCITT-FALSE of ``data`` (check value of b"123456789" is 0x29B1)."""
    return binascii.crc_hqx(data, 0xFFFF)


def encode_frame(frame: Frame) -> bytes:
    """The delimited serial encoding of one frame.

    Raises:
        EncodeError: identifier beyond 11 bits or payload longer than 8 bytes.
    """
    if not 0 <= frame.arbitration_id <= MAX_STANDARD_ID:
        raise EncodeError(f"identifier {frame.arbitration_id!r} outside [0, 0x7ff]")
    if len(frame.data) > 8:
        raise EncodeError(f"payload of {len(frame.data)} bytes outside [0, 8]")
    body = _ID.pack(frame.arbitration_id) + frame.data
    return cobs.encode(body + _CRC.pack(crc16(body))) + DELIMITER


def encode_frames(frames: list[Frame]) -> bytes:
    """A batch of frames as one byte string (written to the port in one call)."""
    return b"".join([encode_frame(f) for f in frames])


def _decode_raw(encoded: bytes) -> tuple[int, bytes]:
    """``(identifier, payload)`` of one frame's COBS bytes; see :func:`decode_packet`.

    The CRC is checked as the residue of the whole packet: CRC-16/CCITT-FALSE over the
    body followed by its CRC (big-endian) is 0 exactly when the CRC matches (no
    reflection, no final xor), so no slice of the packet is built for the check.
    """
    if len(encoded) > MAX_ENCODED:
        raise DecodeError(f"serial frame of {len(encoded)} bytes, at most {MAX_ENCODED}")
    try:
        packet = _cobs_decode(encoded)
    except cobs.DecodeError as exc:
        raise DecodeError(f"invalid COBS: {exc}") from None
    if len(packet) < 4:
        raise DecodeError(f"serial packet of {len(packet)} bytes, at least 4")
    if _crc_hqx(packet, 0xFFFF):
        body, (crc,) = packet[:-2], _CRC.unpack(packet[-2:])
        raise CrcError(f"CRC 0x{crc:04x} != computed 0x{crc16(body):04x}")
    ident = packet[0] | packet[1] << 8
    if ident > MAX_STANDARD_ID:
        raise DecodeError(f"identifier 0x{ident:x} beyond 11 bits")
    return ident, packet[2:-2]


_cobs_decode = cobs.decode
_crc_hqx = binascii.crc_hqx


def decode_packet(encoded: bytes) -> Frame:
    """One frame from its COBS bytes (without the 0x00 delimiter).

    Raises:
        CrcError: the CRC does not match.
        DecodeError: invalid COBS, too short or too long, identifier beyond 11 bits.
    """
    ident, payload = _decode_raw(encoded)
    return Frame(ident, bytes(payload))


@dataclass
class StreamStats:
    """Counters of a :class:`StreamDecoder` (all monotonic)."""

    frames: int = 0
    crc_errors: int = 0
    framing_errors: int = 0  # invalid COBS, bad length or identifier
    overruns: int = 0  # bytes discarded because no delimiter came in time
    bytes_in: int = 0


class StreamDecoder:
    """Incremental decoder of a serial byte stream; never raises on bad input.

    ``feed`` returns the frames completed by the new bytes; anything invalid is
    dropped and counted in :attr:`stats`, and decoding resumes after the next 0x00.
    """

    def __init__(self) -> None:
        self.stats = StreamStats()
        self._buf = bytearray()
        self._discarding = False

    def reset(self) -> None:
        """Drop any partial frame (e.g. after reopening the port)."""
        self._buf.clear()
        self._discarding = False

    def feed(self, data: bytes) -> list[Frame]:
        """Consume ``data``; returns the valid frames it completed, in order."""
        return [Frame(ident, bytes(payload)) for ident, payload in self.feed_raw(data)]

    def feed_raw(self, data: bytes) -> list[tuple[int, bytes]]:
        """:meth:`feed` as ``(identifier, payload)`` pairs (the 1 kHz path: no Frame)."""
        out: list[tuple[int, bytes]] = []
        stats = self.stats
        stats.bytes_in += len(data)
        parts = bytes(data).split(DELIMITER)
        last_i = len(parts) - 1
        buf = self._buf
        for i, part in enumerate(parts):
            if self._discarding:
                stats.overruns += len(part)
                if i != last_i:
                    self._discarding = False
                continue
            if i == last_i:
                buf += part
                if len(buf) > MAX_ENCODED:  # garbage without delimiter: skip to next 0x00
                    stats.overruns += len(buf)
                    buf.clear()
                    self._discarding = True
                continue
            if buf:
                buf += part
                chunk = bytes(buf)
                buf.clear()
            else:
                chunk = part  # the whole frame came in this read: no copy
            if not chunk:
                continue  # back-to-back delimiters (idle fill, or a resync marker)
            try:
                out.append(_decode_raw(chunk))
            except CrcError:
                stats.crc_errors += 1
            except DecodeError:
                stats.framing_errors += 1
            else:
                stats.frames += 1
        return out
