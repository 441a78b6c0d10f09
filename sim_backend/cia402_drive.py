"""Simulated CiA 402 servo drives: ``canopen.LocalNode`` slaves on a python-can virtual bus.

Each drive is a :class:`canopen.LocalNode` built from the EDS the project ships
(``hal/eds/paradapt-cia402-generic.eds``): canopen's SDO server answers every SDO
request from the object dictionary, canopen's NMT slave follows the NMT commands.
What ``LocalNode`` does not have is written here:

* the CiA 402 power state machine behind the controlword 0x6040 / statusword 0x6041
  (:func:`hal.cia402_codec.next_state`), fault (statusword bit 3, 0x603F error code,
  EMCY) and fault reset, mode of operation 0x6060/0x6061 (only the modes of
  ``modes`` are accepted; a write of another aborts with 0x06090030);
* the PDOs of the mapping the host wrote by SDO (the mapping objects are checked
  when written: an object that is not PDO-mappable in the EDS, or one listed in
  ``unmappable``, aborts with 0x06040041, more than 64 bits with 0x06040042), decoded
  and encoded with ``struct`` from that mapping; the RPDO's targets take effect at the
  next SYNC (cyclic synchronous torque) and every SYNC is answered by the
  SYNC-triggered TPDO (transmission type 1..240), latched at the SYNC;
* the heartbeat (0x1017) and the RPDO timeout (RPDO event timer 0x1400:05: a drive in
  operation enabled that has no RPDO for that long, once the first arrived, faults with
  EMCY 0x8250), both in
  *simulated* time, so a lockstep run is deterministic (canopen's own heartbeat is a
  wall-clock thread, which is why :meth:`SimCia402Drive._heartbeat_time` replaces it);
* the torque → cable tension at the drum through 0x6076 (rated torque, mN·m), 0x6091
  (gear ratio), the drum radius, limited by 0x6072 (max torque, ‰), applied to the same
  plant as the other simulated firmware (:class:`sim_backend.firmware.robot_plant.RecordingPlant`);
* the position actual value 0x6064 in encoder increments (0x608F per motor turn) from
  the plant's actuator lengths, int32 wrapping, reversed by the polarity 0x607E (bit 7);
* for tests of the host's checks: scales that disagree with the hardware file
  (:class:`DriveSpec` ``rated_torque_mnm``, ``gear_*``, ``increments_per_rev``), a mode
  display that shows the new mode late (``mode_delay_s``) and a winch mounted the other
  way (``reversed``: its torque pays the cable out, its count grows as the cable winds in);
* with ``DriveSpec.has_brake`` a spring-applied holding brake: closed whenever the drive
  is not in operation enabled, or when 0x60FE:01 bit 0 "set brake" is set (with bit 0 of
  the 0x60FE:02 mask); the plant models its engage time and the locked drum.

Not modelled: current loops and motor dynamics (torque is applied at the SYNC), the
quick stop deceleration ramp (quick stop removes the torque at once and stays in quick
stop active, option code 6), SDO block transfer, LSS, error passive on the virtual bus
(injected as error frames), the factor group (0x6093…: position units are increments).

:class:`SimCia402Drives` is the group on one bus: lockstep (:meth:`step`, called by the
loop's clock) or real time (:meth:`start` runs a thread; the host calls
:meth:`catch_up` right after each tick's batch, as for the CAN firmware).
"""

from __future__ import annotations

import math
import random
import struct
import threading
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import can
import canopen
import numpy as np
from canopen.sdo import SdoAbortedError

from firmware_bridge.links import bus_off_error_frame
from hal.cia402_codec import (
    DEVICE_TYPE_SERVO,
    MODE_CST,
    STATUSWORD_BITS,
    SW_REMOTE,
    SW_VOLTAGE_ENABLED,
    PowerState,
    next_state,
)
from hal.cia402_config import generic_eds_path
from sim_backend.bus_thread import IDLE_WAKE_S, BusThreadDevice, raise_priority
from sim_backend.firmware.core import PlantPort, wrap_int32

