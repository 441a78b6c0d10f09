"""Hardware HAL backends: ``can`` (python-can) and ``serial`` (pyserial) over firmware_bridge.

What every hardware backend shares: the options and the hardware configuration,
validated before anything is opened (:func:`resolve_config`), the stereo tracker of the
configuration, the real-time clock of a composed rig (:func:`clock_for`) and the CPU
and watchdog choices for simulated drives. The HAL is handed a bus or a port and a
configuration; it never builds simulated firmware: whoever composes the rig
(``paradapt.backends.open_hardware_rig``, with the providers of ``sim_backend.attach``)
attaches it to the bus or port as a :class:`hal.backends.common.Peer`.

Options (``opts``; the CLI passes the first four):
    interface, channel: python-can bus (``--interface virtual``: simulated firmware on
        the same virtual channel).
    port: serial device or pyserial URL (``sim``: the simulated firmware process).
    config: hardware YAML (deploy/kamal-lab.yaml's format, :mod:`hal.config`).
    bitrate, baudrate: override the configuration's.
    lockstep: simulated firmware in lockstep with the loop (virtual CAN only).
    inject: ["KIND@SECONDS", ...] fault injection (see :data:`common.FAULT_KINDS`).
    watchdog_s: drive watchdog override, s (generous in tests on a loaded machine).
    rt: ask for SCHED_FIFO/mlockall in real-time runs (default True; falls back).
    cameras: False for a rig without the stereo tracker (:class:`NoTracker`; ``paradapt
        home``, which reads only drives and encoders); default True.
"""

from __future__ import annotations

import dataclasses
import math
import os
from typing import Any

from hal.base import Rig, Status, Tracker, TrackerSample
from hal.config import HardwareConfig, HardwareConfigError, load_config, parse_config

#: option names accepted by :func:`resolve_config` (``paradapt.backends.open_hardware_rig``'s options)
OPTION_KEYS = ("interface", "channel", "port", "config", "bitrate", "baudrate", "lockstep",
               "inject", "watchdog_s", "rt", "keep_history", "handshake_timeout_s", "cameras")


def resolve_config(opts: dict[str, Any], backend: str,
                   check_transport: bool = True) -> HardwareConfig:
    """The hardware configuration of ``opts`` (file, then option overrides), validated
    (``check_transport`` False: the caller checks the bus load itself, for the drives it
    gives the configuration — a simulated rig's drives come from the robot).

    Raises:
        HardwareConfigError: unknown option, bad file or value, missing port, a rate the
            message set cannot fit on the transport.
    """
    unknown = sorted(set(opts) - set(OPTION_KEYS))
    if unknown:
        raise HardwareConfigError(f"unknown backend option(s) {unknown}; allowed: "
                                  f"{', '.join(OPTION_KEYS)}")
    cfg = load_config(opts["config"]) if opts.get("config") else parse_config({})
    repl: dict[str, Any] = {"backend": backend}
    if opts.get("interface"):
        repl["can_interface"] = str(opts["interface"])
    if opts.get("channel"):
        repl["can_channel"] = str(opts["channel"])
    if opts.get("port"):
        repl["serial_port"] = str(opts["port"])
    if opts.get("bitrate") is not None:
        repl["can_bitrate"] = int(opts["bitrate"])
    if opts.get("baudrate") is not None:
        repl["serial_baudrate"] = int(opts["baudrate"])
    if opts.get("watchdog_s") is not None:
        wd = float(opts["watchdog_s"])
        if not 0.002 <= wd <= 1.0:
            raise HardwareConfigError(f"watchdog_s={wd!r} outside [0.002, 1.0] s")
        repl["watchdog_timeout_s"] = wd
    cfg = dataclasses.replace(cfg, **repl)
    if backend == "serial" and not cfg.serial_port:
        raise HardwareConfigError("backend serial needs a port: --port DEVICE|URL|sim (or "
                                  "hardware.serial.port in --config); none was given")
    if check_transport:
        cfg.check_transport(backend)
    return cfg


