"""Real-time factor of the default 20 s Kamal-ol-molk lockstep run (simulated time / wall
time).

Wall time covers the whole run as ``run_built`` does it (plant, sensors, estimator, law,
supervisor, the per-cycle CSV log and the summary; no plots, no ``run.mcap``). In the
same run, as a baseline, the same scenario with the generic numpy Theorem-1 step
(``make_law(..., fast=False)``: ``np.linalg.pinv`` and an SVD null space each cycle)
instead of the scalar one, so ``sim_law_speedup`` is a same-run ratio of the whole loop.
The ``_cpu`` figures divide by this process's CPU time instead (on a shared machine the
wall time includes waiting for a CPU). ``sim_summary_vs_log_max_difference_m``: the
largest difference between the summary's error metrics (from the logged rows at full
precision) and the same metrics recomputed from log.csv (9 significant digits): the CSV's
resolution, ~1e-8 m. ``pure_python_reference_s``: a fixed pure-Python workload timed in
this run.

The CSV is formatted by Python's ``%`` here, as in ``paradapt run``: a Kamal-ol-molk run
does not import numba, so :mod:`hal.csvformat`'s compiled formatter is off even when an
earlier benchmark of this process (the ARAS-Diamond's) has loaded numba.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path
from typing import Any

TOP_LEVEL = True

_KEYS = ("rms_error", "steady_rms_error", "max_error", "steady_max_error", "itae")


def _run(scn: Any, out: Path, numpy_law: bool = False) -> tuple[float, float, dict]:
    from control.laws import make_law
    from paradapt.experiment import build, run_built

    b = build(scn)
    if numpy_law:
        law = b.law
        b.law = make_law("theorem1", b.robot, law.gains, law.effort, law.theta_k0,
                         law.theta_m0, law.box_k, law.box_m, fast=False, adapt=law.adapt,
                         theta_k_nom=law.theta_k_nom, theta_m_nom=law.theta_m_nom)
    t0, c0 = time.perf_counter(), time.process_time()
    summary = run_built(b, out)
    return time.perf_counter() - t0, time.process_time() - c0, summary


def run(quick: bool = False) -> dict[str, Any]:
    from benchmarks._reference import pure_python_reference_s
    from hal import csvformat
    from hal.runlog import read_log
    from paradapt.experiment import LoopResult, build, run_built, summarize
    from paradapt.scenario import load_scenario

    duration = 5.0 if quick else 20.0
    scn = load_scenario(duration_s=duration)
    prev_csv = csvformat.use_compiled(False)  # as paradapt run (see the module docstring)
    try:
        with tempfile.TemporaryDirectory() as tmp:
            run_built(build(load_scenario(duration_s=0.5)), Path(tmp) / "warm")  # imports, caches
            wall, cpu, summary = _run(scn, Path(tmp) / "run")
            base_duration = min(duration, 5.0)  # the numpy step: 5 s are enough for its rate
            wall_b, cpu_b, _ = _run(load_scenario(duration_s=base_duration),
                                    Path(tmp) / "numpy", numpy_law=True)
            from_csv = summarize(build(scn), LoopResult(0, None),
                                 read_log(Path(tmp) / "run" / "log.csv"), 0.0, None)
    finally:
        csvformat.use_compiled(prev_csv)
    diff = max(abs(a - b) for k in _KEYS for a, b in zip(summary[k], from_csv[k], strict=True))
    return {
        "sim_realtime_factor": duration / wall,
        "sim_wall_s": wall,
        "sim_realtime_factor_cpu": duration / cpu,
        "sim_us_per_cycle": 1e6 * wall / (duration * 1000.0),
        "sim_realtime_factor_numpy_law": base_duration / wall_b,
        "sim_realtime_factor_numpy_law_cpu": base_duration / cpu_b,
        "sim_law_speedup": (duration / wall) / (base_duration / wall_b),
        "sim_duration_s": duration,
        "sim_steady_rms_error_m": summary["steady_rms_error"],
        "sim_summary_vs_log_max_difference_m": diff,
        "pure_python_reference_s": pure_python_reference_s(),
    }
