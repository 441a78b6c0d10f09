"""Device roles of the HAL, each a small abstract base with a lifecycle.

The lifecycle follows ros2_control's hardware interface::

    UNCONFIGURED --configure()--> INACTIVE --activate()--> ACTIVE
    ACTIVE --deactivate()--> INACTIVE ; any --shutdown()--> FINALIZED

``configure`` opens communication, ``activate`` enables the drives; every step is
undone by its partner, ``shutdown`` is idempotent and every device is a context
manager whose exit calls ``shutdown``. The public methods do the generic work
(state checks, argument validation) and call one ``_on_*`` / ``_read`` / ``_write``
hook that a backend overrides, like python-can's ``BusABC.recv`` → ``_recv_internal``.

Cyclic calls receive the loop's time ``t`` (s, monotonic, from the loop's clock) and
never raise on the 1 kHz path: they return a status value; the supervisor decides.
"""

from __future__ import annotations

import enum
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from types import TracebackType

import numpy as np

from control.types import Vector
from hal.errors import LifecycleError


class State(enum.Enum):
    """Lifecycle state of a device."""

    UNCONFIGURED = "unconfigured"
    INACTIVE = "inactive"
    ACTIVE = "active"
    FINALIZED = "finalized"


class Status(enum.Enum):
    """Result of a cyclic call (no exception crosses the control path)."""

    OK = "ok"
    STALE = "stale"  # no fresh data this cycle
    FAULT = "fault"  # the device reports a fault; see the device's ``fault`` text
    ERROR = "error"  # communication failed


class Device(ABC):  # noqa: B024 - abstract by intent: roles add the abstract hooks
    """Lifecycle shared by every role."""

    def __init__(self) -> None:
        self.state = State.UNCONFIGURED
        #: last fault description, "" when none
        self.fault = ""

    # lifecycle ---------------------------------------------------------------
    def configure(self) -> None:
        """Open communication (idempotent in INACTIVE).

        Raises:
            hal.errors.ConfigureError: communication could not be opened.
            hal.errors.LifecycleError: called after shutdown.
        """
        if self.state is State.FINALIZED:
            raise LifecycleError("configure() after shutdown()")
        if self.state is State.UNCONFIGURED:
            self._on_configure()
            self.state = State.INACTIVE

    def activate(self) -> None:
        """Enable the device (drives: power stage on). Requires INACTIVE or ACTIVE."""
        if self.state is State.ACTIVE:
            return
        if self.state is not State.INACTIVE:
            raise LifecycleError(f"activate() in state {self.state.value}; configure() first")
        self._on_activate()
        self.state = State.ACTIVE

    def deactivate(self) -> None:
        """Disable the device; communication stays open."""
        if self.state is State.ACTIVE:
            self._on_deactivate()
            self.state = State.INACTIVE

    def shutdown(self) -> None:
        """Deactivate if needed and close communication. Idempotent, never raises LifecycleError."""
        if self.state is State.FINALIZED:
            return
        try:
            self.deactivate()
        finally:
            if self.state is State.INACTIVE:
                self._on_shutdown()
            self.state = State.FINALIZED

    def __enter__(self) -> Device:
        self.configure()
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.shutdown()

    # hooks ---------------------------------------------------------------------
    def _on_configure(self) -> None:  # noqa: B027 - optional hook
        """Backend hook: open communication."""

    def _on_activate(self) -> None:  # noqa: B027
        """Backend hook: enable."""

    def _on_deactivate(self) -> None:  # noqa: B027
        """Backend hook: disable (drives: zero effort, power stage off)."""

    def _on_shutdown(self) -> None:  # noqa: B027
        """Backend hook: close communication."""


@dataclass(slots=True)
class DriveStatus:
    """What the drives reported most recently.

    Attributes:
        enabled: per drive, power stage on.
        fault_bits: per drive, raw fault bits (0 = none).
        current_a: per drive, measured motor current, A.
    """

    enabled: list[bool]
    fault_bits: list[int]
    current_a: list[float]


