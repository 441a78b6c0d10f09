"""The ``can`` HAL backend: the drive protocol over any python-can interface.

``interface="virtual"`` runs the simulated firmware
(:class:`sim_backend.firmware.VirtualCanFirmware`) on the same virtual channel,
attached to the robot's plant with its true parameters: in lockstep
(``lockstep=True``: the loop's LockstepClock steps firmware and plant, deterministic)
or in real time (firmware thread, the loop on the real-time clock). Any other
interface (socketcan on the lab PC) talks to the real drives and tracks with the
stereo cameras of the configuration (:func:`hal.tracker_vision.camera_tracker_from_config`).
"""

from __future__ import annotations

import sys
import time
import uuid
from collections.abc import Sequence
from typing import Any

from firmware_bridge.codec import DriveScaling, EncoderScaling
from firmware_bridge.faults import FaultyBus
from firmware_bridge.links import CanLink, Link
from hal.backends import (
    camera_model,
    check_against_model,
    check_injection_times,
    hardware_tracker,
    pin_calling_thread,
    resolve_config,
    restore_affinity,
    sim_firmware_cpu,
    sim_watchdog,
)
from hal.backends.can_capture import capture_link, capture_request, python_can_defaults
from hal.backends.common import (
    DriveBus,
    FaultableTracker,
    Injector,
    LinkDrives,
    LinkEncoders,
    TruthCameraTracker,
    parse_injections,
)
from hal.base import Rig, Tracker
from hal.config import HardwareConfigError
from hal.errors import ConfigureError


class _Lockstep:
    """Moves simulated time: the firmware handles the tick's frames, then the plant runs."""

    def __init__(self, holder: dict[str, Any]) -> None:
        self.holder = holder

    def advance(self, dt: float) -> None:
        fw = self.holder.get("fw")
        if fw is not None:
            fw.step(dt)


