"""Bus load of the configured message set, on CAN and on the serial link.

CAN 2.0A data frame with n payload bytes (n ≤ 8):

* nominal ``47 + 8n`` bits = SOF 1 + identifier 11 + RTR 1 + IDE 1 + r0 1 + DLC 4
  + data 8n + CRC 15 + CRC delimiter 1 + ACK slot 1 + ACK delimiter 1 + EOF 7
  + intermission (interframe space) 3. No stuff bits.
* worst case ``55 + 10n`` bits: stuffing applies to the 34 + 8n bits from SOF to the
  end of the CRC; in the worst case a stuff bit follows the first 5 bits and then every
  4 (each stuff bit starts the next run), ``floor((34 + 8n − 1) / 4) = 8 + 2n`` stuff
  bits; 47 + 8n + 8 + 2n = 55 + 10n exactly (Davis et al. 2007's corrected bound).

The periodic message set per tick is one 4-byte command and one 8-byte feedback per
drive, the SYNC carried as a flag in the last command (no frame), plus one 2-byte
heartbeat per drive at ``heartbeat_hz``. Event frames (configuration, e-stop) are not
periodic and are left out. With ``sync_frame=True`` a 1-byte SYNC frame is added per
tick: 3 drives at 1 kHz then need 75.7 % of 1 Mbit/s worst case, over the 70 % budget.

Run ``python -m firmware_bridge.busload --bitrate 1000000 --rate-hz 1000 --drives 3``.
"""

from __future__ import annotations

import argparse
import math
import sys
from dataclasses import dataclass

from firmware_bridge.codec import (
    COMMAND_DLC,
    FEEDBACK_DLC,
    HEARTBEAT_DLC,
    MAX_NODES,
    SYNC_DLC,
)

#: Default heartbeat rate per drive, Hz.
HEARTBEAT_HZ = 10.0
#: Default budget: worst-case load above this is refused.
MAX_LOAD = 0.7
#: Serial bits per byte on the wire (8N1: start + 8 data + stop).
SERIAL_BITS_PER_BYTE = 10
#: Serial framing overhead per frame: 2-byte id + 2-byte CRC + 1 COBS byte + 0x00 delimiter.
SERIAL_OVERHEAD_BYTES = 6


def frame_bits(n_bytes: int, *, worst_case: bool = False) -> int:
    """Bits on the bus for one CAN 2.0A data frame of ``n_bytes`` (with interframe space)."""
    if not 0 <= n_bytes <= 8:
        raise ValueError(f"n_bytes {n_bytes!r} outside [0, 8]")
    return 55 + 10 * n_bytes if worst_case else 47 + 8 * n_bytes


@dataclass(frozen=True)
class BusLoad:
    """Load of the periodic message set on a CAN bus.

    Attributes:
        nominal: fraction of the bitrate without stuff bits, 0..1+.
        worst_case: fraction of the bitrate with worst-case bit stuffing.
        frames_per_s: frames per second.
        bits_per_s_nominal, bits_per_s_worst: the same in bit/s.
    """

    nominal: float
    worst_case: float
    frames_per_s: float
    bits_per_s_nominal: float
    bits_per_s_worst: float


def _check(rate_hz: float, n_drives: int, bitrate: float, name: str) -> None:
    if not (math.isfinite(rate_hz) and rate_hz > 0):
        raise ValueError(f"rate_hz {rate_hz!r} must be finite and > 0")
    if not (isinstance(n_drives, int) and 1 <= n_drives <= MAX_NODES):
        raise ValueError(f"n_drives {n_drives!r} outside [1, {MAX_NODES}]")
    if not (math.isfinite(bitrate) and bitrate > 0):
        raise ValueError(f"{name} {bitrate!r} must be finite and > 0")


def message_set_load(
    rate_hz: float = 1000.0,
    n_drives: int = 3,
    bitrate: int = 1_000_000,
    *,
    sync_frame: bool = False,
    heartbeat_hz: float = HEARTBEAT_HZ,
) -> BusLoad:
    """CAN bus load of the configured message set (see the module docstring).

    Args:
        rate_hz: control rate, Hz (one command and one feedback per drive per tick).
        n_drives: 1..8.
        bitrate: CAN bitrate, bit/s.
        sync_frame: count a stand-alone SYNC frame per tick instead of the SYNC flag.
        heartbeat_hz: heartbeat rate per drive, Hz (0 to leave heartbeats out).

    Raises:
        ValueError: a non-positive or non-finite rate or bitrate, n_drives outside 1..8.
    """
    _check(rate_hz, n_drives, bitrate, "bitrate")
    if not (math.isfinite(heartbeat_hz) and heartbeat_hz >= 0):
        raise ValueError(f"heartbeat_hz {heartbeat_hz!r} must be finite and >= 0")
    per_tick = [COMMAND_DLC] * n_drives + [FEEDBACK_DLC] * n_drives
    if sync_frame:
        per_tick.append(SYNC_DLC)
    nominal = rate_hz * sum(frame_bits(n) for n in per_tick)
    worst = rate_hz * sum(frame_bits(n, worst_case=True) for n in per_tick)
    nominal += heartbeat_hz * n_drives * frame_bits(HEARTBEAT_DLC)
    worst += heartbeat_hz * n_drives * frame_bits(HEARTBEAT_DLC, worst_case=True)
    frames = rate_hz * len(per_tick) + heartbeat_hz * n_drives
    return BusLoad(
        nominal=nominal / bitrate,
        worst_case=worst / bitrate,
        frames_per_s=frames,
        bits_per_s_nominal=nominal,
        bits_per_s_worst=worst,
    )


