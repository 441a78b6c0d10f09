"""Generator of ``paradapt.dbc``, the CAN database of the protocol (for bus analysers).

The committed file is this module's output (a test checks they agree); regenerate
with ``python -m firmware_bridge.dbcgen > firmware_bridge/paradapt.dbc``.
"""

from __future__ import annotations

import sys

from firmware_bridge.codec import (
    ID_COMMAND_BASE,
    ID_CONFIG_ACK_BASE,
    ID_CONFIG_BASE,
    ID_ESTOP,
    ID_FEEDBACK_BASE,
    ID_HEARTBEAT_BASE,
    ID_SYNC,
    MAX_NODES,
)

_STATES = '0 "DISABLED" 1 "ENABLED" 2 "FAULT" 3 "ESTOP"'
_KEYS = '1 "WATCHDOG_TIMEOUT_MS" 2 "CURRENT_LIMIT_MA" 3 "CLEAR_FAULTS" 4 "HEARTBEAT_PERIOD_MS"'
_RESULTS = '0 "OK" 1 "UNKNOWN_KEY" 2 "OUT_OF_RANGE" 3 "REFUSED_ENABLED"'


def _sg(
    name: str,
    start: int,
    length: int,
    signed: bool,
    factor: str,
    lo: str,
    hi: str,
    unit: str,
    rx: str,
) -> str:
    sign = "-" if signed else "+"
    return f' SG_ {name} : {start}|{length}@1{sign} ({factor},0) [{lo}|{hi}] "{unit}" {rx}'


def dbc_text(n_nodes: int = MAX_NODES) -> str:
    """The DBC text for nodes 1..n_nodes."""
    drives = [f"DRIVE{n}" for n in range(1, n_nodes + 1)]
    all_rx = ",".join(drives)
    lines = [
        'VERSION "paradapt drive protocol 1"',
        "",
        "NS_ :",
        "",
        "BS_:",
        "",
        "BU_: HOST " + " ".join(drives),
        "",
    ]
    comments: list[str] = []
    values: list[str] = []
    cycles: list[tuple[int, int]] = []

    lines += [
        f"BO_ {ID_ESTOP} ESTOP: 2 HOST",
        _sg("MAGIC", 0, 8, False, "1", "229", "229", "", all_rx),
        _sg("REASON", 8, 8, False, "1", "0", "255", "", all_rx),
        "",
    ]
    comments.append(
        f'CM_ BO_ {ID_ESTOP} "Broadcast emergency stop; drives act on the id '
        'whatever the payload.";'
    )
    lines += [
        f"BO_ {ID_SYNC} SYNC: 1 HOST",
        _sg("SEQ", 0, 8, False, "1", "0", "255", "", all_rx),
        "",
    ]
    comments.append(
        f'CM_ BO_ {ID_SYNC} "Optional stand-alone SYNC; by default the SYNC flag '
        'of the last command of a tick plays this role.";'
    )
    for n in range(1, n_nodes + 1):
        rx = f"DRIVE{n}"
        cid, fid = ID_COMMAND_BASE + n, ID_FEEDBACK_BASE + n
        lines += [
            f"BO_ {cid} COMMAND_{n}: 4 HOST",
            _sg("ENABLE", 0, 1, False, "1", "0", "1", "", all_rx),
            _sg("SYNC", 1, 1, False, "1", "0", "1", "", all_rx),
            _sg("CLAMPED", 2, 1, False, "1", "0", "1", "", all_rx),
            _sg("INVALID", 3, 1, False, "1", "0", "1", "", all_rx),
            _sg("BRAKE", 4, 1, False, "1", "0", "1", "", all_rx),
            _sg("SEQ", 8, 8, False, "1", "0", "255", "", all_rx),
            _sg("CURRENT_SETPOINT", 16, 16, True, "0.001", "-32.768", "32.767", "A", all_rx),
            "",
        ]
        lines += [
            f"BO_ {fid} FEEDBACK_{n}: 8 {rx}",
            _sg("ENCODER_COUNT", 0, 32, True, "1", "-2147483648", "2147483647", "count", "HOST"),
            _sg("CURRENT_MEASURED", 32, 16, True, "0.001", "-32.768", "32.767", "A", "HOST"),
            _sg("STATE", 48, 2, False, "1", "0", "3", "", "HOST"),
            _sg("LIMITED", 50, 1, False, "1", "0", "1", "", "HOST"),
            _sg("BRAKED", 51, 1, False, "1", "0", "1", "", "HOST"),
            _sg("FAULT_WATCHDOG", 52, 1, False, "1", "0", "1", "", "HOST"),
            _sg("FAULT_OVERCURRENT", 53, 1, False, "1", "0", "1", "", "HOST"),
            _sg("FAULT_ENCODER", 54, 1, False, "1", "0", "1", "", "HOST"),
            _sg("FAULT_DRIVER", 55, 1, False, "1", "0", "1", "", "HOST"),
            _sg("SEQ_ECHO", 56, 8, False, "1", "0", "255", "", "HOST"),
            "",
        ]
        hid, gid, aid = ID_HEARTBEAT_BASE + n, ID_CONFIG_BASE + n, ID_CONFIG_ACK_BASE + n
        lines += [
            f"BO_ {hid} HEARTBEAT_{n}: 2 {rx}",
            _sg("STATE", 0, 8, False, "1", "0", "3", "", "HOST"),
            _sg("COUNTER", 8, 8, False, "1", "0", "255", "", "HOST"),
            "",
        ]
        lines += [
            f"BO_ {gid} CONFIG_{n}: 4 HOST",
            _sg("KEY", 0, 8, False, "1", "0", "255", "", rx),
            _sg("RESERVED", 8, 8, False, "1", "0", "0", "", rx),
            _sg("VALUE", 16, 16, False, "1", "0", "65535", "", rx),
            "",
        ]
        lines += [
            f"BO_ {aid} CONFIG_ACK_{n}: 4 {rx}",
            _sg("KEY", 0, 8, False, "1", "0", "255", "", "HOST"),
            _sg("RESULT", 8, 8, False, "1", "0", "3", "", "HOST"),
            _sg("VALUE", 16, 16, False, "1", "0", "65535", "", "HOST"),
            "",
        ]
        comments.append(
            f'CM_ BO_ {cid} "Setpoint for drive {n}, every tick; resets its watchdog.";'
        )
        comments.append(
            f'CM_ BO_ {fid} "Drive {n} reply after each SYNC, counts latched at SYNC.";'
        )
        values += [
            f"VAL_ {fid} STATE {_STATES} ;",
            f"VAL_ {hid} STATE {_STATES} ;",
            f"VAL_ {gid} KEY {_KEYS} ;",
            f"VAL_ {aid} KEY {_KEYS} ;",
            f"VAL_ {aid} RESULT {_RESULTS} ;",
        ]
        cycles += [(cid, 1), (fid, 1), (hid, 100)]
    lines += comments
    lines.append("")
    lines.append('BA_DEF_ BO_ "GenMsgCycleTime" INT 0 65535;')
    lines.append('BA_DEF_DEF_ "GenMsgCycleTime" 0;')
    lines += [f'BA_ "GenMsgCycleTime" BO_ {i} {ms};' for i, ms in cycles]
    lines.append("")
    lines += values
    lines.append("")
    return "\n".join(lines)


if __name__ == "__main__":
    sys.stdout.write(dbc_text())
