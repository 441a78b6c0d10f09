"""Hypothesis properties: the limiter never lets an out-of-range setpoint onto the wire,
decoding arbitrary bytes raises only DecodeError, and cantools reading the DBC agrees
with the hand codecs both ways."""

from __future__ import annotations

from pathlib import Path

import cantools
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from firmware_bridge import codec, framing
from firmware_bridge.codec import (
    Command,
    CommandEncoder,
    CommandFlag,
    Config,
    ConfigAck,
    ConfigResult,
    DriveScaling,
    DriveState,
    Fault,
    Feedback,
    Heartbeat,
)
from firmware_bridge.dbcgen import dbc_text
from firmware_bridge.errors import DecodeError

DBC_PATH = Path(codec.__file__).with_name("paradapt.dbc")
DB = cantools.database.load_file(str(DBC_PATH))

anything = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(min_value=-(10**30), max_value=10**30),
    st.sampled_from([float("nan"), float("inf"), float("-inf"), -0.0, 80.0, 80.0000001]),
)


@settings(max_examples=300, deadline=None)
@given(
    setpoints=st.lists(anything, min_size=3, max_size=3),
    tmax=st.floats(min_value=1.0, max_value=80.0),
    tmin_frac=st.floats(min_value=0.0, max_value=1.0),
    kt=st.floats(min_value=0.1, max_value=2.0),
    seq=st.integers(min_value=0, max_value=10**6),
)
def test_no_frame_ever_leaves_the_limits(
    setpoints: list[float], tmax: float, tmin_frac: float, kt: float, seq: int
) -> None:
    scaling = DriveScaling(0.03, kt)
    enc = CommandEncoder(3, tension_min_n=tmax * tmin_frac, tension_max_n=tmax, scaling=scaling)
    for frame in enc.build_tick(setpoints, seq):
        cmd = codec.decode(frame.arbitration_id, frame.data)
        assert isinstance(cmd, Command)
        if cmd.invalid:
            assert cmd.current_ma == 0
        else:
            assert enc.min_ma <= cmd.current_ma <= enc.max_ma
            # and in newtons, never above the configured maximum (nor the 80 N rating)
            assert scaling.tension_n(cmd.current_ma) <= tmax + 1e-9
            assert scaling.tension_n(cmd.current_ma) <= 80.0 + 1e-9


@settings(max_examples=500, deadline=None)
@given(ident=st.integers(min_value=-5, max_value=0x900), data=st.binary(max_size=12))
def test_decode_arbitrary_can_payloads_raises_only_decode_error(ident: int, data: bytes) -> None:
    try:
        msg = codec.decode(ident, data)
    except DecodeError:
        return
    # whatever decodes must re-encode to the same bytes (no lossy acceptance)
    frame = codec.encode(msg)
    assert (frame.arbitration_id, frame.data) == (ident, data)


@settings(max_examples=300, deadline=None)
@given(chunks=st.lists(st.binary(max_size=40), max_size=10))
def test_stream_decoder_never_raises(chunks: list[bytes]) -> None:
    dec = framing.StreamDecoder()
    for chunk in chunks:
        for frame in dec.feed(chunk):
            assert 0 <= frame.arbitration_id <= 0x7FF and len(frame.data) <= 8


@settings(max_examples=200, deadline=None)
@given(data=st.binary(max_size=20))
def test_decode_packet_raises_only_decode_error(data: bytes) -> None:
    try:
        framing.decode_packet(data)
    except DecodeError:
        pass


# ------------------------------------------------------------------ cantools
def test_committed_dbc_is_the_generated_one() -> None:
    assert DBC_PATH.read_text() == dbc_text()


nodes = st.integers(min_value=1, max_value=8)
u8 = st.integers(min_value=0, max_value=255)
i16 = st.integers(min_value=-0x8000, max_value=0x7FFF)
cmd_ma = st.integers(min_value=-0x7FFF, max_value=0x7FFF)  # commands are symmetric


@settings(max_examples=200, deadline=None)
@given(node=nodes, ma=cmd_ma, seq=u8, flags=st.integers(min_value=0, max_value=31))
def test_cantools_agrees_on_command(node: int, ma: int, seq: int, flags: int) -> None:
    cmd = Command(node, ma, seq, *(bool(flags & b) for b in (1, 2, 4, 8, 16)))
    frame = codec.encode(cmd)
    sig = DB.decode_message(frame.arbitration_id, frame.data, decode_choices=False)
    assert sig["CURRENT_SETPOINT"] == pytest.approx(ma / 1000.0)
    assert (sig["SEQ"], sig["ENABLE"], sig["SYNC"], sig["CLAMPED"], sig["INVALID"],
            sig["BRAKE"]) == (
        seq,
        cmd.enable,
        cmd.sync,
        cmd.clamped,
        cmd.invalid,
        cmd.brake,
    )
    assert DB.encode_message(frame.arbitration_id, sig) == frame.data


