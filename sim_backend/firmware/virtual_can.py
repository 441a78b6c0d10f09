"""The simulated firmware on a python-can ``virtual`` bus, in the host's process.

:class:`VirtualCanFirmware` carries :class:`sim_backend.firmware.core.FirmwareCore`'s
frames over a python-can bus: stepped by the loop in lockstep, or answered by its own
thread in real time (:func:`realtime_can_firmware`, the thread fed by the bus). It also
injects the link faults only a transport can show: dropped and corrupted feedback,
garbage frames, bus-off.
"""

from __future__ import annotations

import random
import threading
import time

import can

from firmware_bridge.codec import Fault, Frame
from firmware_bridge.links import bus_off_error_frame, can_message, protocol_error_frame
from sim_backend.bus_thread import IDLE_WAKE_S, BusThreadDevice, raise_priority
from sim_backend.firmware.core import FirmwareConfig, FirmwareCore, PlantPort


class VirtualCanFirmware(BusThreadDevice):
    """The simulated firmware on a python-can ``virtual`` bus, in-process.

    Lockstep: call :meth:`step` once per control tick after the host sent its batch;
    it processes every pending frame (answering SYNC with feedback), then advances the
    plant by ``dt_s`` and sends any heartbeat due. Real time: :meth:`start` runs the
    same in a background thread against ``time.monotonic``.

    Link faults (firmware side): :meth:`drop_feedback`, :meth:`corrupt_feedback`
    (the host's controller rejects the frame: it sees a protocol error frame),
    :meth:`send_garbage`, :meth:`send_bus_off`.
    """

    def __init__(
        self,
        plant: PlantPort,
        channel: str = "paradapt",
        config: FirmwareConfig | None = None,
        *,
        bus: can.BusABC | None = None,
    ) -> None:
        super().__init__()
        self.core = FirmwareCore(plant, config)
        self.bus = bus or can.Bus(interface="virtual", channel=channel)
        self._lock = threading.RLock()
        self._drop_feedback = 0
        self._corrupt_feedback = 0
        self._rng = random.Random(0)
        self.frames_sent = 0

    # injection (thread-safe) --------------------------------------------------
    def drop_feedback(self, n: int = 1) -> None:
        """The next ``n`` feedback frames are not sent."""
        with self._lock:
            self._drop_feedback += n

    def corrupt_feedback(self, n: int = 1) -> None:
        """The next ``n`` feedback frames arrive corrupted (an error frame replaces them)."""
        with self._lock:
            self._corrupt_feedback += n

    def send_garbage(self, n: int = 5) -> None:
        """Put ``n`` random standard frames on the bus."""
        with self._lock:
            for _ in range(n):
                data = bytes(self._rng.randrange(256) for _ in range(self._rng.randrange(9)))
                self._send(Frame(self._rng.randrange(0x800), data))

    def send_bus_off(self) -> None:
        """Put a SocketCAN-style bus-off error frame on the bus (the virtual bus has none)."""
        with self._lock:
            self.bus.send(bus_off_error_frame())

    def inject_drive_fault(self, drive: int, bits: Fault = Fault.DRIVER) -> None:
        with self._lock:
            self.core.inject_drive_fault(drive, bits)

    def inject_encoder_jump(self, drive: int, counts: int) -> None:
        with self._lock:
            self.core.inject_encoder_jump(drive, counts)

    def stop_responding(self, hung: bool = True) -> None:
        with self._lock:
            self.core.stop_responding(hung)

    # running ------------------------------------------------------------------
    def _send(self, frame: Frame) -> None:
        self.bus.send(can_message(frame))
        self.frames_sent += 1

    def _emit(self, frames: list[Frame]) -> None:
        for f in frames:
            if 0x181 <= f.arbitration_id <= 0x188:
                if self._drop_feedback:
                    self._drop_feedback -= 1
                    continue
                if self._corrupt_feedback:
                    self._corrupt_feedback -= 1
                    self.bus.send(protocol_error_frame())
                    continue
            self._send(f)

    def process_pending(self) -> int:
        """Handle every frame waiting on the bus now; returns how many."""
        n = 0
        with self._lock:
            while True:
                msg = self.bus.recv(timeout=0.0)
                if msg is None:
                    return n
                n += 1
                if msg.is_error_frame or msg.is_extended_id or msg.is_remote_frame:
                    continue
                self._emit(self.core.handle(Frame(msg.arbitration_id, bytes(msg.data))))

    def step(self, dt_s: float) -> None:
        """Lockstep: process pending frames, then advance simulated time by ``dt_s``."""
        with self._lock:
            self.process_pending()
            self._emit(self.core.advance(dt_s))

    def start(self, period_s: float = 0.001) -> None:
        """Run in real time in a background thread (advance by measured elapsed time)."""
        self._start_thread("sim-firmware", period_s)

    def _run(self, period_s: float) -> None:
        last = time.monotonic()
        next_tick = last + period_s
        while not self._stop.is_set():
            msg = self.bus.recv(timeout=max(0.0, next_tick - time.monotonic()))
            with self._lock:
                if msg is not None and not msg.is_error_frame:
                    self._emit(self.core.handle(Frame(msg.arbitration_id, bytes(msg.data))))
                now = time.monotonic()
                if now >= next_tick:
                    self._emit(self.core.advance(now - last))
                    last = now
                    next_tick = max(next_tick + period_s, now)

    def __enter__(self) -> VirtualCanFirmware:
        return self


def realtime_can_firmware(*args: object, priority: int = 70, **kwargs: object) -> object:
    """A :class:`VirtualCanFirmware` for real-time runs in-process.

    Same arguments, plus the SCHED_FIFO ``priority`` of its thread (when permitted,
    :func:`sim_backend.bus_thread.raise_priority`). The thread is fed by the bus, off the control loop's
    critical path: it blocks on the virtual bus and, for each frame that arrives, first
    moves simulated time on to now (plant, watchdog, heartbeats) and then handles it,
    so a SYNC latches the encoders and applies the setpoints when it is received, as a
    drive does; with no frame for :data:`IDLE_WAKE_S` it wakes to keep time (the
    watchdog trips on time when the host falls silent). Run it on the loop's CPU just
    below the loop's SCHED_FIFO priority: it runs while the loop sleeps between cycles,
    never inside the host's cycle (the host's own work is what ``host_work_us``
    measures), and the loop preempts it on waking.
    """

    class _RtFirmware(VirtualCanFirmware):
        def _run(self, period_s: float) -> None:
            raise_priority(0, priority)
            bus, stop, core = self.bus, self._stop, self.core
            mono = time.monotonic
            last = mono()
            while not stop.is_set():
                msg = bus.recv(timeout=IDLE_WAKE_S)
                with self._lock:
                    now = mono()
                    if msg is not None:
                        core.host_bytes_at(now)
                    if now > last:
                        self._emit(core.advance(now - last))
                        last = now
                    while msg is not None:
                        if not (msg.is_error_frame or msg.is_extended_id or msg.is_remote_frame):
                            self._emit(core.handle(Frame(msg.arbitration_id, bytes(msg.data))))
                        msg = bus.recv(timeout=0.0)

    return _RtFirmware(*args, **kwargs)  # type: ignore[arg-type]
