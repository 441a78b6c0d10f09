"""The CiA 402 power state machine of the simulated drives, driven by canopen's own master.

Both sides are the real canopen stack on a python-can virtual channel: a
``canopen.RemoteNode`` (SDO client, NMT master, EMCY consumer, with canopen's notifier
thread) talks to the simulated drives' ``canopen.LocalNode`` (SDO server, NMT slave),
whose thread answers. No mocks.
"""

from __future__ import annotations

import struct
import uuid
from collections.abc import Iterator

import canopen
import pytest

from hal.cia402_codec import (
    Controlword,
    PowerState,
    next_state,
    power_state,
)
from hal.cia402_config import generic_eds_path
from sim_backend.cia402_drive import SimCia402Drives, drive_specs
from sim_backend.firmware.spring_plant import SpringCablePlant


@pytest.fixture
def master() -> Iterator[tuple[canopen.RemoteNode, SimCia402Drives]]:
    channel = f"sm-{uuid.uuid4().hex[:8]}"
    sim = SimCia402Drives(SpringCablePlant((1.0,)), channel, drive_specs(1, node_ids=[5]))
    sim.start()
    net = canopen.Network()
    net.connect(interface="virtual", channel=channel)
    node = canopen.RemoteNode(5, generic_eds_path())
    net.add_node(node)
    try:
        yield node, sim
    finally:
        net.disconnect()
        sim.close()


def _state(node: canopen.RemoteNode) -> PowerState | None:
    return power_state(node.sdo[0x6041].raw)


def _cw(node: canopen.RemoteNode, cw: int) -> PowerState | None:
    node.sdo[0x6040].raw = cw
    return _state(node)


def test_walk_to_operation_enabled_and_back(master) -> None:  # noqa: ANN001
    node, sim = master
    assert _state(node) is PowerState.SWITCH_ON_DISABLED
    node.sdo[0x6060].raw = 10
    assert node.sdo[0x6061].raw == 10
    assert _cw(node, Controlword.SHUTDOWN) is PowerState.READY_TO_SWITCH_ON  # 2
    assert _cw(node, Controlword.SWITCH_ON) is PowerState.SWITCHED_ON  # 3
    assert _cw(node, Controlword.ENABLE_OPERATION) is PowerState.OPERATION_ENABLED  # 4
    assert node.sdo[0x6041].raw & 0x6F == 0x27
    assert _cw(node, Controlword.DISABLE_OPERATION) is PowerState.SWITCHED_ON  # 5
    assert _cw(node, Controlword.SHUTDOWN) is PowerState.READY_TO_SWITCH_ON  # 6
    assert _cw(node, Controlword.DISABLE_VOLTAGE) is PowerState.SWITCH_ON_DISABLED  # 7
    for cw in (Controlword.SHUTDOWN, Controlword.SWITCH_ON, Controlword.ENABLE_OPERATION):
        _cw(node, cw)
    assert _cw(node, Controlword.QUICK_STOP) is PowerState.QUICK_STOP_ACTIVE  # 11
    assert _cw(node, Controlword.DISABLE_VOLTAGE) is PowerState.SWITCH_ON_DISABLED  # 12


def test_operation_needs_a_mode_the_drive_runs(master) -> None:  # noqa: ANN001
    node, _ = master
    _cw(node, Controlword.SHUTDOWN)
    _cw(node, Controlword.SWITCH_ON)
    assert _cw(node, Controlword.ENABLE_OPERATION) is PowerState.SWITCHED_ON  # mode 0
    with pytest.raises(canopen.SdoAbortedError) as exc:
        node.sdo[0x6060].raw = 1  # profile position: not supported by this drive
    assert exc.value.code == 0x06090030


def test_fault_emcy_0x603f_and_fault_reset(master) -> None:  # noqa: ANN001
    node, sim = master
    node.sdo[0x6060].raw = 10
    for cw in (Controlword.SHUTDOWN, Controlword.SWITCH_ON, Controlword.ENABLE_OPERATION):
        _cw(node, cw)
    node.emcy.reset()
    sim.inject_drive_fault(0, 0x2310)
    sw = node.sdo[0x6041].raw  # the EMCY went out before this answer, on the same bus
    emcy = node.emcy.log[-1]
    assert emcy.code == 0x2310 and emcy.register & 0x01 and node.emcy.active == [emcy]
    assert sw & 0x0008 and power_state(sw) is PowerState.FAULT  # statusword bit 3
    assert node.sdo[0x603F].raw == 0x2310
    assert node.sdo[0x1001].raw & 0x01
    # the controlword does not leave fault without a rising edge of bit 7
    assert _cw(node, Controlword.ENABLE_OPERATION) is PowerState.FAULT
    assert _cw(node, 0x0000) is PowerState.FAULT
    assert _cw(node, Controlword.FAULT_RESET) is PowerState.SWITCH_ON_DISABLED  # 15
    assert node.sdo[0x603F].raw == 0 and node.sdo[0x1001].raw == 0
    assert node.emcy.log[-1].code == 0 and node.emcy.active == []  # the "error reset" EMCY


