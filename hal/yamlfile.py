"""Strict reading of the project's YAML files (scenarios, hardware configurations).

PyYAML's ``safe_load`` accepts things a lab file should never contain and reads some
numbers as text. This loader, used for every scenario and hardware file and for every
``--set`` value, so that a file and the command line agree:

* refuses a file that is not UTF-8 text, or holds NUL bytes (a binary file);
* refuses a mapping that gives the same key twice (PyYAML keeps the last one silently),
  naming the key and both lines;
* reads YAML 1.2 floats: ``1e3``, ``3e-4`` and ``+1.5E+2`` are numbers (YAML 1.1, and so
  PyYAML, reads an exponent without a dot as a string). ``.inf`` and ``.nan`` stay
  numbers too; the validators refuse non-finite values where they are not allowed;
* refuses every explicit tag (``!!python/...``, ``!!binary``, ``!!set``, ``!custom``): a
  lab file holds plain mappings, lists and scalars;
* refuses nesting deeper than :data:`MAX_DEPTH` levels (PyYAML's composer recurses and
  would end in a ``RecursionError``);
* bounds alias expansion: a document whose nodes, counted with every alias expanded,
  exceed :data:`MAX_NODES` is refused (the "billion laughs" file: a few lines that
  expand to gigabytes once the value is copied, printed or dumped), and so is a
  recursive alias.

Files are opened by :func:`read_bytes`, the one way a user's file is read: regular files
only (a FIFO, a device such as ``/dev/zero``, a directory or a socket is refused naming
the path, without blocking on it), and at most a stated size per kind of file
(:data:`MAX_BYTES` by default; the caller names its own cap).

Errors are :class:`YamlFileError` (a ``ValueError``) whose message starts with the file.
"""

from __future__ import annotations

import copy
import errno
import functools
import os
import re
import stat
from pathlib import Path
from typing import Any

import yaml


class YamlFileError(ValueError):
    """The file cannot be read, is not UTF-8 YAML text, or repeats a key."""


#: default size cap of a YAML file a user hands in (scenario, hardware, spec, gains), bytes
MAX_BYTES = 1 << 20
#: deepest nesting of mappings and lists a file may have
MAX_DEPTH = 64
#: most nodes a document may have with every alias expanded
MAX_NODES = 200_000


def _kind_of(mode: int) -> str:
    if stat.S_ISDIR(mode):
        return "a directory"
    if stat.S_ISFIFO(mode):
        return "a FIFO (named pipe)"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "a device"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "not a regular file"


def check_regular(path: str | Path, what: str) -> None:
    """Refuse ``path`` unless it is an existing regular file (it is not opened)."""
    p = Path(path)
    try:
        st = os.stat(p)
    except OSError as exc:
        raise YamlFileError(f"{what} {str(p)!r}: cannot read it ({exc.strerror or exc})") from None
    if not stat.S_ISREG(st.st_mode):
        raise YamlFileError(f"{what} {str(p)!r}: is {_kind_of(st.st_mode)}, not a regular file")


def read_bytes(path: str | Path, what: str, max_bytes: int = MAX_BYTES) -> bytes:
    """The bytes of a regular file of at most ``max_bytes``.

    Opened non-blocking (a FIFO with no writer cannot hang the reader), then checked with
    ``fstat`` on the open descriptor (no race between the check and the read): anything
    but a regular file is refused naming what it is, and so is a file above the cap. At
    most ``max_bytes + 1`` bytes are ever read, so a file that grows or lies about its
    size (``/proc``) is bounded too.

    Raises:
        YamlFileError: not a regular file, unreadable, or larger than ``max_bytes``.
    """
    p = Path(path)
    try:
        fd = os.open(p, os.O_RDONLY | os.O_NONBLOCK | os.O_NOCTTY | os.O_CLOEXEC)
    except OSError as exc:
        if exc.errno == errno.EISDIR:
            raise YamlFileError(f"{what} {str(p)!r}: is a directory, not a regular file") from None
        raise YamlFileError(f"{what} {str(p)!r}: cannot read it ({exc.strerror or exc})") from None
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise YamlFileError(f"{what} {str(p)!r}: is {_kind_of(st.st_mode)}, not a regular "
                                "file")
        if st.st_size > max_bytes:
            raise YamlFileError(f"{what} {str(p)!r}: is {st.st_size} bytes; allowed at most "
                                f"{max_bytes} bytes for this kind of file")
        chunks: list[bytes] = []
        got = 0
        while got <= max_bytes:
            try:
                b = os.read(fd, min(1 << 16, max_bytes + 1 - got))
            except OSError as exc:
                raise YamlFileError(f"{what} {str(p)!r}: cannot read it "
                                    f"({exc.strerror or exc})") from None
            if not b:
                break
            chunks.append(b)
            got += len(b)
        if got > max_bytes:
            raise YamlFileError(f"{what} {str(p)!r}: is more than {max_bytes} bytes; allowed at "
                                "most that for this kind of file")
        return b"".join(chunks)
    finally:
        os.close(fd)


