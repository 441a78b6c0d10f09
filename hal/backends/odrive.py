"""The ``odrive`` HAL backend: ODrive BLDC drives over "CAN Simple" (firmware 0.6.x) in torque control.

The HAL is handed a python-can bus (``open_bus``) and the configuration; whoever composes
the rig (``paradapt.rig_odrive``) decides what is on the other side — real ODrives on
socketcan, or simulated ones (``sim_backend.odrive_drive``) on a virtual channel.
Message ids, layouts and error codes: :mod:`hal.odrive_codec`.

* **configure** (every axis checked before any is armed): Get_Version (the firmware's
  major.minor must be ``hardware.odrive.firmware``: the endpoint ids belong to it), the
  heartbeat (an axis with an active error is refused, its errors named, unless
  ``fault_reset`` clears them), the axis state (anything but IDLE is set IDLE first);
  through the endpoint messages (RxSdo/TxSdo) the motor torque constant, the current
  limit and the torque limit are read back and refused when they disagree with
  ``robot.drives[i]`` (torque constant and current limit within 1 %) or would allow
  more than 80 N at the drum, or less than ``robot.tension_max_n``, naming both values;
  the watchdog (``watchdog_timeout`` = the loop's watchdog, ``enable_watchdog``), the
  cyclic message rates (estimates every loop period, heartbeat, Get_Error, bus V/I) and
  the controller mode (TORQUE_CONTROL, PASSTHROUGH) are written and read back.
* **activate**: each axis gets the holding torque, then Set_Axis_State
  CLOSED_LOOP_CONTROL, and must report it in its heartbeat within
  ``step_timeout_s`` (the state and errors named otherwise; axes already armed are set
  IDLE again); then every axis' estimate is requested once so the first cycle has one.
* **cyclic**: each period the host sends one Set_Input_Torque per axis; the ODrives'
  cyclic encoder estimates (position in turns) are the encoder sample of the next read.
  Faults of ``write``: an axis error in the heartbeat or Get_Error (named, with the
  disarm reason), an axis leaving CLOSED_LOOP_CONTROL, a missed heartbeat (none within
  1.5 × the heartbeat period), bus-off and error-passive; a missed estimate is a stale
  sample for the supervisor (``encoder_stale_cycles``). The ODrive's own watchdog
  disarms an axis whose host falls silent.
* **stop**: the safe stop's ramp is sent as torques; deactivation sets every axis IDLE;
  an emergency stop is the ODrive's Estop message (the axis latches ESTOP_REQUESTED).

Torque: N at the drum → N·m at the motor (``tension · r / gear``, float32, rounded
towards zero, clamped to the tension limits: :class:`hal.odrive_codec.TorqueEncoder`).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import can

from firmware_bridge.links import (
    CAN_ERR_BUSOFF,
    CAN_ERR_CRTL,
    CAN_ERR_CRTL_ACTIVE,
    CAN_ERR_CRTL_RX_PASSIVE,
    CAN_ERR_CRTL_TX_PASSIVE,
    CAN_ERR_RESTARTED,
    LinkStats,
)
from hal import odrive_codec as oc
from hal.backends.common import BusDrives, BusEncoders, Injector
from hal.base import DriveStatus, EncoderSample, Status
from hal.config import HardwareConfig, HardwareConfigError
from hal.errors import ConfigureError
from hal.odrive_config import ENDPOINT_NAMES, OdriveConfig

#: worst-case bus-load budget (as firmware_bridge.busload)
MAX_LOAD = 0.7
#: relative tolerance of a read-back value against the hardware file
MATCH_TOLERANCE = 0.01


def load_of(cfg: HardwareConfig, ocfg: OdriveConfig) -> oc.OdriveLoad:
    """The cyclic message set's load for this configuration."""
    return oc.message_set_load(cfg.rate_hz, cfg.n_drives, cfg.can_bitrate,
                               heartbeat_period_s=ocfg.heartbeat_period_s,
                               error_period_s=ocfg.error_period_s,
                               bus_vi_period_s=ocfg.bus_vi_period_s)


