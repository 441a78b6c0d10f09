"""The ``can`` HAL backend: the drive protocol over any python-can interface.

The backend opens the configuration's bus (``hardware.can``: interface, channel,
bitrate) and speaks to whatever answers on it: the real drives over socketcan on the
lab PC, or the simulated firmware that the rig's composer attached to the same
``virtual`` channel (a :class:`hal.backends.common.Peer`; ``paradapt.backends`` with
``sim_backend.attach.can_peer``), in lockstep or in real time. Without a peer the
tracker is the configuration's stereo cameras
(:func:`hal.tracker_vision.camera_tracker_from_config`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from firmware_bridge.busload import MAX_LOAD
from firmware_bridge.links import CanLink, Link
from hal.backends import hardware_tracker
from hal.backends.can_capture import capture_link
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


def open_can_rig(cfg: HardwareConfig, home_m: Sequence[float] | np.ndarray, hold_n: Sequence[float],
                 schedule: Sequence[tuple[str, float]] = (), *, peer: Peer | None = None,
                 handshake_timeout_s: float = 2.0, capture: dict | None = None,
                 cameras: bool = True) -> Rig:
    """The CAN rig (devices UNCONFIGURED; nothing is opened before ``configure``).

    Args:
        cfg: the validated hardware configuration (:func:`hal.backends.resolve_config`).
        home_m: actuator lengths at the homing pose, m (latched at activation).
        hold_n: holding tensions, N (enable, safe stop).
        schedule: injected faults [(kind, t_s)] (:func:`common.parse_injections`).
        peer: simulated drives attached to the channel, or None for hardware.
        handshake_timeout_s: deadline of the configuration and enable handshakes, s.
        capture: a frame capture (:func:`hal.backends.can_capture.capture_request`): every
            frame sent and received is written there; None or empty: no capture.
        cameras: False: no stereo tracker (:class:`hal.backends.NoTracker`), for homing.
    """
    capture = capture if capture is not None else {}
    def open_link() -> Link:
        if peer is not None:
            peer.start()
        try:
            # a lockstep peer carries each tick's frames without bus timing (nothing it
            # models depends on the bitrate): the bus-load check is for real time
            unpaced = peer is not None and peer.lockstep is not None
            return capture_link(CanLink.open(cfg.can_interface, cfg.can_channel, cfg.can_bitrate,
                                             rate_hz=cfg.rate_hz, n_drives=cfg.n_drives,
                                             max_load=math.inf if unpaced else MAX_LOAD,
                                             **cfg.can_options),
                                capture, cfg.can_channel)
        except Exception:
            if peer is not None:
                peer.stop()
            raise

    bus = DriveBus(open_link, cfg, "can", kick=peer.kick if peer is not None else None,
                   handshake_timeout_s=handshake_timeout_s,
                   on_close=peer.stop if peer is not None else None)
    handlers = dict(peer.handlers) if peer is not None else {}
    handlers["estop"] = lambda: setattr(bus, "estop_requested", "emergency stop (injected)")
    injector = Injector(schedule, handlers)
    bus.injector = injector
    drives = LinkDrives(bus, hold_n)
    encoders = LinkEncoders(bus, np.asarray(home_m, dtype=float))
    lockstep = peer.lockstep if peer is not None else None
    if lockstep is None:
        # real time: a read may wait up to 30 % of a period for the rest of the tick's
        # feedback (as on serial), blocking, so a late drive — or a simulated one that
        # shares the loop's CPU below its priority and got no CPU while the loop ran late
        # for a few cycles in a row — can still answer within the cycle
        encoders.feedback_wait_s = 0.3 / cfg.rate_hz
    tracker: Tracker = peer.tracker if peer is not None and peer.tracker is not None else (
        hardware_tracker(cfg, cameras))
    if schedule:
        tracker = FaultableTracker(tracker, injector)
    return Rig(drives, encoders, tracker, "can", lockstep=lockstep,
               truth=peer.truth if peer is not None else None,
               info={**(peer.info if peer is not None else {}), "bus": bus,
                     "loop_cpu": peer.loop_cpu if peer is not None else cfg.loop_cpu,
                     "sim_shares_loop_cpu": peer is not None and peer.loop_cpu is not None,
                     "injector": injector, "config": cfg, "capture": capture,
                     "mode": "lockstep" if lockstep is not None else "realtime"})
