"""Run one scenario end to end: build the robot, law, rig and loop; write the outputs.

Outputs in the run directory:

* ``summary.json`` — the keys of :data:`SUMMARY_KEYS` (SI units; lists per task axis),
  plus ``loop`` and ``bus`` (:func:`link_summary`) for runs over a firmware link.
  Errors are the *true* tracking error X − X_d where the backend knows the truth
  (simulation), else the estimated one.
* ``log.csv`` — the per-cycle log (:mod:`hal.runlog`), ``scenario.yaml`` — the
  scenario as run, and the PNG plots of :mod:`paradapt.plots`.
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from control.estimation import TaskEstimator
from control.laws import EffortConfig, Gains, Law, make_law
from control.metrics import tracking_metrics
from control.projection import box_about
from control.robots import get_robot
from control.robots.base import ParameterSet, RobotModel
from control.stability import check_conditions
from control.trajectories import make_trajectory
from hal.base import Rig
from hal.loop import ControlLoop, LockstepClock, LoopResult, log_columns
from hal.registry import open_rig
from hal.runlog import RunLog, read_log
from hal.supervisor import SafetyConfig, Supervisor
from paradapt.scenario import Scenario, ScenarioError

SUMMARY_KEYS = (
    "robot", "controller", "backend", "duration_s", "rate_hz", "seed", "rms_error",
    "steady_rms_error", "max_error", "steady_max_error", "itae", "tension_min_n",
    "tension_max_n", "saturations", "estimates", "initial_estimates", "true_parameters",
    "stability_conditions", "sensor_model", "faults", "wall_time_s",
)
#: what runs over a firmware link (``--backend can|serial``) add to :data:`SUMMARY_KEYS`;
#: the in-process ``sim`` backend keeps exactly SUMMARY_KEYS (no bus, no real-time
#: clock: its estimate between frames is in run.json and scenario.yaml)
LINK_SUMMARY_KEYS = ("loop", "bus")
LOOP_KEYS = ("rate_hz", "cycles", "overruns", "late_p50_s", "late_p99_s", "late_max_s",
             "estimate_between_frames")
BUS_KEYS = ("frames_sent", "frames_received", "errors")


@dataclass
class Built:
    """The pieces of one run, before it runs."""

    scenario: Scenario
    robot: RobotModel
    true: ParameterSet
    law: Law
    ref: tuple[list, list, list]
    n_cycles: int
    period_s: float
    supervisor: Supervisor
    x_home: np.ndarray


def initial_estimates(robot: RobotModel, true: ParameterSet,
                      errors: dict[str, float]) -> tuple[np.ndarray, np.ndarray]:
    """True parameters scaled by (1 + error).

    ``errors`` names parameters individually; ``default_kin`` / ``default_dyn`` apply to
    every kinematic / dynamic parameter not named (0 when absent).
    """
    names = robot.kin_names + robot.dyn_names
    unknown = sorted(set(errors) - set(names) - {"default_kin", "default_dyn"})
    if unknown:
        raise ScenarioError(f"initial_error names unknown parameter(s) {unknown}; "
                            f"{robot.name} has {list(names)} (or default_kin, default_dyn)")
    dk = errors.get("default_kin", 0.0)
    dd = errors.get("default_dyn", 0.0)
    kin = np.array([v * (1 + errors.get(k, dk)) for k, v in zip(robot.kin_names, true.kin,
                                                                  strict=True)])
    dyn = np.array([v * (1 + errors.get(k, dd)) for k, v in zip(robot.dyn_names, true.dyn,
                                                                  strict=True)])
    return kin, dyn


def build(scn: Scenario) -> Built:
    """Everything but the rig, validated (raises ScenarioError / ValueError)."""
    robot = get_robot(scn.robot)
    true = robot.true_parameters()
    k0, m0 = initial_estimates(robot, true, scn.initial_error)
    g = scn.law_gains()
    try:
        sizes = {"K1": robot.n, "K2": robot.n, "Gamma": len(robot.dyn_names),
                 "gamma_k": len(robot.kin_names)}
        vec = {k: _expand(g[k], n, f"gain_presets.{scn.gains}.{scn.controller}.{k}")
               for k, n in sizes.items()}
        gains = Gains(vec["K1"], vec["K2"], float(g["delta"]), float(g["rho"]), vec["Gamma"],
                      vec["gamma_k"])
        e = scn.effort
        top = float(np.max(robot.effort_max))
        unit = "N" if robot.actuator_kind == "cable" else "N·m"
        for key in ("limit_hi", "u_max"):
            if float(e[key]) > top:
                raise ScenarioError(f"effort.{key}={e[key]} exceeds the {robot.name} drive rating "
                                    f"{top:g} {unit}; allowed: <= {top:g}")
        if float(e["limit_lo"]) < float(np.min(robot.effort_min)):
            raise ScenarioError(f"effort.limit_lo={e['limit_lo']} is below what the actuators can "
                                f"apply ({float(np.min(robot.effort_min)):g} {unit}); allowed: >= "
                                f"{float(np.min(robot.effort_min)):g}")
        lo = tuple(max(float(e["limit_lo"]), float(v)) for v in robot.effort_min)
        hi = tuple(min(float(e["limit_hi"]), float(v)) for v in robot.effort_max)
        effort = EffortConfig(float(e["u_min"]), float(e["u_max"]), float(e["mu1"]),
                              float(e["mu2"]), lo, hi)
        law = make_law(scn.controller, robot, gains, effort, k0, m0,
                       box_about(k0, scn.projection), box_about(m0, scn.projection))
        law = _fast_equivalent(law, robot, gains, effort, k0, m0, scn.projection)
        period = 1.0 / scn.rate_hz
        n = int(round(scn.duration_s * scn.rate_hz))
        traj = make_trajectory(**scn.trajectory)
        if traj.n != robot.n:
            raise ValueError(f"trajectory has {traj.n} axes; {robot.name} has {robot.n}")
        ts = np.arange(n + 1) * period
        x, xd, xdd = traj.sample_many(ts)
        x_home = x[0]
        outside = [i for i in range(0, len(x), max(1, len(x) // 200)) if not robot.workspace_ok(x[i])]
        if outside:
            i = outside[0]
            raise ValueError(f"the trajectory leaves the {robot.name} workspace at t={ts[i]:.3f} s "
                             f"(X_d={x[i].round(4).tolist()})")
        sf = scn.safety
        rating = tuple(float(v) for v in robot.effort_max)
        margin = float(sf["workspace_margin"])
        ws_lo, ws_hi = robot.workspace_box(margin)
        sup = Supervisor(SafetyConfig(
            limit_lo=lo, limit_hi=hi, rating=rating,
            hold=tuple(min(max(float(sf["hold"]), a), b) for a, b in zip(lo, hi, strict=True)),
            encoder_stale_cycles=int(sf["encoder_stale_cycles"]),
            camera_stale_s=float(sf["camera_stale_s"]), workspace_lo=ws_lo, workspace_hi=ws_hi,
            max_error=float(sf["max_error"])))
    except (KeyError, TypeError, ValueError) as exc:
        raise ScenarioError(str(exc)) from exc
    return Built(scn, robot, true, law, (x.tolist(), xd.tolist(), xdd.tolist()), n, period,
                 sup, x_home)


def _fast_equivalent(law: Law, robot: RobotModel, gains: Gains, effort: EffortConfig,
                     k0: np.ndarray, m0: np.ndarray, projection: float) -> Law:
    """The same law by a faster step where one exists: the non-adaptive law (7) is
    Theorem 1's step with the adaptation off, so it takes Theorem 1's scalar step
    (``Theorem1Fast`` for the Kamal-ol-molk, 5x faster than the generic numpy one; equal to
    1e-9); a robot may offer a compiled step (``robot.fast_law``: ARAS-Diamond + numba)."""
    if law.name == "nominal":
        fast = make_law("theorem1", robot, gains, effort, k0, m0, box_about(k0, projection),
                        box_about(m0, projection))
        if type(fast).__name__ == "Theorem1Fast":
            fast.adaptive = False
            fast.name = "nominal"
            law = fast
    return getattr(robot, "fast_law", lambda lw: lw)(law)


def _expand(value: object, size: int, key: str) -> tuple[float, ...]:
    """A gain given as a number or a one-entry list applies to every axis / parameter."""
    vals = [value] if isinstance(value, int | float) else list(value)  # type: ignore[call-overload]
    if len(vals) == 1:
        vals = vals * size
    if len(vals) != size:
        raise ScenarioError(f"{key} has {len(vals)} entries; expected 1 or {size}")
    return tuple(float(v) for v in vals)


def open_backend(b: Built, backend_options: dict[str, Any] | None = None) -> Rig:
    """Build the rig of the scenario's backend (sim: lockstep plant with the true parameters)."""
    scn = b.scenario
    opts = dict(backend_options or {})
    if scn.backend == "sim":
        from sim_backend.rig import SimSpec  # the registry is the only runtime importer
        from sim_backend.sensors import EncoderModel

        s = scn.sensors
        spec = SimSpec(
            robot=b.robot, true_params=b.true, x0=b.x_home,
            encoder=EncoderModel(4 * int(s["encoder_ppr"]), float(s["drum_radius_m"]),
                                 b.robot.actuator_kind),
            camera={"rate_hz": float(s["camera_rate_hz"]), "noise_m": float(s["camera_noise_m"]),
                    "latency_s": float(s["camera_latency_s"]),
                    "dropout": float(s["camera_dropout"])},
            velocity_noise=float(s["velocity_noise"]), substep_s=scn.plant_substep_s,
            seed=scn.seed)
        opts.setdefault("tracker", scn.tracker if scn.tracker == "ideal" else "ideal")
        return open_rig("sim", spec=spec, **opts)
    return open_rig(scn.backend, built=b, **opts)


