"""The simulated drive firmware as a separate process behind a pseudo-terminal (serial).

``python -m sim_backend.firmware.process [--drives 3] [--inject KIND@SECONDS ...]`` opens a
pty pair, prints ``PTY /dev/pts/N`` on its first stdout line and then serves the
protocol's serial framing (COBS + CRC-16) on the master side in real time (with
``--socket-fd N`` it serves an inherited socketpair end instead, prints ``PTY socket fd
N`` and exits when the host closes its end: what ``--port sim`` uses, see
:mod:`sim_backend.socket_port`), with a
:class:`sim_backend.firmware.core.FirmwareCore` driving a plant. Open the printed path with
``firmware_bridge.links.SerialLink.open(path)``. Killing the process closes the
master: the link's next read fails and it reports the firmware lost. On SIGTERM or
SIGINT it prints ``STATS {json}`` and exits 0.

Fault kinds for ``--inject`` (time in s since the first valid frame from the host,
so that a fault cannot fire before anyone listens): ``drive-fault`` (drive 1),
``encoder-jump`` (drive 1, +100 000 counts), ``stop-responding``, ``drop-feedback``
(one tick's feedback), ``corrupt-frame`` (bad CRC in the next feedback frame),
``garbage-bytes`` (64 random bytes). ``bus-off`` does not exist on a serial line and
is refused (exit 2). ``--truth-shm NAME`` publishes the plant's true state for the
parent (a simulated camera, the log) in shared memory (:mod:`sim_backend.firmware.truth`).
:func:`spawn` starts the process from Python and waits for the
path with a deadline.
"""

from __future__ import annotations

import argparse
import ctypes
import dataclasses
import gc
import importlib
import json
import os
import random
import select
import signal
import subprocess
import sys
import time
import tty
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from types import FrameType

import numpy as np

from firmware_bridge import framing
from firmware_bridge.codec import ID_FEEDBACK_BASE, MAX_NODES, DriveScaling, EncoderScaling, Frame
from firmware_bridge.faults import corrupt_crc
from sim_backend.firmware.core import FirmwareConfig, FirmwareCore, PlantPort
from sim_backend.firmware.spring_plant import SpringCablePlant
from sim_backend.firmware.truth import TruthWriter

FAULT_KINDS = (
    "drive-fault",
    "encoder-jump",
    "stop-responding",
    "drop-feedback",
    "corrupt-frame",
    "garbage-bytes",
)


def parse_inject(text: str) -> tuple[str, float]:
    """``KIND@SECONDS`` → (kind, seconds).

    Raises:
        ValueError: unknown kind (or one that does not apply to serial), bad time.
    """
    kind, sep, at = text.partition("@")
    if kind == "bus-off":
        raise ValueError("fault 'bus-off' does not apply to the serial transport (CAN only)")
    if kind not in FAULT_KINDS:
        raise ValueError(f"fault kind {kind!r} not one of {', '.join(FAULT_KINDS)}")
    try:
        seconds = float(at) if sep else 0.0
    except ValueError:
        raise ValueError(f"fault time {at!r} in {text!r} is not a number of seconds") from None
    if not seconds >= 0:
        raise ValueError(f"fault time {seconds!r} s must be >= 0")
    return kind, seconds


def truth_vector(plant: PlantPort) -> np.ndarray:
    """The plant's true state, flattened: ``plant.truth()`` (e.g. (x, xdot)) when it has
    one, else its actuator positions."""
    truth = getattr(plant, "truth", None)
    if callable(truth):
        parts = truth()
        if isinstance(parts, tuple | list):
            return np.concatenate([np.ravel(np.asarray(p, dtype=float)) for p in parts])
        return np.ravel(np.asarray(parts, dtype=float))
    return np.asarray(plant.actuator_positions(), dtype=float).ravel()


def _load_plant(spec: str, n_drives: int) -> PlantPort:
    module, _, attr = spec.partition(":")
    factory: Callable[[int], PlantPort] = getattr(importlib.import_module(module), attr)
    return factory(n_drives)


