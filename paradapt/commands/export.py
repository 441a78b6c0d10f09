"""``paradapt export RUN_DIR --to rosbag2``: a run directory as a ROS 2 bag.

The bag is the one ``paradapt run --bag DIR`` writes (:mod:`paradapt.rosbag`: rosbag2
directory, MCAP storage, CDR, standard message types, the run's clock as
``header.stamp``); replay it with ``ros2 bag play DIR``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from paradapt.cli import EXIT_FAULT, EXIT_OK, ConfigError

FORMATS = ("rosbag2",)


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("export", help="write a run directory in another format (a ROS 2 bag)",
                       description=__doc__)
    p.add_argument("run_dir", metavar="RUN_DIR", help="a paradapt run directory (log.csv, summary.json)")
    p.add_argument("--to", required=True, metavar="FORMAT", help=f"one of: {', '.join(FORMATS)}")
    p.add_argument("--out", metavar="DIR", help="the bag directory to create (default: "
                   "RUN_DIR/rosbag2); must not exist")
    p.add_argument("--decimation", type=int, default=1, metavar="N",
                   help="every N-th cycle (default 1: every cycle)")
    p.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    if args.to not in FORMATS:
        raise ConfigError(f"--to {args.to!r}; allowed: {', '.join(FORMATS)}")
    if args.decimation < 1:
        raise ConfigError(f"--decimation {args.decimation}: allowed >= 1")
    run_dir = Path(args.run_dir)
    if not (run_dir / "log.csv").is_file():
        raise ConfigError(f"{run_dir} is not a run directory: no log.csv in it")
    out = Path(args.out) if args.out else run_dir / "rosbag2"
    if out.exists():
        raise ConfigError(f"--out {str(out)!r} exists; allowed: a directory that does not exist yet")
    from paradapt.rosbag import BagError, write_bag

    try:
        import rosbags.rosbag2  # noqa: F401
    except ImportError:
        raise ConfigError("export --to rosbag2 needs the optional 'rosbags' package: pip install "
                          "'paradapt[rosbag]'") from None
    try:
        rep = write_bag(run_dir, out, args.decimation)
    except BagError as exc:
        if not out.exists():  # refused before anything was written
            raise ConfigError(str(exc)) from None
        print(f"paradapt export: FAULT {exc}", file=sys.stderr)
        return EXIT_FAULT
    except OSError as exc:
        print(f"paradapt export: FAULT cannot write {out}: {exc.strerror or exc}", file=sys.stderr)
        return EXIT_FAULT
    for topic, (msgtype, count) in rep.topics.items():
        print(f"{topic}\t{msgtype}\t{count}")
    print(f"paradapt export: {rep.cycles} cycles (every {rep.decimation}) to {rep.path}; "
          f"replay: ros2 bag play {rep.path}", file=sys.stderr)
    return EXIT_OK
