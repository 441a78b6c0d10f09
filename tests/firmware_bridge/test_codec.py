"""Golden bytes both ways for every message, the encode-time limiter, the unwrapper."""

from __future__ import annotations

import math

import pytest

from firmware_bridge import codec
from firmware_bridge.codec import (
    Command,
    CommandEncoder,
    Config,
    ConfigAck,
    ConfigKey,
    ConfigResult,
    DriveScaling,
    DriveState,
    EncoderScaling,
    EStop,
    Fault,
    Feedback,
    Frame,
    Heartbeat,
    Sync,
    Unwrapper,
)
from firmware_bridge.errors import DecodeError, EncodeError

# (message, identifier, payload) worked out by hand from PROTOCOL.md
GOLDEN = [
    # flags ENABLE|SYNC = 0x03, seq 5, 8000 mA = 0x1f40 little-endian
    (Command(node=1, current_ma=8000, seq=5, enable=True, sync=True), 0x201, "03 05 40 1f"),
    # flags CLAMPED = 0x04, seq 255, -1 mA = 0xffff
    (Command(node=3, current_ma=-1, seq=255, enable=False, clamped=True), 0x203, "04 ff ff ff"),
    # INVALID|ENABLE = 0x09, node 8 -> 0x208
    (Command(node=8, current_ma=0, seq=0, invalid=True), 0x208, "09 00 00 00"),
    # BRAKE|ENABLE = 0x11, seq 7, 2500 mA = 0x09c4: hold the setpoint while the brake closes
    (Command(node=2, current_ma=2500, seq=7, brake=True), 0x202, "11 07 c4 09"),
    # BRAKE alone = 0x10: disabled with the brake kept closed
    (Command(node=4, current_ma=0, seq=8, enable=False, brake=True), 0x204, "10 08 00 00"),
    # count -2, 1000 mA, status = ENABLED 1 | LIMITED 4 | (WATCHDOG|DRIVER = 9) << 4, seq 42
    (
        Feedback(2, -2, 1000, DriveState.ENABLED, True, Fault.WATCHDOG | Fault.DRIVER, 42),
        0x182,
        "fe ff ff ff e8 03 95 2a",
    ),
    (
        Feedback(1, 0x12345678, -300, DriveState.ESTOP, False, Fault(0), 0),
        0x181,
        "78 56 34 12 d4 fe 03 00",
    ),
    (
        # FAULT 2 | ENCODER 0x4 << 4 = 0x42
        Feedback(3, -0x8000_0000, 0, DriveState.FAULT, False, Fault.ENCODER, 7),
        0x183,
        "00 00 00 80 00 00 42 07",
    ),
    (
        # DISABLED 0 | BRAKED 0x08 = 0x08: the brake holds the drum
        Feedback(4, 100, 0, DriveState.DISABLED, False, Fault(0), 9, braked=True),
        0x184,
        "64 00 00 00 00 00 08 09",
    ),
    (Heartbeat(node=3, state=DriveState.FAULT, counter=7), 0x703, "02 07"),
    (EStop(reason=3), 0x000, "e5 03"),
    (Sync(seq=9), 0x080, "09"),
    (Config(node=1, key=ConfigKey.CURRENT_LIMIT_MA, value=5000), 0x601, "02 00 88 13"),
    (Config(node=2, key=ConfigKey.WATCHDOG_TIMEOUT_MS, value=20), 0x602, "01 00 14 00"),
    (ConfigAck(node=1, key=1, result=ConfigResult.OUT_OF_RANGE, value=20), 0x581, "01 02 14 00"),
]


@pytest.mark.parametrize(("msg", "ident", "hexdata"), GOLDEN)
def test_golden_encode(msg: codec.Message, ident: int, hexdata: str) -> None:
    assert codec.encode(msg) == Frame(ident, bytes.fromhex(hexdata))


