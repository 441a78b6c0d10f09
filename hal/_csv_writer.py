"""The formatter process of a lockstep run log (:class:`hal.runlog.RunLog` with
``process=True``): reads blocks of float64 rows on stdin, formats them with the log's
row format and appends them to the CSV, so that a lockstep run's thread does not spend
~5 µs a row (Kamal-ol-molk, 31 columns; ~12 µs for the ARAS-Diamond's 55) in ``%.9g``.

Standard library only (it starts in ~30 ms, while the run does). Input: one JSON line
``{"path", "fmt", "columns", "fsync"}``, then blocks of ``<I rows>`` + rows × columns
little-endian doubles. At the end of its input — the run closed the log, or its process
died, even by SIGKILL — it writes every whole row it received and exits; it prints
``done`` on success, or ``error ERRNO MESSAGE`` when the file could not be written (the
run's next block or its ``close`` raises that as an ``OSError``).
"""

from __future__ import annotations

import json
import os
import struct
import sys


def main() -> int:
    inp = sys.stdin.buffer
    cfg = json.loads(inp.readline())
    fmt = cfg["fmt"]
    row = struct.Struct(f"<{int(cfg['columns'])}d")
    count = struct.Struct("<I")
    try:
        with open(cfg["path"], "a", encoding="ascii") as fh:
            while True:
                head = inp.read(count.size)
                if len(head) < count.size:
                    break
                (rows,) = count.unpack(head)
                data = inp.read(rows * row.size)
                whole = len(data) - len(data) % row.size  # a cut block: its whole rows
                fh.write("".join([fmt % r for r in row.iter_unpack(data[:whole])]))
                fh.flush()
                if cfg.get("fsync"):
                    os.fsync(fh.fileno())
                if whole < rows * row.size:
                    break
    except OSError as exc:
        print(f"error {exc.errno or 0} {exc.strerror or exc}", flush=True)
        return 1
    print("done", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
