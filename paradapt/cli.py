"""Entry point of the ``paradapt`` command.

Exit statuses: 0 success; 1 a check or criterion failed (doctor, bench gates);
2 bad usage or bad configuration (refused before anything ran or touched hardware, and
hardware that cannot be opened: nothing is left behind); 3 the run ended in a supervised
safe stop (a fault; see ``faults`` in summary.json), or an output could not be written
(the results are written elsewhere, named, or printed); 130 interrupted by Ctrl-C, 143 by
SIGTERM, 129 by SIGHUP (each after the safe stop; see :mod:`paradapt.signals`).
"""

from __future__ import annotations

import argparse
import pkgutil
import sys
from importlib import import_module
from typing import Any

import paradapt.commands as _commands
from paradapt import __version__

EXIT_OK = 0
EXIT_FAILED = 1
EXIT_USAGE = 2
EXIT_FAULT = 3
EXIT_INTERRUPTED = 130
#: 128 + the signal, as a shell reports it, after the same safe stop as Ctrl-C
EXIT_HANGUP = 129
EXIT_TERMINATED = 143
#: longest refusal message printed, characters (the rest is cut, its length said)
MAX_ERROR_CHARS = 2000


class ConfigError(ValueError):
    """Bad configuration or arguments; the message names the key and the allowed range."""


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every sub-command module in :mod:`paradapt.commands`."""
    parser = argparse.ArgumentParser(
        prog="paradapt",
        description="Adaptive position-feedback control of parallel robots.",
    )
    parser.add_argument("--version", action="version", version=f"paradapt {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for module in command_modules():
        module.register(sub)
    return parser


#: entry-point group of commands other packages add (each a module with ``register``, as
#: :mod:`paradapt.commands`' own): ``paradapt bench`` is :mod:`benchmarks.command`, which
#: registers itself there, so the application never imports the benchmarks that measure it
COMMAND_GROUP = "paradapt.commands"


def command_modules() -> list[Any]:
    """The sub-command modules, by name: :mod:`paradapt.commands` and the entry points of
    :data:`COMMAND_GROUP` (a name of both is paradapt's own)."""
    from importlib.metadata import entry_points

    names = {info.name: f"{_commands.__name__}.{info.name}"
             for info in pkgutil.iter_modules(_commands.__path__) if not info.name.startswith("_")}
    for ep in entry_points(group=COMMAND_GROUP):
        names.setdefault(ep.name, ep.value)
    return [import_module(names[n]) for n in sorted(names)]


def main(argv: list[str] | None = None) -> int:
    """Run ``paradapt`` with ``argv`` (default: sys.argv[1:]) and return the exit status."""
    from paradapt import signals

    command = "paradapt"
    try:
        with signals.handling():  # SIGTERM/SIGHUP from here on end like Ctrl-C
            with signals.held():  # the imports of every command, whole
                parser = build_parser()
            args = parser.parse_args(argv)
            command = f"paradapt {args.command}" if getattr(args, "command", None) else command
            if not getattr(args, "func", None):
                parser.print_help()
                return EXIT_USAGE
            try:
                return int(args.func(args))
            except ConfigError as exc:
                from hal.yamlfile import clip

                # a value quoted from a file is never printed whole (MAX_ERROR_CHARS)
                print(f"{command}: error: {clip(str(exc), MAX_ERROR_CHARS)}", file=sys.stderr)
                return EXIT_USAGE
            except BrokenPipeError:  # `paradapt compare | head`: the reader left; not an error
                sys.stderr.close()
                return EXIT_OK
    except KeyboardInterrupt as exc:
        # a command that had created something has already closed it and written its
        # summary (see paradapt.signals); here nothing is left to do but say so
        with signals.deferred():
            print(f"{command}: {signals.describe(exc)}: stopped", file=sys.stderr)
        return 128 + signals.signum_of(exc)


if __name__ == "__main__":  # pragma: no cover
    # `python -m paradapt.cli` runs this file as __main__, a second copy of the module:
    # the commands raise paradapt.cli.ConfigError, which only paradapt.cli's main catches
    from paradapt.cli import main as _main

    sys.exit(_main())
