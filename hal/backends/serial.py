"""The ``serial`` HAL backend: the drive protocol over pyserial (COBS + CRC-16 frames).

``port`` is any pyserial URL or device path. ``port="sim"`` spawns the simulated
firmware as a separate process on a pseudo-terminal (``python -m
sim_backend.firmware_proc``) attached to the robot's plant with its true parameters
(:func:`sim_backend.firmware_rig.plant_from_env`); the process publishes the plant's
true state in shared memory (``--truth-shm``), which the simulated camera and the log
read. Always real time (the process keeps its own clock). The simulation runs the loop,
the firmware process (SCHED_FIFO above the loop when permitted) and, when root may,
the kernel's unbound work queues that carry the pty's bytes on one CPU
(:func:`hal.backends.sim_firmware_cpu`,
:func:`sim_backend.firmware_rig.route_unbound_workqueues`), all given back on shutdown;
the simulated drives' watchdog is :data:`hal.backends.SIM_REALTIME_WATCHDOG_S` unless
one is configured.

Host-side faults are injected at the lowest seam, a
:class:`firmware_bridge.faults.FaultySerial` between the link and the port; drive
faults and encoder jumps are injected in the firmware process (``--inject``, its time
counted from the host's first frame, i.e. from configuration, slightly before the
loop's t = 0); ``kill-firmware`` SIGKILLs the process.
"""

from __future__ import annotations

import os
import uuid
from collections.abc import Sequence
from typing import Any

import numpy as np

from firmware_bridge.faults import FaultySerial
from firmware_bridge.links import Link, SerialLink
from hal.backends import (
    camera_model,
    check_against_model,
    check_injection_times,
    hardware_tracker,
    pin_calling_thread,
    resolve_config,
    restore_affinity,
    sim_firmware_cpu,
    sim_watchdog,
)
from hal.backends.common import (
    DriveBus,
    FaultableTracker,
    Injector,
    LinkDrives,
    LinkEncoders,
    TruthCameraTracker,
    parse_injections,
)
from hal.base import Rig, Tracker
from hal.config import HardwareConfigError
from hal.errors import ConfigureError

#: firmware-process fault kinds (the others are injected on the host side)
_PROCESS_KINDS = ("drive-fault", "encoder-jump")


class _ShmTruth:
    """The child's true state (x, xdot, applied-tension record) from shared memory."""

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


