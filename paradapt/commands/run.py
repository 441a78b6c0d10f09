"""``paradapt run``: one experiment (default: Kamal-ol-molk, Theorem 1, sim backend, 20 s)."""

from __future__ import annotations

import argparse
import json
import sys
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from paradapt.cli import (
    EXIT_FAULT,
    EXIT_HANGUP,
    EXIT_INTERRUPTED,
    EXIT_OK,
    EXIT_TERMINATED,
    ConfigError,
)
from paradapt.commands._common import Progress, add_scenario_options, scenario_from_args
from paradapt.scenario import Scenario, ScenarioError


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("run", help="run one experiment and write summary, log and plots",
                       description=__doc__)
    add_scenario_options(p)
    p.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    p.add_argument("--interface", help="python-can interface for --backend can|cia402|odrive "
                   "(e.g. virtual)")
    p.add_argument("--channel", help="CAN channel for --backend can")
    p.add_argument("--bitrate", type=int, metavar="BIT_S",
                   help="CAN bitrate for --backend can, bit/s (the message set must fit: "
                   "1000000 for 3 drives at 1 kHz)")
    p.add_argument("--port", help="serial port or pyserial URL for --backend serial ('sim' "
                   "starts the simulated firmware on a pseudo-terminal)")
    p.add_argument("--config", metavar="FILE", help="hardware configuration YAML (deploy/); "
                   "its hardware.backend is used when --backend is not given")
    p.add_argument("--can-log", metavar="FILE", help="--backend can: record every frame sent "
                   "and received to FILE with python-can's writers (.blf, .asc or .log by "
                   "extension; see docs/guides/watching.md)")
    add_telemetry_options(p)
    add_bag_options(p)
    p.add_argument("--inject", action="append", metavar="KIND@SECONDS",
                   help="inject a fault into the simulated firmware or its link (testing the "
                   "safe stop): drop-feedback, corrupt-frame, garbage-bytes, bus-off, "
                   "drive-fault, encoder-jump, kill-firmware, camera-dropout, nan-measurement, estop")
    p.add_argument("--lockstep", action="store_true", default=None,
                   help="with --interface virtual: the simulated drives in lockstep with the loop "
                   "(deterministic for a seed, faster than real time) instead of real time")
    p.add_argument("--fault-reset", action="store_true", default=None,
                   help="--backend cia402|odrive: reset a drive found in fault at activation "
                   "(ODrive: Clear_Errors at configure; never done silently otherwise)")
    p.set_defaults(func=main)


def add_telemetry_options(p: argparse.ArgumentParser) -> None:
    """--live, --live-rate, --live-wait, --no-mcap, --mcap-decimation, --image-decimation."""
    p.add_argument("--live", metavar="[HOST:]PORT", help="serve the run's channels over the "
                   "Foxglove WebSocket protocol (host default 127.0.0.1: this machine only; "
                   "see docs/guides/watching.md before binding a lab network address)")
    p.add_argument("--live-rate", type=float, default=50.0, metavar="HZ",
                   help="live messages per channel per second of run time (default 50)")
    p.add_argument("--live-wait", type=float, default=0.0, metavar="S",
                   help="wait up to S seconds for a viewer to subscribe before starting")
    p.add_argument("--no-mcap", action="store_true", help="do not write run.mcap")
    p.add_argument("--mcap-decimation", type=int, default=10, metavar="N",
                   help="write every N-th cycle to run.mcap (default 10: 100 Hz at 1 kHz; "
                   "log.csv keeps every cycle)")
    p.add_argument("--image-decimation", type=int, default=10, metavar="N",
                   help="--tracker vision: record every N-th camera pair (default 10)")


def add_bag_options(p: argparse.ArgumentParser) -> None:
    """--bag DIR, --bag-decimation N (the run as a ROS 2 bag: :mod:`paradapt.rosbag`)."""
    p.add_argument("--bag", metavar="DIR", help="also write the run as a ROS 2 bag (rosbag2, MCAP, "
                   "standard message types) to DIR, which must not exist; needs the 'rosbag' "
                   "extra (replay: ros2 bag play DIR)")
    p.add_argument("--bag-decimation", type=int, default=1, metavar="N",
                   help="--bag: every N-th cycle (default 1: every cycle)")


