"""``paradapt import-caspr BODIES.xml CABLES.xml --out ROBOT.yaml``: a CASPR model as a
robot description (:mod:`paradapt.caspr` says what is understood; anything else is
refused naming the element and its line)."""

from __future__ import annotations

import argparse
from pathlib import Path

from paradapt.cli import EXIT_OK, ConfigError


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("import-caspr", help="convert CASPR bodies + cables XML (single-link "
                       "SCDM) into a robot description YAML", description=__doc__)
    p.add_argument("bodies", metavar="BODIES.xml")
    p.add_argument("cables", metavar="CABLES.xml")
    p.add_argument("--cable-set", metavar="ID", help="cable set id (default: the file's "
                   "default_cable_set)")
    p.add_argument("--name", help="robot name (default: from the bodies file name)")
    p.add_argument("--out", metavar="ROBOT.yaml", required=True, help="description to write")
    p.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    from paradapt.caspr import CasprError, import_caspr
    from paradapt.inputs import InputError, check_output_file
    from paradapt.robotfile import RobotFileError, dump_description, parse_description

    try:
        check_output_file(args.out, "--out", inputs=[args.bodies, args.cables])
    except InputError as exc:
        raise ConfigError(str(exc)) from None
    try:
        desc = import_caspr(args.bodies, args.cables, args.cable_set, args.name)
        text = dump_description(desc)
        parse_description(text, f"{args.out} (imported from {args.bodies})")
    except (CasprError, RobotFileError) as exc:
        raise ConfigError(str(exc)) from None
    header = (f"# Imported by `paradapt import-caspr` from {Path(args.bodies).name} + "
              f"{Path(args.cables).name}\n# (cable set {args.cable_set or 'default'}); every base "
              "anchor coordinate is an uncertain parameter.\n")
    try:
        Path(args.out).write_text(header + text)
    except OSError as exc:
        raise ConfigError(f"--out {args.out!r}: cannot write ({exc.strerror})") from None
    print(f"import-caspr: {desc.name}: {desc.kind}, {len(desc.cables)} cables -> {args.out}")
    return EXIT_OK