def check_fits(cfg: HardwareConfig, ocfg: OdriveConfig) -> None:
    """Refuse a rate the ODrives cannot send estimates at, or a message set the bus
    cannot carry within 70 % worst case (before anything opens).

    Raises:
        HardwareConfigError: naming the rate or the load and the allowed range.
    """
    period_ms = 1000.0 / cfg.rate_hz
    if period_ms < 1 - 1e-9 or abs(period_ms - round(period_ms)) > 1e-9:
        raise HardwareConfigError(
            f"hardware.rate_hz={cfg.rate_hz:g}: the ODrive sends its encoder estimates every "
            f"whole millisecond (encoder_msg_rate_ms); allowed: 1000 Hz, 500 Hz, 333.33 Hz, ... "
            f"(1000 / n)")
    load = load_of(cfg, ocfg)
    if load.worst_case > MAX_LOAD:
        top = oc.max_rate_hz(cfg.n_drives, cfg.can_bitrate, MAX_LOAD,
                             heartbeat_period_s=ocfg.heartbeat_period_s,
                             error_period_s=ocfg.error_period_s,
                             bus_vi_period_s=ocfg.bus_vi_period_s)
        raise HardwareConfigError(
            f"hardware.can.bitrate={cfg.can_bitrate}: {cfg.n_drives} x (Set_Input_Torque + "
            f"encoder estimates) at {cfg.rate_hz:g} Hz plus heartbeat, Get_Error and bus V/I "
            f"load the bus {100 * load.worst_case:.1f} % worst case; allowed: <= "
            f"{100 * MAX_LOAD:.0f} % (<= {top:g} Hz at this bitrate; the highest rate the ODrive "
            f"streams at within it: {oc.streamable_rate_hz(top):.6g} Hz)")


@dataclass
class AxisNode:
    """What the host knows of one axis (written by the bus pump)."""

    node_id: int
    pos_turns: float = 0.0
    vel_turns_s: float = 0.0
    fresh: bool = False
    seen: bool = False
    est_t: float = 0.0
    axis_error: int = 0
    axis_state: int | None = None
    hb_t: float = 0.0
    heartbeats: int = 0
    active_errors: int = 0
    disarm_reason: int = 0
    bus_voltage_v: float = math.nan
    bus_current_a: float = math.nan
    version: oc.Version | None = None
    torque_constant_nm_per_a: float = math.nan  # read back at configure (motor side)


