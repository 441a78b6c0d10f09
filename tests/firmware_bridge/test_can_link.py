"""CanLink over python-can's virtual bus against the simulated firmware, in lockstep.

Simulated time is driven explicitly (``VirtualCanFirmware.step``): no sleeps.
"""

from __future__ import annotations

import errno
import socket
import uuid
from collections.abc import Iterator

import can
import pytest

from firmware_bridge import codec
from firmware_bridge.codec import (
    CommandEncoder,
    ConfigAck,
    ConfigKey,
    ConfigResult,
    DriveState,
    Fault,
    Feedback,
    Heartbeat,
    Unwrapper,
)
from firmware_bridge.errors import BusOffError, LinkError, LinkTimeout
from firmware_bridge.faults import FaultyBus
from firmware_bridge.links import BusState, CanLink, can_message, open_link
from sim_backend.firmware.core import FirmwareConfig
from sim_backend.firmware.spring_plant import SpringCablePlant
from sim_backend.firmware.virtual_can import VirtualCanFirmware

DT = 0.001


class Rig:
    """Host link + encoder + firmware + plant on one private virtual channel."""

    def __init__(self, config: FirmwareConfig | None = None, faulty: bool = False) -> None:
        self.channel = f"test-{uuid.uuid4().hex}"
        self.plant = SpringCablePlant()
        self.fw = VirtualCanFirmware(self.plant, self.channel, config)
        raw = can.Bus(interface="virtual", channel=self.channel)
        self.faulty = FaultyBus(raw) if faulty else None
        self.link = CanLink(self.faulty or raw)
        self.enc = CommandEncoder(3)
        self.seq = 0

    def tick(self, tensions: list[float], enable: bool = True) -> list[codec.Message]:
        self.seq += 1
        self.link.send_batch(self.enc.build_tick(tensions, self.seq, enable=enable))
        self.fw.step(DT)
        return self.link.poll()

    def feedback(self, msgs: list[codec.Message]) -> dict[int, Feedback]:
        return {m.node: m for m in msgs if isinstance(m, Feedback)}

    def close(self) -> None:
        self.link.close()
        self.fw.close()


@pytest.fixture
def rig() -> Iterator[Rig]:
    r = Rig()
    yield r
    r.close()


def test_enable_command_feedback_and_counts(rig: Rig) -> None:
    fb = rig.feedback(rig.tick([10.0, 20.0, 30.0]))
    assert sorted(fb) == [1, 2, 3]
    assert [fb[n].current_ma for n in (1, 2, 3)] == [1000, 2000, 3000]
    assert all(f.state is DriveState.ENABLED and f.seq == 1 and f.faults == 0 for f in fb.values())
    assert rig.plant.u.tolist() == [10.0, 20.0, 30.0]
    mpc = codec.EncoderScaling().metres_per_count
    q0 = rig.plant.q_rest  # the firmware counts from power-on (count 0)
    for _ in range(200):
        q_latched = rig.plant.actuator_positions()  # SYNC latches before the plant advances
        fb = rig.feedback(rig.tick([10.0, 20.0, 30.0]))
    moved = q_latched - q0
    assert moved[2] < -1e-3  # 30 N winds cable 3 in by millimetres
    for n in (1, 2, 3):
        assert fb[n].seq == rig.seq & 0xFF
        assert abs(fb[n].count * mpc - moved[n - 1]) <= mpc


def test_disable_and_heartbeat(rig: Rig) -> None:
    rig.tick([5.0, 5.0, 5.0])
    fb = rig.feedback(rig.tick([5.0, 5.0, 5.0], enable=False))
    assert all(f.state is DriveState.DISABLED and f.current_ma == 0 for f in fb.values())
    beats: list[Heartbeat] = []
    for _ in range(98):  # 100 ms since power-on in total
        beats += [m for m in rig.tick([0.0] * 3, enable=False) if isinstance(m, Heartbeat)]
    assert [(b.node, b.state, b.counter) for b in beats] == [(n, DriveState.DISABLED, 0) for n in (1, 2, 3)]


