"""A signal from the first millisecond of ``paradapt run`` on every backend: exit 128 + n,
no traceback, a summary with the reason once the run directory exists, the drives left
disabled and the machine as it was (no process, shared memory or lock left, the kernel's
work-queue mask unchanged).

The signal times are the input; what is asserted holds whatever phase the process is
in when it lands (imports, checks, real-time set-up, configure, the enable handshake,
the loop). Two clocks: from the process's start (mostly the imports and the checks on
this machine, where those take ~1 s), and from the moment the run directory appears
(the observable event after which the set-up, configure and enable phases run).

The child is started with SIGINT/SIGTERM/SIGHUP blocked, as a careful launcher would:
before the interpreter runs paradapt's first line no Python code can handle a signal
(CPython's own start-up prints a traceback on SIGINT), and paradapt unblocks them once
its handlers are in place (:mod:`paradapt.signals`).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from paradapt.experiment import LINK_SUMMARY_KEYS, SUMMARY_KEYS
from paradapt.rundir import LOCK_NAME
from tests.hal._rt import check_realtime_run

pytestmark = [pytest.mark.slow,
              pytest.mark.skipif(sys.platform != "linux", reason="Linux process semantics")]

#: each run lasts longer than any signal time: the lockstep sim runs 6-20x faster than
#: real time, the other two in real time
BACKENDS = {
    "sim": ["--duration", "20"],
    "can": ["--backend", "can", "--interface", "virtual", "--duration", "3"],
    "serial": ["--backend", "serial", "--port", "sim", "--duration", "3"],
}
#: (seconds after the clock's start, signal); SIGTERM and SIGINT alternate over the times
CASES = [(0.05, signal.SIGTERM), (0.2, signal.SIGINT), (0.5, signal.SIGTERM),
         (0.7, signal.SIGINT)]
DEADLINE_S = 90.0
#: how long a present but unmapped shared-memory block of another run may take to go
SHM_SETTLE_S = 20.0
WORKQUEUE_MASK = Path("/sys/devices/virtual/workqueue/cpumask")


def _mask() -> str | None:
    try:
        return WORKQUEUE_MASK.read_text()
    except OSError:
        return None


def _block() -> None:  # runs in the child between fork and exec
    # the dispositions a terminal gives a command: a test runner started in the background
    # of a non-interactive shell has SIGINT ignored, which its children would inherit (and
    # CPython then installs no KeyboardInterrupt handler)
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        signal.signal(sig, signal.SIG_DFL)
    signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT, signal.SIGTERM, signal.SIGHUP})


def _children(ppid: int) -> list[int]:
    out = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                stat = (d / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(stat[1]) == ppid and stat[0] != "Z":
                out.append(int(d.name))
    return out


def _shm() -> set[str]:
    return {p.name for p in Path("/dev/shm").glob("paradapt-*")} if Path("/dev/shm").is_dir() else set()


def _firmware_processes() -> list[int]:
    """Simulated serial firmware processes alive on this machine (other runs')."""
    out = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                if b"sim_backend.firmware.process" in (d / "cmdline").read_bytes():
                    out.append(int(d.name))
            except OSError:
                continue
    return out


def _shm_in_use() -> set[str]:
    """Shared-memory blocks some live process maps (another run on this machine)."""
    used = set()
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                used |= {line.rsplit("/", 1)[-1] for line in (d / "maps").read_text().splitlines()
                         if "/dev/shm/paradapt-" in line}
            except OSError:
                continue
    return used


def _left_shm(before: set[str]) -> set[str]:
    """Blocks that appeared during the run and stay unmapped by every process.

    Other tests run in parallel workers, and a block of another simulated serial firmware
    is briefly unmapped yet present (between its creation and mapping, or between a
    killed process and the unlink by its parent). Such a block goes away; one leaked by
    this run never does, so the condition is polled until it clears or a deadline passes.
    """
    deadline = time.monotonic() + SHM_SETTLE_S
    while True:
        left = (_shm() - before) - _shm_in_use()
        if not left or time.monotonic() > deadline:
            return left
        time.sleep(0.05)  # polling a condition, not a timing assumption


def _run(tmp_path: Path, backend: str, at_s: float, sig: signal.Signals, clock: str) -> None:
    out = tmp_path / f"{backend}-{clock}-{at_s}"
    mask, shm = _mask(), _shm()
    # a generous encoder staleness: what is tested is the signal's path, and a stall of
    # this VM must not end the run in a safe stop of its own first
    argv = [sys.executable, "-m", "paradapt.cli", "run", *BACKENDS[backend],
            "--out", str(out), "--quiet", "--no-plots", "--set", "safety.encoder_stale_cycles=200"]
    t0 = time.monotonic()
    proc = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            preexec_fn=_block)
    try:
        if clock == "run":  # from the moment the run directory appears
            while not (out / "scenario.yaml").exists():
                assert proc.poll() is None, proc.communicate()[1].decode()
                assert time.monotonic() - t0 < DEADLINE_S, "the run directory never appeared"
                time.sleep(0.002)  # polling a condition, not a timing assumption
            t0 = time.monotonic()
        time.sleep(max(0.0, t0 + at_s - time.monotonic()))  # the input: when the signal comes
        kids_before = _children(proc.pid) if proc.poll() is None else []
        proc.send_signal(sig)
        err = proc.communicate(timeout=DEADLINE_S)[1].decode()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    reason = "interrupted (Ctrl-C)" if sig == signal.SIGINT else f"terminated ({sig.name})"
    if (out / "summary.json").exists():
        faults = json.loads((out / "summary.json").read_text())["faults"]
        if faults and not any(reason in f for f in faults) and (out / "run.json").exists():
            # a stall of this shared VM can end a real-time run in a safe stop of its own
            # (stale or jumping encoders) before the signal comes: that skips only when a
            # stall measured before that fault explains it; any other fault fails
            check_realtime_run(out, expected=reason)
    assert proc.returncode == 128 + sig, (proc.returncode, err)
    assert "Traceback" not in err, err
    if clock == "run":
        assert out.is_dir()
    if out.exists():
        summary = json.loads((out / "summary.json").read_text())
        assert len(summary["faults"]) == 1 and reason in summary["faults"][0], summary["faults"]
        keys = set(SUMMARY_KEYS) | (set(LINK_SUMMARY_KEYS) if backend != "sim" else set())
        assert set(summary) == keys  # a summary like any other run's
        assert not (out / LOCK_NAME).exists()
        states = json.loads((out / "run.json").read_text())["firmware"].get("states")
        assert states is None or set(states) == {"DISABLED"}, states  # the drives disabled
    else:
        assert "stopped" in err and ("Ctrl-C" in err or sig.name in err), err
    for pid in kids_before:  # the simulated firmware process ended with the run
        assert not Path(f"/proc/{pid}").exists() or "Z" in Path(f"/proc/{pid}/stat").read_text(
        ).rsplit(")", 1)[1].split()[0]
    left = _left_shm(shm)
    assert not left, f"shared memory of this run left: {sorted(left)}"
    # the kernel's work-queue routing given back: only the serial simulation touches it
    # (unless another run on this shared machine, not ours, is routing it now)
    if backend == "serial":
        assert _mask() == mask or _firmware_processes(), (mask, _mask())


