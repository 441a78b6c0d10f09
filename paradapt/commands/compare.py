"""``paradapt compare``: Theorem 1, Remark 1 and the non-adaptive law on one scenario and seed.

Prints a markdown table (RMS, ITAE, max, steady-state RMS per axis, effort range)
and writes overlaid plots plus each run's own outputs under the output directory.
"""

from __future__ import annotations

import argparse
import copy
import json
from pathlib import Path

from paradapt.cli import EXIT_FAULT, EXIT_OK
from paradapt.commands._common import add_scenario_options, out_dir, scenario_from_args

CONTROLLERS = ("theorem1", "remark1", "nominal")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("compare", help="compare theorem1, remark1 and nominal on one scenario",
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


def main(args: argparse.Namespace) -> int:
    from hal.runlog import read_log
    from paradapt.commands.run import execute
    from paradapt.experiment import build
    from paradapt.plots import plot_overlay

    base = out_dir(args, "-compare")
    rows: dict[str, dict] = {}
    logs = {}
    status = EXIT_OK
    last_summary = None
    sub = args
    names = [c.strip() for c in args.controllers.split(",") if c.strip()]
    from paradapt.progress import RunBar, bar

    duration = float(scenario_from_args(args).duration_s)
    pb = bar(duration * len(names), "compare", unit="s", quiet=args.quiet)
    for name in names:
        sub = copy.copy(args)
        sub.controller = name
        sub.out = str(base / name)
        sub.no_plots = True
        done = pb.n
        run_bar = RunBar(pb, f"compare {name}") if not pb.disable else None
        st, summary = execute(sub, label=f"{name:9s} ", progress=run_bar)
        pb.update(done + duration - pb.n)
        if st == EXIT_FAULT:
            status = EXIT_FAULT
        rows[name] = summary
        logs[name] = read_log(Path(summary["_out"]) / "log.csv")
        last_summary = summary
    pb.close()
    md = table(rows, last_summary["robot"])  # type: ignore[index]
    print(md)
    (base / "table.md").write_text(md + "\n")
    (base / "summaries.json").write_text(json.dumps(
        {k: {kk: vv for kk, vv in v.items() if kk != "_out"} for k, v in rows.items()},
        indent=2) + "\n")
    if args.markdown:
        Path(args.markdown).write_text(md + "\n")
    if not args.no_plots:
        b = build(scenario_from_args(sub))  # the robot and the limits, for the plots
        lim = (float(b.law.effort.limit_lo[0]), float(b.law.effort.limit_hi[0]))
        plot_overlay(b.robot, logs, last_summary, base, lim)  # type: ignore[arg-type]
    print(f"\noutputs in {base}")
    return status
