"""The lockstep loop's own floor: the default run with every stage replaced by a call that
returns at once.

``hal.loop.ControlLoop.run`` over the default scenario's rig, where each stage the loop
calls — the encoders' and the tracker's read, the estimator, the law, the supervisor's
seven checks, the drives' write and fault bits, the log row, the plant's period — is
replaced by a Python function that hands back what the real stage returned on its first
call (the first cycle runs for real, so every value has its real type). What remains is
the cycle's own work: the references, the tuples, the status checks and the calls
themselves. A compiled stage is still called from Python, so no stage can cost less
than the stand-in does: ``floor_us`` per cycle bounds from below what any implementation
of the stages in this loop costs, and ``max_realtime_factor`` = period / floor is the
fastest a lockstep run of that loop could be here. Beside it, in the same run:
``run_us``, the real default run per cycle (``run_built``, the same scenario);
``csv_row_us``, formatting one row of that run's own ``log.csv`` (its columns, its
``%.9g``/``%d`` format, the rows it logged, in blocks of 250 as the log writes them),
which no faster stage removes, with ``max_realtime_factor_with_csv`` = period /
(floor + row); and the pure-Python reference time.
"""

from __future__ import annotations

import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

TOP_LEVEL = False

_SUPERVISOR = ("encoders_verdict", "camera_verdict", "state_verdict", "command_verdict", "clip",
               "feasibility_verdict", "drives_verdict")


def _replay(obj: Any, name: str) -> None:
    """Replace ``obj.name`` by a function returning the real method's first result."""
    real = getattr(obj, name)
    box: list[Any] = []

    def stand_in(*a: Any) -> Any:
        if box:
            return box[0]
        r = real(*a)
        box.append(r)
        return r

    setattr(obj, name, stand_in)


def _per_cycle_s(robot: str, duration_s: float, stubbed: bool,
                 keep_log: Path | None = None) -> tuple[float, int]:
    """Thread CPU seconds per cycle of ``ControlLoop.run`` over the default ``robot``
    run of ``duration_s``, and the cycles it ran (``keep_log``: copy its log.csv there)."""
    import hal.loop as hl
    import paradapt.experiment as ex
    from paradapt.scenario import load_scenario

    clock = time.thread_time
    spent: list[float] = []
    ran: list[int] = []
    open_backend: Callable[..., Any] = ex.open_backend
    init = hl.ControlLoop.__init__

    def open_stubbed(b: Any, *a: Any, **k: Any) -> Any:
        rig = open_backend(b, *a, **k)
        if stubbed:
            for dev, name in ((rig.encoders, "read"), (rig.tracker, "read"),
                              (rig.drives, "write"), (rig.drives, "fault_bits"),
                              (rig.lockstep, "advance"), (b.law, "update")):
                _replay(dev, name)
            for name in _SUPERVISOR:
                _replay(b.supervisor, name)
        return rig

    def init_timed(self: Any, *a: Any, **k: Any) -> None:
        init(self, *a, **k)
        if stubbed:
            _replay(self.est, "update")
            self._log_row = lambda *a, **k: None
        run = self.run

        def timed(n: int) -> Any:
            t0 = clock()
            try:
                result = run(n)
                ran.append(result.cycles)
                return result
            finally:
                spent.append(clock() - t0)

        self.run = timed

    scn = load_scenario(robot, duration_s=duration_s)
    ex.open_backend, hl.ControlLoop.__init__ = open_stubbed, init_timed  # type: ignore[method-assign]
    try:
        with tempfile.TemporaryDirectory() as tmp:
            ex.run_built(ex.build(scn), Path(tmp) / "run")
            if keep_log is not None:
                keep_log.write_bytes((Path(tmp) / "run" / "log.csv").read_bytes())
    finally:
        ex.open_backend, hl.ControlLoop.__init__ = open_backend, init  # type: ignore[method-assign]
    n = round(duration_s * scn.rate_hz)
    return sum(spent) / n, sum(ran)


def log_rows(log_csv: Path) -> tuple[str, list[tuple[float, ...]]]:
    """The run log's row format (as :class:`hal.runlog.RunLog` builds it) and its rows."""
    from hal.runlog import read_log

    cols = read_log(log_csv)
    names = list(cols)
    ints = {"saturated", "feasible"}
    fmt = ",".join("%d" if c in ints else "%.9g" for c in names) + "\n"
    return fmt, list(zip(*[cols[c].tolist() for c in names], strict=True))


def csv_row_s(log_csv: Path, block: int = 250) -> float:
    """CPU seconds to format one row of ``log_csv`` again as :class:`hal.runlog.RunLog`
    does (``%d`` for the flags, ``%.9g`` for the rest; a block's rows joined)."""
    fmt, rows = log_rows(log_csv)
    clock = time.thread_time
    best = float("inf")
    for _ in range(3):
        t0 = clock()
        for i in range(0, len(rows), block):
            "".join([fmt % r for r in rows[i:i + block]])
        best = min(best, (clock() - t0) / len(rows))
    return best


def run(quick: bool = False) -> dict[str, Any]:
    import os

    from benchmarks._reference import pure_python_reference_s

    duration = 5.0 if quick else 20.0
    out: dict[str, Any] = {"duration_s": duration,
                           "pure_python_reference_s": pure_python_reference_s(),
                           "load_average": [round(v, 2) for v in os.getloadavg()]}
    for robot in ("kamal", "diamond"):
        _per_cycle_s(robot, 0.2, False)  # imports, numba's cache, first-call costs
        floor = min(_per_cycle_s(robot, duration, True)[0] for _ in range(3))
        with tempfile.TemporaryDirectory() as tmp:
            log = Path(tmp) / "log.csv"
            real = min(_per_cycle_s(robot, duration, False, keep_log=log)[0] for _ in range(2))
            row = csv_row_s(log)
        out[robot] = {"floor_us": floor * 1e6, "run_us": real * 1e6,
                      "floor_share_of_run": floor / real,
                      "max_realtime_factor": 1e-3 / floor,
                      "csv_row_us": row * 1e6,
                      "max_realtime_factor_with_csv": 1e-3 / (floor + row),
                      "realtime_factor": 1e-3 / real}
    return out