def test_current_limit_and_config_handshake(rig: Rig) -> None:
    rig.link.send(codec.config_frame(2, ConfigKey.CURRENT_LIMIT_MA, 5000))
    rig.link.send(codec.config_frame(1, ConfigKey.WATCHDOG_TIMEOUT_MS, 5000))  # > 1000 ms
    rig.link.send(codec.config_frame(3, 99, 1))
    rig.fw.step(DT)
    acks = [m for m in rig.link.poll() if isinstance(m, ConfigAck)]
    assert acks == [
        ConfigAck(2, ConfigKey.CURRENT_LIMIT_MA, ConfigResult.OK, 5000),
        ConfigAck(1, ConfigKey.WATCHDOG_TIMEOUT_MS, ConfigResult.OUT_OF_RANGE, 20),
        ConfigAck(3, 99, ConfigResult.UNKNOWN_KEY, 0),
    ]
    fb = rig.feedback(rig.tick([70.0, 70.0, 70.0]))
    assert (fb[2].current_ma, fb[2].limited) == (5000, True)
    assert (fb[1].current_ma, fb[1].limited) == (7000, False)
    assert rig.plant.u.tolist() == [70.0, 50.0, 70.0]
    rig.link.send(codec.config_frame(2, ConfigKey.CURRENT_LIMIT_MA, 8000))
    rig.fw.step(DT)
    assert [m for m in rig.link.poll() if isinstance(m, ConfigAck)] == [
        ConfigAck(2, ConfigKey.CURRENT_LIMIT_MA, ConfigResult.REFUSED_ENABLED, 5000)
    ]


def test_watchdog_trips_to_zero_tension_when_commands_stop(rig: Rig) -> None:
    for _ in range(10):
        rig.tick([40.0, 40.0, 40.0])
    assert rig.plant.u.tolist() == [40.0] * 3
    # commands stop: 20 ms (the timeout) of silence is tolerated ...
    for _ in range(19):
        rig.fw.step(DT)
    assert rig.plant.u.tolist() == [40.0] * 3 and rig.fw.core.stats.watchdog_trips == 0
    # ... the 21st millisecond trips every drive and zeroes the tension at once
    rig.fw.step(DT)
    assert rig.plant.u.tolist() == [0.0] * 3
    assert rig.fw.core.stats.watchdog_trips == 3
    fb = rig.feedback(rig.tick([40.0, 40.0, 40.0]))  # the host resumes: refused, fault shown
    assert all(f.state is DriveState.FAULT and f.faults == Fault.WATCHDOG for f in fb.values())
    assert rig.plant.u.tolist() == [0.0] * 3
    for n in (1, 2, 3):
        rig.link.send(codec.config_frame(n, ConfigKey.CLEAR_FAULTS, 0))
    rig.fw.step(DT)
    rig.link.poll()
    rig.tick([0.0] * 3, enable=False)
    fb = rig.feedback(rig.tick([15.0, 15.0, 15.0]))
    assert all(f.state is DriveState.ENABLED and f.current_ma == 1500 for f in fb.values())


def test_estop_disables_at_once_and_latches(rig: Rig) -> None:
    rig.tick([30.0] * 3)
    rig.link.send(codec.estop_frame(reason=7))
    rig.fw.step(DT)
    assert rig.plant.u.tolist() == [0.0] * 3
    fb = rig.feedback(rig.tick([30.0] * 3))  # enable is ignored while ESTOP is latched
    assert all(f.state is DriveState.ESTOP and f.current_ma == 0 for f in fb.values())
    assert rig.plant.u.tolist() == [0.0] * 3


