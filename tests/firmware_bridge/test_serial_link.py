"""SerialLink over pyserial's loop:// and over a real pty to the separate firmware process.

The pty tests run in real time against another process: they wait with deadlines
(blocking reads with a timeout), never sleep, and assert no timing.
"""

from __future__ import annotations

import math
import time
import uuid
from collections.abc import Iterator

import numpy as np
import pytest
import serial

from firmware_bridge import codec, framing
from firmware_bridge.codec import (
    CommandEncoder,
    ConfigAck,
    ConfigKey,
    ConfigResult,
    DriveState,
    Fault,
    Feedback,
    Frame,
    Heartbeat,
)
from firmware_bridge.errors import LinkError
from firmware_bridge.faults import FaultySerial
from firmware_bridge.links import SerialLink
from sim_backend.firmware import process as firmware_proc
from sim_backend.firmware.truth import TruthReader, TruthWriter

DEADLINE_S = 10.0  # generous: the machine is shared; nothing here measures time

FEEDBACKS = [
    codec.encode(Feedback(n, 1000 * n, 100 * n, DriveState.ENABLED, False, Fault(0), 9)) for n in (1, 2, 3)
]


@pytest.fixture
def loop() -> Iterator[tuple[SerialLink, FaultySerial]]:
    port = FaultySerial(serial.serial_for_url("loop://", baudrate=1_000_000, timeout=0))
    link = SerialLink(port)
    yield link, port
    link.close()


def test_loop_round_trip(loop: tuple[SerialLink, FaultySerial]) -> None:
    link, _ = loop
    assert link.send_batch(FEEDBACKS) == 3
    msgs = link.poll()
    assert [m.node for m in msgs if isinstance(m, Feedback)] == [1, 2, 3]
    assert msgs[1] == Feedback(2, 2000, 200, DriveState.ENABLED, False, Fault(0), 9)
    assert link.poll() == [] and link.stats.frames_sent == link.stats.frames_received == 3


def test_loop_corruption_garbage_and_drops_are_counted(
    loop: tuple[SerialLink, FaultySerial],
) -> None:
    link, port = loop
    # garbage with no delimiter for longer than any frame, then a cut frame: the
    # decoder discards both and resynchronises at the next 0x00
    port.inject_garbage(bytes(range(1, 40)))
    assert link.poll() == [] and link.stats.overruns == 39
    port.inject_garbage(b"\x00\x03\x01")
    link.send_batch(FEEDBACKS)
    assert [m.node for m in link.poll()] == [2, 3]  # frame 1 was glued to the cut frame
    assert link.stats.framing_errors == 1
    port.corrupt_rx(1)
    link.send_batch(FEEDBACKS)
    # the first (corrupted) frame fails its CRC, two survive
    assert [m.node for m in link.poll()] == [2, 3]
    assert link.stats.crc_errors == 1
    port.drop_rx_frames(2)
    link.send_batch(FEEDBACKS)
    assert [m.node for m in link.poll()] == [3]
    # a well-framed frame that is not a protocol message is a decode error, not a crash
    link.send_batch([Frame(0x181, b"\x01")])
    assert link.poll() == [] and link.stats.decode_errors == 1
    port.drop_tx_writes(1)
    link.send_batch(FEEDBACKS)
    assert link.poll() == []
    assert link.health().ok


def test_loop_disconnect_marks_lost(loop: tuple[SerialLink, FaultySerial]) -> None:
    link, port = loop
    port.disconnect()
    assert link.poll() == []
    h = link.health()
    assert h.lost and not h.ok and "disconnected" in h.reason
    with pytest.raises(LinkError, match="serial device gone"):
        link.check()
    assert link.send_batch(FEEDBACKS) == 0 and link.stats.dropped_tx == 3


def test_open_refuses_115200_and_empty_port() -> None:
    with pytest.raises(ValueError, match=r"baudrate 115200 cannot carry 3 drives at 1000 Hz"):
        SerialLink.open("loop://", 115_200)
    with pytest.raises(ValueError, match="serial port '' is empty"):
        SerialLink.open("")
    with pytest.raises(LinkError, match="cannot open serial port '/nonexistent/tty'"):
        SerialLink.open("/nonexistent/tty")
    # a slower loop fits at 115 200: the refusal is about the load, not the number
    SerialLink.open("loop://", 115_200, rate_hz=100.0, n_drives=3).close()


