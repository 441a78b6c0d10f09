"""Real-time factor of the simulator on the MuJoCo plant with the lab preset's plant
effects on (``paradapt run --scenario paradapt/scenarios/kamal_lab.yaml --set
plant.engine=mujoco``: winch slide joints with elastic tendons, their friction, the
torque lag and quantisation, end-effector friction, wrenches, a payload change), beside
the same scenario on the own plant in the same run.

``sim_mujoco_lab_realtime_factor``: simulated / wall time of the whole 20 s run (5 s with
``--quick``) as ``run_built`` does it, after a 0.2 s warm-up run;
``sim_mujoco_lab_own_plant_realtime_factor``: the lab preset on the own plant, alternated
in this process, so ``sim_mujoco_lab_slowdown`` (MuJoCo's wall time over the own plant's)
is a same-run ratio; ``_cpu``: per CPU second of this process.
``sim_mujoco_lab_steady_rms_ratio``: per axis, MuJoCo's steady RMS error over the own
plant's; ``sim_mujoco_lab_open_loop_max_difference_m``: the largest position difference
when the first 2 s of the own run's tensions are replayed open loop on both plants (the
encoders: ``..._actuator_m``). ``pure_python_reference_s``: the fixed pure-Python workload
timed in this run, to compare machines.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path
from typing import Any

TOP_LEVEL = True


def _timed(engine: str, duration: float, out: Path) -> tuple[float, float, dict, Any]:
    from benchmarks.sim_lab import _lab_file
    from paradapt.experiment import build, run_built
    from paradapt.scenario import load_scenario

    over = [f"plant.engine={engine}"]
    run_built(build(load_scenario(path=_lab_file(), duration_s=0.2, overrides=over)),
              out / "warm")
    b = build(load_scenario(path=_lab_file(), duration_s=duration, overrides=over))
    t0, c0 = time.perf_counter(), time.process_time()
    summary = run_built(b, out / "run")
    return time.perf_counter() - t0, time.process_time() - c0, summary, b


def _replay(b: Any, log_path: Path, seconds: float = 2.0) -> dict[str, float]:
    import numpy as np

    from hal.runlog import read_log
    from paradapt.experiment import holding_efforts, plant_effects
    from sim_backend.engines import make_plant

    log = read_log(log_path)
    rows = int(round(seconds / b.period_s))
    efforts = np.column_stack([log[f"u{i}_n"][:rows] for i in (1, 2, 3)])
    eff, u0 = plant_effects(b), holding_efforts(b)
    own, mjp = (make_plant(b.plant_robot, b.plant_params, b.x_home,
                           substep_s=b.scenario.plant_substep_s, engine=e, effects=eff,
                           initial_efforts=u0) for e in ("paradapt", "mujoco"))
    dx = dq = 0.0
    for u in efforts:
        for p in (own, mjp):
            p.set_efforts(u)
            p.advance(b.period_s)
        dx = max(dx, float(np.max(np.abs(np.subtract(own.x, mjp.x)))))
        dq = max(dq, float(np.max(np.abs(np.subtract(own.actuator_tuple(), mjp.actuator_tuple())))))
    return {"x": dx, "q": dq, "substep_s": float(mjp.substep_s)}


def run(quick: bool = False) -> dict[str, Any]:
    from benchmarks._reference import pure_python_reference_s
    from sim_backend.mujoco_plant import import_mujoco

    mj = import_mujoco()
    duration = 5.0 if quick else 20.0
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        w_own, c_own, s_own, b_own = _timed("paradapt", duration, root / "own")
        w_mj, c_mj, s_mj, _ = _timed("mujoco", duration, root / "mj")
        ol = _replay(b_own, root / "own" / "run" / "log.csv")
    return {
        "sim_mujoco_lab_realtime_factor": duration / w_mj,
        "sim_mujoco_lab_realtime_factor_cpu": duration / c_mj,
        "sim_mujoco_lab_own_plant_realtime_factor": duration / w_own,
        "sim_mujoco_lab_own_plant_realtime_factor_cpu": duration / c_own,
        "sim_mujoco_lab_slowdown": w_mj / w_own,
        "sim_mujoco_lab_duration_s": duration,
        "sim_mujoco_lab_substep_s": ol["substep_s"],
        "sim_mujoco_lab_steady_rms_error_m": s_mj["steady_rms_error"],
        "sim_mujoco_lab_own_plant_steady_rms_error_m": s_own["steady_rms_error"],
        "sim_mujoco_lab_steady_rms_ratio": [a / b for a, b in zip(s_mj["steady_rms_error"],
                                                                  s_own["steady_rms_error"],
                                                                  strict=True)],
        "sim_mujoco_lab_open_loop_max_difference_m": ol["x"],
        "sim_mujoco_lab_open_loop_max_difference_actuator_m": ol["q"],
        "sim_mujoco_lab_mujoco_version": mj.__version__,
        "pure_python_reference_s": pure_python_reference_s(),
    }
