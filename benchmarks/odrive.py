"""The ``odrive`` backend: the CAN Simple message set's bus load, the host's per-tick cost.

Reported (``paradapt bench --only odrive``):

* ``bus``: worst-case (and nominal) load on 1 Mbit/s of 3 axes at 1 kHz — per axis one
  Set_Input_Torque (4 bytes) and one encoder estimate (8 bytes) per period, plus the
  heartbeat, Get_Error and bus voltage/current at their periods — for the backend's
  defaults (heartbeat 100 ms, Get_Error off, bus V/I 1 s) and for a faster-supervised
  set (heartbeat and Get_Error every 10 ms), each with the highest loop rate that keeps
  it within the 70 % budget and the bit/s of each message;
* ``host_us_per_tick``: the host's work per tick for 3 axes — 3 tensions limited and
  encoded as Set_Input_Torque into pre-allocated messages, 3 estimates decoded —
  median of rounds, µs (a measurement of this machine, never a test gate).
"""

from __future__ import annotations

import statistics
import time
from typing import Any

N = 3
RATE_HZ = 1000.0
BITRATE = 1_000_000

#: the message sets reported: name -> periods (s; 0: off)
SETS = {
    "defaults": {"heartbeat_period_s": 0.1, "error_period_s": 0.0, "bus_vi_period_s": 1.0},
    "heartbeat_and_errors_10ms": {"heartbeat_period_s": 0.01, "error_period_s": 0.01,
                                  "bus_vi_period_s": 1.0},
}


def bus_figures() -> dict[str, Any]:
    """The load of each message set of :data:`SETS` (computed, no bus needed)."""
    from hal.odrive_codec import max_rate_hz, message_set_load

    out: dict[str, Any] = {"rate_hz": RATE_HZ, "bitrate": BITRATE, "axes": N, "budget": 0.7}
    for name, periods in SETS.items():
        load = message_set_load(RATE_HZ, N, BITRATE, **periods)
        out[name] = {**periods, "nominal": round(load.nominal, 4),
                     "worst_case": round(load.worst_case, 4),
                     "fits_70pct": load.worst_case <= 0.7,
                     "max_rate_hz_at_70pct": max_rate_hz(N, BITRATE, 0.7, **periods),
                     "bits_per_s_worst": {k: round(v) for k, v in load.per_message.items()}}
    return out


def _tick_us(calls: int, rounds: int) -> float:
    import can

    from hal import odrive_codec as oc

    encs = [oc.TorqueEncoder(0.03, 1.0, 0.0, 80.0) for _ in range(N)]
    msgs = [can.Message(arbitration_id=oc.can_id(i, oc.CMD_SET_INPUT_TORQUE), data=bytes(4),
                        is_extended_id=False) for i in range(N)]
    est = [oc.estimates_payload(1.0 + i, 0.1) for i in range(N)]
    tensions = [9.3, 11.1, 7.8]
    out = []
    for _ in range(rounds):
        t0 = time.perf_counter_ns()
        for _ in range(calls):
            for i in range(N):
                msgs[i].data = bytearray(oc.torque_payload(encs[i].torque_nm(tensions[i])))
            for i in range(N):
                oc.decode_estimates(est[i])
        out.append((time.perf_counter_ns() - t0) / calls / 1000.0)
    return statistics.median(out)


def run(quick: bool = False) -> dict[str, Any]:
    calls, rounds = (200, 5) if quick else (2000, 9)
    return {"bus": bus_figures(), "host_us_per_tick": round(_tick_us(calls, rounds), 2)}
