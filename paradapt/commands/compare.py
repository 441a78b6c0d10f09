"""``paradapt compare``: Theorem 1 (without and with its friction terms), Remark 1 and the
non-adaptive law on one scenario and seed.

Prints a markdown table (RMS, ITAE, max, steady-state RMS per axis, effort range)
and writes overlaid plots plus each run's own outputs under the output directory.
"""

from __future__ import annotations

import argparse
import copy
import json
import sys
from pathlib import Path

from paradapt.cli import EXIT_FAULT, EXIT_OK, ConfigError
from paradapt.commands._common import add_scenario_options

#: the default list: ``theorem1_friction`` is Theorem 1 with the scenario's ``friction``
#: terms (docs/paper/friction.md)
CONTROLLERS = ("theorem1", "theorem1_friction", "remark1", "nominal")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("compare", help="compare theorem1 (without and with its friction terms), "
                       "remark1 and nominal on one scenario",
                       description=__doc__)
    add_scenario_options(p, controller=False)
    p.add_argument("--controllers", default=",".join(CONTROLLERS),
                   help="comma-separated controllers (default: %(default)s)")
    p.add_argument("--markdown", metavar="FILE", help="also write the table to FILE")
    p.add_argument("--no-plots", action="store_true", help="skip the overlaid PNG plots")
    p.set_defaults(func=main)


def table(rows: dict[str, dict], robot: str) -> str:
    """The markdown comparison table (mm for Kamal-ol-molk; rad and deg for ARAS-Diamond)."""
    if robot == "kamal":
        k, u, e = 1e3, "mm", "N"
        head = (f"| controller | RMS x, y [{u}] | ITAE x, y [{u}·s²] | max x, y [{u}] | "
                f"steady RMS x, y [{u}] | tension range [{e}] |")
    else:
        k, u, e = 1.0, "rad", "N·m"
        head = (f"| controller | RMS φ, γ [{u}] (deg) | ITAE φ, γ [{u}·s²] | max φ, γ [{u}] | "
                f"steady RMS φ, γ [{u}] (deg) | torque range [{e}] |")
    lines = [head, "|---|---|---|---|---|---|"]
    deg = 57.29577951308232
    for name, s in rows.items():
        def f(v: list[float], prec: int = 3, with_deg: bool = False) -> str:
            txt = ", ".join(f"{k * x:.{prec}g}" if robot != "kamal" else f"{k * x:.{prec}f}"
                            for x in v)
            if with_deg and robot != "kamal":
                txt += " (" + ", ".join(f"{deg * x:.3g}" for x in v) + ")"
            return txt
        lo = min(s["tension_min_n"], default=float("nan"))
        hi = max(s["tension_max_n"], default=float("nan"))
        fault = " (fault)" if s["faults"] else ""
        lines.append(f"| {name}{fault} | {f(s['rms_error'], 3, True)} | {f(s['itae'], 3)} | "
                     f"{f(s['max_error'])} | {f(s['steady_rms_error'], 3, True)} | "
                     f"[{lo:.2f}, {hi:.2f}] |")
    return "\n".join(lines)


def controller_list(text: str) -> list[str]:
    """The ``--controllers`` list, refused when empty, with an empty, unknown or repeated entry."""
    from control.laws import LAWS

    names = [c.strip() for c in text.split(",")]
    if not text.strip() or any(not n for n in names):
        raise ConfigError(f"--controllers {text!r}: an empty entry; give a comma-separated list "
                          f"of {', '.join(LAWS)}")
    unknown = [n for n in names if n not in LAWS]
    if unknown:
        raise ConfigError(f"--controllers: unknown controller(s) {unknown}; allowed: "
                          f"{', '.join(LAWS)}")
    repeated = sorted({n for n in names if names.count(n) > 1})
    if repeated:
        raise ConfigError(f"--controllers: {repeated} given more than once")
    return names


def main(args: argparse.Namespace) -> int:
    from hal.runlog import read_log
    from paradapt.commands.run import execute, open_rig, prepare
    from paradapt.experiment import rescue
    from paradapt.plots import plot_overlay
    from paradapt.rundir import check_out, check_output_file, claim

    names = controller_list(args.controllers)
    check_output_file(args.markdown, "--markdown")
    base_arg = Path(args.out) if args.out else None
    if base_arg is not None:
        check_out(base_arg, bool(args.overwrite))
    prepared = {}
    for name in names:  # every run checked before the first one starts
        sub = copy.copy(args)
        sub.controller = name
        sub.out = str((base_arg or Path("runs") / "_") / name)
        sub.overwrite = False
        sub.no_plots = True
        prepared[name] = (sub, prepare(sub))
        rig, _ = open_rig(prepared[name][1])  # the backend's options too (builds, opens nothing)
        if rig is not None:
            rig.shutdown()
    rd = claim(base_arg, bool(args.overwrite), "-compare")
    base = rd.path
    rows: dict[str, dict] = {}
    logs = {}
    status = EXIT_OK
    last_summary = None
    from paradapt.progress import RunBar, bar

    duration = float(next(iter(prepared.values()))[1].scenario.duration_s)
    pb = bar(duration * len(prepared), "compare", unit="s", quiet=args.quiet)
    try:
        for name, (sub, p) in prepared.items():
            sub.out = str(base / name)
            p.out = base / name
            done = pb.n
            run_bar = RunBar(pb, f"compare {name}") if not pb.disable else None
            try:
                st, summary = execute(sub, label=f"{name:9s} ", prepared=p, progress=run_bar)
            except ConfigError:  # found only when opening (hardware absent): leave nothing
                rd.discard()
                raise
            pb.update(done + duration - pb.n)
            if st == EXIT_FAULT:
                status = EXIT_FAULT
            elif st >= 128:  # a signal: the runs so far are kept, the rest not started
                return st
            rows[name] = summary
            logs[name] = read_log(Path(summary["_out"]) / "log.csv")
            last_summary = summary
        md = table(rows, last_summary["robot"])  # type: ignore[index]
        print(md)
        failed = []
        outputs = [(base / "table.md", md + "\n"),
                   (base / "summaries.json", json.dumps(
                       {k: {kk: vv for kk, vv in v.items() if kk != "_out"}
                        for k, v in rows.items()}, indent=2) + "\n")]
        if args.markdown:
            outputs.append((Path(args.markdown), md + "\n"))
        for path, text in outputs:
            try:
                path.write_text(text)
            except OSError as exc:
                failed.append(path)
                where = rescue(path.name, text)
                print(f"paradapt compare: FAULT cannot write {path} ({exc.strerror or exc})"
                      + (f"; written to {where} instead" if where else "; printed above"),
                      file=sys.stderr)
        if failed:
            return EXIT_FAULT
        if not args.no_plots:
            sub, p = prepared[names[-1]]
            b = p.built  # the robot and the limits, for the plots
            lim = (float(b.law.effort.limit_lo[0]), float(b.law.effort.limit_hi[0]))
            plot_overlay(b.robot, logs, last_summary, base, lim)  # type: ignore[arg-type]
    finally:
        pb.close()
        rd.release()
    print(f"\noutputs in {base}")
    return status
