"""Simulated drives attached to a HAL rig's bus or port (the providers of the composer).

The HAL's ``can`` and ``serial`` backends open a bus or a port and speak to whatever
answers; they never build simulated firmware. These functions build it and return a
:class:`hal.backends.common.Peer` that the rig's composer (``paradapt.backends``)
hands to the backend: the firmware starts when the rig's link opens (configure) and
stops after it closed, as python-can's ``virtual`` interface is a peer of its hardware
interfaces.

* :func:`can_peer`: :class:`sim_backend.firmware.virtual_can.VirtualCanFirmware` on the
  configuration's virtual channel, driving the robot's plant with its true parameters;
  in lockstep (stepped by the loop's LockstepClock, deterministic) or in real time (its
  own thread fed by the bus, on the loop's CPU just below the loop's priority).
* :func:`serial_peer`: ``python -m sim_backend.firmware.process`` in its own process on
  one end of a socketpair (:mod:`sim_backend.socket_port` says why not a pty), the
  plant's true state shared back through shared memory (:mod:`sim_backend.firmware.truth`).

``built`` is the application's built scenario, read for ``robot``, ``plant_robot`` and
``plant_params`` (the robot as built), ``x_home`` and ``scenario`` (``plant_substep_s``,
``sensors``, ``seed``).
"""

from __future__ import annotations

import os
import socket
import uuid
from collections.abc import Sequence
from typing import Any

import numpy as np

from control.robots.described import description_to_json
from firmware_bridge.codec import DriveScaling, EncoderScaling
from hal.backends import pin_calling_thread, restore_affinity
from hal.backends.common import Peer, TruthCameraTracker
from hal.config import HardwareConfig
from hal.errors import ConfigureError
from sim_backend.rig import reversed_drives
from sim_backend.sensors import CameraModel

#: serial fault kinds the firmware process injects itself (``--inject``)
SERIAL_PROCESS_KINDS = ("drive-fault", "encoder-jump")


def camera_model(built: Any, salt: int) -> CameraModel:
    """The scenario's simulated camera model (rate, noise, latency, dropout), seeded."""
    s = built.scenario.sensors
    return CameraModel(rate_hz=float(s["camera_rate_hz"]), noise_m=float(s["camera_noise_m"]),
                       latency_s=float(s["camera_latency_s"]), dropout=float(s["camera_dropout"]),
                       rng=np.random.default_rng([built.scenario.seed, salt]))


def has_brakes(built: Any) -> bool:
    """The simulated drives get holding brakes when the scenario's safe stop uses them
    (``safety.brakes``: a robot whose weight hangs on its cables)."""
    sup = getattr(built, "supervisor", None)
    return bool(getattr(getattr(sup, "cfg", None), "brake_cycles", 0))


def private_channel() -> str:
    """A virtual CAN channel of its own: two rigs in one process must not hear each other."""
    return f"paradapt-{uuid.uuid4().hex[:8]}"


