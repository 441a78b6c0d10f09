"""``paradapt home``: the homing procedure that sets the encoders' initial lengths.

Procedure (the robot's end-effector sits at the homing pose ``robot.home`` of the
configuration, e.g. on its homing support, cables slack or lightly taut):

1. configure the drives (watchdog, current limit, each acknowledged) and enable them
   at the holding pretension (``safety.hold``, clipped to the tension limits);
2. hold that pretension for ``--settle`` seconds with the supervisor active: stale or
   non-finite encoder feedback, drive fault bits, a drive leaving ENABLED or a link
   fault stop it (exit 3, the drives are disabled);
3. check the cables stood still (no actuator moved more than ``--tolerance``);
3b. the polarity and plausibility check (:mod:`paradapt.polarity`, ``startup.
   polarity_check``): a small tension step on each drive in turn, the measured cable
   length change checked for sign and size against the nominal model; a drive that
   fails it is named and nothing is latched (exit 3);
4. latch the counts: each actuator's count now *is* its configured home length
   (``robot.drives[i].home_length_m``, else the model's length at the homing pose);
   report them (and write them as JSON with ``--out``), then disable the drives.

``paradapt run`` homes the same way at activation (the counts latched by the first
feedback are taken as the home lengths), so a run must start at the homing pose.
Against the simulated firmware (``--backend can --interface virtual``, the default
without ``--config``, or ``--backend serial --port sim``) the plant starts at the pose.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

from paradapt.cli import EXIT_FAULT, EXIT_OK, ConfigError


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("home", help="homing: latch the encoders at the configured home lengths",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--backend", help="can | serial | cia402 (default: the config's hardware.backend, "
                   "else can)")
    p.add_argument("--config", metavar="FILE", help="hardware configuration YAML (deploy/)")
    p.add_argument("--interface", help="python-can interface (virtual: simulated firmware)")
    p.add_argument("--channel", help="CAN channel")
    p.add_argument("--port", help="serial port or URL ('sim': simulated firmware process)")
    p.add_argument("--can-log", metavar="FILE", help="--backend can: record every frame "
                   "(.blf, .asc or .log; as paradapt run --can-log)")
    p.add_argument("--robot", choices=["kamal", "diamond"], default=None)
    p.add_argument("--scenario", metavar="FILE", help="scenario YAML (robot, safety limits)")
    p.add_argument("--settle", type=float, default=0.5, metavar="S",
                   help="time to hold the pretension before latching, s (default 0.5)")
    p.add_argument("--tolerance", type=float, default=1e-3, metavar="M",
                   help="largest actuator motion while settling, m (default 0.001)")
    p.add_argument("--out", metavar="FILE", help="write the homing result as JSON")
    p.set_defaults(func=main)


def _options(args: argparse.Namespace, backend: str) -> dict[str, Any]:
    # homing reads the drives and encoders only: no stereo cameras or calibration needed
    opts: dict[str, Any] = {"cameras": False}
    for key in ("interface", "channel", "port", "config", "can_log"):
        val = getattr(args, key, None)
        if val is not None:
            opts[key] = val
    if opts.get("can_log") is not None and backend != "can":
        raise ConfigError(f"--can-log records CAN frames: it needs --backend can (the backend "
                          f"is {backend})")
    if backend == "can" and not opts.get("interface") and not opts.get("config"):
        opts["interface"] = "virtual"
    if backend == "cia402":
        if not opts.get("interface") and not opts.get("config"):
            opts["interface"] = "virtual"
        opts["fault_reset"] = True  # homing is where an operator resets a drive's fault
    return opts


def home(args: argparse.Namespace) -> tuple[int, dict[str, Any]]:
    """Run the procedure; returns (exit status, result)."""
    from hal.base import Status
    from hal.config import load_config
    from hal.errors import ConfigureError
    from paradapt.backends import open_hardware_rig
    from paradapt.experiment import build
    from paradapt.scenario import ScenarioError, load_scenario
    from paradapt.signals import describe, signum_of

    if not (0.0 < args.settle <= 60.0):
        raise ConfigError(f"--settle {args.settle} s outside (0, 60] s")
    if not (0.0 < args.tolerance <= 0.1):
        raise ConfigError(f"--tolerance {args.tolerance} m outside (0, 0.1] m")
    from paradapt.rundir import check_output_file

    check_output_file(args.out, "--out")
    try:
        backend = args.backend or (load_config(args.config).backend if args.config else "can")
        if backend not in ("can", "serial", "cia402"):
            raise ConfigError(f"--backend {backend!r}: homing needs drives with encoders; "
                              "allowed: can, serial, cia402")
        scn = load_scenario(robot=args.robot, path=args.scenario, backend=backend,
                            duration_s=args.settle)
        b = build(scn)
        rig, clock = open_hardware_rig(b, scn, _options(args, backend))
    except (ScenarioError, ValueError) as exc:
        raise ConfigError(str(exc)) from None
    sup = b.supervisor
    hold = np.asarray(sup.limit(sup.cfg.hold)[0])
    n = max(1, int(round(args.settle / b.period_s)))
    fault = ""
    first = last = None
    k = 0
    polarity_result: dict[str, Any] | None = None
    from paradapt import polarity

    pol_plan = (polarity.plan(b, hold) if polarity.enabled(
        scn.startup.get("polarity_check", "auto"), rig) else None)
    signum = 0
    try:
        try:
            rig.configure()
        except (ConfigureError, OSError) as exc:  # nothing was enabled: a refusal, exit 2
            raise ConfigError(f"cannot open the {backend} backend's devices: {exc}") from None
        realtime = bool(getattr(clock, "realtime", False))
        if realtime:
            clock.start()
        rig.activate()
        if not realtime:
            clock.start()
        while k < n and not fault:
            t = k * b.period_s
            st, enc = rig.encoders.read(t)
            fault = sup.check_encoders(st is Status.OK, enc.q if enc is not None else None)
            if not fault and st in (Status.ERROR, Status.FAULT):
                fault = f"encoders: {rig.encoders.fault or st.value}"
            if not fault and rig.drives.write(t, hold) is not Status.OK:
                fault = f"drives: {rig.drives.fault or 'write failed'}"
            fault = fault or sup.check_drives(rig.drives.status().fault_bits)
            if enc is not None and st is Status.OK:
                first = first or enc
                last = enc
            k += 1
            nk = clock.wait_next(k)
            if nk is not None and nk > k:
                k = nk
        if pol_plan is not None and not fault:
            # after the latch, from the rest on the homing support: the step lifts the
            # platform off it (the drives are disabled right after)
            report = polarity.check(b, rig, clock, pol_plan, k0=k)
            polarity_result = report.as_dict()
            fault = report.fault
            k = report.k_end
    except KeyboardInterrupt as exc:  # Ctrl-C, or SIGTERM/SIGHUP (paradapt.signals)
        fault = f"{describe(exc)}: drives disabled"
        signum = signum_of(exc)
    except ConfigError:
        raise
    except Exception as exc:  # noqa: BLE001 - reported, the drives are shut down below
        fault = f"{type(exc).__name__}: {exc}"
    finally:
        try:
            rig.shutdown()
        finally:
            stop = getattr(clock, "stop", None)
            if stop is not None:
                stop()
    result: dict[str, Any] = {"backend": backend, "settle_s": args.settle, "faults": []}
    if polarity_result is not None:
        result["polarity_check"] = polarity_result
    if signum:
        result["faults"].append(f"t={k * b.period_s:.3f} s: {fault}")
        return 128 + signum, result
    if not fault and (first is None or last is None):
        fault = "no encoder feedback while settling"
    if not fault:
        assert first is not None and last is not None  # checked just above
        motion = float(np.max(np.abs(np.asarray(last.q) - np.asarray(first.q))))
        result["motion_m"] = motion
        if motion > args.tolerance:
            fault = (f"the cables moved {motion * 1e3:.2f} mm while settling (tolerance "
                     f"{args.tolerance * 1e3:.2f} mm): is the end-effector at the homing pose?")
    if fault:
        result["faults"].append(f"t={k * b.period_s:.3f} s: {fault}")
        return EXIT_FAULT, result
    assert last is not None
    result["home_pose_m"] = [float(v) for v in b.x_home]
    result["drives"] = [{"node_id": i + 1, "count": int(c), "home_length_m": float(q)}
                        for i, (c, q) in enumerate(zip(last.counts, last.q, strict=True))]
    return EXIT_OK, result


def main(args: argparse.Namespace) -> int:
    status, result = home(args)
    if status == EXIT_OK:
        print(f"home: {result['backend']}, held {result['settle_s']:g} s, cables moved "
              f"{result['motion_m'] * 1e3:.3f} mm")
        for d in result["drives"]:
            print(f"  drive {d['node_id']}: count {d['count']} = {d['home_length_m']:.4f} m")
    else:
        print("home: FAULT " + "; ".join(result["faults"]), file=sys.stderr)
    if args.out:
        text = json.dumps(result, indent=2) + "\n"
        try:
            Path(args.out).write_text(text)
        except OSError as exc:  # the latched counts are printed above and here
            print(f"home: FAULT --out {args.out!r}: cannot write it ({exc.strerror or exc}); "
                  f"the result:\n{text}", file=sys.stderr)
            return EXIT_FAULT
    return status
