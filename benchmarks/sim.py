"""Real-time factor of the default 20 s Kamal-ol-molk lockstep run (simulated time / wall
time).

Wall time covers the whole run as ``run_built`` does it (plant, sensors, estimator, law,
supervisor, the per-cycle CSV log and the summary; no plots, no ``run.mcap``). In the
same run, as a baseline, the same scenario with log.csv formatted in the run's own thread
(``log_process=False``: the log as it was before the formatter process), so
``sim_log_process_speedup`` is a same-run ratio. The ``_cpu`` figures divide by CPU time
instead — of this process and of its log formatter (on a shared machine the wall time
includes waiting for a CPU). ``sim_summary_vs_log_max_difference_m``: the largest
difference between the summary's error metrics (from the logged rows at full precision)
and the same metrics recomputed from log.csv (9 digits): the CSV's resolution, ~1e-8 m.
``pure_python_reference_s``: a fixed pure-Python workload timed in this run.
"""

from __future__ import annotations

import resource
import tempfile
import time
from pathlib import Path
from typing import Any

TOP_LEVEL = True

_KEYS = ("rms_error", "steady_rms_error", "max_error", "steady_max_error", "itae")


def _cpu() -> float:
    me = resource.getrusage(resource.RUSAGE_SELF)
    kids = resource.getrusage(resource.RUSAGE_CHILDREN)  # the log formatter, once reaped
    return me.ru_utime + me.ru_stime + kids.ru_utime + kids.ru_stime


def _run(scn: Any, out: Path, **kw: Any) -> tuple[float, float, dict]:
    from paradapt.experiment import build, run_built

    t0, c0 = time.perf_counter(), _cpu()
    summary = run_built(build(scn), out, **kw)
    return time.perf_counter() - t0, _cpu() - c0, summary


def run(quick: bool = False) -> dict[str, Any]:
    from benchmarks._reference import pure_python_reference_s
    from hal.runlog import read_log
    from paradapt.experiment import LoopResult, build, run_built, summarize
    from paradapt.scenario import load_scenario

    duration = 5.0 if quick else 20.0
    scn = load_scenario(duration_s=duration)
    with tempfile.TemporaryDirectory() as tmp:
        run_built(build(load_scenario(duration_s=0.5)), Path(tmp) / "warm")  # imports, caches
        wall, cpu, summary = _run(scn, Path(tmp) / "run")
        wall_b, cpu_b, _ = _run(scn, Path(tmp) / "inline", log_process=False)
        from_csv = summarize(build(scn), LoopResult(0, None), read_log(Path(tmp) / "run" / "log.csv"),
                             0.0, None)
    diff = max(abs(a - b) for k in _KEYS for a, b in zip(summary[k], from_csv[k], strict=True))
    return {
        "sim_realtime_factor": duration / wall,
        "sim_wall_s": wall,
        "sim_realtime_factor_cpu": duration / cpu,
        "sim_us_per_cycle": 1e6 * wall / (duration * 1000.0),
        "sim_realtime_factor_inline_log": duration / wall_b,
        "sim_realtime_factor_inline_log_cpu": duration / cpu_b,
        "sim_log_process_speedup": wall_b / wall,
        "sim_duration_s": duration,
        "sim_steady_rms_error_m": summary["steady_rms_error"],
        "sim_summary_vs_log_max_difference_m": diff,
        "pure_python_reference_s": pure_python_reference_s(),
    }
