"""Drives, encoders and tracker over a ``firmware_bridge`` link, shared by ``can`` and ``serial``.

One :class:`DriveBus` owns the link for a rig: the drives and the encoders both use
it (the drives' commands and the encoders' feedback travel on the same wire), it is
opened by the first ``configure`` and closed by the last ``shutdown``. Each call on
the 1 kHz path first drains the link (:meth:`DriveBus.pump`, non-blocking) and
never raises: a bad link, a drive leaving ENABLED, a burst of serial CRC errors or
an encoder jump become a status and a ``fault`` text for the supervisor.

Encoders are homed at activation: the counts latched by the first feedback after
the enable handshake are taken as the configured home lengths (the robot sits at
the homing pose when a run starts; ``paradapt home`` is the procedure that puts it
there and checks it). Lengths are ``home_length + (count − count_home) · 2πr / cpr``
with the int32 counts unwrapped by :class:`firmware_bridge.codec.Unwrapper`.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from control.types import Vector
from firmware_bridge.codec import (
    RATED_TENSION_N,
    CommandEncoder,
    ConfigAck,
    ConfigKey,
    ConfigResult,
    DriveScaling,
    DriveState,
    Fault,
    Feedback,
    Heartbeat,
    Message,
    Unwrapper,
    config_frame,
    estop_frame,
)
from firmware_bridge.errors import LinkError
from firmware_bridge.links import Link
from hal.base import (
    Drives,
    DriveStatus,
    Encoders,
    EncoderSample,
    State,
    Status,
    Tracker,
    TrackerSample,
)
from hal.config import HardwareConfig
from hal.errors import ConfigureError

#: Injected fault kinds (``--inject KIND@SECONDS``) and the transports they apply to.
FAULT_KINDS: dict[str, tuple[str, ...]] = {
    "drop-feedback": ("can", "serial"),
    "corrupt-frame": ("can", "serial"),
    "garbage-bytes": ("serial",),
    "bus-off": ("can",),
    "drive-fault": ("can", "serial"),
    "kill-firmware": ("can", "serial"),
    "encoder-jump": ("can", "serial"),
    "camera-dropout": ("can", "serial"),
    "nan-measurement": ("can", "serial"),
    "estop": ("can", "serial"),
}
TRACKER_KINDS = ("camera-dropout", "nan-measurement")


def parse_injections(specs: Sequence[str], transport: str) -> list[tuple[str, float]]:
    """``["KIND@SECONDS", ...]`` → [(kind, t_s)], refusing kinds the transport lacks.

    Raises:
        ValueError: unknown kind, a kind that does not apply to ``transport``, bad time.
    """
    out = []
    for text in specs:
        kind, sep, at = str(text).partition("@")
        if kind not in FAULT_KINDS:
            raise ValueError(f"--inject {text!r}: kind {kind!r} unknown; allowed: "
                             f"{', '.join(FAULT_KINDS)}")
        if transport not in FAULT_KINDS[kind]:
            raise ValueError(f"--inject {text!r}: {kind!r} does not apply to the {transport} "
                             f"transport; it applies to {', '.join(FAULT_KINDS[kind])}")
        try:
            t_s = float(at) if sep else 0.0
        except ValueError:
            raise ValueError(f"--inject {text!r}: time {at!r} is not a number of seconds") from None
        if not (math.isfinite(t_s) and t_s >= 0):
            raise ValueError(f"--inject {text!r}: time {t_s!r} s must be finite and >= 0")
        out.append((kind, t_s))
    return sorted(out, key=lambda kt: kt[1])


class Injector:
    """Fires scheduled faults at the first cycle whose loop time reaches them.

    Args:
        schedule: [(kind, t_s)] from :func:`parse_injections`.
        handlers: kind → callable run once when the kind falls due (link kinds).
    """

    def __init__(self, schedule: Sequence[tuple[str, float]],
                 handlers: dict[str, Callable[[], None]] | None = None) -> None:
        self.link_kinds = [(k, t) for k, t in schedule if k not in TRACKER_KINDS]
        self.tracker_from = {k: t for k, t in reversed(schedule) if k in TRACKER_KINDS}
        self.handlers = handlers or {}
        #: (kind, loop time it fired at)
        self.fired: list[tuple[str, float]] = []

    def tick(self, t: float) -> None:
        """Run the handlers of every link kind due at ``t``."""
        while self.link_kinds and self.link_kinds[0][1] <= t + 1e-9:
            kind, _ = self.link_kinds.pop(0)
            self.fired.append((kind, t))
            handler = self.handlers.get(kind)
            if handler is not None:
                handler()

    def tracker_fault(self, kind: str, t: float) -> bool:
        """True when tracker fault ``kind`` is active at ``t`` (it stays active)."""
        start = self.tracker_from.get(kind)
        return start is not None and t + 1e-9 >= start


#: drive states by their 2-bit wire value
_STATES = tuple(DriveState(i) for i in range(4))


@dataclass
class NodeState:
    """What the host knows of one drive from its feedback and heartbeats."""

    unwrap: Unwrapper = field(default_factory=Unwrapper)
    count: int = 0  # unwrapped
    state: DriveState = DriveState.DISABLED
    faults: int = 0
    current_ma: int = 0
    seq: int = 0
    fresh: bool = False
    seen: bool = False
    heartbeats: int = 0
    braked: bool = False  # FEEDBACK status bit 3: the holding brake is closed


class DriveBus:
    """The link of one rig, shared by its drives and encoders (see module docstring).

    Args:
        open_link: opens the transport (called by the first ``acquire``).
        cfg: hardware configuration (scalings, limits, watchdog).
        transport: "can" or "serial" (for messages).
        kick: called after every handshake send; in lockstep it lets the simulated
            firmware process the frames at once (no time passes), else None.
        after_tick: called with the loop time after every cycle's batch (see
            :mod:`hal.backends.can`).
        handshake_timeout_s: deadline of configuration and enable handshakes, s.
        crc_burst: (errors, cycles): that many serial CRC/framing errors within that
            many cycles is a fault.
        max_speed_m_per_s: fastest plausible cable speed; a larger encoder step
            between two samples is a fault (the firmware has its own detector too).
    """

    def __init__(self, open_link: Callable[[], Link], cfg: HardwareConfig, transport: str,
                 *, kick: Callable[[], None] | None = None, handshake_timeout_s: float = 2.0,
                 crc_burst: tuple[int, int] = (3, 50), max_speed_m_per_s: float = 5.0,
                 on_close: Callable[[], None] | None = None,
                 after_tick: Callable[[float], None] | None = None) -> None:
        self._open_link = open_link
        self.cfg = cfg
        self.transport = transport
        self.kick = kick
        #: called after each cycle's batch (in-process firmware: answer the SYNC now)
        self.after_tick = after_tick
        self.timeout_s = handshake_timeout_s
        self.link: Link | None = None
        self._users = 0
        self._on_close = on_close
        n = cfg.n_drives
        self.n = n
        self.nodes = [NodeState() for _ in range(n)]
        self.encoders = [
            CommandEncoder(n, tension_min_n=cfg.tension_min_n, tension_max_n=cfg.tension_max_n,
                           scaling=DriveScaling(d.drum_radius_m, d.torque_constant_nm_per_a),
                           # a hardware file is validated against the 80 N motor; a virtual
                           # rig of a described robot carries its cables' own rating
                           rated_tension_n=max(RATED_TENSION_N, cfg.tension_max_n))
            for d in cfg.drives
        ]
        # signed by the winch's sense (robot.drives[i].direction): the host's sign on
        # the count. The wire's command is a tension the firmware turns into winding-in
        # current, so the effort's sense is the firmware's own.
        self.mpc = [d.direction * 2.0 * math.pi * d.drum_radius_m / cfg.encoder_counts_per_rev
                    for d in cfg.drives]
        self._seq = 0
        self._t_of_seq = [0.0] * 256
        #: the loop's clock (real time): a tick is stamped with the time it is actually
        #: sent, which after a stall of the host inside the cycle is later than the
        #: tick's nominal t; the drives latch their encoders on receipt
        #: (None from it: no running clock yet)
        self.time_source: Callable[[], float | None] | None = None
        self.crc_burst = crc_burst
        self._crc_hist: list[int] = []
        self.max_speed_m_per_s = max_speed_m_per_s
        self.injector: Injector | None = None
        self._pumped_t: float | None = None
        self.estop_requested = ""
        #: the safe stop asked for the holding brakes: every tick from then on carries BRAKE
        self.brake = False
        self.config_acks: list[ConfigAck] = []
        #: told how long each read of the cycle was blocked waiting for the drives, s
        #: (the real-time clock's ``add_wait``: kept out of the host's work per cycle)
        self.wait_sink: Callable[[float], None] | None = None

    # ------------------------------------------------------------- lifecycle
    def acquire(self) -> None:
        """Open the link for one more user (the first opens it)."""
        if self.link is None:
            try:
                self.link = self._open_link()
            except LinkError as exc:
                raise ConfigureError(str(exc)) from exc
        self._users += 1

    def release(self) -> None:
        """One user less; the last closes the link and any simulated firmware."""
        self._users = max(0, self._users - 1)
        if self._users == 0 and self.link is not None:
            link, self.link = self.link, None
            try:
                link.close()
            finally:
                if self._on_close is not None:
                    self._on_close()

    # ---------------------------------------------------------------- traffic
    def _handle(self, msgs: Sequence[Message]) -> None:
        nodes = self.nodes
        n = self.n
        for m in msgs:
            if isinstance(m, Feedback):
                if m.node > n:
                    continue
                s = nodes[m.node - 1]
                s.count = s.unwrap.update(m.count)
                s.state = m.state
                s.faults = int(m.faults)
                s.current_ma = m.current_ma
                s.seq = m.seq
                s.fresh = True
                s.seen = True
                s.braked = m.braked
            elif isinstance(m, Heartbeat):
                if m.node <= n:
                    nodes[m.node - 1].heartbeats += 1
            elif isinstance(m, ConfigAck):
                self.config_acks.append(m)

    def pump(self, t: float | None = None, *, again: bool = True) -> None:
        """Drain the link without blocking (never raises). ``t`` (the loop time) is
        remembered; with ``again=False`` a call at the same ``t`` as the last one is
        skipped — the drives' write right after the encoders' read in one cycle: nothing
        the cycle needs arrives in between, and each empty poll of a python-can bus costs
        several µs of the 1 kHz budget.

        The read stops after the last drive's feedback to the tick last sent
        (:meth:`firmware_bridge.links.Link.poll_feedback`): frames behind it (a
        heartbeat) wait for the next cycle, and a cycle whose feedback is in makes no
        read that finds the bus empty. Feedback is applied from its raw fields, without
        a message object."""
        link = self.link
        if link is not None:
            if not again and t is not None and t == self._pumped_t:
                return
            self._pumped_t = t
            fbs, msgs = link.poll_feedback((self.n, self._seq))
            if fbs:
                self._apply_feedback(fbs)
            if msgs:
                self._handle(msgs)

    def _apply_feedback(self, fbs: Sequence[tuple[int, int, int, int, int]]) -> None:
        """Feedback tuples ``(node, count, current_ma, status, seq)`` into the nodes
        (what :meth:`_handle` does with :class:`Feedback` messages)."""
        nodes = self.nodes
        n = self.n
        for node, count, current_ma, status, seq in fbs:
            if node > n:
                continue
            s = nodes[node - 1]
            s.count = s.unwrap.update(count)
            s.state = _STATES[status & 0x03]
            s.faults = status >> 4
            s.braked = bool(status & 0x08)
            s.current_ma = current_ma
            s.seq = seq
            s.fresh = True
            s.seen = True

    def tick_outstanding(self) -> bool:
        """A tick was sent whose feedback has not arrived yet (last drive's echo)."""
        return self.nodes[-1].seq != self._seq

    def health_reason(self) -> str:
        """'' when the link can carry commands, else why not (bus-off, lost, CRC burst)."""
        link = self.link
        if link is None:
            return "link closed"
        if not link.ok:
            return f"{self.transport} link: {link.health().reason}"
        if self.transport == "serial":
            errs = link.stats.crc_errors + link.stats.framing_errors
            hist = self._crc_hist
            hist.append(errs)
            n_err, window = self.crc_burst
            if len(hist) > window:
                del hist[0]
            if errs - hist[0] >= n_err:
                return (f"serial CRC/framing error burst: {errs - hist[0]} errors in "
                        f"{len(hist)} cycles (limit {n_err - 1})")
        return ""

    def send_tick(self, t: float, setpoints_n: Sequence[float], enable: bool) -> int:
        """Encode one tick (limits checked again per drive) and send it as one batch."""
        seq = self._seq = (self._seq + 1) & 0xFF
        now = self.time_source() if self.time_source is not None else None
        self._t_of_seq[seq] = t if now is None or now < t else now
        last = self.n - 1
        brake = self.brake
        frames = [enc.encode(i, setpoints_n[i], seq, enable=enable, sync=i == last, brake=brake)
                  for i, enc in enumerate(self.encoders)]
        assert self.link is not None
        return self.link.send_batch(frames)

    def t_of(self, seq: int) -> float:
        """Loop time at which the tick that carried ``seq`` was sent."""
        return self._t_of_seq[seq & 0xFF]

    def _exchange(self, frames: list, predicate: Callable[[Message], bool], what: str) -> Message:
        link = self.link
        assert link is not None
        link.send_batch(frames)
        if self.kick is not None:
            self.kick()
        try:
            msg, seen = link.wait_for(predicate, self.timeout_s)
        except LinkError as exc:
            raise ConfigureError(f"{what}: no answer from the drives within "
                                 f"{self.timeout_s:g} s ({exc})") from exc
        self._handle(seen)
        return msg

    def configure_drives(self) -> None:
        """Clear latched faults, then set watchdog and current limit; each write acknowledged."""
        wd_ms = int(round(self.cfg.watchdog_timeout_s * 1000))
        for i, d in enumerate(self.cfg.drives):
            node = i + 1
            for key, value in ((ConfigKey.CLEAR_FAULTS, 0), (ConfigKey.WATCHDOG_TIMEOUT_MS, wd_ms),
                               (ConfigKey.CURRENT_LIMIT_MA, d.current_limit_ma)):
                def is_ack(m: object, node: int = node, key: ConfigKey = key) -> bool:
                    return isinstance(m, ConfigAck) and m.node == node and m.key == key

                ack = self._exchange([config_frame(node, key, value)], is_ack,
                                     f"configuring drive {node} ({key.name}={value})")
                assert isinstance(ack, ConfigAck)
                if ack.result is not ConfigResult.OK:
                    raise ConfigureError(f"drive {node} refused {key.name}={value}: "
                                         f"{ack.result.name} (value in effect {ack.value})")

    def enable(self, hold_n: Sequence[float]) -> None:
        """Enable every drive at ``hold_n`` and wait for all to report ENABLED.

        Raises:
            ConfigureError: a drive did not come up (its state and faults named).
        """
        for s in self.nodes:
            s.seen = False
        link = self.link
        assert link is not None
        self.send_tick(0.0, hold_n, True)
        if self.kick is not None:
            self.kick()
        deadline_msgs: list[Message] = []
        try:
            _, deadline_msgs = link.wait_for(lambda m: self._all_enabled_after(m), self.timeout_s)
        except LinkError:
            pass
        self._handle(deadline_msgs)
        bad = [(i + 1, s) for i, s in enumerate(self.nodes)
               if not s.seen or s.state is not DriveState.ENABLED]
        if bad:
            desc = "; ".join(
                f"drive {node}: " + (f"state {s.state.name}, faults {Fault(s.faults & 0xF)!r}"
                                     if s.seen else "no feedback")
                for node, s in bad)
            raise ConfigureError(f"drives did not enable within {self.timeout_s:g} s: {desc}")

    def _all_enabled_after(self, m: Message) -> bool:
        self._handle([m])
        return all(s.seen and s.state is DriveState.ENABLED for s in self.nodes)

    def disable(self) -> None:
        """Send the disable tick; wait briefly for the drives to confirm (best effort)."""
        if self.link is None:
            return
        self.send_tick(self._t_of_seq[self._seq], [0.0] * self.n, False)
        if self.kick is not None:
            self.kick()
            self.pump()
            return
        try:
            _, seen = self.link.wait_for(
                lambda m: self._all_disabled_after(m), min(self.timeout_s, 0.5))
        except LinkError:
            return
        self._handle(seen)

    def _all_disabled_after(self, m: Message) -> bool:
        self._handle([m])
        return all(s.state is not DriveState.ENABLED for s in self.nodes)

    def estop(self) -> None:
        """Broadcast the emergency-stop frame (every drive off at once, latched)."""
        if self.link is not None:
            self.link.send(estop_frame(1))
            if self.kick is not None:
                self.kick()


class BusDrives(Drives):
    """What the drives of a shared bus have in common, whatever the bus speaks (this
    project's protocol: :class:`LinkDrives`; CiA 402: ``hal.backends.cia402``).

    The bus (``bus``) is shared with the encoders of the same drives: configure takes a
    reference on it and shutdown gives it back (the last one closes the link); activate
    clears a pending emergency-stop request and enables the drives holding ``hold_n``;
    :meth:`request_estop` makes the next write report it. A subclass sets ``_pump`` (what
    reading the bus before a write is) and writes the tick in ``_write`` after
    :meth:`_gate`.
    """

    def __init__(self, bus: Any, hold_n: Sequence[float]) -> None:
        super().__init__(bus.n)
        self.bus = bus
        self.hold_n = [float(v) for v in hold_n]

    def _on_configure(self) -> None:
        self.bus.acquire()

    def _on_activate(self) -> None:
        self.bus.estop_requested = ""
        self.bus.enable(self.hold_n)

    def _on_shutdown(self) -> None:
        self.bus.release()

    def _pump(self, t: float) -> None:
        raise NotImplementedError

    def _gate(self, t: float) -> Status | None:
        """Before a tick is written: the fault injector's clock, a requested emergency
        stop (FAULT), the bus read, the link's health (ERROR); None when the tick may go."""
        bus = self.bus
        if bus.injector is not None:
            bus.injector.tick(t)
        if bus.estop_requested:
            self.fault = bus.estop_requested
            return Status.FAULT
        self._pump(t)
        reason = bus.health_reason()
        if reason:
            self.fault = reason
            return Status.ERROR
        return None

    def request_estop(self, reason: str = "emergency stop") -> None:
        """Make the next write report the e-stop (the loop then disables without a ramp)."""
        self.bus.estop_requested = reason


class BusEncoders(Encoders):
    """What the encoders of a shared bus have in common: the home lengths (one per
    drive, m), homed at the first sample after activation (``_count_home``), the last
    sample kept (``_last``, returned with a non-OK status), and the bus reference taken
    at configure and given back at shutdown (see :class:`BusDrives`)."""

    def __init__(self, bus: Any, home_lengths_m: Vector) -> None:
        super().__init__()
        self.bus = bus
        self.home = tuple(float(v) for v in home_lengths_m)
        if len(self.home) != bus.n:
            raise ValueError(f"{len(self.home)} home lengths for {bus.n} drives")
        self._count_home: list[int] | None = None
        self._last: EncoderSample | None = None

    def _on_configure(self) -> None:
        self.bus.acquire()

    def _on_activate(self) -> None:
        self._count_home = None  # latch at the first sample after the enable handshake
        self._last = None

    def _on_shutdown(self) -> None:
        self.bus.release()


class LinkDrives(BusDrives):
    """Tension setpoints (N) → current setpoints over the link (one batch a tick)."""

    bus: DriveBus

    def _on_configure(self) -> None:
        self.bus.acquire()
        try:
            self.bus.configure_drives()
        except Exception:
            self.bus.release()
            raise

    def _on_activate(self) -> None:
        self.bus.brake = False
        super()._on_activate()

    def _on_deactivate(self) -> None:
        self.bus.disable()

    def _engage_brakes(self, t: float) -> Status:
        """Every later tick (and the disable) carries the BRAKE flag (PROTOCOL.md, "Holding
        brake"); the ticks go to every drive, also to one that faulted."""
        self.bus.brake = True
        return Status.OK

    def brakes_closed(self) -> list[bool]:
        return [s.braked for s in self.bus.nodes]

    def measured_effort(self) -> list[float]:
        """Per drive, the tension its measured current makes, N (from the last feedback)."""
        return [enc.scaling.tension_n(s.current_ma)
                for enc, s in zip(self.bus.encoders, self.bus.nodes, strict=True)]

    def _pump(self, t: float) -> None:
        self.bus.pump(t, again=False)

    def _write(self, t: float, effort: np.ndarray) -> Status:
        gate = self._gate(t)
        if gate is not None:
            return gate
        bus = self.bus
        enabled = DriveState.ENABLED
        for s in bus.nodes:
            if s.state is not enabled and not bus.brake:  # the stop's ticks go to all
                return self._not_enabled()
        sent = bus.send_tick(t, effort, True)  # type: ignore[arg-type]
        if bus.after_tick is not None:
            bus.after_tick(t)
        if sent != bus.n:
            # a link that failed while sending says why (a peer gone, a bus-off)
            self.fault = bus.health_reason() or f"sent {sent} of {bus.n} command frames"
            return Status.ERROR
        return Status.OK

    def _not_enabled(self) -> Status:
        for i, s in enumerate(self.bus.nodes):
            if s.state is not DriveState.ENABLED:
                self.fault = (f"drive {i + 1} is no longer ENABLED: state {s.state.name}, faults "
                              f"{Fault(s.faults & 0xF)!r}")
                break
        return Status.FAULT

    def fault_bits(self) -> list[int]:
        """Per drive fault bits from the latest feedback (no status object built)."""
        return [s.faults for s in self.bus.nodes]

    def status(self) -> DriveStatus:
        nodes = self.bus.nodes
        return DriveStatus([s.state is DriveState.ENABLED for s in nodes],
                           [s.faults for s in nodes], [s.current_ma / 1000.0 for s in nodes])

    def emergency_stop(self) -> None:
        """ESTOP frame: every drive off at once, no ramp."""
        self.bus.estop()



class LinkEncoders(BusEncoders):
    """Feedback counts → actuator lengths (m), homed at activation; see module docstring."""

    bus: DriveBus

    def __init__(self, bus: DriveBus, home_lengths_m: Vector) -> None:
        super().__init__(bus, home_lengths_m)
        #: real time: how long a read may wait for a tick's late feedback, s
        self.feedback_wait_s = 0.0
        #: reads that had to wait for a tick's feedback (real time)
        self.waits = 0

    def _wait_feedback(self) -> bool:
        """Wait (bounded by ``feedback_wait_s``) for the rest of the tick's feedback.

        The time blocked in the link's reads (``Link.blocked_s``: the drives, or the
        simulated firmware, work meanwhile) goes to ``bus.wait_sink``; decoding what
        arrived stays the host's work."""
        bus = self.bus
        link = bus.link
        assert link is not None
        blocked0 = link.blocked_s
        deadline = time.monotonic() + self.feedback_wait_s
        nodes = bus.nodes
        try:
            while True:
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    return False
                bus._handle(link.recv(remaining))  # noqa: SLF001 - same module
                if all(s.fresh for s in nodes):
                    return True
        finally:
            self.waits += 1
            sink = bus.wait_sink
            if sink is not None:
                sink(link.blocked_s - blocked0)

    def _read(self, t: float) -> tuple[Status, EncoderSample | None]:
        bus = self.bus
        bus.pump(t)
        nodes = bus.nodes
        link = bus.link
        if link is None or not link.ok:
            self.fault = bus.health_reason()
            return Status.ERROR, self._last
        fresh = True
        for s in nodes:
            if not s.fresh:
                fresh = False
                break
        if not fresh:
            # wait only for the feedback of a tick actually sent (not before the first)
            if self.feedback_wait_s <= 0 or not bus.tick_outstanding():
                return Status.STALE, self._last
            if not self._wait_feedback():
                return Status.STALE, self._last
        counts = []
        for s in nodes:
            counts.append(s.count)
            s.fresh = False
        if self._count_home is None:
            self._count_home = counts
        q = tuple([h + (c - c0) * k for h, c, c0, k in zip(self.home, counts, self._count_home,
                                                            bus.mpc, strict=True)])
        last = self._last
        t_sample = bus.t_of(nodes[-1].seq)
        if last is not None:
            # no cable moves faster than max_speed: a larger step is a glitch or a slip.
            # The drives latched the two samples somewhere between the previous SYNC's
            # sending and now (the host knows when it sent a SYNC, not when it was
            # latched: a drive, or a simulated one starved of its CPU, may latch late), so
            # the motion took at most now − that sending; the margin covers rounding.
            # The drives check the step against their own clock too.
            now = bus.time_source() if bus.time_source is not None else None
            span = (t if now is None or now < t else now) - last.t_sample
            if span < 1e-3:
                span = 1e-3
            lim = bus.max_speed_m_per_s * span + 0.02
            for i, (qi, qi_last) in enumerate(zip(q, last.q, strict=True)):
                step = qi - qi_last
                if not -lim <= step <= lim:
                    self.fault = (f"encoder {i + 1} jumped {step * 1e3:.1f} mm in at most "
                                  f"{span * 1e3:.0f} ms (limit {bus.max_speed_m_per_s:g} m/s)")
                    return Status.FAULT, last
        self._last = EncoderSample(q, t_sample, counts)  # type: ignore[arg-type]
        return Status.OK, self._last


class TruthCameraTracker(Tracker):
    """The simulated camera (:class:`sim_backend.sensors.CameraModel`) over a truth source.

    ``truth_fn()`` returns the plant's true task position (in-process plant, or the
    firmware process's shared memory). For simulated firmware only.
    """

    def __init__(self, truth_fn: Callable[[], Vector], camera: object,
                 sync: Callable[[float], None] | None = None) -> None:
        super().__init__()
        self.truth_fn = truth_fn
        self.camera = camera
        #: brings a real-time plant to loop time t before a frame is captured
        self.sync = sync
        self._last: TrackerSample | None = None

    def _read(self, t: float) -> tuple[Status, TrackerSample | None]:
        cam = self.camera
        if self.sync is not None and cam.due(t):  # type: ignore[attr-defined]
            self.sync(t)
        while cam.due(t):  # type: ignore[attr-defined]
            cam.capture(t, np.asarray(self.truth_fn(), dtype=float))  # type: ignore[attr-defined]
        got = cam.deliver(t)  # type: ignore[attr-defined]
        if got is None:
            return Status.STALE, self._last
        t_cap, seq, x = got
        self._last = TrackerSample(x, t_cap, seq)
        return Status.OK, self._last


class FaultableTracker(Tracker):
    """Wraps a tracker; injected camera dropout (no new frames) and NaN measurements."""

    def __init__(self, inner: Tracker, injector: Injector) -> None:
        super().__init__()
        self.inner = inner
        self.injector = injector

    def _on_configure(self) -> None:
        self.inner.configure()

    def _on_activate(self) -> None:
        self.inner.activate()

    def _on_deactivate(self) -> None:
        self.inner.deactivate()

    def _on_shutdown(self) -> None:
        self.inner.shutdown()

    def _read(self, t: float) -> tuple[Status, TrackerSample | None]:
        st, s = self.inner.read(t)
        self.fault = self.inner.fault
        inj = self.injector
        if inj.tracker_fault("camera-dropout", t):
            return Status.STALE, None
        if st is Status.OK and s is not None and inj.tracker_fault("nan-measurement", t):
            return st, TrackerSample(np.full(len(s.x), math.nan), s.t_capture, s.seq)
        return st, s

    @property
    def state_inner(self) -> State:
        return self.inner.state


@dataclass
class Peer:
    """Simulated hardware that whoever composes the rig attached to its bus or port.

    The HAL never builds it (``hal`` imports no simulation): as python-can's
    ``virtual`` interface is a peer of its hardware interfaces, the simulated drives are
    a peer of the real ones on the same bus or port, started from outside
    (``paradapt.backends`` with the providers of ``sim_backend.attach``).

    Attributes:
        start: called when the rig's link opens (at configure), before the host opens
            its end. Returns what the host opens: for serial the port (a device path or
            pyserial URL, or an open :class:`firmware_bridge.links.PortLike`); for CAN
            None (the firmware already listens on the configuration's channel).
        stop: called once after the host's link closed (give back what ``start`` took).
        handlers: injected-fault kind → what the simulated drives do (the host-side
            kinds are the backend's own).
        tracker: the simulated camera (None: the configuration's stereo cameras).
        truth: the plant's true ``(x, xdot)`` for the log, or None.
        lockstep: an object with ``advance(dt)`` when the peer runs in lockstep with
            the loop (:class:`hal.loop.LockstepClock`), else None (real time).
        kick: in lockstep, lets the peer answer the frames just sent (handshakes).
        info: entries for ``Rig.info`` (the firmware's counters, the plant …).
        loop_cpu: the one CPU the peer shares with the loop, or None.
    """

    start: Callable[[], object]
    stop: Callable[[], None]
    handlers: dict[str, Callable[[], None]] = field(default_factory=dict)
    tracker: Tracker | None = None
    truth: Callable[[], object] | None = None
    lockstep: object | None = None
    kick: Callable[[], None] | None = None
    info: dict[str, object] = field(default_factory=dict)
    loop_cpu: int | None = None
