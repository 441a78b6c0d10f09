"""``paradapt plot RUN_DIR``: rebuild a run's figures from its files alone.

Reads ``log.csv`` and ``scenario.yaml`` (``summary.json`` when present) of a run
directory, or of each controller's sub-directory of a ``paradapt compare`` directory,
and writes ``error``, ``path``, ``efforts`` and ``estimates`` in PNG, SVG or PDF. A run
that was killed (no summary) or copied from the lab PC plots the same way.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from paradapt.cli import EXIT_OK, ConfigError

#: the formats of :data:`paradapt.plots.FORMATS` (not imported: matplotlib loads only
#: when a figure is made)
FORMATS = ("png", "svg", "pdf")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("plot", help="rebuild a run's figures from its directory",
                       description=__doc__)
    p.add_argument("run_dir", metavar="RUN_DIR", help="a run directory (or a compare directory)")
    p.add_argument("--format", dest="fmt", choices=FORMATS, default="png",
                   help="figure file format (default: %(default)s)")
    p.add_argument("--out", metavar="DIR", help="where to write the figures (default: RUN_DIR)")
    p.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    from paradapt.inputs import InputError, check_output_dir
    from paradapt.plots import load_run, run_figures, save_figures

    out = Path(args.out) if args.out else Path(args.run_dir)
    try:
        if args.out:  # (the run directory itself is checked as a run directory below)
            check_output_dir(out, "--out")
        robot, logs, truth, limits = load_run(args.run_dir)
        check_output_dir(out, "--out")
    except (InputError, ValueError) as exc:
        raise ConfigError(str(exc)) from None
    paths = save_figures(run_figures(robot, logs, truth, limits), out, args.fmt)
    for p in paths:
        print(p)
    return EXIT_OK
