"""Composing the ``cia402`` rig: the HAL backend on a bus, and on ``virtual`` the simulated drives.

``paradapt run --backend cia402`` comes here: :func:`compose_cia402_rig` is registered as the
backend ``cia402`` (entry point ``paradapt.backends`` in pyproject.toml, the way a third-party
backend registers), so ``open_hardware_rig`` builds it and gives it its clock. The HAL
backend (:mod:`hal.backends.cia402`) gets a bus factory and the hardware configuration
and nothing else; this module decides what is on the other end:

* ``--interface virtual``: three simulated CiA 402 drives (:mod:`sim_backend.cia402_drive`,
  canopen ``LocalNode`` slaves) are attached to a private virtual channel and drive the
  robot's plant with its true parameters — in lockstep (``lockstep=True``: the loop's
  :class:`hal.loop.LockstepClock` steps drives and plant, deterministic for a seed) or in
  real time (a drive thread keeps simulated time; the host answers each SYNC in its own
  thread right after the batch, as for the ``can`` backend's simulated firmware);
* any other interface (socketcan on the lab PC): the real drives, the robot's stereo
  tracker of ``--config``.

Options (``opts``): interface, channel, config, bitrate, lockstep, inject, watchdog_s, rt,
keep_history, fault_reset (reset a drive found in fault at activation, never silently:
``paradapt home`` or this flag), and for tests ``sim_drives`` ({node id: DriveSpec field
overrides} of the simulated drives, e.g. a wrong device type).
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
from hal.backends.cia402 import Cia402Bus, Cia402Drives, Cia402Encoders, check_fits
from hal.backends.common import FaultableTracker, Injector, TruthCameraTracker, parse_injections
from hal.base import Rig, Tracker
from hal.cia402_config import Cia402Config, parse_cia402
from hal.config import HardwareConfig, HardwareConfigError

#: options of this composer beyond hal.backends.OPTION_KEYS
_OWN_KEYS = ("fault_reset", "sim_drives", "lockstep", "inject", "keep_history", "rt",
             "handshake_timeout_s", "cameras")


def resolve(opts: dict[str, Any]) -> tuple[HardwareConfig, Cia402Config]:
    """The hardware and CiA 402 configuration of ``opts``, validated (nothing opened).

    Raises:
        HardwareConfigError: a bad option, file or value; a PDO set the bus cannot carry.
    """
    base = {k: v for k, v in opts.items() if k not in _OWN_KEYS and v is not None}
    cfg = resolve_config(base, "cia402")
    ccfg = parse_cia402(cfg.cia402, cfg.n_drives)
    if opts.get("fault_reset"):
        ccfg = dataclasses.replace(ccfg, fault_reset=True)
    check_fits(cfg, ccfg)
    return cfg, ccfg


def _ratio(value: float) -> tuple[int, int]:
    """A gear ratio as 0x6091's motor revolutions / shaft revolutions."""
    from fractions import Fraction

    f = Fraction(value).limit_denominator(1000)
    return f.numerator, f.denominator