def stability_report(b: Built) -> dict[str, Any]:
    """Theorem 1's conditions for the scenario's gains (other laws: not applicable)."""
    if b.scenario.controller != "theorem1":
        return {"summary": f"not applicable to {b.scenario.controller}"}
    law = b.law
    bounds = b.robot.model_bounds(np.asarray(law.box_m[0]), np.asarray(law.box_m[1]))
    if not math.isfinite(bounds["lambda_min_M"]):
        return {"summary": f"not evaluated: {b.robot.name} provides no model bounds"}
    xd = np.asarray(b.ref[1])
    g = law.gains
    return check_conditions(K1=list(g.K1), K2=list(g.K2), rho=g.rho, delta=g.delta,
                            n=b.robot.n, kappa_xd=float(np.max(np.linalg.norm(xd, axis=1))),
                            **bounds)


def run_built(b: Built, out: Path, progress: Callable[..., None] | None = None,
              rig: Rig | None = None, clock: object | None = None) -> dict[str, Any]:
    """Run a built scenario into ``out`` and return the summary (also written)."""
    out.mkdir(parents=True, exist_ok=True)
    scn = b.scenario
    (out / "scenario.yaml").write_text(yaml.safe_dump(scn.to_dict(), sort_keys=False))
    rig = rig or open_backend(b)
    clock = clock or LockstepClock(rig, b.period_s)
    timing = bool(getattr(clock, "realtime", False))
    log = RunLog(out / "log.csv", log_columns(b.robot, b.law, timing=timing),
                 int_columns=("saturated", "feasible"))
    world: Any = rig.info.get("world")
    velocity = world.velocity if (b.law.uses_velocity and world is not None) else None
    if b.law.uses_velocity and velocity is None:
        log.close()
        raise ScenarioError(f"controller {scn.controller} needs a velocity sensor, which backend "
                            f"{scn.backend} does not have; use theorem1, nominal or pd")
    t0 = time.perf_counter()
    start = getattr(clock, "start", None) if timing else None
    if start is not None:
        # the real-time set-up (mlockall, a full gc) takes up to ~0.2 s with everything
        # imported: done before the drives are configured, so that it neither starves a
        # simulated firmware already running on the loop's CPU nor delays the enable
        start()
    try:
        rig.configure()
    except BaseException:  # Ctrl-C or SIGTERM during configure too: close what opened
        log.close()
        rig.shutdown()
        stop = getattr(clock, "stop", None)
        if stop is not None:
            stop()
        raise
    bus = rig.info.get("bus")
    link_stats = getattr(getattr(bus, "link", None), "stats", None)  # kept past shutdown
    loop = ControlLoop(rig, b.law, b.ref, b.period_s, b.supervisor,
                       TaskEstimator(b.robot, scn.estimator), b.x_home, log, clock,
                       velocity_fn=velocity, progress=progress)
    res = loop.run(b.n_cycles)
    wall = time.perf_counter() - t0
    summary = summarize(b, res, read_log(out / "log.csv"), wall, clock)
    loop_stats = clock.stats() if hasattr(clock, "stats") else {}  # type: ignore[attr-defined]
    link_dict = (dataclasses.asdict(link_stats)
                 if dataclasses.is_dataclass(link_stats) and not isinstance(link_stats, type)
                 else {})
    if bus is not None:
        summary.update(link_summary(b, res, loop_stats, link_dict))
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    fw = rig.info.get("firmware")
    info = {
        "estimator": scn.estimator,
        "clock": "realtime" if timing else "lockstep",
        "cycles": res.cycles,
        "safe_stop_cycles": res.stop_cycles,
        "loop": loop_stats,
        "link": link_dict,
        # the simulated firmware's own counters (frames, faults, the serial process's
        # longest silence from the host), when there is one
        "firmware": _firmware_stats(fw),
    }
    (out / "run.json").write_text(json.dumps(info, indent=2, default=str) + "\n")
    return summary


