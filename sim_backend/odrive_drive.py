"""Simulated ODrives (CAN Simple, firmware 0.6.x layouts) on a python-can virtual bus.

A peer of real ODrives, attached by the composing layer (``paradapt.rig_odrive``) to the
virtual channel the ``odrive`` backend opens. Each :class:`SimOdriveAxis` models what the
backend relies on:

* the axis states IDLE and CLOSED_LOOP_CONTROL (Set_Axis_State; a request for closed
  loop is refused while an error is active, or when ``refuse_closed_loop``), the control
  and input mode (Set_Controller_Mode; only TORQUE_CONTROL produces torque);
* Set_Input_Torque (N·m at the motor) limited by ``torque_soft_max`` and by
  ``current_soft_max × torque_constant``, turned into cable tension at the drum
  (``torque · gear / r``; a negative torque leaves the cable slack, 0 N);
* the cyclic messages at their configured rates in *simulated* time (heartbeat,
  encoder estimates, Get_Error, bus voltage/current; the ``*_msg_rate_ms`` endpoints),
  and the RTR requests (Get_Version, Heartbeat, Get_Error, estimates, bus V/I);
* the endpoints of :data:`hal.odrive_config.ENDPOINT_NAMES` under the simulated ids
  :data:`hal.odrive_config.SIM_ENDPOINTS` (RxSdo read → TxSdo; write without answer);
* the watchdog (``enable_watchdog``, ``watchdog_timeout``, fed by Set_Input_Torque): on
  expiry the axis disarms to IDLE with WATCHDOG_TIMER_EXPIRED; Estop disarms with
  ESTOP_REQUESTED; Clear_Errors clears the active errors and the disarm reason;
* the encoder position estimate in turns from the plant's actuator lengths (float32 on
  the wire, as the ODrive's).

Not modelled: the current loop, motor and encoder dynamics (torque applies when the
message arrives), calibration and the other axis states (a request for them is
ignored), the input filters and ramps (only PASSTHROUGH), the brake resistor, the bus
voltage (constant ``bus_voltage_v``; the bus current is reported as the sum of the axis'
motor current, the supply-side ratio is not modelled), temperatures, the firmware's own
startup sequence, CAN error states of a real controller (bus-off is injected as an error
frame), the endpoints' JSON CRC and every endpoint beyond the list above.

:class:`SimOdrives` is the group on one bus: lockstep (:meth:`SimOdrives.step`, called by
the loop's clock) or real time (:meth:`SimOdrives.start` runs a thread; the host calls
:meth:`SimOdrives.catch_up` right after each tick's batch, as for the CiA 402 drives).
"""

from __future__ import annotations

import math
import struct
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import can
import numpy as np

from firmware_bridge.links import bus_off_error_frame
from hal import odrive_codec as oc
from hal.odrive_config import ENDPOINT_NAMES, SIM_ENDPOINTS
from sim_backend.bus_thread import IDLE_WAKE_S, BusThreadDevice, raise_priority
from sim_backend.firmware.core import PlantPort


@dataclass
class OdriveSpec:
    """What makes one simulated ODrive axis differ (defaults: a healthy axis).

    Attributes:
        node_id: CAN Simple node id.
        drum_radius_m: the drum it turns, m.
        gear_ratio: motor turns per drum turn.
        torque_constant_nm_per_a: its ``motor.torque_constant`` (at the motor).
        current_soft_max_a: its ``motor.current_soft_max``.
        torque_soft_max_nm: its ``torque_soft_max`` (at the motor).
        fw: the firmware version Get_Version reports.
        initial_error: an error it powers up with (0: none).
        refuse_closed_loop: never enters closed loop (tests of the step timeout).
        present: False: no such node on the bus.
    """

    node_id: int
    drum_radius_m: float = 0.03
    gear_ratio: float = 1.0
    torque_constant_nm_per_a: float = 0.3
    current_soft_max_a: float = 8.0
    torque_soft_max_nm: float = 2.4
    fw: tuple[int, int, int] = (0, 6, 10)
    initial_error: int = 0
    refuse_closed_loop: bool = False
    present: bool = True


@dataclass
class OdriveSimStats:
    """Counters of the simulated ODrives (run.json → firmware)."""

    torque_msgs: int = 0
    estimates_sent: int = 0
    estimates_dropped: int = 0
    heartbeats_sent: int = 0
    sdo_requests: int = 0
    faults: list[str] = field(default_factory=list)


