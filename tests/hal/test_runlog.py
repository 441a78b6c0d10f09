"""The run log's ring and writer (issue 14: logging out of the 1 kHz cycle): the same
bytes whichever thread formats them, the writer only inside the window it is given, and
a writer that falls two blocks behind never loses a row (the loop writes them)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from hal.runlog import RunLog, read_log

COLS = ["t_s", "x_m", "saturated"]


def _rows(n: int) -> list[tuple[float, ...]]:
    return [(k * 1e-3, np.sin(k) * 1.23456789012, float(k % 2)) for k in range(n)]


def test_threaded_and_inline_logs_write_the_same_bytes(tmp_path: Path) -> None:
    blocks: list[np.ndarray] = []
    inline = RunLog(tmp_path / "a.csv", COLS, flush_rows=7, int_columns=["saturated"],
                    on_block=blocks.append)
    threaded = RunLog(tmp_path / "b.csv", COLS, flush_rows=7, int_columns=["saturated"],
                      threaded=True, window=lambda: 1.0)
    for row in _rows(53):
        inline.write(row)
        threaded.write(row)
    inline.close()
    threaded.close()
    assert (tmp_path / "a.csv").read_bytes() == (tmp_path / "b.csv").read_bytes()
    assert len(read_log(tmp_path / "b.csv")["t_s"]) == 53
    # the columnar blocks handed out are the rows written, block by block
    np.testing.assert_array_equal(np.vstack(blocks), np.array(_rows(53)))
    assert [len(b) for b in blocks] == [7] * 7 + [4]


def test_the_writer_formats_only_inside_its_window(tmp_path: Path) -> None:
    """A loop that never sleeps gives the writer no window: nothing is formatted in the
    run; close writes it all."""
    path = tmp_path / "log.csv"
    log = RunLog(path, COLS, flush_rows=5, threaded=True, window=lambda: 0.0)
    log.start_writer()
    for row in _rows(9):  # under two blocks: the loop does not write them itself
        log.write(row)
    assert path.read_text().count("\n") == 1  # the header only
    log.close()
    assert len(read_log(path)["t_s"]) == 9


def test_a_writer_two_blocks_behind_makes_the_loop_write_them(tmp_path: Path) -> None:
    path = tmp_path / "log.csv"
    log = RunLog(path, COLS, flush_rows=5, threaded=True, window=lambda: 0.0)
    for row in _rows(10):
        log.write(row)
    assert log.sync_flushes == 0
    log.write(_rows(11)[10])  # two blocks unwritten: the loop writes them first
    assert log.sync_flushes == 1
    assert len(read_log(path)["t_s"]) == 10  # on disk before close, as after a kill
    log.close()
    np.testing.assert_allclose(read_log(path)["x_m"], np.array(_rows(11))[:, 1], rtol=1e-8)


def test_the_formatter_process_writes_the_same_bytes(tmp_path: Path) -> None:
    """process=True (lockstep runs): the blocks formatted by hal._csv_writer are the bytes
    the inline log writes, flags as integers, NaN included; on_block is unchanged."""
    rows = _rows(53) + [(0.1, float("nan"), 1.0), (0.2, -1.5e-300, 0.0)]
    blocks: list[np.ndarray] = []
    inline = RunLog(tmp_path / "a.csv", COLS, flush_rows=7, int_columns=["saturated"])
    proc = RunLog(tmp_path / "b.csv", COLS, flush_rows=7, int_columns=["saturated"],
                  process=True, on_block=blocks.append)
    for row in rows:
        inline.write(row)
        proc.write(row)
    inline.close()
    proc.close()
    assert (tmp_path / "a.csv").read_bytes() == (tmp_path / "b.csv").read_bytes()
    assert len(read_log(tmp_path / "b.csv")["t_s"]) == len(rows)
    np.testing.assert_array_equal(np.vstack(blocks), np.array(rows))


def test_a_formatter_that_cannot_write_raises_in_the_run(tmp_path: Path) -> None:
    """The formatter's error (here: a formatter whose file is in a directory that does not
    exist, so it cannot open it) reaches the run as an OSError, from a write or the close."""
    import pytest

    from hal.runlog import _start_formatter

    log = RunLog(tmp_path / "log.csv", COLS, flush_rows=5, process=True)
    good = log._proc
    assert good is not None
    log._proc = _start_formatter(tmp_path / "gone" / "log.csv", log._fmt, len(COLS), False)
    good.communicate()  # the formatter it replaced, ended
    with pytest.raises(OSError, match="No such file"):
        for row in _rows(200):
            log.write(row)
        log.close()
    log._proc = None
    log.close()


def test_a_killed_run_keeps_the_blocks_its_formatter_was_given(tmp_path: Path) -> None:
    """SIGKILL the process that logs: its formatter reads the end of its input and writes
    every block it was handed (here 4 blocks of 10 rows; the 5 rows of the fifth are lost)."""
    import signal
    import subprocess
    import sys

    path = tmp_path / "log.csv"
    code = (
        "import os, signal, sys, time\n"
        "from hal.runlog import RunLog\n"
        f"log = RunLog({str(path)!r}, ['t_s', 'x_m', 'saturated'], flush_rows=10, "
        "process=True, int_columns=['saturated'])\n"
        "for k in range(45):\n"
        "    log.write((k * 1e-3, k * 0.5, 0))\n"
        "print(log._proc.pid, flush=True)\n"
        "os.kill(os.getpid(), signal.SIGKILL)\n")
    res = subprocess.run([sys.executable, "-c", code], cwd=str(Path(__file__).parents[2]),
                         timeout=60, capture_output=True, text=True)
    assert res.returncode == -signal.SIGKILL
    import os
    import select

    try:  # wait for the orphaned formatter to exit (a pidfd is readable when it has)
        fd = os.pidfd_open(int(res.stdout.split()[0]))
    except ProcessLookupError:
        fd = -1  # already gone
    if fd >= 0:
        try:
            assert select.select([fd], [], [], 30.0)[0], "the formatter did not finish"
        finally:
            os.close(fd)
    data = read_log(path)
    np.testing.assert_array_equal(data["x_m"], np.arange(40) * 0.5)
