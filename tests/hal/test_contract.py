"""One contract per role (drives, encoders, tracker), run over every backend alike:
``sim`` (in-process plant), ``can`` over python-can's virtual bus with the simulated
firmware in lockstep, ``serial`` over a pty to the firmware process (real time), and
``can`` on socketcan, which skips cleanly where the kernel has no SocketCAN."""

from __future__ import annotations

import socket
import time
from collections.abc import Iterator

import numpy as np
import pytest

from hal.base import DriveStatus, EncoderSample, Rig, State, Status, TrackerSample
from hal.errors import LifecycleError
from paradapt.backends import open_hardware_rig
from paradapt.experiment import open_backend
from tests.hal._hw import built

DT = 1e-3


def _socketcan_available() -> bool:
    try:
        s = socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW)
    except (OSError, AttributeError):
        return False
    s.close()
    return True


BACKENDS = ["sim", "can-virtual", "serial-pty", "can-socketcan"]


def _make(name: str) -> tuple[Rig, object]:
    if name == "sim":
        b = built("sim")
        return open_backend(b), b
    if name == "can-virtual":
        b = built("can")
        return open_hardware_rig(b, b.scenario, {"interface": "virtual", "lockstep": True})[0], b
    if name == "serial-pty":
        b = built("serial")
        return open_hardware_rig(b, b.scenario, {"port": "sim", "watchdog_s": 1.0})[0], b
    if not _socketcan_available():
        pytest.skip("SocketCAN is not available on this machine (AF_CAN refused)")
    b = built("can")
    return open_hardware_rig(b, b.scenario, {"interface": "socketcan", "channel": "vcan0"})[0], b


@pytest.fixture(params=BACKENDS)
def rig_b(request: pytest.FixtureRequest) -> Iterator[tuple[Rig, object]]:
    rig, b = _make(request.param)
    try:
        yield rig, b
    finally:
        rig.shutdown()


def _cycle(rig: Rig, k: int, u: list[float]) -> None:
    """One control period: write, then let time pass (lockstep step, or real time)."""
    rig.drives.write(k * DT, np.asarray(u))
    if rig.lockstep is not None:
        rig.lockstep.advance(DT)  # type: ignore[attr-defined]
    else:
        end = time.monotonic() + DT
        while time.monotonic() < end:
            pass


def _read_fresh(rig: Rig, k0: int, u: list[float], max_cycles: int = 2000) -> EncoderSample:
    for k in range(k0, k0 + max_cycles):
        st, s = rig.encoders.read(k * DT)
        if st is Status.OK and s is not None:
            return s
        _cycle(rig, k, u)
    raise AssertionError("no fresh encoder sample")


def test_lifecycle_states_and_idempotent_shutdown(rig_b) -> None:  # noqa: ANN001
    rig, _ = rig_b
    assert all(d.state is State.UNCONFIGURED for d in rig.devices())
    rig.configure()
    rig.configure()  # idempotent
    assert all(d.state is State.INACTIVE for d in rig.devices())
    rig.activate()
    assert all(d.state is State.ACTIVE for d in rig.devices())
    rig.drives.deactivate()
    assert rig.drives.state is State.INACTIVE
    rig.shutdown()
    rig.shutdown()
    assert all(d.state is State.FINALIZED for d in rig.devices())
    with pytest.raises(LifecycleError):
        rig.drives.configure()


def test_drives_refuse_commands_outside_active(rig_b) -> None:  # noqa: ANN001
    rig, b = rig_b
    hold = list(b.supervisor.cfg.hold)
    assert rig.drives.write(0.0, np.asarray(hold)) is Status.ERROR
    assert "unconfigured" in rig.drives.fault
    with pytest.raises(LifecycleError):
        rig.drives.activate()  # configure first
    rig.configure()
    assert rig.drives.write(0.0, np.asarray(hold)) is Status.ERROR
    assert "inactive" in rig.drives.fault


def test_drives_status_while_active_and_after_disable(rig_b) -> None:  # noqa: ANN001
    rig, b = rig_b
    hold = list(b.supervisor.cfg.hold)
    rig.configure()
    rig.activate()
    for k in range(5):
        assert rig.drives.write(k * DT, np.asarray(hold)) is Status.OK
        _cycle(rig, k, hold)
    _read_fresh(rig, 5, hold)
    st = rig.drives.status()
    assert isinstance(st, DriveStatus)
    assert st.enabled == [True] * b.robot.m
    assert st.fault_bits == [0] * b.robot.m
    assert len(st.current_a) == b.robot.m and all(np.isfinite(st.current_a))
    rig.drives.deactivate()
    assert rig.drives.status().enabled == [False] * b.robot.m


def test_encoders_start_at_the_home_lengths(rig_b) -> None:  # noqa: ANN001
    rig, b = rig_b
    assert rig.encoders.read(0.0)[0] is Status.ERROR  # not configured
    rig.configure()
    rig.activate()
    s = _read_fresh(rig, 0, list(b.supervisor.cfg.hold))
    home = b.robot.actuator_positions(b.x_home, b.true)
    assert len(s.q) == b.robot.m and len(s.counts) == b.robot.m
    np.testing.assert_allclose(s.q, home, atol=2e-3)  # 2 mm: the robot may sag at hold
    assert s.t_sample <= 0.1 + 2000 * DT


def test_tracker_reads_without_blocking_near_home(rig_b) -> None:  # noqa: ANN001
    rig, b = rig_b
    rig.configure()
    rig.activate()
    hold = list(b.supervisor.cfg.hold)
    got: TrackerSample | None = None
    for k in range(40):
        # never waits for a frame: a period without one is STALE (no wall-clock bound:
        # that would be a timing assertion on a shared machine)
        st, s = rig.tracker.read(k * DT)
        assert st in (Status.OK, Status.STALE)
        if st is Status.OK:
            got = got or s
            assert s is not None and s.t_capture <= k * DT + 1e-9
        _cycle(rig, k, hold)
    assert got is not None
    np.testing.assert_allclose(got.x, b.x_home, atol=1e-3)  # the first frame, at rest