@pytest.mark.parametrize(("msg", "ident", "hexdata"), GOLDEN)
def test_golden_decode(msg: codec.Message, ident: int, hexdata: str) -> None:
    assert codec.decode(ident, bytes.fromhex(hexdata)) == msg


@pytest.mark.parametrize(
    ("ident", "hexdata", "match"),
    [
        (0x201, "03 05 40", "3 bytes, expected 4"),
        (0x201, "23 05 40 1f", "reserved flag bits"),
        (0x200, "03 05 40 1f", "node 0 outside"),
        (0x209, "03 05 40 1f", "node 9 outside"),
        (0x000, "e4 03", "magic 0xe4"),
        (0x601, "02 01 88 13", "reserved byte"),
        (0x581, "01 09 14 00", "result 9"),
        (0x703, "04 00", "state 4"),
        (0x300, "", "unknown identifier"),
    ],
)
def test_decode_refuses(ident: int, hexdata: str, match: str) -> None:
    with pytest.raises(DecodeError, match=match):
        codec.decode(ident, bytes.fromhex(hexdata))


def test_decode_refuses_non_bytes_with_decode_error() -> None:
    with pytest.raises(DecodeError):
        codec.decode(0x181, None)  # type: ignore[arg-type]
    with pytest.raises(DecodeError):
        codec.decode("x", b"")  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("msg", "match"),
    [
        (Command(node=0, current_ma=0, seq=0), r"node 0 outside \[1, 8\]"),
        (Command(node=1, current_ma=40000, seq=0), r"current_ma 40000 outside"),
        (Command(node=1, current_ma=0, seq=256), r"seq 256 outside \[0, 255\]"),
        (Config(node=1, key=2, value=70000), r"value 70000 outside \[0, 65535\]"),
        (Sync(seq=-1), r"seq -1 outside"),
    ],
)
def test_encode_refuses_out_of_range_fields(msg: codec.Message, match: str) -> None:
    with pytest.raises(EncodeError, match=match):
        codec.encode(msg)


def test_encode_command_refuses_beyond_limit() -> None:
    cmd = Command(node=1, current_ma=8001, seq=0)
    with pytest.raises(EncodeError, match=r"current_ma 8001 outside \[-8000, 8000\]"):
        codec.encode_command(cmd, limit_ma=8000)
    assert codec.encode_command(Command(1, 8000, 0), limit_ma=8000) == bytes.fromhex("01 00 40 1f")


def test_build_tick_golden_with_nan_and_clamp() -> None:
    enc = CommandEncoder(3)
    frames = enc.build_tick([10.0, math.nan, 100.0], seq=258)
    # seq 258 -> 2; 10 N = 1000 mA; NaN -> 0 with INVALID (0x08); 100 N -> 8000 mA CLAMPED,
    # and the last command carries SYNC (0x02)
    assert frames == [
        Frame(0x201, bytes.fromhex("01 02 e8 03")),
        Frame(0x202, bytes.fromhex("09 02 00 00")),
        Frame(0x203, bytes.fromhex("07 02 40 1f")),
    ]
    assert (enc.clamped_count, enc.invalid_count) == (1, 1)


def test_build_tick_sync_frame_mode_and_disable() -> None:
    enc = CommandEncoder(2, sync="frame")
    frames = enc.build_tick([-5.0, math.inf], seq=7, enable=[True, False])
    assert frames == [
        Frame(0x201, bytes.fromhex("05 07 00 00")),  # clamped up to 0 N
        Frame(0x202, bytes.fromhex("08 07 00 00")),  # inf -> 0, disabled
        Frame(0x080, bytes.fromhex("07")),
    ]
    assert enc.disable_tick(1)[0] == Frame(0x201, bytes.fromhex("00 01 00 00"))


