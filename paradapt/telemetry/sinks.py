"""Where the telemetry's encoded messages go: the MCAP file and the Foxglove live server.

Both run in the writer process (:mod:`paradapt.telemetry.writer`). :func:`parse_live`
checks a ``--live`` address in the run's process, before anything starts.
"""

from __future__ import annotations

import collections
import json
import threading
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from paradapt.telemetry.channels import ChannelSpec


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
    """A chunked, lz4-compressed MCAP file flushed every ``flush_s`` seconds."""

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