def check_bag_options(args: argparse.Namespace) -> None:
    """Refuse a --bag that cannot be written, before anything runs (ConfigError)."""
    bag = getattr(args, "bag", None)
    dec = getattr(args, "bag_decimation", 1)
    if dec < 1:
        raise ConfigError(f"--bag-decimation {dec}: allowed >= 1")
    if bag is None:
        return
    if Path(bag).exists():
        raise ConfigError(f"--bag {bag!r} exists; allowed: a directory that does not exist yet "
                          "(rosbag2 writes a new one)")
    if not Path(bag).absolute().parent.is_dir():
        raise ConfigError(f"--bag {bag!r}: its parent directory does not exist")
    try:
        import rosbags.rosbag2  # noqa: F401
    except ImportError:
        raise ConfigError("--bag needs the optional 'rosbags' package: pip install "
                          "'paradapt[rosbag]'") from None


def telemetry_options(args: argparse.Namespace) -> dict[str, Any]:
    """The ``telemetry`` argument of :func:`paradapt.experiment.run_built` from ``args``
    (checked: values out of range raise ConfigError)."""
    dec = getattr(args, "mcap_decimation", 10)
    if dec < 1:
        raise ConfigError(f"--mcap-decimation {dec}: allowed >= 1")
    img = getattr(args, "image_decimation", 10)
    if img < 1:
        raise ConfigError(f"--image-decimation {img}: allowed >= 1")
    rate = getattr(args, "live_rate", 50.0)
    if not 0.1 <= rate <= 1000.0:
        raise ConfigError(f"--live-rate {rate:g}: allowed [0.1, 1000] Hz")
    wait = getattr(args, "live_wait", 0.0)
    if not 0.0 <= wait <= 3600.0:
        raise ConfigError(f"--live-wait {wait:g}: allowed [0, 3600] s")
    opts: dict[str, Any] = {"mcap": not getattr(args, "no_mcap", False),
                            "mcap_decimation": dec, "live_rate_hz": rate,
                            "image_decimation": img}
    if getattr(args, "live", None):
        from paradapt.telemetry import parse_live

        try:
            parse_live(args.live)
        except ValueError as exc:
            raise ConfigError(str(exc)) from None
        opts["live"] = args.live
        opts["live_wait_s"] = wait
    return opts


def backend_options(args: argparse.Namespace) -> dict[str, Any]:
    opts = {}
    for key in ("interface", "channel", "bitrate", "port", "config", "inject", "can_log"):
        val = getattr(args, key, None)
        if val is not None:
            opts[key] = val
    for key in ("lockstep", "fault_reset"):  # simulated drives in lockstep; cia402 fault reset
        if getattr(args, key, None) is not None:
            opts[key] = getattr(args, key)
    return opts


#: which backends each hardware option belongs to ("cia402": the CiA 402 backend, on CAN)
_OPTION_BACKENDS = {"interface": ("can", "cia402", "odrive"), "channel": ("can", "cia402", "odrive"),
                    "bitrate": ("can", "cia402", "odrive"), "port": ("serial",)}


@dataclass
class Prepared:
    """A run checked in full and built, before anything is created or opened."""

    scenario: Scenario
    built: Any
    options: dict[str, Any]
    out: Path | None
    suffix: str


