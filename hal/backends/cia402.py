"""The ``cia402`` HAL backend: commercial CANopen drives (CiA 402) in cyclic synchronous torque.

The HAL is handed a python-can bus (``open_bus``) and the hardware configuration;
whoever composes the rig (``paradapt.rig_cia402`` for ``paradapt run --backend
cia402``) decides what is on the other side of that bus — real drives on socketcan, or
simulated CiA 402 drives attached to a virtual channel. Nothing here knows which.

canopen does everything it has: the object dictionaries from the EDS/DCF
files, SDO (every configuration read and write), the PDO mapping (``PdoMap.save`` writes
the communication and mapping objects by SDO), NMT. What the backend writes by hand,
and why:

* **the power state machine walk** at activation: canopen's ``BaseNode402`` helpers
  block for up to seconds in the cyclic path and poll through its PDO objects; here the
  walk is SDO writes of 0x6040 and SDO reads of 0x6041 with a timeout per step (the
  state named in any refusal), at activation only;
* **the cyclic path**: each period the host sends the three RPDOs (controlword 0x6040 +
  target torque 0x6071) and then the SYNC, from the loop itself (the SYNC period *is*
  the loop's); the drives apply the targets at the SYNC and answer with their
  SYNC-triggered TPDOs (statusword 0x6041 + position 0x6064 [+ torque 0x6077]), which
  the next cycle reads as the encoder sample. Frames are built with ``struct``
  (:class:`hal.cia402_codec.PdoCodec`) into pre-allocated messages and the bus is read
  without blocking; canopen's per-variable PDO machinery costs tens of µs a tick
  (``paradapt bench --only cia402``) and its notifier thread would put the feedback on
  another thread's schedule. During configure and activate a canopen notifier (or, in
  lockstep, the composer's ``kick``) serves the SDO client; it is stopped before the
  first cycle;
* **safety**: a TPDO with the statusword's fault bit, a drive leaving operation enabled,
  an EMCY (its code and CiA 301/402 meaning in the fault), heartbeat loss (no heartbeat
  within 1.5 × 0x1017 and no TPDO either), bus-off and error-passive (from error
  frames, as the ``can`` backend) are faults of ``write``; the supervisor's own checks
  (stale TPDOs, encoder jumps, NaN, workspace, tracking) apply unchanged. The safe stop's
  ramp is sent to the drives; deactivation then commands quick stop and disable voltage
  through the controlword; an emergency stop is a quick stop at once.

Torque: per-mille of the rated torque ↔ N at the drum (:class:`hal.cia402_codec.
TorqueEncoder`, rounded inwards, clamped, NaN → the minimum tension), and 0x6072 (max
torque) set so that no drive can pull more than 80 N at its drum whatever the host sends.
"""

from __future__ import annotations

import math
import struct
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import can
import canopen
from canopen.sdo import SdoAbortedError, SdoCommunicationError

from firmware_bridge.codec import RATED_TENSION_N, Unwrapper
from firmware_bridge.links import (
    CAN_ERR_BUSOFF,
    CAN_ERR_CRTL,
    CAN_ERR_CRTL_ACTIVE,
    CAN_ERR_CRTL_RX_PASSIVE,
    CAN_ERR_CRTL_TX_PASSIVE,
    CAN_ERR_RESTARTED,
    LinkStats,
)
from hal.backends.common import BusDrives, BusEncoders, Injector
from hal.base import DriveStatus, EncoderSample, Status
from hal.cia402_codec import (
    ENABLE_WALK,
    MODE_CST,
    RPDO_MAP,
    SW_FAULT,
    TORQUE_ACTUAL,
    TPDO_MAP_BASE,
    Controlword,
    PdoCodec,
    PowerState,
    TorqueEncoder,
    TorqueScaling,
    emcy_text,
    is_cia402_device_type,
    map_entry,
    pdo_set_load,
    power_state,
    state_name,
)
from hal.cia402_config import GENERIC_EDS, Cia402Config, Cia402DriveConfig
from hal.config import HardwareConfig, HardwareConfigError
from hal.errors import ConfigureError

#: worst-case bus-load budget (as firmware_bridge.busload)
MAX_LOAD = 0.7
#: plausible scales (docs/hardware/drive-checks.md): a value outside is a unit or entry
#: mistake, refused before anything is enabled
RATED_TORQUE_RANGE_NM = (1e-3, 1000.0)
GEAR_RANGE = (0.1, 1000.0)  # motor turns per drum turn
INCREMENTS_RANGE = (16.0, float(1 << 30))  # per motor turn
#: 0x607E bits 7 (position) and 6 (velocity): a reversed winch
POLARITY_REVERSED = 0xC0


def sdo_error_text(exc: Exception) -> str:
    """'SDO abort 0x06040041 (Object cannot be mapped to the PDO)' or the timeout."""
    if isinstance(exc, SdoAbortedError):
        desc = SdoAbortedError.CODES.get(exc.code, "see CiA 301 §7.2.4.3.17")
        return f"SDO abort 0x{exc.code:08X} ({desc})"
    return f"no SDO answer ({exc})"


def torque_actual_fits(cfg: HardwareConfig, ccfg: Cia402Config) -> bool:
    """Whether the TPDO carries 0x6077 (torque actual): by config, or when it fits the budget."""
    if ccfg.torque_actual != "auto":
        return ccfg.torque_actual == "true"
    load = pdo_set_load(cfg.rate_hz, cfg.n_drives, cfg.can_bitrate, tpdo_bytes=8,
                        heartbeat_period_s=ccfg.heartbeat_period_s)
    return load.worst_case <= MAX_LOAD


def check_fits(cfg: HardwareConfig, ccfg: Cia402Config) -> None:
    """Refuse a rate/bitrate the PDO set cannot carry within 70 % worst case.

    Raises:
        HardwareConfigError: naming the load and the allowed range.
    """
    tpdo = 8 if torque_actual_fits(cfg, ccfg) else 6
    load = pdo_set_load(cfg.rate_hz, cfg.n_drives, cfg.can_bitrate, tpdo_bytes=tpdo,
                        heartbeat_period_s=ccfg.heartbeat_period_s)
    if load.worst_case > MAX_LOAD:
        from hal.cia402_codec import max_rate_hz

        top = max_rate_hz(cfg.n_drives, cfg.can_bitrate, MAX_LOAD, tpdo_bytes=tpdo,
                          heartbeat_period_s=ccfg.heartbeat_period_s)
        raise HardwareConfigError(
            f"hardware.can.bitrate={cfg.can_bitrate}: SYNC + {cfg.n_drives} RPDO + {cfg.n_drives} "
            f"TPDO ({tpdo} bytes) at {cfg.rate_hz:g} Hz load the bus {100 * load.worst_case:.1f} % "
            f"worst case; allowed: <= {100 * MAX_LOAD:.0f} % (<= {top:g} Hz at this bitrate)")


