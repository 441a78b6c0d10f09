"""Serial framing (COBS + CRC-16) and the bus-load arithmetic."""

from __future__ import annotations

import pytest

from firmware_bridge import busload, framing
from firmware_bridge.codec import Frame
from firmware_bridge.errors import CrcError, DecodeError, EncodeError


def crc_ccitt_false_bitwise(data: bytes) -> int:
    """Reference CRC-16/CCITT-FALSE, bit by bit (independent of binascii)."""
    crc = 0xFFFF
    for byte in data:
        crc ^= byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) if crc & 0x8000 else crc << 1
            crc &= 0xFFFF
    return crc


def test_crc_check_value_and_reference() -> None:
    assert framing.crc16(b"123456789") == 0x29B1  # the catalogued check value
    body = bytes.fromhex("01 02 03 05 40 1f")
    assert framing.crc16(body) == crc_ccitt_false_bitwise(body) == 0x910D


def test_golden_serial_bytes() -> None:
    # id 0x201 LE = 01 02, payload 03 05 40 1f, CRC 0x910d big-endian; no zero inside,
    # so COBS prepends 0x09 (distance to the implicit trailing zero)
    frame = Frame(0x201, bytes.fromhex("03 05 40 1f"))
    assert framing.encode_frame(frame) == bytes.fromhex("09 01 02 03 05 40 1f 91 0d 00")
    # SYNC seq 0: packet 80 00 00 f7 c6 -> COBS 02 80 | 01 | 03 f7 c6
    sync = Frame(0x080, b"\x00")
    assert crc_ccitt_false_bitwise(bytes.fromhex("80 00 00")) == 0xF7C6
    assert framing.encode_frame(sync) == bytes.fromhex("02 80 01 03 f7 c6 00")
    dec = framing.StreamDecoder()
    assert dec.feed(bytes.fromhex("09 01 02 03 05 40 1f 91 0d 00 02 80 01 03 f7 c6 00")) == [
        frame,
        sync,
    ]


def test_decode_packet_errors() -> None:
    good = framing.encode_frame(Frame(0x201, bytes.fromhex("03 05 40 1f")))[:-1]
    bad_crc = good[:-1] + bytes([good[-1] ^ 0x01])
    with pytest.raises(CrcError, match="CRC"):
        framing.decode_packet(bad_crc)
    with pytest.raises(DecodeError, match="at least 4"):
        framing.decode_packet(bytes.fromhex("03 01 02"))
    with pytest.raises(DecodeError, match="at most 13"):
        framing.decode_packet(bytes(range(1, 20)))
    with pytest.raises(EncodeError, match="identifier 2048"):
        framing.encode_frame(Frame(0x800, b""))
    with pytest.raises(EncodeError, match="payload of 9 bytes"):
        framing.encode_frame(Frame(0x100, bytes(9)))


def test_stream_resync_after_garbage_and_split_reads() -> None:
    frames = [Frame(0x181 + i, bytes([i, 0, 0, 0, 0xE8, 3, 1, 7])) for i in range(3)]
    wire = framing.encode_frames(frames)
    dec = framing.StreamDecoder()
    # garbage without a delimiter (longer than any frame), then the frames split anywhere
    stream = bytes(range(1, 60)) + b"\x00" + wire
    out = []
    for i in range(0, len(stream), 5):
        out += dec.feed(stream[i : i + 5])
    assert out == frames
    assert dec.stats.frames == 3 and dec.stats.overruns == 59 and dec.stats.crc_errors == 0


def test_stream_counts_crc_and_framing_errors_and_keeps_going() -> None:
    f = Frame(0x201, bytes.fromhex("03 05 40 1f"))
    good = framing.encode_frame(f)  # 09 01 02 03 05 40 1f 91 0d 00
    corrupt = bytearray(good[:-1])
    corrupt[4] ^= 0x40  # 05 -> 45: still valid COBS, only the CRC catches it
    dec = framing.StreamDecoder()
    out = dec.feed(bytes(corrupt) + b"\x00\x05\x01\x00" + good + b"\x00\x00")
    assert out == [f]
    assert (dec.stats.crc_errors, dec.stats.framing_errors, dec.stats.frames) == (1, 1, 1)
    dec.feed(b"\x07\x01")
    dec.reset()
    assert dec.feed(good) == [f]  # partial frame dropped by reset


# ------------------------------------------------------------------ bus load
def test_frame_bits_formula() -> None:
    # 8-byte frame: 111 bits nominal, 135 worst case (111-135 µs at 1 Mbit/s)
    assert busload.frame_bits(8) == 111 and busload.frame_bits(8, worst_case=True) == 135
    assert busload.frame_bits(0) == 47 and busload.frame_bits(0, worst_case=True) == 55
    # the worst case counts floor((34 + 8n - 1) / 4) stuff bits on top of 47 + 8n
    for n in range(9):
        assert busload.frame_bits(n, worst_case=True) == 47 + 8 * n + (33 + 8 * n) // 4
    with pytest.raises(ValueError, match=r"n_bytes 9 outside \[0, 8\]"):
        busload.frame_bits(9)