def prepare(args: argparse.Namespace, **extra: Any) -> Prepared:
    """Check every option, the scenario, the hardware file, the output directory and the
    controller/backend combination, and build the run — creating nothing.

    Raises:
        ConfigError: the first problem found (the message names the flag, key or file).
    """
    from paradapt.signals import held

    with held():
        from paradapt.experiment import build
        from paradapt.rundir import check_out
    if getattr(args, "config", None):
        from hal.config import HardwareConfigError, load_config

        try:  # the file is validated whatever the backend
            cfg = load_config(args.config)
        except HardwareConfigError as exc:
            raise ConfigError(str(exc)) from None
        if args.backend is None:
            args.backend = cfg.backend
    opts = backend_options(args)
    if args.backend:
        with held():
            from paradapt.backends import precheck
        try:  # the backend's own refusals first: a described robot's scenario takes seconds
            precheck(getattr(args, "robot", None), args.backend, opts)
        except ValueError as exc:
            raise ConfigError(str(exc)) from None
    scn = scenario_from_args(args, **extra)
    if getattr(args, "config", None):
        scn = _with_drive_trains(scn, cfg, args.config)
    if scn.backend != "sim" and opts.get("inject"):
        from paradapt.backends import precheck

        try:  # the injection times, now that the duration is known (before the build)
            precheck(None, scn.backend, opts, scn.duration_s)
        except ValueError as exc:
            raise ConfigError(str(exc)) from None
    if opts.get("config") and scn.backend == "sim":
        raise ConfigError(f"--config {args.config!r} is a hardware configuration, and backend sim "
                          "uses none; give --backend can|serial, or leave --config out")
    for key, backends in _OPTION_BACKENDS.items():
        if key in opts and scn.backend not in backends:
            raise ConfigError(f"--{key} is an option of --backend {' / '.join(backends)}; this "
                              f"run's backend is {scn.backend}")
    if opts.get("can_log") is not None and scn.backend != "can":
        raise ConfigError(f"--can-log records CAN frames: it needs --backend can (the backend is "
                          f"{scn.backend})")
    if opts.get("can_log") is not None:
        from paradapt.inputs import InputError, check_output_file

        try:
            check_output_file(opts["can_log"], "--can-log")
        except InputError as exc:
            raise ConfigError(str(exc)) from None
    telemetry_options(args)  # checked now, before anything is created
    check_bag_options(args)
    try:
        b = build(scn)
    except (ScenarioError, ValueError) as exc:
        raise ConfigError(str(exc)) from None
    if b.law.uses_velocity and scn.backend != "sim":
        raise ConfigError(f"--controller {scn.controller} needs a velocity sensor, which backend "
                          f"{scn.backend} does not have; allowed here: theorem1, nominal, pd "
                          "(remark1 runs on --backend sim)")
    out = Path(args.out) if args.out else None
    if out is not None:
        check_out(out, bool(getattr(args, "overwrite", False)))
    else:  # runs/ holds earlier runs; it must only be a writable directory
        from paradapt.rundir import DEFAULT_PARENT

        check_out(DEFAULT_PARENT, overwrite=True, flag="the runs directory")
    return Prepared(scn, b, opts, out, f"-{run_name(scn.robot, b.robot)}-{scn.controller}")


#: a hardware file's drive-train keys (hal.config.DRIVE_TRAIN_KEYS) -> the friction
#: section's nominal values they give, per actuator
_DRIVE_TRAIN_NOMINALS = {"friction_coulomb_n": "coulomb_nominal",
                         "friction_viscous_n_s_per_m": "viscous_nominal",
                         "reflected_inertia_kg": "inertia_nominal"}


def _with_drive_trains(scn: Any, cfg: Any, path: str) -> Any:
    """The scenario with the friction terms' nominal values of the hardware file's drives
    (``robot.drives[i].friction_coulomb_n`` …, identified on the robot): each actuator's
    estimate starts at its own drive's value and its box is centred there. A value the
    scenario (or ``--set``) also gives is refused as given twice."""
    import dataclasses

    from paradapt import friction as fr

    given = {key: [dict(d.drive_train)[key] for d in cfg.drives]
             for key in _DRIVE_TRAIN_NOMINALS if all(key in dict(d.drive_train) for d in cfg.drives)}
    if not given:
        return scn
    sec = dict(scn.friction)
    for key, vals in given.items():
        name = _DRIVE_TRAIN_NOMINALS[key]
        if sec[name] != fr.DEFAULTS[name]:
            raise ConfigError(f"friction.{name}={sec[name]!r} is given by the scenario and by "
                              f"{path}'s robot.drives[].{key}; allowed: one of the two")
        sec[name] = vals
    return dataclasses.replace(scn, friction=sec)


def run_name(robot: str, model: Any = None) -> str:
    """The robot's part of a default run-directory name: a registered robot's name, or a
    described robot's ``name`` (its file's stem without one), reduced to letters, digits,
    ``.``, ``_`` and ``-`` (never a path)."""
    import re

    name = robot
    if robot.lower().endswith((".yaml", ".yml")):
        name = str(getattr(getattr(model, "desc", None), "name", "") or Path(robot).stem)
    return re.sub(r"[^A-Za-z0-9._-]+", "_", name)[:64].strip("._") or "robot"


def open_rig(p: Prepared) -> tuple[Any, Any]:
    """(rig, clock) of a prepared run: devices built, nothing opened yet (that is
    ``configure``'s job). None, None for the default lockstep sim."""
    scn = p.scenario
    if scn.backend != "sim" or scn.tracker != "ideal" or p.options:
        from paradapt.signals import held

        try:
            with held():  # imports python-can / pyserial / OpenCV, builds, opens nothing
                from paradapt.backends import open_for_scenario

                return open_for_scenario(p.built, scn, p.options)
        except ValueError as exc:
            raise ConfigError(str(exc)) from None
    return None, None