@dataclass
class NodeState:
    """What the host knows of one CiA 402 drive (written by the bus pump)."""

    node_id: int
    unwrap: Unwrapper = field(default_factory=Unwrapper)
    count: int = 0  # unwrapped position, increments
    statusword: int | None = None
    torque_actual: int | None = None
    fresh: bool = False
    seen: bool = False
    tpdo_t: float = 0.0  # loop time of the last TPDO
    hb_t: float = 0.0  # loop time of the last heartbeat
    heartbeats: int = 0
    bootups: int = 0
    emcy_code: int = 0
    emcy_count: int = 0
    identity: dict[str, int] = field(default_factory=dict)


class _KickBus:
    """The bus canopen sends on, in lockstep: after each send the simulated drives
    answer at once (``kick``) and their answers are dispatched, so a blocking SDO
    request finds its response waiting (deterministic, no thread)."""

    def __init__(self, owner: Cia402Bus) -> None:
        self.owner = owner

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        owner = self.owner
        assert owner.bus is not None
        owner.bus.send(msg)
        owner.stats.frames_sent += 1
        if owner.kick is not None:
            owner.kick()
        owner.pump()

    def shutdown(self) -> None:
        pass


class Cia402Bus:
    """The CAN bus of one rig and its CiA 402 drives, shared by drives and encoders.

    Args:
        open_bus: opens the python-can bus (called by the first ``acquire``).
        cfg: hardware configuration (rate, tension limits, watchdog, drum radii).
        ccfg: the CiA 402 section (node ids, EDS, SYNC id, heartbeat, timeouts).
        kick: lockstep only: lets the simulated drives answer what was sent, at once.
        after_tick: called with the loop time after every tick's batch (real-time
            simulation: the drives answer the SYNC in the loop's thread).
        on_close: called after the bus is shut down (stops a simulation).
        max_speed_m_per_s: fastest plausible cable speed (encoder jump check).
    """

    def __init__(self, open_bus: Callable[[], can.BusABC], cfg: HardwareConfig,
                 ccfg: Cia402Config, *, kick: Callable[[], None] | None = None,
                 after_tick: Callable[[float], None] | None = None,
                 on_close: Callable[[], None] | None = None,
                 max_speed_m_per_s: float = 5.0) -> None:
        if len(ccfg.drives) != cfg.n_drives:
            raise HardwareConfigError(f"hardware.cia402.drives has {len(ccfg.drives)} entries; "
                                      f"robot.drives has {cfg.n_drives}")
        self._open_bus = open_bus
        self.cfg = cfg
        self.ccfg = ccfg
        self.kick = kick
        self.after_tick = after_tick
        self._on_close = on_close
        self.max_speed_m_per_s = max_speed_m_per_s
        self.n = cfg.n_drives
        self.bus: can.BusABC | None = None
        self.network: canopen.Network | None = None
        self.remote: list[canopen.RemoteNode] = []
        self._notifier: can.Notifier | None = None
        self._users = 0
        self.stats = LinkStats()
        self.bus_state = "active"
        self.lost_reason = ""
        self.nodes = [NodeState(d.node_id) for d in ccfg.drives]
        self._tpdo_index = {0x180 + d.node_id: i for i, d in enumerate(ccfg.drives)}
        self._emcy_index = {0x80 + d.node_id: i for i, d in enumerate(ccfg.drives)}
        self._hb_index = {0x700 + d.node_id: i for i, d in enumerate(ccfg.drives)}
        self.encoders: list[TorqueEncoder] = []
        self.scalings: list[TorqueScaling] = []
        self.mpc: list[float] = []  # metres of cable per increment (signed: direction)
        #: per drive: the host's sign on the target torque, and on the position (1 where
        #: the drive's polarity 0x607E reverses it itself)
        self.torque_sign = [1] * self.n
        self.position_sign = [1] * self.n
        self.torque_actual = torque_actual_fits(cfg, ccfg)
        self._rpdo_msgs: list[can.Message] = []
        self._sync_msg = can.Message(arbitration_id=ccfg.sync_cob_id, data=b"",
                                     is_extended_id=False)
        self._pack = PdoCodec.RPDO.pack
        self.t_now = 0.0
        self.t_sync = 0.0
        #: the loop clock's now (s) once it runs, else None; set by whoever makes the
        #: real-time clock (``hal.backends.clock_for``), used by a real-time simulation
        self.time_source: Callable[[], float | None] | None = None
        self.cyclic = False
        self.injector: Injector | None = None
        self.estop_requested = ""
        self.faulted = ""
        #: last SDO-read statuswords at activation, for the log of the walk
        self.walk_log: list[str] = []

    # for experiment.run_built (``bus.link.stats``)
    @property
    def link(self) -> Cia402Bus | None:
        return self if self.bus is not None else None

    # ------------------------------------------------------------- lifecycle
    def acquire(self) -> None:
        """Open the bus for one more user; the first also configures every drive.

        Raises:
            ConfigureError: the bus cannot be opened or a drive is refused (named).
        """
        if self.bus is None:
            try:
                self.bus = self._open_bus()
            except (can.CanError, OSError, ValueError) as exc:
                raise ConfigureError(f"cia402: cannot open CAN interface "
                                     f"{self.cfg.can_interface!r} channel {self.cfg.can_channel!r}: "
                                     f"{exc}") from exc
            try:
                self._configure()
            except BaseException:
                self._close()
                raise
        self._users += 1

    def release(self) -> None:
        """One user less; the last puts the drives in pre-operational and closes the bus."""
        self._users = max(0, self._users - 1)
        if self._users == 0 and self.bus is not None:
            self._close()

    def _close(self) -> None:
        try:
            if self.bus is not None and self.network is not None:
                try:
                    for nd in self.nodes:  # NMT enter pre-operational: no PDOs any more
                        self._send_raw(0, bytes([0x80, nd.node_id]))
                    if self.kick is not None:
                        self.kick()
                except (can.CanError, OSError):
                    pass
            self._stop_notifier()
            if self.bus is not None:
                self.bus.shutdown()
        finally:
            self.bus = None
            self.cyclic = False
            if self._on_close is not None:
                self._on_close()

    def _start_notifier(self) -> None:
        if self.kick is None and self._notifier is None and self.bus is not None:
            self._notifier = can.Notifier(self.bus, [self._on_message], timeout=0.02)

    def _stop_notifier(self) -> None:
        if self._notifier is not None:
            self._notifier.stop(timeout=1.0)
            self._notifier = None

    def _on_message(self, msg: can.Message) -> None:
        self._dispatch(msg)

    # ---------------------------------------------------------------- traffic
    def _send_raw(self, cob: int, data: bytes) -> None:
        assert self.bus is not None
        self.bus.send(can.Message(arbitration_id=cob, data=data, is_extended_id=False))
        self.stats.frames_sent += 1

    def _dispatch(self, msg: can.Message) -> None:
        if msg.is_error_frame:
            self._on_error_frame(msg)
            return
        if msg.is_extended_id or msg.is_remote_frame:
            self.stats.decode_errors += 1
            return
        self.stats.frames_received += 1
        ident = msg.arbitration_id
        i = self._tpdo_index.get(ident)
        if i is not None:
            s = self.nodes[i]
            try:
                sw, pos, tq = PdoCodec.tpdo(bytes(msg.data))
            except struct.error:
                self.stats.decode_errors += 1
                return
            s.statusword = sw
            s.count = s.unwrap.update(pos)
            s.torque_actual = tq
            s.fresh = s.seen = True
            s.tpdo_t = self.t_now
            return
        i = self._emcy_index.get(ident)
        if i is not None and len(msg.data) >= 3:
            code, _reg = struct.unpack_from("<HB", msg.data)
            s = self.nodes[i]
            s.emcy_count += 1
            s.emcy_code = code  # 0: "error reset" (a drive clearing its fault)
            return
        i = self._hb_index.get(ident)
        if i is not None and len(msg.data) >= 1:
            s = self.nodes[i]
            if msg.data[0] == 0:
                s.bootups += 1
            else:
                s.heartbeats += 1
            s.hb_t = self.t_now
        if self.network is not None:
            self.network.notify(ident, msg.data, msg.timestamp)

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
        """Drain the bus without blocking (cyclic phase; never raises)."""
        bus = self.bus
        if bus is None or self._notifier is not None:
            return
        dispatch = self._dispatch
        try:
            while True:
                msg = bus.recv(0.0)
                if msg is None:
                    return
                dispatch(msg)
        except (can.CanError, OSError) as exc:
            self.lost_reason = f"CAN receive failed: {exc}"  # as CanLink marks a link lost
            return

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

    def send_tick(self, t: float, setpoints_n: Sequence[float],
                  controlword: int = Controlword.ENABLE_OPERATION) -> int:
        """The tick's RPDOs (encoded, limited) then the SYNC; returns RPDOs sent."""
        bus = self.bus
        assert bus is not None
        pack = self._pack
        encs = self.encoders
        sent = 0
        last = self.last_permille
        sign = self.torque_sign
        for i, msg in enumerate(self._rpdo_msgs):
            p = last[i] = encs[i].permille(setpoints_n[i])
            msg.data = bytearray(pack(controlword, p * sign[i]))
            try:
                bus.send(msg)
                sent += 1
            except (can.CanError, OSError) as exc:
                self.stats.send_errors += 1
                if getattr(exc, "errno", None) == 105:
                    self.stats.enobufs += 1
                # never send the SYNC after a lost RPDO: its drive would apply stale torque
                self.stats.dropped_tx += len(self._rpdo_msgs) - i
                self.stats.frames_sent += sent
                return sent
        try:
            bus.send(self._sync_msg)
        except (can.CanError, OSError):
            self.stats.send_errors += 1
            self.stats.frames_sent += sent
            return sent
        self.stats.frames_sent += sent + 1
        # stamped with the time the SYNC actually left (real time): after a stall of the
        # host inside the cycle it is later than the tick's t, and the drives latch on it
        now = self.time_source() if self.time_source is not None else None
        self.t_sync = t if now is None else max(t, now)
        return sent

    def _settle(self, t: float, wait_s: float, done: Callable[[], bool]) -> None:
        """After a batch: lockstep kicks the drives; real time waits (bounded) for ``done``."""
        if self.kick is not None:
            self.kick()
            self.pump()
            return
        if self.after_tick is not None:
            self.after_tick(t)
        deadline = time.monotonic() + wait_s
        while True:
            self.pump()
            if done() or time.monotonic() >= deadline:
                return
            time.sleep(0.0005)

    # ------------------------------------------------------------- configure
    def _sdo(self, node: int, what: str, fn: Callable[..., Any]) -> Any:
        try:
            return fn()
        except (SdoAbortedError, SdoCommunicationError) as exc:
            raise ConfigureError(f"cia402 node {node}: {what}: {sdo_error_text(exc)}") from None

    def _configure(self) -> None:
        """Boot-up, identity, device type, mode 10, scaling, torque limit, PDOs, SYNC,
        heartbeat, NMT start — every drive refused by name before any is enabled."""
        cfg, ccfg = self.cfg, self.ccfg
        silent = self._open_network()
        for i, d in enumerate(ccfg.drives):
            self._configure_node(i, d, booted=d.node_id not in silent)
        self.encoders = [TorqueEncoder(s, cfg.tension_min_n, cfg.tension_max_n,
                                       rated_tension_n=max(RATED_TENSION_N, cfg.tension_max_n))
                         for s in self.scalings]
        self._rpdo_msgs = [can.Message(arbitration_id=0x200 + d.node_id, data=bytes(4),
                                       is_extended_id=False) for d in ccfg.drives]
        self.last_permille = [0] * self.n
        for nd in self.nodes:
            self._send_nmt(0x01, nd.node_id)  # NMT start: PDOs from now on

    def _open_network(self) -> list[int]:
        """canopen's network and remote nodes on the bus, then NMT reset communication
        (every drive answers with its boot-up message); returns the silent node ids."""
        ccfg = self.ccfg
        assert self.bus is not None
        net = canopen.Network(_KickBus(self) if self.kick is not None else self.bus)  # type: ignore[arg-type]
        self.network = net
        self._start_notifier()
        self.remote = []
        for d in ccfg.drives:
            node = canopen.RemoteNode(d.node_id, d.eds_path)
            node.sdo.RESPONSE_TIMEOUT = ccfg.sdo_timeout_s
            net.add_node(node)
            self.remote.append(node)
        for nd in self.nodes:
            nd.bootups = 0
            self._send_nmt(0x82, nd.node_id)
        self._wait(lambda: all(nd.bootups for nd in self.nodes), ccfg.step_timeout_s)
        return [nd.node_id for nd in self.nodes if not nd.bootups]

    def probe(self) -> list[tuple[bool, int, str]]:
        """``paradapt doctor``: each node answers 0x1018, its EDS matches the identity, the
        mode and the PDO mapping can be set (and read back). Returns (ok, node id, what
        was found or what is wrong) per drive, or one entry with node id 0 when the bus
        itself cannot be opened; nothing is enabled, and the drives are left in
        pre-operational. Opens and closes the bus itself.
        """
        out: list[tuple[bool, int, str]] = []
        try:
            self.bus = self._open_bus()
        except (can.CanError, OSError, ValueError) as exc:
            return [(False, 0, f"cannot open CAN interface {self.cfg.can_interface!r} "
                     f"channel {self.cfg.can_channel!r}: {exc}")]  # node 0: the bus itself
        try:
            silent = self._open_network()
            for i, d in enumerate(self.ccfg.drives):
                try:
                    self._configure_node(i, d, booted=d.node_id not in silent)
                except ConfigureError as exc:
                    out.append((False, d.node_id, str(exc)))
                    self.scalings.append(TorqueScaling(1.0, 1.0, 1.0))  # keep the index
                    self.mpc.append(0.0)
                    continue
                ident = self.nodes[i].identity
                eds = "the shipped generic EDS (identity not compared)" if (
                    not d.eds or d.eds.endswith(GENERIC_EDS)) else f"EDS {d.eds} matches"
                out.append((True, d.node_id,
                            f"vendor 0x{ident['vendor_id']:08X} product 0x{ident['product_code']:08X} "
                            f"revision 0x{ident['revision']:08X} serial {ident['serial']}; {eds}; "
                            f"mode 10 accepted; PDO mapping set and read back; max torque "
                            f"{self._limit_n(i):.1f} N at the drum"))
        finally:
            self._close()
        return out

    def _limit_n(self, i: int) -> float:
        sc = self.scalings[i]
        return sc.tension_n(sc.permille_floor(self.cfg.tension_max_n))

    def _send_nmt(self, cmd: int, node: int) -> None:
        assert self.network is not None
        self.network.send_message(0, bytes([cmd, node]))

    def _wait(self, done: Callable[[], bool], timeout_s: float) -> bool:
        if self.kick is not None:
            self.kick()
            self.pump()
            return done()
        deadline = time.monotonic() + timeout_s
        while not done():
            if time.monotonic() >= deadline:
                return False
            time.sleep(0.001)
        return True

    def _configure_node(self, i: int, d: Cia402DriveConfig, booted: bool) -> None:
        cfg, ccfg = self.cfg, self.ccfg
        node = self.remote[i]
        nid = d.node_id
        sdo = node.sdo
        try:
            device_type = sdo.upload(0x1000, 0)
        except SdoCommunicationError:
            raise ConfigureError(
                f"cia402 node {nid} does not answer: no SDO answer to a read of 0x1000 within "
                f"{ccfg.sdo_timeout_s:g} s" + ("" if booted else " and no boot-up after NMT reset "
                                                "communication") + " (powered? node id? bitrate "
                f"{cfg.can_bitrate}?)") from None
        except SdoAbortedError as exc:
            raise ConfigureError(f"cia402 node {nid}: reading device type 0x1000: "
                                 f"{sdo_error_text(exc)}") from None
        dt = int.from_bytes(device_type[:4], "little")
        if not is_cia402_device_type(dt):
            raise ConfigureError(
                f"cia402 node {nid}: device type 0x1000 = 0x{dt:08X} (profile {dt & 0xFFFF}) is not a "
                f"CiA 402 drive; allowed: profile 402 in the low 16 bits (e.g. 0x00020192, servo "
                f"drive)")
        ident = {}
        for sub, key in ((1, "vendor_id"), (2, "product_code"), (3, "revision"), (4, "serial")):
            ident[key] = self._sdo(nid, f"reading identity 0x1018:{sub}",
                                   lambda sub=sub: node.sdo[0x1018][sub].raw)
        self.nodes[i].identity = ident
        if d.eds and not d.eds.endswith(GENERIC_EDS):
            od: Any = node.object_dictionary
            for sub, key in ((1, "vendor_id"), (2, "product_code")):
                want = getattr(od[0x1018][sub], "default", None) if 0x1018 in od else None
                if want not in (None, 0) and want != ident[key]:
                    raise ConfigureError(
                        f"cia402 node {nid}: identity 0x1018:{sub} ({key}) is 0x{ident[key]:08X}, "
                        f"its EDS {d.eds} describes 0x{want:08X}: wrong EDS or wrong node id")
        # mode of operation 10 and its display: polled, since CiA 402 lets a drive show
        # the new mode some ms after the write
        self._sdo(nid, f"setting mode of operation 0x6060 = {MODE_CST} (cyclic synchronous "
                  "torque) refused",
                  lambda: sdo.download(0x6060, 0, struct.pack("<b", MODE_CST)))
        deadline = time.monotonic() + ccfg.mode_timeout_s
        while True:
            shown = self._sdo(nid, "reading 0x6061", lambda: node.sdo[0x6061].raw)
            if shown == MODE_CST or time.monotonic() >= deadline:
                break
            time.sleep(0.001)
        if shown != MODE_CST:
            raise ConfigureError(f"cia402 node {nid}: mode of operation display 0x6061 = {shown} "
                                 f"{ccfg.mode_timeout_s:g} s after writing 0x6060 = {MODE_CST} "
                                 "(hardware.cia402.mode_timeout_s); the drive does not accept "
                                 "cyclic synchronous torque")
        rated, gear, incr = self._read_scales(i, d, node)
        r = cfg.drives[i].drum_radius_m
        try:
            scaling = TorqueScaling(float(rated), float(gear), r)
        except ValueError as exc:
            raise ConfigureError(f"cia402 node {nid}: scaling: {exc} (0x6076/0x6091 or the config)") from None
        at_rated = scaling.tension_n(1000)
        if not RATED_TENSION_N / 1000.0 <= at_rated <= 1000.0 * RATED_TENSION_N:
            raise ConfigureError(
                f"cia402 node {nid} (drive {i + 1}): rated torque {rated:g} N·m x gear {gear:g} / "
                f"drum radius {r:g} m is {at_rated:.4g} N at the drum, an implausible scale; "
                f"allowed: [{RATED_TENSION_N / 1000.0:g}, {1000.0 * RATED_TENSION_N:g}] N "
                "(0x6076, 0x6091 or robot.drives[].drum_radius_m wrong?)")
        self._set_polarity(i, node, nid, cfg.drives[i].direction)
        # torque limit: no more than the motor rating at the drum, whatever the host sends
        limit = d.max_torque_permille
        if limit is None:
            limit = scaling.permille_floor(cfg.tension_max_n)
        elif scaling.tension_n(limit) > 2.0 * RATED_TENSION_N:
            raise ConfigureError(
                f"cia402 node {nid} (drive {i + 1}): hardware.cia402.drives[{i}]."
                f"max_torque_permille={limit} ‰ is {scaling.tension_n(limit):.1f} N at the drum "
                f"with the drive's scales, more than twice the {RATED_TENSION_N:g} N rating: an "
                f"implausible setting (a unit or scale mistake?); allowed: <= "
                f"{scaling.permille_floor(RATED_TENSION_N)} ‰")
        self._check_torque_limit(nid, limit, scaling, "would be set")
        self._sdo(nid, f"writing max torque 0x6072 = {limit} ‰",
                  lambda: sdo.download(0x6072, 0, struct.pack("<H", limit)))
        got = self._sdo(nid, "reading max torque 0x6072", lambda: node.sdo[0x6072].raw)
        self._check_torque_limit(nid, got, scaling, "reads back")
        # communication: cycle period, SYNC, heartbeat
        period_us = int(round(1e6 / cfg.rate_hz))
        self._write_u(nid, node, 0x1006, "<I", period_us, f"communication cycle period 0x1006 = "
                      f"{period_us} µs")
        self._write_u(nid, node, 0x1005, "<I", ccfg.sync_cob_id,
                      f"COB-ID SYNC 0x1005 = 0x{ccfg.sync_cob_id:X}")
        hb_ms = int(round(ccfg.heartbeat_period_s * 1000))
        self._write_u(nid, node, 0x1017, "<H", hb_ms, f"producer heartbeat time 0x1017 = {hb_ms} ms")
        self._map_pdos(i, node, nid)
        self.scalings.append(scaling)
        self.mpc.append(self.position_sign[i] * 2.0 * math.pi * r / (incr * gear))

    def _read_scales(self, i: int, d: Cia402DriveConfig,
                     node: canopen.RemoteNode) -> tuple[float, float, float]:
        """Rated torque (N·m), gear ratio and increments per motor turn as the drive holds
        them (0x6076, 0x6091, 0x608F), each checked against the hardware file and the
        vendor EDS within ``scale_tolerance`` and for plausibility; the file's value only
        for an object the drive does not have.

        Raises:
            ConfigureError: a disagreement (the drive, the object and both values named),
                an implausible or missing scale.
        """
        nid = d.node_id
        sdo = node.sdo
        if d.rated_torque_nm is None and d.torque_constant_nm_per_a is not None:
            amps = d.rated_current_a
            if amps is None:
                amps = self._sdo(nid, "reading rated current 0x6075", lambda: node.sdo[0x6075].raw) / 1000.0
            # the drive scales 0x6071 by its 0x6076: make it the torque the host assumes
            mnm = int(round(d.torque_constant_nm_per_a * amps * 1000))
            self._sdo(nid, f"writing rated torque 0x6076 = {mnm} mN·m (k_t x rated current)",
                      lambda: sdo.download(0x6076, 0, struct.pack("<I", mnm)))
            file_rated: float | None = mnm / 1000.0
            rated_key = "torque_constant_nm_per_a x rated current (written to 0x6076)"
        else:
            file_rated = d.rated_torque_nm
            rated_key = f"hardware.cia402.drives[{i}].rated_torque_nm"
        mnm_read = self._read_object(nid, node, 0x6076, 0, "rated torque")
        rated = self._agree(i, d, node, "rated torque 0x6076", None if mnm_read is None
                            else mnm_read / 1000.0, file_rated, rated_key, "N·m",
                            self._eds_value(d, node, 0x6076, 0, 1e-3))
        motor = self._read_object(nid, node, 0x6091, 1, "gear ratio")
        shaft = self._read_object(nid, node, 0x6091, 2, "gear ratio")
        read_gear = None if motor is None or shaft is None else (motor / shaft if shaft else 0.0)
        eds_m, eds_s = (self._eds_value(d, node, 0x6091, k, 1.0) for k in (1, 2))
        gear = self._agree(i, d, node, "gear ratio 0x6091", read_gear, d.gear_ratio,
                           f"hardware.cia402.drives[{i}].gear_ratio", "motor turns per drum turn",
                           None if eds_m is None or not eds_s else eds_m / eds_s)
        inc = self._read_object(nid, node, 0x608F, 1, "encoder resolution")
        revs = self._read_object(nid, node, 0x608F, 2, "encoder resolution")
        read_incr = None if inc is None or revs is None else (inc / revs if revs else 0.0)
        eds_i, eds_r = (self._eds_value(d, node, 0x608F, k, 1.0) for k in (1, 2))
        incr = self._agree(i, d, node, "position encoder resolution 0x608F", read_incr,
                           None if d.increments_per_rev is None else float(d.increments_per_rev),
                           f"hardware.cia402.drives[{i}].increments_per_rev",
                           "increments per motor turn",
                           None if eds_i is None or not eds_r else eds_i / eds_r)
        for what, v, (lo, hi), key in (
                ("rated torque 0x6076", rated, RATED_TORQUE_RANGE_NM, "N·m"),
                ("gear ratio 0x6091", gear, GEAR_RANGE, "motor turns per drum turn"),
                ("position encoder resolution 0x608F", incr, INCREMENTS_RANGE,
                 "increments per motor turn")):
            if not (math.isfinite(v) and lo <= v <= hi):
                raise ConfigureError(
                    f"cia402 node {nid} (drive {i + 1}): {what} = {v:g} {key} is implausible; "
                    f"allowed: [{lo:g}, {hi:g}] {key}")
        return rated, gear, incr

    def _read_object(self, nid: int, node: canopen.RemoteNode, index: int, sub: int,
                     what: str) -> float | None:
        """A scale object read by SDO; None when the drive (or its EDS) does not have it."""
        od: Any = node.object_dictionary
        if index not in od:
            return None
        try:
            obj = node.sdo[index] if sub == 0 else node.sdo[index][sub]
            return float(obj.raw)
        except KeyError:
            return None
        except SdoAbortedError as exc:
            if exc.code in (0x06020000, 0x06090011):  # no such object / sub-index
                return None
            raise ConfigureError(f"cia402 node {nid}: reading {what} 0x{index:04X}:{sub}: "
                                 f"{sdo_error_text(exc)}") from None
        except SdoCommunicationError as exc:
            raise ConfigureError(f"cia402 node {nid}: reading {what} 0x{index:04X}:{sub}: "
                                 f"{sdo_error_text(exc)}") from None

    @staticmethod
    def _eds_value(d: Cia402DriveConfig, node: canopen.RemoteNode, index: int, sub: int,
                   unit: float) -> float | None:
        """The value a vendor EDS/DCF states for a scale (None: generic EDS, or none)."""
        if not d.eds or d.eds.endswith(GENERIC_EDS):
            return None
        od: Any = node.object_dictionary
        if index not in od:
            return None
        try:
            obj = od[index] if sub == 0 else od[index][sub]
        except KeyError:
            return None
        v = getattr(obj, "value", None)
        if v is None:
            v = getattr(obj, "default", None)
        return None if v in (None, "") else float(v) * unit

    def _agree(self, i: int, d: Cia402DriveConfig, node: canopen.RemoteNode, what: str,
               read: float | None, given: float | None, key: str, unit: str,
               eds: float | None) -> float:
        """The drive's value of a scale, refused when the file or the EDS disagrees."""
        nid = d.node_id
        tol = self.ccfg.scale_tolerance
        if read is None:
            if given is None:
                raise ConfigureError(f"cia402 node {nid} (drive {i + 1}) has no {what} and "
                                     f"{key} is not set; allowed: set {key}")
            return given
        for value, source in ((given, key), (eds, f"its EDS {d.eds}")):
            if value is None:
                continue
            if abs(read - value) > tol * abs(value):
                off = 100.0 * (read - value) / value if value else math.inf
                raise ConfigureError(
                    f"cia402 node {nid} (drive {i + 1}): {what} reads {read:g} {unit}, "
                    f"{source} says {value:g} {unit} ({off:+.1f} %); allowed: within "
                    f"{100 * tol:g} % (hardware.cia402.scale_tolerance): the drive applies its "
                    "own value, so every tension would be off by that much")
        return read

    def _set_polarity(self, i: int, node: canopen.RemoteNode, nid: int, direction: int) -> None:
        """The winch's sense (``robot.drives[i].direction``): 0x607E (polarity, bit 7
        position, bit 6 velocity) written and read back where the drive has it, the
        host's sign on the position otherwise; the torque's sign is always the host's
        (CiA 402's polarity does not cover torque)."""
        self.torque_sign[i] = direction
        od: Any = node.object_dictionary
        want = POLARITY_REVERSED if direction < 0 else 0
        if 0x607E in od:
            self._sdo(nid, f"writing polarity 0x607E = 0x{want:02X}",
                      lambda: node.sdo.download(0x607E, 0, struct.pack("<B", want)))
            got = int(self._sdo(nid, "reading polarity 0x607E", lambda: node.sdo[0x607E].raw))
            if got & POLARITY_REVERSED != want:
                raise ConfigureError(f"cia402 node {nid} (drive {i + 1}): polarity 0x607E reads "
                                     f"back 0x{got:02X} after writing 0x{want:02X} "
                                     f"(robot.drives[{i}].direction={direction})")
            self.position_sign[i] = 1
        else:
            self.position_sign[i] = direction

    def _write_u(self, nid: int, node: canopen.RemoteNode, index: int, fmt: str, value: int,
                 what: str) -> None:
        """SDO write of an unsigned value; a drive that refuses the write (e.g. a read-only
        0x1005 fixed at 0x80) but already holds the value is accepted."""
        try:
            node.sdo.download(index, 0, struct.pack(fmt, value))
        except (SdoAbortedError, SdoCommunicationError) as exc:
            try:
                held = node.sdo.upload(index, 0)
            except (SdoAbortedError, SdoCommunicationError):
                held = b""
            if held[: struct.calcsize(fmt)] != struct.pack(fmt, value):
                raise ConfigureError(f"cia402 node {nid}: writing {what}: {sdo_error_text(exc)}"
                                     ) from None

    def _check_torque_limit(self, nid: int, permille: int, scaling: TorqueScaling, what: str) -> None:
        at_drum = scaling.tension_n(permille)
        # a hardware file is validated against the 80 N motor; a virtual rig of a
        # described robot carries its cables' own rating (robot.tension_max_n)
        rating = max(RATED_TENSION_N, self.cfg.tension_max_n)
        if at_drum > rating * (1 + 1e-9):
            allowed = scaling.permille_floor(rating)
            raise ConfigureError(
                f"cia402 node {nid}: max torque 0x6072 {what} {permille} ‰ of "
                f"{scaling.rated_torque_nm:g} N·m = {at_drum:.1f} N at the drum (gear "
                f"{scaling.gear_ratio:g}, drum radius {scaling.drum_radius_m:g} m), above the "
                f"{rating:g} N motor rating; allowed: <= {allowed} ‰")

    def _map_pdos(self, i: int, node: canopen.RemoteNode, nid: int) -> None:
        """RPDO1 = controlword + target torque, TPDO1 (SYNC) = statusword + position
        [+ torque actual]; the other PDOs off; written by canopen's PdoMap.save (SDO) and
        read back by SDO."""
        wd_ms = max(1, int(round(self.cfg.watchdog_timeout_s * 1000)))
        tpdo_map = TPDO_MAP_BASE + ((TORQUE_ACTUAL,) if self.torque_actual else ())
        for kind, pdos, first, entries, cob in (
                ("RPDO", node.rpdo, 0x1400, RPDO_MAP, 0x200 + nid),
                ("TPDO", node.tpdo, 0x1800, tpdo_map, 0x180 + nid)):
            for n in (2, 3, 4):  # off: only PDO 1 is used
                com = first + n - 1
                if com in node.object_dictionary:
                    base = (0x200 if kind == "RPDO" else 0x180) + 0x100 * (n - 1) + nid
                    self._sdo(nid, f"disabling {kind}{n} (0x{com:04X}:1)",
                              lambda com=com, base=base: node.sdo.download(
                                  com, 1, struct.pack("<I", 0x80000000 | base)))
            m = pdos[1]
            m.clear()
            for idx, sub, _bits in entries:
                m.add_variable(idx, sub)
            m.cob_id = cob
            m.trans_type = 1  # synchronous: act on / answer every SYNC
            m.enabled = True
            com_od: Any = node.object_dictionary[first]
            if kind == "RPDO" and 5 in com_od:
                m.event_timer = wd_ms  # the drive's RPDO timeout: a silent host faults it
            names = ", ".join(f"0x{idx:04X}" for idx, _, _ in entries)
            try:
                m.save()
            except (SdoAbortedError, SdoCommunicationError) as exc:
                raise ConfigureError(f"cia402 node {nid} rejected the {kind}1 mapping ({names}): "
                                     f"{sdo_error_text(exc)}") from None
            # read back by SDO: what the drive holds is what the loop's codecs assume
            mp = first + 0x200
            count = self._sdo(nid, f"reading back 0x{mp:04X}:0", lambda mp=mp: node.sdo[mp][0].raw)
            got = [self._sdo(nid, f"reading back 0x{mp:04X}:{k}", lambda mp=mp, k=k: node.sdo[mp][k].raw)
                   for k in range(1, count + 1)]
            want = [map_entry(*e) for e in entries]
            if got != want:
                raise ConfigureError(
                    f"cia402 node {nid}: {kind}1 mapping reads back "
                    f"{[hex(v) for v in got]}, expected {[hex(v) for v in want]}")

    # -------------------------------------------------------------- activate
    def _statusword(self, i: int) -> int:
        nid = self.ccfg.drives[i].node_id
        return int(self._sdo(nid, "reading statusword 0x6041", lambda: self.remote[i].sdo[0x6041].raw))

    def _error_code(self, i: int) -> int:
        try:
            return int(self.remote[i].sdo[0x603F].raw)
        except (SdoAbortedError, SdoCommunicationError, KeyError):
            return 0

    def _command(self, i: int, cw: int, want: PowerState, step: str) -> None:
        nid = self.ccfg.drives[i].node_id
        self._sdo(nid, f"writing controlword 0x{cw:04X} ({step})",
                  lambda: self.remote[i].sdo.download(0x6040, 0, struct.pack("<H", cw)))
        deadline = time.monotonic() + self.ccfg.step_timeout_s
        while True:
            sw = self._statusword(i)
            if power_state(sw) is want:
                self.walk_log.append(f"node {nid}: {step} -> {state_name(sw)}")
                return
            if self.kick is not None or time.monotonic() >= deadline:
                raise ConfigureError(
                    f"cia402 node {nid} did not reach '{want.value}' within "
                    f"{self.ccfg.step_timeout_s:g} s after controlword 0x{cw:04X} ({step}): "
                    f"state {state_name(sw)}")
            time.sleep(0.002)

    def enable(self, hold_n: Sequence[float]) -> None:
        """Walk every drive to operation enabled at ``hold_n``, then the first tick.

        Raises:
            ConfigureError: a drive in fault (without ``fault_reset``), a step that timed
                out (its state named), or no TPDO after the first SYNC.
        """
        if self.network is None:
            raise ConfigureError("cia402: enable before configure")
        self._start_notifier()
        self.faulted = ""
        # every drive's state first: a fault anywhere refuses before any drive is enabled
        faulted = []
        for i in range(self.n):
            sw = self._statusword(i)
            if power_state(sw) in (PowerState.FAULT, PowerState.FAULT_REACTION_ACTIVE):
                faulted.append((i, sw, self._error_code(i)))
        if faulted and not self.ccfg.fault_reset:
            desc = "; ".join(f"cia402 node {self.ccfg.drives[i].node_id} is in {state_name(sw)} with "
                             f"error code 0x603F = {emcy_text(code)}" for i, sw, code in faulted)
            raise ConfigureError(f"{desc}; fix the cause, then reset it with hardware.cia402."
                                 f"fault_reset: true (or `paradapt home`); never reset silently")
        for i, _sw, code in faulted:
            self._command(i, 0x0000, PowerState.FAULT, "fault reset: bit 7 low")
            self._command(i, Controlword.FAULT_RESET, PowerState.SWITCH_ON_DISABLED,
                          f"fault reset of 0x603F {emcy_text(code)}")
            self.nodes[i].emcy_code = 0
        walked: list[int] = []
        try:
            for i, d in enumerate(self.ccfg.drives):
                nid = d.node_id
                sw = self._statusword(i)
                if power_state(sw) not in (PowerState.SWITCH_ON_DISABLED, PowerState.READY_TO_SWITCH_ON,
                                           PowerState.SWITCHED_ON):
                    self._command(i, Controlword.DISABLE_VOLTAGE, PowerState.SWITCH_ON_DISABLED,
                                  f"disable voltage from {state_name(sw)}")
                # the target the drive applies from its first SYNC on: the holding tension
                p = self.encoders[i].permille(hold_n[i]) * self.torque_sign[i]
                self._sdo(nid, f"writing target torque 0x6071 = {p} ‰",
                          lambda i=i, p=p: self.remote[i].sdo.download(0x6071, 0, struct.pack("<h", p)))
                walked.append(i)
                for cw, want in ENABLE_WALK:
                    self._command(i, cw, want, f"{cw.name.lower().replace('_', ' ')}")
        except ConfigureError:
            for i in walked:  # no drive stays enabled after a refusal
                try:
                    self.remote[i].sdo.download(0x6040, 0, struct.pack("<H", Controlword.DISABLE_VOLTAGE))
                except (SdoAbortedError, SdoCommunicationError):
                    pass
            raise
        self._stop_notifier()
        self.pump()
        for s in self.nodes:
            s.fresh = s.seen = False
            s.emcy_code = 0
            s.hb_t = s.tpdo_t = 0.0
        self.t_now = 0.0
        self.cyclic = True
        self.send_tick(0.0, hold_n)
        self._settle(0.0, self.ccfg.step_timeout_s, lambda: all(s.seen for s in self.nodes))
        bad = [s.node_id for s in self.nodes if not s.seen]
        if bad:
            raise ConfigureError(f"cia402 node(s) {bad}: no TPDO within {self.ccfg.step_timeout_s:g} s "
                                 f"after the first SYNC (0x{self.ccfg.sync_cob_id:X})")
        for s in self.nodes:
            if power_state(s.statusword or 0) is not PowerState.OPERATION_ENABLED:
                raise ConfigureError(f"cia402 node {s.node_id}: first TPDO reports "
                                     f"{state_name(s.statusword)}, not operation enabled")

    def stop_drives(self, emergency: bool = False) -> None:
        """Quick stop, then disable voltage, through the RPDOs' controlword (best effort).

        An emergency stop sends the quick stop at once and returns; the normal path then
        waits (bounded) for the TPDOs to confirm the drives left operation enabled.
        """
        if self.bus is None or not self.encoders:
            return
        hold = [self.encoders[i].scaling.tension_n(self.encoders[i].min_permille)
                for i in range(self.n)]
        try:
            self.send_tick(self.t_sync, hold, Controlword.QUICK_STOP)
            if emergency:
                if self.kick is not None:
                    self.kick()
                elif self.after_tick is not None:
                    self.after_tick(self.t_sync)
                return
            self._settle(self.t_sync, 0.1, lambda: all(
                power_state(s.statusword or 0) is not PowerState.OPERATION_ENABLED for s in self.nodes))
            self.send_tick(self.t_sync, hold, Controlword.DISABLE_VOLTAGE)
            self._settle(self.t_sync, 0.1, lambda: all(
                power_state(s.statusword or 0) in (PowerState.SWITCH_ON_DISABLED, PowerState.FAULT)
                for s in self.nodes))
        except (can.CanError, OSError):
            pass

    # ------------------------------------------------------------ cyclic checks
    def fault_reason(self, t: float) -> str:
        """'' or why the drives may not be commanded (EMCY, fault bit, state, heartbeat)."""
        hb = self.ccfg.heartbeat_period_s
        for i, s in enumerate(self.nodes):
            who = f"drive {i + 1} (node {s.node_id})"
            if s.emcy_code:
                return f"{who}: {emcy_text(s.emcy_code)}; last TPDO statusword {state_name(s.statusword)}"
            sw = s.statusword
            if sw is not None and sw & SW_FAULT:
                return f"{who} reports a fault: state {state_name(sw)}"
            if sw is not None and power_state(sw) is not PowerState.OPERATION_ENABLED:
                return f"{who} left operation enabled: state {state_name(sw)}"
            if t - s.hb_t > 1.5 * hb + 1e-9 and t - s.tpdo_t > 1.5 * hb + 1e-9:
                return (f"{who} lost: no heartbeat for {1e3 * (t - s.hb_t):.0f} ms (limit 1.5 x "
                        f"{1e3 * hb:.0f} ms) and no TPDO")
        return ""


