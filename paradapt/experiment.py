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
import os
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from control.composite import Composite
from control.estimation import TaskEstimator
from control.laws import AdaptConfig, EffortConfig, Gains, Law, make_law
from control.metrics import StreamingMetrics, tracking_metrics
from control.robots import get_robot
from control.robots.base import ParameterSet, RobotModel
from control.stability import adaptation_lag_condition, check_conditions
from control.startup import kinematic_identifier, ramp_in
from control.trajectories import make_trajectory
from hal.base import Rig
from hal.logcolumns import axis_unit
from hal.loop import ControlLoop, LockstepClock, LoopResult, log_columns
from hal.registry import open_rig, register_backend
from hal.runlog import RunLog
from hal.supervisor import SafetyConfig, Supervisor
from paradapt import friction as _friction
from paradapt.asbuilt import AsBuilt, plant_parameters
from paradapt.asbuilt import draw as draw_as_built
from paradapt.estimates import initial_estimates, projection_boxes  # noqa: F401  (API)
from paradapt.scenario import Scenario, ScenarioError

# the rigs this application composes, by name (the HAL registers none itself)
register_backend("sim", "sim_backend.rig:open_sim_rig")
register_backend("can", "paradapt.backends:compose_can_rig")
register_backend("serial", "paradapt.backends:compose_serial_rig")
register_backend("cia402", "paradapt.rig_cia402:compose_cia402_rig")
register_backend("odrive", "paradapt.rig_odrive:compose_odrive_rig")

SUMMARY_KEYS = (
    "robot", "controller", "backend", "duration_s", "rate_hz", "seed", "rms_error",
    "steady_rms_error", "max_error", "steady_max_error", "itae", "tension_min_n",
    "tension_max_n", "saturations", "estimates", "initial_estimates", "true_parameters",
    "stability_conditions", "sensor_model", "faults", "wall_time_s", "stop", "deviation",
    "home_length_errors_m", "friction",
)
#: how long the simulated plant runs on after a safe stop to measure how far the
#: platform drops (``summary.json`` → ``stop.platform_drop_m``), s
STOP_OBSERVE_S = 2.0
#: a drop beyond this ends the run-on early: the platform fell, m
FALL_M = 1.0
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
    #: the simulated robot as built (:mod:`paradapt.asbuilt`): the plant's model and
    #: parameters, the deviation drawn, the home lengths the encoders are homed to
    as_built: AsBuilt | None = None

    @property
    def plant_robot(self) -> RobotModel:
        """The model the simulated plant integrates (the robot as built)."""
        return self.as_built.plant_robot if self.as_built is not None else self.robot

    @property
    def plant_params(self) -> ParameterSet:
        """The parameters the simulated plant integrates :attr:`plant_robot` with."""
        return plant_parameters(self.as_built) if self.as_built is not None else self.true

    @property
    def effects(self) -> Any:
        """The plant effects of the scenario (:func:`plant_effects`; None: the rigid plant)."""
        return plant_effects(self)

    @property
    def initial_efforts(self) -> list[float]:
        """The efforts a plant with drive trains starts in equilibrium with."""
        return holding_efforts(self)

    @property
    def q_home(self) -> np.ndarray:
        """The actuator positions the encoders are homed to (measured, m or rad)."""
        if self.as_built is not None:
            return self.as_built.home_measured_m
        return np.asarray(self.robot.actuator_positions(self.x_home, self.true), dtype=float)


