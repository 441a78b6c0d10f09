"""Recording every CAN frame a link sends and receives, in python-can's own file formats,
and python-can's own configuration for the hardware path.

:class:`CaptureBus` wraps the bus a :class:`~firmware_bridge.links.CanLink` uses (like
:class:`~firmware_bridge.faults.FaultyBus`): each frame that went out (``send``
returned) and each one received is handed to a python-can writer chosen by the file's
extension — ``.blf`` (Vector binary), ``.asc`` (Vector ASCII) or ``.log`` (Linux
can-utils, ``candump -l``) — so the file opens in python-can's ``can.LogReader`` /
``python -m can.player``, in ``canplayer``/``log2asc`` for ``.log``, in CANalyzer for
``.blf``/``.asc``, and decodes with cantools and ``firmware_bridge/paradapt.dbc``
(``python -m cantools decode firmware_bridge/paradapt.dbc`` reads candump text;
:func:`decode_capture` shows the same in Python).

The writer runs in a process of its own fed through a pipe (:class:`CaptureBus` says
why): the 1 kHz path only writes 22 bytes per frame without blocking; a frame that
finds the pipe full is counted in :attr:`CaptureBus.dropped` rather than waited for.
"""

from __future__ import annotations

import os
import select
import struct
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import can

from firmware_bridge.links import BusLike

#: file extensions --can-log accepts, and the python-can writer each selects
CAPTURE_FORMATS = {".blf": "Vector BLF", ".asc": "Vector ASC", ".log": "can-utils candump -l"}


def check_capture_path(path: str | Path) -> Path:
    """``path`` if its extension is one of :data:`CAPTURE_FORMATS` and its directory exists.

    Raises:
        ValueError: naming the extension or directory and what is allowed.
    """
    p = Path(path)
    if p.suffix.lower() not in CAPTURE_FORMATS:
        raise ValueError(f"--can-log {str(p)!r}: extension {p.suffix or '(none)'!r} unknown; "
                         f"allowed: {', '.join(CAPTURE_FORMATS)}")
    if not p.parent.is_dir():
        raise ValueError(f"--can-log {str(p)!r}: directory {str(p.parent)!r} does not exist")
    return p


#: one frame on the pipe to the writer process: timestamp (s), id, flags, dlc, 8 data bytes
_FRAME = struct.Struct("<dIBB8s")
_RX, _EXT, _RTR, _ERR = 1, 2, 4, 8


