"""Composing rigs for a scenario: the vision tracker on the sim, CAN, serial.

This is the layer that knows both the HAL and the simulation: the HAL's hardware
backends (``hal.backends.can``, ``hal.backends.serial``) are handed a validated
hardware configuration and, when the drives are simulated, a peer that the providers
of ``sim_backend.attach`` built (firmware on the virtual CAN channel, the firmware
process on a socketpair). One function per backend composes it
(:func:`compose_can_rig`, :func:`compose_serial_rig`); a new backend adds its own
beside them and a line in :data:`COMPOSERS`.

Kept apart from :mod:`paradapt.experiment` so that the default sim run imports
neither OpenCV nor python-can.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

import numpy as np

from hal.backends import (
    check_injection_times,
    clock_for,
    resolve_config,
    sim_firmware_cpu,
    sim_watchdog,
)
from hal.backends.common import parse_injections
from hal.base import Rig
from hal.config import DriveConfig, HardwareConfig, HardwareConfigError
from hal.loop import LockstepClock
from paradapt.experiment import Built, open_backend
from paradapt.scenario import Scenario


def open_for_scenario(b: Built, scn: Scenario, opts: dict[str, Any]) -> tuple[Rig, Any]:
    """(rig, clock) for the scenario's backend and tracker.

    Raises:
        ValueError: the combination is not available (the message says what is).
    """
    if scn.backend == "sim":
        if opts.get("inject"):
            raise ValueError("--inject needs the simulated drive firmware: --backend can "
                             "--interface virtual, or --backend serial --port sim")
        if scn.tracker == "vision":
            from hal.tracker_vision import lockstep_vision_factory
            from sim_backend.camera import SimStereoRig

            cams = SimStereoRig(drop_prob=float(scn.sensors.get("camera_dropout", 0.0)),
                                seed=int(scn.seed))
            rig = open_backend(b, {"tracker_factory": lockstep_vision_factory(scn, cams)})
        else:
            rig = open_backend(b, opts)
        return rig, LockstepClock(rig, b.period_s)
    return open_hardware_rig(b, scn, opts)


def open_hardware_rig(b: Built, scn: Scenario, opts: dict[str, Any]) -> tuple[Rig, Any]:
    """(rig, clock) for a hardware backend (``scn.backend``): the composed rig, and
    its clock (:func:`hal.backends.clock_for`: lockstep when the simulated firmware
    runs in lockstep, else real time).

    Raises:
        ValueError: (HardwareConfigError) bad options or configuration, checked before
            any bus, port or process is opened.
    """
    compose = COMPOSERS.get(scn.backend)
    if compose is not None:
        rig = compose(b, **opts)
    else:
        from hal.registry import open_rig

        rig = open_rig(scn.backend, built=b, **opts)
    return rig, clock_for(rig, b.period_s, bool(opts.get("rt", True)))


def precheck(robot_name: str | None, backend: str | None, opts: dict[str, Any],
             duration_s: float | None = None) -> None:
    """The refusals of the rig's composer that need neither the scenario nor its build,
    made first (before a described robot's scenario is derived and the trajectory checked,
    which take seconds): the option combinations (``--inject`` or ``--lockstep`` without
    simulated drives, lockstep on serial), the hardware file and options, the injected
    kinds for the backend, and the drive count of a hardware file against the robot's
    actuators (a virtual rig without one takes its drives from the robot). With
    ``duration_s`` also the injection times. The composer repeats every check.

    Raises:
        ValueError: (HardwareConfigError for the hardware's) naming what is wrong.
    """
    if not backend or backend not in ("sim", "can", "serial", "cia402"):
        return
    if backend == "sim":
        if opts.get("inject"):
            raise ValueError("--inject needs the simulated drive firmware: --backend can "
                             "--interface virtual, or --backend serial --port sim")
        return
    transport = "serial" if backend == "serial" else "can"
    if backend == "serial" and opts.get("lockstep"):
        raise HardwareConfigError("lockstep is not available on the serial backend (the "
                                  "firmware process keeps real time); use --backend can "
                                  "--interface virtual")
    keys = ("interface", "channel", "port", "config", "bitrate")
    given = {k: opts[k] for k in keys if opts.get(k) is not None}
    cfg = resolve_config(given, backend, check_transport=False)
    sim = cfg.serial_port == "sim" if backend == "serial" else cfg.can_interface == "virtual"
    what = "drives" if backend == "cia402" else "firmware"
    if opts.get("lockstep") and not sim:
        raise HardwareConfigError(f"lockstep needs --interface virtual (the simulated "
                                  f"{what}); interface is {cfg.can_interface!r}")
    inject = list(opts.get("inject") or ())
    if backend == "cia402":
        for spec in inject:
            if str(spec).partition("@")[0] == "garbage-bytes":
                raise HardwareConfigError(f"--inject {spec!r}: 'garbage-bytes' does not apply "
                                          "to the cia402 backend (CAN frames, not a byte "
                                          "stream)")
    schedule = parse_injections(inject, transport)
    if schedule and not sim:
        where = "--port sim" if backend == "serial" else "--interface virtual"
        raise HardwareConfigError(f"--inject needs the simulated {what} ({where})")
    if duration_s is not None:
        check_injection_times(schedule, float(duration_s))
    if robot_name is None:
        return
    from paradapt.robotfile import is_robot_file, load_robot

    if is_robot_file(robot_name):
        robot: Any = load_robot(robot_name)
        described = True
    else:
        from control.robots import get_robot

        robot = get_robot(robot_name)
        described = False
    from firmware_bridge.codec import MAX_NODES

    if described and sim and not cfg.source:
        if robot.m > MAX_NODES:
            raise HardwareConfigError(f"{robot.name} has {robot.m} actuators; the {backend} "
                                      f"backend drives at most {MAX_NODES}")
        return
    if cfg.n_drives != robot.m:
        raise HardwareConfigError(f"robot.drives has {cfg.n_drives} entries; {robot.name} has "
                                  f"{robot.m} actuators")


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
    model = np.asarray(robot.actuator_positions(x_home, b.true), dtype=float)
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


def _common(b: Built, backend: str, opts: dict[str, Any], inject: Any,
            lockstep: bool = False
            ) -> tuple[HardwareConfig, np.ndarray, list[float], list[tuple[str, float]]]:
    """The checks every hardware backend makes before anything opens."""
    given = {k: v for k, v in opts.items() if v is not None}
    sim = simulated(backend, given)
    cfg = resolve_config(given, backend,
                         check_transport=not (sim and not given.get("config")))
    if sim:
        cfg = drives_from_robot(cfg, b, backend, lockstep)
        if cfg.source or not hasattr(b.robot, "distribute_effort"):
            cfg.check_transport(backend)
    home, hold = check_against_model(cfg, b)
    schedule = parse_injections(inject or (), backend)
    check_injection_times(schedule, float(b.scenario.duration_s))
    return cfg, home, hold, schedule


def compose_can_rig(built: Built, interface: str | None = None, channel: str | None = None,
                    config: str | None = None, lockstep: bool = False, inject: Any = (),
                    keep_history: bool = False, rt: bool = True,
                    handshake_timeout_s: float = 2.0, can_log: str | None = None,
                    cameras: bool = True, **opts: Any) -> Rig:
    """The ``can`` rig: hardware on the configured interface, or with ``interface
    virtual`` the simulated drives attached to a private virtual channel.

    ``can_log``: capture every frame there; python-can's own configuration applies
    without ``interface`` and ``config`` (:mod:`hal.backends.can_capture`).

    Raises:
        HardwareConfigError: bad options or configuration (nothing opened).
    """
    from hal.backends.can import open_can_rig
    from hal.backends.can_capture import capture_request, python_can_defaults

    interface, channel, opts = python_can_defaults(interface, channel, config, opts)
    capture = capture_request(can_log)
    cfg, home, hold, schedule = _common(
        built, "can", {"interface": interface, "channel": channel, "config": config, **opts},
        inject, lockstep=lockstep)
    sim = cfg.can_interface == "virtual"
    if lockstep and not sim:
        raise HardwareConfigError(f"lockstep needs --interface virtual (the simulated firmware); "
                                  f"interface is {cfg.can_interface!r}")
    if not sim:
        if schedule:
            raise HardwareConfigError("--inject needs the simulated firmware (--interface virtual)")
        return open_can_rig(cfg, home, hold, schedule, handshake_timeout_s=handshake_timeout_s,
                            capture=capture, cameras=cameras)
    from sim_backend.attach import can_peer, private_channel

    if not lockstep:
        cfg = sim_watchdog(cfg, opts)
    if channel is None:
        cfg = dataclasses.replace(cfg, can_channel=private_channel())
    # in real time the simulated firmware thread shares the loop's CPU (sim_firmware_cpu)
    loop_cpu = cfg.loop_cpu if lockstep else sim_firmware_cpu(cfg)
    peer = can_peer(built, cfg, lockstep=lockstep, keep_history=keep_history, loop_cpu=loop_cpu)
    return open_can_rig(cfg, home, hold, schedule, peer=peer,
                        handshake_timeout_s=handshake_timeout_s, capture=capture)


def compose_serial_rig(built: Built, port: str | None = None, config: str | None = None,
                       inject: Any = (), rt: bool = True, handshake_timeout_s: float = 5.0,
                       lockstep: bool = False, keep_history: bool = False, cameras: bool = True,
                       **opts: Any) -> Rig:
    """The ``serial`` rig: hardware on the configured port, or with ``port sim`` the
    simulated firmware process attached by a socketpair.

    Raises:
        HardwareConfigError: bad options or configuration, missing port (nothing opened).
    """
    from hal.backends.serial import open_serial_rig

    if lockstep:
        raise HardwareConfigError("lockstep is not available on the serial backend (the "
                                  "firmware process keeps real time); use --backend can "
                                  "--interface virtual")
    cfg, home, hold, schedule = _common(built, "serial",
                                        {"port": port, "config": config, **opts}, inject)
    sim = cfg.serial_port == "sim"
    if not sim:
        if schedule:
            raise HardwareConfigError("--inject needs the simulated firmware (--port sim)")
        return open_serial_rig(cfg, home, hold, schedule,
                               handshake_timeout_s=handshake_timeout_s, cameras=cameras)
    from sim_backend.attach import serial_peer

    cfg = sim_watchdog(cfg, opts)
    # the simulated firmware process and the loop share one CPU
    peer = serial_peer(built, cfg, schedule, rt=rt, loop_cpu=sim_firmware_cpu(cfg))
    return open_serial_rig(cfg, home, hold, schedule, peer=peer,
                           handshake_timeout_s=handshake_timeout_s)


#: backend name -> the function that composes its rig (built scenario, **options)
def compose_cia402_rig(built: Built, **opts: Any) -> Rig:
    """The ``cia402`` rig (:mod:`paradapt.rig_cia402`; imported on use, since it needs
    ``canopen``)."""
    from paradapt.rig_cia402 import compose_cia402_rig as compose

    return compose(built, **opts)


COMPOSERS: dict[str, Callable[..., Rig]] = {
    "can": compose_can_rig,
    "serial": compose_serial_rig,
    "cia402": compose_cia402_rig,
}
