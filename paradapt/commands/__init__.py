"""Sub-commands of ``paradapt``: every module here with a ``register(subparsers)``
function is a sub-command (discovered by :func:`paradapt.cli.build_parser`).

``register`` adds its parser and sets ``func=handler`` where
``handler(args) -> int`` returns the process exit status.
"""