def test_drive_fault_and_encoder_jump_reported() -> None:
    r = Rig(FirmwareConfig(initial_counts=[0x7FFF_FFF0, 0, -5]))
    try:
        fb = r.feedback(r.tick([5.0] * 3))
        assert fb[1].count == 0x7FFF_FFF0
        r.fw.inject_drive_fault(0)
        r.fw.inject_encoder_jump(2, 1_000_000)  # 1.6 m in 1 ms: impossible
        fb = r.feedback(r.tick([5.0] * 3))
        assert (fb[1].state, fb[1].faults, fb[1].current_ma) == (DriveState.FAULT, Fault.DRIVER, 0)
        assert (fb[3].state, fb[3].faults) == (DriveState.FAULT, Fault.ENCODER)
        assert fb[3].count == pytest.approx(-5 + 1_000_000, abs=50)
        assert fb[2].state is DriveState.ENABLED
        assert r.plant.u.tolist() == [0.0, 5.0, 0.0]
    finally:
        r.close()


def test_counts_wrap_and_unwrap() -> None:
    r = Rig(FirmwareConfig(initial_counts=[0x7FFF_FF00, -0x7FFF_FF00, 0]))
    try:
        unwrap = [Unwrapper() for _ in range(3)]
        values = []
        for _ in range(300):
            fb = r.feedback(r.tick([0.0, 60.0, 0.0]))
            values.append([unwrap[n - 1].update(fb[n].count) for n in (1, 2, 3)])
        # drive 2 winds in from just above int32 min: its raw count wraps to positive
        assert fb[2].count > 0 and values[-1][1] < -0x7FFF_FF00
        steps = [abs(b[1] - a[1]) for a, b in zip(values, values[1:], strict=False)]
        assert max(steps) < 2000  # continuous through the wrap
    finally:
        r.close()


def test_bus_off_detected_from_error_frame(rig: Rig) -> None:
    rig.tick([5.0] * 3)
    assert rig.link.health().ok
    rig.fw.send_bus_off()
    rig.link.poll()
    h = rig.link.health()
    assert (h.ok, h.bus_state, h.reason) == (False, BusState.BUS_OFF, "CAN bus-off")
    assert rig.link.stats.bus_off_events == 1 and rig.link.stats.error_frames == 1
    with pytest.raises(BusOffError, match="bus-off"):
        rig.link.check()


def test_error_passive_warning_and_restart_via_faulty_bus() -> None:
    r = Rig(faulty=True)
    try:
        assert r.faulty is not None
        r.faulty.inject(
            can.Message(arbitration_id=0x004, is_error_frame=True, data=bytes([0, 0x08] + [0] * 6))
        )
        r.link.poll()
        assert r.link.bus_state is BusState.WARNING and r.link.health().ok
        r.faulty.inject_error_passive()
        r.link.poll()
        assert r.link.bus_state is BusState.PASSIVE and not r.link.health().ok
        r.faulty.inject_bus_off()
        r.faulty.inject(can.Message(arbitration_id=0x100, is_error_frame=True, data=bytes(8)))
        r.link.poll()
        assert r.link.bus_state is BusState.ACTIVE and r.link.stats.bus_off_events == 1
    finally:
        r.close()


def test_enobufs_counted_and_stale_batch_dropped() -> None:
    r = Rig(faulty=True)
    try:
        assert r.faulty is not None
        r.faulty.fail_sends(1)
        r.seq = 10
        assert r.link.send_batch(r.enc.build_tick([9.0] * 3, 10)) == 0
        assert (r.link.stats.enobufs, r.link.stats.send_errors, r.link.stats.dropped_tx) == (
            1,
            1,
            2,
        )
        # the next tick goes out whole, and nothing of the failed one is ever delivered
        assert r.link.send_batch(r.enc.build_tick([12.0] * 3, 11)) == 3
        r.fw.step(DT)
        fb = r.feedback(r.link.poll())
        assert r.fw.core.stats.commands == 3
        assert all(f.seq == 11 and f.current_ma == 1200 for f in fb.values())
    finally:
        r.close()


