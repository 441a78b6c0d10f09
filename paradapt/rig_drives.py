"""The drives a hardware rig is composed with: a hardware file's drives checked against
the robot model, or, for a described robot's virtual rig without a hardware file, one
simulated drive per actuator taken from the robot description. Shared by every rig
composer (:mod:`paradapt.backends`, :mod:`paradapt.rig_cia402`, :mod:`paradapt.rig_odrive`).
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from hal.config import DriveConfig, HardwareConfig, HardwareConfigError
from paradapt.experiment import Built


def check_against_model(cfg: HardwareConfig, b: Built) -> tuple[np.ndarray, list[float]]:
    """Home lengths (m) and holding tensions (N) for the scenario ``b``, checked.

    Raises:
        HardwareConfigError: drive count, rate, limits or homing pose disagree with the model.
    """
    robot = b.robot
    if cfg.n_drives != robot.m:
        raise HardwareConfigError(f"robot.drives has {cfg.n_drives} entries; {robot.name} has "
                                  f"{robot.m} actuators")
    if abs(cfg.rate_hz - b.scenario.rate_hz) > 1e-9 and cfg.source:
        raise HardwareConfigError(f"hardware.rate_hz={cfg.rate_hz:g} differs from the scenario's "
                                  f"rate_hz={b.scenario.rate_hz:g}; allowed: the same rate")
    sup = b.supervisor.cfg
    for i, d in enumerate(cfg.drives):
        # (the command encoder also clamps to tension_max_n: a second line behind the
        # supervisor's limit_hi)
        if d.current_limit_a * d.torque_constant_nm_per_a / d.drum_radius_m > \
                sup.rating[i] * (1 + 1e-9):
            raise HardwareConfigError(f"robot.drives[{i}].current_limit_a={d.current_limit_a} A "
                                      f"is above the {sup.rating[i]:g} N rating of actuator "
                                      f"{i + 1}")
    x_home = np.asarray(b.x_home, dtype=float)
    if cfg.home_x_m is not None:
        dist = float(np.max(np.abs(np.asarray(cfg.home_x_m) - x_home)))
        if dist > 1e-3:
            raise HardwareConfigError(
                f"robot.home={list(cfg.home_x_m)} m is {dist * 1e3:.1f} mm from the scenario's "
                f"start X_d(0)={x_home.round(4).tolist()} m; allowed: within 1 mm (the run "
                f"starts at the homing pose)")
    # the home lengths the lab measured (the robot as built, sensors.home_lengths)
    model = np.asarray(b.q_home, dtype=float)
    home = np.array([d.home_length_m if d.home_length_m is not None else model[i]
                     for i, d in enumerate(cfg.drives)])
    hold = [min(max(h, cfg.tension_min_n), cfg.tension_max_n) for h in sup.hold]
    return home, hold


#: current limit of the simulated drives of a described robot's virtual rig, A (within the
#: protocol's int16 mA range); the torque constant is chosen so that it makes the rating
SIM_CURRENT_LIMIT_A = 30.0


def simulated(backend: str, opts: dict[str, Any]) -> bool:
    """Whether the options attach simulated drives (``--interface virtual`` on CAN and
    CiA 402, ``--port sim`` on serial)."""
    if backend == "serial":
        return opts.get("port") == "sim"
    return opts.get("interface") == "virtual"


def drives_from_robot(cfg: HardwareConfig, b: Built, backend: str,
                      lockstep: bool = False) -> HardwareConfig:
    """The virtual rig of a described robot takes its drives from the robot description:
    one simulated drive per actuator, each rated at its cable's ``tension_max_n`` (the
    torque constant makes :data:`SIM_CURRENT_LIMIT_A` that tension on the scenario's drum
    radius), when no hardware file (``--config``) says otherwise. A hardware file's
    drives are kept (and checked against the robot by :func:`check_against_model`). The
    bus-load check is made for the new drive count, except where the simulated link
    does not pace its frames (a lockstep virtual CAN bus carries a tick's frames without
    bus timing; the serial backend's ``--port sim`` socketpair has no baud rate).

    Raises:
        HardwareConfigError: the robot has more actuators than the protocol has nodes,
            or its message set does not fit the bus in real time.
    """
    robot = b.robot
    if cfg.source or not hasattr(robot, "distribute_effort"):
        return cfg
    from firmware_bridge.codec import MAX_NODES

    if robot.m > MAX_NODES:
        raise HardwareConfigError(f"{robot.name} has {robot.m} actuators; the {backend} "
                                  f"backend drives at most {MAX_NODES}")
    radius = float(b.scenario.sensors["drum_radius_m"])
    rating = [float(v) for v in robot.effort_max]
    kt = max(rating) * radius / SIM_CURRENT_LIMIT_A
    drives = tuple(DriveConfig(node_id=i + 1, drum_radius_m=radius, torque_constant_nm_per_a=kt,
                               current_limit_a=r * radius / kt) for i, r in enumerate(rating))
    cfg = dataclasses.replace(cfg, drives=drives, tension_max_n=max(rating), tension_min_n=0.0)
    if not lockstep and backend != "serial":
        cfg.check_transport(backend)
    return cfg


def sim_plant(b: Built, keep_history: bool = False) -> Any:
    """The plant a virtual rig's simulated drives move: the robot as built, integrated by
    the scenario's engine with its plant effects, wrapped to record the efforts applied
    (one construction for every simulated bus backend, so none of them can drift back to
    the nominal rigid model)."""
    from sim_backend.engines import engine_of, make_plant
    from sim_backend.firmware.robot_plant import RecordingPlant

    return RecordingPlant(make_plant(b.plant_robot, b.plant_params, b.x_home,
                                     substep_s=b.scenario.plant_substep_s,
                                     engine=engine_of(b.scenario), effects=b.effects,
                                     initial_efforts=b.initial_efforts), keep_history)
