"""The run log's ring and writer (logging out of the 1 kHz cycle): the same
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


def test_one_preempted_piece_does_not_stop_the_writer(tmp_path: Path) -> None:
    """The writer's estimate of a row's cost once reached 0.4 ms (a piece it formatted was
    preempted by the loop and a VM stall, and the estimate was wall time): no window was
    ever wide enough again, the writer stopped, and the loop wrote 500 rows itself every
    0.5 s. With that estimate, a window of 1 ms (the loop asleep, 0.5 ms for the writer)
    still gets its rows formatted, and the estimate taken from the writer's CPU time
    comes back to a row's real cost."""
    path = tmp_path / "log.csv"
    log = RunLog(path, COLS, flush_rows=4, threaded=True, window=lambda: 1e-3)
    log._start_writer = lambda: None  # type: ignore[method-assign]  # drive it by hand
    for row in _rows(8):
        log.write(row)
    log._row_s = 4e-4  # the stuck estimate
    log._drain_some()
    assert log._written == 8  # both blocks formatted and written in one piece
    assert len(read_log(path)["t_s"]) == 8
    assert log._row_s < 2.5e-4  # halfway back to a row's CPU cost after one piece
    log.close()
    assert log.sync_flushes == 0