@pytest.mark.parametrize("backend", list(BACKENDS))
def test_signal_after_process_start(tmp_path: Path, backend: str) -> None:
    """0.05 s after the process starts: the interpreter's start-up or the imports (the
    later times from the process's start land in the imports too, on every backend)."""
    _run(tmp_path, backend, 0.05, signal.SIGTERM, "process")
    _run(tmp_path, backend, 0.5, signal.SIGINT, "process")


@pytest.mark.parametrize("backend", list(BACKENDS))
@pytest.mark.parametrize(("at_s", "sig"), CASES, ids=[f"{t}s-{s.name}" for t, s in CASES])
def test_signal_after_run_start(tmp_path: Path, backend: str, at_s: float,
                                sig: signal.Signals) -> None:
    _run(tmp_path, backend, at_s, sig, "run")


def test_sighup_during_set_up_exits_129(tmp_path: Path) -> None:
    _run(tmp_path, "serial", 0.05, signal.SIGHUP, "run")


def test_launcher_blocking_is_undone(tmp_path: Path) -> None:
    """A run started with the signals blocked still gets them (they are unblocked)."""
    del tmp_path
    code = ("import signal, sys; from paradapt import signals\n"
            "with signals.handling():\n"
            "    sys.exit(len(signal.pthread_sigmask(signal.SIG_BLOCK, [])"
            " & set(signals.GRACEFUL)))\n")
    assert subprocess.run([sys.executable, "-c", code], preexec_fn=_block).returncode == 0
    assert os.name == "posix"
