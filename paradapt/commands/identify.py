"""``paradapt identify``: which dynamic parameters the data can determine (Remark 3).

Stacks the robot's dynamic regressor Y_m over random samples inside its workspace and
prints the numerical rank (tolerance and singular values), the base parameters and the
combinations in which the others appear.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from control.identify import RANK_RTOL, identifiability
from control.robots import ROBOTS, get_robot
from paradapt.cli import EXIT_FAULT, EXIT_OK, ConfigError

MAX_SAMPLES = 100_000


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``identify`` sub-command."""
    p = sub.add_parser(
        "identify",
        help="numerical rank and identifiable combinations of a robot's dynamic parameters",
        description=__doc__,
    )
    p.add_argument("--robot", default="diamond", help=f"robot model ({', '.join(sorted(ROBOTS))})")
    p.add_argument("--samples", type=int, default=200, help="random samples (default 200)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.add_argument(
        "--rtol",
        type=float,
        default=RANK_RTOL,
        help=f"relative singular-value tolerance (default {RANK_RTOL:g})",
    )
    p.add_argument("--json", metavar="FILE", help="also write the report as JSON to FILE")
    p.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    """Run the analysis and print it; exit 0, or ConfigError (exit 2) for bad arguments."""
    if args.robot not in ROBOTS:
        raise ConfigError(f"--robot {args.robot!r} unknown; known robots: {sorted(ROBOTS)}")
    if not 1 <= args.samples <= MAX_SAMPLES:
        raise ConfigError(f"--samples {args.samples} must be in [1, {MAX_SAMPLES}]")
    if args.seed < 0:
        raise ConfigError(f"--seed {args.seed} must be >= 0")
    if not 0.0 < args.rtol < 1.0:
        raise ConfigError(f"--rtol {args.rtol} must be in (0, 1)")
    from paradapt.rundir import check_output_file

    check_output_file(args.json, "--json")
    robot = get_robot(args.robot)
    try:
        report = identifiability(robot, samples=args.samples, seed=args.seed, rank_rtol=args.rtol)
    except ValueError as exc:
        raise ConfigError(str(exc)) from exc
    print(f"robot: {robot.name}")
    print(report.format())
    if args.json:
        out = {"robot": robot.name, **report.as_dict()}
        try:
            Path(args.json).write_text(json.dumps(out, indent=2) + "\n")
        except OSError as exc:  # the report is printed above; the file is what failed
            print(f"paradapt identify: FAULT --json {args.json!r}: cannot write it "
                  f"({exc.strerror or exc}); the report is printed above", file=sys.stderr)
            return EXIT_FAULT
    return EXIT_OK