class OdriveBus:
    """The CAN bus of one rig and its ODrive axes, shared by drives and encoders.

    Args:
        open_bus: opens the python-can bus (called by the first ``acquire``).
        cfg: hardware configuration (rate, tension limits, watchdog, drum radii).
        ocfg: the ODrive section (node ids, gears, periods, endpoints).
        kick: lockstep only: lets the simulated ODrives answer what was sent, at once.
        after_tick: called with the loop time after every tick's batch (real-time sim).
        on_close: called after the bus is shut down (stops a simulation).
        fault_reset: clear an axis' active errors at configure (else refused, named).
        max_speed_m_per_s: fastest plausible cable speed (encoder jump check).
    """

    def __init__(self, open_bus: Callable[[], can.BusABC], cfg: HardwareConfig,
                 ocfg: OdriveConfig, *, kick: Callable[[], None] | None = None,
                 after_tick: Callable[[float], None] | None = None,
                 on_close: Callable[[], None] | None = None, fault_reset: bool = False,
                 max_speed_m_per_s: float = 5.0) -> None:
        if len(ocfg.drives) != cfg.n_drives:
            raise HardwareConfigError(f"hardware.odrive.drives has {len(ocfg.drives)} entries; "
                                      f"robot.drives has {cfg.n_drives}")
        self._open_bus = open_bus
        self.cfg = cfg
        self.ocfg = ocfg
        self.kick = kick
        self.after_tick = after_tick
        self._on_close = on_close
        self.fault_reset = fault_reset
        self.max_speed_m_per_s = max_speed_m_per_s
        self.n = cfg.n_drives
        self.bus: can.BusABC | None = None
        self._users = 0
        self.stats = LinkStats()
        self.bus_state = "active"
        self.lost_reason = ""
        self.nodes = [AxisNode(d.node_id) for d in ocfg.drives]
        self._index = {d.node_id: i for i, d in enumerate(ocfg.drives)}
        self.encoders = [oc.TorqueEncoder(hw.drum_radius_m, d.gear_ratio, cfg.tension_min_n,
                                          cfg.tension_max_n)
                         for hw, d in zip(cfg.drives, ocfg.drives, strict=True)]
        #: metres of cable per motor turn
        self.m_per_turn = [2 * math.pi * hw.drum_radius_m / d.gear_ratio
                           for hw, d in zip(cfg.drives, ocfg.drives, strict=True)]
        self._torque_msgs = [can.Message(arbitration_id=oc.can_id(d.node_id, oc.CMD_SET_INPUT_TORQUE),
                                         data=bytes(4), is_extended_id=False) for d in ocfg.drives]
        self.last_torque_nm = [0.0] * self.n
        self._sdo_answers: dict[tuple[int, int], bytes] = {}
        self.t_now = 0.0
        self.time_source: Callable[[], float | None] | None = None
        self.cyclic = False
        self.injector: Injector | None = None
        self.estop_requested = ""
        self.faulted = ""
        #: what configure and activate did, for the log
        self.walk_log: list[str] = []

    # for experiment.run_built (``bus.link.stats``)
    @property
    def link(self) -> OdriveBus | None:
        return self if self.bus is not None else None

    # ------------------------------------------------------------- lifecycle
    def acquire(self) -> None:
        """Open the bus for one more user; the first also configures every axis.

        Raises:
            ConfigureError: the bus cannot be opened or an axis is refused (named).
        """
        if self.bus is None:
            self._open()
            try:
                self._configure()
            except BaseException:
                self._close()
                raise
        self._users += 1

    def _open(self) -> None:
        try:
            self.bus = self._open_bus()
        except (can.CanError, OSError, ValueError) as exc:
            raise ConfigureError(f"odrive: cannot open CAN interface {self.cfg.can_interface!r} "
                                 f"channel {self.cfg.can_channel!r}: {exc}") from exc

    def release(self) -> None:
        """One user less; the last sets every axis IDLE and closes the bus."""
        self._users = max(0, self._users - 1)
        if self._users == 0 and self.bus is not None:
            self._close()

    def _close(self) -> None:
        try:
            if self.bus is not None:
                try:
                    for nd in self.nodes:
                        self._send(nd.node_id, oc.CMD_SET_AXIS_STATE,
                                   oc.axis_state_payload(oc.AxisState.IDLE))
                    if self.kick is not None:
                        self.kick()
                except (can.CanError, OSError):
                    pass
                self.bus.shutdown()
        finally:
            self.bus = None
            self.cyclic = False
            if self._on_close is not None:
                self._on_close()

    # ---------------------------------------------------------------- traffic
    def _send(self, node: int, cmd: int, data: bytes = b"", rtr: bool = False) -> None:
        assert self.bus is not None
        self.bus.send(can.Message(arbitration_id=oc.can_id(node, cmd), data=data,
                                  is_extended_id=False, is_remote_frame=rtr,
                                  dlc=oc.DLC.get(cmd, len(data)) if rtr else len(data)))
        self.stats.frames_sent += 1

    def _dispatch(self, msg: can.Message) -> None:
        if msg.is_error_frame:
            self._on_error_frame(msg)
            return
        if msg.is_extended_id or msg.is_remote_frame:
            return
        node, cmd = oc.split_id(msg.arbitration_id)
        i = self._index.get(node)
        if i is None:
            return
        self.stats.frames_received += 1
        s = self.nodes[i]
        data = bytes(msg.data)
        try:
            if cmd == oc.CMD_GET_ENCODER_ESTIMATES:
                s.pos_turns, s.vel_turns_s = oc.decode_estimates(data)
                s.fresh = s.seen = True
                s.est_t = self.t_now
            elif cmd == oc.CMD_HEARTBEAT:
                hb = oc.decode_heartbeat(data)
                s.axis_error, s.axis_state = hb.axis_error, hb.axis_state
                s.hb_t = self.t_now
                s.heartbeats += 1
            elif cmd == oc.CMD_GET_ERROR:
                s.active_errors, s.disarm_reason = oc.decode_error(data)
            elif cmd == oc.CMD_GET_BUS_VOLTAGE_CURRENT:
                s.bus_voltage_v, s.bus_current_a = oc.decode_bus_vi(data)
            elif cmd == oc.CMD_TX_SDO:
                _r, ep, raw = oc.decode_sdo(data)
                self._sdo_answers[(node, ep)] = raw
            elif cmd == oc.CMD_GET_VERSION:
                s.version = oc.decode_version(data)
        except Exception:  # a short or malformed payload (struct.error): counted, skipped
            self.stats.decode_errors += 1

    def _on_error_frame(self, msg: can.Message) -> None:
        # the SocketCAN layout, as firmware_bridge.links.CanLink reads it
        self.stats.error_frames += 1
        cls_bits = msg.arbitration_id
        ctrl = msg.data[1] if len(msg.data) > 1 else 0
        if cls_bits & CAN_ERR_BUSOFF:
            if self.bus_state != "bus-off":
                self.stats.bus_off_events += 1
            self.bus_state = "bus-off"
        elif cls_bits & CAN_ERR_RESTARTED:
            self.bus_state = "active"
        elif cls_bits & CAN_ERR_CRTL:
            if ctrl & (CAN_ERR_CRTL_RX_PASSIVE | CAN_ERR_CRTL_TX_PASSIVE):
                if self.bus_state != "bus-off":
                    self.bus_state = "error-passive"
            elif ctrl & CAN_ERR_CRTL_ACTIVE and self.bus_state != "bus-off":
                self.bus_state = "active"

    def pump(self) -> None:
        """Drain the bus without blocking (never raises)."""
        bus = self.bus
        if bus is None:
            return
        dispatch = self._dispatch
        try:
            while True:
                msg = bus.recv(0.0)
                if msg is None:
                    return
                dispatch(msg)
        except (can.CanError, OSError) as exc:
            self.lost_reason = f"CAN receive failed: {exc}"

    def health_reason(self) -> str:
        """'' while the bus can carry commands, else why not."""
        if self.bus is None:
            return "CAN bus closed"
        if self.lost_reason:
            return self.lost_reason
        if self.bus_state == "bus-off":
            return "CAN bus-off"
        if self.bus_state == "error-passive":
            return "CAN error-passive"
        return ""

    def _wait(self, done: Callable[[], bool], timeout_s: float) -> bool:
        """Lockstep: the simulated ODrives answer at once; real time: poll until ``done``."""
        if self.kick is not None:
            self.kick()
            self.pump()
            return done()
        deadline = time.monotonic() + timeout_s
        while True:
            self.pump()
            if done():
                return True
            if time.monotonic() >= deadline:
                return False
            time.sleep(0.0005)

    def send_tick(self, t: float, setpoints_n: Sequence[float]) -> int:
        """One Set_Input_Torque per axis (encoded, limited); returns frames sent."""
        bus = self.bus
        assert bus is not None
        sent = 0
        last = self.last_torque_nm
        for i, msg in enumerate(self._torque_msgs):
            enc = self.encoders[i]
            tq = last[i] = enc.torque_nm(setpoints_n[i])
            msg.data = bytearray(oc.torque_payload(tq))
            try:
                bus.send(msg)
                sent += 1
            except (can.CanError, OSError):
                self.stats.send_errors += 1
                self.stats.dropped_tx += len(self._torque_msgs) - i - 1
                break
        self.stats.frames_sent += sent
        return sent

    # ------------------------------------------------------------- endpoints
    def read_endpoint(self, i: int, name: str) -> float | int:
        """The value of endpoint ``name`` of axis ``i`` (RxSdo read → TxSdo).

        Raises:
            ConfigureError: no answer within ``sdo_timeout_s`` (node and endpoint named).
        """
        nid = self.nodes[i].node_id
        ep = self.ocfg.endpoints[name]
        self._sdo_answers.pop((nid, ep), None)
        self._send(nid, oc.CMD_RX_SDO, oc.sdo_payload(oc.SDO_READ, ep))
        if not self._wait(lambda: (nid, ep) in self._sdo_answers, self.ocfg.sdo_timeout_s):
            raise ConfigureError(f"odrive node {nid}: no answer to reading endpoint {name} (id {ep}) "
                                 f"within {self.ocfg.sdo_timeout_s:g} s (wrong endpoint id for "
                                 f"this firmware? hardware.odrive.endpoints)")
        return oc.unpack_value(ENDPOINT_NAMES[name], self._sdo_answers.pop((nid, ep)))

    def write_endpoint(self, i: int, name: str, value: float | int) -> None:
        """Write endpoint ``name`` of axis ``i``, then read it back.

        Raises:
            ConfigureError: it reads back another value (both named), or no answer.
        """
        nid = self.nodes[i].node_id
        kind = ENDPOINT_NAMES[name]
        self._send(nid, oc.CMD_RX_SDO, oc.sdo_payload(oc.SDO_WRITE, self.ocfg.endpoints[name],
                                                       oc.pack_value(kind, value)))
        got = self.read_endpoint(i, name)
        want = oc.unpack_value(kind, oc.pack_value(kind, value))
        if got != want:
            raise ConfigureError(f"odrive node {nid}: wrote {name} = {want!r}, it reads back {got!r}")
        self.walk_log.append(f"node {nid}: {name} = {got!r}")

    # ------------------------------------------------------------- configure
    def _request(self, i: int, cmd: int, got: Callable[[], bool], what: str) -> None:
        nid = self.nodes[i].node_id
        self._send(nid, cmd, rtr=True)
        if not self._wait(got, self.ocfg.sdo_timeout_s):
            raise ConfigureError(f"odrive node {nid} does not answer: no {what} within "
                                 f"{self.ocfg.sdo_timeout_s:g} s (powered? node id? bitrate "
                                 f"{self.cfg.can_bitrate}? firmware 0.6 or later?)")

    def _heartbeat(self, i: int) -> None:
        """Request axis ``i``'s heartbeat (RTR) and wait for it (its state and error)."""
        s = self.nodes[i]
        before = s.heartbeats
        self._request(i, oc.CMD_HEARTBEAT, lambda: s.heartbeats > before, "heartbeat")

    def _identify(self, i: int) -> None:
        """Version and heartbeat of axis ``i``; refuses another firmware and active errors."""
        s = self.nodes[i]
        nid = s.node_id
        s.version = None
        self._request(i, oc.CMD_GET_VERSION, lambda: s.version is not None, "Get_Version answer")
        assert s.version is not None
        want = self.ocfg.firmware_major_minor
        if s.version.fw[:2] != want:
            raise ConfigureError(
                f"odrive node {nid}: firmware {s.version.fw_text}, the configuration's endpoint ids "
                f"are for {self.ocfg.firmware}; allowed: firmware {self.ocfg.firmware}.x (set "
                f"hardware.odrive.firmware and .endpoints for the installed firmware)")
        self._heartbeat(i)
        if s.axis_error:
            if not self.fault_reset:
                raise ConfigureError(
                    f"odrive node {nid} has active errors {oc.error_text(s.axis_error)}; fix the "
                    f"cause, then clear them with --fault-reset (or `paradapt home`); never cleared "
                    f"silently")
            self._send(nid, oc.CMD_CLEAR_ERRORS, b"\0")
            self._heartbeat(i)
            if s.axis_error:
                raise ConfigureError(f"odrive node {nid}: errors {oc.error_text(s.axis_error)} "
                                     f"remain after Clear_Errors")
            self.walk_log.append(f"node {nid}: errors cleared")
        if s.axis_state != oc.AxisState.IDLE:
            self._send(nid, oc.CMD_SET_AXIS_STATE, oc.axis_state_payload(oc.AxisState.IDLE))
            self.walk_log.append(f"node {nid}: {oc.axis_state_name(s.axis_state)} -> IDLE")

    def check_limits(self, i: int) -> str:
        """Read back torque constant, current limit and torque limit of axis ``i`` and
        check them against the hardware file and the 80 N rating; returns a summary.

        Raises:
            ConfigureError: a value that disagrees (both values named) or allows > 80 N.
        """
        cfg = self.cfg
        hw = cfg.drives[i]
        gear = self.ocfg.drives[i].gear_ratio
        nid = self.nodes[i].node_id
        r = hw.drum_radius_m
        kt = float(self.read_endpoint(i, "axis0.config.motor.torque_constant"))
        self.nodes[i].torque_constant_nm_per_a = kt
        kt_drum = kt * gear
        if not (kt > 0 and abs(kt_drum - hw.torque_constant_nm_per_a)
                <= MATCH_TOLERANCE * hw.torque_constant_nm_per_a):
            raise ConfigureError(
                f"odrive node {nid}: motor.torque_constant reads {kt:g} N·m/A (x gear {gear:g} = "
                f"{kt_drum:g} N·m/A at the drum); robot.drives[{i}].torque_constant_nm_per_a is "
                f"{hw.torque_constant_nm_per_a:g} N·m/A; allowed: within "
                f"{100 * MATCH_TOLERANCE:g} %")
        cur = float(self.read_endpoint(i, "axis0.config.motor.current_soft_max"))
        cur_n = cur * kt_drum / r if math.isfinite(cur) else math.inf
        if not (cur_n <= oc.RATED_TENSION_N * (1 + 1e-6)):  # float32 read-back
            raise ConfigureError(
                f"odrive node {nid}: motor.current_soft_max reads {cur:g} A = {cur_n:.1f} N at the "
                f"drum, above the {oc.RATED_TENSION_N:g} N rating; allowed: <= "
                f"{oc.RATED_TENSION_N * r / kt_drum:.4g} A")
        if abs(cur - hw.current_limit_a) > MATCH_TOLERANCE * hw.current_limit_a:
            raise ConfigureError(
                f"odrive node {nid}: motor.current_soft_max reads {cur:g} A; "
                f"robot.drives[{i}].current_limit_a is {hw.current_limit_a:g} A; allowed: within "
                f"{100 * MATCH_TOLERANCE:g} %")
        tq = float(self.read_endpoint(i, "axis0.config.torque_soft_max"))
        tq_n = tq * gear / r if math.isfinite(tq) else math.inf
        lo_nm = cfg.tension_max_n * r / gear
        hi_nm = oc.RATED_TENSION_N * r / gear
        if not (tq_n <= oc.RATED_TENSION_N * (1 + 1e-6)):
            raise ConfigureError(
                f"odrive node {nid}: torque_soft_max reads {tq:g} N·m = {tq_n:.1f} N at the drum, "
                f"above the {oc.RATED_TENSION_N:g} N rating; allowed: [{lo_nm:.4g}, {hi_nm:.4g}] "
                f"N·m (robot.tension_max_n {cfg.tension_max_n:g} N to 80 N)")
        if tq_n < cfg.tension_max_n * (1 - 1e-6):
            raise ConfigureError(
                f"odrive node {nid}: torque_soft_max reads {tq:g} N·m = {tq_n:.1f} N at the drum, "
                f"below robot.tension_max_n {cfg.tension_max_n:g} N (the drive would clip what "
                f"the controller commands); allowed: [{lo_nm:.4g}, {hi_nm:.4g}] N·m")
        return (f"torque constant {kt:g} N·m/A, current limit {cur:g} A ({cur_n:.1f} N), torque "
                f"limit {tq:g} N·m ({tq_n:.1f} N) at gear {gear:g}")

    def _configure(self) -> None:
        """Every axis identified and checked before any is written; then the writes."""
        for i in range(self.n):
            self._identify(i)
        for i in range(self.n):
            self.walk_log.append(f"node {self.nodes[i].node_id}: {self.check_limits(i)}")
        period_ms = int(round(1000.0 / self.cfg.rate_hz))
        oc_ = self.ocfg
        for i in range(self.n):
            self.write_endpoint(i, "axis0.config.watchdog_timeout", self.cfg.watchdog_timeout_s)
            self.write_endpoint(i, "axis0.config.enable_watchdog", 1)
            for what, ms in (("encoder", period_ms),
                             ("heartbeat", int(round(oc_.heartbeat_period_s * 1000))),
                             ("error", int(round(oc_.error_period_s * 1000))),
                             ("bus_voltage", int(round(oc_.bus_vi_period_s * 1000)))):
                self.write_endpoint(i, f"axis0.config.can.{what}_msg_rate_ms", ms)
            nid = self.nodes[i].node_id
            self._send(nid, oc.CMD_SET_CONTROLLER_MODE, oc.controller_mode_payload(
                oc.ControlMode.TORQUE_CONTROL, oc.InputMode.PASSTHROUGH))
            cm = self.read_endpoint(i, "axis0.controller.config.control_mode")
            im = self.read_endpoint(i, "axis0.controller.config.input_mode")
            if (cm, im) != (oc.ControlMode.TORQUE_CONTROL, oc.InputMode.PASSTHROUGH):
                raise ConfigureError(
                    f"odrive node {nid}: after Set_Controller_Mode (TORQUE_CONTROL, PASSTHROUGH) "
                    f"control mode {cm}, input mode {im}; the drive does not accept torque control")

    def probe(self) -> list[tuple[bool, int, str]]:
        """``paradapt doctor``: each axis answers Get_Version, has no active error, and its
        torque constant and limits agree with the configuration. Returns (ok, node id, what
        was found or what is wrong) per axis (node id -1: the bus itself). Nothing is
        written or armed. Opens and closes the bus itself."""
        out: list[tuple[bool, int, str]] = []
        try:
            self.bus = self._open_bus()
        except (can.CanError, OSError, ValueError) as exc:
            return [(False, -1, f"cannot open CAN interface {self.cfg.can_interface!r} "
                     f"channel {self.cfg.can_channel!r}: {exc}")]
        try:
            for i, s in enumerate(self.nodes):
                try:
                    self._identify(i)
                    text = self.check_limits(i)
                except ConfigureError as exc:
                    out.append((False, s.node_id, str(exc)))
                    continue
                v = s.version
                assert v is not None
                out.append((True, s.node_id, f"firmware {v.fw_text}, hardware "
                            f"{'.'.join(map(str, v.hw))}; {oc.axis_state_name(s.axis_state)}; {text}"))
        finally:
            self._close()
        return out

    # -------------------------------------------------------------- activate
    def enable(self, hold_n: Sequence[float]) -> None:
        """Every axis to CLOSED_LOOP_CONTROL at ``hold_n``, then a first estimate each.

        Raises:
            ConfigureError: an axis that did not report closed loop within
                ``step_timeout_s`` (state and errors named); no estimate.
        """
        if self.bus is None:
            raise ConfigureError("odrive: enable before configure")
        self.faulted = ""
        armed: list[int] = []
        try:
            # the holding torques first (an IDLE axis applies none), then every axis armed
            # in one batch, so that all drums take up their pretension together
            for i, s in enumerate(self.nodes):
                self._send(s.node_id, oc.CMD_SET_INPUT_TORQUE, oc.torque_payload(
                    self.encoders[i].torque_nm(hold_n[i])))
            for i, s in enumerate(self.nodes):
                self._send(s.node_id, oc.CMD_SET_AXIS_STATE,
                           oc.axis_state_payload(oc.AxisState.CLOSED_LOOP_CONTROL))
                armed.append(i)
            deadline = time.monotonic() + self.ocfg.step_timeout_s
            while True:
                for i in range(self.n):
                    self._heartbeat(i)
                bad = [s for s in self.nodes
                       if s.axis_state != oc.AxisState.CLOSED_LOOP_CONTROL or s.axis_error]
                if not bad:
                    break
                if self.kick is not None or time.monotonic() >= deadline:
                    raise ConfigureError("; ".join(
                        f"odrive node {s.node_id} did not reach CLOSED_LOOP_CONTROL within "
                        f"{self.ocfg.step_timeout_s:g} s: state {oc.axis_state_name(s.axis_state)}, "
                        f"axis error {oc.error_text(s.axis_error)}" for s in bad))
                time.sleep(0.005)
            self.walk_log.extend(f"node {s.node_id}: CLOSED_LOOP_CONTROL" for s in self.nodes)
        except ConfigureError:
            for i in armed:  # no axis stays armed after a refusal
                try:
                    self._send(self.nodes[i].node_id, oc.CMD_SET_AXIS_STATE,
                               oc.axis_state_payload(oc.AxisState.IDLE))
                except (can.CanError, OSError):
                    pass
            if self.kick is not None:
                self.kick()
            raise
        self.pump()
        self.t_now = 0.0
        for s in self.nodes:
            s.fresh = s.seen = False
            s.hb_t = s.est_t = 0.0
        for i in range(self.n):
            node = self.nodes[i]
            self._request(i, oc.CMD_GET_ENCODER_ESTIMATES, lambda node=node: node.seen,  # type: ignore[misc]
                          "encoder estimate")
        self.cyclic = True

    def stop_drives(self, emergency: bool = False) -> None:
        """Every axis IDLE (best effort); an emergency stop sends the ODrive's Estop. The
        normal path then asks each axis for its heartbeat and waits (at most 0.1 s) for
        them to confirm they left closed loop."""
        if self.bus is None:
            return
        try:
            for i, s in enumerate(self.nodes):
                if emergency:
                    self._send(s.node_id, oc.CMD_ESTOP)
                else:
                    self._send(s.node_id, oc.CMD_SET_INPUT_TORQUE, oc.torque_payload(
                        self.encoders[i].torque_nm(self.cfg.tension_min_n)))
                    self._send(s.node_id, oc.CMD_SET_AXIS_STATE,
                               oc.axis_state_payload(oc.AxisState.IDLE))
            if self.kick is not None:
                self.kick()
                self.pump()
            elif self.after_tick is not None:
                self.after_tick(self.t_now)
            if emergency:
                return
            before = [s.heartbeats for s in self.nodes]
            for s in self.nodes:
                self._send(s.node_id, oc.CMD_HEARTBEAT, rtr=True)
            self._wait(lambda: all(s.heartbeats > b for s, b in zip(self.nodes, before, strict=True)),
                       0.1)
        except (can.CanError, OSError):
            pass

    # ------------------------------------------------------------ cyclic checks
    def with_disarm_reason(self, reason: str, wait_s: float = 0.002) -> str:
        """``reason`` plus every axis' disarm reason (Get_Error, requested once now, waited
        for at most ``wait_s``): the fault path only, never the cyclic one."""
        if self.bus is None or self.health_reason():
            return reason
        try:
            for s in self.nodes:
                s.active_errors = -1
                self._send(s.node_id, oc.CMD_GET_ERROR, rtr=True)
        except (can.CanError, OSError):
            return reason
        self._wait(lambda: all(s.active_errors >= 0 for s in self.nodes), wait_s)
        found = [f"node {s.node_id}: {oc.error_text(s.disarm_reason)}"
                 for s in self.nodes if s.active_errors >= 0 and s.disarm_reason]
        for s in self.nodes:
            if s.active_errors < 0:
                s.active_errors = 0
        if found and "disarm reason" not in reason:
            return f"{reason}; disarm reason {'; '.join(found)}"
        return reason

    def fault_reason(self, t: float) -> str:
        """'' or why the axes may not be commanded (errors, state, heartbeat)."""
        hb = self.ocfg.heartbeat_period_s
        for i, s in enumerate(self.nodes):
            who = f"drive {i + 1} (odrive node {s.node_id})"
            err = s.axis_error or s.active_errors
            if err:
                reason = s.disarm_reason or err
                return (f"{who}: axis error {oc.error_text(err)}; disarm reason "
                        f"{oc.error_text(reason)}; state {oc.axis_state_name(s.axis_state)}")
            if s.axis_state is not None and s.axis_state != oc.AxisState.CLOSED_LOOP_CONTROL:
                return (f"{who} left closed-loop control: state {oc.axis_state_name(s.axis_state)}, "
                        f"disarm reason {oc.error_text(s.disarm_reason)}")
            if t - s.hb_t > 1.5 * hb + 1e-9:
                return (f"{who} lost: no heartbeat for {1e3 * (t - s.hb_t):.0f} ms (limit 1.5 x "
                        f"{1e3 * hb:.0f} ms)")
        return ""


