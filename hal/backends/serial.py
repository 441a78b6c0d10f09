"""The ``serial`` HAL backend: the drive protocol over pyserial (COBS + CRC-16 frames).

The backend opens the configuration's port (``hardware.serial.port``: a device path
or any pyserial URL) and speaks to whatever answers on it: the real drives behind a
USB-serial adapter on the lab PC, or the simulated firmware process that the rig's
composer attached (a :class:`hal.backends.common.Peer` whose ``start`` spawns it and
returns the port to open; ``paradapt.backends`` with ``sim_backend.attach.serial_peer``).

Host-side faults are injected at the lowest seam, a
:class:`firmware_bridge.faults.FaultySerial` between the link and the port
(drop-feedback, corrupt-frame, garbage-bytes); the others are the peer's.

Kernel work queues (``hardware.loop.route_workqueues``, default off): bytes from a tty
(a USB-serial adapter, a pty) reach the reader through a worker of an unbound kernel
work queue, which the scheduler may wake on a CPU that is slow to wake. On the lab PC
the opt-in routes those workers to the loop's CPU for the run and gives the mask back
on shutdown (:func:`hal.rt.route_unbound_workqueues`; ``deploy/route-workqueues.sh``
does it at boot instead). It writes a system-wide setting, so it is never the default,
and the simulation does not need it (its link is a socketpair).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from firmware_bridge import busload
from firmware_bridge.faults import FaultySerial
from firmware_bridge.links import Link, SerialLink
from hal.backends import hardware_tracker
from hal.backends.common import (
    DriveBus,
    FaultableTracker,
    Injector,
    LinkDrives,
    LinkEncoders,
    Peer,
)
from hal.base import Rig, Tracker
from hal.config import HardwareConfig
from hal.rt import restore_unbound_workqueues, route_unbound_workqueues


def open_serial_rig(cfg: HardwareConfig, home_m: Sequence[float] | np.ndarray, hold_n: Sequence[float],
                    schedule: Sequence[tuple[str, float]] = (), *, peer: Peer | None = None,
                    handshake_timeout_s: float = 5.0, cameras: bool = True) -> Rig:
    """The serial rig (devices UNCONFIGURED; nothing is opened before ``configure``).

    Args:
        cfg: the validated hardware configuration (:func:`hal.backends.resolve_config`).
        home_m: actuator lengths at the homing pose, m (latched at activation).
        hold_n: holding tensions, N (enable, safe stop).
        schedule: injected faults [(kind, t_s)] (:func:`common.parse_injections`).
        peer: the simulated firmware attached to the port, or None for hardware.
        handshake_timeout_s: deadline of the configuration and enable handshakes, s.
    """
    holder: dict[str, Any] = {}
    loop_cpu = peer.loop_cpu if peer is not None else cfg.loop_cpu

    def open_link() -> Link:
        if cfg.route_workqueues and loop_cpu is None:
            holder["workqueue_note"] = ("not routed: hardware.loop.route_workqueues needs "
                                        "hardware.loop.cpu")
        elif cfg.route_workqueues:
            holder["workqueues"], holder["workqueue_note"] = route_unbound_workqueues(loop_cpu)
        try:
            port = peer.start() if peer is not None else cfg.serial_port
            if isinstance(port, str):
                link = SerialLink.open(port, cfg.serial_baudrate, rate_hz=cfg.rate_hz,
                                       n_drives=cfg.n_drives)
            else:  # an open port the peer made (the simulation's socketpair): it paces
                # no bytes by a baud rate, so the load is recorded, not refused
                load = busload.check_serial_fits(cfg.rate_hz, cfg.n_drives,
                                                 cfg.serial_baudrate, max_load=math.inf)
                link = SerialLink(port)  # type: ignore[arg-type]
                link.load = load
        except BaseException:
            on_close()
            raise
        faulty = FaultySerial(link.port)
        link.port = faulty
        holder["faulty"] = faulty
        return link

    def on_close() -> None:
        try:
            if peer is not None:
                peer.stop()
        finally:
            restore_unbound_workqueues(holder.pop("workqueues", None))

    bus = DriveBus(open_link, cfg, "serial", handshake_timeout_s=handshake_timeout_s,
                   on_close=on_close)
    handlers = {**(peer.handlers if peer is not None else {}), **_handlers(holder)}
    handlers["estop"] = lambda: setattr(bus, "estop_requested", "emergency stop (injected)")
    injector = Injector(schedule, handlers)
    bus.injector = injector
    drives = LinkDrives(bus, hold_n)
    encoders = LinkEncoders(bus, np.asarray(home_m, dtype=float))
    # the firmware answers within ~0.2 ms typically but a few ms now and then on a
    # loaded machine: a read may wait up to 30 % of a period for the rest of the tick's
    # feedback
    encoders.feedback_wait_s = 0.3 / cfg.rate_hz
    tracker: Tracker = peer.tracker if peer is not None and peer.tracker is not None else (
        hardware_tracker(cfg, cameras))
    if schedule:
        tracker = FaultableTracker(tracker, injector)
    info: dict[str, Any] = {**(peer.info if peer is not None else {})}
    return Rig(drives, encoders, tracker, "serial", lockstep=None,
               truth=peer.truth if peer is not None else None,
               info={**info, "bus": bus, "injector": injector, "config": cfg,
                     "mode": "realtime", "loop_cpu": loop_cpu,
                     "sim_shares_loop_cpu": peer is not None and loop_cpu is not None,
                     # what open_link tuned for the run ("workqueue_note" for run.json)
                     "link_tuning": holder})


def _handlers(holder: dict[str, Any]) -> dict[str, Any]:
    """Host-side injected faults, at the port."""
    def faulty() -> FaultySerial:
        return holder["faulty"]

    def garbage() -> None:
        # line noise: 1 kB of random bytes (a few 0x00 among them cut it into
        # several bad frames, and the first real frame after it is broken too)
        rng = np.random.default_rng(0)
        faulty().inject_garbage(bytes(rng.integers(0, 256, 1024, dtype=np.uint8)))

    return {
        "drop-feedback": lambda: faulty().drop_rx_frames(300),  # 100 ticks
        "corrupt-frame": lambda: faulty().corrupt_rx(20),
        "garbage-bytes": garbage,
    }
