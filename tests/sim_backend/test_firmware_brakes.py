"""The simulated firmware's holding brakes (own protocol): spring-applied (closed whenever
the power stage is off), released by an enabling command without BRAKE, closed by BRAKE
with the setpoint still applied, reported by the BRAKED status bit; a hung firmware's
power stage closes them after the watchdog time."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from firmware_bridge import codec
from firmware_bridge.codec import Command, DriveState, Feedback
from sim_backend.firmware.core import FirmwareConfig, FirmwareCore


class BrakePlant:
    """A plant stand-in that records the brake commands; a brake 'holds' at once."""

    def __init__(self, n: int) -> None:
        self.q = np.ones(n)
        self.u = [0.0] * n
        self.commanded: list[bool] = [False] * n

    def set_efforts(self, efforts: Sequence[float]) -> None:
        self.u = [float(v) for v in efforts]

    def advance(self, dt_s: float) -> None:
        pass

    def actuator_positions(self) -> np.ndarray:
        return self.q.copy()

    def command_brakes(self, closed: Sequence[bool]) -> None:
        self.commanded = [bool(c) for c in closed]

    @property
    def brakes_closed(self) -> list[bool]:
        return list(self.commanded)


def _tick(core: FirmwareCore, ma: int, seq: int, *, enable: bool = True,
          brake: bool = False) -> list[Feedback]:
    n = len(core.drives)
    out: list[Feedback] = []
    for node in range(1, n + 1):
        frame = codec.encode(Command(node, ma, seq, enable=enable, sync=node == n, brake=brake))
        out += [m for m in (codec.decode(f.arbitration_id, f.data)
                            for f in core.handle(frame)) if isinstance(m, Feedback)]
    return out


def test_brakes_follow_the_power_stage_and_the_brake_flag() -> None:
    plant = BrakePlant(2)
    core = FirmwareCore(plant, FirmwareConfig(n_drives=2, brakes=True))
    assert plant.commanded == [True, True]  # power-on: disabled, brakes closed
    fb = _tick(core, 1000, 1)
    assert [f.state for f in fb] == [DriveState.ENABLED] * 2
    assert plant.commanded == [False, False] and not any(f.braked for f in fb)
    fb = _tick(core, 1500, 2, brake=True)  # the stop: hold the setpoint, close the brakes
    assert plant.commanded == [True, True]
    assert plant.u == [15.0, 15.0]  # 1500 mA = 15 N: the motors still carry the load
    fb = _tick(core, 1500, 3, brake=True)
    assert all(f.braked for f in fb) and all(f.state is DriveState.ENABLED for f in fb)
    fb = _tick(core, 0, 4, enable=False, brake=True)  # disabled with the brakes kept closed
    assert plant.commanded == [True, True] and plant.u == [0.0, 0.0]
    assert all(f.state is DriveState.DISABLED and f.braked for f in fb)


def test_a_faulted_drive_closes_its_brake_and_a_hung_one_after_the_watchdog() -> None:
    plant = BrakePlant(3)
    core = FirmwareCore(plant, FirmwareConfig(n_drives=3, brakes=True, watchdog_timeout_s=0.02))
    _tick(core, 1000, 1)
    core.inject_drive_fault(1)
    assert plant.commanded == [False, True, False]
    core2 = FirmwareCore(BrakePlant(3), FirmwareConfig(n_drives=3, brakes=True,
                                                       watchdog_timeout_s=0.02))
    _tick(core2, 1000, 1)
    core2.stop_responding()
    core2.advance(0.015)
    assert core2.plant.commanded == [False, False, False]  # type: ignore[attr-defined]
    core2.advance(0.01)  # 25 ms without a firmware: the power stage's watchdog
    assert core2.plant.commanded == [True, True, True]  # type: ignore[attr-defined]


def test_drives_without_brakes_never_report_braked() -> None:
    plant = BrakePlant(1)
    core = FirmwareCore(plant, FirmwareConfig(n_drives=1))
    fb = _tick(core, 1000, 1, brake=True)
    assert not fb[0].braked and plant.commanded == [False]
