"""``paradapt run`` ended by a signal, as a process: SIGTERM takes the safe stop (exit
143, the reason in the summary, the machine given back); a host killed outright does not
leave the simulated firmware process running."""

from __future__ import annotations

import contextlib
import json
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from hal.rt import WORKQUEUE_CPUMASK, read_unbound_workqueue_mask

DEADLINE_S = 60.0


def _firmware_children(ppid: int) -> list[int]:
    out = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            cmd = (d / "cmdline").read_bytes()
            stat = (d / "stat").read_text()
        except OSError:
            continue
        if b"sim_backend.firmware_proc" in cmd and int(stat.rsplit(")", 1)[1].split()[1]) == ppid:
            out.append(int(d.name))
    return out


def _alive(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def _start(out: Path) -> subprocess.Popen[bytes]:
    # what is tested is the signal's path, not the link: a generous encoder staleness
    # keeps a stall of this VM from ending the run in a safe stop of its own first
    return subprocess.Popen([sys.executable, "-m", "paradapt.cli", "run", "--backend", "serial",
                             "--port", "sim", "--duration", "20", "--out", str(out), "--quiet",
                             "--no-plots", "--set", "safety.encoder_stale_cycles=200"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)


def _wait_until_running(proc: subprocess.Popen[bytes], out: Path) -> None:
    """Until the loop has logged 300 rows (the log is flushed every 250)."""
    deadline = time.monotonic() + DEADLINE_S
    log = out / "log.csv"
    while time.monotonic() < deadline:
        assert proc.poll() is None, proc.stderr.read() if proc.stderr else ""
        if log.exists() and log.read_text().count("\n") > 300:
            return
        time.sleep(0.05)  # polling a condition with a deadline, not a timing assumption
    pytest.fail("the run did not start logging")


pytestmark = pytest.mark.skipif(sys.platform != "linux", reason="Linux process semantics")


@contextlib.contextmanager
def _running_host(out: Path) -> Iterator[tuple[subprocess.Popen[bytes], int]]:
    """A serial-sim run that is logging, with its one firmware child; killed on exit."""
    proc = _start(out)
    try:
        _wait_until_running(proc, out)
        children = _firmware_children(proc.pid)
        assert len(children) == 1
        yield proc, children[0]
    finally:
        if proc.poll() is None:
            proc.kill()


@pytest.mark.slow
def test_sigterm_is_a_graceful_safe_stop(tmp_path: Path) -> None:
    mask = read_unbound_workqueue_mask()
    with _running_host(tmp_path) as (proc, child):
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=DEADLINE_S) == 143
    s = json.loads((tmp_path / "summary.json").read_text())
    assert len(s["faults"]) == 1 and "terminated (SIGTERM): safe stop" in s["faults"][0]
    assert (tmp_path / "log.csv").read_text().count("\n") > 300
    assert not _alive(child)  # the firmware process was stopped with the run
    assert read_unbound_workqueue_mask() == mask  # the kernel work queues were given back


@pytest.mark.slow
def test_firmware_process_does_not_outlive_a_killed_host(tmp_path: Path) -> None:
    mask = read_unbound_workqueue_mask()
    try:
        with _running_host(tmp_path) as (proc, child):
            proc.kill()  # SIGKILL: no safe stop, no cleanup in the host
            proc.wait(timeout=DEADLINE_S)
            deadline = time.monotonic() + DEADLINE_S
            while _alive(child) and time.monotonic() < deadline:
                time.sleep(0.05)
            assert not _alive(child)  # PR_SET_PDEATHSIG took it down
    finally:
        # a killed host cannot give the mask back
        if mask is not None and read_unbound_workqueue_mask() != mask:
            try:
                Path(WORKQUEUE_CPUMASK).write_text(mask)
            except OSError:
                pass
