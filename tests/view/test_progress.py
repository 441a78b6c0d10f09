"""Progress bars on the long commands: shown on a terminal, absent from pipes and files."""

from __future__ import annotations

import io
import os
import select
import subprocess
import sys
import time
from pathlib import Path

import pytest

from paradapt.progress import bar


def _openpty() -> tuple[int, int]:
    """A pseudo-terminal 100 columns wide (a fresh pty has 0 x 0, where tqdm draws nothing)."""
    import fcntl
    import struct
    import termios

    master, slave = os.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 100, 0, 0))
    return master, slave


def test_the_bar_is_off_when_not_a_terminal() -> None:
    buf = io.StringIO()
    with bar(10, "work", file=buf) as pb:
        assert pb.disable
        pb.update(10)
    assert buf.getvalue() == ""


def test_the_bar_is_on_for_a_terminal_and_off_when_quiet() -> None:
    master, slave = _openpty()
    with os.fdopen(slave, "w") as tty:
        with bar(4, "work", file=tty) as pb:
            assert not pb.disable
            pb.update(4)
        with bar(4, "quiet", file=tty, quiet=True) as pb:
            assert pb.disable
    out = b""
    while select.select([master], [], [], 0)[0]:
        try:
            chunk = os.read(master, 4096)
        except OSError:
            break
        if not chunk:
            break
        out += chunk
    os.close(master)
    assert b"work: 100%" in out and b"4/4" in out
    assert b"quiet" not in out


def _run_on_pty(argv: list[str], timeout_s: float = 300.0) -> tuple[int, str]:
    """Run ``paradapt ARGV`` with stderr on a pseudo-terminal; (status, what it showed)."""
    master, slave = _openpty()
    proc = subprocess.Popen([sys.executable, "-m", "paradapt.cli", *argv], stdin=subprocess.DEVNULL,
                            stdout=subprocess.DEVNULL, stderr=slave)
    os.close(slave)
    out = b""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        r, _, _ = select.select([master], [], [], 1.0)
        if r:
            try:
                chunk = os.read(master, 65536)
            except OSError:  # the child closed the terminal
                break
            if not chunk:
                break
            out += chunk
        elif proc.poll() is not None:
            break
    os.close(master)
    return proc.wait(timeout=60), out.decode(errors="replace")


@pytest.mark.slow
def test_compare_shows_a_bar_on_a_terminal_and_none_in_a_pipe(tmp_path: Path) -> None:
    argv = ["compare", "--duration", "0.4", "--controllers", "theorem1,nominal", "--no-plots"]
    status, shown = _run_on_pty([*argv, "--out", str(tmp_path / "tty")])
    assert status == 0
    assert "compare" in shown and "100%" in shown and "0.8/0.8" in shown
    res = subprocess.run([sys.executable, "-m", "paradapt.cli", *argv, "--out",
                          str(tmp_path / "pipe")], capture_output=True, text=True, timeout=300)
    assert res.returncode == 0
    assert "%|" not in res.stderr and "\r" not in res.stderr