def test_configured_set_fits_1mbit_within_70_percent() -> None:
    load = busload.message_set_load(1000.0, 3, 1_000_000)
    # per tick 3 x (79 + 111) = 570 nominal, 3 x (95 + 135) = 690 worst; heartbeats
    # 3 x 10 Hz x 63 / 75 bits
    assert load.bits_per_s_nominal == pytest.approx(570_000 + 30 * 63)
    assert load.bits_per_s_worst == pytest.approx(690_000 + 30 * 75)
    assert load.nominal == pytest.approx(0.57189)
    assert load.worst_case == pytest.approx(0.69225)
    assert load.worst_case <= 0.70
    assert load.frames_per_s == pytest.approx(6030)


def test_500k_and_sync_frame_are_refused() -> None:
    assert busload.message_set_load(1000.0, 3, 500_000).worst_case > 0.7
    with pytest.raises(ValueError, match=r"bitrate 500000 bit/s cannot carry 3 drives"):
        busload.check_can_fits(1000.0, 3, 500_000)
    assert busload.message_set_load(1000.0, 3, 1_000_000, sync_frame=True).worst_case == (
        pytest.approx(0.75725)
    )
    assert busload.check_can_fits(1000.0, 3, 1_000_000).worst_case < 0.7


def test_serial_load_and_115200_refused() -> None:
    load = busload.serial_load(1000.0, 3, 1_000_000)
    # feedback 3 x (8 + 6) bytes x 10 bits x 1 kHz + heartbeats 3 x 10 Hz x 8 bytes x 10 bits
    assert load.from_firmware == pytest.approx((420_000 + 2_400) / 1e6)
    assert load.to_firmware == pytest.approx(0.30)
    with pytest.raises(ValueError, match=r"baudrate 115200 cannot carry 3 drives at 1000 Hz"):
        busload.check_serial_fits(1000.0, 3, 115_200)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"rate_hz": 0.0}, "rate_hz 0.0"),
        ({"n_drives": 0}, r"n_drives 0 outside \[1, 8\]"),
        ({"bitrate": -1}, "bitrate -1"),
        ({"heartbeat_hz": float("nan")}, "heartbeat_hz nan"),
    ],
)
def test_bad_arguments(kwargs: dict[str, float], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        busload.message_set_load(**kwargs)  # type: ignore[arg-type]


def test_main_exit_codes(capsys: pytest.CaptureFixture[str]) -> None:
    assert busload.main(["--bitrate", "1000000", "--rate-hz", "1000", "--drives", "3"]) == 0
    out = capsys.readouterr().out
    assert "nominal 57.2%" in out and "worst case 69.2%" in out
    assert busload.main(["--bitrate", "500000", "--rate-hz", "1000", "--drives", "3"]) == 1
    assert "exceeds 70%" in capsys.readouterr().err
    assert busload.main(["--bitrate", "1000000", "--max-load", "0.6"]) == 1
    assert busload.main(["--drives", "9"]) == 2
    assert busload.main(["--max-load", "1.5"]) == 2
    assert busload.main(["--bitrate", "fast"]) == 2


def test_every_single_bit_flip_of_a_frame_is_refused() -> None:
    """The CRC is checked as the residue of the whole packet: no flipped bit of the id,
    payload or CRC passes (COBS-invalid flips are framing errors)."""
    from cobs import cobs

    frame = Frame(0x183, bytes.fromhex("e8 03 00 00 64 00 01 09"))
    packet = cobs.decode(framing.encode_frame(frame)[:-1])
    assert framing.decode_packet(cobs.encode(packet)) == frame
    for i in range(len(packet) * 8):
        bad = bytearray(packet)
        bad[i // 8] ^= 1 << (i % 8)
        with pytest.raises(DecodeError):  # CrcError is a DecodeError
            framing.decode_packet(cobs.encode(bytes(bad)))


def test_feed_raw_gives_the_frames_feed_gives() -> None:
    frames = [Frame(0x181 + i, bytes(range(i, i + 8))) for i in range(3)] + [Frame(0x080, b"\x05")]
    stream = b"".join(framing.encode_frame(f) for f in frames)
    stream = b"\x07\x07" + stream  # garbage first: resynchronised at the first 0x00
    for cut in range(len(stream) + 1):  # every split of the stream into two reads
        a, b = framing.StreamDecoder(), framing.StreamDecoder()
        raw = a.feed_raw(stream[:cut]) + a.feed_raw(stream[cut:])
        full = b.feed(stream[:cut]) + b.feed(stream[cut:])
        assert [Frame(i, bytes(d)) for i, d in raw] == full
        assert a.stats == b.stats
        assert full[-3:] == frames[-3:]