class ENOBUFSBus:
    """A fake bus whose send always fails as socketcan does with a full queue."""

    def __init__(self) -> None:
        self.sent: list[can.Message] = []

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        raise OSError(errno.ENOBUFS, "No buffer space available")

    def recv(self, timeout: float | None = None) -> can.Message | None:
        return None

    def shutdown(self) -> None:
        pass


def test_enobufs_from_oserror_never_raises() -> None:
    link = CanLink(ENOBUFSBus())
    enc = CommandEncoder(3)
    for seq in range(5):
        assert link.send_batch(enc.build_tick([1.0] * 3, seq)) == 0
    assert (link.stats.enobufs, link.stats.dropped_tx, link.stats.frames_sent) == (5, 10, 0)
    link.close()
    link.close()


def test_link_faults_drop_corrupt_garbage() -> None:
    r = Rig(faulty=True)
    try:
        assert r.faulty is not None
        r.fw.drop_feedback(1)
        assert sorted(r.feedback(r.tick([1.0] * 3))) == [2, 3]
        r.fw.corrupt_feedback(1)
        assert sorted(r.feedback(r.tick([1.0] * 3))) == [2, 3]
        assert r.link.stats.error_frames == 1 and r.link.bus_state is BusState.ACTIVE
        r.fw.send_garbage(50)
        r.faulty.truncate_rx(1)
        r.faulty.drop_rx(1)
        msgs = r.link.poll()  # garbage is counted, never raised
        assert r.link.stats.decode_errors >= 25
        r.faulty.inject_garbage(20, seed=3)
        r.link.poll()
        assert sorted(r.feedback(r.tick([1.0] * 3))) == [1, 2, 3]
        assert all(isinstance(m, codec.Message.__args__) for m in msgs)  # type: ignore[attr-defined]
        r.faulty.corrupt_rx(1)
        assert len(r.feedback(r.tick([1.0] * 3))) == 2
        r.faulty.drop_tx(3)  # the whole tick is lost on the way: no SYNC, no feedback
        assert r.feedback(r.tick([1.0] * 3)) == {}
    finally:
        r.close()


def test_stop_responding_gives_silence(rig: Rig) -> None:
    rig.tick([5.0] * 3)
    rig.fw.stop_responding()
    assert rig.tick([5.0] * 3) == []
    for _ in range(200):
        rig.fw.step(DT)
    assert rig.link.poll() == []  # not even heartbeats


def test_real_time_thread_answers_within_deadline() -> None:
    r = Rig()
    try:
        r.fw.start(period_s=0.001)
        r.link.send_batch(r.enc.build_tick([3.0] * 3, 42))
        msg, _ = r.link.wait_for(lambda m: isinstance(m, Feedback) and m.node == 3, timeout_s=5.0)
        assert isinstance(msg, Feedback) and msg.seq == 42 and msg.current_ma == 300
        with pytest.raises(LinkTimeout):
            r.link.wait_for(lambda m: isinstance(m, ConfigAck), timeout_s=0.05)
        r.fw.stop()
    finally:
        r.close()


def test_open_refuses_before_touching_hardware() -> None:
    with pytest.raises(ValueError, match=r"bitrate 500000 bit/s cannot carry 3 drives"):
        CanLink.open("no-such-interface", "x", 500_000)
    with pytest.raises(LinkError, match="cannot open CAN interface 'no-such-interface'"):
        CanLink.open("no-such-interface", "x", 1_000_000)
    with pytest.raises(ValueError, match="transport 'usb' not one of"):
        open_link("usb")
    with pytest.raises(ValueError, match="needs a port"):
        open_link("serial")
    link = open_link("can", channel=f"t-{uuid.uuid4().hex}")
    assert isinstance(link, CanLink) and link.load is not None and link.load.worst_case < 0.7
    link.close()