#: watchdog of *simulated* drives in real time when neither ``--config`` nor
#: ``watchdog_s`` sets one, s. The simulated firmware shares the host's machine, so a
#: stall of the whole VM (40–150 ms seen on CI) silences host and "drives" alike and a 20 ms
#: watchdog would trip on it although no command was late in the host's own time. Real
#: drives get the configuration's value (20 ms by default); the watchdog itself is
#: tested in lockstep and with short timeouts.
SIM_REALTIME_WATCHDOG_S = 0.25


def sim_watchdog(cfg: HardwareConfig, opts: dict[str, Any]) -> HardwareConfig:
    """``cfg`` with :data:`SIM_REALTIME_WATCHDOG_S` unless the watchdog was given."""
    if opts.get("watchdog_s") is not None or cfg.source:
        return cfg
    return dataclasses.replace(cfg, watchdog_timeout_s=SIM_REALTIME_WATCHDOG_S)


class NoTracker(Tracker):
    """No camera: every read is STALE. For procedures that read only the drives and
    encoders (``paradapt home``), so that they run on a rig without stereo cameras."""

    def _read(self, t: float) -> tuple[Status, TrackerSample | None]:
        return Status.STALE, None


def hardware_tracker(cfg: HardwareConfig, cameras: bool = True) -> Any:
    """The stereo tracker of the robot's cameras (``hardware.cameras`` and
    ``hardware.calibration`` of ``--config``), checked before anything opens.

    Raises:
        HardwareConfigError: no calibration file configured, or a bad camera value.
    """
    if not cameras:
        return NoTracker()
    from hal.tracker_vision import camera_tracker_from_config

    if not cfg.cameras.get("calibration"):
        where = f"--config {cfg.source}" if cfg.source else "no --config was given"
        raise HardwareConfigError(
            "the robot's stereo tracker needs hardware.calibration (the file `paradapt "
            f"calibrate` writes) and hardware.cameras in the configuration ({where}); for a "
            "run without hardware use --interface virtual (CAN) or --port sim (serial)")
    try:
        return camera_tracker_from_config(cfg.cameras)
    except ValueError as exc:
        raise HardwareConfigError(f"hardware.cameras / hardware.calibration: {exc}") from None


def check_injection_times(schedule: list[tuple[str, float]], duration_s: float) -> None:
    """Refuse an injected fault that would fall after the run's end (it would never fire).

    Raises:
        HardwareConfigError: naming the fault and the allowed range.
    """
    for kind, t_s in schedule:
        if t_s >= duration_s:
            raise HardwareConfigError(f"--inject {kind}@{t_s:g}: {t_s:g} s is not within the "
                                      f"{duration_s:g} s run; allowed: [0, {duration_s:g}) s")


#: how long before each deadline the loop spins on the clock when it has its CPU to itself
#: (the lab PC's drives are separate hardware): an idle vCPU of this project's CI VM takes
#: up to several ms to wake, and a sleep until the deadline would start late
#: (``hardware.loop.spin_us`` overrides it), s
HARDWARE_SPIN_S = 2e-4
#: the same when simulated devices run at SCHED_FIFO on the loop's CPU (``--interface
#: virtual``, ``--port sim``), s. The CPU is then rarely idle when the deadline comes (the
#: devices answer the tick meanwhile), and every µs spun is real-time CPU the devices do
#: not get: with 200 µs the loop's spin, its work and the devices' together came near the
#: kernel's real-time budget (``sched_rt_runtime_us``: 950 ms of each second per CPU),
#: the kernel logged "RT throttling activated", and the devices went unserved for up to
#: ~50 ms — the plant then caught up at once and the run ended in a drift stop or tracked
#: at 2–20× the lockstep error. With 50 µs the same 10 s runs over ``can`` and ``cia402``
#: tracked within 1.2× of the sim backend (docs/figures/realtime.md)
SHARED_CPU_SPIN_S = 5e-5