class Drives(Device):
    """The motor drives: effort setpoints (cable tension N, or joint torque N·m)."""

    def __init__(self, count: int) -> None:
        super().__init__()
        self.count = count

    def write(self, t: float, effort: np.ndarray) -> Status:
        """Send one effort setpoint per drive (only in ACTIVE; otherwise Status.ERROR).

        The setpoints must already have passed the supervisor's limits; backends
        check the limit again at encode time.
        """
        if self.state is not State.ACTIVE:
            self.fault = f"write() in state {self.state.value}"
            return Status.ERROR
        return self._write(t, effort)

    @abstractmethod
    def _write(self, t: float, effort: np.ndarray) -> Status:
        """Backend hook for :meth:`write`."""

    @abstractmethod
    def status(self) -> DriveStatus:
        """Latest drive status (enable, fault bits, current)."""

    def fault_bits(self) -> list[int]:
        """Per drive fault bits (0 = none); backends may answer without building a status."""
        return self.status().fault_bits

    def emergency_stop(self) -> None:  # noqa: B027
        """Disable every drive at once, bypassing any ramp (backends override)."""

    def engage_brakes(self, t: float) -> Status:
        """Command every drive's holding brake closed (the safe stop of a suspended robot).

        From this call on, each :meth:`write` keeps the drives' effort *and* the brake
        command: the motors hold the load while the brakes close (their engage time),
        and :meth:`deactivate` afterwards leaves the brakes closed. A drive that faulted
        still gets the command (its brake closes with its power stage off). Allowed in
        ACTIVE and INACTIVE; returns Status.ERROR with ``fault`` set when the backend has
        no brakes or the command could not be sent.
        """
        if self.state not in (State.ACTIVE, State.INACTIVE):
            self.fault = f"engage_brakes() in state {self.state.value}"
            return Status.ERROR
        return self._engage_brakes(t)

    def _engage_brakes(self, t: float) -> Status:
        """Backend hook for :meth:`engage_brakes` (every backend of this project overrides
        it; the default says that there are no brakes)."""
        self.fault = f"{type(self).__name__} has no holding brakes"
        return Status.ERROR

    def brakes_closed(self) -> list[bool]:
        """Per drive, whether its holding brake reports closed (all False when the backend
        cannot tell or has none)."""
        return [False] * self.count


@dataclass(slots=True)
class EncoderSample:
    """Actuator positions after homing.

    Attributes:
        q: actuator positions, m (cable length wound out) or rad, shape (m,).
        t_sample: time the counts were latched, s (loop clock).
        counts: raw 32-bit counts per axis (wrap already unwrapped into q).
    """

    q: Vector
    t_sample: float
    counts: list[int] = field(default_factory=list)


class Encoders(Device):
    """The actuator encoders, converted to actuator positions through homing."""

    def read(self, t: float) -> tuple[Status, EncoderSample | None]:
        """The latest sample; ``(Status.STALE, last)`` when nothing new arrived."""
        if self.state is State.UNCONFIGURED or self.state is State.FINALIZED:
            return Status.ERROR, None
        return self._read(t)

    @abstractmethod
    def _read(self, t: float) -> tuple[Status, EncoderSample | None]:
        """Backend hook for :meth:`read`."""


@dataclass(slots=True)
class TrackerSample:
    """A task-space position measured by the tracker.

    Attributes:
        x: task-space position (m), shape (n,).
        t_capture: time the frame was captured, s (loop clock).
        seq: frame sequence number (gaps are dropped frames).
    """

    x: Vector
    t_capture: float
    seq: int


class Tracker(Device):
    """The end-effector tracker (stereo camera). Reading never blocks."""

    def read(self, t: float) -> tuple[Status, TrackerSample | None]:
        """The newest sample captured at or before ``t``; STALE when there is none newer."""
        if self.state is State.UNCONFIGURED or self.state is State.FINALIZED:
            return Status.ERROR, None
        return self._read(t)

    @abstractmethod
    def _read(self, t: float) -> tuple[Status, TrackerSample | None]:
        """Backend hook for :meth:`read`."""


@dataclass
class Rig:
    """The devices of one robot, as one backend built them.

    Attributes:
        drives, encoders, tracker: the three roles.
        backend: name of the backend that built them ("sim", "can", "serial", …).
        lockstep: for simulated rigs, an object with ``advance(dt)`` that moves
            simulated time forward (the loop calls it instead of sleeping);
            None for hardware.
        truth: for simulated rigs, a callable returning the plant's true state
            ``(x, xdot)`` for logging; None for hardware.
    """

    drives: Drives
    encoders: Encoders
    tracker: Tracker
    backend: str
    lockstep: object | None = None
    truth: object | None = None
    info: dict[str, object] = field(default_factory=dict)

    def devices(self) -> list[Device]:
        """The devices in start-up order (shutdown goes in reverse)."""
        return [self.encoders, self.tracker, self.drives]

    def configure(self) -> None:
        for dev in self.devices():
            dev.configure()

    def activate(self) -> None:
        for dev in self.devices():
            dev.activate()

    def shutdown(self) -> None:
        """Shut every device down, drives first, even when one of them raises."""
        errors: list[BaseException] = []
        for dev in reversed(self.devices()):
            try:
                dev.shutdown()
            except Exception as exc:  # collect and re-raise the first after all are down
                errors.append(exc)
        if errors:
            raise errors[0]

    def __enter__(self) -> Rig:
        self.configure()
        return self

    def __exit__(self, *exc: object) -> None:
        self.shutdown()
