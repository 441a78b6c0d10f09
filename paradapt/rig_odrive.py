"""Composing the ``odrive`` rig: the HAL backend on a bus, and on ``virtual`` the simulated ODrives.

``paradapt run --backend odrive`` comes here (registered as the backend ``odrive`` in
:mod:`paradapt.experiment` and :data:`paradapt.backends.COMPOSERS`). The HAL backend
(:mod:`hal.backends.odrive`) gets a bus factory and the configuration and nothing else;
this module decides what is on the other end:

* ``--interface virtual``: one simulated ODrive axis per actuator
  (:mod:`sim_backend.odrive_drive`) on a private virtual channel, driving the robot's
  plant (the robot as built, with the scenario's engine and plant effects, as for the
  other simulated backends) — in lockstep (``lockstep=True``: deterministic for a
  seed) or in real time (a thread keeps simulated time; the host answers after each
  tick's batch in its own thread, as for the ``cia402`` drives). The simulated axes
  take their torque constant, current limit and torque limit from the hardware
  configuration (so that they agree with it) unless ``sim_drives`` overrides them;
* any other interface (socketcan on the lab PC): the real ODrives, the robot's stereo
  tracker of ``--config``; ``hardware.odrive.endpoints`` must then be given (the ids of
  the installed firmware: :mod:`hal.odrive_config`).

Options (``opts``): interface, channel, config, bitrate, lockstep, inject, watchdog_s, rt,
keep_history, fault_reset (clear an axis' active errors at configure; never silently),
and for tests ``sim_drives`` ({axis index: OdriveSpec field overrides}).
"""

from __future__ import annotations

import dataclasses
import sys
import time
import uuid
from typing import Any

import can

from hal.backends import (
    check_injection_times,
    hardware_tracker,
    pin_calling_thread,
    resolve_config,
    restore_affinity,
    sim_firmware_cpu,
    sim_watchdog,
)
from hal.backends.common import FaultableTracker, Injector, TruthCameraTracker, parse_injections
from hal.backends.odrive import OdriveBus, OdriveDrives, OdriveEncoders, check_fits
from hal.base import Rig, Tracker
from hal.config import HardwareConfig, HardwareConfigError
from hal.odrive_config import OdriveConfig, parse_odrive

_OWN_KEYS = ("fault_reset", "sim_drives", "lockstep", "inject", "keep_history", "rt",
             "handshake_timeout_s")


def resolve(opts: dict[str, Any]) -> tuple[HardwareConfig, OdriveConfig]:
    """The hardware and ODrive configuration of ``opts``, validated (nothing opened).

    Raises:
        HardwareConfigError: a bad option, file or value; a rate the ODrives cannot
            stream at; a message set the bus cannot carry; a real bus without endpoints.
    """
    base = {k: v for k, v in opts.items() if k not in _OWN_KEYS and v is not None}
    cfg = resolve_config(base, "odrive")
    ocfg = parse_odrive(cfg.odrive, cfg.n_drives)
    check_fits(cfg, ocfg)
    if cfg.can_interface != "virtual" and not ocfg.endpoints_given:
        raise HardwareConfigError(
            "hardware.odrive.endpoints is needed on a real bus (interface "
            f"{cfg.can_interface!r}): the endpoint ids of the installed firmware, from its "
            "flat_endpoints.json (the defaults are the simulated ODrive's)")
    return cfg, ocfg


def sim_specs(cfg: HardwareConfig, ocfg: OdriveConfig, overrides: dict[int, dict[str, Any]]) -> list[Any]:
    """Simulated axes agreeing with the configuration (plus test overrides by axis index)."""
    from sim_backend.odrive_drive import OdriveSpec

    specs = []
    for i, (d, hw) in enumerate(zip(ocfg.drives, cfg.drives, strict=True)):
        kt_motor = hw.torque_constant_nm_per_a / d.gear_ratio
        kw: dict[str, Any] = {
            "node_id": d.node_id, "drum_radius_m": hw.drum_radius_m, "gear_ratio": d.gear_ratio,
            "torque_constant_nm_per_a": kt_motor, "current_soft_max_a": hw.current_limit_a,
            # the torque limit at 80 N at the drum: the rating, the host clamps below
            "torque_soft_max_nm": 80.0 * hw.drum_radius_m / d.gear_ratio,
            "fw": (*ocfg.firmware_major_minor, 10)}
        kw.update(overrides.get(i, {}))
        specs.append(OdriveSpec(**kw))
    return specs


