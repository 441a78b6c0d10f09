"""The loop's side of the telemetry: the recorded rows into the writer process.

:class:`Telemetry` is the loop's observer hook; :func:`make_telemetry` builds it for a
run (:func:`layout_for` its layout). What goes to ``run.mcap`` and to the live view, and
why a separate process: :mod:`paradapt.telemetry`.
"""

from __future__ import annotations

import collections
import json
import os
import select
import struct
import subprocess
import sys
import threading
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from paradapt.telemetry.channels import Layout
from paradapt.telemetry.sinks import parse_live


class Telemetry:
    """The loop's side of the telemetry: rows to a writer *process* through a pipe.

    The writer runs in a process of its own (``python -m paradapt.telemetry.writer``), not a
    thread: a Python thread shares the GIL with the loop, and the loop's sleep-then-spin
    wait hands the GIL to any runnable thread for at least ``sys.getswitchinterval()``
    (0.1 ms in simulation, 5 ms by default) — measured here, a writer thread raised the
    real-time loop's late p99 from ~10 µs to 0.3–0.6 ms. The loop's side is one
    ``struct.pack`` per recorded row and one non-blocking ``os.write`` per batch of them
    (at most ``PIPE_BUF`` bytes, so atomic: ~16 rows of 250 bytes, 160 ms of a 1 kHz run
    at decimation 10; a live row is sent at once with the batch before it). Batching
    because each write wakes the writer process: on a loaded 2-core machine a write per
    recorded row cost the loop ~14 µs a cycle, one per batch ~1 µs. A full pipe drops the
    batch (its rows counted), never blocks; a SIGKILL loses the batch not yet sent.
    The writer process reads the rows, encodes the messages, writes ``run.mcap`` and
    serves the live view; when the run's process dies (even by SIGKILL) it reads the end
    of its input, finishes the MCAP file and exits.

    Args:
        layout: how rows become messages (sent to the writer once).
        mcap_path: the MCAP file (or None); mcap_decimation: every n-th row goes to it,
            and the last row (so the file ends where the log does).
        live: ``[HOST:]PORT`` of the live view (or None); live_rate_hz: rows sent to it
            per second of run time (the first row at or after each 1/rate step).
        images: register the camera channels.
        startup_timeout_s: how long the writer may take to start (imports, binding).
        wait_ready: wait for the writer to have opened its file before returning (always
            with ``live``); False (lockstep runs): it starts while the run does, and a
            file it could not open is an error in :meth:`finish`'s figures; the writer
            then also runs under SCHED_BATCH (below the run's process).
        avoid_cpu: keep the writer process off this CPU (the real-time loop's, which it
            shares with the simulated firmware thread), when another one is allowed.

    Raises:
        ValueError: the writer could not start or bind the live port (its message).
    """

    def __init__(self, layout: Layout, mcap_path: Path | None = None,
                 mcap_decimation: int = 10, live: str | None = None,
                 live_rate_hz: float = 50.0, images: bool = False,
                 startup_timeout_s: float = 60.0, avoid_cpu: int | None = None,
                 wait_ready: bool = True) -> None:
        if mcap_decimation < 1:
            raise ValueError(f"mcap decimation {mcap_decimation} must be >= 1")
        if not 0.1 <= live_rate_hz <= 1000.0:
            raise ValueError(f"live rate {live_rate_hz:g} Hz outside [0.1, 1000] Hz")
        host_port = parse_live(live) if live is not None else None
        self.layout = layout
        self.mcap_path = mcap_path
        self.mcap_decimation = mcap_decimation
        self.live_period_s = 1.0 / live_rate_hz
        self.has_live = host_port is not None
        self._row = struct.Struct(f"<cB{len(layout.columns)}d")
        header: dict[str, Any] = {"layout": layout.to_dict(), "mcap": str(mcap_path) if mcap_path else None,
                  "live": list(host_port) if host_port else None, "images": images,
                  "row_format": self._row.format}
        env = dict(os.environ)
        root = str(Path(__file__).resolve().parents[2])  # the directory holding paradapt/
        env["PYTHONPATH"] = root + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH")
                                    else "")
        img_r = -1
        self._img_w = -1
        if images:  # a pipe of its own: image records exceed PIPE_BUF (not atomic)
            img_r, self._img_w = os.pipe()
            header["image_fd"] = img_r
        self._proc = subprocess.Popen([sys.executable, "-m", "paradapt.telemetry.writer"],
                                      stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                      stderr=subprocess.PIPE, env=env, close_fds=True,
                                      pass_fds=(img_r,) if images else ())
        if images:
            os.close(img_r)
        assert self._proc.stdin is not None and self._proc.stdout is not None
        if not wait_ready:
            try:
                # lockstep runs: SCHED_BATCH, so that woken by a write the writer does not
                # preempt the run's process (on a busy machine each write otherwise handed
                # it the CPU for the ~1-2 ms the writer took to encode the batch). Not in
                # real time: the loop (SCHED_FIFO) is never preempted by it, and there the
                # writer must keep flushing the file every 0.25 s for a killed run.
                os.sched_setscheduler(self._proc.pid, os.SCHED_BATCH, os.sched_param(0))
            except (AttributeError, OSError):
                pass
        if avoid_cpu is not None:
            try:
                allowed = os.sched_getaffinity(self._proc.pid) - {avoid_cpu}
                if allowed:
                    os.sched_setaffinity(self._proc.pid, allowed)
            except (AttributeError, OSError):
                pass
        self._fd = self._proc.stdin.fileno()
        try:  # Linux: a 1 MiB pipe (~4 000 rows) rides out a writer's pause
            import fcntl

            fcntl.fcntl(self._fd, getattr(fcntl, "F_SETPIPE_SZ", 1031), 1 << 20)
        except (ImportError, OSError):
            pass
        os.write(self._fd, json.dumps(header).encode() + b"\n")
        self._ready_seen = False
        if not wait_ready and host_port is None:
            # the writer starts (~0.1 s) while the run does: rows wait in the pipe; a
            # writer that could not open the file says so at finish()
            ready = "ready 0"
        else:
            ready = self._line(startup_timeout_s)
            self._ready_seen = True
        if not ready.startswith("ready"):
            err = self._stderr_tail()
            self._proc.kill()
            self._proc.wait()
            raise ValueError(ready.partition(" ")[2] if ready.startswith("error") else
                             f"the telemetry writer did not start: {err or ready!r}")
        self.live_port = int(ready.split()[1]) if self.has_live else None
        self.live_host = host_port[0] if host_port else None
        os.set_blocking(self._fd, False)
        self.rows_sent = 0
        self.dropped_rows = 0
        self._k = 0
        #: the next row index recorded to the MCAP file (-1: none, no file)
        self._next_mcap_k = 0 if mcap_path is not None else -1
        self._next_live = 0.0
        self._t0_ns: int | None = None
        self._last: tuple | None = None
        self._last_stopping = False
        self._last_to_mcap = False
        # records waiting for one write: up to PIPE_BUF bytes (atomic on a pipe), so one
        # write (and one wake-up of the writer) per batch_rows recorded rows, not per row
        self._pending: list[bytes] = []
        self._pending_rows = 0
        self.batch_rows = max(1, (select.PIPE_BUF - 9) // self._row.size)
        self._dead = False
        self._subscribed = False
        self.images_sent = 0
        self.dropped_images = 0
        self._img_q: collections.deque[bytes] = collections.deque()
        self._img_evt = threading.Event()
        self._img_stop = False
        self._img_thread: threading.Thread | None = None
        if images:
            self._img_thread = threading.Thread(target=self._send_images, name="telemetry-images",
                                                daemon=True)
            self._img_thread.start()

    # the loop's side -------------------------------------------------------------
    def observe(self, row: tuple, stopping: bool = False) -> None:
        """The loop's observer hook: queue ``row`` if it is recorded or due live. Queued
        rows go out in one non-blocking write once ``batch_rows`` of them are waiting
        (or at once with a live row); a full pipe drops the batch and counts its rows."""
        k = self._k
        self._k = k + 1
        self._last = row
        self._last_stopping = stopping
        if k != self._next_mcap_k and not self.has_live:  # the common case: nothing to do
            self._last_to_mcap = False
            return
        t = row[0]
        to_mcap = k == self._next_mcap_k
        if to_mcap:
            self._next_mcap_k = k + self.mcap_decimation
        to_live = self.has_live and t + 1e-9 >= self._next_live
        self._last_to_mcap = to_mcap
        if not (to_mcap or to_live) or self._dead:
            return
        if to_live:
            self._next_live = t + self.live_period_s if not self._next_live else max(
                self._next_live + self.live_period_s, t)
        if self._t0_ns is None:
            self._t0_ns = time.time_ns() - int(round(t * 1e9))
            self._queue(b"T" + struct.pack("<q", self._t0_ns), 0)
        self._queue(self._row.pack(b"R", (1 if stopping else 0) | (2 if to_mcap else 0)
                                   | (4 if to_live else 0), *row), 1)
        if to_live or self._pending_rows >= self.batch_rows:
            self._flush()

    @property
    def rows_seen(self) -> int:
        """Rows the loop handed over."""
        return self._k

    def _queue(self, record: bytes, rows: int) -> None:
        self._pending.append(record)
        self._pending_rows += rows

    def _flush(self) -> None:
        """Send the queued records in one write (≤ PIPE_BUF bytes: atomic, all or none)."""
        if not self._pending:
            return
        data = b"".join(self._pending)
        rows = self._pending_rows
        self._pending.clear()
        self._pending_rows = 0
        self._send(data, rows)

    def image(self, t_s: float, left: Any, right: Any,
              points: Sequence[tuple[str, float, float]] = ()) -> None:
        """A stereo pair (grey or BGR uint8) captured at run time ``t_s``, with the marker
        detections (side, u, v) px: JPEG-encoded here (OpenCV releases the GIL) and
        queued for a thread that writes it to the image pipe; more than 4 pairs waiting
        drop the new one (counted)."""
        if self._img_w < 0 or self._dead:
            return
        if len(self._img_q) >= 4:
            self.dropped_images += 1
            return
        import cv2

        if self._t0_ns is None:  # the first frame may come before the first row
            self._t0_ns = time.time_ns() - int(round(t_s * 1e9))
            self._send(b"T" + struct.pack("<q", self._t0_ns), 0)  # nothing is queued yet
        jpgs = []
        for img in (left, right):
            ok, jpg = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, 80])
            jpgs.append(jpg.tobytes() if ok else b"")
        meta = json.dumps({"ns": self._t0_ns + int(round(t_s * 1e9)),
                           "points": [list(p) for p in points]}).encode()
        rec = b"".join([b"I", struct.pack("<III", len(meta), len(jpgs[0]), len(jpgs[1])), meta,
                        *jpgs])
        self._img_q.append(rec)
        self._img_evt.set()

    def _send_images(self) -> None:
        while True:
            self._img_evt.wait()
            self._img_evt.clear()
            while self._img_q:
                rec = self._img_q.popleft()
                try:
                    view = memoryview(rec)
                    while view:
                        view = view[os.write(self._img_w, view):]
                    self.images_sent += 1
                except OSError:
                    self.dropped_images += 1
            if self._img_stop:
                return

    def _send(self, data: bytes, rows: int) -> None:
        if self._dead:
            self.dropped_rows += rows
            return
        try:
            os.write(self._fd, data)
            self.rows_sent += rows
        except BlockingIOError:
            self.dropped_rows += rows
        except OSError:  # the writer died: stop sending, keep counting
            self.dropped_rows += rows
            self._dead = True

    # set-up and end --------------------------------------------------------------
    def _line(self, timeout_s: float) -> str:
        out = self._proc.stdout
        assert out is not None
        ready, _, _ = select.select([out], [], [], timeout_s)
        if not ready:
            return ""
        return out.readline().decode(errors="replace").strip()

    def _stderr_tail(self) -> str:
        err = self._proc.stderr
        if err is None or self._proc.poll() is None:
            return ""
        return err.read().decode(errors="replace").strip()[-500:]

    def wait_subscribed(self, timeout_s: float) -> bool:
        """Wait (before the run starts) until a live viewer subscribes to a channel."""
        if not self.has_live or self._subscribed:
            return self._subscribed
        deadline = time.monotonic() + timeout_s
        while (left := deadline - time.monotonic()) > 0:
            line = self._line(left)
            if line == "subscribed":
                self._subscribed = True
                return True
            if not line and self._proc.poll() is not None:
                return False
        return False

    def finish(self, faults: Sequence[str] = (), timeout_s: float = 120.0) -> dict[str, Any]:
        """Send the last row (always recorded), the faults and the end; wait for the
        writer to finish the file; returns the figures for ``run.json``."""
        out: dict[str, Any] = {"rows_seen": self.rows_seen, "rows_sent": self.rows_sent,
                               "dropped_rows": self.dropped_rows,
                               "mcap_decimation": self.mcap_decimation}
        try:
            os.set_blocking(self._fd, True)
            self._flush()
            out["rows_sent"], out["dropped_rows"] = self.rows_sent, self.dropped_rows
            if self._last is not None and self.mcap_path is not None and not self._last_to_mcap:
                row, stopping = self._last, self._last_stopping
                if self._t0_ns is None:
                    self._t0_ns = time.time_ns() - int(round(row[0] * 1e9))
                    os.write(self._fd, b"T" + struct.pack("<q", self._t0_ns))
                os.write(self._fd, self._row.pack(b"R", (1 if stopping else 0) | 2, *row))
            end = {"faults": list(faults),
                   "end_t": float(self._last[0]) if self._last is not None else 0.0}
            blob = json.dumps(end).encode()
            os.write(self._fd, b"F" + struct.pack("<I", len(blob)) + blob)
        except OSError as exc:
            out["errors"] = [f"writer input: {exc}"]
        if self._img_thread is not None:
            self._img_stop = True
            self._img_evt.set()
            self._img_thread.join(timeout_s)
            out["images_sent"] = self.images_sent
            out["dropped_images"] = self.dropped_images
        if self._img_w >= 0:
            os.close(self._img_w)
            self._img_w = -1
        try:
            self._proc.stdin.close()  # type: ignore[union-attr]
        except OSError:
            pass
        deadline = time.monotonic() + timeout_s
        while (left := deadline - time.monotonic()) > 0:
            line = self._line(left)
            if line.startswith("stats "):
                out.update(json.loads(line[6:]))
                break
            if line.startswith("error ") and not self._ready_seen:  # (not waited for)
                out.setdefault("errors", []).append(f"the telemetry writer: {line[6:]}")
            if not line and self._proc.poll() is not None:
                out.setdefault("errors", []).append(
                    f"the telemetry writer exited {self._proc.returncode}: {self._stderr_tail()}")
                break
        try:
            self._proc.wait(timeout=max(1.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            self._proc.kill()
            self._proc.wait()
            out.setdefault("errors", []).append("the telemetry writer did not end: killed")
        for f in (self._proc.stdout, self._proc.stderr):
            if f is not None:
                f.close()
        out.setdefault("errors", [])
        return out


def layout_for(built: Any, columns: Sequence[str], has_truth: bool) -> Layout:
    """The :class:`Layout` of a built scenario (:class:`paradapt.experiment.Built`)."""
    robot, law = built.robot, built.law
    eff = "n" if robot.actuator_kind == "cable" else "nm"
    params = list(robot.kin_names) + list(robot.dyn_names)
    truth = built.true.as_dict(robot) if has_truth else None
    lo = [*law.box_k[0], *law.box_m[0]]
    hi = [*law.box_k[1], *law.box_m[1]]
    cfg = built.supervisor.cfg
    return Layout(columns=list(columns), axes=list(robot.task_axes), unit=robot.task_unit,
                  efforts=[f"u{i + 1}_{eff}" for i in range(robot.m)],
                  limits=(list(cfg.limit_lo), list(cfg.limit_hi)), params=params, truth=truth,
                  box=(lo, hi), has_truth=has_truth)


#: default MCAP decimation: 100 Hz of a 1 kHz loop, what plots need; each recorded cycle
#: costs the writer thread ~0.1 ms of CPU (JSON), which at every cycle would take a tenth
#: of a core from the real-time loop's machine. log.csv keeps every cycle.
MCAP_DECIMATION = 10


def make_telemetry(built: Any, columns: Sequence[str], has_truth: bool, out_dir: Path,
                   mcap: bool = True, mcap_decimation: int = MCAP_DECIMATION,
                   live: str | None = None, live_rate_hz: float = 50.0,
                   images: bool = False, avoid_cpu: int | None = None,
                   wait_ready: bool = True) -> Telemetry | None:
    """The run's telemetry (None when neither MCAP nor live view is asked for).

    Raises:
        ValueError: a bad ``live`` address or rate, or a port that cannot be bound.
    """
    if not mcap and live is None:
        return None
    return Telemetry(layout_for(built, columns, has_truth), out_dir / "run.mcap" if mcap else None,
                     mcap_decimation, live, live_rate_hz, images=images, avoid_cpu=avoid_cpu,
                     wait_ready=wait_ready)


