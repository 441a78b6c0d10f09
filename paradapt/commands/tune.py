"""``paradapt tune SPEC.yaml``: search gains for a robust objective (see paradapt/tune.py).

Writes ``best_gains.yaml`` (use it with ``paradapt run --gains FILE``), ``trials.csv``,
``best_so_far.png``, ``report.md`` and ``chosen_sweep/``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from paradapt.cli import EXIT_INTERRUPTED, EXIT_OK, ConfigError


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("tune", help="tune gains against a robust objective (Optuna)",
                       description=__doc__)
    p.add_argument("spec", metavar="SPEC.yaml", help="tune spec (gain ranges, scenarios, objective)")
    p.add_argument("--out", metavar="DIR", help="output directory (default ./tune/<spec name>); "
                   "runs already done there are reused")
    p.add_argument("--engine", choices=["local", "ray"], default="local",
                   help="run each trial's scenarios in local processes (default) or as Ray tasks")
    p.add_argument("--address", metavar="auto|ray://HOST:PORT", help="Ray cluster (--engine ray)")
    p.add_argument("--jobs", type=int, metavar="N", help="parallel local processes (default: CPUs)")
    p.add_argument("--trials", type=int, metavar="N", help="override the spec's number of trials")
    p.add_argument("--quiet", action="store_true", help="no progress line")
    p.add_argument("--max-points", type=int, default=None, metavar="N",
                   help="most scenarios per trial (default 10000; each is a run)")
    p.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    from paradapt.sweep import MAX_POINTS, SweepSpecError, check_engine
    from paradapt.tune import load_tune_spec, run_tune

    if args.jobs is not None and args.jobs < 1:
        raise ConfigError(f"--jobs {args.jobs}: allowed >= 1")
    if args.trials is not None and args.trials < 1:
        raise ConfigError(f"--trials {args.trials}: allowed >= 1")
    if args.address and args.engine != "ray":
        raise ConfigError("--address applies to --engine ray")
    try:
        out = Path(args.out) if args.out else Path("tune") / Path(args.spec).stem
        check_engine(args.engine, args.address, "csv", out)
        if args.max_points is not None and args.max_points < 1:
            raise ConfigError(f"--max-points {args.max_points}: allowed >= 1")
        spec = load_tune_spec(args.spec, max_points=args.max_points or MAX_POINTS)
        res = run_tune(spec, out, engine=args.engine, jobs=args.jobs, address=args.address,
                       trials=args.trials, progress=not args.quiet)
    except SweepSpecError as exc:
        raise ConfigError(str(exc)) from None
    except KeyboardInterrupt:
        print("tune: interrupted; rerun into the same --out to reuse the runs done")
        return EXIT_INTERRUPTED
    print((out / "report.md").read_text())
    print(f"tune: best gains in {out / 'best_gains.yaml'} (paradapt run --gains "
          f"{out / 'best_gains.yaml'}); objective {res.best['objective']:.6g} against "
          f"{res.start['objective']:.6g} for preset {spec.start}")
    return EXIT_OK
