"""``paradapt bench``: run the benchmarks in ``benchmarks/`` and report their figures.

The command is this package's, registered under the ``paradapt.commands`` entry points
(:data:`paradapt.cli.COMMAND_GROUP`), so the application never imports its benchmarks.

Each module ``benchmarks/NAME.py`` with ``run(quick) -> dict`` contributes the
section NAME (or, with ``TOP_LEVEL = True``, its keys at the top level; a ``"_top"``
mapping in its result is also put at the top level: ``codec_us_per_tick``, ``bus``).
Figures are measurements on this machine, never pass/fail gates in tests.
"""

from __future__ import annotations

import argparse
import json
import os
import pkgutil
import platform
import sys
import time
from importlib import import_module
from pathlib import Path
from typing import Any

import benchmarks
from paradapt.cli import EXIT_FAILED, EXIT_OK, ConfigError


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("bench", help="run the benchmarks and write their figures as JSON",
                       description=__doc__)
    p.add_argument("--json", metavar="FILE", help="write the report to FILE")
    p.add_argument("--only", metavar="NAMES", help="comma-separated benchmark modules")
    p.add_argument("--quick", action="store_true", help="fewer repetitions (smoke test)")
    p.set_defaults(func=main)


def available() -> list[str]:
    return sorted(m.name for m in pkgutil.iter_modules(benchmarks.__path__)
                  if not m.name.startswith("_") and m.name != "command")


def main(args: argparse.Namespace) -> int:
    from paradapt.rundir import check_output_file

    check_output_file(args.json, "--json")
    names = available()
    if args.only:
        wanted = [n.strip() for n in args.only.split(",") if n.strip()]
        unknown = sorted(set(wanted) - set(names))
        if unknown:
            raise ConfigError(f"--only: unknown benchmark(s) {unknown}; available: {names}")
        names = wanted
    from benchmarks._reference import pure_python_reference_s

    report: dict[str, Any] = {"machine": {"python": sys.version.split()[0],
                                          "platform": platform.platform(),
                                          "date": time.strftime("%Y-%m-%d %H:%M:%S"),
                                          # 2 M additions in plain Python, s: divide
                                          # figures by it to compare machines
                                          "pure_python_reference_s": pure_python_reference_s(),
                                          "load_average": _load_average()}}
    status = EXIT_OK
    from paradapt.progress import bar

    pb = bar(len(names), "bench", unit="benchmark")
    for name in names:
        mod = import_module(f"benchmarks.{name}")
        if pb.disable:  # no terminal: a plain line per benchmark instead of the bar
            print(f"bench {name} ...", file=sys.stderr, flush=True)
        pb.set_description(f"bench {name}")
        try:
            res = mod.run(quick=args.quick)
        except Exception as exc:  # a broken benchmark is reported, the others still run
            res = {"error": f"{type(exc).__name__}: {exc}"}
            status = EXIT_FAILED
        top = res.pop("_top", None)
        if isinstance(top, dict):
            report.update(top)
        if getattr(mod, "TOP_LEVEL", False) and "error" not in res:
            report.update(res)
        else:
            report[name] = res
        pb.update(1)
    pb.close()
    text = json.dumps(report, indent=2)
    print(text)
    if args.json:
        try:
            Path(args.json).write_text(text + "\n")
        except OSError as exc:  # the report is printed above
            print(f"paradapt bench: FAULT --json {args.json!r}: cannot write it "
                  f"({exc.strerror or exc}); the report is printed above", file=sys.stderr)
            return 3
    return status


def _load_average() -> list[float] | None:
    """The 1/5/15-minute load averages when the run started (other work on the machine)."""
    try:
        return [round(v, 2) for v in os.getloadavg()]
    except (AttributeError, OSError):
        return None