class OdriveDrives(BusDrives):
    """Tension setpoints (N) → Set_Input_Torque each period; faults as values (module doc)."""

    bus: OdriveBus

    def _on_deactivate(self) -> None:
        self.bus.stop_drives()

    def _pump(self, t: float) -> None:
        self.bus.pump()

    def _write(self, t: float, effort: Sequence[float]) -> Status:  # type: ignore[override]
        bus = self.bus
        bus.t_now = t
        gate = self._gate(t)
        if gate is not None:
            return gate
        reason = bus.fault_reason(t)
        if reason and not bus.faulted:
            # first fault: nothing is sent this tick; the loop's safe stop follows
            reason = bus.with_disarm_reason(reason)
            bus.faulted = reason
            self.fault = reason
            return Status.FAULT
        sent = bus.send_tick(t, effort)
        if bus.after_tick is not None:
            bus.after_tick(t)
        if bus.faulted:  # the safe stop's ramp: sent to the axes still armed
            self.fault = bus.faulted
            return Status.FAULT
        if sent != bus.n:
            self.fault = bus.health_reason() or f"sent {sent} of {bus.n} Set_Input_Torque frames"
            return Status.ERROR
        return Status.OK

    def status(self) -> DriveStatus:
        """Armed (closed loop), the axis error bits, and the motor current of the last
        torque sent over the read-back torque constant, A."""
        bus = self.bus
        amps = [abs(tq) / s.torque_constant_nm_per_a if s.torque_constant_nm_per_a > 0 else 0.0
                for tq, s in zip(bus.last_torque_nm, bus.nodes, strict=True)]
        return DriveStatus([s.axis_state == oc.AxisState.CLOSED_LOOP_CONTROL for s in bus.nodes],
                           self.fault_bits(), amps)

    def fault_bits(self) -> list[int]:
        """Per axis: the heartbeat's axis error, else Get_Error's active errors (0 = none)."""
        return [s.axis_error or s.active_errors for s in self.bus.nodes]

    def emergency_stop(self) -> None:
        """The ODrive's Estop to every axis at once (no ramp)."""
        self.bus.stop_drives(emergency=True)


