"""Simulated drive firmware: the drives' own behaviour behind the firmware_bridge protocol.

:class:`FirmwareCore` is the firmware of N drives (nodes 1..N), independent of the
transport: it consumes frames (:meth:`FirmwareCore.handle`), moves simulated time on
(:meth:`FirmwareCore.advance`) and returns the frames it would put on the wire. It
drives a plant through :class:`PlantPort` (cable tension per actuator in N in,
actuator lengths in m out).

What it models: the per-drive state machine (DISABLED / ENABLED / FAULT / ESTOP), the
SYNC point (setpoints applied and encoders latched together), a command watchdog that
forces zero tension and FAULT(WATCHDOG) when commands stop for longer than its
timeout, the current limit (LIMITED bit), encoder counts from the plant's actuator
lengths (int32, wrapping, arbitrary power-on value) with a jump detector (FAULT
ENCODER), configuration with acknowledgement, heartbeats, e-stop, counters; with
``FirmwareConfig.brakes`` a spring-applied holding brake per drive (closed whenever the
power stage is off or a command carries BRAKE, released by an enabling command without
BRAKE; the plant models its engage time and the locked drum, and the feedback reports
BRAKED) and, for a hung firmware, the power stage's own watchdog, which closes the brakes
``watchdog_timeout_s`` after the firmware stopped.
What it does not model: current-loop dynamics (measured current = applied setpoint),
bus timing and arbitration, electrical faults other than the injected ones.

Transports: :class:`sim_backend.firmware.virtual_can.VirtualCanFirmware` (python-can
``virtual`` bus, in-process, with a deterministic ``step`` for lockstep simulation and
an optional real-time thread) and ``python -m sim_backend.firmware.process`` (a separate
process behind a pseudo-terminal, for the serial link).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from firmware_bridge import codec
from firmware_bridge.codec import (
    CONFIG_RANGES,
    ID_ESTOP,
    ID_SYNC,
    Command,
    Config,
    ConfigAck,
    ConfigKey,
    ConfigResult,
    DriveScaling,
    DriveState,
    EncoderScaling,
    Fault,
    Feedback,
    Frame,
    Heartbeat,
)
from firmware_bridge.errors import DecodeError

#: how many of the longest silences from the host :attr:`FirmwareStats.rx_gaps` keeps
RX_GAPS_KEPT = 32
#: the shortest silence it keeps, s (two periods of a 1 kHz loop: a late tick is not one)
RX_GAP_KEPT_MIN_S = 0.002


class PlantPort(Protocol):
    """What the firmware needs of the simulated plant (sim_backend.plant.Plant provides it)."""

    def set_efforts(self, efforts: Sequence[float]) -> None:
        """Cable tension per actuator, N (the plant clips to [0, 80])."""

    def advance(self, dt_s: float) -> None:
        """Move simulated time on by ``dt_s`` seconds."""

    def actuator_positions(self) -> np.ndarray:
        """Actuator cable lengths, m, shape (n_drives,)."""


@dataclass
class FirmwareConfig:
    """Power-on configuration of the simulated drives.

    Attributes:
        n_drives: 1..8.
        watchdog_timeout_s: commands may pause this long before FAULT(WATCHDOG), s.
        current_limit_ma: per-drive current limit, mA (8000 mA = 80 N by default scaling).
        heartbeat_period_s: heartbeat period, s.
        scaling: tension ↔ current (must match the host's).
        encoder: counts ↔ metres.
        initial_counts: encoder counts at power-on per drive (default 0; set near
            2**31 to exercise wrap).
        max_speed_m_per_s: a latched count implying a faster cable is an encoder fault.
        reversed_drives: drives (0-based) whose winch is mounted the other way: their
            current pays the cable out (no tension: a cable cannot push) and their
            count grows as the cable winds in (scenario ``sim.reversed_drives``).
        brakes: every drive has a holding brake (see the module docstring); the plant
            must offer ``command_brakes`` and ``brakes_closed``.
    """

    n_drives: int = 3
    watchdog_timeout_s: float = 0.020
    current_limit_ma: int = 8000
    heartbeat_period_s: float = 0.100
    scaling: DriveScaling = field(default_factory=DriveScaling)
    encoder: EncoderScaling = field(default_factory=EncoderScaling)
    initial_counts: Sequence[int] | None = None
    max_speed_m_per_s: float = 10.0
    reversed_drives: tuple[int, ...] = ()
    brakes: bool = False

    def __post_init__(self) -> None:
        if not 1 <= self.n_drives <= codec.MAX_NODES:
            raise ValueError(f"n_drives {self.n_drives!r} outside [1, {codec.MAX_NODES}]")
        if not 0.002 <= self.watchdog_timeout_s <= 1.0:
            raise ValueError(f"watchdog_timeout_s {self.watchdog_timeout_s!r} outside [0.002, 1]")
        if not 0 <= self.current_limit_ma <= codec.INT16_MAX:
            raise ValueError(
                f"current_limit_ma {self.current_limit_ma!r} outside [0, {codec.INT16_MAX}]"
            )
        if not 0.01 <= self.heartbeat_period_s <= 10.0:
            raise ValueError(f"heartbeat_period_s {self.heartbeat_period_s!r} outside [0.01, 10]")
        if self.initial_counts is not None and len(self.initial_counts) != self.n_drives:
            raise ValueError(
                f"initial_counts has {len(self.initial_counts)} values, expected {self.n_drives}"
            )


def wrap_int32(value: int) -> int:
    """``value`` folded into the int32 range, as a 32-bit hardware counter does."""
    return (value + 0x8000_0000) % 0x1_0000_0000 - 0x8000_0000


@dataclass
class DriveSim:
    """State of one simulated drive (inspect it in tests; the wire is the interface)."""

    node: int
    state: DriveState = DriveState.DISABLED
    faults: Fault = Fault(0)
    pending_ma: int = 0
    pending_seq: int = 0
    pending_enable: bool = False
    pending_brake: bool = False
    applied_ma: int = 0
    applied_seq: int = 0
    limited: bool = False
    since_command_s: float = 0.0
    count_offset: int = 0  # injected encoder jump, counts
    last_count: int | None = None
    heartbeat_counter: int = 0


@dataclass
class FirmwareStats:
    """Counters of the simulated firmware."""

    frames_in: int = 0
    commands: int = 0
    syncs: int = 0
    decode_errors: int = 0
    feedback_sent: int = 0
    heartbeats_sent: int = 0
    watchdog_trips: int = 0
    estops: int = 0
    configs: int = 0
    #: real time: the longest silence between two frames from the host while a drive was
    #: enabled (the host streams a batch every period then), ms — a stall of the host or of
    #: this firmware's thread, which a stale-feedback stop must be backed by
    rx_gap_max_ms: float = 0.0
    #: real time: the longest of those silences, ``[end, length]`` each — ``end`` on the
    #: machine's monotonic clock (``time.monotonic``, shared by the host's process), s,
    #: ``length`` in ms — at most :data:`RX_GAPS_KEPT`, in time order. With the host loop's
    #: own monotonic cycle 0 they say *when* the drives went unserved, so a supervisor
    #: stop can be set against the silence just before it
    rx_gaps: list[list[float]] = field(default_factory=list)


class FirmwareCore:
    """N drives behind the protocol, transport-free and deterministic (see module doc)."""

    def __init__(self, plant: PlantPort, config: FirmwareConfig | None = None) -> None:
        self.config = config or FirmwareConfig()
        c = self.config
        self.plant = plant
        self.drives = [DriveSim(node=i + 1) for i in range(c.n_drives)]
        self.stats = FirmwareStats()
        self.watchdog_timeout_s = c.watchdog_timeout_s
        self.current_limit_ma = [c.current_limit_ma] * c.n_drives
        self.heartbeat_period_s = c.heartbeat_period_s
        self.hung = False
        self._hung_s = 0.0
        self.time_s = 0.0
        self._since_heartbeat_s = 0.0
        self._since_latch_s = 0.0
        self._prev_rx_s: float | None = None
        q0 = np.asarray(plant.actuator_positions(), dtype=float)
        if q0.shape != (c.n_drives,):
            raise ValueError(f"plant has {q0.shape} actuator positions, expected ({c.n_drives},)")
        self._q0 = q0.copy()
        self._count0 = list(c.initial_counts) if c.initial_counts else [0] * c.n_drives
        self._mpc = c.encoder.metres_per_count
        self._apply_efforts()

    # ------------------------------------------------------------- injection
    def inject_drive_fault(self, drive: int, bits: Fault = Fault.DRIVER) -> None:
        """Drive ``drive`` (0-based) faults now: power stage off, fault bits set."""
        self._fault(self.drives[drive], bits)
        self._apply_efforts()

    def inject_encoder_jump(self, drive: int, counts: int) -> None:
        """Drive ``drive``'s encoder count jumps by ``counts`` (a glitch or slipped disc)."""
        self.drives[drive].count_offset += counts

    def stop_responding(self, hung: bool = True) -> None:
        """The firmware hangs: it ignores frames and sends nothing (efforts stay as they were)."""
        self.hung = hung

    # ------------------------------------------------------------ processing
    def host_bytes_at(self, now_s: float) -> float:
        """Real time: the transport read host bytes at ``now_s`` (monotonic, s).

        Returns the silence since the previous read, s, and keeps the longest in
        ``stats.rx_gap_max_ms`` — measured only while a drive is enabled (the host streams
        a batch every period then; during the handshakes and after disable it need not),
        else 0.0. A stall of the host or of the firmware's own thread shows here, which a
        stale-feedback stop must be backed by."""
        prev, self._prev_rx_s = self._prev_rx_s, now_s
        if prev is None or not any(d.state is DriveState.ENABLED for d in self.drives):
            return 0.0
        gap = now_s - prev
        if 1e3 * gap > self.stats.rx_gap_max_ms:
            self.stats.rx_gap_max_ms = round(1e3 * gap, 3)
        gaps = self.stats.rx_gaps
        if gap > RX_GAP_KEPT_MIN_S and (len(gaps) < RX_GAPS_KEPT
                                        or 1e3 * gap > min(g[1] for g in gaps)):
            if len(gaps) >= RX_GAPS_KEPT:
                gaps.remove(min(gaps, key=lambda g: g[1]))
            gaps.append([round(now_s, 6), round(1e3 * gap, 3)])
        return gap

    def handle(self, frame: Frame) -> list[Frame]:
        """Process one received frame; returns the frames the drives send in response."""
        if self.hung:
            return []
        self.stats.frames_in += 1
        ident = frame.arbitration_id
        if ident == ID_ESTOP:  # acted on whatever the payload (fail safe)
            self.stats.estops += 1
            for d in self.drives:
                d.state = DriveState.ESTOP
                d.applied_ma = 0
                d.limited = False
            self._apply_efforts()
            return []
        try:
            msg = codec.decode(ident, frame.data)
        except DecodeError:
            self.stats.decode_errors += 1
            return []
        if ident == ID_SYNC:
            return self._sync()
        if isinstance(msg, Command):
            self.stats.commands += 1
            if msg.node <= len(self.drives):
                d = self.drives[msg.node - 1]
                d.pending_ma, d.pending_seq, d.pending_enable = msg.current_ma, msg.seq, msg.enable
                d.pending_brake = msg.brake
                d.since_command_s = 0.0
            return self._sync() if msg.sync else []
        if isinstance(msg, Config) and msg.node <= len(self.drives):
            return [codec.encode(self._configure(msg))]
        return []  # other nodes' traffic

    def advance(self, dt_s: float) -> list[Frame]:
        """Move simulated time on: watchdog, plant, heartbeats. Returns frames to send."""
        if not dt_s >= 0:
            raise ValueError(f"dt_s {dt_s!r} must be >= 0")
        self.time_s += dt_s
        self._since_latch_s += dt_s
        out: list[Frame] = []
        if self.hung and self.config.brakes:
            # the power stage's own watchdog: no firmware, no power, the brakes close
            self._hung_s += dt_s
            if self._hung_s > self.watchdog_timeout_s + 1e-12:
                self.plant.command_brakes([True] * len(self.drives))  # type: ignore[attr-defined]
        if not self.hung:
            tripped = False
            for d in self.drives:
                d.since_command_s += dt_s
                if (
                    d.state is DriveState.ENABLED
                    and d.since_command_s > self.watchdog_timeout_s + 1e-12
                ):
                    self.stats.watchdog_trips += 1
                    self._fault(d, Fault.WATCHDOG)
                    tripped = True
            if tripped:
                self._apply_efforts()
        self.plant.advance(dt_s)
        if not self.hung:
            self._since_heartbeat_s += dt_s
            if self._since_heartbeat_s >= self.heartbeat_period_s - 1e-12:
                self._since_heartbeat_s -= self.heartbeat_period_s
                for d in self.drives:
                    out.append(codec.encode(Heartbeat(d.node, d.state, d.heartbeat_counter)))
                    d.heartbeat_counter = (d.heartbeat_counter + 1) & 0xFF
                    self.stats.heartbeats_sent += 1
        return out

    def tensions_n(self) -> list[float]:
        """Cable tension each drive applies now, N."""
        rev = self.config.reversed_drives
        return [self.config.scaling.tension_n(-d.applied_ma if i in rev else d.applied_ma)
                for i, d in enumerate(self.drives)]

    def counts(self) -> list[int]:
        """Encoder counts now (int32, wrapped), as the next SYNC would latch them."""
        q = np.asarray(self.plant.actuator_positions(), dtype=float)
        rev = self.config.reversed_drives
        return [
            wrap_int32(self._count0[i] + (-1 if i in rev else 1) * round((q[i] - self._q0[i]) / self._mpc)
                       + d.count_offset)
            for i, d in enumerate(self.drives)
        ]

    # --------------------------------------------------------------- internal
    def _fault(self, d: DriveSim, bits: Fault) -> None:
        d.faults |= bits
        if d.state is not DriveState.ESTOP:
            d.state = DriveState.FAULT
        d.applied_ma = 0
        d.limited = False

    def _apply_efforts(self) -> None:
        self.plant.set_efforts(self.tensions_n())
        if self.config.brakes:
            # spring-applied: closed unless the power stage is on and no BRAKE was asked
            self.plant.command_brakes([  # type: ignore[attr-defined]
                d.state is not DriveState.ENABLED or d.pending_brake for d in self.drives])

    def brakes_closed(self) -> list[bool]:
        """Per drive: its holding brake holds (False for drives without brakes)."""
        if not self.config.brakes:
            return [False] * len(self.drives)
        return list(self.plant.brakes_closed)  # type: ignore[attr-defined]

    def _sync(self) -> list[Frame]:
        self.stats.syncs += 1
        counts = self.counts()
        max_step = self.config.max_speed_m_per_s * max(self._since_latch_s, 1e-3) / self._mpc
        self._since_latch_s = 0.0
        out: list[Frame] = []
        for i, d in enumerate(self.drives):
            if d.last_count is not None:
                step = wrap_int32(counts[i] - d.last_count)
                if abs(step) > max_step:
                    self._fault(d, Fault.ENCODER)
            d.last_count = counts[i]
            if d.state is DriveState.DISABLED and d.pending_enable:
                d.state = DriveState.ENABLED
            elif d.state is DriveState.ENABLED and not d.pending_enable:
                d.state = DriveState.DISABLED
            if d.state is DriveState.ENABLED:
                limit = self.current_limit_ma[i]
                d.applied_ma = max(-limit, min(limit, d.pending_ma))
                d.limited = d.applied_ma != d.pending_ma
            else:
                d.applied_ma, d.limited = 0, False
            d.applied_seq = d.pending_seq
        self._apply_efforts()
        # the brakes as the new states leave them (released at once, closing later)
        braked = self.brakes_closed()
        for i, d in enumerate(self.drives):
            out.append(
                codec.encode(
                    Feedback(
                        node=d.node,
                        count=counts[i],
                        current_ma=d.applied_ma,
                        state=d.state,
                        limited=d.limited,
                        faults=d.faults,
                        seq=d.applied_seq,
                        braked=braked[i],
                    )
                )
            )
            self.stats.feedback_sent += 1
        return out

    def _configure(self, cfg: Config) -> ConfigAck:
        self.stats.configs += 1
        i = cfg.node - 1
        d = self.drives[i]
        try:
            key = ConfigKey(cfg.key)
        except ValueError:
            return ConfigAck(cfg.node, cfg.key, ConfigResult.UNKNOWN_KEY, 0)
        if key is ConfigKey.CLEAR_FAULTS:
            d.faults = Fault(0)
            d.state = DriveState.DISABLED
            d.pending_enable = False
            d.applied_ma = 0
            d.last_count = None
            self._apply_efforts()
            return ConfigAck(cfg.node, key, ConfigResult.OK, 0)
        current = {
            ConfigKey.WATCHDOG_TIMEOUT_MS: round(self.watchdog_timeout_s * 1000),
            ConfigKey.CURRENT_LIMIT_MA: self.current_limit_ma[i],
            ConfigKey.HEARTBEAT_PERIOD_MS: round(self.heartbeat_period_s * 1000),
        }[key]
        if d.state is DriveState.ENABLED:
            return ConfigAck(cfg.node, key, ConfigResult.REFUSED_ENABLED, current)
        lo, hi = CONFIG_RANGES[key]
        if not lo <= cfg.value <= hi:
            return ConfigAck(cfg.node, key, ConfigResult.OUT_OF_RANGE, current)
        if key is ConfigKey.WATCHDOG_TIMEOUT_MS:
            self.watchdog_timeout_s = cfg.value / 1000.0  # one watchdog for the board
        elif key is ConfigKey.CURRENT_LIMIT_MA:
            self.current_limit_ma[i] = cfg.value
        else:
            self.heartbeat_period_s = cfg.value / 1000.0
        return ConfigAck(cfg.node, key, ConfigResult.OK, cfg.value)
