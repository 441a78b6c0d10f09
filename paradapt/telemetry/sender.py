"""Telemetry of a run: ``run.mcap`` and the live Foxglove view, off the control thread.

The loop hands each logged row to :meth:`Telemetry.observe` (the observer hook of
:class:`hal.loop.ControlLoop`); the rows to record (every ``mcap_decimation``-th, 10 by
default, and the last) or to show live (``live_rate_hz`` of run time, 50 by default)
are written, packed, to a pipe into a writer *process* (``python -m
paradapt.telemetry``), which encodes the messages, writes ``run.mcap`` and serves the
live view. One non-blocking ``os.write`` per batch of sent rows (up to ``PIPE_BUF``
bytes, ~16 Kamal-ol-molk rows; a live row goes at once) is all the loop's thread does: a
full pipe drops the batch and counts its rows (``run.json`` →
``telemetry.dropped_rows``), the loop never waits, and no thread of ours competes with it
for the GIL (why a process: :class:`Telemetry`). Telemetry cannot change control.

Channels (JSON messages with a JSON schema each, which Foxglove's Plot, State
Transitions, Raw Messages and Image panels read without setup; times are the run's
time from the first cycle, stamped on the wall clock of that cycle):

========================  ==========================================================
``/pose``                 measured (estimated) X, desired X_d, true X (simulation)
``/error``                X − X_d per axis and its norm (estimated; ``true`` in sim)
``/nu``                   the observer's ν
``/tensions``             efforts sent, the limits, saturated / feasible flags
``/estimates``            θ̂ per parameter with its truth (sim) and projection box
``/encoders``             actuator lengths q (and the cable lengths derived)
``/supervisor``           state (``active`` / ``safe_stop`` / ``stopped``) and fault
``/faults``               each fault with its reason (at the fault's time)
``/loop``                 late_us, cycle_us (real-time runs)
``/camera/{left,right}``  ``foxglove.CompressedImage`` JPEG (``--tracker vision``)
``/camera/detections``    ``foxglove.ImageAnnotations``: the marker centroids
========================  ==========================================================

The MCAP file is chunked (lz4) and flushed every ``flush_s`` (0.25 s), so a run killed
with SIGKILL leaves every message up to its last flush readable (the file then lacks
its summary: read it with ``mcap.stream_reader.StreamReader`` or ``mcap recover``).
"""

from __future__ import annotations

import base64
import collections
import json
import math
import os
import queue
import re
import select
import struct
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hal.logcolumns import axis_unit

#: JSON schema of a timestamp as Foxglove reads it (``{sec, nsec}``)
_TIME = {"type": "object", "properties": {"sec": {"type": "integer"},
                                          "nsec": {"type": "integer"}}}
#: a number; null where the value is not finite (JSON has no NaN: a lost measurement, a
#: ratio to a zero truth)
_NUM = {"type": ["number", "null"]}
#: one encoder for every message (json.dumps with options builds one per call)
_ENCODER = json.JSONEncoder(separators=(",", ":"))
_NAN = re.compile(r"(?<=[:\[,\s])(NaN|-?Infinity)(?=[,\]\}\s])")