def decode_text(raw: bytes, path: str | Path, what: str, kind: str = "YAML") -> str:
    """``raw`` as UTF-8 text, refused when it holds a NUL byte or is not UTF-8."""
    nul = raw.find(b"\0")
    if nul >= 0:
        raise YamlFileError(f"{what} {str(path)!r}: is a binary file (NUL byte at offset "
                            f"{nul}); expected UTF-8 {kind} text")
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise YamlFileError(f"{what} {str(path)!r}: is not UTF-8 text (byte "
                            f"0x{raw[exc.start]:02x} at offset {exc.start}); expected UTF-8 "
                            f"{kind} text") from None


#: YAML 1.2 core-schema floats, plus YAML 1.1's forms (``1_000.5``, ``.inf``, ``.nan``)
_FLOAT_RE = re.compile(r"""^(?:
    [-+]?(?:\.[0-9]+|[0-9][0-9_]*(?:\.[0-9_]*)?)(?:[eE][-+]?[0-9]+)?
  | [-+]?\.(?:inf|Inf|INF)
  | \.(?:nan|NaN|NAN))$""", re.X)


class StrictLoader(yaml.SafeLoader):
    """SafeLoader that refuses duplicate keys, tags, deep nesting and alias bombs, and
    reads YAML 1.2 floats."""

    def __init__(self, stream: Any) -> None:
        super().__init__(stream)
        self._depth = 0

    def compose_node(self, parent: Any, index: Any) -> Any:
        """Refuse an explicit tag and nesting deeper than :data:`MAX_DEPTH`."""
        ev = self.peek_event()  # type: ignore[no-untyped-call]
        tag = getattr(ev, "tag", None)
        if tag not in (None, "!") and not isinstance(ev, yaml.AliasEvent):
            raise yaml.composer.ComposerError(
                None, None, f"tag {tag!r} not allowed (plain mappings, lists and scalars only)",
                ev.start_mark)
        if isinstance(ev, yaml.SequenceStartEvent | yaml.MappingStartEvent):
            if self._depth >= MAX_DEPTH:
                raise yaml.composer.ComposerError(
                    None, None, f"nested deeper than {MAX_DEPTH} levels", ev.start_mark)
            self._depth += 1
            try:
                return super().compose_node(parent, index)  # type: ignore[no-untyped-call]
            finally:
                self._depth -= 1
        return super().compose_node(parent, index)  # type: ignore[no-untyped-call]

    def get_single_node(self) -> Any:
        """The document's node, refused when its alias expansion is too large."""
        node = super().get_single_node()  # type: ignore[no-untyped-call]
        if node is not None:
            expanded_size(node)
        return node


