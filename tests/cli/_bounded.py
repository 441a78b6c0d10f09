"""Helpers of the bounded-process tests: the worker (tests/cli/_bounded_worker.py), the
"refused and nothing created" assertion, and the hostile files."""

from __future__ import annotations

import json
import os
import resource
import select
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
DATA = REPO / "tests" / "robots" / "data"
PLANAR4 = REPO / "paradapt" / "robots" / "planar4.yaml"
LAB = REPO / "deploy" / "kamal-lab.yaml"
AS_LIMIT_BYTES = 1 << 30
TIMEOUT_S = 60


def _limit_address_space() -> None:
    resource.setrlimit(resource.RLIMIT_AS, (AS_LIMIT_BYTES, AS_LIMIT_BYTES))


class Worker:
    """The bounded worker process: :meth:`run` sends one command, returns its result."""

    def __init__(self) -> None:
        env = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1",
               "MPLBACKEND": "Agg", "PYTHONPATH": str(REPO)}
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "tests.cli._bounded_worker", str(TIMEOUT_S)],
            cwd=REPO, env=env, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
            stderr=subprocess.PIPE, text=True, preexec_fn=_limit_address_space)
        assert json.loads(self._line(120))["ready"]

    def _line(self, timeout_s: float) -> str:
        assert self.proc.stdout is not None
        ready, _, _ = select.select([self.proc.stdout], [], [], timeout_s)
        if not ready:
            raise AssertionError(f"the worker did not answer within {timeout_s} s")
        line = self.proc.stdout.readline()
        if not line:
            err = self.proc.stderr.read() if self.proc.stderr else ""
            raise AssertionError(f"the worker ended: {err[-2000:]}")
        return line

    def run(self, argv: list[str], cwd: Path) -> dict:
        assert self.proc.stdin is not None
        self.proc.stdin.write(json.dumps({"argv": argv, "cwd": str(cwd)}) + "\n")
        self.proc.stdin.flush()
        return json.loads(self._line(TIMEOUT_S + 30))

    def close(self) -> None:
        if self.proc.stdin:
            self.proc.stdin.close()
        self.proc.wait(timeout=30)


def _tree(root: Path) -> list[tuple[str, int]]:
    """Every path under ``root`` with its size (files) — what "nothing created" compares."""
    out = []
    for dirpath, dirnames, filenames in os.walk(root):
        for n in dirnames + filenames:
            p = Path(dirpath) / n
            out.append((str(p.relative_to(root)), p.lstat().st_size if p.is_file() else -1))
    return sorted(out)


def refused(worker: Worker, tmp_path: Path, argv: list[str], *words: str) -> str:
    """Run ``argv`` in a read-only working directory; assert exit 2, every word on
    stderr, no traceback, and the directory (and the inputs' directory) unchanged."""
    cwd = tmp_path / "cwd"
    cwd.mkdir(exist_ok=True)
    cwd.chmod(0o555)
    before, inputs_before = _tree(cwd), _tree(tmp_path / "in")
    try:
        rep = worker.run(argv, cwd)
    finally:
        cwd.chmod(0o755)
    err = rep["err"]
    assert rep["rc"] == 2, (rep["rc"], argv, err[-3000:], rep["out"][-1000:])
    for w in words:
        assert w in err, (w, err[-3000:])
    assert "Traceback" not in err + rep["out"], err[-3000:]
    assert len(err) < 3000, f"a {len(err)}-character message"
    assert _tree(cwd) == before, (_tree(cwd), argv)
    assert _tree(tmp_path / "in") == inputs_before
    return err


# ------------------------------------------------------------------ the hostile kinds

ALIAS_YAML = "\n".join(
    ["l0: &l0 [x, x, x, x, x, x, x, x, x, x]"]
    + [f"l{i}: &l{i} [{', '.join([f'*l{i - 1}'] * 10)}]" for i in range(1, 10)]) + "\n"

ENTITY_XML = ('<?xml version="1.0"?>\n<!DOCTYPE bodies_system [\n<!ENTITY l0 "lol">\n'
              + "".join(f'<!ENTITY l{i} "{f"&l{i - 1};" * 10}">\n' for i in range(1, 10))
              + ']>\n<bodies_system>&l9;</bodies_system>\n')

#: kind -> (what stderr must name, for YAML inputs; for the XML importer)
KINDS = {
    "fifo": ("FIFO", "FIFO"),
    "dev-zero": ("a device", "a device"),
    "directory": ("a directory", "a directory"),
    "non-utf8": ("not UTF-8", "not well-formed"),
    "alias-bomb": ("aliases are expanded", "declares the entity"),
}


def make_hostile(kind: str, d: Path, name: str) -> Path:
    """A hostile file called ``name`` in ``d`` (a symlink to /dev/zero keeps the name's
    extension, so the extension checks pass and the reader itself must refuse it)."""
    d.mkdir(parents=True, exist_ok=True)
    p = d / name
    xml = name.endswith(".xml")
    if kind == "fifo":
        os.mkfifo(p)
    elif kind == "dev-zero":
        p.symlink_to("/dev/zero")
    elif kind == "directory":
        p.mkdir()
    elif kind == "non-utf8":
        p.write_bytes(b"<bodies_system name='caf\xe9'/>\n" if xml else b"name: caf\xe9\n")
    elif kind == "alias-bomb":
        p.write_text(ENTITY_XML if xml else ALIAS_YAML)
    else:  # pragma: no cover
        raise ValueError(kind)
    return p