@dataclass(frozen=True)
class SerialLoad:
    """Load of the periodic message set on a full-duplex serial link (8N1, COBS + CRC).

    Attributes:
        to_firmware, from_firmware: fraction of the baud rate per direction.
        worst: the larger of the two (the one that must fit).
    """

    to_firmware: float
    from_firmware: float
    worst: float


def serial_load(
    rate_hz: float = 1000.0,
    n_drives: int = 3,
    baudrate: int = 1_000_000,
    *,
    heartbeat_hz: float = HEARTBEAT_HZ,
) -> SerialLoad:
    """Serial link load; each frame costs payload + 6 bytes (COBS adds exactly 1 below 254)."""
    _check(rate_hz, n_drives, baudrate, "baudrate")
    down = rate_hz * n_drives * (COMMAND_DLC + SERIAL_OVERHEAD_BYTES)
    up = rate_hz * n_drives * (FEEDBACK_DLC + SERIAL_OVERHEAD_BYTES)
    up += heartbeat_hz * n_drives * (HEARTBEAT_DLC + SERIAL_OVERHEAD_BYTES)
    to_fw = down * SERIAL_BITS_PER_BYTE / baudrate
    from_fw = up * SERIAL_BITS_PER_BYTE / baudrate
    return SerialLoad(to_firmware=to_fw, from_firmware=from_fw, worst=max(to_fw, from_fw))


def check_can_fits(
    rate_hz: float, n_drives: int, bitrate: int, max_load: float = MAX_LOAD
) -> BusLoad:
    """The load, or ValueError naming the bitrate and the smallest one that fits."""
    load = message_set_load(rate_hz, n_drives, bitrate)
    if load.worst_case > max_load:
        need = math.ceil(load.bits_per_s_worst / max_load)
        raise ValueError(
            f"bitrate {bitrate} bit/s cannot carry {n_drives} drives at {rate_hz:g} Hz: "
            f"worst-case load {load.worst_case:.1%} > {max_load:.0%}; "
            f"needs >= {need} bit/s (1000000 is the CAN 2.0 maximum)"
        )
    return load


def check_serial_fits(
    rate_hz: float, n_drives: int, baudrate: int, max_load: float = MAX_LOAD
) -> SerialLoad:
    """The load, or ValueError naming the baud rate and the smallest one that fits."""
    load = serial_load(rate_hz, n_drives, baudrate)
    if load.worst > max_load:
        need = math.ceil(load.worst * baudrate / max_load)
        raise ValueError(
            f"baudrate {baudrate} cannot carry {n_drives} drives at {rate_hz:g} Hz: "
            f"feedback needs {load.worst:.0%} of the line (> {max_load:.0%}); "
            f"use >= {need} baud (1000000 recommended)"
        )
    return load


def main(argv: list[str] | None = None) -> int:
    """Print nominal and worst-case load; exit 1 above ``--max-load``, 2 on bad arguments."""
    parser = argparse.ArgumentParser(
        prog="python -m firmware_bridge.busload",
        description="CAN bus load of the paradapt drive message set",
    )
    parser.add_argument("--bitrate", type=int, default=1_000_000, help="bit/s (default 1000000)")
    parser.add_argument("--rate-hz", type=float, default=1000.0, help="control rate, Hz")
    parser.add_argument("--drives", type=int, default=3, help=f"number of drives, 1..{MAX_NODES}")
    parser.add_argument(
        "--max-load", type=float, default=MAX_LOAD, help="worst-case budget, fraction (0.7)"
    )
    parser.add_argument("--sync-frame", action="store_true", help="count a SYNC frame per tick")
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse reports bad arguments with status 2
        return int(exc.code or 0)
    if not (math.isfinite(args.max_load) and 0 < args.max_load <= 1):
        print(f"error: --max-load {args.max_load} outside (0, 1]", file=sys.stderr)
        return 2
    try:
        load = message_set_load(args.rate_hz, args.drives, args.bitrate, sync_frame=args.sync_frame)
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(
        f"{args.drives} drives at {args.rate_hz:g} Hz on {args.bitrate} bit/s: "
        f"{load.frames_per_s:.0f} frames/s, nominal {load.nominal:.1%} "
        f"({load.bits_per_s_nominal:.0f} bit/s), worst case {load.worst_case:.1%} "
        f"({load.bits_per_s_worst:.0f} bit/s), budget {args.max_load:.0%}"
    )
    if load.worst_case > args.max_load:
        print(
            f"too much: worst-case load {load.worst_case:.1%} exceeds {args.max_load:.0%}",
            file=sys.stderr,
        )
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