def test_can_message_helper_uses_standard_ids() -> None:
    msg = can_message(codec.Frame(0x201, b"\x01\x00\x00\x00"))
    assert msg.is_extended_id is False and msg.arbitration_id == 0x201 and msg.dlc == 4


@pytest.mark.socketcan
@pytest.mark.skipif(not hasattr(socket, "AF_CAN"), reason="no SocketCAN (AF_CAN) on this host")
def test_socketcan_vcan_round_trip() -> None:
    try:
        link = CanLink.open("socketcan", "vcan0", 1_000_000)
    except LinkError as exc:
        pytest.skip(f"no vcan0: {exc}")
    try:
        assert link.send_batch(CommandEncoder(3).build_tick([1.0] * 3, 0)) == 3
    finally:
        link.close()


def test_sync_frame_mode_and_sync_only_polling(rig: Rig) -> None:
    enc = CommandEncoder(3, sync="frame")
    rig.link.send_batch(enc.build_tick([2.0, 4.0, 6.0], 77))
    rig.fw.step(DT)
    fb = rig.feedback(rig.link.poll())
    assert [fb[n].current_ma for n in (1, 2, 3)] == [200, 400, 600] and fb[1].seq == 77
    # commands without any SYNC are held, not applied
    frames = CommandEncoder(3, sync="frame").build_tick([9.0] * 3, 78)[:-1]
    rig.link.send_batch(frames)
    rig.fw.step(DT)
    assert rig.link.poll() == [] and rig.plant.u.tolist() == [2.0, 4.0, 6.0]


def test_firmware_config_refusals() -> None:
    with pytest.raises(ValueError, match=r"watchdog_timeout_s 0.001 outside \[0.002, 1\]"):
        FirmwareConfig(watchdog_timeout_s=0.001)
    with pytest.raises(ValueError, match=r"current_limit_ma 40000 outside \[0, 32767\]"):
        FirmwareConfig(current_limit_ma=40000)
    with pytest.raises(ValueError, match="initial_counts has 2 values, expected 3"):
        FirmwareConfig(initial_counts=[0, 0])
    with pytest.raises(ValueError, match=r"expected \(2,\)"):
        VirtualCanFirmware(SpringCablePlant(), f"t-{uuid.uuid4().hex}", FirmwareConfig(n_drives=2))
    with pytest.raises(ValueError, match="dt_s -0.001"):
        r = Rig()
        try:
            r.fw.step(-0.001)
        finally:
            r.close()


def test_codec_benchmark_reports_its_figures() -> None:
    from benchmarks import codec as bench

    out = bench.run(quick=True)
    assert out["encode_decode_us_per_tick"] > 0 and out["cantools_us_per_tick"] > 0
    assert out["load_worst"] == pytest.approx(0.69225) and out["load_worst_500k"] > 0.7


def test_messages_copy_cheaply_and_independently() -> None:
    """The virtual bus deep-copies every frame: the copy must equal and not alias it."""
    import copy

    from firmware_bridge.codec import Frame
    from firmware_bridge.links import can_message

    msg = can_message(Frame(0x201, b"\x01\x02\x03\x04"))
    dup = copy.deepcopy(msg)
    assert dup.equals(msg, timestamp_delta=None) and not dup.is_extended_id
    dup.data[0] = 0xFF
    assert msg.data[0] == 0x01


def _feedback(node: int, seq: int, count: int = 0) -> codec.Frame:
    return codec.encode(Feedback(node, count, 10 * node, DriveState.ENABLED, False, Fault(0), seq))


