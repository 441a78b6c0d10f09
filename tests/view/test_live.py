"""``paradapt run --live``: a client written here from the Foxglove WebSocket protocol's
published specification (JSON ``serverInfo`` and ``advertise``, a JSON ``subscribe``,
binary Message Data = opcode 0x01, uint32 subscription id, uint64 timestamp in ns,
payload; little-endian), loopback only. The protocol's subprotocol name was
``foxglove.websocket.v1``; servers built on the Foxglove SDK (as foxglove-sdk 0.30 and
foxglove_bridge 3.x) accept only its renamed ``foxglove.sdk.v1``, same messages: the
client offers both, as Foxglove's app does."""

from __future__ import annotations

import asyncio
import json
import socket
import struct
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import websockets

from paradapt.cli import main

TOPICS = ("/error", "/tensions", "/estimates")
SUBPROTOCOLS = ["foxglove.sdk.v1", "foxglove.websocket.v1"]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


async def subscribe_and_collect(port: int, topics: tuple[str, ...], connect_s: float = 60.0,
                                total_s: float = 120.0) -> tuple[dict, dict[str, list]]:
    """Connect (retrying while the server starts), subscribe to ``topics``, and collect
    (timestamp_ns, message) per topic until the server closes the connection."""
    deadline = time.monotonic() + connect_s
    while True:
        try:
            ws = await websockets.connect(f"ws://127.0.0.1:{port}/",
                                          subprotocols=SUBPROTOCOLS,
                                          max_size=None, open_timeout=5)
            break
        except (OSError, websockets.exceptions.InvalidHandshake):
            if time.monotonic() > deadline:
                raise
            await asyncio.sleep(0.1)  # the run's writer process is still starting
    got: dict[str, list] = {t: [] for t in topics}
    info: dict = {}
    async with ws:
        assert ws.subprotocol in SUBPROTOCOLS
        channels: dict[str, dict] = {}
        subs: dict[int, str] = {}
        end = time.monotonic() + total_s
        while time.monotonic() < end:
            try:
                frame = await asyncio.wait_for(ws.recv(), timeout=max(0.1, end - time.monotonic()))
            except (websockets.exceptions.ConnectionClosed, asyncio.TimeoutError):
                break
            if isinstance(frame, str):
                msg = json.loads(frame)
                if msg["op"] == "serverInfo":
                    info = msg
                elif msg["op"] == "advertise":
                    for ch in msg["channels"]:
                        channels[ch["topic"]] = ch
                    want = [t for t in topics if t in channels and t not in subs.values()]
                    if want:
                        new = [{"id": len(subs) + i + 1, "channelId": channels[t]["id"]}
                               for i, t in enumerate(want)]
                        for s, t in zip(new, want, strict=True):
                            subs[s["id"]] = t
                        await ws.send(json.dumps({"op": "subscribe", "subscriptions": new}))
                continue
            assert frame[0] == 0x01, f"opcode {frame[0]}"
            sub_id, ts = struct.unpack_from("<IQ", frame, 1)
            got[subs[sub_id]].append((ts, json.loads(frame[13:])))
    info["channels"] = channels
    return info, got