def sim_specs(cfg: HardwareConfig, ccfg: Cia402Config, overrides: dict[int, dict[str, Any]],
              sim: dict[str, Any] | None = None, built: Any = None) -> list[Any]:
    """The simulated drives matching the configuration: the scales the hardware file
    gives (rated torque, gear, encoder), then the scenario's ``sim`` section (drives the
    simulation makes disagree with the file, or mounts reversed; drive numbers 1-based),
    then test overrides by node id. For a described robot whose drives come from the
    robot (no hardware file), each drive's rated torque 0x6076 makes its cable's rating
    at 1000 ‰, and the drives have holding brakes when the scenario's stop uses them."""
    from paradapt.rig_drives import drives_from_robot
    from sim_backend.attach import has_brakes
    from sim_backend.cia402_drive import DriveSpec

    sim = sim or {}
    reversed_drives = set(sim.get("reversed_drives") or ())
    own = dict(sim.get("cia402_drives") or {})
    bad = sorted(k for k in own if not 1 <= k <= len(ccfg.drives))
    if bad:
        raise HardwareConfigError(f"sim.cia402_drives: drive(s) {bad} do not exist; allowed: "
                                  f"1..{len(ccfg.drives)}")
    from_robot = built is not None and drives_from_robot(cfg, built, "cia402", True) is not cfg
    brakes = built is not None and has_brakes(built)
    specs = []
    for i, (d, hw) in enumerate(zip(ccfg.drives, cfg.drives, strict=True)):
        kw: dict[str, Any] = {"node_id": d.node_id, "drum_radius_m": hw.drum_radius_m,
                              "increments_per_rev": cfg.encoder_counts_per_rev,
                              "has_brake": brakes}
        if from_robot:
            rating = float(built.robot.effort_max[i])
            kw["rated_torque_mnm"] = int(round(rating * hw.drum_radius_m * 1000))
        vals: dict[str, Any] = {"rated_torque_nm": d.rated_torque_nm, "gear_ratio": d.gear_ratio,
                                "increments_per_rev": d.increments_per_rev}
        vals.update(own.get(i + 1, {}))
        if vals.get("rated_torque_nm") is not None:
            kw["rated_torque_mnm"] = int(round(vals["rated_torque_nm"] * 1000))
        if vals.get("gear_ratio") is not None:
            kw["gear_motor_revs"], kw["gear_shaft_revs"] = _ratio(float(vals["gear_ratio"]))
        if vals.get("increments_per_rev") is not None:
            kw["increments_per_rev"] = int(vals["increments_per_rev"])
        if vals.get("mode_delay_s"):
            kw["mode_delay_s"] = float(vals["mode_delay_s"])
        if i + 1 in reversed_drives:
            kw["reversed"] = True
        kw.update(overrides.get(d.node_id, {}))
        if kw.pop("absent", False):
            kw["present"] = False
        specs.append(DriveSpec(**kw))
    return specs


def _check_against_model(cfg: HardwareConfig, b: Any) -> Any:
    """Home lengths and hold tensions checked against the model (the composing layer's
    check, shared with the ``can`` and ``serial`` rigs)."""
    from paradapt.rig_drives import check_against_model

    return check_against_model(cfg, b)


def _camera_model(b: Any, salt: int) -> Any:
    """The scenario's simulated camera model, seeded."""
    from sim_backend.attach import camera_model

    return camera_model(b, salt)