class OdriveEncoders(BusEncoders):
    """Encoder estimates (turns) → actuator lengths (m), homed at activation.

    ``q = home_length + (pos − pos_home) · 2πr / gear``; a cycle without a new estimate
    from every axis is STALE (the supervisor counts them).
    """

    bus: OdriveBus

    def _read(self, t: float) -> tuple[Status, EncoderSample | None]:
        bus = self.bus
        bus.t_now = t
        bus.pump()
        reason = bus.health_reason()
        if reason:
            self.fault = reason
            return Status.ERROR, self._last
        nodes = bus.nodes
        for s in nodes:
            if not s.fresh:
                return Status.STALE, self._last
        pos = [s.pos_turns for s in nodes]
        for s in nodes:
            s.fresh = False
        home_pos: list[float] | None = self._count_home  # type: ignore[assignment]
        if home_pos is None:
            home_pos = pos
            self._count_home = pos  # type: ignore[assignment]
        q = tuple(self.home[i] + (pos[i] - home_pos[i]) * bus.m_per_turn[i] for i in range(bus.n))
        last = self._last
        if last is not None:
            now = bus.time_source() if bus.time_source is not None else None
            elapsed = (t if now is None else max(now, t)) - last.t_sample
            lim = bus.max_speed_m_per_s * max(elapsed, 1e-3) + 0.02
            for i in range(bus.n):
                step = q[i] - last.q[i]
                if not -lim <= step <= lim:
                    self.fault = (f"encoder {i + 1} jumped {step * 1e3:.1f} mm in "
                                  f"{elapsed * 1e3:.0f} ms (limit {bus.max_speed_m_per_s:g} m/s)")
                    return Status.FAULT, last
        self._last = EncoderSample(q, t, pos)  # type: ignore[arg-type]
        return Status.OK, self._last
