"""Real-time factor of the default ARAS-Diamond lockstep run (simulated time / wall time).

The same run twice in this process: with the compiled kernels (numba: the plant's RK4
over a period in one call, the fused Theorem-1 step, the log's CSV formatter) and
without them (the scalar-Python fallback and Python's ``%`` for the CSV, the path before
the kernels), so ``speedup`` is a same-run ratio. Both summaries are compared:
``max_summary_difference`` is the largest difference of any error metric between them
(0 when the kernels reproduce the fallback to the bit). A third run, 5 s, has the
compiled model and law but the CSV formatted by Python's ``%``
(``sim_realtime_factor_diamond_python_csv``): the compiled formatter's share, same run;
alternated twice with the same 5 s run fully compiled (``sim_realtime_factor_diamond_5s``;
best of each, ``sim_diamond_csv_speedup_cpu`` their CPU ratio); its log.csv is compared
with the compiled run's byte for byte (``sim_diamond_csv_identical``).
The ``_cpu`` figures divide by this process's CPU time instead of the wall time (on a
shared machine the wall time includes waiting for a CPU). ``pure_python_reference_s`` is
a fixed pure-Python workload timed in this run.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path
from typing import Any

TOP_LEVEL = True


def _run(duration: float, out: Path) -> tuple[float, float, dict[str, Any]]:
    from paradapt.experiment import build, run_built
    from paradapt.scenario import load_scenario

    scn = load_scenario("diamond", duration_s=duration)
    run_built(build(load_scenario("diamond", duration_s=0.05)), out / "warm")  # caches warm
    t0, c0 = time.perf_counter(), time.process_time()
    summary = run_built(build(scn), out / "run")
    return time.perf_counter() - t0, time.process_time() - c0, summary


def run(quick: bool = False) -> dict[str, float | bool]:
    from benchmarks._reference import pure_python_reference_s
    from control.robots import diamond as dia
    from hal import csvformat

    duration = 2.0 if quick else 20.0
    keys = ("rms_error", "steady_rms_error", "max_error", "steady_max_error", "itae")
    with tempfile.TemporaryDirectory() as tmp:
        prev, prev_csv = dia.use_compiled(True), csvformat.use_compiled(True)
        try:
            compiled = dia.compiled_kernels() is not None
            wall, cpu, s_fast = _run(duration, Path(tmp) / "fast")
            base_duration = min(duration, 5.0)  # the slow paths: 5 s are enough for a rate
            # the formatter's share: the same 5 s run with the compiled formatter and with
            # Python's %, alternated twice (best of each: the machine is shared)
            short_k: list[tuple[float, float]] = []
            short_p: list[tuple[float, float]] = []
            for rep in range(2):
                csvformat.use_compiled(True)
                w_k, c_k, s_fast_short = _run(base_duration, Path(tmp) / f"fast_short{rep}")
                short_k.append((w_k, c_k))
                csvformat.use_compiled(False)
                w_p, c_p, _ = _run(base_duration, Path(tmp) / f"python_csv{rep}")
                short_p.append((w_p, c_p))
            same_csv = ((Path(tmp) / "fast_short0" / "run" / "log.csv").read_bytes()
                        == (Path(tmp) / "python_csv0" / "run" / "log.csv").read_bytes())
            wall_p, cpu_p = min(w for w, _ in short_p), min(c for _, c in short_p)
            wall_k, cpu_k = min(w for w, _ in short_k), min(c for _, c in short_k)
            dia.use_compiled(False)
            wall_b, cpu_b, s_base = _run(base_duration, Path(tmp) / "base")
        finally:
            dia.use_compiled(prev)
            csvformat.use_compiled(prev_csv)
    diff = max(abs(a - b) for k in keys for a, b in zip(s_fast_short[k], s_base[k], strict=True))
    return {
        # 5 s runs, alternated: everything compiled, and the compiled model and law with the
        # CSV formatted by Python's % (the same bytes)
        "sim_realtime_factor_diamond_5s": base_duration / wall_k,
        "sim_realtime_factor_diamond_5s_cpu": base_duration / cpu_k,
        "sim_realtime_factor_diamond_python_csv": base_duration / wall_p,
        "sim_realtime_factor_diamond_python_csv_cpu": base_duration / cpu_p,
        "sim_diamond_csv_speedup_cpu": cpu_p / cpu_k,
        "sim_diamond_csv_identical": same_csv,
        "sim_realtime_factor_diamond": duration / wall,
        "sim_diamond_wall_s": wall,
        # CPU seconds of this process: what the run costs when it does not wait for a CPU
        "sim_realtime_factor_diamond_cpu": duration / cpu,
        "sim_realtime_factor_diamond_baseline_cpu": base_duration / cpu_b,
        "sim_diamond_duration_s": duration,
        "sim_diamond_compiled": compiled,
        "sim_realtime_factor_diamond_baseline": base_duration / wall_b,
        "sim_diamond_speedup": (duration / wall) / (base_duration / wall_b),
        "sim_diamond_max_summary_difference": diff,
        "sim_diamond_steady_rms_error_rad": s_fast["steady_rms_error"],
        "pure_python_reference_s": pure_python_reference_s(),
    }