def _obj(props: dict[str, Any], title: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {"type": "object", "properties": props}
    if title:
        out["title"] = title
    return out


def _nums(names: Iterable[str]) -> dict[str, Any]:
    return _obj({n: _NUM for n in names})


def _stamp(ns: int) -> dict[str, int]:
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def encode_json(msg: dict[str, Any]) -> bytes:
    """JSON bytes of ``msg``, non-finite numbers as ``null`` (JSON has no NaN)."""
    text = _ENCODER.encode(msg)
    if "NaN" in text or "Infinity" in text:
        text = _NAN.sub("null", text)
    return text.encode()


@dataclass(frozen=True)
class ChannelSpec:
    """One channel: topic, schema name, JSON schema."""

    topic: str
    schema_name: str
    schema: dict[str, Any]


@dataclass
class Layout:
    """How a log row (``columns`` order, :func:`hal.loop.log_columns`) becomes messages.

    Args:
        columns: the log's column names.
        axes: task axis names; unit: task unit suffix (m or rad).
        efforts: effort column names (``u1_n`` ...); limits: (lo, hi) per actuator.
        params: estimated parameter names; truth: their true values (None on hardware);
        box: (lo, hi) projection box per parameter.
        has_truth: whether the ``*_true_*`` columns hold the plant's state.
    """

    columns: Sequence[str]
    axes: Sequence[str]
    unit: str
    efforts: Sequence[str]
    limits: tuple[Sequence[float], Sequence[float]]
    params: Sequence[str]
    truth: dict[str, float] | None
    box: tuple[Sequence[float], Sequence[float]]
    has_truth: bool
    _ix: dict[str, int] = field(default_factory=dict, init=False, repr=False)
    _templates: dict[str, Any] | None = field(default=None, init=False, repr=False)

    def __post_init__(self) -> None:
        self._ix = {c: i for i, c in enumerate(self.columns)}
        u = self.unit
        ax = list(self.axes)
        ix = self._ix
        au = {a: axis_unit(a, u) for a in ax}  # an orientation axis is in rad
        self._meas = [(a, ix[f"{a}_{au[a]}"]) for a in ax]
        self._des = [(a, ix[f"{a}_d_{au[a]}"]) for a in ax]
        self._true = [(a, ix[f"{a}_true_{au[a]}"]) for a in ax]
        self._err = [(a, ix[f"e_{a}_{au[a]}"]) for a in ax]
        self._nu = [(a, ix[f"nu_{a}_{au[a]}_per_s"]) for a in ax]
        self._u = [(c.split("_")[0], ix[c]) for c in self.efforts]
        self._est = [(p, ix[f"est_{p}"]) for p in self.params]
        self._q = [(c.rsplit("_", 1)[0], i) for c, i in ix.items()
                   if re.fullmatch(r"q\d+_(m|rad)", c)]
        self._l = [(c.rsplit("_", 1)[0], i) for c, i in ix.items()
                   if re.fullmatch(r"l\d+_m", c)]
        self._sat = ix["saturated"]
        self._feas = ix["feasible"]
        self._late = ix.get("late_us")
        self._cycle = ix.get("cycle_us")
        self._lo = {p: float(v) for p, v in zip(self.params, self.box[0], strict=True)}
        self._hi = {p: float(v) for p, v in zip(self.params, self.box[1], strict=True)}
        self._limits = {"lo": [float(v) for v in self.limits[0]],
                        "hi": [float(v) for v in self.limits[1]]}

    @property
    def timing(self) -> bool:
        return self._late is not None

    def to_dict(self) -> dict[str, Any]:
        """Plain data (JSON) to rebuild the layout in the writer process."""
        return {"columns": list(self.columns), "axes": list(self.axes), "unit": self.unit,
                "efforts": list(self.efforts),
                "limits": [list(map(float, self.limits[0])), list(map(float, self.limits[1]))],
                "params": list(self.params), "truth": self.truth,
                "box": [list(map(float, self.box[0])), list(map(float, self.box[1]))],
                "has_truth": self.has_truth}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Layout:
        return cls(columns=d["columns"], axes=d["axes"], unit=d["unit"], efforts=d["efforts"],
                   limits=(d["limits"][0], d["limits"][1]), params=d["params"],
                   truth=d["truth"], box=(d["box"][0], d["box"][1]), has_truth=d["has_truth"])

    def channels(self) -> list[ChannelSpec]:
        """The per-row channels of this layout (plus faults and images, always listed)."""
        ax = list(self.axes)
        pose = {"timestamp": _TIME, "measured": _nums(ax), "desired": _nums(ax)}
        err = {"timestamp": _TIME, **{a: _NUM for a in ax}, "norm": _NUM}
        if self.has_truth:
            pose["true"] = _nums(ax)
            err["true"] = _nums([*ax, "norm"])
        est: dict[str, Any] = {"timestamp": _TIME, "estimate": _nums(self.params),
                               "lower": _nums(self.params), "upper": _nums(self.params)}
        if self.truth is not None:
            est["truth"] = _nums(self.params)
            est["ratio"] = _nums(self.params)
        enc: dict[str, Any] = {"timestamp": _TIME, "q": _nums(n for n, _ in self._q)}
        if self._l:
            enc["cables"] = _nums(n for n, _ in self._l)
        eff_names = [n for n, _ in self._u]
        out = [
            ChannelSpec("/pose", "paradapt.Pose", _obj(pose, "task-space pose, SI")),
            ChannelSpec("/error", "paradapt.TrackingError", _obj(err, "X - X_d, SI")),
            ChannelSpec("/nu", "paradapt.Observer", _obj({"timestamp": _TIME, **{
                a: _NUM for a in ax}}, "observer state nu, SI per s")),
            ChannelSpec("/tensions", "paradapt.Efforts", _obj({
                "timestamp": _TIME, **{n: _NUM for n in eff_names},
                "u": {"type": "array", "items": _NUM},
                "limit_lo": {"type": "array", "items": _NUM},
                "limit_hi": {"type": "array", "items": _NUM},
                "saturated": {"type": "boolean"}, "feasible": {"type": "boolean"}},
                "efforts sent, N (N m for joints), with the saturation limits")),
            ChannelSpec("/estimates", "paradapt.Estimates", _obj(est, "parameter estimates, SI")),
            ChannelSpec("/encoders", "paradapt.Encoders", _obj(enc, "actuator lengths, m or rad")),
            ChannelSpec("/supervisor", "paradapt.Supervisor", _obj({
                "timestamp": _TIME, "state": {"type": "string",
                                              "enum": ["active", "safe_stop", "stopped"]},
                "state_code": {"type": "integer"}, "saturated": {"type": "boolean"},
                "feasible": {"type": "boolean"}, "fault": {"type": "string"}})),
            ChannelSpec("/faults", "paradapt.Fault", _obj({
                "timestamp": _TIME, "reason": {"type": "string"}})),
        ]
        if self.timing:
            out.append(ChannelSpec("/loop", "paradapt.LoopTiming", _obj({
                "timestamp": _TIME, "late_us": _NUM, "cycle_us": _NUM},
                "wake-up lateness and work time of each cycle, us")))
        return out

    def messages(self, row: Sequence[float], stopping: bool,
                 ns: int) -> list[tuple[str, dict[str, Any]]]:
        """The per-row messages of ``row`` stamped ``ns``."""
        ts = _stamp(ns)
        meas = {a: row[i] for a, i in self._meas}
        des = {a: row[i] for a, i in self._des}
        err = {a: row[i] for a, i in self._err}
        err_msg: dict[str, Any] = {"timestamp": ts, **err,
                                   "norm": math.sqrt(sum(v * v for v in err.values()))}
        pose: dict[str, Any] = {"timestamp": ts, "measured": meas, "desired": des}
        if self.has_truth:
            tr = {a: row[i] for a, i in self._true}
            pose["true"] = tr
            te = {a: tr[a] - des[a] for a in tr}
            te["norm"] = math.sqrt(sum(v * v for v in te.values()))
            err_msg["true"] = te
        u = [row[i] for _, i in self._u]
        est = {p: row[i] for p, i in self._est}
        est_msg: dict[str, Any] = {"timestamp": ts, "estimate": est, "lower": self._lo,
                                   "upper": self._hi}
        if self.truth is not None:
            est_msg["truth"] = self.truth
            est_msg["ratio"] = {p: (v / self.truth[p] if self.truth[p] else None)
                                for p, v in est.items()}
        enc: dict[str, Any] = {"timestamp": ts, "q": {n: row[i] for n, i in self._q}}
        if self._l:
            enc["cables"] = {n: row[i] for n, i in self._l}
        sat, feas = bool(row[self._sat]), bool(row[self._feas])
        out = [
            ("/pose", pose), ("/error", err_msg),
            ("/nu", {"timestamp": ts, **{a: row[i] for a, i in self._nu}}),
            ("/tensions", {"timestamp": ts, **{n: row[i] for n, i in self._u}, "u": u,
                           "limit_lo": self._limits["lo"], "limit_hi": self._limits["hi"],
                           "saturated": sat, "feasible": feas}),
            ("/estimates", est_msg), ("/encoders", enc),
            ("/supervisor", {"timestamp": ts, "state": "safe_stop" if stopping else "active",
                             "state_code": 1 if stopping else 0, "saturated": sat,
                             "feasible": feas, "fault": ""}),
        ]
        if self._late is not None and self._cycle is not None:
            out.append(("/loop", {"timestamp": ts, "late_us": row[self._late],
                                  "cycle_us": row[self._cycle]}))
        return out


    def encode_messages(self, row: Sequence[float], stopping: bool,
                        ns: int) -> list[tuple[str, bytes]]:
        """``[(topic, encode_json(message)) for topic, message in messages(...)]``, the
        same bytes, built as text: every value of the row converted to JSON at once
        (one C-encoder call) and set into per-channel templates made once (the writer
        process spent ~0.2 ms a row building and encoding the seven dictionaries)."""
        tpl = self._templates or self._make_templates()
        text = _ENCODER.encode([float(v) for v in row])
        vals = text[1:-1].split(",")
        if "N" in text or "I" in text:  # NaN / ±Infinity: JSON null, as encode_json
            vals = [v if v[-1].isdigit() else "null" for v in vals]
        ts = f'{{"sec":{ns // 1_000_000_000},"nsec":{ns % 1_000_000_000}}}'
        err = [row[i] for _, i in self._err]
        sat = "true" if row[self._sat] else "false"
        feas = "true" if row[self._feas] else "false"
        out = [
            ("/pose", tpl["/pose"] % (ts, *[vals[i] for i in tpl["pose_ix"]])),
            ("/error", tpl["/error"] % (ts, *[vals[i] for _, i in self._err],
                                        _num(math.sqrt(sum(v * v for v in err))),
                                        *self._true_error(row))),
            ("/nu", tpl["/nu"] % (ts, *[vals[i] for _, i in self._nu])),
            ("/tensions", tpl["/tensions"] % (ts, *[vals[i] for _, i in self._u],
                                              ",".join([vals[i] for _, i in self._u]),
                                              sat, feas)),
            ("/estimates", tpl["/estimates"] % (ts, *[vals[i] for _, i in self._est],
                                                *self._ratios(row))),
            ("/encoders", tpl["/encoders"] % (ts, *[vals[i] for i in tpl["enc_ix"]])),
            ("/supervisor", tpl["/supervisor"] % (
                ts, '"safe_stop"' if stopping else '"active"', 1 if stopping else 0, sat,
                feas)),
        ]
        if self._late is not None and self._cycle is not None:
            out.append(("/loop", tpl["/loop"] % (ts, vals[self._late], vals[self._cycle])))
        return [(topic, msg.encode()) for topic, msg in out]

    def _true_error(self, row: Sequence[float]) -> list[str]:
        if not self.has_truth:
            return []
        te = [row[i] - row[j] for (_, i), (_, j) in zip(self._true, self._des, strict=True)]
        return [*map(_num, te), _num(math.sqrt(sum(v * v for v in te)))]

    def _ratios(self, row: Sequence[float]) -> list[str]:
        if self.truth is None:
            return []
        truth = self.truth
        return [_num(row[i] / truth[p]) if truth[p] else "null" for p, i in self._est]

    def _make_templates(self) -> dict[str, Any]:
        """The channels' JSON text with ``%s`` where each message's values go."""
        key = _ENCODER.encode

        def obj(names: Sequence[str]) -> str:
            return "{" + ",".join(f"{key(n)}:%s" for n in names) + "}"

        def const(v: Any) -> str:
            return encode_json(v).decode().replace("%", "%%")

        ax = list(self.axes)
        pose = '{"timestamp":%s,"measured":' + obj(ax) + ',"desired":' + obj(ax)
        pose_ix = [i for _, i in self._meas] + [i for _, i in self._des]
        err = '{"timestamp":%s,' + obj([*ax, "norm"])[1:-1]
        if self.has_truth:
            pose += ',"true":' + obj(ax)
            pose_ix += [i for _, i in self._true]
            err += ',"true":' + obj([*ax, "norm"])
        params = [p for p, _ in self._est]
        est = ('{"timestamp":%s,"estimate":' + obj(params) + ',"lower":' + const(self._lo)
               + ',"upper":' + const(self._hi))
        if self.truth is not None:
            est += ',"truth":' + const(self.truth) + ',"ratio":' + obj(params)
        enc = '{"timestamp":%s,"q":' + obj([n for n, _ in self._q])
        enc_ix = [i for _, i in self._q]
        if self._l:
            enc += ',"cables":' + obj([n for n, _ in self._l])
            enc_ix += [i for _, i in self._l]
        self._templates = {
            "/pose": pose + "}", "pose_ix": pose_ix, "/error": err + "}",
            "/nu": '{"timestamp":%s,' + obj(ax)[1:-1] + "}",
            "/tensions": ('{"timestamp":%s,' + obj([n for n, _ in self._u])[1:-1] + ',"u":[%s]'
                          + ',"limit_lo":' + const(self._limits["lo"]) + ',"limit_hi":'
                          + const(self._limits["hi"]) + ',"saturated":%s,"feasible":%s}'),
            "/estimates": est + "}", "/encoders": enc + "}", "enc_ix": enc_ix,
            "/supervisor": ('{"timestamp":%s,"state":%s,"state_code":%d,"saturated":%s,'
                            '"feasible":%s,"fault":""}'),
            "/loop": '{"timestamp":%s,"late_us":%s,"cycle_us":%s}',
        }
        return self._templates


def _num(v: float) -> str:
    """A number as JSON text (null when not finite, as :func:`encode_json` writes it)."""
    return repr(float(v)) if math.isfinite(v) else "null"


#: image channels (registered when the run has a camera)
IMAGE_CHANNELS = [
    ChannelSpec(f"/camera/{side}", "foxglove.CompressedImage", _obj({
        "timestamp": _TIME, "frame_id": {"type": "string"},
        "data": {"type": "string", "contentEncoding": "base64"},
        "format": {"type": "string"}}, "foxglove.CompressedImage")) for side in ("left", "right")
] + [ChannelSpec("/camera/detections", "foxglove.ImageAnnotations", _obj({
    "points": {"type": "array", "items": _obj({
        "timestamp": _TIME, "type": {"type": "integer"},
        "points": {"type": "array", "items": _nums(["x", "y"])},
        "outline_color": _nums("rgba"), "thickness": _NUM})},
    "circles": {"type": "array", "items": _obj({
        "timestamp": _TIME, "position": _nums(["x", "y"]), "diameter": _NUM,
        "thickness": _NUM, "outline_color": _nums("rgba"), "fill_color": _nums("rgba")})}},
    "foxglove.ImageAnnotations"))]


class Sink:
    """Where encoded messages go (MCAP file, live server)."""

    def register(self, specs: Sequence[ChannelSpec]) -> None:
        raise NotImplementedError

    def write(self, topic: str, ns: int, data: bytes) -> None:
        raise NotImplementedError

    def tick(self) -> None:
        """Called by the writer thread at every wake-up (periodic work: flushing)."""

    def close(self) -> None:
        raise NotImplementedError


class McapSink(Sink):
    """A chunked, zstd-compressed MCAP file flushed every ``flush_s`` seconds."""

    def __init__(self, path: str | Path, flush_s: float = 0.25,
                 chunk_size: int = 256 * 1024) -> None:
        from mcap.writer import CompressionType, Writer

        self.path = Path(path)
        self._fh = open(self.path, "wb")  # noqa: SIM115 - closed in close()
        # lz4: a fraction of zstd's CPU per chunk (the writer shares the machine, and the
        # GIL, with a real-time loop); Foxglove and the mcap readers read both
        self._w = Writer(self._fh, chunk_size=chunk_size, compression=CompressionType.LZ4)
        self._w.start(profile="", library="paradapt")
        self._ids: dict[str, int] = {}
        self.counts: dict[str, int] = collections.Counter()
        self.flush_s = flush_s
        self._next_flush = time.monotonic() + flush_s
        self._closed = False

    def register(self, specs: Sequence[ChannelSpec]) -> None:
        for s in specs:
            if s.topic in self._ids:
                continue
            sid = self._w.register_schema(s.schema_name, "jsonschema",
                                          json.dumps(s.schema).encode())
            self._ids[s.topic] = self._w.register_channel(s.topic, "json", sid)

    def write(self, topic: str, ns: int, data: bytes) -> None:
        self._w.add_message(self._ids[topic], log_time=ns, data=data, publish_time=ns)
        self.counts[topic] += 1

    def tick(self) -> None:
        now = time.monotonic()
        if now >= self._next_flush:
            self._w.flush()  # ends the chunk in progress: readable after a kill
            self._next_flush = now + self.flush_s

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            self._w.finish()
            self._fh.close()


class LiveSink(Sink):
    """The Foxglove WebSocket server (foxglove-sdk) on ``host:port``, in a context of its
    own (no global state), advertising no capability: clients can only subscribe (no
    publishing, parameters or services). ``first_subscribe`` is set when a client first
    subscribes to a channel (``--live-wait``)."""

    def __init__(self, host: str, port: int, name: str = "paradapt",
                 on_subscribe: Callable[[], None] | None = None) -> None:
        import foxglove

        self.host = host
        self._ctx = foxglove.Context()
        self.first_subscribe = threading.Event()
        self.subscriptions = 0
        self.on_subscribe = on_subscribe
        listener: Any = _Listener(self)
        self.server = foxglove.start_server(name=name, host=host, port=port, context=self._ctx,
                                            server_listener=listener)
        self.port = self.server.port
        self._channels: dict[str, Any] = {}
        self.counts: dict[str, int] = collections.Counter()

    def register(self, specs: Sequence[ChannelSpec]) -> None:
        import foxglove

        for s in specs:
            if s.topic in self._channels:
                continue
            schema = foxglove.Schema(name=s.schema_name, encoding="jsonschema",
                                     data=json.dumps(s.schema).encode())
            self._channels[s.topic] = foxglove.Channel(s.topic, schema=schema,
                                                       message_encoding="json",
                                                       context=self._ctx)

    def write(self, topic: str, ns: int, data: bytes) -> None:
        self._channels[topic].log(data, log_time=ns)
        self.counts[topic] += 1

    def close(self) -> None:
        for ch in self._channels.values():
            ch.close()
        self.server.stop()


class _Listener:
    """foxglove-sdk's ServerListener protocol: only subscriptions matter here."""

    def __init__(self, sink: LiveSink) -> None:
        self.sink = sink

    def on_subscribe(self, client: Any, channel: Any) -> None:
        self.sink.subscriptions += 1
        if not self.sink.first_subscribe.is_set():
            self.sink.first_subscribe.set()
            if self.sink.on_subscribe is not None:
                self.sink.on_subscribe()

    def on_unsubscribe(self, client: Any, channel: Any) -> None:
        self.sink.subscriptions -= 1


def parse_live(text: str) -> tuple[str, int]:
    """``[HOST:]PORT`` → (host, port); host defaults to 127.0.0.1 (this machine only).

    Raises:
        ValueError: naming the value and the allowed form and range.
    """
    host, _, port_s = text.rpartition(":")
    host = host.strip("[]") or "127.0.0.1"
    try:
        port = int(port_s)
    except ValueError:
        raise ValueError(f"--live {text!r}: expected [HOST:]PORT, PORT an integer in "
                         f"[0, 65535] (0: any free port)") from None
    if not 0 <= port <= 65535:
        raise ValueError(f"--live {text!r}: port {port} outside [0, 65535]")
    return host, port


class Telemetry:
    """The loop's side of the telemetry: rows to a writer *process* through a pipe.

    The writer runs in a process of its own (``python -m paradapt.telemetry``), not a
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
        root = str(Path(__file__).resolve().parents[2])
        env["PYTHONPATH"] = root + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH")
                                    else "")
        img_r = -1
        self._img_w = -1
        if images:  # a pipe of its own: image records exceed PIPE_BUF (not atomic)
            img_r, self._img_w = os.pipe()
            header["image_fd"] = img_r
        self._proc = subprocess.Popen([sys.executable, "-m", "paradapt.telemetry.sender"],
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


def _child_main() -> int:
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
        data = encode_json({"timestamp": _stamp(ns), "reason": f})
        for s in sinks:
            s.write("/faults", ns, data)
    ns = ns_of(t_end)
    final = encode_json({"timestamp": _stamp(ns), "state": "stopped", "state_code": 2,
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
    ts = _stamp(ns)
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


class CameraTap:
    """Wraps a tracker's :class:`vision.tracker.StereoTracker` (``process(left, right,
    t_capture)``) so that every ``decimation``-th pair, with the detections it gave, goes
    to the telemetry. Composed by :func:`attach_camera`; the tracker sees no change."""

    def __init__(self, inner: Any, telemetry: Telemetry, decimation: int) -> None:
        self.inner = inner
        self.telemetry = telemetry
        self.decimation = decimation
        self._n = 0

    def process(self, left: Any, right: Any, t_capture: float) -> Any:
        res = self.inner.process(left, right, t_capture)
        n = self._n
        self._n += 1
        if left is not None and right is not None and n % self.decimation == 0:
            pts = []
            for side, uv in (("left", getattr(res, "uv_left", None)),
                             ("right", getattr(res, "uv_right", None))):
                if uv is not None and all(math.isfinite(float(v)) for v in uv):
                    pts.append((side, float(uv[0]), float(uv[1])))
            self.telemetry.image(float(t_capture), left, right, pts)
        return res

    def __getattr__(self, name: str) -> Any:
        return getattr(self.inner, name)


def _camera_holder(tracker: Any) -> Any:
    t = tracker
    while t is not None and not hasattr(getattr(t, "tracker", None), "process"):
        t = getattr(t, "inner", None)
    return t


def has_camera(tracker: Any) -> bool:
    """Whether ``tracker`` (or the tracker a fault-injection wrapper holds) sees images."""
    return _camera_holder(tracker) is not None


def attach_camera(telemetry: Telemetry, tracker: Any, decimation: int) -> bool:
    """Tap the stereo images of ``tracker`` (unwrapping fault-injection wrappers); True
    when it has cameras (a vision tracker), False otherwise (nothing changed)."""
    t = _camera_holder(tracker)
    if t is None:
        return False
    t.tracker = CameraTap(t.tracker, telemetry, decimation)
    return True


def _fault_time(fault: str, default: float) -> float:
    """The t of a fault string ``t=0.503 s: ...`` (``default`` when absent)."""
    m = re.match(r"t=([0-9.eE+-]+) s", fault)
    return float(m.group(1)) if m else default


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


if __name__ == "__main__":
    sys.exit(_child_main())