@pytest.mark.slow
def test_live_view_streams_error_tension_and_estimates(tmp_path: Path) -> None:
    port = free_port()
    out = tmp_path / "live"
    duration, rate = 4.0, 50.0
    proc = subprocess.Popen(
        [sys.executable, "-m", "paradapt.cli", "run", "--duration", str(duration), "--quiet",
         "--no-plots", "--out", str(out), "--live", f"127.0.0.1:{port}", "--live-wait", "60"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        info, got = asyncio.run(subscribe_and_collect(port, TOPICS))
        stdout, stderr = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0, stderr.decode()
    assert info["op"] == "serverInfo"
    assert {"/pose", "/error", "/tensions", "/estimates", "/supervisor"} <= set(info["channels"])
    for ch in info["channels"].values():
        assert ch["encoding"] == "json" and ch["schemaEncoding"] == "jsonschema"
        json.loads(ch["schema"])
    expected = duration * rate  # one message per 1/rate s of run time
    for topic in TOPICS:
        items = got[topic]
        assert len(items) >= 0.95 * expected, (topic, len(items))
        assert len(items) <= expected + 2, (topic, len(items))
        t = np.array([ts for ts, _ in items], dtype=np.int64)
        assert np.all(np.diff(t) > 0), f"{topic}: timestamps not monotonic"
        np.testing.assert_allclose(np.median(np.diff(t)), 1e9 / rate, rtol=0.01)
        for ts, m in items:
            assert m["timestamp"]["sec"] * 1_000_000_000 + m["timestamp"]["nsec"] == ts
    e = got["/error"][-1][1]
    assert set(e) >= {"x", "y", "norm", "true"}
    u = got["/tensions"][-1][1]
    assert len(u["u"]) == 3 and u["limit_hi"] == [80.0, 80.0, 80.0]
    est = got["/estimates"][-1][1]
    # the simulated robot as built: the truth the run's summary names
    assert est["truth"] == json.loads((out / "summary.json").read_text())["true_parameters"]
    assert est["truth"] != {"c": 2.16, "d": 1.8, "m": 0.25}  # not its description
    # the same run without --live: the same summary (lockstep) to 1e-12
    plain = tmp_path / "plain"
    assert main(["run", "--duration", str(duration), "--quiet", "--no-plots", "--out",
                 str(plain)]) == 0
    a = json.loads((out / "summary.json").read_text())
    b = json.loads((plain / "summary.json").read_text())
    a.pop("wall_time_s"), b.pop("wall_time_s")
    assert a.keys() == b.keys()
    for k in a:
        if isinstance(a[k], list) and a[k] and isinstance(a[k][0], float):
            np.testing.assert_allclose(a[k], b[k], rtol=1e-12, atol=0, err_msg=k)
        else:
            assert a[k] == b[k], k
    tele = json.loads((out / "run.json").read_text())["telemetry"]
    assert tele["live"]["port"] == port and tele["dropped_rows"] == 0


def test_bad_live_addresses_are_refused(tmp_path: Path, capsys) -> None:  # noqa: ANN001
    base = ["run", "--duration", "0.1", "--quiet", "--no-plots", "--out", str(tmp_path / "o")]
    assert main([*base, "--live", "localhost:99999"]) == 2
    assert "port 99999 outside [0, 65535]" in capsys.readouterr().err
    assert main([*base, "--live", "nonsense"]) == 2
    assert "expected [HOST:]PORT" in capsys.readouterr().err
    assert main([*base, "--live", "8765", "--live-rate", "0"]) == 2
    assert "--live-rate 0: allowed [0.1, 1000] Hz" in capsys.readouterr().err
    with socket.socket() as s:  # a port already taken: refused before the run starts
        s.bind(("127.0.0.1", 0))
        s.listen()
        taken = s.getsockname()[1]
        assert main([*base, "--live", f"127.0.0.1:{taken}"]) == 2
        assert "cannot" in capsys.readouterr().err
    assert not (tmp_path / "o" / "log.csv").exists() or \
        (tmp_path / "o" / "log.csv").read_text().count("\n") <= 1


@pytest.mark.slow
def test_live_view_of_a_realtime_can_run(tmp_path: Path) -> None:
    """The same stream from a real-time run over virtual CAN (the loop on its clock)."""
    port = free_port()
    out = tmp_path / "rt"
    proc = subprocess.Popen(
        [sys.executable, "-m", "paradapt.cli", "run", "--backend", "can", "--interface",
         "virtual", "--duration", "2", "--quiet", "--no-plots", "--out", str(out), "--live",
         f"127.0.0.1:{port}", "--live-wait", "60", "--set", "safety.encoder_stale_cycles=200"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        _, got = asyncio.run(subscribe_and_collect(port, ("/error", "/loop")))
        proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    summary = json.loads((out / "summary.json").read_text())
    # however the run ended (a safe stop on a stalled VM is possible), what it ran streamed
    run_s = summary["loop"]["cycles"] / 1000.0
    for topic in ("/error", "/loop"):
        t = np.array([ts for ts, _ in got[topic]], dtype=np.int64)
        assert len(t) >= 0.9 * run_s * 50 - 2, (topic, len(t), run_s)
        assert np.all(np.diff(t) > 0)
    assert all(m["late_us"] >= 0 for _, m in got["/loop"])