_STRUCT_OF = {  # canopen data type -> struct char
    canopen.objectdictionary.INTEGER8: "b", canopen.objectdictionary.UNSIGNED8: "B",
    canopen.objectdictionary.INTEGER16: "h", canopen.objectdictionary.UNSIGNED16: "H",
    canopen.objectdictionary.INTEGER32: "i", canopen.objectdictionary.UNSIGNED32: "I",
}
PDO_INVALID = 0x80000000


def protocol_error_frame() -> can.Message:
    """An error frame as SocketCAN reports a protocol violation (a corrupted frame)."""
    return can.Message(arbitration_id=0x008, is_error_frame=True, is_extended_id=False,
                       data=bytes(8))


@dataclass
class DriveSpec:
    """What makes one simulated drive differ (defaults: a healthy generic servo drive).

    Attributes:
        node_id: CANopen node id.
        drum_radius_m: the drum it turns, m.
        rated_torque_mnm: 0x6076, mN·m; gear_motor_revs / gear_shaft_revs: 0x6091.
        increments_per_rev: 0x608F:1 (per motor revolution).
        device_type: 0x1000 (tests set a non-402 one).
        modes: modes of operation 0x6060 accepts.
        unmappable: objects it refuses to map (tests).
        ignore_max_torque: keeps its factory 0x6072 whatever is written (tests).
        read_only: objects whose writes it refuses with 0x06010002 (tests).
        initial_count: 0x6064 at power-up (near 2^31 exercises the int32 wrap).
    """

    node_id: int
    drum_radius_m: float = 0.03
    rated_torque_mnm: int = 800
    gear_motor_revs: int = 1
    gear_shaft_revs: int = 1
    increments_per_rev: int = 120_000
    device_type: int = DEVICE_TYPE_SERVO
    modes: tuple[int, ...] = (4, MODE_CST)
    unmappable: tuple[int, ...] = ()
    ignore_max_torque: bool = False
    initial_count: int = 0
    serial: int = 0
    read_only: tuple[int, ...] = ()  # objects whose SDO writes it refuses (0x06010002)
    initial_fault: int = 0  # an error code it powers up latched in (0: none)
    present: bool = True  # False: no such node on the bus (it never answers)
    #: the winch is mounted the other way: positive torque pays the cable out (the plant
    #: then gets no tension: a cable cannot push) and the count grows as it winds in
    reversed: bool = False
    #: the mode display 0x6061 shows a newly written mode this long after the write, s
    #: (wall-clock: configuration happens before the loop's simulated time runs)
    mode_delay_s: float = 0.0
    has_brake: bool = False  # a holding brake on its motor (see the module docstring)


@dataclass
class Cia402SimStats:
    """Counters of the simulated drives (run.json → firmware)."""

    syncs: int = 0
    rpdos: int = 0
    tpdos_sent: int = 0
    tpdos_dropped: int = 0
    heartbeats_sent: int = 0
    emcys_sent: int = 0
    sdo_requests: int = 0
    faults: list[str] = field(default_factory=list)


