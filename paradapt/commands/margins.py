"""``paradapt margins [SPEC.yaml]``: robustness margins of each law against each plant effect.

For every effect of the spec and every law, the largest multiple of the effect's lab value
at which the law keeps the steady RMS within the limit with no fault on every seed (see
the package paradapt/margins/). Built on the sweep engine: local processes or Ray, resumable (rerun
the same command into the same --out to finish what is missing). Writes margins.md (the
table), margins.png, margins.json and levels.csv. The default spec is the shipped
paradapt/margin_specs/kamal.yaml.
"""

from __future__ import annotations

import argparse
import shlex
from pathlib import Path

from paradapt.cli import EXIT_INTERRUPTED, EXIT_OK, ConfigError

#: the spec run when none is given
DEFAULT_SPEC = Path(__file__).resolve().parent.parent / "margin_specs" / "kamal.yaml"


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("margins", help="robustness margins: the largest magnitude of each plant "
                       "effect each law tracks within the limit", description=__doc__)
    p.add_argument("spec", metavar="SPEC.yaml", nargs="?", default=None,
                   help="margins spec (default: the shipped paradapt/margin_specs/kamal.yaml)")
    p.add_argument("--out", metavar="DIR", help="results directory (default ./margins/<spec "
                   "name>, with -<engine> for --plant-engine); rerunning into the same DIR resumes")
    p.add_argument("--engine", choices=["local", "ray"], default="local",
                   help="local processes (default) or Ray tasks")
    p.add_argument("--address", metavar="auto|ray://HOST:PORT",
                   help="Ray cluster to join (--engine ray); default: a private local Ray instance")
    p.add_argument("--jobs", type=int, metavar="N",
                   help="parallel runs (default: the CPU count)")
    p.add_argument("--plant-engine", "--engine-plant", dest="plant_engine", metavar="ENGINE",
                   help="measure only this plant engine's column (paradapt | mujoco); the "
                   "spec's laws for it, else its first list")
    p.add_argument("--laws", metavar="A,B", help="measure these laws (comma-separated) on "
                   "every plant engine of the spec, instead of the spec's lists")
    p.add_argument("--no-plot", action="store_true", help="skip margins.png")
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    p.set_defaults(func=main)


def command_line(args: argparse.Namespace) -> str:
    """The command that reproduces this run (written into margins.md), from the options
    given (not from ``sys.argv``: the command may be called in-process)."""
    parts = ["paradapt", "margins"]
    if args.spec:
        parts.append(args.spec)
    for opt, val in (("--out", args.out), ("--engine", None if args.engine == "local" else args.engine),
                     ("--address", args.address), ("--jobs", args.jobs),
                     ("--plant-engine", args.plant_engine), ("--laws", args.laws)):
        if val is not None:
            parts += [opt, str(val)]
    return " ".join(shlex.quote(p) for p in parts)


def main(args: argparse.Namespace) -> int:
    import os

    from paradapt.margins import (
        MarginSpecError,
        SweepRunner,
        load_spec,
        run_margins,
        stderr_progress,
        write_outputs,
    )
    from paradapt.sweep import SweepSpecError, check_engine

    if args.jobs is not None and args.jobs < 1:
        raise ConfigError(f"--jobs {args.jobs}: allowed >= 1")
    spec_path = Path(args.spec) if args.spec else DEFAULT_SPEC
    laws = [w.strip() for w in args.laws.split(",") if w.strip()] if args.laws else None
    if args.laws is not None and not laws:
        raise ConfigError("--laws: give at least one law name, e.g. --laws theorem1,pd")
    if args.out:
        out = Path(args.out)
    else:
        out = Path("margins") / (spec_path.stem + (f"-{args.plant_engine}" if args.plant_engine
                                                   else ""))
    jobs = args.jobs or os.cpu_count() or 1
    try:
        check_engine(args.engine, args.address, "csv", out)
        if not spec_path.exists():  # (anything but a regular file is refused by the reader)
            raise MarginSpecError(f"margins spec {str(spec_path)!r}: no such file")
        spec = load_spec(spec_path, plant_engine=args.plant_engine, laws=laws)
        command = command_line(args)
        with SweepRunner(spec, out, args.engine, jobs, args.address) as runner:
            res = run_margins(spec, out, runner, jobs=jobs,
                              progress=None if args.quiet else stderr_progress)
        paths = write_outputs(res, out, plot=not args.no_plot, command=command.strip())
    except SweepSpecError as exc:  # (MarginSpecError, and the spec reader's own refusals)
        raise ConfigError(str(exc)) from None
    except KeyboardInterrupt:
        print("margins: interrupted; rerun the same command to finish the missing runs")
        return EXIT_INTERRUPTED
    print(paths["md"].read_text())
    print(f"margins: {res.ran} runs now, {res.replayed} already done; table {paths['md']}")
    return EXIT_OK
