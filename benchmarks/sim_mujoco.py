"""Real-time factor of the lockstep simulation on the MuJoCo plant (``plant.engine:
mujoco``), beside the project's own plant in the same run.

The default Kamal-ol-molk scenario (20 s, 5 s with ``--quick``) and the default
ARAS-Diamond scenario on its published set (``as_built.mode=none``: its as-built draw moves
each lumped dynamic parameter on its own, which need not be a rigid body MuJoCo can
build; 5 s, 2 s with ``--quick``), each once on the project's plant and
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
``sim_mujoco_open_loop_motion_m``: how far the replay moved the robot). The same for the
shipped spatial robot ``spatial8`` (2 s of the tensions that hold it at home plus a
0.5 N sinusoid per cable, 0.5–3 Hz: open loop it drifts and turns, which is the point:
``..._spatial8_rotation_rad`` is the largest angle between the two plants' platform
orientations) and for the ARAS-Diamond (0.3 s of the holding torques plus 0.05 N·m
sinusoids; it falls away from the pose open loop, so not longer), with the loop-closure
error MuJoCo's soft constraint leaves (``sim_diamond_mujoco_closure_error_max_m``).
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
    if robot == "diamond":  # its as-built draw moves each lumped dynamic parameter on its
        over.append("as_built.mode=none")  # own, which need not be a body MuJoCo can build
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
    d = 3 if getattr(robot, "kind", "") == "xyz" else robot.n
    r0 = getattr(robot, "_r0", None)
    dx = dq = moved = rot = closure = 0.0
    for u in efforts:
        own.set_efforts(u)
        mjp.set_efforts(u)
        own.advance(period_s)
        mjp.advance(period_s)
        dx = max(dx, float(np.max(np.abs(np.subtract(own.x[:d], mjp.x[:d])))))
        if d < robot.n:  # the angle between the orientations (φ itself may wrap at π)
            from control.robots.described import expm_so3

            ra = expm_so3(np.asarray(own.x[3:])) @ r0
            rb = expm_so3(np.asarray(mjp.x[3:])) @ r0
            rot = max(rot, float(np.arccos(np.clip((np.trace(ra.T @ rb) - 1.0) / 2.0, -1, 1))))
        if hasattr(mjp, "closure_error_m"):
            closure = max(closure, mjp.closure_error_m())
        dq = max(dq, float(np.max(np.abs(np.subtract(own.actuator_tuple(), mjp.actuator_tuple())))))
        moved = max(moved, float(np.max(np.abs(np.subtract(own.x[:d], np.asarray(x0)[:d])))))
    return {"x": dx, "q": dq, "moved": moved, "rot": rot, "closure": closure}


def _holding_plus_sines(robot: Any, x0: Any, seconds: float, amp: float, freqs: Any) -> list:
    """The efforts that hold ``robot`` at rest at x0, plus a sinusoid per actuator."""
    import numpy as np

    p = robot.true_parameters()
    zero = np.zeros(robot.n)
    if robot.actuator_kind == "cable":
        jt = robot.jacobian_t(x0, robot.actuator_positions(x0, p), p.kin)
        g = robot.dyn_regressor(x0, zero, zero, zero) @ p.dyn
        u0, _ = robot.distribute_effort(jt, g, float(robot.effort_min.max()),
                                        float(robot.effort_max.min()), 0.9, 0.1)
    else:
        from control.robots.diamond import inverse_dynamics

        u0 = inverse_dynamics(x0, zero, zero, params="published")
    t = np.arange(int(round(seconds * 1000)))[:, None] * 1e-3
    return list(np.asarray(u0)[None, :] + amp * np.sin(2 * np.pi * np.asarray(freqs)[None, :] * t))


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
        import math
        from importlib import resources

        import numpy as np

        from control.robots import get_robot
        from paradapt.robotfile import load_robot

        sp = load_robot(Path(str(resources.files("paradapt") / "robots" / "spatial8.yaml")))
        ol_sp = open_loop_difference(sp, sp.home, _holding_plus_sines(
            sp, sp.home, 2.0, 0.5, 0.5 + 0.37 * np.arange(sp.m)), 1e-3, 5e-4)
        dia = get_robot("diamond")
        xd = np.array([math.pi / 2, math.pi / 3])
        ol_d = open_loop_difference(dia, xd, _holding_plus_sines(dia, xd, 0.3, 0.05, [0.7, 1.1]),
                                    1e-3, 2.5e-4)
        w_down, c_down, s_down = _run("diamond", "paradapt", diamond_s, root / "down")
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
        "sim_mujoco_open_loop_spatial8_max_difference_m": ol_sp["x"],
        "sim_mujoco_open_loop_spatial8_max_difference_actuator_m": ol_sp["q"],
        "sim_mujoco_open_loop_spatial8_rotation_rad": ol_sp["rot"],
        "sim_mujoco_open_loop_spatial8_motion_m": ol_sp["moved"],
        "sim_diamond_mujoco_open_loop_max_difference_rad": ol_d["x"],
        "sim_diamond_mujoco_open_loop_motion_rad": ol_d["moved"],
        "sim_diamond_mujoco_closure_error_max_m": ol_d["closure"],
        "sim_realtime_factor_diamond_mujoco": diamond_s / w_dmj,
        "sim_realtime_factor_diamond_mujoco_cpu": diamond_s / c_dmj,
        "sim_realtime_factor_diamond_mujoco_own_plant_same_run": diamond_s / w_down,
        "sim_diamond_mujoco_duration_s": diamond_s,
        "sim_diamond_mujoco_steady_rms_error_rad": s_dmj["steady_rms_error"],
        "sim_diamond_mujoco_steady_rms_ratio": [a / b for a, b in zip(s_dmj["steady_rms_error"],
                                                                      s_down["steady_rms_error"],
                                                                      strict=True)],
        "mujoco_version": mj.__version__,
        "pure_python_reference_s": pure_python_reference_s(),
    }