def compose_cia402_rig(built: Any, **opts: Any) -> Rig:
    """The ``cia402`` rig (devices UNCONFIGURED) for the built scenario; options as in the
    module docstring. The clock is the caller's (``open_hardware_rig``: lockstep when
    ``rig.lockstep`` is set; a real-time clock sets ``rig.info["bus"].time_source``).

    Raises:
        ValueError: (HardwareConfigError) bad options or configuration, before anything opens.
    """
    b = built
    cfg, ccfg = resolve(opts)
    lockstep = bool(opts.get("lockstep", False))
    if cfg.can_interface == "virtual":
        from paradapt.rig_drives import drives_from_robot

        # a described robot's virtual rig: one simulated drive per actuator (the CiA 402
        # PDO set is checked for that count in real time; lockstep has no bus timing)
        robot_cfg = drives_from_robot(cfg, b, "cia402", lockstep)
        if robot_cfg is not cfg:
            cfg = robot_cfg
            ccfg = parse_cia402(cfg.cia402, cfg.n_drives)
            if opts.get("fault_reset"):
                ccfg = dataclasses.replace(ccfg, fault_reset=True)
            if not lockstep:
                check_fits(cfg, ccfg)
    home, hold = _check_against_model(cfg, b)
    inject = list(opts.get("inject") or ())
    for spec in inject:
        if str(spec).partition("@")[0] == "garbage-bytes":
            raise HardwareConfigError(f"--inject {spec!r}: 'garbage-bytes' does not apply to the "
                                      "cia402 backend (CAN frames, not a byte stream)")
    schedule = parse_injections(inject, "can")
    check_injection_times(schedule, float(b.scenario.duration_s))
    sim = cfg.can_interface == "virtual"
    if lockstep and not sim:
        raise HardwareConfigError(f"lockstep needs --interface virtual (the simulated drives); "
                                  f"interface is {cfg.can_interface!r}")
    if schedule and not sim:
        raise HardwareConfigError("--inject needs the simulated drives (--interface virtual)")
    if sim:
        from sim_backend.rig import reversed_drives

        reversed_drives(b, cfg.n_drives)  # sim.reversed_drives names drives that exist
    if sim and not lockstep:
        cfg = sim_watchdog(cfg, opts)
    if sim and not opts.get("channel"):
        cfg = dataclasses.replace(cfg, can_channel=f"paradapt-402-{uuid.uuid4().hex[:8]}")
    holder: dict[str, Any] = {}
    plant = None
    loop_cpu = sim_firmware_cpu(cfg) if sim and not lockstep else cfg.loop_cpu
    if sim:
        from paradapt.rig_drives import sim_plant

        plant = sim_plant(b, bool(opts.get("keep_history", False)))
    specs = sim_specs(cfg, ccfg, dict(opts.get("sim_drives") or {}),
                      getattr(b.scenario, "sim", None), b) if sim else []

    def open_bus() -> can.BusABC:
        if sim:
            from sim_backend.cia402_drive import SimCia402Drives

            drives = SimCia402Drives(plant, cfg.can_channel, specs)  # type: ignore[arg-type]
            holder["sim"] = drives
            if not lockstep:
                holder["switch"] = sys.getswitchinterval()
                sys.setswitchinterval(1e-4)
                holder["affinity"] = pin_calling_thread(loop_cpu)
                drives.start()
            return can.Bus(interface="virtual", channel=cfg.can_channel)
        return can.Bus(interface=cfg.can_interface, channel=cfg.can_channel, bitrate=cfg.can_bitrate,
                       **cfg.can_options)

    def on_close() -> None:
        drives = holder.pop("sim", None)
        if drives is not None:
            holder["states"] = drives.states()
            # run.json -> firmware: the drives' counters, final power states and the
            # tensions they actually applied at the drums
            holder["stats"] = dataclasses.asdict(drives.stats) | {
                "states": [st.value for st in holder["states"]],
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
        # the tick's deadline on the monotonic clock: the drives latch at the SYNC's time
        drives.catch_up(None if now is None else time.monotonic() - now + t)

    bus = Cia402Bus(open_bus, cfg, ccfg, kick=kick if lockstep else None,
                    after_tick=catch_up if sim and not lockstep else None, on_close=on_close)
    injector = Injector(schedule, _handlers(holder, bus))
    bus.injector = injector
    drives_dev = Cia402Drives(bus, hold)
    encoders = Cia402Encoders(bus, home)
    tracker: Tracker
    if sim:
        assert plant is not None
        tracker = TruthCameraTracker(lambda: plant.x, _camera_model(b, 1),
                                     sync=None if lockstep else catch_up)
        truth = lambda: (plant.x, plant.xdot)  # noqa: E731
    else:
        tracker = hardware_tracker(cfg, bool(opts.get("cameras", True)))
        truth = None
    if schedule:
        tracker = FaultableTracker(tracker, injector)
    return Rig(drives_dev, encoders, tracker, "cia402",
               lockstep=_Lockstep(holder) if lockstep else None, truth=truth,
               info={"bus": bus, "firmware": holder, "plant": plant, "loop_cpu": loop_cpu,
                     "sim_shares_loop_cpu": sim and not lockstep and loop_cpu is not None,
                     "injector": injector, "config": cfg, "cia402": ccfg,
                     "mode": "lockstep" if lockstep else "realtime"})


class _Lockstep:
    """Moves simulated time: the drives answer the tick's frames, then the plant runs."""

    def __init__(self, holder: dict[str, Any]) -> None:
        self.holder = holder

    def advance(self, dt: float) -> None:
        drives = self.holder.get("sim")
        if drives is not None:
            drives.step(dt)


def _handlers(holder: dict[str, Any], bus: Cia402Bus) -> dict[str, Any]:
    """Injected faults on the simulated drives / the host's bus (``--inject``)."""

    def sim() -> Any:
        return holder["sim"]

    n = bus.n
    return {
        "drop-feedback": lambda: sim().drop_feedback(10 * n),  # 10 ticks of TPDOs
        "corrupt-frame": lambda: sim().corrupt_feedback(10 * n),
        "bus-off": lambda: sim().send_bus_off(),
        "drive-fault": lambda: sim().inject_drive_fault(0, 0x2310),
        "kill-firmware": lambda: sim().stop_responding(),
        "encoder-jump": lambda: sim().inject_encoder_jump(0, 100_000),
        "estop": lambda: setattr(bus, "estop_requested", "emergency stop (injected)"),
    }
