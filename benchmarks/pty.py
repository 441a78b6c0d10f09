"""Round-trip latency between two processes at 1 kHz: a pseudo-terminal against a
socketpair, in the same run.

The transport alone: a child process echoes one byte, the parent sends one every
millisecond and times the answer. A pty's bytes pass through a kernel worker of an
unbound work queue (woken on whichever CPU the scheduler picks: on this VM its rare
multi-ms stalls tripped the serial sim's 3-cycle encoder staleness); a socketpair wakes
the reader directly, which is why ``--port sim`` uses one (sim_backend/socket_port.py).
The pty figures are the top-level keys (as before), the socketpair's under ``socketpair``.
"""

from __future__ import annotations

import os
import select
import socket
import subprocess
import sys
import time
import tty

import numpy as np

TOP_LEVEL = False

_ECHO = """
import os, select, sys
fd = int(sys.argv[1])
while True:
    select.select([fd], [], [])
    data = os.read(fd, 64)
    if data == b'q':
        break
    os.write(fd, data)
"""


def run(quick: bool = False) -> dict[str, object]:
    n = 2000 if quick else 10000
    master, slave = os.openpty()
    tty.setraw(master)
    tty.setraw(slave)
    out: dict[str, object] = dict(_round_trips(master, slave, n))
    a, b = socket.socketpair(socket.AF_UNIX, socket.SOCK_STREAM)
    out["socketpair"] = _round_trips(os.dup(a.fileno()), os.dup(b.fileno()), n)
    a.close()
    b.close()
    return out


def _round_trips(master: int, slave: int, n: int) -> dict[str, float]:
    """Echo round trips over the fd pair (the child gets ``slave``); closes both."""
    child = subprocess.Popen([sys.executable, "-c", _ECHO, str(slave)], pass_fds=(slave,))
    os.close(slave)
    rtt = np.empty(n)
    lost = 0
    try:
        t0 = time.monotonic()
        for k in range(n):
            deadline = t0 + k * 1e-3
            remaining = deadline - time.monotonic()
            if remaining > 0:
                time.sleep(remaining)
            start = time.perf_counter()
            os.write(master, b"x")
            ready, _, _ = select.select([master], [], [], 0.5)
            if ready:
                os.read(master, 64)
            else:
                lost += 1
            rtt[k] = time.perf_counter() - start
        os.write(master, b"q")
        child.wait(timeout=5)
    finally:
        if child.poll() is None:
            child.kill()
        os.close(master)
    us = rtt * 1e6
    return {"round_trips": float(n), "p50_us": float(np.percentile(us, 50)),
            "p99_us": float(np.percentile(us, 99)), "p999_us": float(np.percentile(us, 99.9)),
            "max_us": float(us.max()), "over_3ms": float((us > 3000).sum()), "lost": float(lost)}
