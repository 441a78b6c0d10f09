"""The ``sim`` HAL backend: drives, encoders and tracker over one simulated plant.

In lockstep mode the loop calls ``rig.lockstep.advance(dt)`` instead of sleeping,
so a run is deterministic for a seed and runs as fast as the CPU allows. The
tracker is the sensor model of :mod:`sim_backend.sensors` (``tracker="ideal"``) or
any :class:`hal.base.Tracker` given by ``tracker_factory(truth_fn)`` (for example
the vision pipeline closing the loop from rendered pixels).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from control.robots.base import ParameterSet, RobotModel
from hal.base import (
    Drives,
    DriveStatus,
    Encoders,
    EncoderSample,
    Rig,
    Status,
    Tracker,
    TrackerSample,
)
from sim_backend.plant import Plant
from sim_backend.sensors import CameraModel, EncoderModel


@dataclass
class SimSpec:
    """Everything the simulated rig needs.

    Attributes:
        robot, true_params: the model and the plant's true parameters.
        x0: initial task position (the homing pose), SI.
        encoder: encoder model; camera: camera model settings (rate_hz, noise_m,
            latency_s, dropout); velocity_noise: std of the velocity sensor (SI/s).
        substep_s: plant integration step, s.
        seed: seed of every random stream of the rig.
        reversed_drives: actuators (0-based) mounted the other way: their effort acts
            reversed (a cable gets none: it cannot push) and their count runs the other
            way (scenario ``sim.reversed_drives``, to test the polarity check).
    """

    robot: RobotModel
    true_params: ParameterSet
    x0: np.ndarray
    encoder: EncoderModel = field(default_factory=EncoderModel)
    camera: dict[str, float] = field(default_factory=dict)
    velocity_noise: float = 0.0
    substep_s: float = 5e-4
    seed: int = 0
    reversed_drives: tuple[int, ...] = ()


def reversed_drives(built: Any, n_drives: int) -> tuple[int, ...]:
    """The scenario's ``sim.reversed_drives`` (1-based) as 0-based drive indices.

    Raises:
        ValueError: a drive number the robot does not have.
    """
    nums = list((getattr(built.scenario, "sim", None) or {}).get("reversed_drives") or ())
    bad = [k for k in nums if not 1 <= k <= n_drives]
    if bad:
        raise ValueError(f"sim.reversed_drives={nums}: drive(s) {bad} do not exist; allowed: "
                         f"1..{n_drives}")
    return tuple(k - 1 for k in nums)


class SimWorld:
    """The plant, its sensors and simulated time."""

    def __init__(self, spec: SimSpec) -> None:
        self.spec = spec
        self.rng = np.random.default_rng(spec.seed)
        self.plant = Plant(spec.robot, spec.true_params, spec.x0, substep_s=spec.substep_s)
        self.q_home = self.plant.actuator_positions()
        self.t = 0.0
        self.enabled = False

    def advance(self, dt: float) -> None:
        """Move simulated time on by dt (lockstep)."""
        self.plant.advance(dt)
        self.t += dt

    def truth(self) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """True (x, xdot)."""
        return self.plant.x, self.plant.xdot

    def velocity(self) -> np.ndarray:
        """The velocity sensor (Remark 1 only)."""
        v = np.asarray(self.plant.xdot)
        if self.spec.velocity_noise:
            v = v + self.rng.standard_normal(len(v)) * self.spec.velocity_noise
        return v


class SimDrives(Drives):
    """Tension (or torque) setpoints applied to the plant at once.

    Holding brakes: :meth:`engage_brakes` commands the plant's drum brakes closed
    (:meth:`sim_backend.plant.Plant.command_brakes`: they hold after their engage time);
    a disable or an emergency stop after it leaves them closed. Without that call the
    brakes are never used (the stop of a robot that does not hang on its cables)."""

    def __init__(self, world: SimWorld) -> None:
        super().__init__(world.spec.robot.m)
        self.world = world
        self._no_faults = [0] * self.count
        self._braking = False

    def _on_activate(self) -> None:
        self._braking = False
        self.world.plant.command_brakes([False] * self.count)
        self.world.enabled = True

    def _on_deactivate(self) -> None:
        self.world.plant.set_efforts([0.0] * self.count)
        self.world.enabled = False

    def _engage_brakes(self, t: float) -> Status:
        self._braking = True
        self.world.plant.command_brakes([True] * self.count)
        return Status.OK

    def brakes_closed(self) -> list[bool]:
        return self.world.plant.brakes_closed

    def measured_effort(self) -> tuple[float, ...]:
        """The efforts acting at the actuators now (N or N·m)."""
        return self.world.plant.efforts

    def _write(self, t: float, effort: np.ndarray) -> Status:
        rev = self.world.spec.reversed_drives
        if rev:
            effort = np.array(effort, dtype=float)
            effort[list(rev)] *= -1.0
        self.world.plant.set_efforts(effort)
        return Status.OK

    def status(self) -> DriveStatus:
        """Enable state, no fault bits (the plain sim has no drive faults), effort as current."""
        u = self.world.plant.efforts
        return DriveStatus([self.world.enabled] * self.count, self._no_faults, list(u))

    def fault_bits(self) -> list[int]:
        """The plain sim models no drive faults (the simulated firmware does)."""
        return self._no_faults

    def emergency_stop(self) -> None:
        self.world.plant.set_efforts([0.0] * self.count)
        self.world.enabled = False


class SimEncoders(Encoders):
    """Quantised actuator positions (see :class:`~sim_backend.sensors.EncoderModel`),
    a fresh sample every call."""

    def __init__(self, world: SimWorld) -> None:
        super().__init__()
        self.world = world
        self._res = world.spec.encoder.resolution
        self._inv_res = 1.0 / self._res
        self._home = tuple(float(v) for v in world.q_home)

    def _read(self, t: float) -> tuple[Status, EncoderSample | None]:
        res = self._res
        inv = self._inv_res
        home = self._home
        qs = self.world.plant.actuator_tuple()
        m = len(home)
        rev = self.world.spec.reversed_drives
        if rev:  # a reversed count: home − (q − home)
            qs = tuple(2.0 * home[i] - q if i in rev else q for i, q in enumerate(qs))
        if m == len(qs) == 2:  # two or three actuators: the same arithmetic, unrolled
            h0, h1 = home
            c0, c1 = round((qs[0] - h0) * inv), round((qs[1] - h1) * inv)
            return Status.OK, EncoderSample([h0 + c0 * res, h1 + c1 * res], t, [c0, c1])  # type: ignore[arg-type]
        if m == len(qs) == 3:
            h0, h1, h2 = home
            c0, c1 = round((qs[0] - h0) * inv), round((qs[1] - h1) * inv)
            c2 = round((qs[2] - h2) * inv)
            return Status.OK, EncoderSample([h0 + c0 * res, h1 + c1 * res, h2 + c2 * res], t,  # type: ignore[arg-type]
                                            [c0, c1, c2])
        counts = [round((q - h) * inv) for q, h in zip(qs, home, strict=True)]
        q_meas = [h + c * res for h, c in zip(home, counts, strict=True)]
        return Status.OK, EncoderSample(q_meas, t, counts)  # type: ignore[arg-type]


class SimTracker(Tracker):
    """The camera model: noisy samples at the camera rate, delivered after the latency."""

    def __init__(self, world: SimWorld) -> None:
        super().__init__()
        self.world = world
        cam = dict(world.spec.camera)
        self.camera = CameraModel(rng=np.random.default_rng([world.spec.seed, 1]), **cam)
        self._last: TrackerSample | None = None

    def _read(self, t: float) -> tuple[Status, TrackerSample | None]:
        cam = self.camera
        due = t + 1e-9  # CameraModel.due and .deliver's test, inlined (every cycle)
        while cam._next_frame / cam.rate_hz <= due:
            cam.capture(t, self.world.plant.x)
        pending = cam._pending
        if not pending or pending[0][0] + cam.latency_s > due:
            return Status.STALE, self._last
        got = cam.deliver(t)
        if got is None:
            return Status.STALE, self._last
        t_cap, seq, x = got
        self._last = TrackerSample(x, t_cap, seq)
        return Status.OK, self._last


class _Lockstep:
    def __init__(self, world: SimWorld) -> None:
        self.world = world
        #: the world's own method: one call less a cycle than a method calling it
        self.advance: Callable[[float], None] = world.advance


def open_sim_rig(spec: SimSpec, tracker: str = "ideal",
                 tracker_factory: Callable[[Callable[[], np.ndarray]], Tracker] | None = None,
                 **_: object) -> Rig:
    """Build the sim rig (lockstep).

    Args:
        spec: see :class:`SimSpec`.
        tracker: "ideal" (the camera model) or "custom" with ``tracker_factory``.
        tracker_factory: builds a Tracker from a truth function returning the true x.
    """
    world = SimWorld(spec)
    if tracker_factory is not None:
        trk: Tracker = tracker_factory(lambda: np.asarray(world.plant.x))
    elif tracker == "ideal":
        trk = SimTracker(world)
    else:
        raise ValueError(f"sim tracker={tracker!r} unknown; allowed: ideal (or a tracker_factory)")
    return Rig(SimDrives(world), SimEncoders(world), trk, "sim", lockstep=_Lockstep(world),
               truth=world.truth, info={"world": world})