def test_nmt_reset_communication_sends_boot_up(master) -> None:  # noqa: ANN001
    node, sim = master
    node.sdo[0x1017].raw = 50
    node.nmt.send_command(0x82)
    node.nmt.wait_for_heartbeat(timeout=2.0)
    assert node.sdo[0x1017].raw == 0  # communication objects back to the EDS defaults
    assert sim.drives[0].nmt_state == 127


def test_pdo_mapping_written_with_canopen_reads_back_and_drives_the_pdos(master) -> None:  # noqa: ANN001
    node, sim = master
    node.tpdo.read()
    node.rpdo.read()
    node.rpdo[1].clear()
    node.rpdo[1].add_variable(0x6040)
    node.rpdo[1].add_variable(0x6071)
    node.rpdo[1].trans_type = 1
    node.rpdo[1].enabled = True
    node.rpdo[1].cob_id = 0x205
    node.rpdo[1].save()
    node.tpdo[1].clear()
    node.tpdo[1].add_variable(0x6041)
    node.tpdo[1].add_variable(0x6064)
    node.tpdo[1].add_variable(0x6077)
    node.tpdo[1].trans_type = 1
    node.tpdo[1].enabled = True
    node.tpdo[1].cob_id = 0x185
    node.tpdo[1].save()
    # read back through SDO by a fresh map object
    node.tpdo[1].read()
    assert [(v.index, v.length) for v in node.tpdo[1]] == [(0x6041, 16), (0x6064, 32), (0x6077, 16)]
    assert node.sdo[0x1A00][0].raw == 3 and node.sdo[0x1A00][3].raw == 0x60770010
    node.sdo[0x6060].raw = 10
    node.nmt.state = "OPERATIONAL"
    for cw in (Controlword.SHUTDOWN, Controlword.SWITCH_ON, Controlword.ENABLE_OPERATION):
        _cw(node, cw)
    node.rpdo[1]["Target torque"].raw = 1500
    node.rpdo[1]["Controlword"].raw = Controlword.ENABLE_OPERATION
    node.rpdo[1].transmit()
    node.network.sync.transmit()
    node.tpdo[1].wait_for_reception(timeout=2.0)
    assert power_state(node.tpdo[1]["Statusword"].raw) is PowerState.OPERATION_ENABLED
    assert node.tpdo[1]["Torque actual value"].raw == 1500  # applied at the SYNC


def test_a_mapping_longer_than_64_bits_is_refused(master) -> None:  # noqa: ANN001
    node, _ = master
    for k, idx in enumerate((0x6064, 0x6064, 0x6041), start=1):
        node.sdo[0x1A00][k].raw = idx << 16 | (32 if idx == 0x6064 else 16)
    with pytest.raises(canopen.SdoAbortedError) as exc:
        node.sdo.download(0x1A00, 0, struct.pack("<B", 3))  # 80 bits
    assert exc.value.code == 0x06040042


@pytest.mark.parametrize(("state", "cw", "expected"), [
    (PowerState.SWITCH_ON_DISABLED, 0x06, PowerState.READY_TO_SWITCH_ON),
    (PowerState.SWITCH_ON_DISABLED, 0x0F, PowerState.SWITCH_ON_DISABLED),
    (PowerState.READY_TO_SWITCH_ON, 0x07, PowerState.SWITCHED_ON),
    (PowerState.READY_TO_SWITCH_ON, 0x00, PowerState.SWITCH_ON_DISABLED),
    (PowerState.SWITCHED_ON, 0x0F, PowerState.OPERATION_ENABLED),
    (PowerState.SWITCHED_ON, 0x02, PowerState.SWITCH_ON_DISABLED),
    (PowerState.OPERATION_ENABLED, 0x02, PowerState.QUICK_STOP_ACTIVE),
    (PowerState.OPERATION_ENABLED, 0x06, PowerState.READY_TO_SWITCH_ON),
    (PowerState.OPERATION_ENABLED, 0x00, PowerState.SWITCH_ON_DISABLED),
    (PowerState.QUICK_STOP_ACTIVE, 0x0F, PowerState.OPERATION_ENABLED),
    (PowerState.QUICK_STOP_ACTIVE, 0x00, PowerState.SWITCH_ON_DISABLED),
    (PowerState.FAULT, 0x0F, PowerState.FAULT),
])
def test_transition_table(state: PowerState, cw: int, expected: PowerState) -> None:
    assert next_state(state, cw) is expected