def realtime_clock(period_s: float, rt: bool = True, cpu: int | None = None,
                   priority: int = 80, spin_s: float = HARDWARE_SPIN_S) -> Any:
    """The real-time clock of :mod:`hal.rt` (SCHED_FIFO at ``priority`` when ``rt``),
    spinning the last ``spin_s`` before each deadline."""
    from hal.rt import RealTimeClock

    return RealTimeClock(period_s, rt=rt, cpu=cpu, priority=priority, spin_s=spin_s)


def sim_firmware_cpu(cfg: HardwareConfig) -> int | None:
    """The one CPU an in-process simulated firmware shares with the control loop.

    ``hardware.loop.cpu`` when set, else the highest-numbered CPU this process may run
    on. Why one CPU: the simulated firmware thread and the loop share the GIL, and a
    GIL hand-over to a thread on another CPU waits for that CPU to wake. On this
    project's CI VM (haltpoll idle, ``guest_halt_poll_ns=0``) an idle vCPU takes up to
    several ms to wake, so a 1 kHz loop with the firmware thread on the other CPU
    missed 0.15–2.5 % of its periods; on one CPU the hand-over is a local context
    switch and the loop sits near the machine's own floor (docs/figures/realtime.md;
    ``paradapt bench --only loop``). None when affinity is not available on this
    platform.
    """
    if cfg.loop_cpu is not None:
        return cfg.loop_cpu
    try:
        return max(os.sched_getaffinity(0))
    except (AttributeError, OSError, ValueError):
        return None


def pin_calling_thread(cpu: int | None) -> set[int] | None:
    """Pin the calling thread (and the threads it starts afterwards) to ``cpu``;
    returns the affinity it had, for :func:`restore_affinity` (None: nothing changed)."""
    if cpu is None:
        return None
    try:
        before = os.sched_getaffinity(0)
        if before == {cpu}:
            return None
        os.sched_setaffinity(0, {cpu})
    except (AttributeError, OSError):
        return None
    return before


def restore_affinity(before: set[int] | None) -> None:
    """Undo :func:`pin_calling_thread` (no-op for None)."""
    if before is not None:
        try:
            os.sched_setaffinity(0, before)
        except OSError:
            pass


def clock_for(rig: Rig, period_s: float, rt: bool = True) -> Any:
    """The clock of a composed rig: :class:`hal.loop.LockstepClock` when its simulated
    firmware runs in lockstep (deterministic, for tests), else the real-time clock of
    :mod:`hal.rt` on the rig's loop CPU (``rig.info["loop_cpu"]``) at the configuration's
    priority, spinning ``hardware.loop.spin_us`` before each deadline (unset:
    :data:`SHARED_CPU_SPIN_S` when the rig's simulated devices share the loop's CPU,
    ``rig.info["sim_shares_loop_cpu"]``, else :data:`HARDWARE_SPIN_S`), with the bus
    stamping each tick with the time it is actually sent."""
    if rig.lockstep is not None:
        from hal.loop import LockstepClock

        return LockstepClock(rig, period_s)
    cfg = rig.info.get("config")
    cpu = rig.info.get("loop_cpu", getattr(cfg, "loop_cpu", None))
    spin_us = getattr(cfg, "loop_spin_us", None)
    if spin_us is not None:
        spin_s = float(spin_us) * 1e-6
    elif rig.info.get("sim_shares_loop_cpu"):
        spin_s = SHARED_CPU_SPIN_S
    else:
        spin_s = HARDWARE_SPIN_S
    clock = realtime_clock(period_s, rt, cpu=cpu if isinstance(cpu, int) else None,
                           priority=int(getattr(cfg, "loop_priority", 80)),
                           spin_s=min(spin_s, 0.5 * period_s))
    bus = rig.info.get("bus")
    if bus is not None and hasattr(bus, "time_source"):
        # ticks stamped when actually sent (DriveBus), once the clock runs
        bus.time_source = lambda: clock.now() if clock.running else None
    if bus is not None and hasattr(bus, "wait_sink"):
        # reads blocked on the drives' feedback are waits, not the host's work
        bus.wait_sink = clock.add_wait
    return clock


def finite_or(value: float, default: float) -> float:
    """``value`` when finite, else ``default`` (for recorded extremes)."""
    return value if math.isfinite(value) else default