class Cia402Drives(BusDrives):
    """Tension setpoints (N) → RPDOs + SYNC each period; faults as values (module doc)."""

    bus: Cia402Bus

    def _on_deactivate(self) -> None:
        self.bus.stop_drives()

    def _pump(self, t: float) -> None:
        self.bus.pump()

    def _write(self, t: float, effort: Any) -> Status:
        bus = self.bus
        bus.t_now = t
        gate = self._gate(t)
        if gate is not None:
            return gate
        reason = bus.fault_reason(t)
        if reason and not bus.faulted:
            # first fault: nothing is sent this tick; the loop's safe stop follows
            bus.faulted = reason
            self.fault = reason
            return Status.FAULT
        sent = bus.send_tick(t, effort)
        if bus.after_tick is not None:
            bus.after_tick(t)
        if bus.faulted:  # the safe stop's ramp: sent to the drives still enabled
            self.fault = bus.faulted
            return Status.FAULT
        if sent != bus.n:
            self.fault = f"sent {sent} of {bus.n} RPDOs (SYNC withheld)"
            return Status.ERROR
        return Status.OK

    def status(self) -> DriveStatus:
        """Enabled (operation enabled), fault bits, and the motor current *equivalent* of
        the torque: CiA 402 reports torque, not current, so ``current_a`` is the torque
        actual (0x6077, else the last target sent) at the drum over the configured torque
        constant (``robot.drives[i].torque_constant_nm_per_a``)."""
        bus = self.bus
        nodes = bus.nodes
        amps = []
        for i, s in enumerate(nodes):
            if i >= len(bus.encoders):
                amps.append(0.0)
                continue
            p = (s.torque_actual * bus.torque_sign[i] if s.torque_actual is not None
                 else bus.last_permille[i])
            d = bus.cfg.drives[i]
            amps.append(bus.scalings[i].tension_n(p) * d.drum_radius_m / d.torque_constant_nm_per_a)
        return DriveStatus(
            [power_state(s.statusword or 0) is PowerState.OPERATION_ENABLED for s in nodes],
            self.fault_bits(), amps)

    def measured_effort(self) -> list[float]:
        """Per drive, the tension at the drum of its torque actual (0x6077; else the last
        target sent), N: what the slack check compares with ``safety.slack_n``."""
        bus = self.bus
        out = []
        for i, s in enumerate(bus.nodes):
            if i >= len(bus.scalings):
                out.append(0.0)
                continue
            p = s.torque_actual if s.torque_actual is not None else bus.last_permille[i]
            out.append(bus.scalings[i].tension_n(p))
        return out

    def fault_bits(self) -> list[int]:
        """Per drive: the EMCY code, or the statusword fault bit (0 = none)."""
        return [s.emcy_code or ((s.statusword or 0) & SW_FAULT) for s in self.bus.nodes]

    def emergency_stop(self) -> None:
        """Quick stop through the controlword at once (no ramp)."""
        self.bus.stop_drives(emergency=True)

    def _on_activate(self) -> None:
        self._brakes_set = False
        super()._on_activate()

    def _engage_brakes(self, t: float) -> Status:
        """Close every drive's holding brake by its digital output: CiA 402 (IEC
        61800-7-201) object 0x60FE "digital outputs", sub 1 bit 0 "set brake", enabled by
        the same bit of the sub 2 bit mask, written by SDO (a drive without 0x60FE
        answers with an abort, reported here). The drive keeps its torque meanwhile, and
        its state machine keeps the brake closed after the disable (a drive closes its
        brake itself when it leaves operation enabled; the explicit output closes it
        *before*, while the motors still carry the load). CiA 402 has no standard brake
        feedback: :meth:`brakes_closed` reports the outputs written."""
        bus = self.bus
        failed = []
        for nid, node in zip([d.node_id for d in bus.ccfg.drives], bus.remote, strict=False):
            try:
                node.sdo.download(0x60FE, 2, struct.pack("<I", 1))
                node.sdo.download(0x60FE, 1, struct.pack("<I", 1))
            except (SdoAbortedError, SdoCommunicationError) as exc:
                failed.append(f"node {nid}: {sdo_error_text(exc)}")
        self._brakes_set = not failed
        if failed:
            self.fault = "setting the brake output 0x60FE: " + "; ".join(failed)
            return Status.ERROR
        return Status.OK

    def brakes_closed(self) -> list[bool]:
        return [bool(getattr(self, "_brakes_set", False))] * self.count


