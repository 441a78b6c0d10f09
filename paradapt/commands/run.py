"""``paradapt run``: one experiment (default: Kamal-ol-molk, Theorem 1, sim backend, 20 s)."""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from paradapt.cli import (
    EXIT_FAULT,
    EXIT_HANGUP,
    EXIT_INTERRUPTED,
    EXIT_OK,
    EXIT_TERMINATED,
    ConfigError,
)
from paradapt.commands._common import Progress, add_scenario_options, out_dir, scenario_from_args
from paradapt.scenario import ScenarioError


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("run", help="run one experiment and write summary, log and plots",
                       description=__doc__)
    add_scenario_options(p)
    p.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    p.add_argument("--interface", help="python-can interface for --backend can (e.g. virtual)")
    p.add_argument("--channel", help="CAN channel for --backend can")
    p.add_argument("--bitrate", type=int, metavar="BIT_S",
                   help="CAN bitrate for --backend can, bit/s (the message set must fit: "
                   "1000000 for 3 drives at 1 kHz)")
    p.add_argument("--port", help="serial port or pyserial URL for --backend serial ('sim' "
                   "starts the simulated firmware on a pseudo-terminal)")
    p.add_argument("--config", metavar="FILE", help="hardware configuration YAML (deploy/); "
                   "its hardware.backend is used when --backend is not given")
    p.add_argument("--inject", action="append", metavar="KIND@SECONDS",
                   help="inject a fault into the simulated firmware or its link (testing the "
                   "safe stop): drop-feedback, corrupt-frame, garbage-bytes, bus-off, "
                   "drive-fault, encoder-jump, kill-firmware, camera-dropout, nan-measurement, estop")
    p.set_defaults(func=main)


def backend_options(args: argparse.Namespace) -> dict[str, Any]:
    opts = {}
    for key in ("interface", "channel", "bitrate", "port", "config", "inject"):
        val = getattr(args, key, None)
        if val is not None:
            opts[key] = val
    return opts


def execute(args: argparse.Namespace, label: str = "", **extra: Any) -> tuple[int, dict]:
    """Run the scenario of ``args``; returns (exit status, summary)."""
    from paradapt.experiment import build, run_built

    if getattr(args, "config", None) and args.backend is None:
        from hal.config import HardwareConfigError, load_config

        try:
            args.backend = load_config(args.config).backend
        except (HardwareConfigError, OSError) as exc:
            raise ConfigError(str(exc)) from None
    scn = scenario_from_args(args, **extra)
    out = out_dir(args, f"-{scn.robot}-{scn.controller}" if not args.out else "")
    try:
        b = build(scn)
    except (ScenarioError, ValueError) as exc:
        raise ConfigError(str(exc)) from None
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"--out {str(out)!r}: cannot create the output directory "
                          f"({exc.strerror})") from None
    rig = None
    opts = backend_options(args)
    if scn.backend != "sim" or scn.tracker != "ideal" or opts:
        from paradapt.backends import open_for_scenario

        try:
            rig, clock = open_for_scenario(b, scn, opts)
        except ValueError as exc:
            raise ConfigError(str(exc)) from None
    else:
        clock = None
    from hal.loop import terminate_gracefully

    prog = Progress(scn.duration_s, b.robot.task_unit, args.quiet, label)
    with terminate_gracefully():  # SIGTERM/SIGHUP: the same safe stop as Ctrl-C
        summary = run_built(b, out, progress=prog, rig=rig, clock=clock)
    prog.done()
    if not getattr(args, "no_plots", False):
        from hal.runlog import read_log
        from paradapt.plots import plot_run  # matplotlib only when plots are drawn

        lim = (float(b.law.effort.limit_lo[0]), float(b.law.effort.limit_hi[0]))
        plot_run(b.robot, read_log(out / "log.csv"), summary, out, lim)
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
    return status, summary | {"_out": str(out)}


def main(args: argparse.Namespace) -> int:
    status, summary = execute(args)
    out = summary.pop("_out")
    k, u = (1e3, "mm") if summary["robot"] == "kamal" else (57.29577951308232, "deg")
    fmt = lambda v: "[" + ", ".join(f"{k * x:.3f}" for x in v) + f"] {u}"  # noqa: E731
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
