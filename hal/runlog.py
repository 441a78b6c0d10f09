"""The per-cycle run log: CSV written incrementally, readable after a fault or a kill.

Format (``log.csv``): one header row of column names, then one row per control
cycle, comma-separated, floats in ``%.9g``. Column names carry their unit as a
suffix (``t_s``, ``x_m``, ``u1_n`` …; ``_rad``, ``_nm`` for N·m; estimates are
named ``est_<parameter>``), so the file opens as it is in pandas
(``pandas.read_csv``), MATLAB (``readtable``), numpy (``genfromtxt(names=True)``)
and :func:`read_log`. Rows are kept in a preallocated ring and written every
``flush_rows`` rows and at close, so a killed run loses at most the last flush
interval (two in real time, see below); a partly written last line is skipped by
:func:`read_log`.

Out of the cycle: :meth:`RunLog.write` only stores the row (the tuple the loop built)
in its ring slot — no formatting, no allocation, no I/O in the 1 kHz cycle. Each full
block of ``flush_rows`` rows is formatted and written either at once in the caller
(lockstep: deterministic, no thread) or, with ``threaded=True`` (real time), by a
writer thread that runs on the loop's CPU below the loop's priority and formats only
while the loop sleeps: it asks ``window()`` (the real-time clock's
:meth:`hal.rt.RealTimeClock.idle_left_s`) how long the loop will sleep and formats
as many rows as fit in half of that, so it never holds the interpreter lock when the
loop wakes. Should it fall two blocks behind, the loop writes them itself (counted
in ``sync_flushes``), so a killed run keeps all but the last two blocks at worst.
Each formatted block is also handed, as a (rows, columns) float array, to
``on_block`` when given — every row exactly once, at full precision (the CSV has 9
significant digits) — so columnar consumers (the run's summary statistics,
:class:`control.metrics.StreamingMetrics`) need not re-read the CSV. The bytes are the
same either way. When numba is loaded already (the ARAS-Diamond's kernels), a block is
formatted by the compiled kernel of :mod:`hal.csvformat` from that same array: the same
bytes as ``%``, ~4× faster (see ``RunLog``'s ``compiled``).
"""

from __future__ import annotations

import io
import os
import sys
import threading
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from hal.logcolumns import current_name


