"""Real-time factor of the simulator with the lab preset's plant effects on
(``paradapt/scenarios/kamal_lab.yaml``: elastic cables, drum inertia and friction, the
torque loop's lag and quantisation, end-effector friction, wrenches, a payload change,
camera latency jitter), beside the rigid plant's in the same run.

``sim_lab_realtime_factor``: simulated / wall time of the whole 20 s run (5 s with
``--quick``) as ``run_built`` does it; ``sim_lab_rigid_realtime_factor``: the same
scenario with every plant effect off (the rigid plant; this run's baseline);
``sim_lab_substep_s``: the integration step the stiffest cable required (chosen
automatically); ``_cpu``: per CPU second of this process. ``pure_python_reference_s``:
the fixed pure-Python workload timed in this run, to compare machines.
"""

from __future__ import annotations

import json
import tempfile
import time
from pathlib import Path
from typing import Any

TOP_LEVEL = True


def _lab_file() -> Path:
    from importlib import resources

    return Path(str(resources.files("paradapt") / "scenarios" / "kamal_lab.yaml"))


def _timed(scn: Any, out: Path) -> tuple[float, float, dict, dict]:
    from paradapt.experiment import build, run_built

    b = build(scn)
    t0, c0 = time.perf_counter(), time.process_time()
    summary = run_built(b, out)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    info = json.loads((out / "run.json").read_text())
    return wall, cpu, summary, info


def run(quick: bool = False) -> dict[str, Any]:
    from benchmarks._reference import pure_python_reference_s
    from paradapt.effects import DEFAULTS
    from paradapt.scenario import load_scenario

    duration = 5.0 if quick else 20.0
    lab = load_scenario(path=_lab_file(), duration_s=duration)
    rigid = load_scenario(path=_lab_file(), duration_s=duration,
                          overrides=[f"plant.{k}={json.dumps(v)}" for k, v in DEFAULTS.items()]
                          + ["sensors.camera_latency_jitter_s=0"])
    with tempfile.TemporaryDirectory() as tmp:
        wall, cpu, summary, info = _timed(lab, Path(tmp) / "lab")
        wall_r, cpu_r, _, _ = _timed(rigid, Path(tmp) / "rigid")
    return {
        "sim_lab_realtime_factor": duration / wall,
        "sim_lab_realtime_factor_cpu": duration / cpu,
        "sim_lab_rigid_realtime_factor": duration / wall_r,
        "sim_lab_rigid_realtime_factor_cpu": duration / cpu_r,
        "sim_lab_substep_s": info["plant"].get("substep_s"),
        "sim_lab_duration_s": duration,
        "sim_lab_steady_rms_error_m": summary["steady_rms_error"],
        "pure_python_reference_s": pure_python_reference_s(),
    }