def test_parse_inject() -> None:
    assert firmware_proc.parse_inject("drive-fault@0.5") == ("drive-fault", 0.5)
    with pytest.raises(ValueError, match="'bus-off' does not apply to the serial transport"):
        firmware_proc.parse_inject("bus-off@1")
    with pytest.raises(ValueError, match="fault kind 'melt' not one of"):
        firmware_proc.parse_inject("melt@1")
    with pytest.raises(ValueError, match="fault time 'soon'"):
        firmware_proc.parse_inject("drop-feedback@soon")
    assert firmware_proc.main(["--inject", "bus-off@1"]) == 2
    assert firmware_proc.main(["--drives", "9"]) == 2


# ------------------------------------------------------------ pty process
def _tick_until_feedback(
    link: SerialLink, enc: CommandEncoder, tensions: list[float], seq: int
) -> dict[int, Feedback]:
    """Send one tick and wait (deadline) for all three feedback frames of it."""
    link.send_batch(enc.build_tick(tensions, seq))
    got: dict[int, Feedback] = {}

    def done(m: codec.Message) -> bool:
        if isinstance(m, Feedback) and m.seq == seq & 0xFF:
            got[m.node] = m
        return len(got) == 3

    link.wait_for(done, DEADLINE_S)
    return got


def test_pty_process_commands_feedback_and_kill_detected() -> None:
    # a long watchdog: a descheduled test process must not trip it between ticks
    with firmware_proc.spawn(["--watchdog-ms", "1000"]) as fw:
        link = SerialLink.open(fw.path)
        enc = CommandEncoder(3)
        for seq in range(1, 6):
            fb = _tick_until_feedback(link, enc, [10.0, 20.0, math.nan], seq)
        assert [fb[n].current_ma for n in (1, 2, 3)] == [1000, 2000, 0]
        assert all(f.state is DriveState.ENABLED for f in fb.values())
        # configuration handshake over the pty
        link.send(codec.config_frame(1, ConfigKey.CURRENT_LIMIT_MA, 100))
        ack, _ = link.wait_for(lambda m: isinstance(m, ConfigAck), DEADLINE_S)
        assert ack == ConfigAck(1, ConfigKey.CURRENT_LIMIT_MA, ConfigResult.REFUSED_ENABLED, 8000)
        assert link.health().ok
        fw.kill()
        with pytest.raises(LinkError, match="lost"):
            link.wait_for(lambda m: False, DEADLINE_S)
        h = link.health()
        assert h.lost and not h.ok
        assert link.send_batch(enc.build_tick([1.0] * 3, 9)) == 0
        link.close()


def test_pty_process_watchdog_trips_when_commands_stop() -> None:
    with firmware_proc.spawn(["--watchdog-ms", "5"]) as fw:
        link = SerialLink.open(fw.path)
        enc = CommandEncoder(3)
        _tick_until_feedback(link, enc, [30.0] * 3, 1)
        # stop commanding: the next heartbeats must report FAULT
        hb, _ = link.wait_for(lambda m: isinstance(m, Heartbeat) and m.state is DriveState.FAULT, DEADLINE_S)
        fb = _tick_until_feedback(link, enc, [30.0] * 3, 2)
        assert all(f.faults & Fault.WATCHDOG and f.current_ma == 0 for f in fb.values())
        link.close()
        stats = fw.stop()
        assert isinstance(stats["watchdog_trips"], int) and stats["watchdog_trips"] >= 3


def test_pty_process_counts_a_silent_host_while_enabled() -> None:
    with firmware_proc.spawn(["--watchdog-ms", "1000"]) as fw:
        link = SerialLink.open(fw.path)
        enc = CommandEncoder(3)
        _tick_until_feedback(link, enc, [10.0] * 3, 1)
        time.sleep(0.03)  # the stimulus: the host falls silent for 30 ms, drives enabled
        fb = _tick_until_feedback(link, enc, [10.0] * 3, 2)
        assert all(f.state is DriveState.ENABLED for f in fb.values())
        link.close()
        stats = fw.stop()
    assert stats["rx_gap_max_ms"] >= 30.0 and stats["rx_gaps_over_3_periods"] >= 1