def open_serial_rig(built: Any, port: str | None = None, config: str | None = None,
                    inject: Sequence[str] = (), rt: bool = True,
                    handshake_timeout_s: float = 5.0, lockstep: bool = False,
                    keep_history: bool = False, **opts: Any) -> Rig:
    """Build the serial rig for the built scenario ``built`` (devices UNCONFIGURED).

    Raises:
        HardwareConfigError: bad options or configuration, missing port (nothing opened).
    """
    if lockstep:
        raise HardwareConfigError("lockstep is not available on the serial backend (the "
                                  "firmware process keeps real time); use --backend can "
                                  "--interface virtual")
    all_opts = {"port": port, "config": config, **opts}
    cfg = resolve_config({k: v for k, v in all_opts.items() if v is not None}, "serial")
    home, hold = check_against_model(cfg, built)
    schedule = parse_injections(inject, "serial")
    check_injection_times(schedule, float(built.scenario.duration_s))
    sim = cfg.serial_port == "sim"
    if sim:
        cfg = sim_watchdog(cfg, opts)
    if schedule and not sim:
        raise HardwareConfigError("--inject needs the simulated firmware (--port sim)")
    holder: dict[str, Any] = {}
    truth = _ShmTruth(built.robot.n)
    # the simulated firmware process, the loop and the pty's kernel workers share one
    # CPU (sim_backend.firmware_rig.route_unbound_workqueues says why)
    loop_cpu = sim_firmware_cpu(cfg) if sim else cfg.loop_cpu

    def open_link() -> Link:
        if not sim:
            return SerialLink.open(cfg.serial_port, cfg.serial_baudrate, rate_hz=cfg.rate_hz,
                                   n_drives=cfg.n_drives)
        from sim_backend import firmware_proc
        from sim_backend.firmware_rig import (
            ENV_VAR,
            plant_spec_json,
            raise_priority,
            route_unbound_workqueues,
        )
        from sim_backend.firmware_truth import TruthReader

        shm = f"paradapt-{uuid.uuid4().hex[:12]}"
        args = ["--drives", str(cfg.n_drives), "--period-s", f"{1.0 / cfg.rate_hz:.9g}",
                "--watchdog-ms", str(int(round(cfg.watchdog_timeout_s * 1000))),
                "--current-limit-ma", str(cfg.drives[0].current_limit_ma),
                "--plant", "sim_backend.firmware_rig:plant_from_env", "--truth-shm", shm]
        for kind, t_s in schedule:
            if kind in _PROCESS_KINDS:
                args += ["--inject", f"{kind}@{t_s:.6g}"]
        # pinned before the spawn: the child inherits the CPU
        holder["affinity"] = pin_calling_thread(loop_cpu)
        holder["workqueues"], holder["workqueue_note"] = route_unbound_workqueues(loop_cpu)
        old = os.environ.get(ENV_VAR)
        os.environ[ENV_VAR] = plant_spec_json(built.robot.name, built.x_home,
                                              built.scenario.plant_substep_s)
        try:
            proc = firmware_proc.spawn(args)
        except RuntimeError as exc:
            _give_back(holder)
            raise ConfigureError(f"simulated serial firmware did not start: {exc}") from exc
        finally:
            if old is None:
                os.environ.pop(ENV_VAR, None)
            else:
                os.environ[ENV_VAR] = old
        holder["proc"] = proc
        holder["shm"] = shm
        if rt:
            # above the loop on their shared CPU: like a drive's own microcontroller,
            # the simulated firmware is never starved by the host (its work per tick is
            # ~0.1 ms); after a stall of the CPU it answers before the loop reads again
            raise_priority(proc.proc.pid, min(98, cfg.loop_priority + 5))
        try:
            truth.reader = TruthReader(shm)
            link = SerialLink.open(proc.path, cfg.serial_baudrate, rate_hz=cfg.rate_hz,
                                   n_drives=cfg.n_drives)
        except Exception:
            proc.kill()
            _give_back(holder)
            raise
        faulty = FaultySerial(link.port)
        link.port = faulty
        holder["faulty"] = faulty
        return link

    def on_close() -> None:
        proc = holder.pop("proc", None)
        if proc is not None:
            truth.values()
            if proc.proc.poll() is None:
                try:
                    holder["stats"] = proc.stop()
                except Exception:  # noqa: BLE001 - a hung child is killed below
                    proc.kill()
            if proc.proc.stdout:
                proc.proc.stdout.close()
        if truth.reader is not None:
            truth.reader.close()
            truth.reader = None
            _unlink_shm(holder.get("shm", ""))
        _give_back(holder)

    bus = DriveBus(open_link, cfg, "serial", handshake_timeout_s=handshake_timeout_s,
                   on_close=on_close)
    handlers = _handlers(holder)
    handlers["estop"] = lambda: setattr(bus, "estop_requested", "emergency stop (injected)")
    injector = Injector(schedule, handlers)
    bus.injector = injector
    drives = LinkDrives(bus, hold)
    encoders = LinkEncoders(bus, home)
    # the firmware process answers within ~0.2 ms typically but a few ms now and then on
    # a loaded machine (the pty's data passes through kernel worker threads): a read may
    # wait up to 30 % of a period for the rest of the tick's feedback
    encoders.feedback_wait_s = 0.3 / cfg.rate_hz
    tracker: Tracker
    if sim:
        tracker = TruthCameraTracker(truth.x, camera_model(built, 1))
        truth_fn: Any = truth.truth
    else:
        tracker = hardware_tracker(cfg)
        truth_fn = None
    if schedule:
        tracker = FaultableTracker(tracker, injector)
    return Rig(drives, encoders, tracker, "serial", lockstep=None, truth=truth_fn,
               info={"bus": bus, "firmware": holder, "truth_shm": truth, "injector": injector,
                     "config": cfg, "mode": "realtime", "loop_cpu": loop_cpu})


def _give_back(holder: dict[str, Any]) -> None:
    """Undo the simulation's CPU pinning and work-queue routing (idempotent)."""
    from sim_backend.firmware_rig import restore_unbound_workqueues

    restore_affinity(holder.pop("affinity", None))
    restore_unbound_workqueues(holder.pop("workqueues", None))


def _unlink_shm(name: str) -> None:
    """Remove the truth block if the child could not (it was killed)."""
    if not name:
        return
    try:
        os.unlink(f"/dev/shm/{name}")
    except OSError:
        pass


def _handlers(holder: dict[str, Any]) -> dict[str, Any]:
    def faulty() -> FaultySerial:
        return holder["faulty"]

    def garbage() -> None:
        # line noise: 1 kB of random bytes (a few 0x00 among them cut it into
        # several bad frames, and the first real frame after it is broken too)
        rng = np.random.default_rng(0)
        faulty().inject_garbage(bytes(rng.integers(0, 256, 1024, dtype=np.uint8)))

    def kill() -> None:
        proc = holder.get("proc")
        if proc is not None:
            proc.kill()

    return {
        "drop-feedback": lambda: faulty().drop_rx_frames(300),  # 100 ticks
        "corrupt-frame": lambda: faulty().corrupt_rx(20),
        "garbage-bytes": garbage,
        "kill-firmware": kill,
    }