class Cia402Encoders(BusEncoders):
    """TPDO positions → actuator lengths (m), homed at activation, int32 unwrapped.

    ``q = home_length + (count − count_home) · 2πr / (increments per motor turn · gear)``.
    """

    bus: Cia402Bus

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
        counts = [s.count for s in nodes]
        for s in nodes:
            s.fresh = False
        if self._count_home is None:
            self._count_home = counts
        ch, home, mpc = self._count_home, self.home, bus.mpc
        q = tuple(home[i] + (counts[i] - ch[i]) * mpc[i] for i in range(bus.n))
        t_sample = bus.t_sync
        last = self._last
        if last is not None:
            # the motion between two samples took at most from the previous SYNC's sending
            # until now (a drive, or a starved simulated one, may latch late)
            now = bus.time_source() if bus.time_source is not None else None
            elapsed = (t_sample if now is None else max(now, t_sample)) - last.t_sample
            lim = bus.max_speed_m_per_s * max(elapsed, 1e-3) + 0.02
            for i in range(bus.n):
                step = q[i] - last.q[i]
                if not -lim <= step <= lim:
                    self.fault = (f"encoder {i + 1} jumped {step * 1e3:.1f} mm in "
                                  f"{elapsed * 1e3:.0f} ms (limit {bus.max_speed_m_per_s:g} m/s)")
                    return Status.FAULT, last
        self._last = EncoderSample(q, t_sample, counts)  # type: ignore[arg-type]
        return Status.OK, self._last