def test_pty_process_injected_faults() -> None:
    args = ["--watchdog-ms", "1000", "--inject", "garbage-bytes@0", "--inject", "drive-fault@0"]
    args += ["--inject", "corrupt-frame@0.05"]
    with firmware_proc.spawn(args) as fw:
        link = SerialLink.open(fw.path)
        enc = CommandEncoder(3)
        faulted: list[Feedback] = []
        deadline = time.monotonic() + DEADLINE_S
        seq = 0
        # tick until both the drive fault and a CRC error have shown up (or the deadline)
        while not (faulted and link.stats.crc_errors) and time.monotonic() < deadline:
            seq += 1
            link.send_batch(enc.build_tick([5.0] * 3, seq))
            for m in link.recv(0.05):
                if isinstance(m, Feedback) and m.node == 1 and m.faults & Fault.DRIVER:
                    faulted.append(m)
        assert faulted and faulted[-1].state is DriveState.FAULT and faulted[-1].current_ma == 0
        # the garbage and the bad CRC are counted, never raised; the link stays usable
        assert link.stats.crc_errors == 1
        assert link.stats.framing_errors + link.stats.overruns >= 1
        assert link.health().ok
        link.close()
        fw.stop()


def test_framing_budget_constants() -> None:
    # 3 feedback frames of 8 bytes: 3 x 14 bytes on the wire per tick
    wire = framing.encode_frames(FEEDBACKS)
    assert len(wire) == 3 * (8 + 6)


def test_pty_process_publishes_plant_truth() -> None:
    name = f"paradapt-truth-{uuid.uuid4().hex[:12]}"
    with firmware_proc.spawn(["--truth-shm", name]) as fw:
        link = SerialLink.open(fw.path)
        enc = CommandEncoder(3)
        _tick_until_feedback(link, enc, [0.0] * 3, 1)  # the block exists once serving
        reader = TruthReader(name)
        first = reader.read()
        assert first is not None and reader.n == 3
        fb = _tick_until_feedback(link, enc, [0.0] * 3, 2)
        # the block is refreshed every firmware tick: wait (deadline) for a newer sample
        deadline = time.monotonic() + DEADLINE_S
        second = reader.read()
        while (second is None or second[0] <= first[0]) and time.monotonic() < deadline:
            link.recv(0.005)
            second = reader.read()
        assert second is not None and second[0] > first[0] and second[1] >= first[1]
        # zero tension: the spring-loaded cables rest at 1.0, 1.1, 1.2 m, count ~ 0
        assert second[2] == pytest.approx([1.0, 1.1, 1.2], abs=1e-6)
        assert all(abs(f.count) <= 1 for f in fb.values())
        reader.close()
        link.close()
        fw.stop()


def test_truth_block_round_trip_in_process() -> None:
    name = f"paradapt-truth-{uuid.uuid4().hex[:12]}"
    writer = TruthWriter(name, 4)
    try:
        reader = TruthReader(name)
        seq, t, values = reader.read() or (None, None, None)
        assert seq == 0 and t == 0.0 and values is not None and np.isnan(values).all()
        writer.publish(0.25, np.array([[1.0, 2.0], [3.0, 4.0]]))
        assert reader.read() == (1, 0.25, pytest.approx([1.0, 2.0, 3.0, 4.0]))
        with pytest.raises(ValueError, match="3 values, expected 4"):
            writer.publish(0.5, np.zeros(3))
        reader.close()
        with pytest.raises(ValueError, match=f"block '{name}' is closed"):
            reader.read()
    finally:
        writer.close()


def test_loop_poll_feedback_splits_feedback_from_messages(
        loop: tuple[SerialLink, FaultySerial]) -> None:
    link, port = loop
    hb = codec.encode(Heartbeat(1, DriveState.ENABLED, 4))
    assert link.send_batch([*FEEDBACKS, hb]) == 4
    port.corrupt_rx(1)  # the first frame's CRC broken: counted, not returned
    fb, other = link.poll_feedback((3, 9))
    assert fb == [(2, 2000, 200, 0x01, 9), (3, 3000, 300, 0x01, 9)]
    assert other == [Heartbeat(1, DriveState.ENABLED, 4)]
    assert link.stats.crc_errors == 1 and link.stats.frames_received == 3
    assert link.blocked_s == 0.0  # polls never block
    assert link.recv(0.002) == [] and link.blocked_s > 0.0
