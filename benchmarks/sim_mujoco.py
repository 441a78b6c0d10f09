"""Real-time factor of the lockstep simulation on the MuJoCo plant (``plant.engine:
mujoco``), beside the project's own plant in the same run.

The default Kamal-ol-molk scenario (20 s, 5 s with ``--quick``) and the default
ARAS-Diamond scenario (5 s, 2 s with ``--quick``), each once on the project's plant and
once on MuJoCo's, alternated in this process, so ``sim_mujoco_slowdown`` is a same-run
ratio. Wall time covers the whole run as ``run_built`` does it (plant, sensors,
estimator, law, supervisor, the CSV log, the summary); ``_cpu`` figures divide by this
process's CPU time instead (on a shared machine the wall time includes waiting for a
CPU). ``sim_mujoco_steady_rms_ratio``: per axis, the MuJoCo run's steady RMS error over
the own plant's (1 when the two plants agree). ``pure_python_reference_s``: a fixed
pure-Python workload timed in this run. Without MuJoCo installed the benchmark reports
``error`` with the install hint.

Open-loop agreement, same run: the tensions of the first 2 s of the own plant's
Kamal-ol-molk run replayed on both plants (``sim_mujoco_open_loop_max_difference_m``: the
largest position difference over the 2 s, m; ``..._actuator_m``: of the cable lengths q;
``sim_mujoco_open_loop_motion_m``: how far the replay moved the robot).
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path
from typing import Any

TOP_LEVEL = True


def _run(robot: str, engine: str, duration: float, out: Path) -> tuple[float, float, dict]:
    from paradapt.experiment import build, run_built
    from paradapt.scenario import load_scenario

    over = [f"plant.engine={engine}"]
    run_built(build(load_scenario(robot, duration_s=0.2, overrides=over)), out / "warm")
    scn = load_scenario(robot, duration_s=duration, overrides=over)
    t0, c0 = time.perf_counter(), time.process_time()
    summary = run_built(build(scn), out / "run")
    return time.perf_counter() - t0, time.process_time() - c0, summary


def open_loop_difference(robot: Any, x0: Any, efforts: Any, period_s: float,
                         substep_s: float) -> dict[str, float]:
    """Both plants driven by the same efforts: the largest task-coordinate and actuator
    differences, and the largest excursion from x0."""
    import numpy as np

    from sim_backend.engines import make_plant

    p = robot.true_parameters()
    own = make_plant(robot, p, x0, substep_s=substep_s, engine="paradapt")
    mjp = make_plant(robot, p, x0, substep_s=substep_s, engine="mujoco")
    dx = dq = moved = 0.0
    for u in efforts:
        own.set_efforts(u)
        mjp.set_efforts(u)
        own.advance(period_s)
        mjp.advance(period_s)
        dx = max(dx, float(np.max(np.abs(np.subtract(own.x, mjp.x)))))
        dq = max(dq, float(np.max(np.abs(np.subtract(own.actuator_tuple(), mjp.actuator_tuple())))))
        moved = max(moved, float(np.max(np.abs(np.subtract(own.x, x0)))))
    return {"x": dx, "q": dq, "moved": moved}


def run(quick: bool = False) -> dict[str, Any]:
    from benchmarks._reference import pure_python_reference_s
    from sim_backend.mujoco_plant import import_mujoco

    mj = import_mujoco()
    kamal_s = 5.0 if quick else 20.0
    diamond_s = 2.0 if quick else 5.0
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        w_own, c_own, s_own = _run("kamal", "paradapt", kamal_s, root / "own")
        from hal.runlog import read_log
        from paradapt.experiment import build
        from paradapt.scenario import load_scenario

        log = read_log(root / "own" / "run" / "log.csv")
        b = build(load_scenario("kamal"))
        efforts = list(zip(log["u1_n"][:2000], log["u2_n"][:2000], log["u3_n"][:2000],
                           strict=True))
        ol = open_loop_difference(b.robot, b.x_home, efforts, b.period_s,
                                  b.scenario.plant_substep_s)
        w_mj, c_mj, s_mj = _run("kamal", "mujoco", kamal_s, root / "mj")
        w_down, c_down, _ = _run("diamond", "paradapt", diamond_s, root / "down")
        w_dmj, c_dmj, s_dmj = _run("diamond", "mujoco", diamond_s, root / "dmj")
    return {
        "sim_realtime_factor_mujoco": kamal_s / w_mj,
        "sim_realtime_factor_mujoco_cpu": kamal_s / c_mj,
        "sim_realtime_factor_mujoco_own_plant_same_run": kamal_s / w_own,
        "sim_realtime_factor_mujoco_own_plant_same_run_cpu": kamal_s / c_own,
        "sim_mujoco_slowdown": w_mj / w_own,
        "sim_mujoco_duration_s": kamal_s,
        "sim_mujoco_steady_rms_error_m": s_mj["steady_rms_error"],
        "sim_mujoco_steady_rms_ratio": [a / b for a, b in zip(s_mj["steady_rms_error"],
                                                              s_own["steady_rms_error"],
                                                              strict=True)],
        "sim_mujoco_open_loop_max_difference_m": ol["x"],
        "sim_mujoco_open_loop_max_difference_actuator_m": ol["q"],
        "sim_mujoco_open_loop_motion_m": ol["moved"],
        "sim_realtime_factor_diamond_mujoco": diamond_s / w_dmj,
        "sim_realtime_factor_diamond_mujoco_cpu": diamond_s / c_dmj,
        "sim_realtime_factor_diamond_mujoco_own_plant_same_run": diamond_s / w_down,
        "sim_diamond_mujoco_duration_s": diamond_s,
        "sim_diamond_mujoco_steady_rms_error_rad": s_dmj["steady_rms_error"],
        "mujoco_version": mj.__version__,
        "pure_python_reference_s": pure_python_reference_s(),
    }