def compose_odrive_rig(built: Any, **opts: Any) -> Rig:
    """The ``odrive`` rig (devices UNCONFIGURED) for the built scenario; options as in the
    module docstring.

    Raises:
        ValueError: (HardwareConfigError) bad options or configuration, before anything opens.
    """
    from paradapt.rig_drives import check_against_model, sim_plant
    from sim_backend.attach import camera_model

    b = built
    cfg, ocfg = resolve(opts)
    home, hold = check_against_model(cfg, b)
    inject = list(opts.get("inject") or ())
    for spec in inject:
        if str(spec).partition("@")[0] == "garbage-bytes":
            raise HardwareConfigError(f"--inject {spec!r}: 'garbage-bytes' does not apply to the "
                                      "odrive backend (CAN frames, not a byte stream)")
    schedule = parse_injections(inject, "can")
    check_injection_times(schedule, float(b.scenario.duration_s))
    lockstep = bool(opts.get("lockstep", False))
    sim = cfg.can_interface == "virtual"
    if lockstep and not sim:
        raise HardwareConfigError(f"lockstep needs --interface virtual (the simulated ODrives); "
                                  f"interface is {cfg.can_interface!r}")
    if schedule and not sim:
        raise HardwareConfigError("--inject needs the simulated ODrives (--interface virtual)")
    if sim and not lockstep:
        cfg = sim_watchdog(cfg, opts)
    if sim and not opts.get("channel"):
        cfg = dataclasses.replace(cfg, can_channel=f"paradapt-odrive-{uuid.uuid4().hex[:8]}")
    holder: dict[str, Any] = {}
    plant = None
    loop_cpu = sim_firmware_cpu(cfg) if sim and not lockstep else cfg.loop_cpu
    if sim:
        plant = sim_plant(b, bool(opts.get("keep_history", False)))
    specs = sim_specs(cfg, ocfg, dict(opts.get("sim_drives") or {})) if sim else []

    def open_bus() -> can.BusABC:
        if sim:
            from sim_backend.odrive_drive import SimOdrives

            drives = SimOdrives(plant, cfg.can_channel, specs)  # type: ignore[arg-type]
            holder["sim"] = drives
            if not lockstep:
                holder["switch"] = sys.getswitchinterval()
                sys.setswitchinterval(1e-4)
                holder["affinity"] = pin_calling_thread(loop_cpu)
                drives.start()
            return can.Bus(interface="virtual", channel=cfg.can_channel)
        return can.Bus(interface=cfg.can_interface, channel=cfg.can_channel, bitrate=cfg.can_bitrate)

    def on_close() -> None:
        drives = holder.pop("sim", None)
        if drives is not None:
            holder["states"] = drives.states()
            holder["stats"] = dataclasses.asdict(drives.stats) | {
                "states": [st.name for st in holder["states"]],
                "applied_max_n": plant.applied_max_n if plant is not None else None,
                "applied_min_nonzero_n": plant.applied_min_nonzero_n if plant is not None else None}
            holder["closed_sim"] = drives
            drives.close()
        if "switch" in holder:
            sys.setswitchinterval(holder.pop("switch"))
        restore_affinity(holder.pop("affinity", None))

    def kick() -> None:
        drives = holder.get("sim")
        if drives is not None:
            drives.process_pending()

    def catch_up(t: float) -> None:
        drives = holder.get("sim")
        if drives is None:
            return
        now = bus.time_source() if bus.time_source is not None else None
        drives.catch_up(None if now is None else time.monotonic() - now + t)

    bus = OdriveBus(open_bus, cfg, ocfg, kick=kick if lockstep else None,
                    after_tick=catch_up if sim and not lockstep else None, on_close=on_close,
                    fault_reset=bool(opts.get("fault_reset", False)))
    injector = Injector(schedule, _handlers(holder, bus))
    bus.injector = injector
    drives_dev = OdriveDrives(bus, hold)
    encoders = OdriveEncoders(bus, home)
    tracker: Tracker
    if sim:
        assert plant is not None
        tracker = TruthCameraTracker(lambda: plant.x, camera_model(b, 1),
                                     sync=None if lockstep else catch_up)
        truth = lambda: (plant.x, plant.xdot)  # noqa: E731
    else:
        tracker = hardware_tracker(cfg)
        truth = None
    if schedule:
        tracker = FaultableTracker(tracker, injector)
    return Rig(drives_dev, encoders, tracker, "odrive",
               lockstep=_Lockstep(holder) if lockstep else None, truth=truth,
               info={"bus": bus, "firmware": holder, "plant": plant, "loop_cpu": loop_cpu,
                     "sim_shares_loop_cpu": sim and not lockstep and loop_cpu is not None,
                     "injector": injector, "config": cfg, "odrive": ocfg,
                     "mode": "lockstep" if lockstep else "realtime"})


class _Lockstep:
    """Moves simulated time: the ODrives answer the tick's frames, then the plant runs."""

    def __init__(self, holder: dict[str, Any]) -> None:
        self.holder = holder

    def advance(self, dt: float) -> None:
        drives = self.holder.get("sim")
        if drives is not None:
            drives.step(dt)


def _handlers(holder: dict[str, Any], bus: OdriveBus) -> dict[str, Any]:
    """Injected faults on the simulated ODrives / the host's bus (``--inject``)."""

    def sim() -> Any:
        return holder["sim"]

    n = bus.n
    # 100 mm of cable on axis 1 in one step (a slipping or glitching encoder)
    jump_turns = 0.1 / bus.m_per_turn[0]
    return {
        "drop-feedback": lambda: sim().drop_feedback(10 * n),  # 10 periods of estimates
        "corrupt-frame": lambda: sim().corrupt_feedback(10 * n),
        "bus-off": lambda: sim().send_bus_off(),
        "drive-fault": lambda: sim().inject_drive_fault(0),
        "kill-firmware": lambda: sim().stop_responding(),
        "encoder-jump": lambda: sim().inject_encoder_jump(0, jump_turns),
        "estop": lambda: setattr(bus, "estop_requested", "emergency stop (injected)"),
    }
