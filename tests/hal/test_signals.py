"""``paradapt run`` ended by a signal, as a process: SIGTERM takes the safe stop (exit
143, the reason in the summary, the machine given back); a host killed outright does not
leave the simulated firmware process running."""

from __future__ import annotations

import contextlib
import json
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from tests.hal._rt import check_realtime_run
from tests.hal._syswrites import watching_env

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
        if b"sim_backend.firmware.process" in cmd and int(stat.rsplit(")", 1)[1].split()[1]) == ppid:
            out.append(int(d.name))
    return out


def _alive(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def _start(out: Path) -> subprocess.Popen[bytes]:
    # what is tested is the signal's path, not the link: a generous encoder staleness
    # keeps a stall of this VM from ending the run in a safe stop of its own first. The
    # host and its firmware child record any write under /sys or /proc/sys (none allowed)
    env, _ = watching_env(str(out.parent))
    return subprocess.Popen([sys.executable, "-m", "paradapt.cli", "run", "--backend", "serial",
                             "--port", "sim", "--duration", "20", "--out", str(out), "--quiet",
                             "--no-plots", "--set", "safety.encoder_stale_cycles=200"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=env)


def _system_writes(out: Path) -> list[str]:
    """What the run's processes opened for writing under /sys or /proc/sys."""
    log = out.parent / "syswrites.log"
    return log.read_text().splitlines() if log.exists() else []


def _wait_until_running(proc: subprocess.Popen[bytes], out: Path) -> bool:
    """Until the loop has logged 300 rows (the log is flushed every 250): True; False when
    the run ended first (on its own)."""
    deadline = time.monotonic() + DEADLINE_S
    log = out / "log.csv"
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            return False
        if log.exists() and log.read_text().count("\n") > 300:
            return True
        time.sleep(0.05)  # polling a condition with a deadline, not a timing assumption
    pytest.fail("the run did not start logging")


pytestmark = pytest.mark.skipif(sys.platform != "linux", reason="Linux process semantics")

#: runs started before one is caught logging with its firmware child
ATTEMPTS = 3


@contextlib.contextmanager
def _running_host(out: Path) -> Iterator[tuple[subprocess.Popen[bytes], int]]:
    """A serial-sim run that is logging, with its one firmware child; killed on exit.

    Real time on a shared machine: a stall of the machine may end a run in a correct
    safe stop of its own before it is signalled (checked: :mod:`tests.hal._rt`); then a
    new run is started, up to :data:`ATTEMPTS`."""
    stall: pytest.skip.Exception | None = None
    for _ in range(ATTEMPTS):
        shutil.rmtree(out, ignore_errors=True)
        proc = _start(out)
        try:
            if _wait_until_running(proc, out):
                children = _firmware_children(proc.pid)
                if len(children) == 1:
                    yield proc, children[0]
                    return
            proc.wait(timeout=DEADLINE_S)
            try:  # ended on its own: only an explained stall stop, which is tried again
                check_realtime_run(out)
            except pytest.skip.Exception as exc:
                stall = exc
                continue
            pytest.fail(f"the run ended on its own without a stall stop (exit {proc.returncode})")
        finally:
            if proc.poll() is None:
                proc.kill()
    assert stall is not None
    raise stall  # every attempt ended in an explained machine stall


@pytest.mark.slow
def test_sigterm_is_a_graceful_safe_stop(tmp_path: Path) -> None:
    tmp_path = tmp_path / "run"
    with _running_host(tmp_path) as (proc, child):
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=DEADLINE_S) == 143
    s = json.loads((tmp_path / "summary.json").read_text())
    assert len(s["faults"]) == 1 and "terminated (SIGTERM): safe stop" in s["faults"][0]
    assert (tmp_path / "log.csv").read_text().count("\n") > 300
    assert not _alive(child)  # the firmware process was stopped with the run
    assert _system_writes(tmp_path) == []  # nothing system-wide to give back


@pytest.mark.slow
def test_firmware_process_does_not_outlive_a_killed_host(tmp_path: Path) -> None:
    tmp_path = tmp_path / "run"
    with _running_host(tmp_path) as (proc, child):
        proc.kill()  # SIGKILL: no safe stop, no cleanup in the host
        proc.wait(timeout=DEADLINE_S)
        deadline = time.monotonic() + DEADLINE_S
        while _alive(child) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert not _alive(child)  # PR_SET_PDEATHSIG took it down
    # a killed host leaves nothing system-wide behind: it changed nothing
    assert _system_writes(tmp_path) == []
