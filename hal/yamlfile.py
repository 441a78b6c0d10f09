"""Strict reading of the project's YAML files (scenarios, hardware configurations).

PyYAML's ``safe_load`` accepts things a lab file should never contain and reads some
numbers as text. This loader, used for every scenario and hardware file and for every
``--set`` value, so that a file and the command line agree:

* refuses a file that is not UTF-8 text, or holds NUL bytes (a binary file);
* refuses a mapping that gives the same key twice (PyYAML keeps the last one silently),
  naming the key and both lines;
* reads YAML 1.2 floats: ``1e3``, ``3e-4`` and ``+1.5E+2`` are numbers (YAML 1.1, and so
  PyYAML, reads an exponent without a dot as a string). ``.inf`` and ``.nan`` stay
  numbers too; the validators refuse non-finite values where they are not allowed.

Errors are :class:`YamlFileError` (a ``ValueError``) whose message starts with the file.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import yaml


class YamlFileError(ValueError):
    """The file cannot be read, is not UTF-8 YAML text, or repeats a key."""


#: YAML 1.2 core-schema floats, plus YAML 1.1's forms (``1_000.5``, ``.inf``, ``.nan``)
_FLOAT_RE = re.compile(r"""^(?:
    [-+]?(?:\.[0-9]+|[0-9][0-9_]*(?:\.[0-9_]*)?)(?:[eE][-+]?[0-9]+)?
  | [-+]?\.(?:inf|Inf|INF)
  | \.(?:nan|NaN|NAN))$""", re.X)


class StrictLoader(yaml.SafeLoader):
    """SafeLoader that refuses duplicate keys and reads YAML 1.2 floats."""


# replace the float resolver (first-character index) with the YAML 1.2 one; the int
# resolver is tried first and still takes "1000" and "0x10"
StrictLoader.yaml_implicit_resolvers = {
    ch: [(tag, rx) for tag, rx in resolvers if tag != "tag:yaml.org,2002:float"]
    for ch, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()
}
StrictLoader.add_implicit_resolver("tag:yaml.org,2002:float", _FLOAT_RE,
                                   list("-+0123456789."))


def _construct_mapping(loader: StrictLoader, node: yaml.MappingNode,
                       deep: bool = False) -> dict[Any, Any]:
    seen: dict[Any, int] = {}
    for key_node, _ in node.value:
        key = loader.construct_object(key_node, deep=True)  # type: ignore[no-untyped-call]
        try:
            hash(key)
        except TypeError:
            raise yaml.constructor.ConstructorError(
                None, None, f"unhashable key {key!r}", key_node.start_mark) from None
        line = key_node.start_mark.line + 1
        if key in seen:
            raise yaml.constructor.ConstructorError(
                None, None, f"duplicate key {key!r} (first given on line {seen[key]}, again on "
                f"line {line}); each key may be given once", key_node.start_mark)
        seen[key] = line
    return loader.construct_mapping(node, deep=deep)  # type: ignore[no-untyped-call]


StrictLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG,
                             _construct_mapping)  # type: ignore[arg-type]


def loads(text: str) -> Any:
    """Parse ``text`` with :class:`StrictLoader` (raises ``yaml.YAMLError``)."""
    return yaml.load(text, Loader=StrictLoader)  # noqa: S506 - StrictLoader is a SafeLoader


def read_text(path: str | Path, what: str) -> str:
    """The file's text, refused unless it is UTF-8 text.

    Args:
        path: the file.
        what: how the message names it (e.g. "scenario file", "--config").
    """
    p = Path(path)
    try:
        raw = p.read_bytes()
    except IsADirectoryError:
        raise YamlFileError(f"{what} {str(p)!r}: is a directory, not a file") from None
    except OSError as exc:
        raise YamlFileError(f"{what} {str(p)!r}: cannot read it ({exc.strerror or exc})") from None
    nul = raw.find(b"\0")
    if nul >= 0:
        raise YamlFileError(f"{what} {str(p)!r}: is a binary file (NUL byte at offset "
                            f"{nul}); expected UTF-8 YAML text")
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise YamlFileError(f"{what} {str(p)!r}: is not UTF-8 text (byte 0x{raw[exc.start]:02x} "
                            f"at offset {exc.start}); expected UTF-8 YAML text") from None


def load_file(path: str | Path, what: str) -> Any:
    """Read and parse a YAML file strictly (see the module docstring).

    Raises:
        YamlFileError: unreadable, binary or non-UTF-8, invalid YAML, a repeated key.
    """
    text = read_text(path, what)
    try:
        return loads(text)
    except yaml.YAMLError as exc:
        raise YamlFileError(f"{what} {str(path)!r}: not valid YAML ({_one_line(exc)})") from None


def _one_line(exc: yaml.YAMLError) -> str:
    """PyYAML's multi-line message as one line, with the line and column."""
    mark = getattr(exc, "problem_mark", None)
    problem = getattr(exc, "problem", None) or str(exc)
    context = getattr(exc, "context", None)
    where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
    return f"{context + ': ' if context else ''}{problem}{where}"