# ------------------------------------------------------------------------- CAN
def can_peer(built: Any, cfg: HardwareConfig, *, lockstep: bool, keep_history: bool = False,
             loop_cpu: int | None = None) -> Peer:
    """Simulated CAN drives on ``cfg.can_channel`` (a ``virtual`` interface).

    Args:
        built: the built scenario (see the module docstring).
        cfg: the validated hardware configuration.
        lockstep: stepped by the loop (deterministic) instead of its own thread.
        keep_history: record every change of applied tensions (tests).
        loop_cpu: the loop's CPU, shared by the firmware thread (real time).
    """
    from sim_backend.engines import engine_of, make_plant
    from sim_backend.firmware.core import FirmwareConfig
    from sim_backend.firmware.robot_plant import RecordingPlant
    from sim_backend.firmware.virtual_can import VirtualCanFirmware, realtime_can_firmware

    # the robot as built, with the scenario's plant effects (None: the rigid plant)
    plant = RecordingPlant(make_plant(built.plant_robot, built.plant_params, built.x_home,
                                      substep_s=built.scenario.plant_substep_s,
                                      engine=engine_of(built.scenario), effects=built.effects,
                                      initial_efforts=built.initial_efforts), keep_history)
    holder: dict[str, Any] = {}
    d0 = cfg.drives[0]
    fw_cfg = FirmwareConfig(
        n_drives=cfg.n_drives, current_limit_ma=d0.current_limit_ma,
        scaling=DriveScaling(d0.drum_radius_m, d0.torque_constant_nm_per_a),
        encoder=EncoderScaling(ppr=cfg.encoder_counts_per_rev // 4, quadrature=4,
                               drum_radius_m=d0.drum_radius_m),
        reversed_drives=reversed_drives(built, cfg.n_drives),
        brakes=has_brakes(built))

    def start() -> None:
        if lockstep:
            holder["fw"] = VirtualCanFirmware(plant, cfg.can_channel, fw_cfg)
            return None
        # the thread inherits the pinning: it shares the loop's CPU just below the loop's
        # priority, so it answers while the loop sleeps, never inside its cycle, and the
        # loop preempts it on waking (at the loop's own priority the loop waited behind
        # it: late p99 ~1 ms against ~20 µs, 2.6–3.5 % overruns against 0.1–0.3 %). The
        # price: another real-time task at the loop's priority on that CPU starves it
        # while the loop still runs (a stale-encoder stop; seen when several
        # real-time tests shared this machine's last CPU)
        holder["affinity"] = pin_calling_thread(loop_cpu)
        fw = realtime_can_firmware(plant, cfg.can_channel, fw_cfg,
                                   priority=max(1, cfg.loop_priority - 1))
        holder["fw"] = fw
        fw.start(1.0 / cfg.rate_hz)  # type: ignore[attr-defined]
        return None

    def stop() -> None:
        fw = holder.pop("fw", None)
        if fw is not None:
            holder["stats"] = fw.core.stats
            holder["states"] = [d.state for d in fw.core.drives]
            fw.close()
        restore_affinity(holder.pop("affinity", None))

    def kick() -> None:
        fw = holder.get("fw")
        if fw is not None:
            fw.process_pending()

    def fw() -> Any:
        return holder["fw"]

    n = cfg.n_drives
    handlers = {
        # ten ticks of feedback lost: more than the 3-cycle staleness limit
        "drop-feedback": lambda: fw().drop_feedback(10 * n),
        # a burst of frames the controller rejects (CRC): error frames replace them
        "corrupt-frame": lambda: fw().corrupt_feedback(10 * n),
        "bus-off": lambda: fw().send_bus_off(),
        "drive-fault": lambda: fw().inject_drive_fault(0),
        "kill-firmware": lambda: fw().stop_responding(),
        "encoder-jump": lambda: fw().inject_encoder_jump(0, 100_000),
    }
    return Peer(start=start, stop=stop, handlers=handlers,
                tracker=TruthCameraTracker(lambda: plant.x, camera_model(built, 1)),
                truth=lambda: (plant.x, plant.xdot),
                lockstep=_Lockstep(holder) if lockstep else None,
                kick=kick if lockstep else None,
                info={"firmware": holder, "plant": plant}, loop_cpu=loop_cpu)


class _Lockstep:
    """Moves simulated time: the firmware handles the tick's frames, then the plant runs."""

    def __init__(self, holder: dict[str, Any]) -> None:
        self.holder = holder

    def advance(self, dt: float) -> None:
        fw = self.holder.get("fw")
        if fw is not None:
            fw.step(dt)


# ---------------------------------------------------------------------- serial
class ShmTruth:
    """The firmware process's true state (x, xdot, applied-tension record) from shared
    memory."""

    def __init__(self, n: int) -> None:
        self.n = n
        self.reader: Any = None
        self.last = np.full(2 * n + 3, np.nan)

    def values(self) -> np.ndarray:
        if self.reader is not None:
            got = self.reader.read()
            if got is not None:
                self.last = got[2]
        return self.last

    def x(self) -> np.ndarray:
        return self.values()[: self.n]

    def truth(self) -> tuple[tuple[float, ...], tuple[float, ...]]:
        v = self.values()
        n = self.n
        return tuple(v[:n]), tuple(v[n:2 * n])

    def applied(self) -> tuple[float, float, float]:
        """(max tension N, min non-zero tension N, setpoint calls) the firmware applied."""
        v = self.last
        n = self.n
        return float(v[2 * n]), float(v[2 * n + 1]), float(v[2 * n + 2])