class SimOdriveAxis:
    """One ODrive axis: the behaviour of the module docstring."""

    def __init__(self, spec: OdriveSpec, stats: OdriveSimStats) -> None:
        self.spec = spec
        self.id = spec.node_id
        self.stats = stats
        self.state = oc.AxisState.IDLE
        self.control_mode = int(oc.ControlMode.POSITION_CONTROL)
        self.input_mode = int(oc.InputMode.PASSTHROUGH)
        self.input_torque = 0.0
        self.applied_nm = 0.0
        self.active_errors = spec.initial_error
        self.disarm_reason = spec.initial_error
        self.since_feed_s = 0.0
        self.pos_offset_turns = 0.0
        self.pos_turns = 0.0
        self.vel_turns_s = 0.0
        # the endpoints (ODrive factory defaults for the message rates)
        self.values: dict[str, float | int] = {
            "axis0.config.motor.torque_constant": spec.torque_constant_nm_per_a,
            "axis0.config.motor.current_soft_max": spec.current_soft_max_a,
            "axis0.config.torque_soft_max": spec.torque_soft_max_nm,
            "axis0.config.watchdog_timeout": 0.0,
            "axis0.config.enable_watchdog": 0,
            "axis0.config.can.heartbeat_msg_rate_ms": 100,
            "axis0.config.can.encoder_msg_rate_ms": 10,
            "axis0.config.can.error_msg_rate_ms": 0,
            "axis0.config.can.bus_voltage_msg_rate_ms": 0,
            "axis0.controller.config.control_mode": self.control_mode,
            "axis0.controller.config.input_mode": self.input_mode,
        }
        self._by_id = {ep: name for name, ep in SIM_ENDPOINTS.items()}

    # ------------------------------------------------------------- behaviour
    def disarm(self, error: int) -> None:
        """An error disarms the axis: torque off, IDLE, the error active and the reason kept."""
        self.active_errors |= error
        self.disarm_reason = error
        self.state = oc.AxisState.IDLE
        self.applied_nm = 0.0
        self.stats.faults.append(f"node {self.id}: {oc.error_text(error)}")

    def request_state(self, requested: int) -> None:
        if requested == oc.AxisState.IDLE:
            self.state = oc.AxisState.IDLE
        elif requested == oc.AxisState.CLOSED_LOOP_CONTROL:
            if self.active_errors or self.spec.refuse_closed_loop:
                return  # the ODrive stays where it is; the host sees it in the heartbeat
            self.state = oc.AxisState.CLOSED_LOOP_CONTROL
            self.since_feed_s = 0.0
        self._apply_torque()

    def set_input_torque(self, torque_nm: float) -> None:
        self.input_torque = torque_nm
        self.since_feed_s = 0.0
        self.stats.torque_msgs += 1
        self._apply_torque()

    def _apply_torque(self) -> None:
        if self.state is not oc.AxisState.CLOSED_LOOP_CONTROL or \
                self.control_mode != oc.ControlMode.TORQUE_CONTROL or not math.isfinite(self.input_torque):
            self.applied_nm = 0.0
            return
        v = self.values
        lim = min(float(v["axis0.config.torque_soft_max"]),
                  float(v["axis0.config.motor.current_soft_max"]) *
                  float(v["axis0.config.motor.torque_constant"]))
        self.applied_nm = max(-lim, min(lim, self.input_torque))

    def tension_n(self) -> float:
        """The cable tension the applied torque makes at the drum, N (slack: 0)."""
        return max(0.0, self.applied_nm * self.spec.gear_ratio / self.spec.drum_radius_m)

    def tick_watchdog(self, dt_s: float) -> None:
        if self.state is oc.AxisState.CLOSED_LOOP_CONTROL and self.values["axis0.config.enable_watchdog"]:
            self.since_feed_s += dt_s
            timeout = float(self.values["axis0.config.watchdog_timeout"])
            if timeout > 0 and self.since_feed_s > timeout + 1e-12:
                self.disarm(oc.ERR_WATCHDOG_TIMER_EXPIRED)

    def sdo(self, data: bytes) -> bytes | None:
        """RxSdo: the TxSdo answer of a read, None for a write or an unknown endpoint."""
        self.stats.sdo_requests += 1
        op, ep, raw = oc.decode_sdo(data)
        name = self._by_id.get(ep)
        if name is None:
            return None
        kind = ENDPOINT_NAMES[name]
        if op == oc.SDO_WRITE:
            self.values[name] = oc.unpack_value(kind, raw)
            if name == "axis0.controller.config.control_mode":
                self.control_mode = int(self.values[name])
            elif name == "axis0.controller.config.input_mode":
                self.input_mode = int(self.values[name])
            self._apply_torque()
            return None
        return oc.sdo_payload(0, ep, oc.pack_value(kind, self.values[name]))

    def set_controller_mode(self, data: bytes) -> None:
        cm, im = struct.unpack_from("<II", data)
        self.control_mode, self.input_mode = int(cm), int(im)
        self.values["axis0.controller.config.control_mode"] = self.control_mode
        self.values["axis0.controller.config.input_mode"] = self.input_mode
        self._apply_torque()

    def rate_ms(self, what: str) -> int:
        return int(self.values[f"axis0.config.can.{what}_msg_rate_ms"])

    def heartbeat(self) -> bytes:
        return oc.heartbeat_payload(self.active_errors, int(self.state))

    def current_a(self) -> float:
        return abs(self.applied_nm) / float(self.values["axis0.config.motor.torque_constant"])


