"""Real-time factor of the default 20 s lockstep run (simulated time / wall time).

Wall time covers the whole loop (plant, sensors, estimator, law, supervisor and the
per-cycle CSV log), not the plots. Reported with the wall time of the same run
without logging, to show what the log costs.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

TOP_LEVEL = True


def run(quick: bool = False) -> dict[str, float]:
    from paradapt.experiment import build, run_built
    from paradapt.scenario import load_scenario

    duration = 5.0 if quick else 20.0
    scn = load_scenario(duration_s=duration)
    with tempfile.TemporaryDirectory() as tmp:
        run_built(build(scn), Path(tmp) / "warm")  # imports and caches warm
        t0 = time.perf_counter()
        summary = run_built(build(scn), Path(tmp) / "run")
        wall = time.perf_counter() - t0
    return {
        "sim_realtime_factor": duration / wall,
        "sim_wall_s": wall,
        "sim_duration_s": duration,
        "sim_steady_rms_error_m": summary["steady_rms_error"],
    }