def build(scn: Scenario) -> Built:
    """Everything but the rig, validated (raises ScenarioError / ValueError)."""
    robot = _robot_of(scn)
    # the estimates start at the nominal values (plus initial_error); the plant's truth
    # is the robot as built, drawn below once the homing pose is known
    k0, m0 = initial_estimates(robot, robot.nominal_parameters(), scn.initial_error)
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
        nom = robot.nominal_parameters()
        box_k, box_m = projection_boxes(robot, nom, scn.projection, k0, m0)
        smooth = scn.startup["mode"] == "smooth"
        adapt = AdaptConfig(
            on_saturation=str(scn.adaptation["on_saturation"]),
            hold_after_clip_s=float(scn.adaptation["hold_after_clip_s"]),
            leakage_per_s=float(scn.adaptation["leakage_per_s"]),
            max_condition=float(scn.safety["max_condition"]),
            identify=(kinematic_identifier(robot)
                      if smooth and scn.startup["identify_kinematics"] else None))
        fr = _friction.terms(scn.friction, scn.controller, robot.m, robot.n)
        law = make_law(scn.controller, robot, gains, effort, k0, m0, box_k, box_m,
                       adapt=adapt, theta_k_nom=nom.kin, theta_m_nom=nom.dyn, friction=fr)
        if fr is None:  # with friction terms make_law has chosen the step (scalar or numpy)
            law = _fast_equivalent(law, robot, gains, effort, k0, m0, box_k, box_m, adapt, nom)
        law = _with_composite(law, scn)
        period = 1.0 / scn.rate_hz
        n = int(round(scn.duration_s * scn.rate_hz))
        traj = make_trajectory(**scn.trajectory)
        if traj.n != robot.n:
            raise ValueError(f"trajectory has {traj.n} axes; {robot.name} has {robot.n}")
        ts = np.arange(n + 1) * period
        if smooth:
            x, xd, xdd = ramp_in(traj.sample_many, ts, float(scn.startup["hold_s"]),
                                 float(scn.startup["ramp_s"]))
        else:
            x, xd, xdd = traj.sample_many(ts)
        x_home = x[0]
        ab = draw_as_built(robot, scn.as_built, scn.sensors, scn.seed, x_home)
        true = ab.true
        outside = [i for i in range(0, len(x), max(1, len(x) // 200)) if not robot.workspace_ok(x[i])]
        if outside:
            i = outside[0]
            raise ValueError(f"the trajectory leaves the {robot.name} workspace at t={ts[i]:.3f} s "
                             f"(X_d={x[i].round(4).tolist()})")
        if hasattr(robot, "distribute_effort"):
            _check_feasible_trajectory(robot, scn, law, ts, x, xd, xdd, true)
        _check_disturbance(robot, scn)
        _effects_of(scn, robot)  # the plant section, checked against the robot
        sf = scn.safety
        rating = tuple(float(v) for v in robot.effort_max)
        margin = float(sf["workspace_margin"])
        ws_lo, ws_hi = robot.workspace_box(margin)
        hold, statics, brake_cycles, slack = _stop_settings(robot, scn, lo, hi, x_home, period)
        sup = Supervisor(SafetyConfig(
            limit_lo=lo, limit_hi=hi, rating=rating,
            hold=hold,
            encoder_stale_cycles=int(sf["encoder_stale_cycles"]),
            camera_stale_s=float(sf["camera_stale_s"]), workspace_lo=ws_lo, workspace_hi=ws_hi,
            max_error=_per_axis_kind(robot, sf, "max_error"),
            max_condition=float(sf["max_condition"]),
            infeasible_cycles=int(sf.get("infeasible_cycles", 0)),
            axis_units=robot.axis_units(), saturated_cycles=int(sf["saturated_cycles"]),
            home_pose=tuple(float(v) for v in x_home),
            start_tolerance=_per_axis_kind(robot, sf, "start_tolerance"),
            hold_statics=statics, brake_cycles=brake_cycles, slack_n=slack))
    except (KeyError, TypeError, ValueError) as exc:
        raise ScenarioError(str(exc)) from exc
    built = Built(scn, robot, true, law, (x.tolist(), xd.tolist(), xdd.tolist()), n, period,
                  sup, x_home, ab)
    _refuse_a_plant_mujoco_cannot_build(built)
    return built


def _refuse_a_plant_mujoco_cannot_build(b: Built) -> None:
    """On ``plant.engine: mujoco``, build the plant the rig will build (a MuJoCo model
    compiles in milliseconds; nothing is run), so that what MuJoCo refuses — an effect it
    does not model, an as-built ARAS-Diamond whose links no rigid body has — is refused
    here with the reason (exit 2), before any rig is made, for every command that builds
    a scenario (run, compare, sweeps, margins)."""
    from sim_backend.engines import engine_of, make_plant

    if engine_of(b.scenario) != "mujoco":
        return
    try:
        make_plant(b.plant_robot, b.plant_params, b.x_home,
                   substep_s=b.scenario.plant_substep_s, engine="mujoco", effects=b.effects,
                   initial_efforts=b.initial_efforts)
    except (ValueError, NotImplementedError) as exc:
        raise ScenarioError(f"plant.engine=mujoco: {exc}") from None


def _stop_settings(robot: RobotModel, scn: Scenario, lo: tuple[float, ...],
                   hi: tuple[float, ...], x_home: np.ndarray, period_s: float) -> tuple[
                       tuple[float, ...], Any, int, tuple[float, ...]]:
    """The safe stop's settings from ``safety``: (hold at the homing pose, the statics
    function of the stop or None, brake cycles, slack thresholds).

    ``safety.hold: statics`` (described cable robots): the hold is the tension
    distribution of the platform's weight at the last estimated pose with the current
    estimates, in [limit_lo, limit_hi], at the law's preferred level (μ2/(μ1+μ2)); at the
    homing pose with the nominal model it is also the tension the drives are enabled at.
    ``safety.brakes``: the stop commands the holding brakes and keeps the hold for
    ceil(``brake_engage_s`` / period) + 1 periods before it disables. ``safety.slack_n`` >
    0: a measured tension below it faults (per actuator, capped at limit_lo)."""
    sf = scn.safety
    e = scn.effort
    statics = None
    if sf["hold"] == "statics":
        fn = getattr(robot, "holding_tensions", None)
        if fn is None:
            raise ScenarioError(f"safety.hold=statics needs a described cable robot (a robot "
                                f"file); {robot.name} takes a number of N or N·m")
        level = float(e["mu2"]) / (float(e["mu1"]) + float(e["mu2"]))
        lo_a, hi_a = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)

        def statics(x: Any, theta_k: Any, theta_m: Any) -> list[float]:
            u, _ = fn(np.asarray(x, dtype=float),
                      ParameterSet(np.asarray(theta_k), np.asarray(theta_m)), lo_a, hi_a, level)
            return [float(v) for v in u]

        nom = robot.nominal_parameters()
        hold = tuple(statics(x_home, nom.kin, nom.dyn))
    else:
        hold = tuple(min(max(float(sf["hold"]), a), b) for a, b in zip(lo, hi, strict=True))
    brake_cycles = 0
    if sf.get("brakes", False):
        brake_cycles = int(math.ceil(float(sf.get("brake_engage_s", 0.03)) / period_s - 1e-9)) + 1
        if brake_cycles > 1000:
            raise ScenarioError(f"safety.brake_engage_s={sf['brake_engage_s']} s is "
                                f"{brake_cycles} control periods; allowed: <= 1000")
    slack_v = float(sf.get("slack_n", 0.0))
    slack: tuple[float, ...] = ()
    if slack_v > 0:
        if slack_v > min(lo) + 1e-12:
            raise ScenarioError(f"safety.slack_n={slack_v:g} N is above effort.limit_lo="
                                f"{min(lo):g} N: every commanded tension would count as slack; "
                                f"allowed: [0, {min(lo):g}] N")
        slack = tuple(slack_v for _ in lo)
    return hold, statics, brake_cycles, slack


def _per_axis_kind(robot: RobotModel, safety: dict, key: str) -> tuple[float, ...]:
    """``safety.<key>_m`` on the position axes and ``safety.<key>_rad`` on the orientation
    axes of ``robot`` (:meth:`RobotModel.axis_units`), one value per axis."""
    return tuple(float(safety[f"{key}_{unit}"]) for unit in robot.axis_units())


def _robot_of(scn: Scenario) -> RobotModel:
    """The scenario's robot: a registered name, or a description file (described robot)."""
    from paradapt.robotfile import is_robot_file, load_robot

    if is_robot_file(scn.robot):
        return load_robot(scn.robot)
    return get_robot(scn.robot)


def _check_feasible_trajectory(robot: RobotModel, scn: Scenario, law: Law, ts: np.ndarray,
                               x: np.ndarray, xd: np.ndarray, xdd: np.ndarray,
                               true: ParameterSet | None = None) -> None:
    """Refuse a trajectory whose desired motion leaves the wrench-feasible set (tensions in
    [u_min, u_max]) under the nominal model or at a corner of the uncertainty box (the
    projection boxes; all corners up to 32, else both extreme corners and 30 seeded
    random ones), naming the first time and pose (every 10th sample — at most 500 of
    them — and the last). Ĵᵀ is formed as the law forms it, from the cable lengths the
    encoders will read (the simulated plant's geometry) and each set's anchors."""
    from control.workspace import box_corners, first_infeasible

    nom = robot.nominal_parameters()
    sets = {"nominal model": nom,
            "initial estimates": ParameterSet(np.asarray(law.theta_k0), np.asarray(law.theta_m0))}
    lo = np.concatenate([law.box_k[0], law.box_m[0]])
    hi = np.concatenate([law.box_k[1], law.box_m[1]])
    nk = len(law.box_k[0])
    for i, c in enumerate(box_corners(lo, hi, 32, seed=scn.seed)):
        sets[f"uncertainty-box corner {i + 1}"] = ParameterSet(c[:nk], c[nk:])
    e = scn.effort
    # each cable's own rating where the robot has one (described robots), as the law
    # takes min(rating_i, u_max)
    u_hi = np.full(robot.m, float(e["u_max"]))
    rated = getattr(robot, "effort_max", None)
    if rated is not None and len(rated) == robot.m:
        u_hi = np.minimum(np.asarray(rated, dtype=float), u_hi)
    bad = first_infeasible(robot, ts, x, xd, xdd, sets, np.full(robot.m, float(e["u_min"])),
                           u_hi, stride=max(10, len(ts) // 500),
                           measured=true if true is not None else robot.true_parameters())
    if bad is not None:
        limits = (f"[{e['u_min']}, {e['u_max']}] N" if np.all(u_hi == float(e["u_max"])) else
                  f"[{e['u_min']} N, each cable's rating up to {e['u_max']} N]")
        raise ScenarioError(
            f"the trajectory leaves the wrench-feasible set at t={bad.t_s:.3f} s "
            f"(X_d={[round(v, 4) for v in bad.x]}) under the {bad.which}: no tensions in "
            f"{limits} realise its motion; shrink the trajectory or see `paradapt workspace`")


def _check_disturbance(robot: RobotModel, scn: Scenario) -> None:
    """``disturbance`` (optional): {t_s: s >= 0, wrench: n numbers}, sim backend and
    described robots only (their plant takes an external generalised force)."""
    dist = scn.disturbance
    if not dist:
        return
    if not isinstance(dist, dict) or set(dist) != {"t_s", "wrench"}:
        raise ScenarioError(f"disturbance={dist!r} must be {{t_s: s, wrench: [{robot.n} values]}}")
    if scn.backend != "sim" or not hasattr(robot, "distribute_effort"):
        raise ScenarioError("disturbance is for the sim backend with a described robot "
                            f"(robot={scn.robot!r}, backend={scn.backend!r})")
    t_s, wrench = dist["t_s"], dist["wrench"]
    if not isinstance(t_s, int | float) or not 0 <= t_s <= scn.duration_s:
        raise ScenarioError(f"disturbance.t_s={t_s!r} out of range: allowed [0, "
                            f"{scn.duration_s:g}] s")
    if (not isinstance(wrench, list) or len(wrench) != robot.n
            or not all(isinstance(v, int | float) and math.isfinite(v) for v in wrench)):
        raise ScenarioError(f"disturbance.wrench={wrench!r} must be {robot.n} finite numbers "
                            f"(N, N·m on {', '.join(robot.task_axes)})")


def _with_composite(law: Law, scn: Scenario) -> Law:
    """The law plus the composite corrective term for elastic cables when
    ``composite.gain_n_s_per_m`` > 0 (:mod:`control.composite`); else the law itself, so a
    run with the term off is the rigid law's, bit for bit."""
    gain = float(scn.composite["gain_n_s_per_m"])
    if gain <= 0.0:
        return law
    try:
        return Composite(law, gain, float(scn.composite["rate_bandwidth_hz"]),  # type: ignore[return-value]
                         str(scn.composite["kinematic_rate"]))
    except ValueError as exc:
        raise ScenarioError(f"composite.gain_n_s_per_m={gain:g}: {exc}; allowed: 0 "
                            "(off) on a robot without cables") from None


def _fast_equivalent(law: Law, robot: RobotModel, gains: Gains, effort: EffortConfig,
                     k0: np.ndarray, m0: np.ndarray, box_k: Any, box_m: Any,
                     adapt: AdaptConfig, nom: ParameterSet) -> Law:
    """The same law by a faster step where one exists: the non-adaptive law (7) is
    Theorem 1's step with the adaptation off, so it takes Theorem 1's scalar step
    (``Theorem1Fast`` for the Kamal-ol-molk, 5x faster than the generic numpy one; equal to
    1e-9); a robot may offer a compiled step (``robot.fast_law``: ARAS-Diamond + numba)."""
    if law.name == "nominal":
        fast = make_law("theorem1", robot, gains, effort, k0, m0, box_k, box_m, adapt=adapt,
                        theta_k_nom=nom.kin, theta_m_nom=nom.dyn)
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
        from sim_backend.engines import engine_of
        from sim_backend.rig import SimSpec, reversed_drives  # the registry is the only runtime importer
        from sim_backend.sensors import EncoderModel

        s = scn.sensors
        spec = SimSpec(
            robot=b.plant_robot, true_params=b.plant_params, x0=b.x_home,
            encoder=EncoderModel(4 * int(s["encoder_ppr"]), float(s["drum_radius_m"]),
                                 b.robot.actuator_kind),
            camera={"rate_hz": float(s["camera_rate_hz"]), "noise_m": float(s["camera_noise_m"]),
                    "latency_s": float(s["camera_latency_s"]),
                    "dropout": float(s["camera_dropout"]),
                    "latency_jitter_s": float(s.get("camera_latency_jitter_s", 0.0))},
            velocity_noise=float(s["velocity_noise"]), substep_s=scn.plant_substep_s,
            seed=scn.seed, reversed_drives=reversed_drives(b, b.robot.m), engine=engine_of(scn),
            q_home_measured=b.q_home, effects=plant_effects(b), initial_efforts=holding_efforts(b))
        opts.setdefault("tracker", scn.tracker if scn.tracker == "ideal" else "ideal")
        rig = open_rig("sim", spec=spec, **opts)
        dist = scn.disturbance
        if dist:
            wrench = [float(v) for v in dist["wrench"]]  # checked by build()
            world: Any = rig.info["world"]
            world.plant.schedule_wrench(float(dist["t_s"]), wrench)
        return rig
    return open_rig(scn.backend, built=b, **opts)


def plant_effects(b: Built) -> Any:
    """The scenario's plant effects (:mod:`paradapt.effects`) for the simulated plant, or
    None when every one is off (the rigid plant, as before)."""
    return _effects_of(b.scenario, b.robot)


def _effects_of(scn: Scenario, robot: RobotModel) -> Any:
    """:func:`plant_effects` from the scenario and the robot (ScenarioError when bad)."""
    from paradapt.effects import normalise, to_effects

    try:
        sec = normalise(scn.plant, scn.sensors, robot.n)
    except ValueError as exc:
        raise ScenarioError(str(exc)) from None
    if robot.actuator_kind != "cable" and (sec["cable_ea_n"] or sec["drum_inertia_kgm2"]):
        raise ScenarioError(f"plant.cable_ea_n / plant.drum_inertia_kgm2 are for cable robots; "
                            f"{robot.name} has revolute joints (its drive trains: drive_coulomb, "
                            "drive_viscous, torque_bandwidth_hz, torque_step)")
    if sec["payload"]["mass_kg"] and robot.name == "diamond":
        raise ScenarioError("plant.payload.mass_kg is not modelled for the ARAS-Diamond "
                            "(its end effector's mass is inside the links' 38 parameters)")
    radius = getattr(robot, "drum_radius_m", None)
    r = float(np.max(radius)) if radius is not None else float(scn.sensors["drum_radius_m"])
    eff = to_effects(sec, r, scn.seed)
    # an effect the MuJoCo plant does not model is refused by build(), which builds that
    # plant (_refuse_a_plant_mujoco_cannot_build)
    return eff if eff.any else None


def holding_efforts(b: Built) -> list[float]:
    """The efforts the law commands at the homing pose at rest (nominal model): what the
    plant with drive trains starts in equilibrium with (cables pre-stretched by them)."""
    robot, law = b.robot, b.law
    nom = robot.nominal_parameters()
    x = np.asarray(b.x_home, dtype=float)
    zero = np.zeros(robot.n)
    try:
        y0, yk = robot.jt_terms(x, b.q_home)
        jt = y0 + np.tensordot(nom.kin, yk, axes=1)
        ym = robot.dyn_regressor(x, zero, zero, zero)
        u, _, _, _ = law._effort(jt, ym @ nom.dyn)
    except (ValueError, np.linalg.LinAlgError, AttributeError):
        return [0.0] * robot.m
    return [float(v) for v in u]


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
    out = check_conditions(K1=list(g.K1), K2=list(g.K2), rho=g.rho, delta=g.delta,
                           n=b.robot.n, kappa_xd=float(np.max(np.linalg.norm(xd, axis=1))),
                           **bounds)
    try:
        out["(lag)"] = adaptation_lag_condition(K1=list(g.K1), rho=g.rho, delta=g.delta,
                                                adaptation_gain=_adaptation_gain_at_home(b))
    except (ValueError, np.linalg.LinAlgError) as exc:
        out["(lag)"] = {"satisfied": None, "condition": f"not evaluated: {exc}"}
    if out["(lag)"].get("satisfied") is False:
        failed = f"(lag) fails: k_a/bound = {out['(lag)']['value']:.3g} not below 1"
        out["summary"] = failed if out["summary"] == "satisfied" else (
            f"{out['summary']}; {failed}")
    return out


def _adaptation_gain_at_home(b: Built) -> list[float]:
    """k_a per task axis of :func:`control.stability.adaptation_lag_condition` at the
    homing pose, at rest, with the nominal model and the tensions that hold it there."""
    robot, law = b.robot, b.law
    nom = robot.nominal_parameters()
    x = np.asarray(b.x_home, dtype=float)
    zero = np.zeros(robot.n)
    q = robot.actuator_positions(x, nom)
    y0, yk = robot.jt_terms(x, q)
    jt = y0 + np.tensordot(nom.kin, yk, axes=1)
    ym = robot.dyn_regressor(x, zero, zero, zero)
    u, _, _, _ = law._effort(jt, ym @ nom.dyn)
    g = law.gains
    yku = np.einsum("kij,j->ki", yk, np.asarray(u))  # (ℓ, n)
    return [float(np.sum(np.asarray(g.gamma_k) * yku[:, i] ** 2)
                  + np.sum(np.asarray(g.Gamma) * ym[i] ** 2)) for i in range(robot.n)]


class LogWriteError(RuntimeError):
    """The run log can no longer be written (full disk, directory gone): the loop takes it
    as a fault in the cycle and makes its safe stop."""


class _GuardedLog:
    """The run log, with a write failure turned into :class:`LogWriteError` (a fault of the
    cycle, so the loop stops safely and the run's results are still summarised) and
    remembered, instead of an ``OSError`` escaping from the loop's own clean-up."""

    def __init__(self, log: RunLog) -> None:
        self._log = log
        self.error = ""

    def __getattr__(self, name: str) -> Any:
        return getattr(self._log, name)

    def _failed(self, exc: OSError) -> LogWriteError:
        self.error = self.error or f"{self._log.path}: cannot write it ({exc.strerror or exc})"
        return LogWriteError(f"output {self.error}")

    def write(self, row: Any) -> None:
        if self.error:
            raise LogWriteError(f"output {self.error}")
        try:
            self._log.write(row)
        except OSError as exc:
            raise self._failed(exc) from None

    def close(self) -> None:
        try:
            self._log.close()
        except OSError as exc:
            self._failed(exc)


class CannotOpen(RuntimeError):
    """The backend's devices could not be opened or configured (nothing was enabled)."""


class OutputError(RuntimeError):
    """The run ended but an output could not be written; ``summary`` holds the results and
    ``rescued`` where they were written instead (None: printed only)."""

    def __init__(self, message: str, summary: dict[str, Any], rescued: Path | None) -> None:
        super().__init__(message)
        self.summary = summary
        self.rescued = rescued


def _write(path: Path, text: str, failed: list[str]) -> None:
    """Write an output; a failure (disk full, directory gone) is recorded, not raised."""
    try:
        path.write_text(text)
    except OSError as exc:
        failed.append(f"{path}: {exc.strerror or exc}")


def rescue(name: str, text: str) -> Path | None:
    """Write ``text`` to a fresh file in the temporary directory, for a result that could
    not go where it was asked; None when that fails too."""
    import tempfile

    try:
        fd, where = tempfile.mkstemp(prefix=f"paradapt-rescued-{os.getpid()}-", suffix=f"-{name}")
        with os.fdopen(fd, "w") as fh:
            fh.write(text)
        return Path(where)
    except OSError:
        return None


def empty_log(b: Built, timing: bool = False) -> dict[str, np.ndarray]:
    """A log with no rows (a run stopped before its first cycle)."""
    return {c: np.zeros(0) for c in log_columns(b.robot, b.law, timing=timing)}


def interrupted_summary(b: Built, exc: BaseException, phase: str, wall: float) -> dict[str, Any]:
    """The summary of a run that a signal stopped before its loop ran (drives never
    enabled): the same keys as any summary, the reason in ``faults``."""
    from paradapt.signals import describe, signum_of

    res = LoopResult(0, None, faults=[f"t=0.000 s: {describe(exc)} during {phase}: safe stop "
                                      "(the drives were never enabled)"],
                     interrupted=True, signum=signum_of(exc))
    return summarize(b, res, empty_log(b), wall, None)


def run_built(b: Built, out: Path, progress: Callable[..., None] | None = None,
              rig: Rig | None = None, clock: object | None = None,
              telemetry: dict[str, Any] | None = None) -> dict[str, Any]:
    """Run a built scenario into ``out`` and return the summary (also written).

    ``telemetry``: options of :func:`paradapt.telemetry.make_telemetry` (``mcap``: write
    ``run.mcap``, as every ``paradapt run`` does; ``live``: ``[HOST:]PORT``;
    ``live_wait_s``: wait that long for a viewer to subscribe before the run starts);
    None (library callers, tests): no telemetry.

    A signal before the loop runs (real-time set-up, configure) closes what was opened
    and writes a summary with the reason; one while the outputs are written is held until
    they are complete, then raised.

    Raises:
        CannotOpen: the devices could not be opened or configured.
        OutputError: an output could not be written (the results are in the exception).
        KeyboardInterrupt: a signal that came while the outputs were written.
    """
    from hal.errors import ConfigureError
    from paradapt.signals import deferred, raise_pending

    out.mkdir(parents=True, exist_ok=True)
    scn = b.scenario
    t0 = time.perf_counter()
    log: _GuardedLog | None = None
    tele: Any = None
    phase = "start-up"
    try:
        rig = rig or open_backend(b)
        clock = clock or LockstepClock(rig, b.period_s)
        timing = bool(getattr(clock, "realtime", False))
        try:
            (out / "scenario.yaml").write_text(yaml.safe_dump(scn.to_dict(), sort_keys=False))
            # real time: rows formatted and written by a writer thread while the loop sleeps
            columns = log_columns(b.robot, b.law, timing=timing)
            stats = RunColumns(b.robot, columns)  # the summary's statistics, block by block
            log = _GuardedLog(RunLog(out / "log.csv", columns,
                                     int_columns=("saturated", "feasible"), threaded=timing,
                                     window=getattr(clock, "idle_left_s", None) if timing
                                     else None, on_block=stats))
        except OSError as exc:  # nothing ran: a refusal (exit 2), the directory removed
            from paradapt.cli import ConfigError

            raise ConfigError(f"{out}: cannot write the run's files ({exc.strerror or exc}); "
                              "nothing was run") from None
        world: Any = rig.info.get("world")
        velocity = world.velocity if (b.law.uses_velocity and world is not None) else None
        if b.law.uses_velocity and velocity is None:
            raise ScenarioError(f"controller {scn.controller} needs a velocity sensor, which "
                                f"backend {scn.backend} does not have; use theorem1, nominal or pd")
        with deferred() as got:  # the writer process is started whole, then owned here
            tele = _open_telemetry(b, out, log, rig, telemetry)
        raise_pending(got)
        start = getattr(clock, "start", None) if timing else None
        # The real-time set-up and configure (opening the bus or port, spawning a
        # simulated firmware, routing its kernel work queues, the configuration
        # handshake) run whole: a signal meanwhile is held and acted on as soon as they
        # return (at most the handshake timeout), so that nothing they change is left
        # half-done; then everything is closed below and the summary says why.
        if start is not None:
            # the real-time set-up (mlockall, a full gc) takes up to ~0.2 s with everything
            # imported: done before the drives are configured, so that it neither starves a
            # simulated firmware already running on the loop's CPU nor delays the enable
            phase = "the real-time set-up"
            with deferred() as got:
                start()
                log.start_writer()  # on the loop's CPU, below it (hal.runlog)
            raise_pending(got)
        phase = "configure"
        with deferred() as got:
            try:
                rig.configure()
            except (ConfigureError, OSError) as exc:
                raise CannotOpen(f"cannot open the {scn.backend} backend's devices: "
                                 f"{exc}") from None
        raise_pending(got)
        phase = "the start of the loop"
        precheck, polarity_out = _polarity_precheck(b, rig)
        bus = rig.info.get("bus")
        link_stats = getattr(getattr(bus, "link", None), "stats", None)  # kept past shutdown
        loop = ControlLoop(rig, b.law, b.ref, b.period_s, b.supervisor,
                           TaskEstimator(b.robot, scn.estimator), b.x_home, log, clock,  # type: ignore[arg-type]
                           velocity_fn=velocity, progress=progress,
                           observer=tele.observe if tele is not None else None,
                           precheck=precheck)
    except BaseException as exc:  # a signal, a refusal or an error: close what opened
        with deferred():
            if log is not None:
                log.close()
            if tele is not None:
                tele.finish()
            if rig is not None:
                rig.shutdown()
            stop = getattr(clock, "stop", None)
            if stop is not None:
                stop()
            if not isinstance(exc, KeyboardInterrupt):
                raise
            summary = interrupted_summary(b, exc, phase, time.perf_counter() - t0)
            if rig is not None and rig.info.get("bus") is not None:  # keys of a link run
                summary.update(link_summary(b, LoopResult(0, None), {}, {}))
            failed: list[str] = []
            _write(out / "summary.json", json.dumps(summary, indent=2) + "\n", failed)
            fw = rig.info.get("firmware") if rig is not None else None
            _write(out / "run.json", json.dumps(
                {"estimator": scn.estimator, "cycles": 0, "stopped_during": phase,
                 "firmware": _firmware_stats(fw)}, indent=2, default=str) + "\n", failed)
            if failed:
                raise OutputError(f"cannot write {failed[0]}", summary,
                                  rescue("summary.json", json.dumps(summary, indent=2))) from None
            return summary
    res = loop.run(b.n_cycles)
    wall = time.perf_counter() - t0
    res.stop = stop_report(b, rig, res, loop)
    with deferred() as got:  # the outputs are written whole, whatever signal comes
        tele_info = tele.finish(res.faults) if tele is not None else None
        failed = []
        # from the rows the loop logged, as the log handed them over (not re-read from
        # log.csv: its 9 digits, and its time, ~0.1-0.3 s for a 20 s run)
        summary = summarize(b, res, stats, wall, clock)
        if isinstance(log, _GuardedLog) and log.error and not any(
                log.error in f for f in summary["faults"]):
            summary["faults"].append(f"output: {log.error}")
        loop_stats = clock.stats() if hasattr(clock, "stats") else {}  # type: ignore[attr-defined]
        link_dict = (dataclasses.asdict(link_stats)
                     if dataclasses.is_dataclass(link_stats) and not isinstance(link_stats, type)
                     else {})
        if bus is not None:
            summary.update(link_summary(b, res, loop_stats, link_dict))
        text = json.dumps(summary, indent=2) + "\n"
        _write(out / "summary.json", text, failed)
        fw = rig.info.get("firmware")
        info = {
            "estimator": scn.estimator,
            "clock": "realtime" if timing else "lockstep",
            "cycles": res.cycles,
            "safe_stop_cycles": res.stop_cycles,
            "startup": startup_report(b),
            "as_built": b.as_built.detail if b.as_built is not None else {},
            "plant": _plant_info(rig),
            "loop": loop_stats,
            "link": link_dict,
            # the simulated firmware's own counters (frames, faults, the serial process's
            # longest silence from the host), when there is one
            "firmware": _firmware_stats(fw),
        }
        if timing and log is not None:
            # the run log's writer thread: blocks the loop had to write itself because
            # the writer was two blocks behind (each one a long cycle; 0 when it keeps up)
            info["log_sync_flushes"] = int(getattr(log, "sync_flushes", 0))
        if polarity_out:
            info["polarity_check"] = polarity_out
        tuning = rig.info.get("link_tuning")
        if isinstance(tuning, dict) and "workqueue_note" in tuning:
            # hardware.loop.route_workqueues (opt-in): what was done to the kernel's mask
            info["kernel_workqueues"] = tuning["workqueue_note"]
        if tele_info is not None:
            info["telemetry"] = tele_info
        cap = rig.info.get("capture")
        if isinstance(cap, dict) and cap.get("bus") is not None:  # --can-log
            info["can_log"] = {"path": cap["path"], "frames": cap["bus"].recorded,
                               "dropped": cap["bus"].dropped,
                               "write_errors": cap["bus"].write_errors}
        _write(out / "run.json", json.dumps(info, indent=2, default=str) + "\n", failed)
        if failed:
            raise OutputError(f"cannot write {failed[0]}", summary, rescue("summary.json", text))
    if got:  # the outputs are complete: now the signal ends the command
        import signal as _signal

        from paradapt.signals import Signalled

        raise KeyboardInterrupt() if got[0] == _signal.SIGINT else Signalled(got[0])
    return summary


def _polarity_precheck(b: Built, rig: Rig) -> tuple[Callable[[Rig, object], str] | None,
                                                     dict[str, Any]]:
    """The polarity check of :mod:`paradapt.polarity` as the loop's precheck (planned
    now, from the nominal model, before any drive is enabled), and the dict its report
    goes into; (None, {}) when ``startup.polarity_check`` leaves it off."""
    from paradapt import polarity

    scn = b.scenario
    if not polarity.enabled(scn.startup.get("polarity_check", "auto"), rig):
        return None, {}
    sup = b.supervisor
    pl = polarity.plan(b, np.asarray(sup.limit(sup.cfg.hold)[0]))
    out: dict[str, Any] = {}

    def precheck(rig: Rig, clock: object) -> str:
        report = polarity.check(b, rig, clock, pl)
        out.update(report.as_dict())
        return report.fault

    return precheck, out


def stop_report(b: Built, rig: Rig, res: LoopResult, loop: Any) -> dict[str, Any] | None:
    """``summary.json`` → ``stop`` of a run that ended in a safe stop (None otherwise).

    ``hold_n``: the holding effort the stop ramped to (the statics of the last estimated
    pose for a suspended robot); ``brakes``: whether the stop commanded the holding
    brakes, and ``brakes_closed`` what the plant's brakes were at the end (simulation);
    ``brakes_reported``: what the drives report of their brakes (the own protocol's
    BRAKED bit; CiA 402: the brake outputs written); ``platform_drop_m``: on a simulated
    backend with the plant in this process (sim, can, cia402), the plant is run on for
    :data:`STOP_OBSERVE_S` after the stop (the drives off, the brakes as they were left)
    and this is the largest displacement of the platform's reference point along gravity
    from where the stop began, m (≥ 0; the run-on ends early once every brake holds, or
    once the platform fell by more than :data:`FALL_M`; None without a simulated plant
    or for a hand-written robot, whose stop is the lab robot's; on serial, whose plant is
    in the firmware process, over the stop's own cycles only, ``observed_s`` saying how
    long)."""
    if not res.faults:
        return None
    brakes = b.supervisor.cfg.brake_cycles > 0
    hold = getattr(loop, "stop_hold_n", None)
    out: dict[str, Any] = {"hold_n": None if hold is None else [float(v) for v in hold],
                           "brakes": brakes, "brakes_closed": None, "platform_drop_m": None,
                           "observed_s": 0.0}
    if brakes:
        try:  # what the drives themselves report (the own protocol's BRAKED bit, ...)
            out["brakes_reported"] = [bool(v) for v in rig.drives.brakes_closed()]
        except Exception:  # noqa: BLE001 - a report, never a reason to lose the summary
            out["brakes_reported"] = None
    plant = _sim_plant(rig)
    trace = list(getattr(loop, "stop_trace", []))
    g = np.asarray(getattr(getattr(b.robot, "desc", None), "gravity_m_s2", ()), dtype=float)
    if not trace or not g.size or not np.any(g):
        return out
    if plant is None:
        # the plant is in another process (serial): only the stop's own cycles, from the
        # true state it shares, are observed
        if len(trace) > 1 and all(np.all(np.isfinite(x)) for x in trace):
            d = len(g)
            p0 = np.asarray(trace[0][:d], dtype=float)
            down = g / float(np.linalg.norm(g))
            out["platform_drop_m"] = max(0.0, max(
                float((np.asarray(x[:d], dtype=float) - p0) @ down) for x in trace))
            out["observed_s"] = round((len(trace) - 1) * b.period_s, 9)
        return out
    down = g / float(np.linalg.norm(g))
    d = len(down)
    dt = b.period_s
    t = 0.0
    p_start = np.asarray(trace[0][:d], dtype=float)
    try:
        while t < STOP_OBSERVE_S - 1e-9:
            plant.advance(dt)
            t += dt
            trace.append(tuple(plant.x))
            if getattr(plant, "_frozen", False):  # every drum locked: it cannot move on
                t = STOP_OBSERVE_S
            elif float((np.asarray(plant.x[:d]) - p_start) @ down) > FALL_M:
                break
    except (ValueError, ArithmeticError, np.linalg.LinAlgError):
        trace.append(tuple([math.nan] * len(trace[0])))  # left the model: a fall
    p0 = np.asarray(trace[0][:d], dtype=float)
    drops = [float((np.asarray(x[:d], dtype=float) - p0) @ down) for x in trace]
    drop = max(drops) if all(math.isfinite(v) for v in drops) else math.inf
    out["platform_drop_m"] = max(0.0, drop)
    out["brakes_closed"] = [bool(v) for v in getattr(plant, "brakes_closed", [])]
    out["observed_s"] = round(t, 9)
    return out


def _sim_plant(rig: Rig) -> Any:
    """The simulated plant of a rig (sim, or the plant behind simulated drives), or None."""
    world: Any = rig.info.get("world")
    if world is not None:
        return world.plant
    plant = rig.info.get("plant")
    return getattr(plant, "plant", plant)


def startup_report(b: Built) -> dict[str, Any]:
    """How the run started (docs/paper/gains.md, "Start-up"): the mode, the reference's hold and ramp,
    and the kinematic estimates the identification at the homing pose gave (or None)."""
    st = b.scenario.startup
    ident = b.law.identified_k
    smooth = st["mode"] == "smooth"
    return {"mode": st["mode"], "hold_s": float(st["hold_s"]) if smooth else 0.0,
            "ramp_s": float(st["ramp_s"]) if smooth else 0.0,
            "identified": (None if ident is None else
                           dict(zip(b.robot.kin_names, map(float, ident), strict=True))),
            "adaptation": dict(b.scenario.adaptation)}


def _open_telemetry(b: Built, out: Path, log: Any, rig: Rig,
                    opts: dict[str, Any] | None) -> Any:
    """The run's :class:`paradapt.telemetry.Telemetry` (or None), opened before the rig is
    configured; a bad ``--live`` raises ScenarioError (the caller closes the log and the rig)."""
    if opts is None:
        return None
    o = dict(opts)
    wait_s = float(o.pop("live_wait_s", 0.0) or 0.0)
    if not o.get("mcap", True) and not o.get("live"):
        return None
    from paradapt.telemetry import attach_camera, has_camera, make_telemetry

    image_dec = int(o.pop("image_decimation", 10))
    o.setdefault("images", has_camera(rig.tracker))
    cpu = rig.info.get("loop_cpu")
    if isinstance(cpu, int) and getattr(rig, "lockstep", None) is None:
        o.setdefault("avoid_cpu", cpu)  # the writer off the real-time loop's CPU
    if getattr(rig, "lockstep", None) is not None and not o["images"]:
        # the writer starts while a lockstep run does (with camera images it must be
        # reading from the start: more than 4 pairs waiting are dropped)
        o.setdefault("wait_ready", False)
    try:
        tele = make_telemetry(b, log.columns, rig.truth is not None, out, **o)
    except ValueError as exc:
        raise ScenarioError(str(exc)) from None
    if tele is not None and o["images"]:
        attach_camera(tele, rig.tracker, image_dec)
    if tele is not None and wait_s > 0:
        tele.wait_subscribed(wait_s)  # before anything is configured or enabled
    return tele


def _plant_info(rig: Rig) -> dict[str, Any]:
    """The simulated plant's kind and integration step (the step is chosen from the stiffest
    cable when the plant has elastic cables)."""
    world: Any = rig.info.get("world")
    plant = getattr(world, "plant", None) or rig.info.get("plant")
    plant = getattr(plant, "plant", plant)  # a RecordingPlant wraps the plant
    if plant is None:
        return {}
    eff = getattr(plant, "effects", None)
    return {"kind": type(plant).__name__, "substep_s": float(getattr(plant, "substep_s", 0.0)),
            "effects": eff.as_dict() if eff is not None else {}}


def _firmware_stats(holder: object) -> dict[str, Any]:
    if not isinstance(holder, dict):
        return {}
    st = holder.get("stats")
    out: dict[str, Any] = {}
    if dataclasses.is_dataclass(st) and not isinstance(st, type):
        out = dataclasses.asdict(st)
    elif isinstance(st, dict):
        out = dict(st)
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


class RunColumns:
    """The summary's statistics of a run, from the log's blocks as they are written (the
    ``on_block`` hook of :class:`hal.runlog.RunLog`), in bounded memory: the tracking
    metrics of the true error X − X_d and of the estimated one (the summary takes the
    true one when every logged true pose is finite, as :func:`summarize` does with a
    read log), and each effort's min and max."""

    def __init__(self, robot: RobotModel, columns: list[str]) -> None:
        ix = {c: i for i, c in enumerate(columns)}
        unit, ax = robot.task_unit, robot.task_axes
        eff = "n" if robot.actuator_kind == "cable" else "nm"
        self.n, self.m = robot.n, robot.m
        self._t = ix["t_s"]
        self._xd = [ix[f"{a}_d_{axis_unit(a, unit)}"] for a in ax]
        self._xt = [ix[f"{a}_true_{axis_unit(a, unit)}"] for a in ax]
        self._e = [ix[f"e_{a}_{axis_unit(a, unit)}"] for a in ax]
        self._u = [ix[f"u{i + 1}_{eff}"] for i in range(robot.m)]
        self.true = StreamingMetrics(robot.n)
        self.est = StreamingMetrics(robot.n)
        self.true_finite = True
        self.u_min: np.ndarray | None = None
        self.u_max: np.ndarray | None = None
        self.rows = 0

    def __call__(self, block: np.ndarray) -> None:
        if not len(block):
            return
        t = block[:, self._t]
        xt = block[:, self._xt]
        self.true_finite = self.true_finite and bool(np.all(np.isfinite(xt)))
        if self.true_finite:
            self.true.add(t, xt - block[:, self._xd])
        self.est.add(t, block[:, self._e])
        u = block[:, self._u]
        lo, hi = u.min(axis=0), u.max(axis=0)
        self.u_min = lo if self.u_min is None else np.minimum(self.u_min, lo)
        self.u_max = hi if self.u_max is None else np.maximum(self.u_max, hi)
        self.rows += len(block)

    def metrics(self) -> dict[str, list[float]]:
        return (self.true if self.true_finite else self.est).metrics()


def summarize(b: Built, res: LoopResult, log: dict[str, np.ndarray] | RunColumns, wall: float,
              clock: object) -> dict[str, Any]:
    """The summary dict of :data:`SUMMARY_KEYS` from the loop result and the log (the
    run's :class:`RunColumns`, or a log read back as columns)."""
    robot, scn = b.robot, b.scenario
    if isinstance(log, RunColumns):
        met = log.metrics()
        u_lo = log.u_min.tolist() if log.u_min is not None else []
        u_hi = log.u_max.tolist() if log.u_max is not None else []
    else:
        met, u_lo, u_hi = _log_metrics(robot, log)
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
        "tension_min_n": u_lo,
        "tension_max_n": u_hi,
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
        "stop": getattr(res, "stop", None),
        # the robot as built: true/nominal − 1 per parameter, measured − true home lengths
        "deviation": dict(b.as_built.deviation) if b.as_built is not None else {},
        "home_length_errors_m": b.as_built.home_errors_m if b.as_built is not None else [],
        "friction": friction_report(b, st),
    }
    return {k: summary[k] for k in SUMMARY_KEYS}


def friction_report(b: Built, st: Any) -> dict[str, Any]:
    """The friction estimates of a ``*_friction`` law, per actuator (and task axis), with
    their initial values and, on a simulated plant, the plant's values in the same units
    (``plant.drive_coulomb``, ``plant.drive_viscous``, the drum's J/r² at a cable,
    ``plant.static_friction``); ``{}`` for a law without friction terms."""
    fr = getattr(b.law, "friction", None)
    if fr is None or not fr.active:
        return {}
    robot = b.robot
    names = fr.names(robot.task_axes)
    mask = fr.mask()
    on = [i for i, k in enumerate(mask) if k]
    th = st.theta_f if st is not None and len(st.theta_f) == len(names) else fr.theta0
    out: dict[str, Any] = {
        "terms": [k for k in _friction.FLAGS if bool(getattr(fr, k))],
        "estimates": {names[i]: float(th[i]) for i in on},
        "initial_estimates": {names[i]: float(fr.theta0[i]) for i in on},
    }
    if b.scenario.hardware is None:  # a simulated robot: its plant's values
        p = b.scenario.plant
        radius = float(b.scenario.sensors.get("drum_radius_m", 0.03))
        inertia = float(p["drum_inertia_kgm2"])
        per = {"coulomb": float(p["drive_coulomb"]), "viscous": float(p["drive_viscous"]),
               "inertia": inertia / radius ** 2 if robot.actuator_kind == "cable" else inertia,
               "static": float(p["static_friction"])}
        out["plant"] = {names[i]: per[names[i].split("_")[0]] for i in on}
    return out


def _log_metrics(robot: RobotModel, log: dict[str, np.ndarray]
                 ) -> tuple[dict[str, list[float]], list[float], list[float]]:
    """The tracking metrics and effort ranges of a log read as columns."""
    unit = robot.task_unit
    t = log["t_s"]
    if not len(t):  # a run stopped before its first cycle
        return ({k: [math.nan] * robot.n for k in ("rms_error", "itae", "max_error",
                                                   "steady_rms_error", "steady_max_error")},
                [], [])
    au = {a: axis_unit(a, unit) for a in robot.task_axes}
    xd = np.column_stack([log[f"{a}_d_{au[a]}"] for a in robot.task_axes])
    xt = np.column_stack([log[f"{a}_true_{au[a]}"] for a in robot.task_axes])
    err = xt - xd if np.all(np.isfinite(xt)) else (
        np.column_stack([log[f"e_{a}_{au[a]}"] for a in robot.task_axes]))
    eff = "n" if robot.actuator_kind == "cable" else "nm"
    u = np.column_stack([log[f"u{i + 1}_{eff}"] for i in range(robot.m)])
    return tracking_metrics(t, err), u.min(axis=0).tolist(), u.max(axis=0).tolist()
