"""The HAL's role contract (tests/hal/test_contract.py) over the ``odrive`` backend, simulated
ODrives on python-can's virtual bus in lockstep: the same tests, this backend's rig."""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from hal.base import Rig
from paradapt.backends import open_hardware_rig
from tests.hal import test_contract as contract
from tests.hal._hw import built


@pytest.fixture
def rig_b() -> Iterator[tuple[Rig, object]]:
    b = built("odrive")
    rig, _ = open_hardware_rig(b, b.scenario, {"interface": "virtual", "lockstep": True})
    try:
        yield rig, b
    finally:
        rig.shutdown()


test_lifecycle_states_and_idempotent_shutdown = contract.test_lifecycle_states_and_idempotent_shutdown
test_drives_refuse_commands_outside_active = contract.test_drives_refuse_commands_outside_active
test_drives_status_while_active_and_after_disable = contract.test_drives_status_while_active_and_after_disable
test_encoders_start_at_the_home_lengths = contract.test_encoders_start_at_the_home_lengths
test_tracker_reads_without_blocking_near_home = contract.test_tracker_reads_without_blocking_near_home