def open_can_rig(built: Any, interface: str | None = None, channel: str | None = None,
                 config: str | None = None, lockstep: bool = False,
                 inject: Sequence[str] = (), keep_history: bool = False,
                 rt: bool = True, handshake_timeout_s: float = 2.0, can_log: str | None = None,
                 **opts: Any) -> Rig:
    """Build the CAN rig for the built scenario ``built`` (devices UNCONFIGURED).

    ``can_log``: capture every frame there; python-can's own configuration applies
    without ``interface`` and ``config`` (:mod:`hal.backends.can_capture`).

    Raises:
        HardwareConfigError: bad options or configuration (nothing opened).
    """
    interface, channel, opts = python_can_defaults(interface, channel, config, opts)
    capture = capture_request(can_log)
    all_opts = {"interface": interface, "channel": channel, "config": config, **opts}
    cfg = resolve_config({k: v for k, v in all_opts.items() if v is not None}, "can")
    home, hold = check_against_model(cfg, built)
    schedule = parse_injections(inject, "can")
    check_injection_times(schedule, float(built.scenario.duration_s))
    sim = cfg.can_interface == "virtual"
    if lockstep and not sim:
        raise HardwareConfigError(f"lockstep needs --interface virtual (the simulated firmware); "
                                  f"interface is {cfg.can_interface!r}")
    if sim and not lockstep:
        cfg = sim_watchdog(cfg, opts)
    if sim and channel is None:
        # a private channel: two rigs in one process must not hear each other
        cfg = _replace(cfg, can_channel=f"paradapt-{uuid.uuid4().hex[:8]}")
    holder: dict[str, Any] = {}
    plant = None
    # in real time the simulated firmware thread shares the loop's CPU (sim_firmware_cpu)
    loop_cpu = sim_firmware_cpu(cfg) if sim and not lockstep else cfg.loop_cpu
    if sim:
        from sim_backend.firmware_rig import RecordingPlant
        from sim_backend.plant import Plant

        plant = RecordingPlant(Plant(built.robot, built.true, built.x_home,
                                     substep_s=built.scenario.plant_substep_s), keep_history)
    if not sim and schedule:
        raise HardwareConfigError("--inject needs the simulated firmware (--interface virtual)")

    def open_link() -> Link:
        if sim:
            from sim_backend.firmware import FirmwareConfig, VirtualCanFirmware
            from sim_backend.firmware_rig import realtime_can_firmware

            d0 = cfg.drives[0]
            if plant is None:
                raise ConfigureError("the simulated firmware has no plant to drive")
            make: Any = VirtualCanFirmware if lockstep else realtime_can_firmware
            fw = make(plant, cfg.can_channel, FirmwareConfig(
                n_drives=cfg.n_drives, current_limit_ma=d0.current_limit_ma,
                scaling=DriveScaling(d0.drum_radius_m, d0.torque_constant_nm_per_a),
                encoder=EncoderScaling(ppr=cfg.encoder_counts_per_rev // 4, quadrature=4,
                                       drum_radius_m=d0.drum_radius_m)))
            holder["fw"] = fw
            link = CanLink.open("virtual", cfg.can_channel, cfg.can_bitrate,
                                rate_hz=cfg.rate_hz, n_drives=cfg.n_drives)
            faulty = FaultyBus(link.bus)
            link.bus = faulty
            holder["faulty"] = faulty
            if not lockstep:
                # the firmware thread must get the GIL within a fraction of a period,
                # and from a thread on the loop's own CPU (it inherits the pinning)
                holder["switch"] = sys.getswitchinterval()
                sys.setswitchinterval(1e-4)
                holder["affinity"] = pin_calling_thread(loop_cpu)
                fw.start(1.0 / cfg.rate_hz)
            return capture_link(link, capture, cfg.can_channel)
        return capture_link(CanLink.open(cfg.can_interface, cfg.can_channel, cfg.can_bitrate,
                                         rate_hz=cfg.rate_hz, n_drives=cfg.n_drives),
                            capture, cfg.can_channel)

    def on_close() -> None:
        fw = holder.pop("fw", None)
        if fw is not None:
            holder["stats"] = fw.core.stats
            holder["states"] = [d.state for d in fw.core.drives]
            fw.close()
        if "switch" in holder:
            sys.setswitchinterval(holder.pop("switch"))
        restore_affinity(holder.pop("affinity", None))

    def kick() -> None:
        fw = holder.get("fw")
        if fw is not None:
            fw.process_pending()

    def catch_up(t: float) -> None:
        fw = holder.get("fw")
        clock = holder.get("clock")
        if fw is not None and clock is not None:
            # the tick's deadline on the monotonic clock: latch the encoders there
            until = time.monotonic() - clock.now() + t if hasattr(clock, "now") else None
            fw.catch_up(until)

    # Real time: the firmware thread keeps simulated time (plant, watchdog, heartbeats)
    # but the tick's SYNC is answered in the loop's thread right after the batch
    # (firmware_rig.realtime_can_firmware): on this shared 2-core VM a Python thread
    # waits for the GIL or a CPU for several ms now and then, which would read as
    # stale feedback although nothing is wrong with the protocol.
    bus = DriveBus(open_link, cfg, "can", kick=kick if lockstep else None,
                   handshake_timeout_s=handshake_timeout_s, on_close=on_close,
                   after_tick=catch_up if sim and not lockstep else None)
    injector = Injector(schedule, _handlers(holder, bus))
    bus.injector = injector
    drives = LinkDrives(bus, hold)
    encoders = LinkEncoders(bus, home)
    tracker: Tracker
    if sim:
        assert plant is not None
        tracker = TruthCameraTracker(lambda: plant.x, camera_model(built, 1),
                                     sync=None if lockstep else catch_up)
        truth = lambda: (plant.x, plant.xdot)  # noqa: E731
    else:
        tracker = hardware_tracker(cfg)
        truth = None
    if schedule:
        tracker = FaultableTracker(tracker, injector)
    return Rig(drives, encoders, tracker, "can", lockstep=_Lockstep(holder) if lockstep else None,
               truth=truth, info={"bus": bus, "firmware": holder, "plant": plant, "capture": capture,
                                  "loop_cpu": loop_cpu,
                                  "injector": injector, "config": cfg,
                                  "mode": "lockstep" if lockstep else "realtime"})


def _replace(cfg: Any, **kw: Any) -> Any:
    import dataclasses

    return dataclasses.replace(cfg, **kw)


def _handlers(holder: dict[str, Any], bus: DriveBus) -> dict[str, Any]:
    """Injected link faults on the simulated firmware / the host's bus wrapper."""

    def fw() -> Any:
        return holder["fw"]

    n = bus.n
    return {
        # ten ticks of feedback lost: more than the 3-cycle staleness limit
        "drop-feedback": lambda: fw().drop_feedback(10 * n),
        # a burst of frames the controller rejects (CRC): error frames replace them
        "corrupt-frame": lambda: fw().corrupt_feedback(10 * n),
        "bus-off": lambda: fw().send_bus_off(),
        "drive-fault": lambda: fw().inject_drive_fault(0),
        "kill-firmware": lambda: fw().stop_responding(),
        "encoder-jump": lambda: fw().inject_encoder_jump(0, 100_000),
        "estop": lambda: setattr(bus, "estop_requested", "emergency stop (injected)"),
    }
