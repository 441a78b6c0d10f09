"""Where a lockstep cycle's time goes: CPU µs per cycle of each stage of the default 20 s
run (Kamal-ol-molk and ARAS-Diamond), measured by wrapping each stage's call with the
thread's CPU clock (``time.thread_time_ns``: time waiting for a CPU on a shared machine is
not counted). The wrappers' own cost, measured on an empty call, is subtracted from each
stage; ``loop_total_us`` is the whole cycle with the wrappers, ``loop_own_us`` the loop's
own bookkeeping, ``run_unwrapped_us`` the whole
``run_built`` without wrappers, per cycle. Stages: sensors (``encoders.read``, ``tracker.read``), the
estimator, the law, the supervisor's checks (``supervisor``), the drives' write,
``log_row`` (building the row, ``log.write`` — which formats the CSV every 250 rows —
and the truth), and ``plant`` (the lockstep clock: the plant over one period).
"""

from __future__ import annotations

import tempfile
import time
from collections import Counter
from collections.abc import Callable
from pathlib import Path
from typing import Any

TOP_LEVEL = False

_SUPERVISOR = ("encoders_verdict", "camera_verdict", "state_verdict", "command_verdict", "clip",
               "feasibility_verdict", "drives_verdict")


def _stages(robot: str, duration: float) -> dict[str, float]:
    import hal.loop as hl
    import paradapt.experiment as ex
    from hal import csvformat
    from paradapt.scenario import load_scenario

    clock = time.thread_time_ns
    acc: Counter[str] = Counter()

    def wrap(obj: Any, name: str, label: str) -> None:
        f = getattr(obj, name)

        def timed(*a: Any, **k: Any) -> Any:
            t = clock()
            try:
                return f(*a, **k)
            finally:
                acc[label] += clock() - t
                acc["_calls"] += 1

        setattr(obj, name, timed)

    class _Probe:
        def f(self, *a: Any) -> None:
            return None

    probe = _Probe()
    wrap(probe, "f", "_probe")
    for _ in range(20000):
        probe.f(1, 2)
    per_call = acc["_probe"] / 20000
    open_backend: Callable[..., Any] = ex.open_backend
    init = hl.ControlLoop.__init__

    def open_wrapped(b: Any, *a: Any, **k: Any) -> Any:
        rig = open_backend(b, *a, **k)
        wrap(rig.encoders, "read", "encoders.read")
        wrap(rig.tracker, "read", "tracker.read")
        wrap(rig.drives, "write", "drives.write")
        wrap(rig.lockstep, "advance", "plant")
        for n in _SUPERVISOR:
            wrap(b.supervisor, n, "supervisor")
        wrap(b.law, "update", "law")
        return rig

    def init_wrapped(self: Any, *a: Any, **k: Any) -> None:
        init(self, *a, **k)
        wrap(self.est, "update", "estimator")
        wrap(self, "_log_row", "log_row")
        wrap(self, "run", "_loop")

    scn = load_scenario(robot, duration_s=duration)
    # the log's compiled CSV formatter as paradapt run has it: on when the robot's own
    # kernels load numba (ARAS-Diamond), off for the Kamal-ol-molk (see benchmarks/sim.py)
    prev_csv = csvformat.use_compiled(robot == "diamond")
    with tempfile.TemporaryDirectory() as tmp:
        try:
            ex.run_built(ex.build(load_scenario(robot, duration_s=0.2)), Path(tmp) / "warm")
            b = ex.build(scn)
            t0 = clock()
            ex.run_built(b, Path(tmp) / "plain")
            plain = clock() - t0
            ex.open_backend, hl.ControlLoop.__init__ = open_wrapped, init_wrapped  # type: ignore[method-assign]
            acc.clear()
            ex.run_built(ex.build(scn), Path(tmp) / "wrapped")
        finally:
            ex.open_backend, hl.ControlLoop.__init__ = open_backend, init  # type: ignore[method-assign]
            csvformat.use_compiled(prev_csv)
    cycles = round(duration * scn.rate_hz)
    out: dict[str, float] = {}
    inner = 0
    for label in ("encoders.read", "tracker.read", "estimator", "law", "supervisor",
                  "drives.write", "log_row", "plant"):
        inner += acc[label]
        n_calls = len(_SUPERVISOR) if label == "supervisor" else 1  # wrapped calls a cycle
        out[f"{label}_us"] = max(0.0, acc[label] / cycles - n_calls * per_call) / 1e3
    out["loop_total_us"] = acc["_loop"] / cycles / 1e3  # the wrappers' cost included
    wrapped = 7 + len(_SUPERVISOR)  # wrapped calls a cycle: their cost is not the loop's
    out["loop_own_us"] = max(0.0, (acc["_loop"] - inner) / cycles - wrapped * per_call) / 1e3
    out["run_unwrapped_us"] = plain / cycles / 1e3  # the whole run_built, per cycle
    out["wrapper_us_per_call"] = per_call / 1e3
    return out


def run(quick: bool = False) -> dict[str, Any]:
    from benchmarks._reference import pure_python_reference_s

    duration = 5.0 if quick else 20.0
    return {"kamal": _stages("kamal", duration), "diamond": _stages("diamond", duration),
            "pure_python_reference_s": pure_python_reference_s()}