def execute(args: argparse.Namespace, label: str = "", prepared: Prepared | None = None,
            progress: Any = None, **extra: Any) -> tuple[int, dict]:
    """Run the scenario of ``args``; returns (exit status, summary). ``progress``: the
    loop's progress callable (with ``done()``) instead of the status line.

    Everything is checked first (:func:`prepare`); then the run directory is claimed
    (:mod:`paradapt.rundir`), the devices opened and the loop run. A refusal at any step
    up to opening the devices leaves nothing behind; a signal at any step after the claim
    leaves a summary with the reason.
    """
    from paradapt.signals import deferred, held, raise_pending, signum_of

    with held():  # the imports whole (see paradapt.signals.held)
        from hal.loop import terminate_gracefully
        from paradapt.experiment import CannotOpen, OutputError, interrupted_summary, run_built
        from paradapt.rundir import claim
    p = prepared or prepare(args, **extra)
    b, scn = p.built, p.scenario
    rig = clock = None
    rd = None
    prog = progress or Progress(scn.duration_s, b.robot.task_unit, args.quiet, label)
    with terminate_gracefully():  # SIGTERM/SIGHUP: the same safe stop as Ctrl-C
        try:
            rig, clock = open_rig(p)
            with deferred() as got:  # a claim is made whole or not at all
                rd = claim(p.out, bool(getattr(args, "overwrite", False)), p.suffix)
            raise_pending(got)
            for note in rd.notes:
                print(f"paradapt run: {note}", file=sys.stderr)
            summary = run_built(b, rd.path, progress=prog, rig=rig, clock=clock,
                                telemetry=telemetry_options(args))
        except KeyboardInterrupt as exc:
            with deferred():
                if rig is not None:
                    rig.shutdown()
                if rd is None:
                    raise  # nothing was created: the CLI says so and exits 128 + n
                if not (rd.path / "summary.json").exists():
                    summary = interrupted_summary(b, exc, "start-up", 0.0)
                    text = json.dumps(summary, indent=2) + "\n"
                    try:
                        (rd.path / "summary.json").write_text(text)
                    except OSError:
                        print(text)  # the disk is full: the summary goes to stdout
                else:
                    summary = json.loads((rd.path / "summary.json").read_text())
                rd.release()
            prog.done()
            print(f"paradapt run: {'; '.join(summary['faults']) or 'stopped by a signal'}; "
                  f"outputs in {rd.path}", file=sys.stderr)
            return 128 + signum_of(exc), summary | {"_out": str(rd.path)}
        except CannotOpen as exc:
            if rd is not None:
                rd.discard()
            raise ConfigError(str(exc)) from None
        except OutputError as exc:
            if rd is not None:
                rd.release()
            print(f"paradapt run: FAULT {exc}", file=sys.stderr)
            if exc.rescued is not None:
                print(f"paradapt run: the summary was written to {exc.rescued} instead",
                      file=sys.stderr)
            else:
                print(json.dumps(exc.summary, indent=2))
            return EXIT_FAULT, exc.summary | {"_out": str(rd.path if rd else "")}
        except BaseException as exc:
            if rig is not None:
                rig.shutdown()
            if rd is not None:
                # a refusal found only now leaves nothing; a crash keeps what it wrote
                if isinstance(exc, ConfigError | ScenarioError):
                    rd.discard()
                else:
                    rd.release()
            if isinstance(exc, ScenarioError):  # found on opening (e.g. a --live port taken)
                raise ConfigError(str(exc)) from None
            raise
    out = rd.path
    prog.done()
    try:
        if not getattr(args, "no_plots", False):
            from hal.runlog import read_log
            from paradapt.plots import plot_run  # matplotlib only when plots are drawn

            lim = (float(b.law.effort.limit_lo[0]), float(b.law.effort.limit_hi[0]))
            with warnings.catch_warnings():  # numpy warns on a log with no rows
                warnings.simplefilter("ignore", UserWarning)
                rows = read_log(out / "log.csv")
            if len(rows["t_s"]):  # a run stopped before its first cycle has nothing to plot
                plot_run(b.robot, rows, summary, out, lim)
    except KeyboardInterrupt as exc:  # the run and its summary are complete: no plots
        print(f"paradapt run: {'interrupted' if signum_of(exc) == 2 else 'terminated'} while "
              f"plotting: plots skipped; outputs in {out}", file=sys.stderr)
        return 128 + signum_of(exc), summary | {"_out": str(out)}
    except OSError as exc:
        summary["faults"].append(f"output: plots not written ({exc.strerror or exc})")
        print(f"paradapt run: FAULT plots not written to {out}: {exc.strerror or exc}",
              file=sys.stderr)
        return EXIT_FAULT, summary | {"_out": str(out)}
    finally:
        rd.release()
    if getattr(args, "bag", None):
        from paradapt.rosbag import BagError, write_bag

        try:
            rep = write_bag(out, args.bag, getattr(args, "bag_decimation", 1))
            if not args.quiet:
                print(f"paradapt run: ROS 2 bag in {rep.path} ({sum(c for _, c in rep.topics.values())} "
                      f"messages on {len(rep.topics)} topics); replay: ros2 bag play {rep.path}",
                      file=sys.stderr)
        except (BagError, OSError) as exc:
            summary["faults"].append(f"output: bag not written ({exc})")
            print(f"paradapt run: FAULT bag not written to {args.bag}: {exc}", file=sys.stderr)
            return EXIT_FAULT, summary | {"_out": str(out)}
    status = EXIT_OK
    if summary["faults"]:
        status = EXIT_FAULT
        for f in summary["faults"]:
            if "Ctrl-C" in f:
                status = EXIT_INTERRUPTED
            elif "terminated (SIGTERM)" in f:
                status = EXIT_TERMINATED
            elif "terminated (SIGHUP)" in f:
                status = EXIT_HANGUP
    # described robots: how many leading task axes are positions (printed in mm)
    args.position_axes = getattr(b.robot, "d", None)
    return status, summary | {"_out": str(out)}