class SimCia402Drive:
    """One CiA 402 drive: a LocalNode plus the behaviour the module docstring lists."""

    def __init__(self, spec: DriveSpec, network: canopen.Network, eds_path: str,
                 stats: Cia402SimStats) -> None:
        self.spec = spec
        self.id = spec.node_id
        self.stats = stats
        self.node = canopen.LocalNode(spec.node_id, eds_path)
        self.network = network
        self.od = self.node.object_dictionary
        self.heartbeat_s = 0.0
        self._position = spec.initial_count
        if not spec.present:  # a node id nobody answers to: never on the network
            self._reset_application()
            return
        network.add_node(self.node)
        # heartbeats in simulated time (canopen's is a wall-clock periodic task)
        self.node.nmt.start_heartbeat = self._heartbeat_time  # type: ignore[method-assign]
        self.node.add_write_callback(self._on_write)
        self.node.add_read_callback(self._on_read)
        network.subscribe(0, self._on_nmt)
        self._since_hb = 0.0
        self._reset_application()
        if spec.initial_fault:  # e.g. an over-temperature latched before the host came up
            self.state = PowerState.FAULT
            self.error_code, self.error_register = spec.initial_fault, 0x01

    # ---------------------------------------------------------------- state
    def _reset_application(self) -> None:
        self.state = PowerState.SWITCH_ON_DISABLED
        self.controlword = 0
        self.mode = 0
        self.error_code = 0
        self.error_register = 0
        self.target = 0
        self.applied = 0
        self.count_offset = 0
        self.polarity = 0  # 0x607E
        self.mode_shown = 0
        self.mode_shown_at = 0.0
        self.since_rpdo_s = 0.0
        self.outputs = 0  # 0x60FE:01 physical outputs
        self.output_mask = 0  # 0x60FE:02 bit mask
        mt: Any = self.od[0x6072]
        self.max_torque = int(mt.default)
        s = self.spec
        ds = self.node.data_store
        ds.clear()
        # the drive's own parameters (what its vendor tool would have stored)
        ds.setdefault(0x6076, {})[0] = struct.pack("<I", s.rated_torque_mnm)
        ds.setdefault(0x608F, {}).update({1: struct.pack("<I", s.increments_per_rev),
                                          2: struct.pack("<I", 1)})
        ds.setdefault(0x6091, {}).update({1: struct.pack("<I", s.gear_motor_revs),
                                          2: struct.pack("<I", s.gear_shaft_revs)})
        ds.setdefault(0x1018, {})[4] = struct.pack("<I", s.serial or 0x1000 + s.node_id)
        self._pdo_off()

    def _pdo_off(self) -> None:
        self.rpdo_cob: int | None = None
        self.rpdo_fields: list[tuple[int, str]] = []
        self.rpdo_struct: struct.Struct | None = None
        self.rpdo_timeout_s = 0.0
        self.rpdo_armed = False  # CiA 301: the RPDO deadline is watched from the first RPDO on
        self.tpdo_cob: int | None = None
        self.tpdo_fields: list[int] = []
        self.tpdo_struct: struct.Struct | None = None
        self.sync_cob = 0x80

    @property
    def nmt_state(self) -> int:
        return self.node.nmt._state  # noqa: SLF001 - canopen keeps it there

    @property
    def operational(self) -> bool:
        return self.nmt_state == 5

    def statusword(self) -> int:
        sw = STATUSWORD_BITS[self.state] | SW_REMOTE
        if self.state in (PowerState.READY_TO_SWITCH_ON, PowerState.SWITCHED_ON,
                          PowerState.OPERATION_ENABLED, PowerState.QUICK_STOP_ACTIVE):
            sw |= SW_VOLTAGE_ENABLED
        return sw

    def boot(self) -> None:
        """Power-up: INITIALISING → boot-up message → PRE-OPERATIONAL."""
        if not self.spec.present:
            return
        self.node.nmt.send_command(0x81)  # state 0 → the boot-up frame
        self.node.nmt.send_command(0x80)  # pre-operational

    def _heartbeat_time(self, heartbeat_time_ms: int) -> None:
        self.heartbeat_s = heartbeat_time_ms / 1000.0
        self._since_hb = 0.0

    def _on_nmt(self, can_id: int, data: bytearray, timestamp: float) -> None:
        cmd, node = data[0], data[1]
        if node not in (0, self.id):
            return
        if cmd in (0x81, 0x82):  # reset node / reset communication
            if cmd == 0x81:
                self._reset_application()
            else:
                for idx in [i for i in self.node.data_store if 0x1000 <= i < 0x2000 and i != 0x1018]:
                    del self.node.data_store[idx]
                self._pdo_off()
            self.heartbeat_s = 0.0
            self.node.nmt._state = 0  # noqa: SLF001
            self.network.send_message(0x700 + self.id, bytes([0]))
            self.node.nmt._state = 127  # noqa: SLF001
        elif cmd == 0x01:
            self._start_pdos()
        elif cmd == 0x02 and self.state is PowerState.OPERATION_ENABLED:
            # stopped: no PDOs any more; a drive then stops its motor (0x6007)
            self._set_state(PowerState.QUICK_STOP_ACTIVE)

    # ---------------------------------------------------------------- SDO hooks
    def _on_read(self, index: int, subindex: int, od: Any) -> int | None:
        if index == 0x6041:
            return self.statusword()
        if index == 0x6061:
            return self.mode if time.monotonic() >= self.mode_shown_at else self.mode_shown
        if index == 0x6064:
            return self.position()
        if index == 0x6077:
            return self.applied
        if index == 0x603F:
            return self.error_code
        if index == 0x1001:
            return self.error_register
        if index == 0x1000:
            return self.spec.device_type
        if index == 0x6072:
            return self.max_torque
        return None

    def _on_write(self, index: int, subindex: int, od: Any, data: bytes) -> None:
        self.stats.sdo_requests += 1
        if index in self.spec.read_only:
            raise SdoAbortedError(0x06010002)
        if index == 0x6040:
            self.apply_controlword(struct.unpack("<H", data)[0])
        elif index == 0x6060:
            mode = struct.unpack("<b", data)[0]
            if mode not in self.spec.modes:
                raise SdoAbortedError(0x06090030)
            self.mode_shown, self.mode_shown_at = self.mode, time.monotonic() + self.spec.mode_delay_s
            self.mode = mode
        elif index == 0x607E:
            self.polarity = data[0]
        elif index == 0x6071:
            self.target = struct.unpack("<h", data)[0]
        elif index == 0x6076:
            self.spec.rated_torque_mnm = struct.unpack("<I", data)[0]  # its torque scaling
        elif index == 0x6072:
            if not self.spec.ignore_max_torque:
                self.max_torque = struct.unpack("<H", data)[0]
        elif index == 0x60FE and subindex in (1, 2):
            value = struct.unpack("<I", data)[0]
            if subindex == 1:
                self.outputs = value
            else:
                self.output_mask = value
        elif (0x1600 <= index <= 0x1603 or 0x1A00 <= index <= 0x1A03) and subindex >= 1:
            entry = struct.unpack("<I", data)[0]
            obj_index, bits = entry >> 16, entry & 0xFF
            if entry and (obj_index not in self.od or obj_index in self.spec.unmappable
                          or not self._mappable(obj_index, (entry >> 8) & 0xFF)):
                raise SdoAbortedError(0x06040041)
            if entry and bits not in (8, 16, 32):
                raise SdoAbortedError(0x06040043)
        elif (0x1600 <= index <= 0x1603 or 0x1A00 <= index <= 0x1A03) and subindex == 0:
            count = data[0]
            total = sum(self._entry(index, k) & 0xFF for k in range(1, count + 1))
            if count > 8 or total > 64:
                raise SdoAbortedError(0x06040042)

    def _mappable(self, index: int, subindex: int) -> bool:
        obj = self.od[index]
        if not isinstance(obj, canopen.objectdictionary.ODVariable):
            obj = obj[subindex]
        return bool(obj.pdo_mappable)

    def _entry(self, map_index: int, sub: int) -> int:
        raw = self.node.data_store.get(map_index, {}).get(sub)
        if raw is None:
            rec: Any = self.od[map_index]
            return int(rec[sub].default or 0)
        return struct.unpack("<I", raw)[0]

    def _u32(self, index: int, sub: int) -> int:
        return struct.unpack("<I", self.node.get_data(index, sub))[0]

    def _start_pdos(self) -> None:
        """NMT start: read the communication and mapping objects the host wrote."""
        self._pdo_off()
        self.sync_cob = self._u32(0x1005, 0) & 0x7FF
        cob = self._u32(0x1400, 1)
        if not cob & PDO_INVALID:
            self.rpdo_cob = cob & 0x7FF
            fields = self._fields(0x1600)
            self.rpdo_fields = fields
            self.rpdo_struct = struct.Struct("<" + "".join(c for _, c in fields))
            self.rpdo_timeout_s = struct.unpack("<H", self.node.get_data(0x1400, 5))[0] / 1000.0
        cob = self._u32(0x1800, 1)
        ttype = self.node.get_data(0x1800, 2)[0]
        if not cob & PDO_INVALID and 1 <= ttype <= 240:
            self.tpdo_cob = cob & 0x7FF
            tf = self._fields(0x1A00)
            self.tpdo_fields = [i for i, _ in tf]
            self.tpdo_struct = struct.Struct("<" + "".join(c for _, c in tf))

    def _fields(self, map_index: int) -> list[tuple[int, str]]:
        count = self.node.get_data(map_index, 0)[0]
        out = []
        for k in range(1, count + 1):
            e = self._entry(map_index, k)
            idx = e >> 16
            obj: Any = self.od[idx]
            if not isinstance(obj, canopen.objectdictionary.ODVariable):
                obj = obj[(e >> 8) & 0xFF]
            out.append((idx, _STRUCT_OF[int(obj.data_type)]))
        return out

    # ---------------------------------------------------------------- 402 behaviour
    def _set_state(self, state: PowerState) -> None:
        self.state = state
        if state is not PowerState.OPERATION_ENABLED:
            self.applied = 0

    def apply_controlword(self, cw: int) -> None:
        prev = self.controlword
        self.controlword = cw
        before = self.state
        new = next_state(before, cw, prev)
        if before is PowerState.FAULT and new is not PowerState.FAULT:
            self.error_code = 0
            self.error_register = 0
            self.node.emcy.reset()  # EMCY "error reset / no error"
            self.stats.emcys_sent += 1
        if new is PowerState.OPERATION_ENABLED and self.mode != MODE_CST and \
                before is not PowerState.OPERATION_ENABLED:
            new = before  # no operation without a mode this simulation runs
        if new is PowerState.OPERATION_ENABLED and before is not PowerState.OPERATION_ENABLED:
            self.since_rpdo_s = 0.0
        self._set_state(new)

    def fault(self, code: int, register: int = 0x01, send: bool = True) -> None:
        """The drive faults: torque off, statusword fault, 0x603F = ``code``, EMCY sent
        (unless its communication is dead, ``send`` False)."""
        self._set_state(PowerState.FAULT)
        self.error_code = code
        self.error_register = register
        self.stats.faults.append(f"node {self.id}: 0x{code:04X}")
        if send:
            self.node.emcy.send(code, register)
            self.stats.emcys_sent += 1

    def on_rpdo(self, data: bytes) -> None:
        st = self.rpdo_struct
        if st is None or len(data) != st.size:
            return
        self.stats.rpdos += 1
        self.since_rpdo_s = 0.0
        self.rpdo_armed = True
        for (idx, _), v in zip(self.rpdo_fields, st.unpack(data), strict=True):
            if idx == 0x6040:
                if v != self.controlword:
                    self.apply_controlword(v)
            elif idx == 0x6071:
                self.target = v

    def latch(self, position: int) -> bytes | None:
        """At a SYNC: apply the target torque, return the TPDO payload (None: no TPDO)."""
        if self.state is PowerState.OPERATION_ENABLED:
            self.applied = max(-self.max_torque, min(self.max_torque, self.target))
        else:
            self.applied = 0
        st = self.tpdo_struct
        if st is None or not self.spec.present or not self.operational:
            return None
        values = []
        for idx in self.tpdo_fields:
            values.append(self.statusword() if idx == 0x6041 else position if idx == 0x6064
                          else self.applied if idx == 0x6077 else self.error_code if idx == 0x603F
                          else self.mode if idx == 0x6061 else 0)
        return st.pack(*values)

    def position(self) -> int:
        """0x6064 as latched at the last SYNC (or power-up), increments."""
        return self._position

    @property
    def brake_commanded(self) -> bool:
        """The holding brake is to close: no operation enabled, or "set brake" output."""
        if not self.spec.has_brake:
            return False
        return (self.state is not PowerState.OPERATION_ENABLED
                or bool(self.outputs & self.output_mask & 0x1))

    def tension_n(self) -> float:
        """Tension this drive's torque produces at the drum, N."""
        s = self.spec
        gear = s.gear_motor_revs / s.gear_shaft_revs
        t = self.applied / 1000.0 * s.rated_torque_mnm / 1000.0 * gear / s.drum_radius_m
        return -t if s.reversed else t

    def count_sign(self) -> int:
        """+1 when the count grows as the cable pays out (reversed winch and the
        position polarity bit 7 of 0x607E each flip it)."""
        sign = -1 if self.spec.reversed else 1
        return -sign if self.polarity & 0x80 else sign


