"""Telemetry's cost to the real-time loop .

The default scenario in real time over virtual CAN (simulated firmware in-process,
SCHED_FIFO when permitted), once without telemetry and once with ``run.mcap`` and the
live view (``--live`` on a loopback port, with a subscriber process receiving every
channel, as a Foxglove app would), in alternating order, in the same bench run. Reports
each run's late p99 and overrun fraction and the ratios telemetry / baseline, beside a
pure-Python reference time and the load average (this machine is shared: ratios within
one run are the figure to read, not the absolute values).
"""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

TOP_LEVEL = False

#: a subscriber to every channel, written from the protocol's spec (loopback only)
_CLIENT = r"""
import asyncio, json, sys, time, websockets
async def main(port):
    deadline = time.monotonic() + 60
    while True:
        try:
            ws = await websockets.connect(f"ws://127.0.0.1:{port}/", max_size=None,
                subprotocols=["foxglove.sdk.v1", "foxglove.websocket.v1"])
            break
        except OSError:
            if time.monotonic() > deadline:
                return
            await asyncio.sleep(0.1)
    n = 0
    async with ws:
        try:
            async for frame in ws:
                if isinstance(frame, str):
                    msg = json.loads(frame)
                    if msg["op"] == "advertise":
                        await ws.send(json.dumps({"op": "subscribe", "subscriptions": [
                            {"id": c["id"], "channelId": c["id"]} for c in msg["channels"]]}))
                else:
                    n += 1
        except websockets.exceptions.ConnectionClosed:
            pass
    print(n)
asyncio.run(main(int(sys.argv[1])))
"""


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _one(duration: float, telemetry: bool, tmp: Path) -> dict[str, Any]:
    from paradapt.backends import open_hardware_rig
    from paradapt.experiment import build, run_built
    from paradapt.scenario import load_scenario

    b = build(load_scenario(duration_s=duration, backend="can"))
    rig, clock = open_hardware_rig(b, b.scenario, {"interface": "virtual"})
    client = None
    opts = None
    import importlib.util

    viewer = importlib.util.find_spec("websockets") is not None  # the test extra
    if telemetry:
        port = _free_port()
        opts = {"mcap": True, "live": f"127.0.0.1:{port}", "live_wait_s": 60.0 if viewer else 0}
    if telemetry and viewer:
        client = subprocess.Popen([sys.executable, "-c", _CLIENT, str(port)],
                                  stdout=subprocess.PIPE, stderr=subprocess.DEVNULL)
        cpu = rig.info.get("loop_cpu")
        try:  # the viewer off the loop's CPU, like the writer (a viewer is another machine)
            allowed = os.sched_getaffinity(client.pid) - {cpu}
            if allowed:
                os.sched_setaffinity(client.pid, allowed)
        except (OSError, TypeError):
            pass
    try:
        s = run_built(b, tmp, rig=rig, clock=clock, telemetry=opts)
        received = None
        if client is not None:
            out, _ = client.communicate(timeout=60)
            received = int(out.decode().strip() or 0)
    finally:
        if client is not None and client.poll() is None:
            client.kill()
            client.wait()
    st = clock.stats()
    res = {"late_p99_s": st["late_p99_us"] * 1e-6, "overrun_fraction": st["overrun_fraction"],
           "overruns": st["overruns"], "cycles": st["cycles"], "faults": s["faults"]}
    if telemetry:
        import json

        tele = json.loads((tmp / "run.json").read_text())["telemetry"]
        res["telemetry"] = {"viewer": "a subscriber process" if viewer else
                            "none (websockets is not installed: pip install '.[test]')",
                            "dropped_rows": tele["dropped_rows"],
                            "mcap_messages": sum(tele.get("mcap", {}).get("messages", {}).values()),
                            "live_messages_received_by_the_viewer": received}
    return res


def run(quick: bool = False) -> dict[str, Any]:
    duration = 3.0 if quick else 10.0
    order = [False, True] if quick else [False, True, True, False]
    from benchmarks._reference import pure_python_reference_s

    ref = pure_python_reference_s()
    runs: dict[str, list[dict[str, Any]]] = {"baseline": [], "telemetry": []}
    with tempfile.TemporaryDirectory() as d:
        for i, tele in enumerate(order):
            runs["telemetry" if tele else "baseline"].append(
                _one(duration, tele, Path(d) / f"run{i}"))

    def mean(key: str, name: str) -> float:
        vals = [r[key] for r in runs[name]]
        return sum(vals) / len(vals)

    out: dict[str, Any] = {
        "duration_s": duration, "order": ["telemetry" if t else "baseline" for t in order],
        "pure_python_reference_s": ref, "load_average_1min": os.getloadavg()[0],
        "baseline": runs["baseline"], "telemetry": runs["telemetry"],
    }
    for key in ("late_p99_s", "overrun_fraction"):
        base = mean(key, "baseline")
        out[f"ratio_{key}"] = (mean(key, "telemetry") / base) if base > 0 else None
    return out