class RunLog:
    """Append-only CSV log.

    Args:
        path: the CSV file to create.
        columns: column names (with unit suffixes).
        flush_rows: rows per block written (≥ 1).
        fsync: also fsync at each write (costly; for hardware runs).
        int_columns: columns written as integers (``%d``); the others as ``%.9g``.
        threaded: format and write in a writer thread (real time), see module docstring.
        window: seconds the writer may use now (None: no limit); threaded only.
        ring_blocks: ring capacity in blocks (≥ 2).
        on_block: called with each written block as a (rows, columns) float array.
        compiled: format with the compiled kernel of :mod:`hal.csvformat` (the same
            bytes): True (when numba is installed), False (Python's ``%``), None (the
            default: when numba is already imported in this process — the ARAS-Diamond's
            kernels — so that a run never pays numba's import, ~0.3–0.5 s, for its log).
    """

    def __init__(self, path: str | Path, columns: Sequence[str], flush_rows: int = 250,
                 fsync: bool = False, int_columns: Sequence[str] = (), *,
                 threaded: bool = False, window: Callable[[], float] | None = None,
                 ring_blocks: int = 8,
                 on_block: Callable[[np.ndarray], None] | None = None,
                 compiled: bool | None = None) -> None:
        if flush_rows < 1:
            raise ValueError(f"flush_rows={flush_rows} must be >= 1")
        if ring_blocks < 2:
            raise ValueError(f"ring_blocks={ring_blocks} must be >= 2")
        self.path = Path(path)
        self.columns = list(columns)
        ints = set(int_columns)
        unknown = sorted(ints - set(self.columns))
        if unknown:
            raise ValueError(f"int_columns {unknown} are not columns of the log")
        self._fmt = ",".join("%d" if c in ints else "%.9g" for c in self.columns) + "\n"
        #: the compiled block formatter (same bytes as ``%``), when numba is loaded already
        self._kernel = _formatter(compiled)
        self._kinds = np.array([1 if c in ints else 0 for c in self.columns],  # %d: 1, %.9g: 0
                               dtype=np.uint8)
        self._flush_rows = flush_rows
        self._fsync = fsync
        self._cap = flush_rows * ring_blocks
        #: rows the writer may lag before the caller writes them itself: a killed run
        #: loses at most the block being filled and the one being written
        self._lag_rows = min(self._cap, 2 * flush_rows)
        self._ring: list[tuple[float, ...] | None] = [None] * self._cap
        self._written = 0  # rows formatted and written to the file
        self._lock = threading.Lock()  # one formatter at a time
        self._threaded = threaded
        self._window = window
        self._on_block = on_block
        self._handed = 0  # rows handed to on_block, or waiting in _unhanded
        self._unhanded: list[tuple[float, ...] | None] = []
        self._wake = threading.Event()
        self._stop = False
        self._thread: threading.Thread | None = None
        #: CPU seconds one row takes to format (estimated by the writer; see _drain_some)
        self._row_s = 20e-6
        #: times the loop had to write itself because the writer was two blocks behind
        self.sync_flushes = 0
        #: a write error met by the writer thread, raised by the next write()
        self._error: OSError | None = None
        self._fh = open(self.path, "w", encoding="ascii")  # noqa: SIM115 - closed in close()
        self._fh.write(",".join(self.columns) + "\n")
        self._fh.flush()
        self.rows = 0

    # ------------------------------------------------------------- the cycle's side
    def write(self, row: Sequence[float]) -> None:
        """Append one row (len(columns) numbers; a tuple is stored as it is)."""
        if self._error is not None:
            raise self._error
        n = self.rows
        if n - self._written >= self._lag_rows:  # the writer is two blocks behind
            self.sync_flushes += 1
            self._drain(n)
        self._ring[n % self._cap] = row if type(row) is tuple else tuple(row)
        n += 1
        self.rows = n
        if n % self._flush_rows == 0:
            if not self._threaded:
                self._drain(n)
            elif self._thread is None:
                self._start_writer()
            else:
                self._wake.set()

    def flush(self) -> None:
        """Write every row stored so far, now, in the calling thread."""
        if not self._fh.closed:
            self._drain(self.rows)

    # ---------------------------------------------------------------- formatting
    def _format(self, start: int, stop: int) -> str:
        ring, cap, fmt = self._ring, self._cap, self._fmt
        rows = [ring[i % cap] for i in range(start, stop)]
        arr = None
        if self._kernel is not None:
            try:
                arr = np.array(rows, dtype=float)
            except (ValueError, TypeError):  # not a block of numbers: Python's % says why
                arr = None
            if arr is not None and (arr.ndim != 2 or arr.shape[1] != len(self._kinds)):
                arr = None
        if arr is not None:
            from hal.csvformat import format_block

            text = format_block(self._kernel, arr, self._kinds, rows, fmt)  # type: ignore[arg-type]
        else:
            text = "".join([fmt % r for r in rows])  # type: ignore[operator]
        if self._on_block is not None and stop > self._handed:
            # each row once, even when a failed write makes the block be formatted again;
            # handed over by whole blocks (the writer thread formats smaller pieces, and
            # the consumer's numpy work has a fixed cost a call)
            if (arr is not None and not self._unhanded and self._handed <= start
                    and stop - start >= self._flush_rows):
                self._handed = stop
                self._on_block(arr)  # the array the kernel formatted: built once for both
            else:
                self._unhanded.extend(rows[max(0, self._handed - start):])
                self._handed = stop
                if len(self._unhanded) >= self._flush_rows:
                    self._hand_over()
        return text

    def _hand_over(self) -> None:
        if self._unhanded and self._on_block is not None:
            block, self._unhanded = self._unhanded, []
            self._on_block(np.array(block, dtype=float))

    def _emit(self, text: str, upto: int) -> None:
        fh = self._fh
        if fh.closed:
            return
        fh.write(text)
        fh.flush()
        if self._fsync:
            os.fsync(fh.fileno())
        self._written = upto

    def _drain(self, upto: int) -> None:
        """Format and write rows [written, upto) in the calling thread."""
        with self._lock:
            start = self._written
            if upto > start:
                self._emit(self._format(start, upto), upto)

    # -------------------------------------------------------------- writer thread
    def start_writer(self) -> None:
        """Start the writer thread (threaded logs; idempotent). Call it from the loop's
        thread once that is pinned to its CPU (the real-time clock's ``start``): the
        writer inherits the CPU and the loop's SCHED_FIFO priority, and drops to two below
        it (:func:`_below_the_loop`), so it only runs while the loop and the simulated
        firmware (one below) sleep. Without the call the first full block starts it."""
        if self._threaded and self._thread is None and not self._fh.closed:
            self._start_writer()

    def _start_writer(self) -> None:
        self._thread = threading.Thread(target=self._run, name="runlog-writer", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        _below_the_loop()
        try:
            while not self._stop:
                self._wake.wait()
                self._wake.clear()
                while not self._stop and self._written < self.rows - self.rows % self._flush_rows:
                    self._drain_some()
        except OSError as exc:  # full disk, file gone: the cycle's next write raises it
            self._error = exc

    def _drain_some(self) -> None:
        """Format the rows that fit in the loop's current sleep (at least one when there
        is no window function), then write them.

        The cost of a row is the writer thread's own CPU time (``time.thread_time``)
        over the rows it formatted, averaged, and taken as at most ``ROW_S_MAX`` when
        sizing a piece: wall time would count the loop's cycles and the machine's stalls
        that preempt the writer mid-piece, and one such piece once made the estimate
        0.4 ms a row — more than any sleep of the loop offers — after which the writer
        never formatted again and the loop wrote 500 rows itself every 0.5 s (a 4–7 ms
        overrun each time, 16 of a 10 s run's 18 overruns)."""
        window = self._window
        budget = window() * 0.5 if window is not None else 1.0
        n_fit = int(budget / min(self._row_s, ROW_S_MAX))
        if n_fit < 1:
            time.sleep(2e-4)  # the loop is running: its CPU is not ours before it sleeps
            return
        with self._lock:
            start = self._written
            upto = min(self.rows - self.rows % self._flush_rows, start + n_fit)
            if upto <= start:
                return
            c0 = time.thread_time()
            text = self._format(start, upto)
            self._row_s = 0.5 * self._row_s + 0.5 * (time.thread_time() - c0) / (upto - start)
            self._emit(text, upto)

    # ------------------------------------------------------------------ lifecycle
    @property
    def closed(self) -> bool:
        return self._fh.closed

    def close(self) -> None:
        """Stop the writer, write every row left and close (idempotent)."""
        if self._fh.closed:
            return
        self._stop = True
        self._wake.set()
        if self._thread is not None:
            self._thread.join(timeout=10.0)
            self._thread = None
        try:
            self._drain(self.rows)
        finally:
            self._hand_over()
            self._fh.close()

    def __enter__(self) -> RunLog:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


#: the largest run log a reader takes, bytes (a day's 1 kHz log is about 1 GB)
MAX_LOG_BYTES = 1 << 30


def check_log_file(path: str | Path, what: str = "run log") -> None:
    """Refuse ``path`` unless it is a regular file of at most :data:`MAX_LOG_BYTES` (it is
    not opened: a FIFO or a device in its place could hang a reader or fill the memory).

    Raises:
        hal.yamlfile.YamlFileError: not a regular file, unreadable, or too large.
    """
    from hal.yamlfile import YamlFileError, check_regular

    check_regular(path, what)
    size = Path(path).stat().st_size
    if size > MAX_LOG_BYTES:
        raise YamlFileError(f"{what} {str(path)!r}: is {size} bytes; allowed at most "
                            f"{MAX_LOG_BYTES}")


def read_log(path: str | Path) -> dict[str, np.ndarray]:
    """Read a run log into column name -> 1-D float array.

    Rows with the wrong number of fields (a line cut by a kill) are skipped. Column
    names are returned as :func:`current_name` gives them, so a log written before the
    orientation columns were named ``*_rad`` reads like a new one.

    Raises:
        ValueError: the file has no header row.
    """
    with open(path, encoding="ascii") as fh:
        header = fh.readline().strip()
        if not header:
            raise ValueError(f"{path}: empty run log (no header row)")
        names = [current_name(n) for n in header.split(",")]
        body = fh.read()
    if body.endswith("\n") or not body:
        try:  # numpy's C parser; a damaged file falls through to the tolerant one
            data = np.loadtxt(io.StringIO(body), delimiter=",", ndmin=2).reshape(-1, len(names))
            return {name: data[:, i] for i, name in enumerate(names)}
        except ValueError:
            pass
    with open(path, encoding="ascii") as fh:
        fh.readline()
        rows = []
        for line in fh:
            parts = line.rstrip("\n").split(",")
            if len(parts) != len(names) or not line.endswith("\n"):
                continue
            try:
                rows.append([float(p) for p in parts])
            except ValueError:
                continue
    data = np.array(rows, dtype=float).reshape(-1, len(names))
    return {name: data[:, i] for i, name in enumerate(names)}


#: how far below the loop's SCHED_FIFO priority the writer thread runs: the simulated
#: firmware's thread sits one below the loop, the writer under both
WRITER_PRIORITY_BELOW_LOOP = 2

#: the most a row is taken to cost when the writer sizes a piece, s: formatting one row of
#: 31–56 numbers takes 5–20 µs here; an estimate above this is the writer having been
#: preempted, and must not stop it from writing (:meth:`RunLog._drain_some`)
ROW_S_MAX = 50e-6


def _below_the_loop() -> None:
    """Give the calling (writer) thread a real-time priority just under the loop's.

    Started by a loop thread under SCHED_FIFO priority p, the writer takes SCHED_FIFO
    p − 2: it still runs only while the loop (p) and the simulated firmware (p − 1) sleep,
    and an ordinary process of the machine can no longer preempt it while it holds the
    interpreter lock — the loop, waking, then waited for that process's time slice to end
    (measured then as the loop's overruns under load: with the writer at SCHED_OTHER the
    CAN loop's overruns were 6–186 per 10 s beside other workloads, 2–3 with it here; most
    were later found to be the loop writing stalled blocks itself, see
    :meth:`RunLog._drain_some`, which a writer preempted more often met sooner). Started
    by anything else (a lockstep run, a non-real-time thread), or where p − 2 < 1, the
    writer takes SCHED_OTHER. Not permitted: left as it is.
    """
    try:
        prio = os.sched_getparam(0).sched_priority
        if os.sched_getscheduler(0) == os.SCHED_FIFO and prio - WRITER_PRIORITY_BELOW_LOOP >= 1:
            os.sched_setscheduler(0, os.SCHED_FIFO,
                                  os.sched_param(prio - WRITER_PRIORITY_BELOW_LOOP))
        else:
            os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    except (OSError, AttributeError):
        pass


def _formatter(compiled: bool | None) -> Callable[..., int] | None:
    """The compiled CSV formatter for a log (see ``RunLog``'s ``compiled``), or None.
    (:mod:`hal.csvformat` is imported only then: a run without numba does not compile it.)"""
    if compiled is False or (compiled is None and "numba" not in sys.modules):
        return None
    from hal.csvformat import compiled_formatter

    return compiled_formatter()
