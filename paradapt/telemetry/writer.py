"""The telemetry writer process: ``python -m paradapt.telemetry.writer``.

Started by :class:`paradapt.telemetry.sender.Telemetry`. It reads a header line (the
layout, the file, the live address) and then the run's records on stdin (``T`` the
clock's origin, ``R`` a row with its flags, ``F`` the end with the faults; camera pairs
on a pipe of their own), encodes the messages, writes them to its sinks and reports on
stdout (``ready PORT``, ``subscribed``, ``stats {json}`` at the end). When its input
ends — the run finished, or its process died, even by SIGKILL — it writes the faults and
the final supervisor state, finishes the MCAP file and exits.
"""

from __future__ import annotations

import base64
import json
import os
import queue
import re
import struct
import sys
import threading
import time
from collections.abc import Sequence
from typing import Any

from paradapt.telemetry.channels import IMAGE_CHANNELS, Layout, encode_json, stamp
from paradapt.telemetry.sinks import LiveSink, McapSink, Sink


def main() -> int:
    """The writer process: header line, then records on stdin; events on stdout."""
    inp = sys.stdin.buffer
    lock = threading.Lock()

    def say(text: str) -> None:
        with lock:
            try:
                sys.stdout.write(text + "\n")
                sys.stdout.flush()
            except (BrokenPipeError, ValueError, OSError):  # the run's process is gone
                pass

    header = json.loads(inp.readline())
    layout = Layout.from_dict(header["layout"])
    sinks: list[Sink] = []
    mcap: McapSink | None = None
    live: LiveSink | None = None
    try:
        if header["mcap"]:
            mcap = McapSink(header["mcap"])
            sinks.append(mcap)
        if header["live"]:
            host, port = header["live"]
            live = LiveSink(host, int(port), on_subscribe=lambda: say("subscribed"))
            sinks.append(live)
    except Exception as exc:  # noqa: BLE001 - reported to the run, which refuses to start
        where = f"{header['live'][0]}:{header['live'][1]}" if header["live"] else header["mcap"]
        say(f"error --live/--mcap: cannot open {where}: {exc}")
        return 2
    specs = layout.channels() + (IMAGE_CHANNELS if header["images"] else [])
    for s in sinks:
        s.register(specs)
    say(f"ready {live.port if live is not None else 0}")
    row_st = struct.Struct(header["row_format"])
    t0 = time.time_ns()
    last: tuple | None = None
    errors: list[str] = []
    end: dict[str, Any] = {}

    def ns_of(t_s: float) -> int:
        return t0 + int(round(t_s * 1e9))

    records: queue.SimpleQueue[tuple[bytes, Any]] = queue.SimpleQueue()

    def read_input() -> None:
        """Drain the pipe into memory as fast as it fills, so the run's side never finds
        it full while this process is busy encoding (the rows wait here instead)."""
        try:
            while True:
                kind = inp.read(1)
                if not kind:
                    break  # the run ended, or its process died: finish the file
                if kind == b"T":
                    records.put((kind, struct.unpack("<q", inp.read(8))[0]))
                elif kind == b"R":
                    body = inp.read(row_st.size - 1)
                    if len(body) < row_st.size - 1:
                        break
                    records.put((kind, row_st.unpack(kind + body)))
                elif kind == b"F":
                    (n,) = struct.unpack("<I", inp.read(4))
                    records.put((kind, json.loads(inp.read(n))))
                else:
                    errors.append(f"unknown record {kind!r}")
                    break
        finally:
            records.put((b"", None))

    def read_images(fd: int) -> None:
        """The image pipe: 'I', three uint32 lengths, meta JSON, left JPEG, right JPEG."""
        src = os.fdopen(fd, "rb")
        try:
            while True:
                kind = src.read(1)
                if kind != b"I":
                    break
                n_meta, n_l, n_r = struct.unpack("<III", src.read(12))
                meta = json.loads(src.read(n_meta))
                records.put((b"I", (meta, src.read(n_l), src.read(n_r))))
        finally:
            records.put((b"", None))

    readers = 1
    threading.Thread(target=read_input, name="telemetry-input", daemon=True).start()
    if header.get("image_fd") is not None:
        readers += 1
        threading.Thread(target=read_images, args=(int(header["image_fd"]),),
                         name="telemetry-images", daemon=True).start()
    while True:
        kind, value = records.get()
        if not kind:
            readers -= 1
            if readers:
                continue
            break
        try:
            if kind == b"T":
                t0 = value
            elif kind == b"R":
                _, flags, *row = value
                last = tuple(row)
                ns = ns_of(row[0])
                for topic, data in layout.encode_messages(row, bool(flags & 1), ns):
                    if flags & 2 and mcap is not None:
                        mcap.write(topic, ns, data)
                    if flags & 4 and live is not None:
                        live.write(topic, ns, data)
            elif kind == b"F":
                end = value
            elif kind == b"I":
                meta, jl, jr = value
                _write_images(sinks, meta["ns"], jl, jr, meta["points"])
            for s in sinks:
                s.tick()
        except Exception as exc:  # noqa: BLE001 - keep what was written readable
            errors.append(repr(exc))
            if len(errors) > 20:
                break
    t_end = float(end.get("end_t", last[0] if last else 0.0))
    faults = list(end.get("faults", []))
    for f in faults:
        ns = ns_of(_fault_time(f, t_end))
        data = encode_json({"timestamp": stamp(ns), "reason": f})
        for s in sinks:
            s.write("/faults", ns, data)
    ns = ns_of(t_end)
    final = encode_json({"timestamp": stamp(ns), "state": "stopped", "state_code": 2,
                         "saturated": False, "feasible": True,
                         "fault": faults[0] if faults else ""})
    for s in sinks:
        s.write("/supervisor", ns, final)
    stats: dict[str, Any] = {"errors": errors}
    if mcap is not None:
        stats["mcap"] = {"path": str(mcap.path), "messages": dict(mcap.counts)}
    if live is not None:
        stats["live"] = {"host": live.host, "port": live.port, "messages": dict(live.counts)}
    for s in sinks:
        try:
            s.close()
        except Exception as exc:  # noqa: BLE001
            errors.append(repr(exc))
    say("stats " + json.dumps(stats))
    return 0




