"""The robot's plant behind the simulated drives (simulation only).

* :class:`RecordingPlant` wraps :class:`sim_backend.plant.Plant` as the firmware's
  ``PlantPort`` (the simulated CiA 402 drives' and ODrives' too) and records the tensions
  the firmware actually applied, so tests can check the limits at the cable, not only
  what the host sent.
* :func:`plant_from_env` is the ``--plant`` factory of ``python -m
  sim_backend.firmware.process`` for the serial backend: it builds the robot's plant with
  its true parameters from the JSON in :data:`ENV_VAR` (set by the parent), and its
  ``truth()`` — published through ``--truth-shm`` — carries ``(x, xdot, applied)``
  with ``applied = (max tension, min non-zero tension, setpoint calls)`` in N.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Sequence
from typing import Any

import numpy as np

from control.robots.base import ParameterSet
from sim_backend.plant import Plant

#: environment variable with the child plant's spec: {"robot", "x0", "substep_s", "engine"}
ENV_VAR = "PARADAPT_FIRMWARE_PLANT"


class RecordingPlant:
    """A :class:`Plant` behind the firmware's PlantPort, recording the applied tensions.

    Attributes:
        applied_max_n: largest tension applied so far, N.
        applied_min_nonzero_n: smallest non-zero tension applied so far, N (inf if none).
        history: (plant time s, tensions N) at every change, when ``keep_history``.
    """

    def __init__(self, plant: Plant, keep_history: bool = False) -> None:
        self.plant = plant
        self.applied_max_n = -math.inf
        self.applied_min_nonzero_n = math.inf
        self.calls = 0
        self.keep_history = keep_history
        self.history: list[tuple[float, tuple[float, ...]]] = []
        self.resting = True
        self._rest_u: tuple[float, ...] | None = None

    @property
    def x(self) -> tuple[float, ...]:
        return self.plant.x

    @property
    def xdot(self) -> tuple[float, ...]:
        return self.plant.xdot

    def set_efforts(self, efforts: Sequence[float]) -> None:
        """Apply (and record) the tensions the firmware's drives produce, N."""
        u = tuple(float(v) for v in efforts)
        self.calls += 1
        for v in u:
            if v > self.applied_max_n or not math.isfinite(v):
                self.applied_max_n = v
            if v != 0.0 and v < self.applied_min_nonzero_n:
                self.applied_min_nonzero_n = v
        if self.keep_history and (not self.history or self.history[-1][1] != u):
            self.history.append((self.plant.t, u))
        if self.resting and any(v > 0.0 for v in u):
            # the enable tensions only take up the slack; the controller's first
            # different setpoint lifts the robot off its homing support
            if self._rest_u is None:
                self._rest_u = u
            elif u != self._rest_u:
                self.resting = False
        self.plant.set_efforts(u)

    def command_brakes(self, closed: Sequence[bool]) -> None:
        """The drums' holding brakes (:meth:`sim_backend.plant.Plant.command_brakes`)."""
        self.plant.command_brakes(closed)

    @property
    def brakes_closed(self) -> list[bool]:
        return self.plant.brakes_closed

    def advance(self, dt_s: float) -> None:
        """Integrate, except while the robot still rests at the homing pose: it sits on
        its homing support (as on the lab robot) until the drives apply tensions other
        than the enable tensions, so the time a real-time firmware runs before the
        control loop's first cycle is not a fall."""
        if self.resting:
            return
        self.plant.advance(dt_s)

    def actuator_positions(self) -> np.ndarray:
        return self.plant.actuator_positions()

    def truth(self) -> tuple[tuple[float, ...], tuple[float, ...], tuple[float, float, float]]:
        """(x, xdot, (applied max N, applied min non-zero N, calls))."""
        return self.plant.x, self.plant.xdot, (self.applied_max_n, self.applied_min_nonzero_n,
                                               float(self.calls))


def plant_spec_json(robot: str, x0: Sequence[float], substep_s: float,
                    engine: str = "paradapt", params: ParameterSet | None = None,
                    description: str | None = None) -> str:
    """The :data:`ENV_VAR` value for :func:`plant_from_env` (``engine``: see
    :mod:`sim_backend.engines`; ``params``: the plant's true parameters, the robot as
    built; None: the robot's own ``true_parameters()``; ``description``: a described
    robot's :func:`control.robots.described.description_to_json`, which the firmware
    process builds the robot from)."""
    spec: dict[str, object] = {"robot": robot, "x0": [float(v) for v in x0],
                               "substep_s": substep_s, "engine": engine}
    if description is not None:
        spec["description"] = description
    if params is not None:
        spec["kin"] = [float(v) for v in params.kin]
        spec["dyn"] = [float(v) for v in params.dyn]
    return json.dumps(spec)


def plant_from_env(n_drives: int) -> RecordingPlant:
    """Factory of ``python -m sim_backend.firmware.process --plant
    sim_backend.firmware.robot_plant:plant_from_env``.

    Raises:
        ValueError: :data:`ENV_VAR` missing or its robot has another actuator count.
    """
    from control.robots import get_robot

    raw = os.environ.get(ENV_VAR)
    if not raw:
        raise ValueError(f"{ENV_VAR} is not set (the parent process sets the plant's spec)")
    spec = json.loads(raw)
    name = str(spec["robot"])
    robot: Any
    if "description" in spec:  # a described robot: its description, as data
        from control.robots.described import DescribedCableRobot, description_from_json

        robot = DescribedCableRobot(description_from_json(str(spec["description"])))
    else:
        robot = get_robot(name)
    if robot.m != n_drives:
        raise ValueError(f"robot {robot.name} has {robot.m} actuators, --drives is {n_drives}")
    params = robot.true_parameters()
    if "kin" in spec:
        params = ParameterSet(np.asarray(spec["kin"], dtype=float),
                              np.asarray(spec["dyn"], dtype=float))
        from control.robots.kamal import KamalOlMolk

        if isinstance(robot, KamalOlMolk):  # its plant model is built for its frame
            robot = KamalOlMolk(float(params.kin[0]), float(params.kin[1]),
                                float(params.dyn[0]))
    from sim_backend.engines import make_plant

    plant = make_plant(robot, params, spec["x0"], substep_s=float(spec["substep_s"]),
                       engine=str(spec.get("engine", "paradapt")))
    return RecordingPlant(plant)
