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

import numpy as np

from sim_backend.plant import Plant

#: environment variable with the child plant's spec: {"robot", "x0", "substep_s"}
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


def plant_spec_json(robot: str, x0: Sequence[float], substep_s: float) -> str:
    """The :data:`ENV_VAR` value for :func:`plant_from_env`."""
    return json.dumps({"robot": robot, "x0": [float(v) for v in x0], "substep_s": substep_s})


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
    robot = get_robot(spec["robot"])
    if robot.m != n_drives:
        raise ValueError(f"robot {robot.name} has {robot.m} actuators, --drives is {n_drives}")
    plant = Plant(robot, robot.true_parameters(), spec["x0"], substep_s=float(spec["substep_s"]))
    return RecordingPlant(plant)


def raise_priority(pid: int = 0, priority: int = 70) -> bool:
    """SCHED_FIFO ``priority`` for thread/process ``pid`` (0: the calling thread) when
    permitted; True if it took effect. The simulated firmware answers within a period
    on a loaded machine only with it (below the loop's priority 80)."""
    try:
        os.sched_setscheduler(pid, os.SCHED_FIFO, os.sched_param(priority))
    except (OSError, AttributeError):
        return False
    return True


#: how often the real-time firmware thread wakes on its own, s (well below the 20 ms
#: default watchdog, so a silent host is still caught within a few ms)
IDLE_WAKE_S = 0.004


def realtime_can_firmware(*args: object, **kwargs: object) -> object:
    """A :class:`sim_backend.firmware.VirtualCanFirmware` for real-time runs in-process.

    Same arguments. Its thread (SCHED_FIFO when permitted, :func:`raise_priority`)
    wakes every period and, under the firmware's lock, advances simulated time to
    now (plant, watchdog, heartbeats) and answers every frame waiting; the host may
    call ``catch_up()`` right after a tick's batch to do the same at once, so feedback
    does not wait for the thread to get the GIL or a CPU (on a shared VM that can take
    several ms). Frames are always handled in bus order, under the lock.
    """
    import threading
    import time

    from sim_backend.firmware import VirtualCanFirmware

    class _RtFirmware(VirtualCanFirmware):
        def catch_up(self, until_s: float | None = None) -> None:
            """Advance simulated time to ``until_s`` (monotonic; now if None or in the
            future), then answer every frame waiting: a SYNC latches the encoders
            and applies setpoints at ``until_s``, the tick's deadline."""
            with self._lock:
                now = time.monotonic()
                target = now if until_s is None or until_s > now else until_s
                last = getattr(self, "_last_s", None)
                if last is None:
                    self._last_s = target
                elif target > last:
                    self._emit(self.core.advance(target - last))
                    self._last_s = target
                self.process_pending()

        def _run(self, period_s: float) -> None:
            # The host's catch_up() after each batch does the per-tick work; this thread
            # only keeps simulated time (watchdog, heartbeats) when the host falls
            # silent, so it wakes every IDLE_WAKE_S rather than every period: waking each
            # millisecond only contends with the loop for the GIL.
            raise_priority()
            stop: threading.Event = self._stop
            self.catch_up()
            while not stop.wait(max(period_s, IDLE_WAKE_S)):
                self.catch_up()

    return _RtFirmware(*args, **kwargs)  # type: ignore[arg-type]


#: the kernel's CPU mask for unbound work queues (root may write it)
WORKQUEUE_CPUMASK = "/sys/devices/virtual/workqueue/cpumask"


def route_unbound_workqueues(cpu: int | None, path: str = WORKQUEUE_CPUMASK) -> tuple[str | None, str]:
    """Run the kernel's unbound work items on ``cpu`` (the simulated serial link only).

    Returns ``(previous mask, note)``: the mask to give back with
    :func:`restore_unbound_workqueues` (None when nothing was changed) and a one-line
    note of what happened (for run.json). Why: bytes written to a pseudo-terminal are
    handed to the reader by a kernel worker of an *unbound* work queue, which the
    scheduler places on an idle CPU; on a VM whose idle vCPUs take milliseconds to
    wake (this project's CI: haltpoll, ``guest_halt_poll_ns=0``) that hand-over
    stalled 5–7 ms a few times in every 20 s run, past the host's 3-cycle encoder
    staleness limit, while the host loop was on time (12 of 13 default runs stopped).
    With the loop, the firmware process and these workers on one CPU, every default
    20 s run we made finished without a fault (README, "Real time on this VM"). Needs
    root; without it nothing changes. It is a system-wide setting, held only for the
    run and given back on shutdown, also after Ctrl-C or SIGTERM. A host killed with
    SIGKILL cannot give it back: write the mask that ``run.json`` →
    ``firmware.kernel_workqueues`` recorded ("was mask …") back into the file.
    """
    if cpu is None:
        return None, "not routed: no CPU affinity on this platform"
    before = read_unbound_workqueue_mask(path)
    if before is None:
        return None, f"not routed: {path} cannot be read"
    want = format(1 << cpu, "x")
    if before == want:
        return None, f"already on CPU {cpu}"
    try:
        with open(path, "w", encoding="ascii") as f:
            f.write(want)
    except OSError as exc:
        return None, f"not routed ({exc.strerror or exc}): pty hand-overs may stall on an idle CPU"
    return before, f"routed to CPU {cpu} for the run (was mask {before})"


def read_unbound_workqueue_mask(path: str = WORKQUEUE_CPUMASK) -> str | None:
    """The kernel's unbound work-queue CPU mask (hex), or None where it cannot be read."""
    try:
        with open(path, encoding="ascii") as f:
            return f.read().strip()
    except OSError:
        return None


def restore_unbound_workqueues(before: str | None, path: str = WORKQUEUE_CPUMASK) -> None:
    """Give back the mask :func:`route_unbound_workqueues` replaced (no-op for None)."""
    if before is None:
        return
    try:
        with open(path, "w", encoding="ascii") as f:
            f.write(before)
    except OSError:
        pass