@settings(max_examples=200, deadline=None)
@given(
    node=nodes,
    count=st.integers(min_value=-(2**31), max_value=2**31 - 1),
    ma=i16,
    state=st.sampled_from(list(DriveState)),
    limited=st.booleans(),
    faults=st.integers(min_value=0, max_value=15),
    seq=u8,
    braked=st.booleans(),
)
def test_cantools_agrees_on_feedback(
    node: int, count: int, ma: int, state: DriveState, limited: bool, faults: int, seq: int,
    braked: bool,
) -> None:
    fb = Feedback(node, count, ma, state, limited, Fault(faults), seq, braked)
    frame = codec.encode(fb)
    sig = DB.decode_message(frame.arbitration_id, frame.data, decode_choices=False)
    assert sig["ENCODER_COUNT"] == count
    assert sig["CURRENT_MEASURED"] == pytest.approx(ma / 1000.0)
    assert sig["STATE"] == state and sig["LIMITED"] == limited and sig["SEQ_ECHO"] == seq
    assert sig["BRAKED"] == braked
    bits = [sig[f"FAULT_{n}"] for n in ("WATCHDOG", "OVERCURRENT", "ENCODER", "DRIVER")]
    assert bits == [bool(faults & b) for b in (1, 2, 4, 8)]
    # the other way: cantools encodes, the hand codec decodes
    assert codec.decode(frame.arbitration_id, DB.encode_message(frame.arbitration_id, sig)) == fb


@settings(max_examples=100, deadline=None)
@given(node=nodes, key=u8, value=st.integers(min_value=0, max_value=0xFFFF), other=u8)
def test_cantools_agrees_on_events(node: int, key: int, value: int, other: int) -> None:
    result = ConfigResult(other % 4)
    state = DriveState(other % 4)
    cases = [
        (Config(node, key, value), {"KEY": key, "RESERVED": 0, "VALUE": value}),
        (ConfigAck(node, key, result, value), {"KEY": key, "RESULT": result, "VALUE": value}),
        (Heartbeat(node, state, other), {"STATE": state, "COUNTER": other}),
        (codec.EStop(other), {"MAGIC": 0xE5, "REASON": other}),
        (codec.Sync(other), {"SEQ": other}),
    ]
    for msg, expected in cases:
        frame = codec.encode(msg)
        assert DB.decode_message(frame.arbitration_id, frame.data, decode_choices=False) == expected
        assert DB.encode_message(frame.arbitration_id, expected) == frame.data


def test_dbc_frames_are_short_standard_ids() -> None:
    for msg in DB.messages:
        assert not msg.is_extended_frame and msg.frame_id <= 0x7FF
    assert DB.get_message_by_name("COMMAND_1").length == 4
    assert DB.get_message_by_name("FEEDBACK_8").length == 8
    assert CommandFlag.SYNC == 2


frames_st = st.lists(
    st.builds(
        codec.Frame,
        arbitration_id=st.integers(min_value=0, max_value=0x7FF),
        data=st.binary(max_size=8),
    ),
    max_size=8,
)


@settings(max_examples=200, deadline=None)
@given(
    before=frames_st,
    garbage=st.binary(max_size=64),
    after=frames_st,
    cut=st.integers(min_value=1, max_value=17),
)
def test_serial_round_trip_and_resync_after_garbage(
    before: list[codec.Frame], garbage: bytes, after: list[codec.Frame], cut: int
) -> None:
    # garbage then a delimiter (any idle line or the next frame's end provides one)
    stream = framing.encode_frames(before) + garbage + b"\x00" + framing.encode_frames(after)
    dec = framing.StreamDecoder()
    out: list[codec.Frame] = []
    for i in range(0, len(stream), cut):
        out += dec.feed(stream[i : i + cut])
    assert out[: len(before)] == before
    # whatever the garbage, every frame after the resync point arrives intact and in order
    # (garbage may decode as extra frames only with CRC odds of 1 in 65 536, in the middle)
    if after:
        assert out[-len(after) :] == after