class PtyFirmware:
    """The serve loop (one object so tests could drive it in-process too)."""

    def __init__(
        self,
        core: FirmwareCore,
        master_fd: int,
        period_s: float = 0.001,
        injections: Sequence[tuple[str, float]] = (),
        idle_periods: float = 2.0,
    ) -> None:
        self.core = core
        self.idle_periods = idle_periods
        #: how many silences between two reads of host bytes while a drive is enabled
        #: exceeded 3 periods (what the host's 3-cycle encoder staleness limit can see;
        #: the longest is the core's ``rx_gap_max_ms``): the transport's own stalls
        self.rx_gaps_over_3_periods = 0
        self.fd = master_fd
        self.period_s = period_s
        self.pending = sorted(injections, key=lambda x: x[1])
        self.decoder = framing.StreamDecoder()
        self.running = True
        self.drop_feedback = 0
        self.corrupt_feedback = 0
        self.tx_overflow = 0
        self.rng = random.Random(0)
        self.truth: TruthWriter | None = None
        #: a socket's end of file is the host gone (a pty master reads EIO instead)
        self.stop_on_eof = False
        os.set_blocking(master_fd, False)

    def _apply(self, kind: str) -> bytes:
        if kind == "drive-fault":
            self.core.inject_drive_fault(0)
        elif kind == "encoder-jump":
            self.core.inject_encoder_jump(0, 100_000)
        elif kind == "stop-responding":
            self.core.stop_responding()
        elif kind == "drop-feedback":
            self.drop_feedback += len(self.core.drives)
        elif kind == "corrupt-frame":
            self.corrupt_feedback += 1
        elif kind == "garbage-bytes":
            return bytes(self.rng.randrange(256) for _ in range(64))
        return b""

    def _encode(self, frames: list[Frame]) -> bytes:
        out = bytearray()
        for f in frames:
            is_fb = ID_FEEDBACK_BASE < f.arbitration_id <= ID_FEEDBACK_BASE + MAX_NODES
            if is_fb and self.drop_feedback:
                self.drop_feedback -= 1
                continue
            data = framing.encode_frame(f)
            if is_fb and self.corrupt_feedback:
                self.corrupt_feedback -= 1
                data = corrupt_crc(data[:-1]) + framing.DELIMITER
            out += data
        return bytes(out)

    def _write(self, data: bytes) -> None:
        if not data:
            return
        try:
            os.write(self.fd, data)
        except BlockingIOError:
            self.tx_overflow += 1  # nobody reads: the bytes are lost, as on a UART
        except OSError:
            self.tx_overflow += 1

    def serve(self) -> None:
        """Serve until :attr:`running` is cleared.

        Event-driven: the process wakes when the host's bytes arrive, first moves
        simulated time on to now (plant, watchdog, heartbeats, the published truth) and
        then handles the frames, so a SYNC latches the encoders at the moment it
        arrives. Only when the host is silent for ``idle_periods`` periods does it wake
        on its own to keep time (the watchdog then trips on time). One wake-up per
        host tick instead of two matters on a VM, where each wake-up of an idle CPU
        can take milliseconds.
        """
        last = time.monotonic()
        idle_s = self.idle_periods * self.period_s
        link_up_s: float | None = None  # injection times count from the host's first frame
        while self.running:
            timeout = max(0.0, last + idle_s - time.monotonic())
            try:
                ready, _, _ = select.select([self.fd], [], [], timeout)
            except InterruptedError:
                continue
            data = b""
            if ready:
                try:
                    data = os.read(self.fd, 4096)
                    if not data and self.stop_on_eof:
                        break  # the host closed its end of the socket
                except (BlockingIOError, InterruptedError):
                    data = b""
                except OSError:  # no slave open (EIO): nothing to read
                    data = b""
            now = time.monotonic()
            if data and self.core.host_bytes_at(now) > 3.0 * self.period_s:
                self.rx_gaps_over_3_periods += 1
            frames = self.decoder.feed(data) if data else []
            out: list[Frame] = []
            extra = b""
            if frames and link_up_s is None:
                link_up_s = now
            if frames or now - last >= idle_s:
                while link_up_s is not None and self.pending and (self.pending[0][1] <= now - link_up_s):
                    extra += self._apply(self.pending.pop(0)[0])
                if now > last:
                    out += self.core.advance(now - last)
                    last = now
                if self.truth is not None:
                    self.truth.publish(self.core.time_s, truth_vector(self.core.plant))
            for frame in frames:
                out += self.core.handle(frame)
            self._write(extra + self._encode(out))

    def stats(self) -> dict[str, object]:
        d = dataclasses.asdict(self.core.stats)
        d.update(
            crc_errors=self.decoder.stats.crc_errors,
            framing_errors=self.decoder.stats.framing_errors,
            tx_overflow=self.tx_overflow,
            rx_gaps_over_3_periods=self.rx_gaps_over_3_periods,
            states=[s.state.name for s in self.core.drives],
        )
        return d