def _write_images(sinks: Sequence[Sink], ns: int, left: bytes, right: bytes,
                  points: Sequence[Sequence[Any]]) -> None:
    """The camera channels of one stereo pair: two ``foxglove.CompressedImage`` and the
    left image's marker detection as ``foxglove.ImageAnnotations`` circles."""
    ts = stamp(ns)
    for side, jpg in (("left", left), ("right", right)):
        if not jpg:
            continue
        data = encode_json({"timestamp": ts, "frame_id": side, "format": "jpeg",
                            "data": base64.b64encode(jpg).decode()})
        for s in sinks:
            s.write(f"/camera/{side}", ns, data)
    circles = [{"timestamp": ts, "position": {"x": float(u), "y": float(v)}, "diameter": 12.0,
                "thickness": 2.0, "outline_color": {"r": 1.0, "g": 0.2, "b": 0.2, "a": 1.0},
                "fill_color": {"r": 0.0, "g": 0.0, "b": 0.0, "a": 0.0}}
               for side, u, v in points if side == "left"]
    data = encode_json({"points": [], "circles": circles})
    for s in sinks:
        s.write("/camera/detections", ns, data)


def _fault_time(fault: str, default: float) -> float:
    """The t of a fault string ``t=0.503 s: ...`` (``default`` when absent)."""
    m = re.match(r"t=([0-9.eE+-]+) s", fault)
    return float(m.group(1)) if m else default


if __name__ == "__main__":
    sys.exit(main())
