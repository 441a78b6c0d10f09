"""``paradapt doctor [--config FILE]``: check this machine for a run on the robot.

Prints one line per check (PASS / WARN / FAIL / SKIP, the check, what was found and,
for WARN and FAIL, the fix) and exits 1 when any check fails, 0 otherwise; a bad
configuration file exits 2 before any check runs.
"""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING

from paradapt.cli import EXIT_FAILED, EXIT_OK

if TYPE_CHECKING:  # imported when the command runs: every other command skips its ~20 ms
    from paradapt import doctor


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``doctor`` sub-command."""
    parser = subparsers.add_parser(
        "doctor",
        help="check real-time limits, kernel, CAN/serial, cameras and calibration",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument(
        "--config",
        metavar="FILE",
        default=None,
        help="lab configuration (YAML, see deploy/kamal-lab.yaml); default: its built-in values",
    )
    parser.set_defaults(func=handle)


def handle(args: argparse.Namespace, facts: doctor.SystemFacts | None = None) -> int:
    """Run the checks and print the report; 1 when any check failed."""
    from paradapt import doctor

    cfg = doctor.load_config(args.config)
    findings = doctor.run_checks(cfg, facts)
    print(f"paradapt doctor: {cfg.source} (backend {cfg.backend})")
    for finding in findings:
        print(finding.line())
    n_fail = sum(f.status == doctor.FAIL for f in findings)
    n_warn = sum(f.status == doctor.WARN for f in findings)
    print(f"{n_fail} failed, {n_warn} warnings, {len(findings)} lines")
    return EXIT_FAILED if doctor.failed(findings) else EXIT_OK
