"""Glue between the robot plant and the simulated drive firmware (simulation only).

* :class:`RecordingPlant` wraps :class:`sim_backend.plant.Plant` as the firmware's
  ``PlantPort`` and records the tensions the firmware actually applied, so tests can
  check the limits at the cable, not only what the host sent.
* :func:`plant_from_env` is the ``--plant`` factory of ``python -m
  sim_backend.firmware_proc`` for the serial backend: it builds the robot's plant with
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
from firmware_bridge.codec import Frame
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
    """Factory for ``firmware_proc --plant sim_backend.firmware_rig:plant_from_env``.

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


def raise_priority(pid: int = 0, priority: int = 70) -> bool:
    """SCHED_FIFO ``priority`` for thread/process ``pid`` (0: the calling thread) when
    permitted; True if it took effect. The simulated firmware answers within a period
    on a loaded machine only with it (the callers give it the loop's priority)."""
    try:
        os.sched_setscheduler(pid, os.SCHED_FIFO, os.sched_param(priority))
    except (OSError, AttributeError):
        return False
    return True


#: how often the real-time firmware thread wakes on its own when no frame comes, s (well
#: below the 20 ms default watchdog, so a silent host is still caught within a few ms)
IDLE_WAKE_S = 0.004


def realtime_can_firmware(*args: object, priority: int = 70, **kwargs: object) -> object:
    """A :class:`sim_backend.firmware.VirtualCanFirmware` for real-time runs in-process.

    Same arguments, plus the SCHED_FIFO ``priority`` of its thread (when permitted,
    :func:`raise_priority`). The thread is fed by the bus, off the control loop's
    critical path: it blocks on the virtual bus and, for each frame that arrives, first
    moves simulated time on to now (plant, watchdog, heartbeats) and then handles it,
    so a SYNC latches the encoders and applies the setpoints when it is received, as a
    drive does; with no frame for :data:`IDLE_WAKE_S` it wakes to keep time (the
    watchdog trips on time when the host falls silent). Run it on the loop's CPU just
    below the loop's SCHED_FIFO priority: it runs while the loop sleeps between cycles,
    never inside the host's cycle (the host's own work is what ``host_work_us``
    measures), and the loop preempts it on waking.
    """
    import time

    from sim_backend.firmware import VirtualCanFirmware

    class _RtFirmware(VirtualCanFirmware):
        def _run(self, period_s: float) -> None:
            raise_priority(0, priority)
            bus, stop, core = self.bus, self._stop, self.core
            mono = time.monotonic
            last = mono()
            while not stop.is_set():
                msg = bus.recv(timeout=IDLE_WAKE_S)
                with self._lock:
                    now = mono()
                    if msg is not None:
                        core.host_bytes_at(now)
                    if now > last:
                        self._emit(core.advance(now - last))
                        last = now
                    while msg is not None:
                        if not (msg.is_error_frame or msg.is_extended_id or msg.is_remote_frame):
                            self._emit(core.handle(Frame(msg.arbitration_id, bytes(msg.data))))
                        msg = bus.recv(timeout=0.0)

    return _RtFirmware(*args, **kwargs)  # type: ignore[arg-type]


# the kernel work-queue routing moved to hal.rt (an opt-in of the lab PC, never of a
# simulation); these names stay for existing callers
from hal.rt import (  # noqa: E402, F401
    WORKQUEUE_CPUMASK,
    read_unbound_workqueue_mask,
    restore_unbound_workqueues,
    route_unbound_workqueues,
)