class SimCia402Drives(BusThreadDevice):
    """N simulated CiA 402 drives on one python-can virtual channel, driving one plant.

    Args:
        plant: the robot's plant (``PlantPort``: set_efforts, advance, actuator_positions).
        channel: the virtual channel the host's bus is on.
        specs: one :class:`DriveSpec` per actuator, in actuator order.
        eds_path: the object dictionary (default: the shipped generic EDS).
        bus: a bus to use instead of opening one on ``channel``.
    """

    def __init__(self, plant: PlantPort, channel: str, specs: Sequence[DriveSpec],
                 eds_path: str | None = None, *, bus: can.BusABC | None = None) -> None:
        super().__init__()
        self.plant = plant
        self.bus = bus or can.Bus(interface="virtual", channel=channel)
        self.network = canopen.Network(self.bus)
        self.stats = Cia402SimStats()
        eds = eds_path or generic_eds_path()
        self.drives = [SimCia402Drive(s, self.network, eds, self.stats) for s in specs]
        self._by_rpdo: dict[int, SimCia402Drive] = {}
        self._lock = threading.RLock()
        self.hung = False
        self.time_s = 0.0
        self._drop = 0
        self._corrupt = 0
        self._rng = random.Random(0)
        q0 = np.asarray(plant.actuator_positions(), dtype=float)
        self._q0 = q0.copy()
        self._mpc = [2 * math.pi * s.drum_radius_m * s.gear_shaft_revs
                     / (s.increments_per_rev * s.gear_motor_revs) for s in specs]
        self._last_s: float | None = None
        self.cyclic = False
        self._latch_positions()
        self._apply()
        for d in self.drives:
            d.boot()

    # ------------------------------------------------------------------ plant
    def _latch_positions(self) -> None:
        q = np.asarray(self.plant.actuator_positions(), dtype=float)
        for i, d in enumerate(self.drives):
            d._position = wrap_int32(d.spec.initial_count + d.count_sign()
                                     * round((q[i] - self._q0[i]) / self._mpc[i]) + d.count_offset)

    def _apply(self) -> None:
        self.plant.set_efforts([d.tension_n() for d in self.drives])
        if any(d.spec.has_brake for d in self.drives):
            self.plant.command_brakes([d.brake_commanded for d in self.drives])  # type: ignore[attr-defined]

    def states(self) -> list[PowerState]:
        return [d.state for d in self.drives]

    # ------------------------------------------------------------------ frames
    def _send(self, cob: int, data: bytes) -> None:
        self.bus.send(can.Message(arbitration_id=cob, data=data, is_extended_id=False))

    def _handle(self, msg: can.Message) -> None:
        if msg.is_error_frame or msg.is_remote_frame or msg.is_extended_id:
            return
        ident = msg.arbitration_id
        data = bytes(msg.data)
        d = self._by_rpdo.get(ident)
        if d is not None:
            d.on_rpdo(data)
            return
        if self.drives and ident == self.drives[0].sync_cob:
            self._sync()
            return
        self.network.notify(ident, bytearray(data), msg.timestamp)
        if ident == 0:
            self._by_rpdo = {d.rpdo_cob: d for d in self.drives if d.rpdo_cob is not None}
            self._apply()

    def _sync(self) -> None:
        self.stats.syncs += 1
        self.cyclic = True
        self._latch_positions()
        for d in self.drives:
            payload = d.latch(d.position())
            if payload is None or d.tpdo_cob is None:
                continue
            if self._drop:
                self._drop -= 1
                self.stats.tpdos_dropped += 1
                continue
            if self._corrupt:
                self._corrupt -= 1
                self.bus.send(protocol_error_frame())
                continue
            self._send(d.tpdo_cob, payload)
            self.stats.tpdos_sent += 1
        self._apply()

    def process_pending(self) -> int:
        """Handle every frame waiting on the bus now (a hung group reads and drops them)."""
        n = 0
        with self._lock:
            while True:
                msg = self.bus.recv(timeout=0.0)
                if msg is None:
                    return n
                n += 1
                if not self.hung:
                    before = [d.state for d in self.drives]
                    self._handle(msg)
                    if [d.state for d in self.drives] != before:
                        self._apply()

    def advance(self, dt_s: float) -> None:
        """Simulated time on by ``dt_s``: RPDO timeouts, the plant, heartbeats."""
        self.time_s += dt_s
        # the drives' own RPDO timeout runs even when their communication is dead
        # (kill-firmware): a drive that hears no host takes its torque off by itself
        for d in self.drives:
            if d.state is PowerState.OPERATION_ENABLED and d.rpdo_timeout_s > 0 and d.rpdo_armed:
                d.since_rpdo_s += dt_s
                if d.since_rpdo_s > d.rpdo_timeout_s + 1e-12:
                    d.fault(0x8250, send=not self.hung)
                    self._apply()
        self.plant.advance(dt_s)
        if self.hung:
            return
        for d in self.drives:
            if d.heartbeat_s <= 0:
                continue
            d._since_hb += dt_s
            if d._since_hb >= d.heartbeat_s - 1e-12:
                d._since_hb -= d.heartbeat_s
                self._send(0x700 + d.id, bytes([d.nmt_state]))
                self.stats.heartbeats_sent += 1

    def step(self, dt_s: float) -> None:
        """Lockstep: answer the tick's frames, then move simulated time on by ``dt_s``."""
        with self._lock:
            self.process_pending()
            self.advance(dt_s)

    # ------------------------------------------------------------------ real time
    def catch_up(self, until_s: float | None = None) -> None:
        """Real time: advance simulated time to ``until_s`` (monotonic; now if None or
        later), then answer every waiting frame (a SYNC latches at ``until_s``)."""
        with self._lock:
            now = time.monotonic()
            target = now if until_s is None or until_s > now else until_s
            if self._last_s is None:
                self._last_s = target
            elif target > self._last_s:
                self.advance(target - self._last_s)
                self._last_s = target
            self.process_pending()

    def start(self) -> None:
        """Run in real time: a thread answers SDO/NMT within ~1 ms until the cyclic phase,
        then only keeps simulated time (heartbeats, timeouts) every few ms; the host's
        :meth:`catch_up` after each batch answers the SYNC in the loop's thread."""
        self._start_thread("sim-cia402")

    def _run(self) -> None:
        raise_priority()
        self.catch_up()
        while not self._stop.wait(IDLE_WAKE_S if self.cyclic else 0.0005):
            self.catch_up()

    # ------------------------------------------------------------------ injection
    def drop_feedback(self, n: int) -> None:
        """The next ``n`` TPDOs are not sent."""
        with self._lock:
            self._drop += n

    def corrupt_feedback(self, n: int) -> None:
        """The next ``n`` TPDOs arrive corrupted (an error frame replaces each)."""
        with self._lock:
            self._corrupt += n

    def send_bus_off(self) -> None:
        """A SocketCAN-style bus-off error frame (the virtual bus has none of its own)."""
        with self._lock:
            self.bus.send(bus_off_error_frame())

    def inject_drive_fault(self, drive: int, code: int = 0x2310) -> None:
        """Drive ``drive`` (0-based) faults now with EMCY ``code`` (default: over-current)."""
        with self._lock:
            self.drives[drive].fault(code)
            self._apply()

    def inject_encoder_jump(self, drive: int, counts: int) -> None:
        with self._lock:
            self.drives[drive].count_offset += counts

    def stop_responding(self, hung: bool = True) -> None:
        """Every drive's communication dies (no TPDO, heartbeat, EMCY or SDO; frames are
        ignored). Their application keeps running: the RPDO timeout takes the torque off."""
        with self._lock:
            self.hung = hung

    def __enter__(self) -> SimCia402Drives:
        return self


def drive_specs(n: int, *, node_ids: Iterable[int] | None = None, drum_radius_m: float = 0.03,
                increments_per_rev: int = 120_000, **common: Any) -> list[DriveSpec]:
    """``n`` healthy drive specs (node ids 1..n unless given)."""
    ids = list(node_ids) if node_ids is not None else list(range(1, n + 1))
    return [DriveSpec(node_id=i, drum_radius_m=drum_radius_m,
                      increments_per_rev=increments_per_rev, **common) for i in ids]
