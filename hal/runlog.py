"""The per-cycle run log: CSV written incrementally, readable after a fault or a kill.

Format (``log.csv``): one header row of column names, then one row per control
cycle, comma-separated, floats in ``%.9g``. Column names carry their unit as a
suffix (``t_s``, ``x_m``, ``u1_n`` …; ``_rad``, ``_nm`` for N·m; estimates are
named ``est_<parameter>``), so the file opens as it is in pandas
(``pandas.read_csv``), MATLAB (``readtable``), numpy (``genfromtxt(names=True)``)
and :func:`read_log`. Rows are buffered and flushed every ``flush_rows`` rows and at
close, so a killed run loses at most the last buffer; a partly written last line
is skipped by :func:`read_log`.
"""

from __future__ import annotations

import io
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np


class RunLog:
    """Append-only CSV log.

    Args:
        path: the CSV file to create.
        columns: column names (with unit suffixes).
        flush_rows: rows buffered between writes (≥ 1).
        fsync: also fsync at each flush (costly; for hardware runs).
        int_columns: columns written as integers (``%d``); the others as ``%.9g``.
    """

    def __init__(self, path: str | Path, columns: Sequence[str], flush_rows: int = 250,
                 fsync: bool = False, int_columns: Sequence[str] = ()) -> None:
        if flush_rows < 1:
            raise ValueError(f"flush_rows={flush_rows} must be >= 1")
        self.path = Path(path)
        self.columns = list(columns)
        ints = set(int_columns)
        unknown = sorted(ints - set(self.columns))
        if unknown:
            raise ValueError(f"int_columns {unknown} are not columns of the log")
        self._fmt = ",".join("%d" if c in ints else "%.9g" for c in self.columns) + "\n"
        self._buf: list[str] = []
        self._flush_rows = flush_rows
        self._fsync = fsync
        self._fh = open(self.path, "w", encoding="ascii")  # noqa: SIM115 - closed in close()
        self._fh.write(",".join(self.columns) + "\n")
        self._fh.flush()
        self.rows = 0

    def write(self, row: Sequence[float]) -> None:
        """Append one row (len(columns) numbers)."""
        self._buf.append(self._fmt % tuple(row))
        self.rows += 1
        if len(self._buf) >= self._flush_rows:
            self.flush()

    def flush(self) -> None:
        if self._buf and not self._fh.closed:
            self._fh.write("".join(self._buf))
            self._buf.clear()
            self._fh.flush()
            if self._fsync:
                os.fsync(self._fh.fileno())

    @property
    def closed(self) -> bool:
        return self._fh.closed

    def close(self) -> None:
        """Flush and close (idempotent)."""
        if not self._fh.closed:
            self.flush()
            self._fh.close()

    def __enter__(self) -> RunLog:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def read_log(path: str | Path) -> dict[str, np.ndarray]:
    """Read a run log into column name -> 1-D float array.

    Rows with the wrong number of fields (a line cut by a kill) are skipped.

    Raises:
        ValueError: the file has no header row.
    """
    with open(path, encoding="ascii") as fh:
        header = fh.readline().strip()
        if not header:
            raise ValueError(f"{path}: empty run log (no header row)")
        names = header.split(",")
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