def test_refuse_mode_names_value_and_range() -> None:
    enc = CommandEncoder(3, tension_min_n=2.0, tension_max_n=60.0, out_of_range="refuse")
    with pytest.raises(EncodeError, match=r"tension 61.0 N for drive 1 outside \[2.0, 60.0\] N"):
        enc.build_tick([5.0, 61.0, 5.0], seq=0)
    # NaN is never refused: it becomes zero tension, flagged
    assert enc.encode(0, math.nan, 0).data == bytes.fromhex("09 00 00 00")


def test_min_tension_and_custom_scaling() -> None:
    # 0.05 m drum, 0.5 N·m/A: 100 mA per N; [1.5 N, 50 N] -> [150, 5000] mA
    enc = CommandEncoder(1, tension_min_n=1.5, tension_max_n=50.0, scaling=DriveScaling(0.05, 0.5))
    assert (enc.min_ma, enc.max_ma) == (150, 5000)
    assert enc.encode(0, 0.0, 0).data == bytes.fromhex("05 00 96 00")  # 150 = 0x96, CLAMPED
    assert enc.encode(0, 12.345, 0).data == bytes.fromhex("01 00 d2 04")  # 1234.5 -> 1234


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"tension_max_n": 81.0}, r"tension_max_n 81.0 N outside \(0, 80.0\] N"),
        ({"tension_max_n": math.nan}, r"tension_max_n nan"),
        ({"tension_min_n": -1.0}, r"tension_min_n -1.0 N outside \[0, 80.0\] N"),
        ({"tension_min_n": 50.0, "tension_max_n": 40.0}, r"tension_min_n 50.0 N outside"),
        ({"out_of_range": "wrap"}, r"out_of_range 'wrap'"),
        ({"sync": "none"}, r"sync 'none'"),
        (
            {"scaling": DriveScaling(0.03, 0.01), "rated_tension_n": 200.0, "tension_max_n": 200.0},
            r"beyond the int16 wire range",
        ),
    ],
)
def test_encoder_config_refused(kwargs: dict[str, object], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        CommandEncoder(3, **kwargs)  # type: ignore[arg-type]


def test_encoder_refuses_wrong_arity_and_nodes() -> None:
    with pytest.raises(ValueError, match=r"n_drives 9 outside \[1, 8\]"):
        CommandEncoder(9)
    enc = CommandEncoder(3)
    with pytest.raises(EncodeError, match="2 setpoints, expected 3"):
        enc.build_tick([1.0, 2.0], seq=0)
    with pytest.raises(EncodeError, match=r"drive 3 outside \[0, 2\]"):
        enc.encode(3, 1.0, 0)


def test_scaling_figures() -> None:
    s = DriveScaling()
    assert s.ma_per_newton == pytest.approx(100.0)
    assert s.tension_n(8000) == pytest.approx(80.0)
    with pytest.raises(ValueError, match="drum_radius_m 0.0"):
        DriveScaling(0.0, 0.3)
    # 2π·0.03 / 120 000 = 1.5708 µm per count
    assert EncoderScaling().metres_per_count == pytest.approx(1.5707963e-6, rel=1e-6)


def test_unwrapper_crosses_int32_boundary_both_ways() -> None:
    u = Unwrapper()
    assert u.update(0x7FFF_FFF0) == 0x7FFF_FFF0
    assert u.update(-0x7FFF_FFF0) == 0x8000_0010  # +32 counts across the wrap
    assert u.update(0x7FFF_FFFF) == 0x7FFF_FFFF  # back down across it
    assert u.update(0x7FFF_FFFE) == 0x7FFF_FFFE
    u.reset()
    assert u.update(5) == 5
    assert Unwrapper(16).update(-3) == -3
    with pytest.raises(ValueError, match=r"bits 1 outside \[2, 64\]"):
        Unwrapper(1)


def test_helpers_build_event_frames() -> None:
    assert codec.estop_frame(1) == Frame(0, bytes.fromhex("e5 01"))
    assert codec.config_frame(2, ConfigKey.CLEAR_FAULTS, 0) == Frame(0x602, bytes.fromhex("03 00 00 00"))
