"""Opening non-default rigs for a scenario: the vision tracker on the sim, CAN, serial.

Kept apart from :mod:`paradapt.experiment` so that the default sim run imports
neither OpenCV nor python-can.
"""

from __future__ import annotations

from typing import Any

from hal.base import Rig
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
    from hal.backends import open_hardware_rig

    return open_hardware_rig(b, scn, opts)