def expanded_size(root: yaml.Node, limit: int = MAX_NODES) -> int:
    """Nodes of ``root`` counted with every alias expanded (shared nodes counted at each
    use); raises ``yaml.YAMLError`` above ``limit`` or on a recursive alias. Linear in the
    composed graph: each distinct node's size is computed once."""
    sizes: dict[int, int] = {}
    active: set[int] = set()
    stack: list[tuple[yaml.Node, bool]] = [(root, False)]
    while stack:
        node, done = stack.pop()
        key = id(node)
        if done:
            children = (node.value if isinstance(node, yaml.SequenceNode) else
                        [c for kv in node.value for c in kv])
            total = 1 + sum(sizes[id(c)] for c in children)
            active.discard(key)
            if total > limit:
                raise yaml.composer.ComposerError(
                    None, None, f"expands to more than {limit} nodes once its aliases are "
                    "expanded", node.start_mark)
            sizes[key] = total
            continue
        if key in sizes:
            continue
        if isinstance(node, yaml.ScalarNode):
            sizes[key] = 1
            continue
        if key in active:
            raise yaml.composer.ComposerError(None, None, "a recursive alias (a node that "
                                              "contains itself)", node.start_mark)
        active.add(key)
        stack.append((node, True))
        children = (node.value if isinstance(node, yaml.SequenceNode) else
                    [c for kv in node.value for c in kv])
        for c in children:
            if id(c) in active:
                raise yaml.composer.ComposerError(None, None, "a recursive alias (a node "
                                                  "that contains itself)", c.start_mark)
            if id(c) not in sizes:
                stack.append((c, False))
    return sizes[id(root)]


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
    """Parse ``text`` with :class:`StrictLoader` (raises ``yaml.YAMLError``).

    The same text is parsed once per process (:data:`PARSED_KEPT` texts kept) and each
    call gets its own deep copy: PyYAML's pure-Python parser takes ~15 ms for a
    scenario, and a sweep loads the same scenario and robot files once per design point
    (600 points of ``examples/kamal_robustness``: ~40 s of parsing). An error is raised
    on every call, never kept."""
    return copy.deepcopy(_parsed(text))


#: how many distinct texts :func:`loads` keeps parsed
PARSED_KEPT = 64


@functools.lru_cache(maxsize=PARSED_KEPT)
def _parsed(text: str) -> Any:
    return yaml.load(text, Loader=StrictLoader)  # noqa: S506 - StrictLoader is a SafeLoader


def compose(text: str) -> yaml.Node | None:
    """The checked node graph of ``text`` (tags, depth, aliases; raises ``yaml.YAMLError``),
    for a reader that wants each value's line."""
    loader = StrictLoader(text)
    try:
        return loader.get_single_node()  # type: ignore[no-any-return]
    finally:
        loader.dispose()  # type: ignore[no-untyped-call]


def construct_scalar(node: yaml.ScalarNode) -> Any:
    """The value of one scalar node as :class:`StrictLoader` reads it (YAML 1.2 floats)."""
    return StrictLoader("").construct_object(node, deep=True)  # type: ignore[no-untyped-call]


def read_text(path: str | Path, what: str, max_bytes: int = MAX_BYTES) -> str:
    """The file's text, refused unless it is a regular file of at most ``max_bytes``
    holding UTF-8 text (:func:`read_bytes`).

    Args:
        path: the file.
        what: how the message names it (e.g. "scenario file", "--config").
        max_bytes: this kind of file's size cap.
    """
    return decode_text(read_bytes(path, what, max_bytes), path, what)


def load_file(path: str | Path, what: str, max_bytes: int = MAX_BYTES) -> Any:
    """Read and parse a YAML file strictly (see the module docstring).

    Raises:
        YamlFileError: not a regular file, too large, unreadable, binary or non-UTF-8,
            invalid YAML, a tag, too deep, too large once aliases are expanded, a
            repeated key.
    """
    text = read_text(path, what, max_bytes)
    return load_text(text, path, what)


def load_text(text: str, path: str | Path, what: str) -> Any:
    """Parse ``text`` (read from ``path``) strictly; errors name ``what`` and the path."""
    try:
        return loads(text)
    except yaml.YAMLError as exc:
        raise YamlFileError(f"{what} {str(path)!r}: not valid YAML ({_one_line(exc)})") from None
    except RecursionError:  # pragma: no cover - the depth limit comes first
        raise YamlFileError(f"{what} {str(path)!r}: nested too deeply") from None


def _one_line(exc: yaml.YAMLError) -> str:
    """PyYAML's multi-line message as one line, with the line and column."""
    mark = getattr(exc, "problem_mark", None)
    problem = getattr(exc, "problem", None) or str(exc)
    context = getattr(exc, "context", None)
    where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
    return clip(f"{context + ': ' if context else ''}{problem}{where}")


#: longest message text quoted from a file or a value
MAX_MESSAGE_CHARS = 400


def clip(text: str, limit: int = MAX_MESSAGE_CHARS) -> str:
    """``text`` cut to ``limit`` characters, saying how long it was."""
    if len(text) <= limit:
        return text
    return f"{text[:limit]}... ({len(text)} characters, cut)"
