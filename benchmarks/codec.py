"""Cost of one tick's protocol work, hand codecs vs cantools, and the bus-load figures.

One tick = what host and firmware do per control period for 3 drives: the host
builds the 3 command frames (limiter included), the firmware decodes them and
encodes 3 feedback frames, the host decodes those. cantools does the same work on
the same frames through the DBC, measured in the same run. Reported per tick as the
median over rounds, in µs. ``host_us_per_tick`` is the host's share alone (build the
commands, decode the feedback): what the 1 kHz loop pays.
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from firmware_bridge import busload, codec
from firmware_bridge.codec import CommandEncoder, DriveState, Fault, Feedback

N_DRIVES = 3


def _median_us_per_call(fn: Callable[[], None], calls: int, rounds: int) -> float:
    samples = []
    for _ in range(rounds):
        t0 = time.perf_counter_ns()
        for _ in range(calls):
            fn()
        samples.append((time.perf_counter_ns() - t0) / calls / 1000.0)
    return statistics.median(samples)


def _hand_tick() -> Callable[[], None]:
    enc = CommandEncoder(N_DRIVES)
    decode, encode = codec.decode, codec.encode
    setpoints = [12.5, 40.0, 7.25]
    state = {"seq": 0}

    def tick() -> None:
        seq = state["seq"] = (state["seq"] + 1) & 0xFF
        for f in enc.build_tick(setpoints, seq):
            cmd = decode(f.arbitration_id, f.data)
            assert isinstance(cmd, codec.Command)
            fb = encode(
                Feedback(
                    cmd.node, 123_456, cmd.current_ma, DriveState.ENABLED, False, Fault(0), seq
                )
            )
            decode(fb.arbitration_id, fb.data)

    return tick


def _host_tick() -> Callable[[], None]:
    """Only the host's share: build the 3 commands, decode 3 feedback frames."""
    enc = CommandEncoder(N_DRIVES)
    decode = codec.decode
    feedback = [
        codec.encode(Feedback(n, 123_456, 1250, DriveState.ENABLED, False, Fault(0), 1))
        for n in (1, 2, 3)
    ]
    setpoints = [12.5, 40.0, 7.25]

    def tick() -> None:
        enc.build_tick(setpoints, 1)
        for f in feedback:
            decode(f.arbitration_id, f.data)

    return tick


def _cantools_tick() -> Callable[[], None] | None:
    try:
        import cantools
    except ImportError:
        return None
    dbc_path = Path(codec.__file__).with_name("paradapt.dbc")
    db = cantools.database.load_file(str(dbc_path))
    if not isinstance(db, cantools.database.can.Database):  # load_file may return a diagnostics db
        raise TypeError(f"{dbc_path} did not load as a CAN database (got {type(db).__name__})")
    cmds = [db.get_message_by_frame_id(codec.ID_COMMAND_BASE + n) for n in (1, 2, 3)]
    fbs = [db.get_message_by_frame_id(codec.ID_FEEDBACK_BASE + n) for n in (1, 2, 3)]
    setpoints = [1.25, 4.0, 0.725]  # A
    state = {"seq": 0}

    def tick() -> None:
        seq = state["seq"] = (state["seq"] + 1) & 0xFF
        for i in range(N_DRIVES):
            data = cmds[i].encode(
                {
                    "ENABLE": 1,
                    "SYNC": int(i == N_DRIVES - 1),
                    "CLAMPED": 0,
                    "INVALID": 0,
                    "BRAKE": 0,
                    "SEQ": seq,
                    "CURRENT_SETPOINT": setpoints[i],
                }
            )
            sig = cmds[i].decode(data, decode_choices=False)
            fb = fbs[i].encode(
                {
                    "ENCODER_COUNT": 123_456,
                    # not a container message, so decode gives a name -> value mapping
                    "CURRENT_MEASURED": sig["CURRENT_SETPOINT"],  # type: ignore[call-overload]
                    "STATE": 1,
                    "LIMITED": 0,
                    "BRAKED": 0,
                    "FAULT_WATCHDOG": 0,
                    "FAULT_OVERCURRENT": 0,
                    "FAULT_ENCODER": 0,
                    "FAULT_DRIVER": 0,
                    "SEQ_ECHO": seq,
                }
            )
            fbs[i].decode(fb, decode_choices=False)

    return tick


def run(quick: bool) -> dict[str, Any]:
    """The ``codec`` section of ``paradapt bench``."""
    calls, rounds = (500, 5) if quick else (5000, 9)
    hand = _median_us_per_call(_hand_tick(), calls, rounds)
    host = _median_us_per_call(_host_tick(), calls, rounds)
    ct_tick = _cantools_tick()
    ct = _median_us_per_call(ct_tick, max(calls // 5, 50), rounds) if ct_tick else None
    can_load = busload.message_set_load(1000.0, N_DRIVES, 1_000_000)
    serial = busload.serial_load(1000.0, N_DRIVES, 1_000_000)
    return {
        "encode_decode_us_per_tick": hand,
        "cantools_us_per_tick": ct,
        "ratio": (ct / hand) if ct else None,
        "host_us_per_tick": host,
        "load_nominal": can_load.nominal,
        "load_worst": can_load.worst_case,
        "frames_per_s": can_load.frames_per_s,
        "load_worst_500k": busload.message_set_load(1000.0, N_DRIVES, 500_000).worst_case,
        "serial_load_1mbaud": serial.worst,
        # the top-level names: the encode+decode cost of a tick (host and
        # firmware side together) and the CAN bus load of the configured message set
        "_top": {"codec_us_per_tick": hand,
                 "bus": {"load_nominal": can_load.nominal, "load_worst": can_load.worst_case,
                         "frames_per_s": can_load.frames_per_s, "bitrate": 1_000_000,
                         "rate_hz": 1000.0}},
    }


if __name__ == "__main__":
    import json

    print(json.dumps(run(quick=False), indent=2))
