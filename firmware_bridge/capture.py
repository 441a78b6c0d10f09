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

The writer runs in a thread of its own behind a bounded queue: the 1 kHz path only
appends (never blocks, never writes a file); a frame that finds the queue full is
counted in :attr:`CaptureBus.dropped` rather than waited for.
"""

from __future__ import annotations

import queue
import threading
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


class CaptureBus:
    """A bus that records every frame sent and received (duck-types the part CanLink uses).

    Args:
        bus: the bus underneath (shut down with this one).
        path: the capture file; its extension picks the format (:data:`CAPTURE_FORMATS`).
        channel: the channel name written with each frame of a ``.log`` capture.
        queue_frames: frames the writer may lag behind before frames are dropped.
    """

    def __init__(self, bus: BusLike, path: str | Path, channel: str | int | None = None,
                 queue_frames: int = 200_000) -> None:
        self.bus = bus
        self.path = check_capture_path(path)
        # BLF and ASC number their channels (python-can writes 1 when none is given); the
        # candump log keeps the interface's name
        self.channel = channel if self.path.suffix.lower() == ".log" else None
        #: frames the writer failed to write (and the last error), kept for run.json
        self.write_errors = 0
        self.last_error = ""
        #: frames recorded (sent + received) and frames lost to a full queue
        self.recorded = 0
        self.dropped = 0
        self._q: queue.Queue[can.Message | None] = queue.Queue(maxsize=queue_frames)
        self._writer: Any = can.Logger(str(self.path))
        self._thread = threading.Thread(target=self._drain, name="can-capture", daemon=True)
        self._thread.start()
        self._closed = False

    def _put(self, msg: can.Message) -> None:
        try:
            self._q.put_nowait(msg)
            self.recorded += 1
        except queue.Full:
            self.dropped += 1

    def _drain(self) -> None:
        while True:
            msg = self._q.get()
            if msg is None:
                return
            try:
                self._writer.on_message_received(msg)
            except Exception as exc:  # noqa: BLE001 - a writer error never stops the run
                self.write_errors += 1
                self.last_error = repr(exc)

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        self.bus.send(msg, timeout=timeout)
        # recorded once it went out; a fresh copy, so a caller reusing msg changes nothing
        self._put(can.Message(timestamp=time.time(), arbitration_id=msg.arbitration_id,
                              is_extended_id=msg.is_extended_id,
                              is_remote_frame=msg.is_remote_frame,
                              is_error_frame=msg.is_error_frame, dlc=msg.dlc,
                              data=bytes(msg.data), is_rx=False, channel=self.channel))

    def recv(self, timeout: float | None = None) -> can.Message | None:
        msg = self.bus.recv(timeout=timeout)
        if msg is not None:
            self._put(can.Message(timestamp=msg.timestamp or time.time(),
                                  arbitration_id=msg.arbitration_id,
                                  is_extended_id=msg.is_extended_id,
                                  is_remote_frame=msg.is_remote_frame,
                                  is_error_frame=msg.is_error_frame, dlc=msg.dlc,
                                  data=bytes(msg.data), is_rx=True, channel=self.channel))
        return msg

    def close_capture(self) -> None:
        """Write what is queued and close the file (idempotent)."""
        if self._closed:
            return
        self._closed = True
        self._q.put(None)
        self._thread.join()
        self._writer.stop()

    def shutdown(self) -> None:
        """Close the capture, then the bus underneath."""
        try:
            self.close_capture()
        finally:
            self.bus.shutdown()

    def __getattr__(self, name: str) -> Any:  # anything else of the bus (state, filters)
        return getattr(self.bus, name)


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