def _stop_with_parent() -> None:
    """Ask Linux for SIGTERM when the parent dies (``PR_SET_PDEATHSIG``), so a host
    killed outright (SIGKILL) does not leave a simulated firmware running at real-time
    priority; a no-op where prctl is unavailable."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        pr_set_pdeathsig = 1
        libc.prctl(pr_set_pdeathsig, int(signal.SIGTERM), 0, 0, 0)
    except (OSError, AttributeError):
        return
    if os.getppid() == 1:  # the parent died before the request took effect
        os.kill(os.getpid(), signal.SIGTERM)


def main(argv: list[str] | None = None) -> int:
    """Serve the firmware on a new pty until SIGTERM/SIGINT; 2 on bad arguments."""
    parser = argparse.ArgumentParser(prog="python -m sim_backend.firmware.process")
    parser.add_argument("--drives", type=int, default=3)
    parser.add_argument("--period-s", type=float, default=0.001, help="firmware tick, s")
    parser.add_argument("--watchdog-ms", type=int, default=20)
    parser.add_argument("--current-limit-ma", type=int, default=8000)
    parser.add_argument("--torque-constant", type=float, default=0.3, metavar="NM_PER_A",
                        help="torque constant at the drum shaft (tension <-> current)")
    parser.add_argument("--drum-radius", type=float, default=0.03, metavar="M")
    parser.add_argument("--brakes", action="store_true",
                        help="every drive has a holding brake (the plant models it)")
    parser.add_argument("--inject", action="append", default=[], metavar="KIND@SECONDS")
    parser.add_argument("--plant", default="", help="MODULE:FACTORY, called with n_drives")
    parser.add_argument(
        "--socket-fd",
        type=int,
        default=-1,
        metavar="FD",
        help="serve on this inherited stream socket (one end of a socketpair) instead of a pty",
    )
    parser.add_argument(
        "--truth-shm",
        default="",
        metavar="NAME",
        help="publish the plant's true state in shared memory NAME (see sim_backend.firmware.truth)",
    )
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:
        return int(exc.code or 0)
    try:
        injections = [parse_inject(s) for s in args.inject]
        if not 1e-4 <= args.period_s <= 0.1:
            raise ValueError(f"--period-s {args.period_s} outside [0.0001, 0.1]")
        config = FirmwareConfig(
            n_drives=args.drives,
            watchdog_timeout_s=args.watchdog_ms / 1000.0,
            current_limit_ma=args.current_limit_ma,
            scaling=DriveScaling(args.drum_radius, args.torque_constant),
            encoder=EncoderScaling(drum_radius_m=args.drum_radius),
            brakes=args.brakes,
        )
        if args.plant:
            plant = _load_plant(args.plant, args.drives)
        else:
            plant = SpringCablePlant([1.0 + 0.1 * i for i in range(args.drives)])
        core = FirmwareCore(plant, config)
    except (ValueError, ImportError, AttributeError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if args.socket_fd >= 0:
        # a socketpair: the kernel hands the bytes to the reader directly, with no work
        # queue in between (a pty's bytes pass through an unbound kernel worker)
        master = slave = args.socket_fd
        where = f"socket fd {args.socket_fd}"
    else:
        master, slave = os.openpty()
        tty.setraw(slave)
        where = os.ttyname(slave)
    server = PtyFirmware(core, master, args.period_s, injections)
    server.stop_on_eof = args.socket_fd >= 0
    if args.truth_shm:
        try:
            server.truth = TruthWriter(args.truth_shm, truth_vector(plant).size)
        except (OSError, ValueError) as exc:
            print(f"error: --truth-shm {args.truth_shm!r}: {exc}", file=sys.stderr)
            return 2

    def stop(signum: int, frame: FrameType | None) -> None:
        server.running = False

    signal.signal(signal.SIGTERM, stop)
    signal.signal(signal.SIGINT, stop)
    _stop_with_parent()
    print(f"PTY {where}", flush=True)
    # like the host's loop (hal.rt): no cyclic garbage collection while serving. A full
    # collection over this process's start-up objects (numpy and the robot model
    # loaded) takes milliseconds, and at SCHED_FIFO on the loop's CPU it would stall
    # the loop too; the serve loop itself makes no reference cycles.
    gc.collect()
    gc.freeze()
    gc.disable()
    try:
        server.serve()
    finally:
        gc.enable()
        try:
            print("STATS " + json.dumps(server.stats()), flush=True)
        except (BrokenPipeError, OSError):  # the parent is gone: nobody reads them
            pass
        os.close(master)
        if slave != master:
            os.close(slave)
        if server.truth is not None:
            server.truth.close()
    return 0


@dataclass
class FirmwareProcess:
    """A running firmware process and the pty path to open."""

    proc: subprocess.Popen[str]
    path: str

    def kill(self) -> None:
        """SIGKILL (the firmware vanishes without a word) and reap it."""
        self.proc.kill()
        self.proc.wait(timeout=10)

    def stop(self, timeout_s: float = 10.0) -> dict[str, object]:
        """SIGTERM, wait, and return the STATS the process printed ({} if none)."""
        if self.proc.poll() is None:
            self.proc.terminate()
        out, _ = self.proc.communicate(timeout=timeout_s)
        for line in (out or "").splitlines():
            if line.startswith("STATS "):
                result: dict[str, object] = json.loads(line[6:])
                return result
        return {}

    def __enter__(self) -> FirmwareProcess:
        return self

    def __exit__(self, *exc: object) -> None:
        if self.proc.poll() is None:
            self.kill()
        if self.proc.stdout:
            self.proc.stdout.close()


def spawn(args: Sequence[str] = (), *, timeout_s: float = 20.0,
          pass_fds: Sequence[int] = ()) -> FirmwareProcess:
    """Start ``python -m sim_backend.firmware.process ARGS`` and wait (deadline) for its pty
    (or, with ``--socket-fd`` and that fd in ``pass_fds``, for it to serve the socket).

    Raises:
        RuntimeError: the process exited or printed no path before the deadline.
    """
    proc = subprocess.Popen(
        [sys.executable, "-m", "sim_backend.firmware.process", *args],
        stdout=subprocess.PIPE,
        text=True,
        pass_fds=tuple(pass_fds),
    )
    assert proc.stdout is not None
    deadline = time.monotonic() + timeout_s
    while True:
        remaining = deadline - time.monotonic()
        if remaining <= 0 or proc.poll() is not None:
            proc.kill()
            proc.wait()
            raise RuntimeError(f"firmware process gave no pty path (exit {proc.returncode})")
        ready, _, _ = select.select([proc.stdout], [], [], remaining)
        if ready:
            line = proc.stdout.readline()
            if line.startswith("PTY "):
                return FirmwareProcess(proc, line[4:].strip())
            if not line:
                continue


if __name__ == "__main__":
    sys.exit(main())