def test_poll_feedback_stops_after_the_awaited_feedback_and_keeps_the_rest() -> None:
    """The cycle's read: feedback as raw fields, the same as poll()'s messages; it stops
    after the last drive's answer to the tick, and what came behind it (a heartbeat, the
    next tick) waits for the next poll."""
    channel = f"test-{uuid.uuid4().hex}"
    peer = can.Bus(interface="virtual", channel=channel)
    link = CanLink(can.Bus(interface="virtual", channel=channel))
    try:
        frames = [_feedback(1, 7, -5), _feedback(2, 7, 2**31 - 1), _feedback(3, 7, 42),
                  codec.encode(Heartbeat(2, DriveState.ENABLED, 3)), _feedback(1, 8)]
        for f in frames:
            peer.send(can_message(f))
        fb, other = link.poll_feedback((3, 7))
        assert fb == [(1, -5, 10, 0x01, 7), (2, 2**31 - 1, 20, 0x01, 7), (3, 42, 30, 0x01, 7)]
        assert other == []
        assert link.stats.frames_received == 3
        fb, other = link.poll_feedback((3, 8))  # node 3's answer to tick 8 is not in
        assert fb == [(1, 0, 10, 0x01, 8)] and other == [Heartbeat(2, DriveState.ENABLED, 3)]
        assert link.poll_feedback((3, 8)) == ([], [])
        # the raw fields are exactly what decode() gives
        for f in frames[:3]:
            m = codec.decode(f.arbitration_id, f.data)
            assert isinstance(m, Feedback)
            count, current, status, seq = codec.unpack_feedback(f.data)
            assert (count, current, seq) == (m.count, m.current_ma, m.seq)
            assert DriveState(status & 3) is m.state and status >> 4 == int(m.faults)
    finally:
        link.close()
        peer.shutdown()


def test_poll_feedback_counts_bad_feedback_and_never_raises() -> None:
    channel = f"test-{uuid.uuid4().hex}"
    peer = can.Bus(interface="virtual", channel=channel)
    link = CanLink(can.Bus(interface="virtual", channel=channel))
    try:
        good = _feedback(1, 3)
        for data in (good.data[:7], good.data[:6], good.data):
            peer.send(can.Message(arbitration_id=good.arbitration_id, data=data,
                                  is_extended_id=False))
        peer.send(can.Message(arbitration_id=0x181, data=good.data, is_extended_id=True))
        fb, other = link.poll_feedback()
        assert fb == [(1, 0, 10, 0x01, 3)] and other == []
        assert link.stats.decode_errors == 3  # short, shorter, extended id
        with pytest.raises(codec.DecodeError, match="7 bytes"):
            codec.unpack_feedback(good.data[:7])
    finally:
        link.close()
        peer.shutdown()


def test_reused_messages_reach_the_receiver_independent() -> None:
    """The link refills one message per identifier; each frame received keeps its own
    payload (python-can's send copies or packs it before returning)."""
    channel = f"test-{uuid.uuid4().hex}"
    peer = can.Bus(interface="virtual", channel=channel)
    link = CanLink(can.Bus(interface="virtual", channel=channel))
    try:
        enc = CommandEncoder(3)
        first, second = enc.build_tick([1.0] * 3, 1), enc.build_tick([2.0] * 3, 2)
        assert link.send_batch(first) == 3 and link.send_batch(second) == 3
        got = [peer.recv(0.0) for _ in range(6)]
        assert [(m.arbitration_id, bytes(m.data)) for m in got if m is not None] == [
            (f.arbitration_id, f.data) for f in first + second]
        assert all(not m.is_extended_id and m.dlc == 4 for m in got if m is not None)
    finally:
        link.close()
        peer.shutdown()


def test_only_blocking_reads_count_as_blocked() -> None:
    """Link.blocked_s grows in a read that waits (the peer's time), not in a poll."""
    channel = f"test-{uuid.uuid4().hex}"
    link = CanLink(can.Bus(interface="virtual", channel=channel))
    try:
        link.poll()
        link.poll_feedback((3, 1))
        assert link.blocked_s == 0.0
        assert link.recv(0.002) == []  # nothing comes: the whole wait is blocked
        assert link.blocked_s > 0.0
    finally:
        link.close()