class CaptureBus:
    """A bus that records every frame sent and received (duck-types the part CanLink uses).

    The file is written by a process of its own (``python -m firmware_bridge.capture``),
    not a thread: a thread would share the GIL with the 1 kHz loop that calls ``send``
    and ``recv`` (6 000 frames/s for three drives), and the loop would wait for it. Here
    each frame costs the caller one ``struct.pack`` and one non-blocking ``os.write`` of
    22 bytes (atomic); a full pipe (1 MiB, ~47 000 frames) drops the frame and counts
    it, never blocks. When the run's process dies, even by SIGKILL, the writer reads the
    end of its input and closes the file properly.

    Args:
        bus: the bus underneath (shut down with this one).
        path: the capture file; its extension picks the format (:data:`CAPTURE_FORMATS`).
        channel: the channel name written with each frame of a ``.log`` capture.

    Raises:
        ValueError: a bad path (:func:`check_capture_path`), or a writer that did not start.
    """

    def __init__(self, bus: BusLike, path: str | Path, channel: str | int | None = None,
                 startup_timeout_s: float = 60.0) -> None:
        self.bus = bus
        self.path = check_capture_path(path)
        # BLF and ASC number their channels (python-can writes 1 when none is given); the
        # candump log keeps the interface's name
        self.channel = channel if self.path.suffix.lower() == ".log" else None
        #: frames handed to the writer (sent + received) and frames lost to a full pipe
        self.recorded = 0
        self.dropped = 0
        #: frames the writer failed to write (and its last error), known after close
        self.write_errors = 0
        self.last_error = ""
        env = dict(os.environ)
        root = str(Path(__file__).resolve().parents[1])
        env["PYTHONPATH"] = root + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH")
                                    else "")
        args = [sys.executable, "-m", "firmware_bridge.capture", str(self.path)]
        if self.channel is not None:
            args.append(str(self.channel))
        self._proc = subprocess.Popen(args, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                      stderr=subprocess.PIPE, env=env, close_fds=True)
        assert self._proc.stdin is not None and self._proc.stdout is not None
        _off_a_pinned_cpu(self._proc.pid)
        ready, _, _ = select.select([self._proc.stdout], [], [], startup_timeout_s)
        line = self._proc.stdout.readline().decode(errors="replace").strip() if ready else ""
        if line != "ready":
            self._proc.kill()
            self._proc.wait()
            err = self._proc.stderr.read().decode(errors="replace")[-400:] \
                if self._proc.stderr else ""
            raise ValueError(f"--can-log {self.path}: the capture writer did not start: "
                             f"{line or err}")
        self._fd = self._proc.stdin.fileno()
        try:  # Linux: a 1 MiB pipe rides out a pause of the writer
            import fcntl

            fcntl.fcntl(self._fd, getattr(fcntl, "F_SETPIPE_SZ", 1031), 1 << 20)
        except (ImportError, OSError):
            pass
        os.set_blocking(self._fd, False)
        self._closed = False

    def _put(self, t: float, msg: can.Message, rx: bool) -> None:
        if self._closed:
            return
        flags = ((_RX if rx else 0) | (_EXT if msg.is_extended_id else 0)
                 | (_RTR if msg.is_remote_frame else 0) | (_ERR if msg.is_error_frame else 0))
        try:
            os.write(self._fd, _FRAME.pack(t, msg.arbitration_id, flags, msg.dlc,
                                           bytes(msg.data)))
            self.recorded += 1
        except BlockingIOError:
            self.dropped += 1
        except OSError:  # the writer died: count what is lost
            self.dropped += 1

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        self.bus.send(msg, timeout=timeout)
        self._put(time.time(), msg, False)  # recorded once it went out

    def recv(self, timeout: float | None = None) -> can.Message | None:
        msg = self.bus.recv(timeout=timeout)
        if msg is not None:
            self._put(msg.timestamp or time.time(), msg, True)
        return msg

    def close_capture(self, timeout_s: float = 60.0) -> None:
        """Let the writer write what is queued and close the file (idempotent)."""
        if self._closed:
            return
        self._closed = True
        try:
            self._proc.stdin.close()  # type: ignore[union-attr]
        except OSError:
            pass
        self._proc.stdin = None  # communicate() must not flush it
        try:
            out, err = self._proc.communicate(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            self._proc.kill()
            out, err = self._proc.communicate()
            self.last_error = "the capture writer did not end: killed"
        for line in out.decode(errors="replace").splitlines():
            if line.startswith("done "):
                _, written, errors = line.split()[:3]
                self.write_errors = int(errors)
                if int(written) + int(errors) != self.recorded:
                    self.last_error = f"writer saw {written} + {errors} of {self.recorded}"
        if self._proc.returncode:
            self.last_error = err.decode(errors="replace")[-400:]

    def shutdown(self) -> None:
        """Close the capture, then the bus underneath."""
        try:
            self.close_capture()
        finally:
            self.bus.shutdown()

    def __getattr__(self, name: str) -> Any:  # anything else of the bus (state, filters)
        return getattr(self.bus, name)


def _off_a_pinned_cpu(pid: int) -> None:
    """When the caller is pinned to one CPU (a real-time loop's, with its simulated
    firmware thread), move the child ``pid`` to the other CPUs, so that the writer never
    competes with them (Linux; elsewhere nothing changes)."""
    try:
        mine = os.sched_getaffinity(0)
        if len(mine) != 1:
            return
        others = set(range(os.cpu_count() or 1)) - mine
        if others:
            os.sched_setaffinity(pid, others)
    except (AttributeError, OSError):
        pass


def _writer_main(argv: list[str]) -> int:
    """The writer process: frames on stdin into python-can's writer for the path."""
    path = argv[0]
    channel = argv[1] if len(argv) > 1 else None
    writer: Any = can.Logger(path)
    sys.stdout.write("ready\n")
    sys.stdout.flush()
    inp = sys.stdin.buffer
    written = errors = 0
    while True:
        rec = inp.read(_FRAME.size)
        if len(rec) < _FRAME.size:
            break  # the end of the run, or of its process
        t, arb, flags, dlc, data = _FRAME.unpack(rec)
        try:
            writer.on_message_received(can.Message(
                timestamp=t, arbitration_id=arb, is_extended_id=bool(flags & _EXT),
                is_remote_frame=bool(flags & _RTR), is_error_frame=bool(flags & _ERR),
                dlc=dlc, data=data[:dlc], is_rx=bool(flags & _RX), channel=channel))
            written += 1
        except Exception:  # noqa: BLE001 - counted; the rest of the capture goes on
            errors += 1
    writer.stop()
    try:
        sys.stdout.write(f"done {written} {errors}\n")
        sys.stdout.flush()
    except (BrokenPipeError, OSError):
        pass
    return 0


def python_can_config(context: str | None = None) -> dict[str, Any]:
    """python-can's own configuration, as its users set it: ``CAN_INTERFACE``,
    ``CAN_CHANNEL``, ``CAN_BITRATE`` (and ``CAN_CONFIG``), ``~/.canrc`` / ``~/can.conf`` /
    ``/etc/can.conf`` (``[default]`` section), through :func:`can.util.load_config`.

    Returns only the keys set there: ``interface``, ``channel``, ``bitrate`` (empty
    when no interface is configured anywhere).

    Raises:
        ValueError: python-can refuses the configuration (an unknown interface name).
    """
    raw = {**can.util.load_file_config(section=context or "default"),
           **can.util.load_environment_config(context), **can.rc}
    if not (raw.get("interface") or raw.get("bustype")):
        return {}
    try:
        cfg = can.util.load_config(context=context)
    except (can.CanInterfaceNotImplementedError, ValueError) as exc:
        raise ValueError(f"python-can configuration (~/.canrc, CAN_INTERFACE): {exc}") from None
    out: dict[str, Any] = {}
    for key in ("interface", "channel", "bitrate"):
        if cfg.get(key) not in (None, ""):
            out[key] = cfg[key]
    return out


def decode_capture(path: str | Path, dbc: str | Path | None = None
                   ) -> Iterator[tuple[can.Message, str, dict[str, Any]]]:
    """Each frame of a capture file with its DBC message name and decoded signals
    (cantools; ``dbc`` defaults to the shipped ``firmware_bridge/paradapt.dbc``).
    Frames the DBC does not define (error frames) come with name "" and no signals."""
    import cantools

    db: Any = cantools.database.load_file(str(dbc or Path(__file__).with_name("paradapt.dbc")))
    with can.LogReader(str(path)) as reader:
        for msg in reader:
            if msg.is_error_frame:
                yield msg, "", {}
                continue
            try:
                m = db.get_message_by_frame_id(msg.arbitration_id)
            except KeyError:
                yield msg, "", {}
                continue
            signals: Any = m.decode(bytes(msg.data), decode_choices=False)
            yield msg, m.name, dict(signals)


if __name__ == "__main__":
    sys.exit(_writer_main(sys.argv[1:]))
