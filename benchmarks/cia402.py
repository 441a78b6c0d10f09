"""The ``cia402`` backend: PDO-set bus load, the host's per-tick cost, the loop over virtual CAN.

Reported (``paradapt bench --only cia402``):

* ``bus``: worst-case (and nominal) load of SYNC + 3 RPDO (4 bytes) + 3 TPDO at 1 kHz on
  1 Mbit/s, with 8-byte TPDOs (statusword + position + torque actual) and with 6-byte
  ones (no torque actual), heartbeats included, and the highest rate each keeps ≤ 70 %;
* ``host_us_per_tick``: the host's encode + decode per tick for 3 drives — the backend's
  ``struct`` codecs (3 RPDOs into pre-allocated messages with the limiter, SYNC, 3 TPDOs
  decoded and unwrapped) against canopen's ``PdoMap`` machinery doing the same (set the
  two variables of 3 RPDOs, build their data, feed 3 TPDOs through ``on_message`` and read
  the two variables back), median of rounds, µs; ``canopen_over_struct`` their ratio;
* ``loop``: the default scenario in real time over virtual CAN for the ``cia402``
  backend and, in the same run, for the ``can`` backend (our own firmware protocol),
  both measured by the loop's own real-time clock (:meth:`hal.rt.RealTimeClock.stats`:
  late p99, overruns / cycles), with each one's steady-state RMS over its lockstep run
  (``rms_over_lockstep``; the real-time tests assert no such ratio);
* ``pure_python_reference_s``: the project's fixed pure-Python workload
  (:mod:`benchmarks._reference`) timed in the same run, so figures from different
  machines can be compared.
"""

from __future__ import annotations

import statistics
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

N = 3


def _median_us(fn: Callable[[], None], calls: int, rounds: int) -> float:
    out = []
    for _ in range(rounds):
        t0 = time.perf_counter_ns()
        for _ in range(calls):
            fn()
        out.append((time.perf_counter_ns() - t0) / calls / 1000.0)
    return statistics.median(out)


def _struct_tick() -> Callable[[], None]:
    import can

    from firmware_bridge.codec import Unwrapper
    from hal.cia402_codec import PdoCodec, TorqueEncoder, TorqueScaling

    encs = [TorqueEncoder(TorqueScaling(0.8, 1.0, 0.03), 2.0, 80.0) for _ in range(N)]
    msgs = [can.Message(arbitration_id=0x201 + i, data=bytes(4), is_extended_id=False) for i in range(N)]
    sync = can.Message(arbitration_id=0x80, data=b"", is_extended_id=False)
    tpdos = [bytes(PdoCodec.TPDO6.pack(0x0237, 123_456 + i)) for i in range(N)]
    unwrap = [Unwrapper() for _ in range(N)]
    pack, setpoints = PdoCodec.RPDO.pack, [12.5, 40.0, 7.25]

    def tick() -> None:
        for i, m in enumerate(msgs):
            m.data = bytearray(pack(0x000F, encs[i].permille(setpoints[i])))
        assert sync.dlc == 0
        for i, data in enumerate(tpdos):
            sw, pos, _ = PdoCodec.tpdo(data)
            unwrap[i].update(pos)

    return tick


def _canopen_tick() -> Callable[[], None]:
    import canopen

    from hal.cia402_codec import PdoCodec
    from hal.cia402_config import generic_eds_path

    net = canopen.Network()
    nodes = []
    for i in range(N):
        node = canopen.RemoteNode(i + 1, generic_eds_path())
        net.add_node(node)
        r, t = node.rpdo[1], node.tpdo[1]
        r.clear()
        r.add_variable(0x6040)
        r.add_variable(0x6071)
        t.clear()
        t.add_variable(0x6041)
        t.add_variable(0x6064)
        r.cob_id, t.cob_id = 0x201 + i, 0x181 + i
        nodes.append(node)
    tpdos = [bytearray(PdoCodec.TPDO6.pack(0x0237, 123_456 + i)) for i in range(N)]
    setpoints = [468, 1500, 272]

    def tick() -> None:
        for i, node in enumerate(nodes):
            r = node.rpdo[1]
            r["Controlword"].raw = 0x000F
            r["Target torque"].raw = setpoints[i]
            bytes(r.data)
        for i, node in enumerate(nodes):
            t = node.tpdo[1]
            t.on_message(0x181 + i, tpdos[i], 0.0)
            t["Statusword"].raw  # noqa: B018 - the read is what is measured
            t["Position actual value"].raw  # noqa: B018

    return tick


def bus_figures() -> dict[str, Any]:
    from hal.cia402_codec import max_rate_hz, pdo_set_load

    out: dict[str, Any] = {"rate_hz": 1000.0, "bitrate": 1_000_000, "drives": N,
                           "heartbeat_period_s": 0.1}
    for tpdo in (8, 6):
        load = pdo_set_load(1000.0, N, 1_000_000, tpdo_bytes=tpdo, heartbeat_period_s=0.1)
        out[f"tpdo_{tpdo}_bytes"] = {"nominal": round(load.nominal, 4),
                                     "worst_case": round(load.worst_case, 4),
                                     "max_rate_hz_at_70pct": max_rate_hz(N, 1_000_000, 0.7,
                                                                         tpdo_bytes=tpdo)}
    return out


def _loop_run(backend: str, duration_s: float, tmp: Path, lockstep_rms: list[float]) -> dict[str, Any]:
    from benchmarks.loop import _figures
    from paradapt.backends import open_for_scenario
    from paradapt.experiment import build, run_built
    from paradapt.scenario import load_scenario

    scn = load_scenario(duration_s=duration_s, backend=backend)
    b = build(scn)
    rig, clock = open_for_scenario(b, scn, {"interface": "virtual"})
    s = run_built(b, tmp / backend, rig=rig, clock=clock)
    st = clock.stats() if hasattr(clock, "stats") else {}
    return {**_figures(st), "faults": s["faults"], "steady_rms_error_m": s["steady_rms_error"],
            "rms_over_lockstep": [round(a / r, 3) for a, r in zip(s["steady_rms_error"], lockstep_rms,
                                                                  strict=True)]}


def run(quick: bool = False) -> dict[str, Any]:
    from benchmarks._reference import pure_python_reference_s
    from paradapt.experiment import build, run_built
    from paradapt.scenario import load_scenario

    ref = pure_python_reference_s()
    calls, rounds = (200, 5) if quick else (2000, 9)
    struct_us = _median_us(_struct_tick(), calls, rounds)
    canopen_us = _median_us(_canopen_tick(), calls, rounds)
    duration = 2.0 if quick else 20.0
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        lock = run_built(build(load_scenario(duration_s=duration)), tmp / "lockstep")
        rms = lock["steady_rms_error"]
        loops = {be: _loop_run(be, duration, tmp, rms) for be in ("cia402", "can")}
    c, k = loops["cia402"], loops["can"]
    return {
        "bus": bus_figures(),
        "host_us_per_tick": {"struct": round(struct_us, 2), "canopen_pdomap": round(canopen_us, 2),
                             "canopen_over_struct": round(canopen_us / struct_us, 1)},
        "loop": {"duration_s": duration, "cia402": c, "can": k,
                 "late_p99_cia402_over_can": (round(c["late_p99_s"] / k["late_p99_s"], 2)
                                              if c.get("late_p99_s") and k.get("late_p99_s") else None),
                 "lockstep_steady_rms_error_m": rms},
        "pure_python_reference_s": round(ref, 4),
        "ratios_to_reference": {"struct_tick_over_reference": round(struct_us * 1e-6 / ref, 8)},
    }
