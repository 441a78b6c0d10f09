"""``paradapt sweep SPEC.yaml``: many ordinary runs over scenario axes (see paradapt/sweep.py).

Resumable: rerunning the same spec into the same ``--out`` runs only the points not yet
finished. Writes ``results.csv`` (one row per run), ``points/``, ``runs/`` and ``plots/``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from paradapt.cli import EXIT_INTERRUPTED, EXIT_OK, ConfigError


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("sweep", help="run a robustness sweep (many runs) from a spec file",
                       description=__doc__)
    p.add_argument("spec", metavar="SPEC.yaml", help="sweep spec (base scenario, axes, design, metrics)")
    p.add_argument("--out", metavar="DIR", help="results directory (default ./sweeps/<spec name>); "
                   "rerunning into the same DIR resumes")
    p.add_argument("--engine", choices=["local", "ray"], default="local",
                   help="local processes (default) or Ray tasks")
    p.add_argument("--address", metavar="auto|ray://HOST:PORT",
                   help="Ray cluster to join (--engine ray); default: a private local Ray instance")
    p.add_argument("--jobs", type=int, metavar="N",
                   help="parallel local processes (default: the CPU count); with --engine ray "
                   "and no --address, the CPUs of the local Ray instance")
    p.add_argument("--retry-failed", action="store_true",
                   help="also rerun the points recorded as fault or error")
    p.add_argument("--format", choices=["csv", "parquet", "both"], default="csv",
                   help="results table format (parquet needs pyarrow)")
    p.add_argument("--no-plots", action="store_true", help="skip the sweep's PNG plots")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--max-points", type=int, default=None, metavar="N",
                   help="most points the design may have (default 10000; each point is a run)")
    p.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    from paradapt.sweep import MAX_POINTS, SweepSpecError, check_engine, load_spec, run_sweep

    if args.jobs is not None and args.jobs < 1:
        raise ConfigError(f"--jobs {args.jobs}: allowed >= 1")
    if args.max_points is not None and args.max_points < 1:
        raise ConfigError(f"--max-points {args.max_points}: allowed >= 1")
    if args.address and args.engine != "ray":
        raise ConfigError("--address applies to --engine ray")
    try:
        out = Path(args.out) if args.out else Path("sweeps") / Path(args.spec).stem
        check_engine(args.engine, args.address, args.format, out)
        spec = load_spec(args.spec, max_points=args.max_points or MAX_POINTS)
        res = run_sweep(spec, out, engine=args.engine, jobs=args.jobs, address=args.address,
                        retry_failed=args.retry_failed, fmt=args.format,
                        progress=False if args.quiet else None, plots=not args.no_plots)
    except SweepSpecError as exc:
        raise ConfigError(str(exc)) from None
    except KeyboardInterrupt:
        print("sweep: interrupted; rerun the same command to finish the missing points")
        return EXIT_INTERRUPTED
    failed = sum(r["status"] in ("fault", "error") for r in res.records)
    print(f"sweep: {len(res.records)} points ({res.ran} run now, {res.skipped} already done), "
          f"{failed} failed; table {res.table}")
    return EXIT_OK