def main(args: argparse.Namespace) -> int:
    status, summary = execute(args)
    out = summary.pop("_out")
    npos = getattr(args, "position_axes", None)  # described robots: mm, then deg
    k, u = (1e3, "mm") if summary["robot"] == "kamal" else (57.29577951308232, "deg")
    fmt = lambda v: "[" + ", ".join(f"{k * x:.3f}" for x in v) + f"] {u}"  # noqa: E731
    if npos is not None:
        def fmt(v: list[float]) -> str:
            text = "[" + ", ".join(f"{1e3 * x:.3f}" for x in v[:npos]) + "] mm"
            if len(v) > npos:
                text += ", [" + ", ".join(f"{57.29577951308232 * x:.3f}" for x in v[npos:]) + "] deg"
            return text
    print(f"run: {summary['robot']} / {summary['controller']} / {summary['backend']}, "
          f"{summary['duration_s']:g} s at {summary['rate_hz']:g} Hz, seed {summary['seed']}")
    window = min(5.0, float(summary["duration_s"]))
    print(f"  steady-state RMS error {fmt(summary['steady_rms_error'])}, "
          f"max {fmt(summary['steady_max_error'])} (last {window:g} s)")
    print(f"  RMS {fmt(summary['rms_error'])}, peak {fmt(summary['max_error'])}")
    print(f"  efforts [{min(summary['tension_min_n'], default=0):.2f}, "
          f"{max(summary['tension_max_n'], default=0):.2f}], saturations {summary['saturations']}")
    loop, bus = summary.get("loop"), summary.get("bus")
    if loop and bus:
        late = ("" if loop["late_p99_s"] is None else
                f", late p99 {loop['late_p99_s'] * 1e6:.0f} µs, max {loop['late_max_s'] * 1e3:.2f} ms")
        print(f"  loop {loop['cycles']} cycles at {loop['rate_hz']:g} Hz, {loop['overruns']} overruns"
              f"{late}, X between frames: {loop['estimate_between_frames']}; bus "
              f"{bus['frames_sent']} frames sent, {bus['frames_received']} received, "
              f"{bus['errors']} errors")
    est = summary["estimates"]
    if len(est) <= 6:
        print(f"  estimates {json.dumps({a: round(b, 6) for a, b in est.items()})}"
              f" (true {json.dumps(summary['true_parameters'])})")
    else:
        names = list(est)[:3]
        print(f"  {len(est)} estimates (see summary.json), e.g. "
              + ", ".join(f"{n} {est[n]:.6g} (true {summary['true_parameters'][n]:.6g})"
                          for n in names))
    print(f"  stability conditions: {summary['stability_conditions']['summary']}")
    if summary["faults"]:
        print("  FAULTS: " + "; ".join(summary["faults"]), file=sys.stderr)
    print(f"  wall time {summary['wall_time_s']:.2f} s; outputs in {out}")
    return status