def _firmware_stats(holder: object) -> dict[str, Any]:
    if not isinstance(holder, dict):
        return {}
    st = holder.get("stats")
    out: dict[str, Any] = {}
    if dataclasses.is_dataclass(st) and not isinstance(st, type):
        out = dataclasses.asdict(st)
    elif isinstance(st, dict):
        out = dict(st)
    if "workqueue_note" in holder:  # the serial simulation's kernel work-queue routing
        out["kernel_workqueues"] = holder["workqueue_note"]
    return out


def link_summary(b: Built, res: LoopResult, loop_stats: dict[str, Any],
                 link: dict[str, Any]) -> dict[str, Any]:
    """The ``loop`` and ``bus`` sections of a run over a firmware link.

    ``loop``: rate, cycles run, ``overruns`` (periods skipped because a cycle ended
    after the next deadline, as ros2_control counts them; 0 in lockstep), lateness
    percentiles in s (None in lockstep, where nothing waits), and the estimate of X
    between camera frames (``zoh`` or ``encoders``). ``bus``: protocol frames sent and
    received by the host, and ``errors`` = send errors + undecodable frames + CAN error
    frames + serial CRC, framing and overrun errors.
    """
    from hal.rt import stat_s

    loop = {
        "rate_hz": b.scenario.rate_hz,
        "cycles": int(loop_stats.get("cycles", res.cycles)),
        "overruns": int(loop_stats.get("overruns", 0)),
        "late_p50_s": stat_s(loop_stats, "late_p50_us"),
        "late_p99_s": stat_s(loop_stats, "late_p99_us"),
        "late_max_s": stat_s(loop_stats, "late_max_us"),
        "estimate_between_frames": b.scenario.estimator,
    }
    errors = sum(int(link.get(k, 0)) for k in ("send_errors", "decode_errors", "error_frames",
                                                "crc_errors", "framing_errors", "overruns"))
    bus = {"frames_sent": int(link.get("frames_sent", 0)),
           "frames_received": int(link.get("frames_received", 0)), "errors": errors}
    return {"loop": {k: loop[k] for k in LOOP_KEYS}, "bus": {k: bus[k] for k in BUS_KEYS}}


