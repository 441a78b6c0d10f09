"""Hostile input files through every command that reads one, each command in its own
process under a 1 GiB address-space limit and a 60 s alarm (a refusal is immediate; the
bounds only catch a runaway read, an alias bomb or a combinatorial allocation).

Every case must exit 2, name the problem on stderr, print no traceback, and leave the
working directory — made read-only, and listed before and after, since the tests run
as root and permissions alone would not stop a write — exactly as it was.

The commands run in children forked from one bounded worker (tests/cli/_bounded_worker.py)
that has imported the CLI once: the limit and the alarm are per child, the import cost
is paid once per module.
"""

from __future__ import annotations

import json
import os
import resource
import select
import subprocess
import sys
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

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


@pytest.fixture(scope="module")
def worker() -> Iterator[Worker]:
    w = Worker()
    yield w
    w.close()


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


def _plot_dir(kind: str, d: Path) -> Path:
    run = d / "run"
    run.mkdir(parents=True)
    (run / "log.csv").write_text("t_s,e1\n0.0,0.0\n")
    make_hostile(kind, run, "scenario.yaml")
    return run


FAST = ["--quiet", "--no-plots"]

#: command -> (the argv for a hostile path H (a file name ending as the command expects))
COMMANDS: dict[str, tuple[str, Callable[[Path], list[str]]]] = {
    "describe": ("robot.yaml", lambda h: ["describe", str(h)]),
    "workspace": ("robot.yaml", lambda h: ["workspace", str(h), "--out", "ws"]),
    "import-caspr": ("bodies.xml", lambda h: ["import-caspr", str(h),
                                              str(DATA / "box8_cables.xml"), "--out", "r.yaml"]),
    "run --robot": ("robot.yaml", lambda h: ["run", "--robot", str(h), *FAST]),
    "run --set robot=": ("robot.yaml", lambda h: ["run", "--set", f"robot={h}", *FAST]),
    "run --scenario": ("scenario.yaml", lambda h: ["run", "--scenario", str(h), *FAST]),
    "run --gains": ("gains.yaml", lambda h: ["run", "--gains", str(h), *FAST]),
    "run --config": ("lab.yaml", lambda h: ["run", "--config", str(h), "--interface",
                                            "virtual", *FAST]),
    "compare --scenario": ("scenario.yaml", lambda h: ["compare", "--scenario", str(h), *FAST]),
    "sweep": ("sweep.yaml", lambda h: ["sweep", str(h), *FAST]),
    "tune": ("tune.yaml", lambda h: ["tune", str(h), "--quiet"]),
    "doctor --config": ("lab.yaml", lambda h: ["doctor", "--config", str(h)]),
    "home --config": ("lab.yaml", lambda h: ["home", "--config", str(h)]),
    "home --scenario": ("scenario.yaml", lambda h: ["home", "--backend", "can", "--scenario",
                                                    str(h)]),
    "calibrate --from": ("calib.yaml", lambda h: ["calibrate", "--from", str(h), "--out",
                                                  "c.yaml", "--json", "c.json"]),
    "plot": ("", lambda h: ["plot", str(h)]),
}


@pytest.mark.parametrize("kind", list(KINDS))
@pytest.mark.parametrize("command", list(COMMANDS))
def test_hostile_file_is_refused_before_anything_is_created(worker: Worker, tmp_path: Path,
                                                            command: str, kind: str) -> None:
    name, argv = COMMANDS[command]
    if command == "plot":
        h = _plot_dir(kind, tmp_path / "in")
        yaml_words = KINDS[kind][0]
    else:
        h = make_hostile(kind, tmp_path / "in", name)
        yaml_words = KINDS[kind][1 if name.endswith(".xml") else 0]
    if command == "calibrate --from" and kind == "directory":
        yaml_words = "expected left.yaml and right.yaml"  # a directory is a ROS pair's form
    refused(worker, tmp_path, argv(h), yaml_words)


# ------------------------------------------------------------------ sweeps too large to build

SWEEP_1E6 = """base: {robot: kamal}
axes:
  seed: {range: [0, 999], num: 1000}
  duration_s: {range: [1.0, 2.0], num: 1000}
"""

TUNE_1E6 = """base: {robot: kamal}
controller: theorem1
search:
  rho: {range: [0.3, 5.0], log: true}
scenarios:
  axes:
    seed: {range: [0, 999], num: 1000}
    duration_s: {range: [1.0, 2.0], num: 1000}
  design: cartesian
trials: 2
"""


@pytest.mark.parametrize("command,text", [("sweep", SWEEP_1E6), ("tune", TUNE_1E6)])
def test_a_million_point_sweep_is_refused_from_its_size(worker: Worker, tmp_path: Path,
                                                        command: str, text: str) -> None:
    spec = tmp_path / "in" / f"{command}.yaml"
    spec.parent.mkdir()
    spec.write_text(text)
    refused(worker, tmp_path, [command, str(spec), "--quiet"],
            "has 1e+06 points; allowed at most 10000", "--max-points")
    # with the limit raised the size is still computed first: lhs samples * cross
    lhs = tmp_path / "in" / "lhs.yaml"
    lhs.write_text("base: {robot: kamal}\ndesign: lhs\nsamples: 1000000\ncross: [seed]\n"
                   "axes:\n  duration_s: {range: [1.0, 2.0]}\n  seed: [1, 2, 3]\n")
    if command == "sweep":
        refused(worker, tmp_path, ["sweep", str(lhs), "--quiet", "--max-points", "2000000"],
                "has 3e+06 points; allowed at most 2000000")