def serial_peer(built: Any, cfg: HardwareConfig, schedule: Sequence[tuple[str, float]], *,
                rt: bool = True, loop_cpu: int | None = None) -> Peer:
    """The simulated serial firmware process, attached to the host by a socketpair.

    Args:
        built: the built scenario (see the module docstring).
        cfg: the validated hardware configuration (its watchdog, current limit, rate).
        schedule: injected faults; ``drive-fault`` and ``encoder-jump`` are passed to
            the process (its time counts from the host's first frame, i.e. from
            configuration, slightly before the loop's t = 0); ``kill-firmware`` SIGKILLs it.
        rt: run the process at SCHED_FIFO just below the loop (when permitted), on the
            loop's CPU: it answers a tick while the loop sleeps, never inside the host's
            cycle (the host's own work is what ``host_work_us`` measures), and no
            ordinary process delays it (at the loop's own priority the loop waited
            behind it on waking: 12 % overruns in one 10 s run).
        loop_cpu: the CPU the process shares with the loop (it inherits the pinning).
    """
    from sim_backend.bus_thread import raise_priority
    from sim_backend.engines import engine_of
    from sim_backend.firmware import process as firmware_proc
    from sim_backend.firmware.robot_plant import ENV_VAR, plant_spec_json
    from sim_backend.firmware.truth import TruthReader
    from sim_backend.socket_port import SocketPort

    holder: dict[str, Any] = {}
    truth = ShmTruth(built.robot.n)

    def start() -> SocketPort:
        shm = f"paradapt-{uuid.uuid4().hex[:12]}"
        host_end, fw_end = socket.socketpair(socket.AF_UNIX, socket.SOCK_STREAM)
        args = ["--drives", str(cfg.n_drives), "--period-s", f"{1.0 / cfg.rate_hz:.9g}",
                "--watchdog-ms", str(int(round(cfg.watchdog_timeout_s * 1000))),
                "--current-limit-ma", str(cfg.drives[0].current_limit_ma),
                "--torque-constant", f"{cfg.drives[0].torque_constant_nm_per_a:.12g}",
                "--drum-radius", f"{cfg.drives[0].drum_radius_m:.12g}",
                "--plant", "sim_backend.firmware.robot_plant:plant_from_env", "--truth-shm", shm,
                "--socket-fd", str(fw_end.fileno())]
        if has_brakes(built):
            args.append("--brakes")
        for kind, t_s in schedule:
            if kind in SERIAL_PROCESS_KINDS:
                args += ["--inject", f"{kind}@{t_s:.6g}"]
        holder["affinity"] = pin_calling_thread(loop_cpu)  # before the spawn: inherited
        old = os.environ.get(ENV_VAR)
        # a described robot by its description (data: the process builds it from that), a
        # hand-written one by name
        desc = getattr(built.robot, "desc", None)
        os.environ[ENV_VAR] = plant_spec_json(
            built.robot.name, built.x_home, built.scenario.plant_substep_s,
            engine_of(built.scenario), built.plant_params,
            description_to_json(desc) if desc is not None and hasattr(
                built.robot, "distribute_effort") else None)
        try:
            proc = firmware_proc.spawn(args, pass_fds=[fw_end.fileno()])
        except RuntimeError as exc:
            host_end.close()
            stop()
            raise ConfigureError(f"simulated serial firmware did not start: {exc}") from exc
        finally:
            fw_end.close()  # the child has its copy
            if old is None:
                os.environ.pop(ENV_VAR, None)
            else:
                os.environ[ENV_VAR] = old
        holder["proc"] = proc
        holder["shm"] = shm
        if rt:
            raise_priority(proc.proc.pid, max(1, cfg.loop_priority - 1))
        try:
            truth.reader = TruthReader(shm)
        except Exception:
            host_end.close()
            stop()
            raise
        return SocketPort(host_end)

    def stop() -> None:
        proc = holder.pop("proc", None)
        if proc is not None:
            truth.values()
            # the host closing its end already ended the process (it printed its STATS);
            # a killed one printed none
            try:
                stats = proc.stop()
            except Exception:  # noqa: BLE001 - a hung child is killed
                proc.kill()
                stats = {}
            if stats:
                holder["stats"] = stats
            if proc.proc.stdout:
                proc.proc.stdout.close()
        if truth.reader is not None:
            truth.reader.close()
            truth.reader = None
        _unlink_shm(holder.pop("shm", ""))
        restore_affinity(holder.pop("affinity", None))

    def kill() -> None:
        proc = holder.get("proc")
        if proc is not None:
            proc.kill()

    return Peer(start=start, stop=stop, handlers={"kill-firmware": kill},
                tracker=TruthCameraTracker(truth.x, camera_model(built, 1)),
                truth=truth.truth, info={"firmware": holder, "truth_shm": truth},
                loop_cpu=loop_cpu)


def _unlink_shm(name: str) -> None:
    """Remove the truth block if the child could not (it was killed)."""
    if not name:
        return
    try:
        os.unlink(f"/dev/shm/{name}")
    except OSError:
        pass