def summarize(b: Built, res: LoopResult, log: dict[str, np.ndarray], wall: float,
              clock: object) -> dict[str, Any]:
    """The summary dict of :data:`SUMMARY_KEYS` from the loop result and the log."""
    robot, scn = b.robot, b.scenario
    unit = robot.task_unit
    t = log["t_s"]
    xd = np.column_stack([log[f"{a}_d_{unit}"] for a in robot.task_axes]) if len(t) else (
        np.zeros((0, robot.n)))
    xt = np.column_stack([log[f"{a}_true_{unit}"] for a in robot.task_axes]) if len(t) else xd
    err = xt - xd if len(t) and np.all(np.isfinite(xt)) else (
        np.column_stack([log[f"e_{a}_{unit}"] for a in robot.task_axes]) if len(t) else xd)
    met = tracking_metrics(t, err)
    eff = "n" if robot.actuator_kind == "cable" else "nm"
    u = np.column_stack([log[f"u{i + 1}_{eff}"] for i in range(robot.m)]) if len(t) else (
        np.zeros((0, robot.m)))
    st = res.state
    est = {}
    if st is not None:
        est = dict(zip(robot.kin_names + robot.dyn_names, [*st.theta_k, *st.theta_m],
                       strict=True))
    init = dict(zip(robot.kin_names + robot.dyn_names, [*b.law.theta_k0, *b.law.theta_m0],
                    strict=True))
    s = scn.sensors
    summary: dict[str, Any] = {
        "robot": robot.name, "controller": scn.controller, "backend": scn.backend,
        "duration_s": scn.duration_s, "rate_hz": scn.rate_hz, "seed": scn.seed,
        **met,
        "tension_min_n": u.min(axis=0).tolist() if len(u) else [],
        "tension_max_n": u.max(axis=0).tolist() if len(u) else [],
        "saturations": int(res.saturations),
        "estimates": {k: float(v) for k, v in est.items()},
        "initial_estimates": {k: float(v) for k, v in init.items()},
        "true_parameters": b.true.as_dict(robot),
        "stability_conditions": stability_report(b),
        "sensor_model": {"camera_rate_hz": float(s["camera_rate_hz"]),
                         "camera_noise_m": float(s["camera_noise_m"]),
                         "encoder_counts_per_rev": 4 * int(s["encoder_ppr"])},
        "faults": list(res.faults),
        "wall_time_s": wall,
    }
    return {k: summary[k] for k in SUMMARY_KEYS}