class SimOdrives(BusThreadDevice):
    """N simulated ODrive axes on one python-can virtual channel, driving one plant.

    Args:
        plant: the robot's plant (``PlantPort``: set_efforts, advance, actuator_positions).
        channel: the virtual channel the host's bus is on.
        specs: one :class:`OdriveSpec` per actuator, in actuator order.
        bus_voltage_v: the DC bus voltage they report, V.
    """

    def __init__(self, plant: PlantPort, channel: str, specs: Sequence[OdriveSpec],
                 bus_voltage_v: float = 24.0) -> None:
        super().__init__()
        self.plant = plant
        self.bus = can.Bus(interface="virtual", channel=channel)
        self.stats = OdriveSimStats()
        self.axes = [SimOdriveAxis(s, self.stats) for s in specs]
        self._by_node = {a.id: a for a in self.axes if a.spec.present}
        self.bus_voltage_v = bus_voltage_v
        self._lock = threading.RLock()
        self.hung = False
        self.time_s = 0.0
        self._t_us = 0
        self._drop = 0
        self._corrupt = 0
        self._q0 = np.asarray(plant.actuator_positions(), dtype=float).copy()
        self._turns_per_m = [s.gear_ratio / (2 * math.pi * s.drum_radius_m) for s in specs]
        self._last_s: float | None = None
        self.cyclic = False
        self._latch()
        self._apply()

    # ------------------------------------------------------------------ plant
    def _latch(self, dt_s: float = 0.0) -> None:
        q = np.asarray(self.plant.actuator_positions(), dtype=float)
        for i, a in enumerate(self.axes):
            pos = float(np.float32((q[i] - self._q0[i]) * self._turns_per_m[i] + a.pos_offset_turns))
            if dt_s > 0:
                a.vel_turns_s = (pos - a.pos_turns) / dt_s
            a.pos_turns = pos

    def _apply(self) -> None:
        self.plant.set_efforts([a.tension_n() for a in self.axes])

    def states(self) -> list[oc.AxisState]:
        return [a.state for a in self.axes]

    # ------------------------------------------------------------------ frames
    def _send(self, node: int, cmd: int, data: bytes) -> None:
        self.bus.send(can.Message(arbitration_id=oc.can_id(node, cmd), data=data,
                                  is_extended_id=False))

    def _answer(self, a: SimOdriveAxis, cmd: int) -> None:
        """The answer to an RTR request (or the cyclic message) ``cmd`` of axis ``a``."""
        if cmd == oc.CMD_GET_VERSION:
            self._send(a.id, cmd, oc.version_payload(a.spec.fw))
        elif cmd == oc.CMD_HEARTBEAT:
            self._send(a.id, cmd, a.heartbeat())
            self.stats.heartbeats_sent += 1
        elif cmd == oc.CMD_GET_ERROR:
            self._send(a.id, cmd, oc.error_payload(a.active_errors, a.disarm_reason))
        elif cmd == oc.CMD_GET_ENCODER_ESTIMATES:
            if self._drop:
                self._drop -= 1
                self.stats.estimates_dropped += 1
                return
            if self._corrupt:
                self._corrupt -= 1
                self.bus.send(can.Message(arbitration_id=0x008, is_error_frame=True,
                                          is_extended_id=False, data=bytes(8)))
                return
            self._send(a.id, cmd, oc.estimates_payload(a.pos_turns, a.vel_turns_s))
            self.stats.estimates_sent += 1
        elif cmd == oc.CMD_GET_BUS_VOLTAGE_CURRENT:
            total = sum(x.current_a() for x in self.axes)
            self._send(a.id, cmd, oc.bus_vi_payload(self.bus_voltage_v, total))

    def _handle(self, msg: can.Message) -> None:
        if msg.is_error_frame or msg.is_extended_id:
            return
        node, cmd = oc.split_id(msg.arbitration_id)
        a = self._by_node.get(node)
        if a is None:
            return
        if msg.is_remote_frame:
            self._answer(a, cmd)
            return
        data = bytes(msg.data)
        if cmd == oc.CMD_SET_INPUT_TORQUE and len(data) >= 4:
            a.set_input_torque(oc.decode_torque(data))
            if a.state is oc.AxisState.CLOSED_LOOP_CONTROL:
                self.cyclic = True  # the host's cyclic phase: it calls catch_up each tick
        elif cmd == oc.CMD_SET_AXIS_STATE and len(data) >= 4:
            a.request_state(struct.unpack_from("<I", data)[0])
        elif cmd == oc.CMD_SET_CONTROLLER_MODE and len(data) >= 8:
            a.set_controller_mode(data)
        elif cmd == oc.CMD_RX_SDO and len(data) >= 8:
            reply = a.sdo(data)
            if reply is not None:
                self._send(a.id, oc.CMD_TX_SDO, reply)
        elif cmd == oc.CMD_ESTOP:
            a.disarm(oc.ERR_ESTOP_REQUESTED)
        elif cmd == oc.CMD_CLEAR_ERRORS:
            a.active_errors = 0
            a.disarm_reason = 0

    def process_pending(self, quiet_s: float = 0.0) -> int:
        """Handle every frame waiting on the bus now (a hung group reads and drops them);
        with ``quiet_s``, also those that follow within ``quiet_s`` of the last (the
        thread's way to take a batch the host is still sending as one)."""
        n = 0
        with self._lock:
            while True:
                msg = self.bus.recv(timeout=quiet_s if n else 0.0)
                if msg is None:
                    break
                n += 1
                if not self.hung:
                    self._handle(msg)
            if n:
                self._apply()
        return n

    def advance(self, dt_s: float) -> None:
        """Simulated time on by ``dt_s``: watchdogs, the plant, then the cyclic messages due
        at each whole millisecond crossed (Get_Error before the heartbeat of the same ms)."""
        self.time_s += dt_s
        for a in self.axes:  # the watchdog runs even when the communication is dead
            before = a.state
            a.tick_watchdog(dt_s)
            if a.state is not before:
                self._apply()
        self.plant.advance(dt_s)
        t0 = self._t_us
        self._t_us = t1 = t0 + int(round(dt_s * 1e6))
        self._latch(dt_s)
        if self.hung:
            return
        for ms in range(t0 // 1000 + 1, t1 // 1000 + 1):
            for a in self.axes:
                if not a.spec.present:
                    continue
                for what, cmd in (("encoder", oc.CMD_GET_ENCODER_ESTIMATES),
                                  ("error", oc.CMD_GET_ERROR),
                                  ("bus_voltage", oc.CMD_GET_BUS_VOLTAGE_CURRENT),
                                  ("heartbeat", oc.CMD_HEARTBEAT)):
                    rate = a.rate_ms(what)
                    if rate > 0 and ms % rate == 0:
                        self._answer(a, cmd)

    def step(self, dt_s: float) -> None:
        """Lockstep: answer the tick's frames, then move simulated time on by ``dt_s``."""
        with self._lock:
            self.process_pending()
            self.advance(dt_s)

    # ------------------------------------------------------------------ real time
    def catch_up(self, until_s: float | None = None, quiet_s: float = 0.0) -> None:
        """Real time: answer every waiting frame, then advance simulated time to
        ``until_s`` (monotonic; now if None or later)."""
        with self._lock:
            self.process_pending(quiet_s)
            now = time.monotonic()
            target = now if until_s is None or until_s > now else until_s
            if self._last_s is None:
                self._last_s = target
            elif target > self._last_s:
                self.advance(target - self._last_s)
                self._last_s = target

    def start(self) -> None:
        """Run in real time: a thread answers requests within ~1 ms until the cyclic phase,
        then keeps simulated time every few ms; the host's :meth:`catch_up` after each
        batch answers in the loop's thread."""
        self._start_thread("sim-odrive")

    def _run(self) -> None:
        raise_priority()
        self.catch_up()
        while not self._stop.wait(IDLE_WAKE_S if self.cyclic else 0.0005):
            self.catch_up(quiet_s=0.0003)

    # ------------------------------------------------------------------ injection
    def drop_feedback(self, n: int) -> None:
        """The next ``n`` encoder estimates are not sent."""
        with self._lock:
            self._drop += n

    def corrupt_feedback(self, n: int) -> None:
        """The next ``n`` encoder estimates arrive corrupted (an error frame each)."""
        with self._lock:
            self._corrupt += n

    def send_bus_off(self) -> None:
        """A SocketCAN-style bus-off error frame (the virtual bus has none of its own)."""
        with self._lock:
            self.bus.send(bus_off_error_frame())

    def inject_drive_fault(self, axis: int, error: int = oc.ERR_DRV_FAULT) -> None:
        """Axis ``axis`` (0-based) disarms now with ``error`` (default: gate driver fault)."""
        with self._lock:
            self.axes[axis].disarm(error)
            self._apply()

    def inject_encoder_jump(self, axis: int, turns: float) -> None:
        with self._lock:
            self.axes[axis].pos_offset_turns += turns

    def stop_responding(self, hung: bool = True) -> None:
        """Every axis' communication dies (nothing sent, frames ignored); the watchdog
        still runs and disarms the axes once it expires."""
        with self._lock:
            self.hung = hung
